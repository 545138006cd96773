"""The throttle channel from an accelerometer: a parity equation on the body-x force.

The UIDFO's throttle residual cannot tell a thrust change from a horizontal
gust: both act on the airspeed equation along the same direction of ``B``
(docs/diagnosis.md).  An accelerometer at the centre of gravity measures the
specific force ``f_x = (X_aero + T) / m``, and the aerodynamic force is a known
function of the *measured* air data (airspeed, alpha and beta from the pitot
and vanes, which see the gust as the aircraft does), the body rates and the
surface positions.  With the aircraft's propulsion model ``T = T_max delta_t``::

    delta_t_hat = (m f_x_meas - X_aero(V, alpha, beta, p, q, r, rho; surfaces)) / T_max

is an estimate of the throttle position that a gust does not move.  It is
low-passed (first order, exact discretisation) and compared with the expected
throttle position through the same low-pass, so the residual is
``r_0 = LP(delta_t_hat) - LP(delta_t_expected)``: zero for a healthy throttle,
the deviation (through LP) for a faulty one.

The surfaces enter through their expected positions: a surface fault moves
``r_0`` by ``dX/d delta_j / T_max`` per unit of deviation (a few percent of
throttle for a hard-over surface); :meth:`ThrottleParity.signature_row` gives
that row of the DC signature matrix.  After a surface fault is isolated,
:meth:`ThrottleParity.correct` uses that surface's estimate instead.

An accelerometer bias ``b`` (m/s^2) is a throttle offset ``m b / T_max``
(0.34 % per 0.01 m/s^2 on the Aerosonde).  The offset seen while the logic is
not yet armed (healthy by assumption) is learned and removed
(``learn_until_s``); slower bias drift is not.

Example
-------
>>> import numpy as np
>>> from uav_fdi.aircraft.params import load_aircraft
>>> from uav_fdi.dynamics.builtin import BuiltinBackend
>>> from uav_fdi.linear.trim import trim
>>> plant = BuiltinBackend()
>>> tp = trim(plant, 25.0, 100.0, 0.0)
>>> plant.reset(tp.x, tp.u)
>>> par = ThrottleParity(plant.ac, dt=0.01)
>>> par.reset(tp.u)
>>> thr_hat, r = par.step(0.0, tp.x, plant.specific_force()[0], tp.u)
>>> round(float(thr_hat), 6) == round(float(tp.u[0]), 6), abs(r) < 1e-12
(True, True)
"""

from __future__ import annotations

import copy
import math

import numpy as np

from uav_fdi.defaults import CALIBRATION_THROTTLE_BANDWIDTH_RAD_S
from uav_fdi.dynamics.aero import AeroModel
from uav_fdi.dynamics.atmosphere import isa_density
from uav_fdi.dynamics.one_aircraft import OneAircraft

__all__ = ["ThrottleParity"]


class ThrottleParity:
    """Throttle estimate and residual from the body-x specific force (see module docstring).

    Parameters
    ----------
    ac : AircraftParams
    dt : float
        Sample period (s).
    lowpass_rad_s : float
        Corner of the first-order low-pass on estimate and expected position.
    learn_until_s : float
        Until this time the mean offset of the estimate from the expected
        throttle (an accelerometer bias) is learned; afterwards it is removed.
        0: no learning.

    Notes
    -----
    ``reset(u0, n=N)`` runs a batch of N flights: ``step`` then takes ``y``
    (N, 9), ``f_x`` (N,) and positions (N, 6).
    """

    def __init__(self, ac, dt: float, lowpass_rad_s: float = CALIBRATION_THROTTLE_BANDWIDTH_RAD_S,
                 learn_until_s: float = 0.0):
        self.ac = ac
        self.aero = AeroModel(ac)
        self._one = OneAircraft(ac)  # one flight: the same force on floats
        self.dt = float(dt)
        self.a = math.exp(-float(lowpass_rad_s) * self.dt)
        self.learn_until_s = float(learn_until_s)
        self.reset()

    def reset(self, u0=None, n=None) -> None:
        shape = () if n is None else (n,)
        thr0 = np.broadcast_to(0.0 if u0 is None else np.asarray(u0, float)[..., 0], shape)
        self._hat_lp = np.array(thr0, float)
        self._exp_lp = np.array(thr0, float)
        self._offset_sum = np.zeros(shape)
        self._offset_n = 0
        self.offset = np.zeros(shape)
        self.corrected = np.zeros(shape + (6,), dtype=bool)

    def flight(self, i: int) -> "ThrottleParity":
        """Flight ``i`` of a batch as a one-flight object (state copied)."""
        out = copy.copy(self)
        for k in ("_hat_lp", "_exp_lp", "_offset_sum", "offset", "corrected"):
            setattr(out, k, getattr(self, k)[i].copy())
        return out

    def correct(self, actuator: int, flights=None) -> None:
        """From now on use the estimate of surface ``actuator`` (1..5) instead of its expected position."""
        if actuator > 0:
            if flights is None:
                self.corrected[..., actuator] = True
            else:
                self.corrected[flights, actuator] = True

    def aero_force_x(self, y, surfaces):
        """Aerodynamic body-x force (N) at measured state(s) ``y`` with surface positions ``surfaces`` (6,)/(N, 6)."""
        if np.ndim(y) == 1 and np.ndim(surfaces) == 1:
            yl, delta = np.asarray(y, float).tolist(), np.asarray(surfaces, float).tolist()
            delta[0] = 0.0
            one = self._one
            return one.force_x(yl[2], yl[3], yl[6], delta, one.density(-yl[8]))
        y2 = np.atleast_2d(np.asarray(y, float))
        delta = np.array(np.broadcast_to(surfaces, (y2.shape[0], 6)), float)
        delta[:, 0] = 0.0  # thrust is what we solve for
        force, _ = self.aero.forces_moments(y2[:, 2], y2[:, 3], y2[:, 4], y2[:, 5:8], delta, isa_density(-y2[:, 8]))
        return force[:, 0] if np.ndim(y) == 2 else float(force[0, 0])

    def estimate(self, y, f_x, surfaces):
        """Unfiltered throttle estimate from one sample."""
        return (self.ac.mass_kg * np.asarray(f_x, float) - self.aero_force_x(y, surfaces)) / self.ac.max_thrust_N

    def step(self, t: float, y, f_x, u_expected, u_hat=None, learn=None):
        """One sample: measured state, measured body-x specific force (m/s^2), expected positions.

        ``u_hat`` supplies the estimates of corrected surfaces; ``learn``
        (default ``t < learn_until_s``) says whether this sample updates the
        learned offset.  Returns
        ``(throttle_hat, residual)``: the low-passed estimate (offset removed)
        and ``LP(estimate) - LP(expected)``.
        """
        u_expected = np.asarray(u_expected, float)
        surfaces = u_expected
        if u_hat is not None and self.corrected.any():
            surfaces = np.where(self.corrected, u_hat, u_expected)
        est = self.estimate(y, f_x, surfaces)
        if u_expected.ndim == 1:  # one flight: the same arithmetic on Python floats
            return self._step_one(t, float(est), float(u_expected[0]), learn)
        if (t < self.learn_until_s) if learn is None else learn:
            self._offset_sum = self._offset_sum + (est - u_expected[..., 0])
            self._offset_n += 1
            self.offset = self._offset_sum / self._offset_n
        a = self.a
        self._hat_lp = a * self._hat_lp + (1.0 - a) * (est - self.offset)
        self._exp_lp = a * self._exp_lp + (1.0 - a) * u_expected[..., 0]
        return self._hat_lp.copy(), self._hat_lp - self._exp_lp

    def _step_one(self, t, est: float, expected: float, learn):
        """The end of :meth:`step` for one flight, its states as Python floats (0-d arrays after a reset)."""
        if (t < self.learn_until_s) if learn is None else learn:
            self._offset_n += 1
            self._offset_sum = float(self._offset_sum) + (est - expected)
            self.offset = self._offset_sum / self._offset_n
        a = self.a
        self._hat_lp = hat = a * float(self._hat_lp) + (1.0 - a) * (est - float(self.offset))
        self._exp_lp = exp = a * float(self._exp_lp) + (1.0 - a) * expected
        return hat, hat - exp

    def hypothesis_shift(self, y, u_expected, u_hat) -> np.ndarray:
        """Change of the unfiltered estimate, per surface ``j``, had surface ``j`` been at ``u_hat_j`` (..., 6).

        With ``u_hat`` the estimates this is what :meth:`correct` on ``j`` would
        change in this sample; the hypothesis tests pass the expected positions
        plus the residuals.  The aero force is evaluated, not linearised
        (aileron drag is quadratic about 0).  Entry 0 (the throttle) is 0.
        """
        u_expected = np.asarray(u_expected, float)
        u_hat = np.asarray(u_hat, float)
        base = np.where(self.corrected, u_hat, u_expected) if self.corrected.any() else u_expected
        y2 = np.atleast_2d(np.asarray(y, float))
        b2 = np.atleast_2d(base)
        n = y2.shape[0]
        surf = np.repeat(b2[None], 6, axis=0)  # (6, n, 6): row 0 the base itself
        h2 = np.atleast_2d(u_hat)
        for j in range(1, 6):
            surf[j, :, j] = h2[:, j]
        X = self.aero_force_x(np.tile(y2, (6, 1)), surf.reshape(6 * n, 6)).reshape(6, n)
        shift = -(X - X[0]) / self.ac.max_thrust_N  # (6, n); row 0 is 0
        out = shift.T
        return out[0] if np.ndim(y) == 1 else out

    def signature_row(self, x0, u0, step: float = 1e-4) -> np.ndarray:
        """DC signature of the throttle residual: its change per unit deviation of each actuator at (x0, u0)."""
        row = np.zeros(6)
        row[0] = 1.0
        for j in range(1, 6):
            up, dn = np.array(u0, float), np.array(u0, float)
            up[j] += step
            dn[j] -= step
            # the true surface moves, the expected one does not: the estimate absorbs the force change
            dX = (self.aero_force_x(x0, up) - self.aero_force_x(x0, dn)) / (2 * step)
            row[j] = dX / self.ac.max_thrust_N
        return row
