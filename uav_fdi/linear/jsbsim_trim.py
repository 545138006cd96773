"""Trim the JSBSim back-end with JSBSim's own FGTrim, polished by least squares.

1. FGTrim: ``do_trim(FULL)`` for straight-and-level flight, ``do_trim(TURN)``
   with ``ic/phi-rad`` for a level turn.  FGTrim drives the standard commands
   (``fcs/throttle-cmd-norm``, ``fcs/pitch-trim-cmd-norm``,
   ``fcs/aileron-cmd-norm``, ``fcs/rudder-cmd-norm``), which the generated FCS
   maps onto the split surfaces symmetrically (elevator_right = elevator_left,
   aileron_right = -aileron_left).
2. The resulting X, U are polished by :func:`scipy.optimize.least_squares`
   on the back-end's :meth:`derivatives` (same unknowns as the built-in
   trimmer: alpha, theta, turn rate, throttle, elevator, aileron, rudder;
   sideslip 0, level path).  If FGTrim fails, the least squares starts from a
   generic guess instead (the fallback).

Residual accelerations (m/s^2, rad/s^2) are reported for FGTrim's point and
for the returned one.

Example
-------
>>> from uav_fdi.dynamics.jsbsim_backend import JSBSimBackend
>>> x, u, info = trim_jsbsim(JSBSimBackend(), 25.0, 100.0)
>>> info["method"], info["max_residual"] < 1e-6
('fgtrim+least_squares', True)
"""

from __future__ import annotations

import math

import jsbsim
import numpy as np
from scipy.optimize import least_squares

from uav_fdi.dynamics.atmosphere import G0
from uav_fdi.errors import TrimError
from uav_fdi.linear.trim import RESIDUAL_NAMES, stall_speed_mps, trim_vectors, validate_condition

__all__ = ["trim_jsbsim"]

_TOL = 1e-6


def _residuals(backend, x, u) -> dict:
    acc = backend.body_accelerations(x, u)
    res = dict(zip(RESIDUAL_NAMES, map(float, acc)))
    res["zdot_mps"] = float(backend.derivatives(x, u)[8])
    return res


def _fgtrim(backend, V, h, phi):
    """Run FGTrim; return (x, u, psi_dot) or raise jsbsim.TrimFailureError / JSBSimError."""
    fdm = backend.fdm
    backend._quiet()
    for a in backend.ac.actuators:
        backend.clear_actuator_fault(a.name)
    x0 = np.array([phi, 0.05, V, 0.05, 0.0, 0.0, 0.0, 0.0, -h])
    u0 = np.array([0.3, 0, 0, 0, 0, 0])
    backend.reset(x0, u0)
    backend._write_commands(np.zeros(6))
    fdm["fcs/throttle-cmd-norm"] = 0.3
    fdm["ic/gamma-rad"] = 0.0
    fdm["ic/phi-rad"] = phi
    turb = fdm["atmosphere/turb-type"]
    fdm["atmosphere/turb-type"] = 0
    try:
        backend._run_ic()
        fdm.do_trim(jsbsim.TrimMode.FULL if phi == 0.0 else jsbsim.TrimMode.TURN)
    finally:
        fdm["atmosphere/turb-type"] = turb
    x = backend.state()
    x[8] = -h
    u = backend.actuator_positions()
    psi_dot = float(fdm["velocities/psidot-rad_sec"])
    return x, u, psi_dot


def trim_jsbsim(backend, airspeed_mps: float, altitude_m: float, bank_rad: float = 0.0):
    """Trim a :class:`~uav_fdi.dynamics.jsbsim_backend.JSBSimBackend`.

    Returns
    -------
    x : ndarray (9,)
    u : ndarray (6,)
    info : dict
        ``method`` ("fgtrim+least_squares" or "least_squares" when FGTrim
        failed), ``residual`` (dict, SI) and ``max_residual`` of the returned
        point, ``fgtrim_residual`` of FGTrim's own point (or None),
        ``fgtrim_error`` (FGTrim's message when it failed), ``psi_dot_rad_s``,
        ``stall_speed_mps``.  The back-end is left reset to the trim.

    Raises
    ------
    TrimError
        No trim exists (below stall, or a control at its limit).
    """
    validate_condition(airspeed_mps, altitude_m, bank_rad)
    ac = backend.ac
    V, h, phi = float(airspeed_mps), float(altitude_m), float(bank_rad)
    v_stall, cl_max, _ = stall_speed_mps(ac, h, phi)
    where = f"airspeed_mps={V:g}, altitude_m={h:g}, bank {math.degrees(phi):g} deg"
    if V < v_stall:
        raise TrimError(
            f"{where}: no trim found \u2014 below the stall speed (about {v_stall:.1f} m/s at {h:g} m, "
            f"CL_max {cl_max:.2f}); choose an airspeed above {1.2 * v_stall:.1f} m/s"
        )
    info = {"stall_speed_mps": v_stall, "fgtrim_residual": None, "fgtrim_error": None}
    lo, hi = ac.u_min, ac.u_max
    ail = min(-lo[1], hi[1], -lo[2], hi[2])
    lb = [-0.3, -0.6, -2.0, lo[0], max(lo[3], lo[4]), -ail, lo[5]]
    ub = [0.45, 0.8, 2.0, hi[0], min(hi[3], hi[4]), ail, hi[5]]
    try:
        x, u, psi_dot = _fgtrim(backend, V, h, phi)
        info["fgtrim_residual"] = _residuals(backend, x, u)
        z0 = np.array([x[3], x[1], psi_dot, u[0], 0.5 * (u[3] + u[4]), 0.5 * (u[2] - u[1]), u[5]])
        method = "fgtrim+least_squares"
    except (jsbsim.BaseError, RuntimeError) as exc:
        info["fgtrim_error"] = str(exc).strip() or type(exc).__name__
        z0 = np.array([0.05, 0.05, G0 * math.tan(phi) / V, 0.3, 0.0, 0.0, 0.0])
        method = "least_squares"
    z0 = np.clip(z0, np.array(lb) + 1e-9, np.array(ub) - 1e-9)

    def fun(z):
        xx, uu = trim_vectors(z, V, -h, phi)
        acc = backend.body_accelerations(xx, uu)
        dx = backend.x_derivatives(xx, acc)
        return np.concatenate([acc, [dx[8]]])

    sol = least_squares(fun, z0, bounds=(lb, ub), xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=400)
    x, u = trim_vectors(sol.x, V, -h, phi)
    res = _residuals(backend, x, u)
    worst = max(abs(v) for v in res.values())
    if worst > _TOL:
        limits = [n for n, val, l_, u_ in zip(("throttle", "elevator", "aileron", "rudder"), sol.x[3:], lb[3:], ub[3:])
                  if math.isclose(val, l_, abs_tol=1e-6) or math.isclose(val, u_, abs_tol=1e-6)]
        why = f"{', '.join(limits)} at its limit" if limits else "the solver did not converge"
        raise TrimError(
            f"{where}: no trim found (largest residual {worst:.3g}; {why}"
            + (f"; FGTrim: {info['fgtrim_error'].splitlines()[0]}" if info["fgtrim_error"] else "")
            + f"); the stall speed is about {v_stall:.1f} m/s"
        )
    backend.reset(x, u)
    info.update(method=method, residual=res, max_residual=worst, psi_dot_rad_s=float(sol.x[2]))
    return x, u, info
