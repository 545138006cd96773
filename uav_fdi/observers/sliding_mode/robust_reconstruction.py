"""Robust actuator fault reconstruction by a sliding mode observer (Tan's thesis, ch. 6).

:func:`design_smo_robust` minimises the L2 gain gamma from an uncertainty
``Q xi`` to the fault reconstruction error, LMIs (6.41) and (6.46), in the
canonical coordinates of :mod:`.canonical`; the gains are recovered as in the
chapter 4 design (:func:`~uav_fdi.observers.sliding_mode.design.design_smo`)
and returned as an :class:`~uav_fdi.observers.sliding_mode.design.SMODesign`
with ``method="ch6"``.

Example
-------
>>> import numpy as np
>>> A = np.array([[-1.0, 0.0, 0.0], [1.0, -2.0, 0.0], [0.0, 1.0, -3.0]])
>>> d = design_smo_robust(A, [[0.0], [0.0], [1.0]], [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
...                       [[1.0], [0.0], [0.0]])
>>> d.method, d.status
('ch6', 'optimal')
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from uav_fdi.errors import DesignError
from uav_fdi.observers.sliding_mode.design import SMODesign, _finish, _prepare
from uav_fdi.observers.sliding_mode.lmi import _bmat, _is_num, _solve_verified

__all__ = ["design_smo_robust"]


def design_smo_robust(A, M, C, Q, B=None, *, D1=None, gamma0=1.0, margin=1e-8, canonical=None,
                      solver=None, solver_opts=None):
    """Chapter 6 design: robust actuator fault reconstruction (notes §1.10).

    Minimises the L2 gain gamma from the uncertainty ``xi`` (entering as
    ``Q xi``) to the reconstruction error ``f_hat - f`` over
    ``(P11, P121, P22, W_1, gamma)`` subject to (6.37) ``P > 0``, (6.46) with
    ``gamma0`` fixed and ``E_2 = 0`` (the choice that reproduces the thesis),
    and the bounded real lemma (6.41).  Then ``G_l = gamma0 P^{-1} C^T
    (D1 D1^T)^{-1}`` (6.47), ``W_sc = [W_1  M0^{-1}]`` and
    ``f_hat = W_sc T^T P0^{-1} nu_eq`` (:attr:`SMODesign.reconstruction`).

    Needs p > q.  The problem is often unbounded towards gamma = 0 (the VTOL
    example: gains grow without bound as gamma falls), so the returned point is
    where the interior-point solver stops, like the thesis' ``mincx``.

    Parameters
    ----------
    A, M, C, B
        As for :func:`~uav_fdi.observers.sliding_mode.design.design_smo`.
    Q : (n, k) array_like
        Uncertainty distribution.
    D1 : (p, p) array_like, optional
        Nonsingular tuning matrix, default identity.
    gamma0 : float
        The fixed gain of (6.42).
    margin : float
        Strictness margin.
    canonical : CanonicalForm, optional
    solver : str, optional
        cvxpy solver name, default Clarabel (e.g. ``"SCS"`` to compare solvers).
    solver_opts : dict, optional
        Options passed to ``problem.solve`` (e.g. Clarabel's ``tol_gap_rel``).

    Returns
    -------
    SMODesign
        With ``objective = gamma`` and ``W_sc`` set.

    Raises
    ------
    DesignError
        p = q, a Q or D1 of the wrong shape, a singular D1, gamma0 not a
        positive number, a failed existence condition, infeasible LMIs (e.g.
        gamma0 below the matched part ``||W_sc Q_2||`` of the uncertainty) or
        a solution that fails the numerical re-check.

    Example
    -------
    >>> A = np.array([[-1.0, 0.0, 0.0], [1.0, -2.0, 0.0], [0.0, 1.0, -3.0]])
    >>> d = design_smo_robust(A, [[0.0], [0.0], [1.0]], [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    ...                       [[1.0], [0.0], [0.0]])
    >>> d.method, d.W_sc.shape
    ('ch6', (1, 2))
    """
    A, M, C, B, cf = _prepare(A, M, C, B, canonical)
    # 1. the existence of freedom (n > p > q), the uncertainty Q in canonical coordinates, D1, gamma0
    Qc, D1, gamma0 = _check_robust_inputs(cf, Q, D1, gamma0)
    # 2. the LMIs (6.37), (6.46) and the bounded real lemma (6.41)
    problem = _Ch6Problem(cf, Qc, D1, gamma0)
    # 3. minimise gamma; every LMI rebuilt in numpy from the solution and re-checked
    prob, lmi_eigs, wall, solver_time, used = _solve_verified(
        problem.build, problem.values, "chapter 6 robust reconstruction", margin, solver=solver,
        solver_opts=solver_opts,
        fix="increase gamma0 (it must exceed the part ||W_sc Q_2|| of the uncertainty that acts "
            "like the fault, which no observer can reject), change D1, or check Q: an "
            "uncertainty matched to the faults (Q = M X) cannot be decoupled.")
    Pn, Wsc, g = problem.P, problem.Wsc, problem.g
    # 4. the gains (6.47) in the original coordinates and the reconstruction W_sc T^T (6.31)
    rec = _finish(A, M, C, B, cf, Pn, gamma0 * cf.C_c.T @ problem.DDinv)
    return SMODesign(A=A, B=B, M=M, C=C, canonical=cf, W=np.zeros((cf.n, cf.n)), V=D1 @ D1.T,
                     P_c=Pn, X_c=None, Y_c=None, reconstruction=Wsc @ cf.T.T, objective=g,
                     status=prob.status, solve_time=wall, solver_time=solver_time,
                     lmi_max_eig=lmi_eigs, method="ch6", W_sc=Wsc, margin=used, **rec)


def _check_robust_inputs(cf, Q, D1, gamma0):
    """Step 1: n > p > q, the uncertainty ``Q`` mapped to the canonical coordinates, ``D1`` and ``gamma0`` checked."""
    n, p, q = cf.n, cf.p, cf.q
    k, pq = n - p, p - q
    if pq == 0 or k == 0:
        raise DesignError("the robust (chapter 6) design needs n > p > q: with p = q there is "
                          "no freedom in W_sc. Fix: use design_smo.")
    Qm = np.atleast_2d(np.asarray(Q, dtype=float))
    if Qm.shape[0] != n and Qm.size == n:
        Qm = Qm.reshape(n, 1)
    if Qm.ndim != 2 or Qm.shape[0] != n or Qm.shape[1] == 0:
        raise DesignError(f"Q must be an {n} x k matrix (k >= 1 uncertainty channels), got shape "
                          f"{Qm.shape}")
    Qc = cf.T0 @ Qm
    D1 = np.eye(p) if D1 is None else np.atleast_2d(np.asarray(D1, dtype=float))
    if D1.shape != (p, p):
        raise DesignError(f"D1 must be a {p}x{p} matrix, got shape {D1.shape}")
    if np.linalg.cond(D1) > 1e12:
        raise DesignError(f"D1 must be nonsingular (condition number {np.linalg.cond(D1):.3g}); "
                          "the default is the identity")
    if isinstance(gamma0, bool) or not (np.isfinite(gamma0) and gamma0 > 0):
        raise DesignError(f"gamma0 must be a positive number, got {gamma0!r}")
    return Qc, D1, float(gamma0)


class _Ch6Problem:
    """Step 2: the chapter 6 LMI problem; its ``build`` and ``values`` are the callbacks of the verified solve."""

    def __init__(self, cf, Qc, D1, gamma0):
        n, p, q = cf.n, cf.p, cf.q
        k, pq = n - p, p - q
        self.cf, self.Qc, self.gamma0 = cf, Qc, gamma0
        self.DDinv = np.linalg.inv(D1 @ D1.T)
        self.M0inv = np.linalg.inv(cf.M0)
        self.P11 = cp.Variable((k, k), symmetric=True)
        self.P121 = cp.Variable((k, pq))
        self.P22 = cp.Variable((p, p), symmetric=True)
        self.W1 = cp.Variable((q, pq))
        self.gam = cp.Variable()
        self.P = self.Wsc = self.g = None

    def lmis(self, P11v, P121v, P22v, W1v, gv):
        """The structured P, ``W_sc`` and the named LMI matrices, for cvxpy variables or numpy values alike."""
        cf, Qc, gamma0, DDinv, M0inv = self.cf, self.Qc, self.gamma0, self.DDinv, self.M0inv
        n, p, q = cf.n, cf.p, cf.q
        k = n - p
        kk = Qc.shape[1]
        Q1, Q2 = Qc[:k], Qc[k:]
        Ac, Cc = cf.A_c, cf.C_c
        A11, A21 = cf.A11, cf.A21
        num = _is_num(P22v)
        hs = np.hstack if num else cp.hstack
        P12 = hs([P121v, np.zeros((k, q))])
        P = _bmat([[P11v, P12], [P12.T, P22v]])
        Wsc = hs([W1v, M0inv])
        E = hs([-Wsc @ A21, np.zeros((q, p))])
        H = hs([np.zeros((q, p)), Wsc @ Q2])
        Bd = np.hstack([np.zeros((n, p)), Qc])
        PA = P @ Ac
        L646 = _bmat([[PA + PA.T - gamma0 * Cc.T @ DDinv @ Cc, -P @ Bd, E.T],
                      [-(P @ Bd).T, -gamma0 * np.eye(p + kk), H.T],
                      [E, H, -gamma0 * np.eye(q)]])
        S = P11v @ A11 + P12 @ A21
        R = P11v @ Q1 + P12 @ Q2
        gI = (gv * np.eye(kk), gv * np.eye(q))
        L641 = _bmat([[S + S.T, -R, -(Wsc @ A21).T],
                      [-R.T, -gI[0], (Wsc @ Q2).T],
                      [-Wsc @ A21, Wsc @ Q2, -gI[1]]])
        return P, Wsc, [("P>0", -P), ("(6.46)", L646), ("(6.41)", L641)]

    def build(self, margins):
        """The cvxpy problem min gamma with each LMI imposed as ``<= -margin I``."""
        _, _, named = self.lmis(self.P11, self.P121, self.P22, self.W1, self.gam)
        ms = margins(len(named)) if callable(margins) else margins
        cons = [0.5 * (Lm + Lm.T) << -m * np.eye(Lm.shape[0]) for m, (_, Lm) in zip(ms, named)]
        return cp.Problem(cp.Minimize(self.gam), cons), named

    def values(self, _named):
        """The solved variables (symmetrised) and the LMIs rebuilt from them."""
        vals = [np.asarray(v.value, dtype=float) for v in (self.P11, self.P121, self.P22, self.W1)]
        vals[0] = 0.5 * (vals[0] + vals[0].T)
        vals[2] = 0.5 * (vals[2] + vals[2].T)
        self.g = float(self.gam.value)
        self.P, self.Wsc, named_num = self.lmis(*vals, self.g)
        return named_num
