"""LMI building blocks of the sliding mode observer designs: pole regions, and a solve that is re-checked.

* :class:`Disc`, :class:`Strip`, :class:`Sector` and :func:`region_lmis`: the
  Chilali-Gahinet LMI regions (Tan's thesis (4.57)-(4.59), (4.62)-(4.64));
  :func:`in_region` checks eigenvalues against them.
* ``_solve_verified``: solve with Clarabel (or a chosen cvxpy solver), rebuild
  every LMI in numpy from the solution and check its largest eigenvalue,
  raising the strictness margins of violated LMIs and solving again if needed.

Example
-------
>>> import numpy as np
>>> in_region(np.array([-2.0 + 1.0j, -2.0 - 1.0j]), Disc(-2.0, 1.5))
True
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass

# One thread for Clarabel's rayon pool unless the user chose otherwise (read when the pool is first
# built, at the first solve).  The LMIs here are small, and with the default pool a process forked after
# a design (multiprocessing's default on Linux) deadlocks in its next design: the pool's threads do not
# survive the fork (tests/test_smo_cli.py::test_design_after_fork).
os.environ.setdefault("RAYON_NUM_THREADS", "1")

import cvxpy as cp  # noqa: E402
import numpy as np  # noqa: E402

from uav_fdi.errors import DesignError  # noqa: E402

__all__ = ["Disc", "Strip", "Sector", "region_lmis", "in_region"]


@dataclass(frozen=True)
class Disc:
    """Disc of centre ``(center, 0)`` and radius ``radius`` (LMIs (4.58)/(4.63)).

    Parameters
    ----------
    center : float
        Real coordinate of the disc's centre.
    radius : float
        Its radius.
    """

    center: float
    radius: float


@dataclass(frozen=True)
class Strip:
    """Vertical strip ``lower < Re(s) < upper``; either side may be infinite (4.59)/(4.64).

    Parameters
    ----------
    lower, upper : float
        Bounds of the real part; ``-inf`` / ``inf`` leave that side open.
    """

    lower: float = -np.inf
    upper: float = np.inf


@dataclass(frozen=True)
class Sector:
    """Conic sector with apex 0 about the negative real axis, half inner angle in degrees.

    Parameters
    ----------
    half_angle_deg : float
        Half the sector's inner angle, deg.
    """

    half_angle_deg: float


def _is_num(*xs):
    return all(isinstance(x, np.ndarray) for x in xs)


def _bmat(rows):
    flat = [b for r in rows for b in r]
    if _is_num(*flat):
        return np.block(rows)
    return cp.bmat(rows)


def _sym(Z):
    return Z + Z.T


def region_lmis(region, P, PA):
    """LMI matrices (each must be negative definite) placing eig(A) in a region.

    ``P`` is the Lyapunov matrix and ``PA`` the product ``P A`` (affine in the
    design variables); both may be numpy arrays or cvxpy expressions.

    Parameters
    ----------
    region : Disc, Strip or Sector
        The pole region.
    P : ndarray or cvxpy expression
        The Lyapunov matrix.
    PA : ndarray or cvxpy expression
        The product ``P A``.

    Example
    -------
    >>> P, A = np.eye(1), np.array([[-3.0]])
    >>> [float(np.linalg.eigvalsh(L).max()) for L in region_lmis(Strip(-5.0, -2.0), P, P @ A)]
    [-2.0, -4.0]
    """
    out = []
    if isinstance(region, Strip):
        if np.isfinite(region.upper):
            out.append(_sym(PA) - 2.0 * region.upper * P)
        if np.isfinite(region.lower):
            out.append(-_sym(PA) + 2.0 * region.lower * P)
    elif isinstance(region, Disc):
        out.append(_bmat([[-region.radius * P, PA - region.center * P],
                          [PA.T - region.center * P, -region.radius * P]]))
    elif isinstance(region, Sector):
        th = np.radians(region.half_angle_deg)
        s, c = np.sin(th), np.cos(th)
        out.append(_bmat([[s * _sym(PA), c * (PA - PA.T)],
                          [c * (PA.T - PA), s * _sym(PA)]]))
    else:
        raise DesignError(f"unknown pole region {region!r}: use Disc, Strip or Sector")
    return out


def in_region(eigs, region, tol=0.0):
    """Whether every eigenvalue lies in the region (closed up to ``tol``).

    Parameters
    ----------
    eigs : array_like
        The eigenvalues.
    region : Disc, Strip or Sector
        The pole region.
    tol : float
        How far outside the region's boundary an eigenvalue may lie.

    Example
    -------
    >>> in_region(np.array([-2.5 + 0.5j]), Disc(-2.0, 1.0))
    True
    """
    e = np.asarray(eigs, dtype=complex)
    if isinstance(region, Strip):
        return bool(np.all((e.real < region.upper + tol) & (e.real > region.lower - tol)))
    if isinstance(region, Disc):
        return bool(np.all(np.abs(e - region.center) < region.radius + tol))
    th = np.radians(region.half_angle_deg)
    return bool(np.all(np.abs(e.imag) * np.cos(th) <= -e.real * np.sin(th) + tol))


def _solve(prob, solver=None, solver_opts=None):
    """Solve with Clarabel (default) or ``solver`` (a cvxpy solver name) and its options."""
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            # "solution may be inaccurate": the solution is re-checked numerically anyway
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=cp.CLARABEL if solver is None else solver, **(solver_opts or {}))
    except cp.error.SolverError:
        pass                  # reported by _infeasible through status None
    wall = time.perf_counter() - t0
    st = getattr(prob, "solver_stats", None)
    return wall, (None if st is None else st.solve_time)


_FIX_CH4 = ("relax or remove the pole regions, loosen W/V, or check the existence conditions "
            "(rank(CM) = q, stable invariant zeros).")


def _infeasible(prob, what, fix=_FIX_CH4, solver=None):
    name = "Clarabel" if solver is None else str(solver)
    if prob.status is None:
        raise DesignError(
            f"the {what} LMIs are probably infeasible: {name} failed to converge. Fix: {fix}")
    raise DesignError(f"the {what} LMIs are infeasible ({name} status {prob.status!r}). Fix: {fix}")


def _max_eigs(named):
    """Largest eigenvalue of each named LMI matrix, evaluated in numpy."""
    out = {}
    for name, Lm in named:
        Lm = np.asarray(Lm, dtype=float)
        out[name] = float(np.linalg.eigvalsh(0.5 * (Lm + Lm.T)).max())
    return out


def _solve_verified(build, values, what, margin, retries=4, solver=None, solver_opts=None,
                    fix=_FIX_CH4):
    """Solve, rebuild every LMI in numpy from the solution and check it.

    ``build(margins) -> (problem, named_expressions)`` with one strictness
    margin per LMI; ``values(named) -> named numpy matrices`` from the solved
    variables.  The solver's feasibility tolerance is relative to the size of
    the solution, so on badly conditioned problems (e.g. a large optimal
    trace) the returned point can violate an active LMI by more than its
    margin.  Then the problem is solved again with the margins of the violated
    LMIs raised to ten times the violation (up to ``retries`` times); if the
    check still fails a DesignError is raised.
    """
    wall_total, margins = 0.0, None
    for attempt in range(retries + 1):
        prob, named = build(margins or (lambda k: [float(margin)] * k))
        if margins is None:
            margins = [float(margin)] * len(named)
        wall, solver_time = _solve(prob, solver, solver_opts)
        wall_total += wall
        if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            _infeasible(prob, what, fix, solver)
        eigs = _max_eigs(values(named))
        if max(eigs.values()) < 0:
            return prob, eigs, wall_total, solver_time, max(margins)
        margins = [max(10.0 * m, 10.0 * e) if e >= 0 else m
                   for m, e in zip(margins, eigs.values())]
    bad = {k: v for k, v in eigs.items() if not v < 0}
    raise DesignError(
        "the LMI solution fails the numerical check (largest eigenvalues "
        + ", ".join(f"{k}: {v:.3g}" for k, v in bad.items())
        + f") even with strictness margins up to {max(margins) / 10:.3g}. The problem is "
        "badly conditioned: rescale states/outputs, or choose larger W / smaller V.")
