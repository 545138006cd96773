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

import math

import numpy as np

from uav_fdi.dynamics.aero import AeroModel
from uav_fdi.dynamics.atmosphere import isa_density

__all__ = ["ThrottleParity", "ACCEL_SIGMA_MPS2"]

#: White-noise standard deviation of a MEMS accelerometer axis (Beard & McLain 2012, sec. 7.2: 0.0025 g).
ACCEL_SIGMA_MPS2 = 0.0025 * 9.80665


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
        Until this time the mean residual (an accelerometer offset) is learned;
        afterwards it is removed.  0: no learning.
    """

    def __init__(self, ac, dt: float, lowpass_rad_s: float = 3.0, learn_until_s: float = 0.0):
        self.ac = ac
        self.aero = AeroModel(ac)
        self.dt = float(dt)
        self.a = math.exp(-float(lowpass_rad_s) * self.dt)
        self.learn_until_s = float(learn_until_s)
        self.corrected = np.zeros(6, dtype=bool)
        self.reset()

    def reset(self, u0=None) -> None:
        thr0 = 0.0 if u0 is None else float(u0[0])
        self._hat_lp = thr0
        self._exp_lp = thr0
        self._offset_sum = 0.0
        self._offset_n = 0
        self.offset = 0.0
        self.corrected[:] = False

    def correct(self, actuator: int) -> None:
        """From now on use the estimate of surface ``actuator`` (1..5) instead of its expected position."""
        if actuator > 0:
            self.corrected[actuator] = True

    def aero_force_x(self, y, surfaces) -> float:
        """Aerodynamic body-x force (N) at the measured state ``y`` with surface positions ``surfaces`` (6,)."""
        y = np.asarray(y, float)
        delta = np.array(surfaces, float)
        delta[0] = 0.0  # thrust is what we solve for
        force, _ = self.aero.forces_moments(y[None, 2], y[None, 3], y[None, 4], y[None, 5:8], delta[None, :],
                                            isa_density(-y[None, 8]))
        return float(force[0, 0])

    def estimate(self, y, f_x, surfaces) -> float:
        """Unfiltered throttle estimate from one sample."""
        return (self.ac.mass_kg * float(f_x) - self.aero_force_x(y, surfaces)) / self.ac.max_thrust_N

    def step(self, t: float, y, f_x: float, u_expected, u_hat=None):
        """One sample: measured state, measured body-x specific force (m/s^2), expected positions (6,).

        ``u_hat`` (6,) supplies the estimates of corrected surfaces.  Returns
        ``(throttle_hat, residual)``: the low-passed estimate (offset removed)
        and ``LP(estimate) - LP(expected)``.
        """
        surfaces = np.asarray(u_expected, float)
        if self.corrected.any() and u_hat is not None:
            surfaces = np.where(self.corrected, u_hat, surfaces)
        est = self.estimate(y, f_x, surfaces)
        if t < self.learn_until_s:
            self._offset_sum += est - float(u_expected[0])
            self._offset_n += 1
            self.offset = self._offset_sum / self._offset_n
        a = self.a
        self._hat_lp = a * self._hat_lp + (1.0 - a) * (est - self.offset)
        self._exp_lp = a * self._exp_lp + (1.0 - a) * float(u_expected[0])
        return self._hat_lp, self._hat_lp - self._exp_lp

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
