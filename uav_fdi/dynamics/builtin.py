"""The built-in 6-DOF: rigid body, flat earth, constant mass, ISA, batched.

Every array carries a leading batch axis, so one :class:`BuiltinBackend`
flies ``n`` aircraft together (campaigns use this).  The model is the one in
:mod:`uav_fdi.dynamics.aero`, evaluated from the same parameter file as the
JSBSim model.  Integration is fixed-step RK4; actuators are first-order lags
with rate and position limits, stepped exactly before each RK4 step (the order
JSBSim uses: flight controls first, then forces, then integration).

Internal state (per aircraft, 12 entries)::

    [phi, theta, psi, u, v, w, p, q, r, north, east, down]

Example
-------
>>> import numpy as np
>>> from uav_fdi.dynamics.builtin import BuiltinBackend
>>> plant = BuiltinBackend("aerosonde", rate_hz=100.0, n=2)
>>> x = np.zeros((2, 9)); x[:, 2] = 25.0; x[:, 8] = -100.0
>>> plant.reset(x, np.zeros((2, 6)))
>>> plant.step(10)
>>> plant.state().shape
(2, 9)
"""

from __future__ import annotations

import numpy as np

from uav_fdi.aircraft.params import AircraftParams, load_aircraft
from uav_fdi.defaults import RATE_HZ
from uav_fdi.dynamics.actuators import ServoModel
from uav_fdi.dynamics.aero import AeroModel
from uav_fdi.dynamics.atmosphere import G0, isa_density
from uav_fdi.dynamics.one_aircraft import OneAircraft
from uav_fdi.errors import ArgumentError, UserInputError

__all__ = ["BuiltinBackend", "body_derivatives", "x_to_body", "body_to_x", "x_derivatives"]


def x_to_body(x: np.ndarray, psi=None) -> np.ndarray:
    """Nine-state X (N, 9) -> internal 12-state (north = east = 0).

    Parameters
    ----------
    x : ndarray (N, 9)
        The nine-state X.
    psi : ndarray (N,), optional
        Heading, rad (default 0).
    """
    x = np.atleast_2d(x)
    phi, theta, V, alpha, beta, p, q, r, Z = x.T
    s = np.zeros((x.shape[0], 12))
    s[:, 0], s[:, 1] = phi, theta
    s[:, 2] = 0.0 if psi is None else psi
    s[:, 3] = V * np.cos(alpha) * np.cos(beta)
    s[:, 4] = V * np.sin(beta)
    s[:, 5] = V * np.sin(alpha) * np.cos(beta)
    s[:, 6], s[:, 7], s[:, 8] = p, q, r
    s[:, 11] = Z
    return s


def body_to_x(s: np.ndarray, wind_body=None) -> np.ndarray:
    """Internal 12-state (N, 12) -> nine-state X (N, 9), V/alpha/beta relative to the air.

    Parameters
    ----------
    s : ndarray (N, 12)
        The internal state.
    wind_body : ndarray (N, 3), optional
        Air-mass velocity in body axes, m/s.
    """
    u, v, w = s[:, 3], s[:, 4], s[:, 5]
    if wind_body is not None:
        u, v, w = u - wind_body[:, 0], v - wind_body[:, 1], w - wind_body[:, 2]
    V = np.sqrt(u * u + v * v + w * w)
    return np.stack(
        [s[:, 0], s[:, 1], V, np.arctan2(w, u), np.arcsin(v / V), s[:, 6], s[:, 7], s[:, 8], s[:, 11]], axis=1
    )


def body_derivatives(s: np.ndarray, delta: np.ndarray, ac: AircraftParams, aero: AeroModel,
                     wind_body=None) -> np.ndarray:
    """d/dt of the internal 12-state for actuator positions ``delta`` (N, 6).

    ``wind_body`` (N, 3), optional: air-mass velocity in body axes (m/s), e.g.
    turbulence; forces and moments then see the velocity relative to the air.

    Parameters
    ----------
    s : ndarray (N, 12)
        The internal state.
    delta : ndarray (N, 6)
        Actuator positions (SI).
    ac : AircraftParams
        The aircraft.
    aero : AeroModel
        Its aerodynamic model.
    wind_body : ndarray (N, 3), optional
        Air-mass velocity in body axes, m/s.
    """
    phi, theta, psi = s[:, 0], s[:, 1], s[:, 2]
    u, v, w = s[:, 3], s[:, 4], s[:, 5]
    p, q, r = s[:, 6], s[:, 7], s[:, 8]
    if wind_body is None:
        ua, va, wa = u, v, w
    else:
        ua, va, wa = u - wind_body[:, 0], v - wind_body[:, 1], w - wind_body[:, 2]
    V = np.sqrt(ua * ua + va * va + wa * wa)
    alpha = np.arctan2(wa, ua)
    beta = np.arcsin(va / V)
    rho = isa_density(-s[:, 11])
    pqr = s[:, 6:9]
    force, moment = aero.forces_moments(V, alpha, beta, pqr, delta, rho)
    m = ac.mass_kg
    sph, cph = np.sin(phi), np.cos(phi)
    sth, cth = np.sin(theta), np.cos(theta)
    sps, cps = np.sin(psi), np.cos(psi)

    ds = np.empty_like(s)
    ds[:, 0] = p + (q * sph + r * cph) * sth / cth
    ds[:, 1] = q * cph - r * sph
    ds[:, 2] = (q * sph + r * cph) / cth
    ds[:, 3] = r * v - q * w + force[:, 0] / m - G0 * sth
    ds[:, 4] = p * w - r * u + force[:, 1] / m + G0 * sph * cth
    ds[:, 5] = q * u - p * v + force[:, 2] / m + G0 * cph * cth
    Jw = pqr @ ac.inertia_kgm2.T
    gyro = np.empty_like(moment)  # omega x (J omega), written out: np.cross is slow on small arrays
    gyro[:, 0] = q * Jw[:, 2] - r * Jw[:, 1]
    gyro[:, 1] = r * Jw[:, 0] - p * Jw[:, 2]
    gyro[:, 2] = p * Jw[:, 1] - q * Jw[:, 0]
    ds[:, 6:9] = (moment - gyro) @ aero.inertia_inv.T
    # body -> NED rotation applied to (u, v, w)
    ds[:, 9] = cth * cps * u + (sph * sth * cps - cph * sps) * v + (cph * sth * cps + sph * sps) * w
    ds[:, 10] = cth * sps * u + (sph * sth * sps + cph * cps) * v + (cph * sth * sps - sph * cps) * w
    ds[:, 11] = -sth * u + sph * cth * v + cph * cth * w
    return ds


def x_derivatives(s: np.ndarray, ds: np.ndarray) -> np.ndarray:
    """dX/dt (N, 9) from the internal state and its derivative.

    Parameters
    ----------
    s : ndarray (N, 12)
        The internal state.
    ds : ndarray (N, 12)
        Its derivative.
    """
    u, v, w = s[:, 3], s[:, 4], s[:, 5]
    du, dv, dw = ds[:, 3], ds[:, 4], ds[:, 5]
    V2 = u * u + v * v + w * w
    V = np.sqrt(V2)
    dV = (u * du + v * dv + w * dw) / V
    dalpha = (u * dw - w * du) / (u * u + w * w)
    dbeta = (dv * V - v * dV) / (V2 * np.sqrt(1.0 - v * v / V2))
    return np.stack([ds[:, 0], ds[:, 1], dV, dalpha, dbeta, ds[:, 6], ds[:, 7], ds[:, 8], ds[:, 11]], axis=1)


class BuiltinBackend:
    """Batched built-in 6-DOF back-end (see module docstring).

    Parameters
    ----------
    aircraft : str, Path or AircraftParams
        Aircraft folder name, path, or already loaded parameters.
    rate_hz : float
        Fixed step rate of the RK4 integrator and the actuators.
    n : int
        Batch size.  With ``n == 1`` the methods also accept and return
        unbatched vectors.
    """

    name = "builtin"

    def __init__(self, aircraft="aerosonde", rate_hz: float = RATE_HZ, n: int = 1):
        if not (isinstance(rate_hz, (int, float)) and rate_hz > 0):
            raise UserInputError(f"rate_hz: must be a positive number, got {rate_hz!r}")
        if not (isinstance(n, int) and n >= 1):
            raise ArgumentError(f"n: batch size must be a positive integer, got {n!r}")
        self.ac = aircraft if isinstance(aircraft, AircraftParams) else load_aircraft(aircraft)
        self.aero = AeroModel(self.ac)
        self.dt = 1.0 / float(rate_hz)
        self.n = n
        self.time_s = 0.0
        self._s = np.zeros((n, 12))
        self._s[:, 3] = 25.0
        self._delta = np.zeros((n, 6))
        self._cmd = np.zeros((n, 6))
        self._servo = ServoModel(self.ac, self.dt)
        self._umin, self._umax = self.ac.u_min, self.ac.u_max
        self.wind_body = None  # (n, 3) air-mass velocity in body axes, m/s; None = still air
        # one aircraft: the same model on Python floats (numpy's per-call cost dominates 1-element arrays)
        self._one = OneAircraft(self.ac) if n == 1 else None

    def set_wind_body(self, wind) -> None:
        """Air-mass velocity in body axes (n, 3) in m/s, held over the next steps."""
        self.wind_body = None if wind is None else self._batch(wind, 3)

    def _batch(self, a, width):
        a = np.asarray(a, dtype=float)
        if a.ndim == 1:
            a = np.broadcast_to(a, (self.n, width))
        if a.shape != (self.n, width):
            raise ArgumentError(f"expected an array of shape ({self.n}, {width}) or ({width},), got {a.shape}")
        return np.array(a)

    def reset(self, x, u, psi=0.0) -> None:
        """Set X (N, 9), heading and actuator positions (= commands) (N, 6)."""
        x = self._batch(x, 9)
        self._s = x_to_body(x, np.broadcast_to(np.asarray(psi, dtype=float), (self.n,)))
        self._delta = np.clip(self._batch(u, 6), self._umin, self._umax)
        self._cmd = self._delta.copy()
        self.time_s = 0.0

    def set_commands(self, u) -> None:
        self._cmd = self._batch(u, 6)

    def _step_actuators(self) -> None:
        self._delta = self._servo.next_position(self._delta, self._cmd)

    def _f(self, s):
        return body_derivatives(s, self._delta, self.ac, self.aero, self.wind_body)

    def _wind_one(self):
        return (0.0, 0.0, 0.0) if self.wind_body is None else self.wind_body[0].tolist()

    def step(self, n: int = 1) -> None:
        dt = self.dt
        if self._one is not None:
            s, wind = self._s[0].tolist(), self._wind_one()
            for _ in range(n):
                self._step_actuators()
                s = self._one.rk4(s, self._delta[0].tolist(), wind, dt)
                self.time_s += dt
            self._s = np.array([s])
            return
        for _ in range(n):
            self._step_actuators()
            s = self._s
            k1 = self._f(s)
            k2 = self._f(s + 0.5 * dt * k1)
            k3 = self._f(s + 0.5 * dt * k2)
            k4 = self._f(s + dt * k3)
            self._s = s + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            self.time_s += dt

    def state(self) -> np.ndarray:
        """X, with V, alpha and beta relative to the air mass."""
        if self._one is not None:
            s = self._s[0].tolist()
            return np.array([s[0], s[1], *self._one.air_data(s, self._wind_one()), s[6], s[7], s[8], s[11]])
        x = body_to_x(self._s, self.wind_body)
        return x[0] if self.n == 1 else x

    def full_state(self) -> np.ndarray:
        s = self._s
        x = np.concatenate([body_to_x(s, self.wind_body), s[:, [2, 9, 10]]], axis=1)
        return x[0] if self.n == 1 else x

    def actuator_positions(self) -> np.ndarray:
        return self._delta[0].copy() if self.n == 1 else self._delta.copy()

    def specific_force(self) -> np.ndarray:
        """Body-axis specific force (m/s^2) at the current state and actuator positions (wind included)."""
        if self._one is not None:
            one, s = self._one, self._s[0].tolist()
            force, _ = one.forces_moments(*one.air_data(s, self._wind_one()), s[6], s[7], s[8],
                                          self._delta[0].tolist(), one.density(-s[11]))
            return np.array(force) / self.ac.mass_kg
        x = body_to_x(self._s, self.wind_body)
        force, _ = self.aero.forces_moments(x[:, 2], x[:, 3], x[:, 4], x[:, 5:8], self._delta,
                                            isa_density(-x[:, 8]))
        f = force / self.ac.mass_kg
        return f[0] if self.n == 1 else f

    def derivatives(self, x, u, psi_dot_out: bool = False):
        """dX/dt at X with actuator positions u (no actuator dynamics).

        Works on single vectors or (N, 9)/(N, 6) batches of any N.
        """
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        single = x.ndim == 1
        xb, ub = np.atleast_2d(x), np.atleast_2d(u)
        s = x_to_body(xb)
        ds = body_derivatives(s, np.broadcast_to(ub, (xb.shape[0], 6)), self.ac, self.aero)
        dx = x_derivatives(s, ds)
        if psi_dot_out:
            return (dx[0], ds[0, 2]) if single else (dx, ds[:, 2])
        return dx[0] if single else dx

    def body_accelerations(self, x, u) -> np.ndarray:
        """(u-dot, v-dot, w-dot, p-dot, q-dot, r-dot) at X, u: the trim residuals."""
        xb, ub = np.atleast_2d(np.asarray(x, float)), np.atleast_2d(np.asarray(u, float))
        s = x_to_body(xb)
        ds = body_derivatives(s, np.broadcast_to(ub, (xb.shape[0], 6)), self.ac, self.aero)
        acc = ds[:, 3:9]
        return acc[0] if np.asarray(x).ndim == 1 else acc
