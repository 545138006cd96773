"""LMI design of the Edwards-Spurgeon sliding mode observer (Tan's thesis, ch. 4).

Observer (notes §0)::

    xhat' = A xhat + B u - G_l e_y + G_n nu,   e_y = C xhat - y,
    nu    = -rho P0 e_y / (||P0 e_y|| + delta)

:func:`design_smo` is the chapter 4 design (Tan & Edwards 2001): in the
canonical coordinates of :mod:`.canonical` find a Lyapunov matrix with the
structure (4.41) ``P = [P11 [P121 0]; [P121 0]^T P22] > 0`` and ``X`` that

* minimise ``trace(X)`` subject to ``X > P^{-1}`` (4.40) and
* (4.39) ``[PA + A^TP - C^T V^{-1} C, P; P, -W^{-1}] < 0``, whose optimum is
  a structure-constrained Kalman filter (``G_l = P^{-1} C^T V^{-1}``), or
* with ``modified=True`` the §4.8 modification: ``Y = P G_l`` free and (4.60)
  ``[PA + A^TP - YC - (YC)^T, P, Y; P, -W^{-1}, 0; Y^T, 0, -V^{-1}] < 0``,

optionally with pole regions (Chilali-Gahinet LMIs (4.57)-(4.59) on the
sliding motion ``A11 + L^o A211`` and (4.62)-(4.64) on ``A - G_l C``).
The chapter 6 design (robust actuator fault reconstruction) is
:func:`~uav_fdi.observers.sliding_mode.robust_reconstruction.design_smo_robust`;
both return an :class:`SMODesign`, recovered from the LMI variables by the
same steps (:func:`_finish`).

The strict LMIs are imposed as ``<= -margin I``.  After solving, every LMI is
rebuilt in numpy from the returned variables and its largest eigenvalue
recomputed (:attr:`SMODesign.lmi_max_eig`); the defining Lyapunov inequality
``P(A - G_l C) + (A - G_l C)^T P < 0`` and the structure ``P G_n = C^T`` are
checked in the original coordinates.  A solution that fails these checks
raises :class:`~uav_fdi.errors.DesignError` whatever the solver reported.

Example
-------
>>> import numpy as np
>>> A = np.array([[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, -3.0]])
>>> M = np.array([[0.0], [0.0], [1.0]])
>>> C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
>>> d = design_smo(A, M, C)
>>> d.status, bool(np.all(d.error_poles.real < 0)), bool(d.lyapunov_max_eig < 0)
('optimal', True, True)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from uav_fdi.errors import DesignError
from uav_fdi.observers.sliding_mode.canonical import CanonicalForm, canonical_form
from uav_fdi.observers.sliding_mode.lmi import _bmat, _is_num, _solve_verified, _sym, in_region, region_lmis

__all__ = ["SMODesign", "design_smo"]


@dataclass
class SMODesign:
    """Result of an LMI sliding mode observer design.

    Matrices without suffix are in the original coordinates; the suffix
    ``_c`` marks canonical coordinates (``x_c = T0 x``).

    Attributes
    ----------
    A, M, C : ndarray
        The design triple.
    B : ndarray
        The known-input matrix (may have 0 columns).
    canonical : CanonicalForm
        The canonical form of (A, M, C).
    W, V : ndarray
        The design's "performance" and "sensor noise" weights.
    G_l, G_n : ndarray
        Linear and nonlinear output injection gains (n x p).
    P0 : (p, p) ndarray
        Lyapunov matrix of the output error (``nu = -rho P0 e_y / ||P0 e_y||``).
    P : (n, n) ndarray
        Lyapunov matrix of the error, ``V = e^T P e``; ``P G_n = C^T``.
    P_c, X_c, Y_c, G_l_c, G_n_c : ndarray
        The canonical-coordinate LMI variables and gains (``Y_c`` only in
        the modified design).
    P1, Lo, L : ndarray
        ``P11``, ``L^o = P11^{-1} P121`` and ``L = [L^o 0]``.
    A11s : ndarray
        Sliding-motion matrix ``A11 + L^o A211``.
    sliding_poles, error_poles : ndarray
        ``eig(A11s)`` and ``eig(A - G_l C)`` (sorted by real part).
    reconstruction : (q, p) ndarray
        ``f_hat = reconstruction @ P0^{-1} @ nu_eq``: ``(CM)^+`` (5.18) or
        ``W_sc T^T`` (6.31).
    objective : float
        ``trace(X)`` (chapter 4) or ``gamma`` (chapter 6).
    status : str
        cvxpy status.
    solve_time : float
        Wall time of ``problem.solve`` (s).
    solver_time : float or None
        The solver's own time (s), when it reports one.
    lmi_max_eig : dict
        Largest eigenvalue of every LMI matrix (all negative), re-evaluated
        in numpy after solving.
    lyapunov_max_eig : float
        Largest eigenvalue of ``P(A - G_l C) + (.)^T`` (original coordinates).
    margin : float
        Strictness margin finally used (larger than requested only when the
        numerical re-check forced a re-solve).
    method : str
        ``"ch4"`` or ``"ch4-modified"`` (:func:`design_smo`), ``"ch6"``
        (:func:`~uav_fdi.observers.sliding_mode.robust_reconstruction.design_smo_robust`).
    regions : dict
        The pole regions asked for: ``{"sliding": (...), "error": (...)}``.
    W_sc : ndarray or None
        The robust design's ``W_sc`` of the reconstruction ``W_sc T^T`` (6.31); None otherwise.
    """

    A: np.ndarray
    B: np.ndarray
    M: np.ndarray
    C: np.ndarray
    canonical: CanonicalForm
    W: np.ndarray
    V: np.ndarray
    P_c: np.ndarray
    X_c: np.ndarray | None
    Y_c: np.ndarray | None
    P1: np.ndarray
    Lo: np.ndarray
    L: np.ndarray
    P0: np.ndarray
    P: np.ndarray
    G_l_c: np.ndarray
    G_n_c: np.ndarray
    G_l: np.ndarray
    G_n: np.ndarray
    A11s: np.ndarray
    sliding_poles: np.ndarray
    error_poles: np.ndarray
    reconstruction: np.ndarray
    objective: float
    status: str
    solve_time: float
    solver_time: float | None
    lmi_max_eig: dict
    lyapunov_max_eig: float
    method: str = "ch4"
    margin: float = 0.0
    regions: dict = field(default_factory=dict)
    W_sc: np.ndarray | None = None

    def rho_bound(self, alpha, eta0=0.0):
        """Gain ``||P0 C M|| alpha + eta0`` that guarantees sliding (3.81).

        Example
        -------
        >>> A = np.diag([-1.0, -2.0])
        >>> d = design_smo(A, [[1.0], [0.0]], np.eye(2))
        >>> d.rho_bound(0.0, 1.0)
        1.0
        """
        return float(np.linalg.norm(self.P0 @ self.C @ self.M, 2) * alpha + eta0)

    def checks(self):
        """The defining identities recomputed from the gains (original coordinates).

        Returns
        -------
        dict
            ``min_eig_P`` (> 0), ``max_eig_lyapunov`` (largest eigenvalue of
            ``P A0 + A0^T P``, A0 = A - G_l C, < 0), ``max_re_A0`` (< 0),
            ``P_Gn_minus_CT`` (max abs entry of ``P G_n - C^T``, ~0) and
            ``C_Gn_minus_P0inv`` (of ``C G_n - P0^{-1}``, ~0).

        Example
        -------
        >>> d = design_smo(np.diag([-1.0, -2.0]), [[1.0], [0.0]], np.eye(2))
        >>> c = d.checks()
        >>> c["min_eig_P"] > 0, c["max_eig_lyapunov"] < 0, c["P_Gn_minus_CT"] < 1e-9
        (True, True, True)
        """
        A0 = self.A - self.G_l @ self.C
        return {"min_eig_P": float(np.linalg.eigvalsh(self.P).min()),
                "max_eig_lyapunov": float(np.linalg.eigvalsh(_sym(self.P @ A0)).max()),
                "max_re_A0": float(np.linalg.eigvals(A0).real.max()),
                "P_Gn_minus_CT": float(np.abs(self.P @ self.G_n - self.C.T).max()),
                "C_Gn_minus_P0inv": float(np.abs(self.C @ self.G_n - np.linalg.inv(self.P0)).max())}

    def to_dict(self):
        """JSON-ready record of the design (complex numbers as ``[re, im]``).

        Keys: ``canonical`` (``T0``, ``A_c``, ``M_c``, ``C_c``, ``B_c``, ``T``,
        ``M0``, ``n``, ``p``, ``q``, ``r``, invariant zeros), the LMI data
        (``method``, ``W``, ``V``, ``P_c``, ``X_c``, ``objective_trace_X`` or
        ``objective_gamma``, ``status``, ``solve_time_s``, ``solver_time_s``,
        ``strictness_margin``, ``lmi_max_eig``, ``regions``), the gains in
        original coordinates (``G_l``, ``G_n``, ``P``, ``P0``, ``Lo``,
        ``A11s``, ``reconstruction``), ``error_poles`` (eig A - G_l C),
        ``sliding_poles``, ``rho_bound_alpha1`` and :meth:`checks`.
        Infinite strip bounds are written as null.

        Example
        -------
        >>> d = design_smo(np.diag([-1.0, -2.0]), [[1.0], [0.0]], np.eye(2))
        >>> r = d.to_dict()
        >>> r["status"], len(r["G_l"]), r["canonical"]["q"]
        ('optimal', 2, 1)
        """
        cf = self.canonical

        def c(z):
            return [[float(np.real(v)), float(np.imag(v))] for v in np.ravel(z)]

        def m(M):
            return None if M is None else np.asarray(M, dtype=float).tolist()

        def region(reg):
            out = {"type": type(reg).__name__.lower()}
            for k, v in vars(reg).items():
                out[k] = float(v) if np.isfinite(v) else None
            return out

        return {
            "method": self.method,
            "canonical": {"T0": m(cf.T0), "T0_inv": m(cf.T0_inv), "A_c": m(cf.A_c), "M_c": m(cf.M_c),
                          "C_c": m(cf.C_c), "B_c": m(cf.B_c), "T": m(cf.T), "M0": m(cf.M0),
                          "n": cf.n, "p": cf.p, "q": cf.q, "r": cf.r,
                          "invariant_zeros": c(cf.invariant_zeros),
                          "invariant_zeros_ab08nd": c(cf.zeros_ab08nd)},
            "A": m(self.A), "B": m(self.B), "M": m(self.M), "C": m(self.C),
            "W": m(self.W), "V": m(self.V), "P_c": m(self.P_c), "X_c": m(self.X_c), "Y_c": m(self.Y_c),
            ("objective_gamma" if self.method == "ch6" else "objective_trace_X"): float(self.objective),
            "status": self.status, "solve_time_s": float(self.solve_time),
            "solver_time_s": None if self.solver_time is None else float(self.solver_time),
            "strictness_margin": float(self.margin),
            "lmi_max_eig": {k: float(v) for k, v in self.lmi_max_eig.items()},
            "lyapunov_max_eig": float(self.lyapunov_max_eig),
            "regions": {k: [region(r) for r in v] for k, v in self.regions.items()},
            "G_l": m(self.G_l), "G_n": m(self.G_n), "P": m(self.P), "P0": m(self.P0),
            "Lo": m(self.Lo), "A11s": m(self.A11s), "reconstruction": m(self.reconstruction),
            "W_sc": m(self.W_sc),
            "error_poles": c(self.error_poles), "sliding_poles": c(self.sliding_poles),
            "rho_bound_alpha1": self.rho_bound(1.0),
            "checks": self.checks(),
        }


def _sort(e):
    e = np.asarray(e, dtype=complex)
    return e[np.lexsort((e.imag, e.real))]


def _check_weight(name, Wt, size):
    Wt = np.atleast_2d(np.asarray(Wt, dtype=float))
    if Wt.shape != (size, size) or not np.allclose(Wt, Wt.T):
        raise DesignError(f"{name} must be a symmetric {size}x{size} matrix, got shape {Wt.shape}")
    if np.linalg.eigvalsh(Wt).min() <= 0:
        raise DesignError(f"{name} must be positive definite")
    return Wt


def _prepare(A, M, C, B, canonical):
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    M = np.asarray(M, dtype=float).reshape(n, -1)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    B = np.zeros((n, 0)) if B is None else np.asarray(B, dtype=float).reshape(n, -1)
    cf = canonical_form(A, M, C, B) if canonical is None else canonical
    if cf.A_c.shape != A.shape or cf.C_c.shape != C.shape or cf.M_c.shape != M.shape:
        raise DesignError("canonical form does not match the shapes of (A, M, C)")
    return A, M, C, B, cf


def _finish(A, M, C, B, cf, Pn, V_inv_Y_c, P0_c_tag=None):
    """Common recovery (4.42)-(4.44), (4.31)/(4.61), (4.14)."""
    n, p, q = cf.n, cf.p, cf.q
    k, pq = n - p, p - q
    P11 = Pn[:k, :k]
    P12 = Pn[:k, k:]
    P22 = Pn[k:, k:]
    Lo = np.linalg.solve(P11, P12[:, :pq]) if k else np.zeros((0, pq))
    L = np.hstack([Lo, np.zeros((k, q))])
    P0c = P22 - (P12.T @ np.linalg.solve(P11, P12) if k else 0.0)
    T = cf.T
    P0 = T @ P0c @ T.T
    P0 = 0.5 * (P0 + P0.T)
    G_l_c = np.linalg.solve(Pn, V_inv_Y_c)
    G_n_c = np.vstack([-L @ T.T, T.T]) @ np.linalg.inv(P0)
    G_l = cf.T0_inv @ G_l_c
    G_n = cf.T0_inv @ G_n_c
    A11s = cf.A11 + Lo @ cf.A211 if k else np.zeros((0, 0))
    P_orig = cf.T0.T @ Pn @ cf.T0
    A0 = A - G_l @ C
    lyap = float(np.linalg.eigvalsh(_sym(P_orig @ A0)).max())
    if not lyap < 0:
        raise DesignError(f"numerical check failed: P(A - G_l C) + (.)^T has eigenvalue {lyap:.3g}")
    struct = np.abs(P_orig @ G_n - C.T).max() / max(1.0, np.abs(C).max())
    if struct > 1e-6 * max(1.0, np.linalg.cond(P_orig)) ** 0.5:
        raise DesignError(f"numerical check failed: P G_n != C^T (error {struct:.3g})")
    return dict(P1=P11, Lo=Lo, L=L, P0=P0, P=P_orig, G_l_c=G_l_c, G_n_c=G_n_c, G_l=G_l,
                G_n=G_n, A11s=A11s, sliding_poles=_sort(np.linalg.eigvals(A11s)),
                error_poles=_sort(np.linalg.eigvals(A0)), lyapunov_max_eig=lyap)


def design_smo(A, M, C, B=None, *, W=None, V=None, w_coordinates="canonical", modified=False,
               sliding_regions=(), error_regions=(), margin=1e-7, canonical=None):
    """Chapter 4 LMI design of the sliding mode observer gains (notes §1.4).

    Parameters
    ----------
    A : (n, n) array_like
    M : (n, q) array_like
        Unknown-input (actuator fault) distribution; rank(CM) = q required.
    C : (p, n) array_like
    B : (n, m) array_like, optional
        Known inputs (stored for the observer runtime; not used by the LMIs).
    W : (n, n) array_like, optional
        "Performance" weight, default ``0.08 I``.  In canonical coordinates
        (as in the thesis) unless ``w_coordinates="original"``, where it is
        mapped by ``T0 W T0^T``.  Keep it block-scalar to make the design
        independent of the freedom in the canonical basis.
    V : (p, p) array_like, optional
        "Sensor noise" weight on the original outputs, default ``0.2 I``.
    w_coordinates : {"canonical", "original"}
        The coordinates ``W`` is given in (see ``W``).
    modified : bool
        Use the §4.8 modification (``Y = P G_l`` a free variable); required
        for ``error_regions``.
    sliding_regions : sequence of Disc / Strip / Sector
        Pole regions for the sliding motion ``A11 + L^o A211`` (4.57)-(4.59).
    error_regions : sequence of Disc / Strip / Sector
        Pole regions for ``A - G_l C`` (4.62)-(4.64), with ``modified=True``.
    margin : float
        Strictness margin of the LMIs (notes: 1e-7 to 1e-8 reproduce the thesis).
    canonical : CanonicalForm, optional
        Use this canonical form (e.g. the thesis' printed matrices via
        :meth:`CanonicalForm.from_canonical`) instead of computing it.

    Returns
    -------
    SMODesign

    Raises
    ------
    DesignError
        Failed existence condition, infeasible LMIs, solver failure, or a
        solution that fails the numerical re-check.

    Example
    -------
    >>> A = np.array([[-2.0, -3.0], [1.0, 3.0]])
    >>> d = design_smo(A, [[0.0], [1.0]], [[0.0, 1.0]], W=np.eye(2), V=np.eye(1))
    >>> d.sliding_poles.real.round(4).tolist()
    [-2.0]
    """
    A, M, C, B, cf = _prepare(A, M, C, B, canonical)
    # 1. the weights W (canonical coordinates) and V
    W, V = _ch4_weights(cf, W, V, w_coordinates)
    if error_regions and not modified:
        raise DesignError("error_regions need the §4.8 modification: pass modified=True")
    # 2. the LMIs (4.39)/(4.60), (4.40) and the pole regions, in the structured P of (4.41)
    problem = _Ch4Problem(cf, W, V, modified, sliding_regions, error_regions)
    # 3. minimise trace(X); every LMI rebuilt in numpy from the solution and re-checked
    prob, lmi_eigs, wall, solver_time, used = _solve_verified(
        problem.build, problem.values, "chapter 4 sliding mode observer", margin)
    vals, Pn = problem.vals, problem.P
    # 4. the gains in the original coordinates (4.42)-(4.44), and the pole regions checked
    inj = vals[4] if modified else cf.C_c.T @ problem.Vinv
    rec = _finish(A, M, C, B, cf, Pn, inj)
    _check_pole_regions(rec, sliding_regions, error_regions)
    return SMODesign(A=A, B=B, M=M, C=C, canonical=cf, W=W, V=V, P_c=Pn, X_c=vals[3],
                     Y_c=vals[4], reconstruction=np.linalg.pinv(C @ M),
                     objective=float(np.trace(vals[3])), status=prob.status, solve_time=wall,
                     solver_time=solver_time, lmi_max_eig=lmi_eigs,
                     method="ch4-modified" if modified else "ch4", margin=used,
                     regions={"sliding": tuple(sliding_regions), "error": tuple(error_regions)},
                     **rec)


def _ch4_weights(cf, W, V, w_coordinates):
    """Step 1: the checked weights, W mapped to the canonical coordinates when given in the original ones."""
    n, p = cf.n, cf.p
    W = 0.08 * np.eye(n) if W is None else _check_weight("W", W, n)
    V = 0.2 * np.eye(p) if V is None else _check_weight("V", V, p)
    if w_coordinates == "original":
        W = cf.T0 @ W @ cf.T0.T
        W = 0.5 * (W + W.T)
    elif w_coordinates != "canonical":
        raise DesignError(f"w_coordinates must be 'canonical' or 'original', got {w_coordinates!r}")
    return W, V


class _Ch4Problem:
    """Step 2: the chapter 4 LMI problem; its ``build`` and ``values`` are the callbacks of the verified solve."""

    def __init__(self, cf, W, V, modified, sliding_regions, error_regions):
        n, p, q = cf.n, cf.p, cf.q
        k, pq = n - p, p - q
        self.cf, self.modified = cf, modified
        self.sliding_regions, self.error_regions = sliding_regions, error_regions
        self.Vinv, Winv = np.linalg.inv(V), np.linalg.inv(W)
        self.Winv = 0.5 * (Winv + Winv.T)
        self.P11 = cp.Variable((k, k), symmetric=True) if k else None
        self.P121 = cp.Variable((k, pq)) if k and pq else None
        self.P22 = cp.Variable((p, p), symmetric=True)
        self.X = cp.Variable((n, n), symmetric=True)
        self.Y = cp.Variable((n, p)) if modified else None
        self.vals = self.P = None

    def lmis(self, P11v, P121v, P22v, Xv, Yv):
        """The structured P (4.41) and the named LMI matrices, for cvxpy variables or numpy values alike."""
        cf, Vinv, Winv = self.cf, self.Vinv, self.Winv
        n, p, q = cf.n, cf.p, cf.q
        k, pq = n - p, p - q
        Ac, Cc = cf.A_c, cf.C_c
        I = np.eye(n)
        num = _is_num(P22v)
        if k:
            if pq:
                P12 = (np.hstack([P121v, np.zeros((k, q))]) if num
                       else cp.hstack([P121v, np.zeros((k, q))]))
            else:
                P12 = np.zeros((k, p))
            P = _bmat([[P11v, P12], [P12.T, P22v]])
        else:
            P = P22v
        PA = P @ Ac
        named = [("P>0", -P)]
        if self.modified:
            YC = Yv @ Cc
            named.append(("(4.60)", _bmat([[PA + PA.T - YC - YC.T, P, Yv],
                                           [P, -Winv, np.zeros((n, p))],
                                           [Yv.T, np.zeros((p, n)), -Vinv]])))
            PA0 = PA - YC
        else:
            named.append(("(4.39)", _bmat([[PA + PA.T - Cc.T @ Vinv @ Cc, P], [P, -Winv]])))
            PA0 = None
        named.append(("(4.40)", _bmat([[-P, I], [I, -Xv]])))
        for j, reg in enumerate(self.sliding_regions):
            if not k:
                raise DesignError("sliding_regions need n > p (there is no sliding motion design)")
            P1A11 = P11v @ cf.A11 + (P121v @ cf.A211 if pq else 0.0)
            for i, Lm in enumerate(region_lmis(reg, P11v, P1A11)):
                named.append((f"sliding {type(reg).__name__} {j}.{i}", Lm))
        for j, reg in enumerate(self.error_regions):
            for i, Lm in enumerate(region_lmis(reg, P, PA0)):
                named.append((f"error {type(reg).__name__} {j}.{i}", Lm))
        return P, named

    def build(self, margins):
        """The cvxpy problem min trace(X) with each LMI imposed as ``<= -margin I``."""
        _, named = self.lmis(self.P11, self.P121, self.P22, self.X, self.Y)
        ms = margins(len(named)) if callable(margins) else margins
        cons = [0.5 * (Lm + Lm.T) << -m * np.eye(Lm.shape[0]) for m, (_, Lm) in zip(ms, named)]
        return cp.Problem(cp.Minimize(cp.trace(self.X)), cons), named

    def values(self, _named):
        """The solved variables (symmetrised, X lifted onto P^{-1} if short of it) and the LMIs rebuilt from them."""
        n = self.cf.n
        vals = [None if v is None else np.asarray(v.value, dtype=float)
                for v in (self.P11, self.P121, self.P22, self.X, self.Y)]
        for i in (0, 2, 3):
            if vals[i] is not None:
                vals[i] = 0.5 * (vals[i] + vals[i].T)
        Pn, _ = self.lmis(*vals)
        # X is only the epigraph of trace(P^{-1}); when the solver's X falls short of
        # P^{-1} by rounding (large traces), lift it to P^{-1} + eps I so that (4.40) holds
        # verifiably; trace(X) changes by a relative 1e-6 at most.
        Pinv = np.linalg.inv(Pn)
        gap = np.linalg.eigvalsh(vals[3] - Pinv).min()
        eps = 1e-6 * np.linalg.norm(Pinv, 2)
        if gap < eps:
            vals[3] = vals[3] + (eps - gap) * np.eye(n)
        self.vals = vals
        self.P, named_num = self.lmis(*vals)
        return named_num


def _check_pole_regions(rec, sliding_regions, error_regions):
    """Step 4: the sliding and error poles of the recovered gains lie in their requested regions."""
    for reg in sliding_regions:
        if not in_region(rec["sliding_poles"], reg, 1e-6):
            raise DesignError(f"numerical check failed: sliding poles outside {reg}")
    for reg in error_regions:
        if not in_region(rec["error_poles"], reg, 1e-6):
            raise DesignError(f"numerical check failed: error poles outside {reg}")
