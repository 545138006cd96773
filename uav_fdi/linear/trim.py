"""Trim: straight-and-level flight and steady level turns, on either back-end.

The package's own trimmer solves the state derivatives for zero with
:func:`scipy.optimize.least_squares`, on any back-end that offers
``derivatives(x, u)`` and ``body_accelerations(x, u)``.  Unknowns: angle of
attack, pitch angle, turn rate, throttle, symmetric elevator, antisymmetric
aileron and rudder; sideslip is zero (coordinated flight) and the flight path
is level.  The split surfaces trim symmetrically: ``elevator_right =
elevator_left`` and ``aileron_right = -aileron_left``.  JSBSim is trimmed with
its own FGTrim first (:mod:`uav_fdi.linear.jsbsim_trim`), this trimmer being
the fallback.

Example
-------
>>> from uav_fdi.dynamics.builtin import BuiltinBackend
>>> tp = trim(BuiltinBackend("aerosonde"), airspeed_mps=25.0, altitude_m=100.0)
>>> tp.max_residual < 1e-6
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uav_fdi import defaults
from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.dynamics.aero import lift_coefficient
from uav_fdi.dynamics.atmosphere import G0, isa_density
from uav_fdi.errors import TrimError, UserInputError
from uav_fdi.validation import MAX_AIRSPEED_MPS
from uav_fdi.lazy import lazy_module

so = lazy_module("scipy.optimize")

__all__ = ["TrimPoint", "trim", "validate_condition", "surface_vector", "stall_speed_mps", "make_backend", "trim_vectors", "trim_residuals", "RESIDUAL_NAMES"]

RESIDUAL_NAMES = ("udot_mps2", "vdot_mps2", "wdot_mps2", "pdot_rads2", "qdot_rads2", "rdot_rads2")


@dataclass
class TrimPoint:
    """A trimmed flight condition: X, U and how well the trim was met.

    Parameters
    ----------
    aircraft : str
        The aircraft's name.
    backend : str
        The back-end that was trimmed.
    airspeed_mps : float
        True airspeed, m/s.
    altitude_m : float
        Altitude, m.
    bank_rad : float
        Bank angle, rad.
    x : ndarray (9,)
        The trimmed state.
    u : ndarray (6,)
        The trimmed input.
    psi_dot_rad_s : float
        Turn rate, rad/s (0 in straight flight).
    residual : dict
        Residual accelerations and climb rate at the trim (:func:`trim_residuals`).
    method : str
        How the trim was found, e.g. ``"least_squares"``.
    """

    aircraft: str
    backend: str
    airspeed_mps: float
    altitude_m: float
    bank_rad: float
    x: np.ndarray
    u: np.ndarray
    psi_dot_rad_s: float
    residual: dict = field(default_factory=dict)
    method: str = "least_squares"

    @property
    def max_residual(self) -> float:
        return max(abs(v) for v in self.residual.values())


def validate_condition(airspeed_mps, altitude_m, bank_rad=0.0) -> None:
    """Check a requested flight condition at the boundary.

    Parameters
    ----------
    airspeed_mps : float
        True airspeed, m/s.
    altitude_m : float
        Altitude, m.
    bank_rad : float
        Bank angle, rad.
    """
    for name, v in (("airspeed_mps", airspeed_mps), ("altitude_m", altitude_m), ("bank", bank_rad)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise UserInputError(f"{name}: expected a finite number, got {v!r}")
    if airspeed_mps <= 0:
        raise UserInputError(f"airspeed_mps: must be positive, got {airspeed_mps}; give the true airspeed in m/s")
    if airspeed_mps > MAX_AIRSPEED_MPS:
        raise UserInputError(f"airspeed_mps: {airspeed_mps:g} m/s is out of range; allowed: (0, {MAX_AIRSPEED_MPS:g}] "
                             "m/s (Mach 0.3, the limit of the incompressible aerodynamic model)")
    if not 0.0 <= altitude_m <= 10000.0:
        raise UserInputError(f"altitude_m: {altitude_m} is outside 0..10000 m (the atmosphere model's range)")
    if abs(bank_rad) >= math.radians(70.0):
        raise UserInputError(f"bank: |{math.degrees(bank_rad):.1f}| deg is too steep; give a bank below 70 deg")


def _trim_advice(V, v_stall, throttle, throttle_max) -> str:
    """What to change when no trim exists: a higher airspeed near stall, a lower one at full throttle."""
    if V < v_stall * 1.2:
        return f"choose an airspeed above {v_stall * 1.2:.1f} m/s"
    if math.isclose(throttle, throttle_max, abs_tol=1e-9):
        return f"{V:g} m/s needs more thrust than the engine gives; choose a lower airspeed (or a smaller bank)"
    return "choose another airspeed or a smaller bank angle"


def surface_vector(throttle, elevator, aileron, rudder) -> np.ndarray:
    """Six-actuator vector from symmetric trim controls (aileron: positive rolls right).

    Parameters
    ----------
    throttle : float
        Throttle fraction 0..1.
    elevator : float
        Both elevator halves, rad.
    aileron : float
        Aileron deflection, rad: the right one trailing edge up by it, the left one down (positive rolls
        right).
    rudder : float
        Rudder, rad.
    """
    return np.array([throttle, -aileron, aileron, elevator, elevator, rudder], dtype=float)


def stall_speed_mps(ac, altitude_m: float, bank_rad: float = 0.0) -> tuple[float, float, float]:
    """(stall speed, CL_max, alpha at CL_max) of the static lift curve, level flight.

    Parameters
    ----------
    ac : AircraftParams
        The aircraft.
    altitude_m : float
        Altitude, m.
    bank_rad : float
        Bank angle, rad (the load factor raises the stall speed).
    """
    a = np.linspace(0.0, 0.8, 8001)
    cl = lift_coefficient(a, ac.aero)
    k = int(np.argmax(cl))
    rho = float(isa_density(altitude_m))
    n_load = 1.0 / math.cos(bank_rad)
    v = math.sqrt(2.0 * ac.mass_kg * G0 * n_load / (rho * ac.wing_area_m2 * cl[k]))
    return v, float(cl[k]), float(a[k])


def trim_residuals(backend, x, u) -> dict:
    """Residual body accelerations (m/s^2, rad/s^2) and climb rate of a trim candidate.

    Parameters
    ----------
    backend : Backend
        The dynamics back-end.
    x : array_like (9,)
        The candidate state.
    u : array_like (6,)
        The candidate input.
    """
    res = dict(zip(RESIDUAL_NAMES, map(float, backend.body_accelerations(x, u))))
    res["zdot_mps"] = float(backend.derivatives(x, u)[8])
    return res


def trim_vectors(z, V, Z, phi):
    """X and U of the trim unknowns z = (alpha, theta, turn rate, throttle, elevator, aileron, rudder).

    Parameters
    ----------
    z : array_like (7,)
        The trim unknowns.
    V : float
        True airspeed, m/s.
    Z : float
        Down position, m (``-altitude``).
    phi : float
        Bank angle, rad.
    """
    alpha, theta, psi_dot, dt, de, da, dr = z
    p = -psi_dot * math.sin(theta)
    q = psi_dot * math.sin(phi) * math.cos(theta)
    r = psi_dot * math.cos(phi) * math.cos(theta)
    x = np.array([phi, theta, V, alpha, 0.0, p, q, r, Z])
    return x, surface_vector(dt, de, da, dr)


def trim(backend, airspeed_mps: float, altitude_m: float, bank_rad: float = 0.0, z0=None,
         method: str = "least_squares") -> TrimPoint:
    """Trim ``backend`` at an airspeed, altitude and bank angle (level flight).

    ``z0`` is an optional initial guess of the unknowns (alpha, theta, turn
    rate, throttle, elevator, aileron, rudder), e.g. from JSBSim's FGTrim;
    ``method`` labels the result.

    Parameters
    ----------
    backend : Backend
        The dynamics back-end (:func:`make_backend`).
    airspeed_mps : float
        True airspeed, m/s.
    altitude_m : float
        Altitude, m.
    bank_rad : float
        Bank angle of a steady level turn, rad (0: straight).
    z0 : array_like (7,), optional
        Initial guess of the unknowns.
    method : str
        The label of the result's ``method``.

    Raises
    ------
    TrimError
        When no trim exists within the actuator limits and below stall (the
        message says which limit and the stall speed).
    """
    validate_condition(airspeed_mps, altitude_m, bank_rad)
    ac = backend.ac
    V, Z, phi = float(airspeed_mps), -float(altitude_m), float(bank_rad)
    v_stall, cl_max, a_clmax = stall_speed_mps(ac, altitude_m, bank_rad)
    lo, hi = ac.u_min, ac.u_max
    ail_lim = min(-lo[1], hi[1], -lo[2], hi[2])
    elev_lo, elev_hi = max(lo[3], lo[4]), min(hi[3], hi[4])

    def residual(z):
        x, u = trim_vectors(z, V, Z, phi)
        acc = backend.body_accelerations(x, u)
        zdot = backend.derivatives(x, u)[8]
        return np.concatenate([acc, [zdot]])

    lb = [-0.3, -0.6, -2.0, lo[0], elev_lo, -ail_lim, lo[5]]
    ub = [a_clmax, 0.8, 2.0, hi[0], elev_hi, ail_lim, hi[5]]
    if z0 is None:
        z0 = np.array([0.05, 0.05, G0 * math.tan(phi) / V, 0.3, 0.0, 0.0, 0.0])
    z0 = np.clip(np.asarray(z0, float), np.array(lb) + 1e-9, np.array(ub) - 1e-9)
    sol = so.least_squares(residual, z0, bounds=(lb, ub), xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    x, u = trim_vectors(sol.x, V, Z, phi)
    res = trim_residuals(backend, x, u)
    worst = max(abs(v) for v in res.values())
    if worst > 1e-6:
        why = []
        if V < v_stall * 1.001:
            why.append(
                f"{V:g} m/s is below the stall speed of about {v_stall:.1f} m/s at {altitude_m:g} m "
                f"(CL_max {cl_max:.2f})"
            )
        names = ["alpha", "theta", "turn rate", *ACTUATOR_NAMES[:1], "elevator", "aileron", "rudder"]
        for name, val, l_, u_ in zip(names, sol.x, lb, ub):
            if name in ("throttle", "elevator", "aileron", "rudder") and (
                math.isclose(val, l_, abs_tol=1e-9) or math.isclose(val, u_, abs_tol=1e-9)
            ):
                why.append(f"{name} is at its limit ({val:.3f})")
        raise TrimError(
            f"no trim at airspeed_mps={V:g}, altitude_m={altitude_m:g}, bank {math.degrees(phi):g} deg "
            f"(largest residual {worst:.3g}): " + ("; ".join(why) or "the solver did not converge")
            + "; " + _trim_advice(V, v_stall, sol.x[3], hi[0])
        )
    return TrimPoint(
        aircraft=ac.name,
        backend=backend.name,
        airspeed_mps=V,
        altitude_m=float(altitude_m),
        bank_rad=phi,
        x=x,
        u=u,
        psi_dot_rad_s=float(sol.x[2]),
        residual=res,
        method=method,
    )


def make_backend(name: str, aircraft="aerosonde", rate_hz: float = defaults.RATE_HZ, **kw):
    """Construct a back-end by name ("builtin" or "jsbsim").

    Parameters
    ----------
    name : str
        ``"builtin"`` or ``"jsbsim"``.
    aircraft : str or Path
        Aircraft name or folder.
    rate_hz : float
        Step rate, Hz.
    **kw
        Further keyword arguments of the JSBSim back-end.
    """
    if name == "builtin":
        from uav_fdi.dynamics.builtin import BuiltinBackend

        return BuiltinBackend(aircraft, rate_hz=rate_hz)
    if name == "jsbsim":
        from uav_fdi.dynamics.jsbsim_backend import JSBSimBackend

        return JSBSimBackend(aircraft, rate_hz=rate_hz, **kw)
    raise UserInputError(f"backend: unknown back-end {name!r}; choose 'builtin' or 'jsbsim'")
