"""Trim with a failed actuator held where it is: the flight conditions a reconfigured controller flies about.

:func:`~uav_fdi.linear.trim.trim` trims the split surfaces symmetrically.  After
a failure one actuator is held at a position (a surface stuck or hard over, the
throttle stuck) and the five others balance it, each on its own: the other half
of a split surface, collective ailerons for pitch, differential elevators for
roll, the rudder and sideslip for yaw.  That balance is underdetermined, so
:func:`trim_fixed` solves the trim equations as constraints and, among their
solutions, takes the one with the smallest deflections from the healthy trim
(each actuator scaled by its travel) and the least sideslip (``scipy.optimize``
SLSQP).  The flight is straight (no turn); the bank and sideslip are free, so that a stuck
rudder can be flown straight with the wings a little down.  The flight path is level,
or free (a glide, when the thrust is the failed actuator).

:func:`nearest_fixed_trim` tries airspeeds away from the requested one, nearest
first, when no trim exists there; :func:`best_glide` scans the straight trims at a
fixed throttle for the airspeed of the smallest flight-path angle in magnitude.

Example
-------
>>> import math
>>> from uav_fdi.dynamics.builtin import BuiltinBackend
>>> ft = trim_fixed(BuiltinBackend("aerosonde"), 25.0, 100.0, {1: math.radians(8.0)})
>>> ft.max_residual < 1e-6, round(math.degrees(ft.u[1]), 6)
(True, 8.0)
"""

from __future__ import annotations

import math

import numpy as np

from uav_fdi.dynamics.interface import flight_path_sine
from uav_fdi.errors import TrimError
from uav_fdi.lazy import lazy_module
from uav_fdi.linear.trim import TrimPoint, stall_speed_mps, trim, trim_residuals, validate_condition

so = lazy_module("scipy.optimize")

__all__ = ["trim_fixed", "nearest_fixed_trim", "best_glide", "flight_path_angle", "AUTHORITY_MARGIN", "TRIM_TOL",
           "MAX_TRIM_BANK_RAD"]

#: The healthy actuators may use this fraction of their travel in the trim; the rest is left for control.
AUTHORITY_MARGIN = 0.85
#: Largest bank of a straight trim (a stuck rudder is balanced by sideslip and bank).
MAX_TRIM_BANK_RAD = math.radians(20.0)
#: Largest residual (m/s^2, rad/s^2, m/s) a trim may keep.
TRIM_TOL = 1e-6


#: Unknowns ahead of the free actuators' positions.
_N_STATE = 4


def _vectors(z, V, Z, free, u_fixed):
    """X, U of the unknowns ``z = (alpha, theta, beta, phi, u[free]...)``: straight flight (no turn)."""
    alpha, theta, beta, phi = z[:_N_STATE]
    x = np.array([phi, theta, V, alpha, beta, 0.0, 0.0, 0.0, Z])
    u = u_fixed.copy()
    u[free] = z[_N_STATE:]
    return x, u


def trim_fixed(backend, airspeed_mps: float, altitude_m: float, fixed: dict, level: bool = True,
               authority: float = AUTHORITY_MARGIN) -> TrimPoint:
    """Straight trim with the actuators of ``fixed`` ({index: position, SI}) held.

    Parameters
    ----------
    backend
        A back-end with ``derivatives`` and ``body_accelerations`` (the
        built-in model: the design model of the reconfiguration).
    airspeed_mps, altitude_m : float
        Flight condition.
    fixed : dict
        Actuator index (in U) to its held position (throttle 0..1, surfaces rad).
    level : bool
        Level flight (zero climb rate); ``False`` leaves the flight path free
        (a glide, or a climb at a stuck high throttle).
    authority : float
        Fraction of each healthy actuator's travel the trim may use.

    Returns
    -------
    TrimPoint
        ``method`` is ``"fixed"``; ``psi_dot_rad_s`` is 0.

    Raises
    ------
    TrimError
        When no trim exists (the message names the actuators at their bounds).
    """
    validate_condition(airspeed_mps, altitude_m, 0.0)
    ac = backend.ac
    V, Z = float(airspeed_mps), -float(altitude_m)
    lo, hi = np.asarray(ac.u_min, float), np.asarray(ac.u_max, float)
    free = np.array([i for i in range(6) if i not in fixed])
    healthy = _healthy_trim(backend, V, altitude_m)
    u_fixed = np.zeros(6) if healthy is None else np.array(healthy.u, float)
    for i, v in fixed.items():
        u_fixed[int(i)] = float(v)
    u_ref = u_fixed[free].copy()
    span = (hi - lo)[free]
    mid, half = (hi + lo)[free] / 2, authority * (hi - lo)[free] / 2
    _, _, a_clmax = stall_speed_mps(ac, altitude_m, 0.0)
    lb = np.concatenate([[-0.3, -0.6, -0.5, -MAX_TRIM_BANK_RAD], mid - half])
    ub = np.concatenate([[a_clmax, 0.8, 0.5, MAX_TRIM_BANK_RAD], mid + half])

    def eqs(z):
        x, u = _vectors(z, V, Z, free, u_fixed)
        acc = backend.body_accelerations(x, u)
        return np.concatenate([acc, [backend.derivatives(x, u)[8]]]) if level else np.asarray(acc, float)

    def cost(z):
        return float(np.sum(((z[_N_STATE:] - u_ref) / span) ** 2) + (z[2] / 0.1) ** 2 + (z[3] / 0.1) ** 2)

    z0 = np.concatenate([[healthy.x[3], healthy.x[1], 0.0, 0.0] if healthy is not None else [0.05, 0.05, 0.0, 0.0],
                         u_ref])
    z0 = np.clip(z0, lb + 1e-9, ub - 1e-9)
    sol = so.minimize(cost, z0, method="SLSQP", bounds=list(zip(lb, ub)),
                      constraints=[{"type": "eq", "fun": eqs}], options={"maxiter": 200, "ftol": 1e-14})
    x, u = _vectors(sol.x, V, Z, free, u_fixed)
    res = trim_residuals(backend, x, u)
    if not level:
        res.pop("zdot_mps")
    worst = max(abs(v) for v in res.values())
    if worst > TRIM_TOL:
        from uav_fdi.aircraft.params import ACTUATOR_NAMES

        at = [ACTUATOR_NAMES[i] for k, i in enumerate(free)
              if math.isclose(sol.x[_N_STATE + k], lb[_N_STATE + k], abs_tol=1e-6)
              or math.isclose(sol.x[_N_STATE + k], ub[_N_STATE + k], abs_tol=1e-6)]
        held = ", ".join(f"{ACTUATOR_NAMES[i]} at {_user(i, v)}" for i, v in fixed.items())
        raise TrimError(f"no {'level' if level else 'straight'} trim at {V:g} m/s with {held} (largest residual "
                        f"{worst:.3g}{'; at their bounds: ' + ', '.join(at) if at else ''})")
    return TrimPoint(aircraft=ac.name, backend=backend.name, airspeed_mps=V, altitude_m=float(altitude_m),
                     bank_rad=0.0, x=x, u=u, psi_dot_rad_s=0.0, residual=res, method="fixed")


def _user(i, v):
    return f"{100 * v:.0f} %" if i == 0 else f"{math.degrees(v):+.1f} deg"


def _healthy_trim(backend, V, h):
    """The symmetric trim at ``V`` (the starting point and the reference deflections), or None."""
    try:
        return trim(backend, V, h, 0.0)
    except TrimError:
        return None


def nearest_fixed_trim(backend, airspeed_mps, altitude_m, fixed, airspeeds_mps, level=True):
    """:func:`trim_fixed` at ``airspeed_mps``, else at the nearest of ``airspeeds_mps`` that trims.

    Parameters
    ----------
    backend : Backend
        The dynamics back-end (:func:`~uav_fdi.linear.trim.make_backend`).
    airspeed_mps : float
        The airspeed asked for, m/s.
    altitude_m : float
        Altitude, m.
    fixed : dict
        ``{actuator index: position}`` (SI) of the actuators held.
    airspeeds_mps : sequence of float
        The airspeeds to fall back on, tried nearest first.
    level : bool
        Level flight (the healthy throttle trims it); False: the throttle is held too and the
        aircraft glides or climbs (:func:`trim_fixed`).

    Returns
    -------
    (TrimPoint, list of str)
        The trim, and one line per airspeed tried and failed (empty when the
        requested airspeed trims).

    Raises
    ------
    TrimError
        When none of them trims (the message lists every try).
    """
    tried = []
    for v in sorted({float(airspeed_mps), *map(float, airspeeds_mps)}, key=lambda s: (abs(s - airspeed_mps), s)):
        try:
            return trim_fixed(backend, v, altitude_m, fixed, level=level), tried
        except TrimError as e:
            tried.append(str(e))
    raise TrimError("no trim at any airspeed tried: " + "; ".join(tried))


def best_glide(backend, altitude_m, fixed, airspeeds_mps):
    """The straight trim with the smallest flight-path angle in magnitude over ``airspeeds_mps``.

    With the thrust short of level flight that is the best glide (the least
    steep descent); with the thrust in excess (a throttle stuck high) the
    shallowest climb.

    Parameters
    ----------
    backend : Backend
        The dynamics back-end (:func:`~uav_fdi.linear.trim.make_backend`).
    altitude_m : float
        Altitude, m.
    fixed : dict
        ``{actuator index: position}`` (SI) of the actuators held.
    airspeeds_mps : sequence of float
        The airspeeds to try.

    Returns
    -------
    (TrimPoint, float)
        The trim and its sink rate (m/s, positive down; negative in a climb).
    """
    best, tried = None, []
    for v in airspeeds_mps:
        try:
            tp = trim_fixed(backend, v, altitude_m, fixed, level=False)
        except TrimError as e:
            tried.append(str(e))
            continue
        if best is None or abs(flight_path_angle(tp.x)) < abs(flight_path_angle(best.x)):
            best = tp
    if best is None:
        raise TrimError("no straight trims: " + "; ".join(tried))
    return best, float(backend.derivatives(best.x, best.u)[8])


def flight_path_angle(x) -> float:
    """Flight-path angle (rad, up positive) of the state ``x`` in still air.

    Parameters
    ----------
    x : array_like (9,)
        The state ``[phi, theta, V, alpha, beta, p, q, r, Z]`` (SI).
    """
    phi, th, _, a, b = (float(v) for v in x[:5])
    return math.asin(max(-1.0, min(1.0, flight_path_sine(phi, th, a, b))))
