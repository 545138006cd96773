"""Tuning of the UIDFO's F_d and P_d (the x_d block of the observer).

Two methods (reference notes section 1.4 and 1.6):

* :func:`closed_form_tuning` (default): ``F_d = f I`` and
  ``P_d = Gamma3^T diag(f - lambda_i) Gamma3 / gamma``.  The eigenvalues of
  eq. (7) are exactly ``lambda_i`` and ``H(s) = diag((f - lambda_i)/(s - lambda_i))``,
  so ``H(0) = diag(1 - f/lambda_i)`` tends to I as ``f -> 0-``.
* :func:`fmincon_tuning`: the paper's method, minimising cost (10) over a
  diagonal ``F_d`` and a symmetric ``P_d`` under the constraints (F_d negative
  definite, P_d SPD, Q_d = -(P_d F_d + F_d^T P_d) SPD, each through leading
  principal minors) with :func:`scipy.optimize.minimize` (SLSQP by default).

Both return a :class:`TuningResult` with J, eigenvalue errors and H(0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uav_fdi.errors import DesignError, UserInputError
from uav_fdi.lazy import lazy_module

sla = lazy_module("scipy.linalg")
so = lazy_module("scipy.optimize")

__all__ = [
    "TuningResult",
    "closed_form_tuning",
    "fmincon_tuning",
    "tuning_cost",
    "error_block_eigenvalues",
    "H0_from_tuning",
    "desired_eigenvalues",
]


def desired_eigenvalues(bandwidth_rad_s, q):
    """Desired eigenvalues ``lambda_i = -w_i`` from one or q bandwidths.

    Parameters
    ----------
    bandwidth_rad_s : float or sequence of float
        Positive bandwidth(s) in rad/s, one for all channels or one per
        estimated input.
    q : int
        Number of estimated inputs.

    Returns
    -------
    ndarray
        q negative real eigenvalues.

    Example
    -------
    >>> desired_eigenvalues(1000.0, 3)
    array([-1000., -1000., -1000.])
    """
    w = np.atleast_1d(np.asarray(bandwidth_rad_s, dtype=float)).ravel()
    if w.size == 1:
        w = np.repeat(w, q)
    if w.size != q:
        raise UserInputError(
            f"bandwidth_rad_s: give one value or one per estimated input ({q}), got {w.size}")
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise UserInputError(
            f"bandwidth_rad_s must be positive and finite (rad/s), got {w.tolist()}")
    return -w


def error_block_eigenvalues(F_d, P_d, Gamma3, gamma=1.0):
    """Eigenvalues of eq. (7), ``F_d - gamma Gamma3^-1 Gamma3^-T P_d``.

    Parameters
    ----------
    F_d, P_d, Gamma3 : ndarray
        The tuning's free matrices (eqs. 6-7).
    gamma : float
        Weight of ``Gamma3^-1 Gamma3^-T P_d`` in eq. (7).

    Example
    -------
    >>> error_block_eigenvalues(-np.eye(1), 999 * np.eye(1), np.eye(1))
    array([-1000.+0.j])
    """
    G3i = np.linalg.inv(Gamma3)
    return sla.eigvals(F_d - gamma * G3i @ G3i.T @ P_d)


def H0_from_tuning(F_d, P_d, Gamma3, gamma=1.0):
    """H(0) of the UIDFO from F_d, P_d and Gamma3 (eq. 6, with gamma).

    Parameters
    ----------
    F_d, P_d, Gamma3 : ndarray
        The tuning's free matrices (eqs. 6-7).
    gamma : float
        Weight of ``Gamma3^-1 Gamma3^-T P_d`` in eq. (7).

    Example
    -------
    >>> float(H0_from_tuning(-np.eye(1), 999 * np.eye(1), np.eye(1))[0, 0])
    0.999
    """
    G3i = np.linalg.inv(Gamma3)
    K = gamma * G3i @ G3i.T @ P_d
    return Gamma3 @ K @ np.linalg.solve(K - F_d, G3i)


def tuning_cost(F_d, P_d, Gamma3, desired, gamma=1.0):
    """Cost (10): sum |Delta H_ij(0)|^2 + sum |lambda_dk - lambda_k|^2.

    Eigenvalues are paired with the desired ones by minimal total distance.

    Parameters
    ----------
    F_d, P_d, Gamma3 : ndarray
        The tuning's free matrices (eqs. 6-7).
    desired : array_like
        The desired eigenvalues.
    gamma : float
        Weight of ``Gamma3^-1 Gamma3^-T P_d`` in eq. (7).

    Returns
    -------
    (float, ndarray, ndarray)
        J, the obtained eigenvalues (paired with ``desired``) and H(0).

    Example
    -------
    >>> J, lam, H0 = tuning_cost(-np.eye(1), 999 * np.eye(1), np.eye(1), [-1000.0])
    >>> round(J, 12)
    1e-06
    """
    from uav_fdi.observers.functional.scb import match_eigenvalues

    H0 = H0_from_tuning(F_d, P_d, Gamma3, gamma)
    lam = error_block_eigenvalues(F_d, P_d, Gamma3, gamma)
    # linear_sum_assignment keeps the row order, so lam comes back aligned with desired
    _, lam = match_eigenvalues(np.asarray(desired, dtype=complex), lam)
    dH = H0 - np.eye(H0.shape[0])
    J = float(np.sum(np.abs(dH) ** 2) + np.sum(np.abs(np.asarray(desired) - lam) ** 2))
    return J, lam, H0


@dataclass
class TuningResult:
    """Result of a tuning of (F_d, P_d).

    Attributes
    ----------
    method : str
        ``"closed-form"`` or ``"fmincon"``.
    F_d, P_d : ndarray
        The tuned matrices.
    desired : ndarray
        Desired eigenvalues of eq. (7).
    eigenvalues : ndarray
        Obtained eigenvalues of eq. (7), paired with ``desired``.
    eigenvalue_errors : ndarray
        ``|eigenvalues - desired|``.
    H0 : ndarray
        H(0).
    J : float
        Cost (10).
    info : dict
        Solver details (success, message, iterations, f) where relevant.

    Example
    -------
    >>> r = closed_form_tuning(np.eye(2), 100.0)
    >>> r.method, np.round(r.H0.diagonal(), 6).tolist()
    ('closed-form', [0.9999, 0.9999])
    """

    method: str
    F_d: np.ndarray
    P_d: np.ndarray
    desired: np.ndarray
    eigenvalues: np.ndarray
    eigenvalue_errors: np.ndarray
    H0: np.ndarray
    J: float
    info: dict = field(default_factory=dict)


def _result(method, F_d, P_d, Gamma3, desired, gamma, info):
    J, lam, H0 = tuning_cost(F_d, P_d, Gamma3, desired, gamma)
    return TuningResult(method=method, F_d=F_d, P_d=P_d, desired=np.asarray(desired, float),
                        eigenvalues=lam, eigenvalue_errors=np.abs(lam - desired), H0=H0, J=J,
                        info=info)


def closed_form_tuning(Gamma3, bandwidth_rad_s, *, f=None, gamma=1.0):
    """Exact closed-form tuning with per-channel bandwidths.

    Parameters
    ----------
    Gamma3 : (q, q) array_like
        SCB input transformation.
    bandwidth_rad_s : float or sequence of float
        Bandwidth |lambda_i| of each estimated input channel (rad/s).
    f : float, optional
        Common eigenvalue of ``F_d = f I``; must satisfy ``max(lambda) < f < 0``.
        Default ``1e-4 max(lambda_i)`` so that ``H(0) = diag(1 - f/lambda_i)``
        has ``|H_ii(0) - 1| <= 1e-4`` (``||H(0) - I||_F < 1e-3`` for q <= 100).
        Smaller |f| only raises the step-6 scalar alpha, which enters no
        observer matrix.
    gamma : float, optional
        Observer gain gamma of eq. (4).

    Returns
    -------
    TuningResult

    Example
    -------
    >>> r = closed_form_tuning(np.eye(3), [1000.0, 1000.0, 10.0])
    >>> np.round(r.eigenvalues.real, 6).tolist()
    [-1000.0, -1000.0, -10.0]
    """
    Gamma3 = np.asarray(Gamma3, dtype=float)
    q = Gamma3.shape[0]
    lam = desired_eigenvalues(bandwidth_rad_s, q)
    if f is None:
        f = float(np.max(lam)) * 1e-4
    f = float(f)
    if not (f < 0):
        raise DesignError(f"closed-form tuning: f must be negative (F_d = f I Hurwitz), got {f}")
    if not np.all(lam < f):
        raise DesignError(
            f"closed-form tuning: every desired eigenvalue must be below f = {f} "
            f"(P_d SPD needs f > lambda_i), got {lam.tolist()}; choose |f| smaller")
    if not gamma > 0:
        raise UserInputError(f"gamma must be positive, got {gamma}")
    F_d = f * np.eye(q)
    P_d = Gamma3.T @ np.diag(f - lam) @ Gamma3 / gamma
    P_d = 0.5 * (P_d + P_d.T)
    return _result("closed-form", F_d, P_d, Gamma3, lam, gamma, {"f": f})


def _fmincon_congruent(Gamma3, lam, w, gamma, x0, method, maxiter, minor_margin, cost_scale):
    q = Gamma3.shape[0]
    il = np.tril_indices(q)
    diag_pos = np.array([k for k, (i, j) in enumerate(zip(*il)) if i == j])
    G3i = np.linalg.inv(Gamma3)

    def unpack(x):
        F_d = -w * np.diag(np.exp(x[:q]))
        v = np.array(x[q:], dtype=float)
        v[diag_pos] = np.exp(v[diag_pos])
        L = np.zeros((q, q))
        L[il] = v
        M = w * (L @ L.T)
        return F_d, Gamma3.T @ M @ Gamma3, M

    def cost(x):
        F_d, P_d, _ = unpack(x)
        try:
            J, _, _ = tuning_cost(F_d, P_d, Gamma3, lam, gamma)
        except (np.linalg.LinAlgError, ValueError):
            return 1e12
        return J * cost_scale

    def cons(x):
        F_d, _, M = unpack(x)
        A_ = Gamma3 @ F_d @ G3i
        Qt = -(M @ A_ + A_.T @ M) / w**2  # Gamma3^-T Q_d Gamma3^-1
        return sla.eigvalsh(0.5 * (Qt + Qt.T)) - minor_margin

    if x0 is None:  # generic start: F_d = -0.1 w I, M = I (not the closed form)
        v = np.zeros(len(il[0]))
        x0 = np.concatenate([np.log(0.1) * np.ones(q), v])
    x0 = np.asarray(x0, dtype=float)
    # exponents bounded so that exp() stays finite: |F_d| and diag(L) within 1e-13..150 w
    bounds = [(-30.0, 5.0)] * q + [(-30.0, 5.0) if k in set(diag_pos) else (None, None)
                                   for k in range(len(il[0]))]
    if method == "SLSQP":
        res = so.minimize(cost, x0, method="SLSQP", bounds=bounds, constraints=[{"type": "ineq", "fun": cons}],
                       options={"maxiter": maxiter, "ftol": 1e-16})
    else:
        from scipy.optimize import NonlinearConstraint
        res = so.minimize(cost, x0, method="trust-constr", bounds=bounds,
                       constraints=[NonlinearConstraint(cons, 0.0, np.inf)], options={"maxiter": maxiter})
    F_d, P_d, _ = unpack(res.x)
    P_d = 0.5 * (P_d + P_d.T)
    Q_d = -(P_d @ F_d + F_d.T @ P_d)
    if np.min(sla.eigvalsh(P_d)) <= 0 or np.min(sla.eigvalsh(0.5 * (Q_d + Q_d.T))) <= 0:
        raise DesignError(
            "fmincon-style tuning ended outside the constraints (P_d > 0, Q_d > 0): "
            f"{res.message}; use the closed-form tuning or another x0")
    return _result("fmincon", F_d, P_d, Gamma3, lam, gamma,
                   {"success": bool(res.success), "message": str(res.message),
                    "nit": int(getattr(res, "nit", 0)), "x": res.x.tolist(), "solver": method,
                    "parametrization": "congruent"})


def _leading_minors(M):
    return np.array([np.linalg.det(M[:k, :k]) for k in range(1, M.shape[0] + 1)])


def fmincon_tuning(Gamma3, bandwidth_rad_s, *, gamma=1.0, x0=None, method="SLSQP",
                   maxiter=2000, minor_margin=1e-9, cost_scale=None, parametrization="congruent"):
    """The paper's tuning: minimise cost (10) under the Sylvester-minor constraints.

    Decision variables are the q diagonal entries of F_d and the
    q(q+1)/2 entries of a symmetric P_d (the paper leaves P_d unsymmetric,
    but Sylvester's minor test is only valid for symmetric matrices).
    Variables are scaled by the largest bandwidth.  The printed constraint
    "P_d F_d^T + F_d P_d SPD" cannot hold for F_d < 0; the Lyapunov form
    ``Q_d = -(P_d F_d + F_d^T P_d)`` SPD is used instead (notes 1.4).

    Parameters
    ----------
    Gamma3 : (q, q) array_like
        SCB input transformation.
    bandwidth_rad_s : float or sequence of float
        Desired |lambda| per channel (rad/s).
    gamma : float, optional
        Observer gain gamma.
    x0 : ndarray, optional
        Initial point in scaled variables ``[diag(F_d)/w, triu(P_d)/w]``,
        ``w = max|lambda_d|``.  Default: ``F_d = -0.1 w I`` and ``P_d = c w I``
        with c chosen so that ``trace(Gamma3^-1 Gamma3^-T P_d) = q w`` (a
        generic start that does not use the structure of Gamma3).
    method : {"SLSQP", "trust-constr"}
        scipy.optimize.minimize method.
    maxiter : int
        Iteration limit.
    minor_margin : float
        Minors must exceed this (scaled) margin.
    cost_scale : float, optional
        The solver minimises ``cost_scale * J``; default ``1/w^2`` for the
        ``"paper"`` parametrisation, ``100/w^2`` for ``"congruent"``.
    parametrization : {"congruent", "paper"}
        ``"paper"``: the entries of F_d and P_d themselves, constraints by
        leading minors, as the paper.  Badly conditioned when Gamma3 is (on the
        aircraft its entries span 1e-5..0.3), so SLSQP stops far from the
        optimum.  ``"congruent"`` (default): the same cost and constraints over
        ``F_d = -w diag(exp(t))`` and ``P_d = Gamma3^T L L^T Gamma3`` with ``L``
        lower triangular with positive (exponential) diagonal, so F_d < 0 and
        P_d > 0 hold by construction and only Q_d > 0 is a constraint (checked
        through ``Gamma3^-T Q_d Gamma3^-1``, congruent to Q_d).  Every SPD P_d
        is reachable, so the problem is the paper's, in better coordinates.

    Returns
    -------
    TuningResult
        ``info`` holds success, message, nit and the scaled solution.

    Example
    -------
    >>> r = fmincon_tuning(np.eye(1), 100.0)
    >>> bool(r.eigenvalue_errors[0] < 1.0)
    True
    """
    Gamma3 = np.asarray(Gamma3, dtype=float)
    q = Gamma3.shape[0]
    lam = desired_eigenvalues(bandwidth_rad_s, q)
    if method not in ("SLSQP", "trust-constr"):
        raise UserInputError(f"method must be 'SLSQP' or 'trust-constr', got {method!r}")
    w = float(np.max(np.abs(lam)))
    iu = np.triu_indices(q)
    if parametrization not in ("congruent", "paper"):
        raise UserInputError(f"parametrization must be 'congruent' or 'paper', got {parametrization!r}")
    if parametrization == "congruent":
        # 100 / w^2: found by a scan (1e-2..1e-6 at w = 1000) to let SLSQP's line search work
        return _fmincon_congruent(Gamma3, lam, w, gamma, x0, method, maxiter, minor_margin,
                                  100.0 / w**2 if cost_scale is None else cost_scale)

    def unpack(x):
        F_d = np.diag(x[:q]) * w
        Pu = np.zeros((q, q))
        Pu[iu] = x[q:]
        P_d = (Pu + Pu.T - np.diag(np.diag(Pu))) * w
        return F_d, P_d

    def cost(x):
        F_d, P_d = unpack(x)
        try:
            J, _, _ = tuning_cost(F_d, P_d, Gamma3, lam, gamma)
        except np.linalg.LinAlgError:
            return 1e12
        return J * cost_scale

    def cons(x):
        F_d, P_d = unpack(x)
        Q_d = -(P_d @ F_d + F_d.T @ P_d)
        return np.concatenate([_leading_minors(-F_d / w), _leading_minors(P_d / w),
                               _leading_minors(Q_d / w ** 2)]) - minor_margin

    if cost_scale is None:
        cost_scale = 1.0 / w ** 2
    if x0 is None:
        G3i = np.linalg.inv(Gamma3)
        c = q / np.trace(G3i @ G3i.T)
        x0 = np.concatenate([-0.1 * np.ones(q), (c * np.eye(q))[iu]])
    x0 = np.asarray(x0, dtype=float)
    constraint = {"type": "ineq", "fun": cons}
    if method == "SLSQP":
        res = so.minimize(cost, x0, method="SLSQP", constraints=[constraint],
                       options={"maxiter": maxiter, "ftol": 1e-14})
    else:
        from scipy.optimize import NonlinearConstraint
        res = so.minimize(cost, x0, method="trust-constr",
                       constraints=[NonlinearConstraint(cons, 0.0, np.inf)],
                       options={"maxiter": maxiter})
    F_d, P_d = unpack(res.x)
    Q_d = -(P_d @ F_d + F_d.T @ P_d)
    if (np.max(np.diag(F_d)) >= 0 or np.min(sla.eigvalsh(P_d)) <= 0
            or np.min(sla.eigvalsh(0.5 * (Q_d + Q_d.T))) <= 0):
        raise DesignError(
            "fmincon-style tuning ended outside the constraints (F_d < 0, P_d > 0, Q_d > 0): "
            f"{res.message}; use the closed-form tuning or another x0")
    return _result("fmincon", F_d, P_d, Gamma3, lam, gamma,
                   {"success": bool(res.success), "message": str(res.message),
                    "nit": int(getattr(res, "nit", 0)), "x": res.x.tolist(),
                    "solver": method})
