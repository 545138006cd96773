"""Trim the JSBSim back-end with JSBSim's own FGTrim, polished by least squares.

1. FGTrim: ``do_trim(FULL)`` for straight-and-level flight, ``do_trim(TURN)``
   with ``ic/phi-rad`` for a level turn.  FGTrim drives the standard commands
   (``fcs/throttle-cmd-norm``, ``fcs/pitch-trim-cmd-norm``,
   ``fcs/aileron-cmd-norm``, ``fcs/rudder-cmd-norm``), which the generated FCS
   maps onto the split surfaces symmetrically (elevator_right = elevator_left,
   aileron_right = -aileron_left).
2. The resulting X, U are polished by the package's own trimmer
   (:func:`uav_fdi.linear.trim.trim`, started from FGTrim's point: alpha,
   theta, turn rate, throttle, elevator, aileron, rudder; sideslip 0, level
   path).  If FGTrim fails, the trimmer starts from its generic guess (the
   fallback).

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

import jsbsim
import numpy as np

from uav_fdi.errors import TrimError
from uav_fdi.linear.trim import stall_speed_mps, trim, trim_residuals, validate_condition

__all__ = ["trim_jsbsim"]


def _fgtrim(backend, V, h, phi):
    """Run FGTrim; return (x, u, psi_dot) or raise jsbsim.TrimFailureError / JSBSimError."""
    backend._quiet()
    x0 = np.array([phi, 0.05, V, 0.05, 0.0, 0.0, 0.0, 0.0, -h])
    u0 = np.array([0.3, 0, 0, 0, 0, 0])
    backend.reset(x0, u0)  # a fresh FGFDMExec: no actuator fault survives it
    fdm = backend.fdm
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

    Parameters
    ----------
    backend : JSBSimBackend
        The back-end to trim.
    airspeed_mps : float
        True airspeed, m/s.
    altitude_m : float
        Altitude, m.
    bank_rad : float
        Bank angle of a steady level turn, rad (0: straight).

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
    V, h, phi = float(airspeed_mps), float(altitude_m), float(bank_rad)
    info = {"stall_speed_mps": stall_speed_mps(backend.ac, h, phi)[0], "fgtrim_residual": None,
            "fgtrim_error": None}
    z0 = None
    method = "least_squares"
    try:
        x, u, psi_dot = _fgtrim(backend, V, h, phi)
        info["fgtrim_residual"] = trim_residuals(backend, x, u)
        z0 = np.array([x[3], x[1], psi_dot, u[0], 0.5 * (u[3] + u[4]), 0.5 * (u[2] - u[1]), u[5]])
        method = "fgtrim+least_squares"
    except (jsbsim.BaseError, RuntimeError) as exc:
        info["fgtrim_error"] = str(exc).strip() or type(exc).__name__
    try:
        tp = trim(backend, V, h, phi, z0=z0, method=method)
    except TrimError as exc:
        note = f" (FGTrim: {info['fgtrim_error'].splitlines()[0]})" if info["fgtrim_error"] else ""
        raise TrimError(f"{exc}{note}") from None
    x, u, res = tp.x, tp.u, tp.residual
    backend.reset(x, u)
    info.update(method=method, residual=res, max_residual=tp.max_residual, psi_dot_rad_s=tp.psi_dot_rad_s)
    return x, u, info
