"""Sensor faults told from actuator faults: residuals that no actuator moves.

The actuator diagnosis trusts its measurements: a pitot bias reads to the
UIDFOs as a throttle or elevator fault.  The sensor monitor checks the
measurements against relations in which the actuators do not appear, or
appear only through their *estimated* positions:

1. **Attitude kinematics** (gyros against the attitude estimate).  Euler's
   equations ``phi' = p + tan(theta) (q sin(phi) + r cos(phi))`` and
   ``theta' = q cos(phi) - r sin(phi)`` hold whatever the aircraft, the air
   and the actuators do.  A second-order complementary filter per angle
   integrates the right-hand side from the gyros and follows the measured
   angle with a proportional-integral correction (natural frequency
   ``kinematic_rad_s``, damping 1); its integral state ``k`` is the rate the
   gyros are missing.  A bias ``(b_p, b_q, b_r)`` gives ``k = -M (b_p, b_q,
   b_r)`` with ``M = [[1, tan(theta) sin(phi), tan(theta) cos(phi)], [0,
   cos(phi), -sin(phi)]]``; each gyro hypothesis is fitted by least squares.
   In level flight ``r``'s column is nearly ``tan(theta)`` times ``p``'s: an
   ``r`` bias is seen only ``tan(theta)`` as strongly as a ``p`` bias.
   A gyro bias and a step in an attitude channel both move ``k`` at first; they
   are told apart by **dead reckoning**: from the moment the statistic leaves
   its quiet level the gyros alone are integrated, and the measured attitude
   minus that is fitted by a line over ``angle_window_s``.  A gyro bias makes it
   a ramp (slope ``-M b``), a step in phi or theta a constant (the step, which
   is then subtracted from the channel).
2. **Air-data force parity** (pitot and vanes against the accelerometer).  The
   accelerometer measures the body specific force; the aerodynamic model
   evaluated at the *measured* airspeed, angles and rates predicts it.  Gusts
   cancel (the vanes and the pitot see the air as the wings do).  The surfaces
   are taken as expected except one, at the UIDFOs' estimate (hypothesis ``j``
   for each surface, and "healthy"), and the hypothesis that explains the
   force best is kept: an actuator fault is explained by its own hypothesis,
   an air-data fault by none.  (All estimates at once would not do: before an
   isolation the estimate of a *healthy* mirrored surface carries the other
   half's fault.)  The lift axis (``z``) sees airspeed and alpha, the side axis
   (``y``) sideslip.  Airspeed and alpha are told apart by solving the lift
   equation for each (``V_hat``, ``alpha_hat``) and checking the drag axis
   (``x``, with the expected throttle): the reconstruction that balances it wins.
3. **Climb rate** (barometer against the air-data climb rate
   ``V (cos a cos b sin t - sin b sin f cos t - sin a cos b cos f cos t)``), in
   the same complementary form (``climb_rad_s``); its integral state is the climb
   rate the barometer adds.  Vertical gusts are in it as they are in the climb
   rate: a drift slower than the mean vertical wind is not seen (docs/sensors.md).
4. **Thrust axis** (accelerometer against the pitot): ``V' = f . e_V - g sin(gamma)``
   in constant wind, in the complementary form (``thrust_rad_s``); its integral
   state is the acceleration the accelerometer adds along the air velocity.  A
   thrust change moves both sides, an ``accel_x`` bias only one.  Gusts move the
   airspeed without the accelerometer: over 3 s the airspeed-rate mismatch of
   fault-free flight reaches 0.5-0.7 m/s^2 in light and 1.0-1.5 m/s^2 in
   moderate turbulence, so the filter is slow (10 s) and a bias of 0.5 m/s^2,
   the size of those gusts, is not seen (docs/sensors.md).
5. **Barometer against GPS** (when the loop has a GPS height, ``h_gps``): their
   difference, low-passed over ``baro_gps_lowpass_s``; the GPS error wanders
   slowly (a Gauss-Markov process of 2 m), so the threshold is its 5 sigma, and
   only a drift of some 10 m is seen.  After a barometer isolation the height is
   the air-data climb rate integrated and steered by the GPS.
6. **Frozen and noisy outputs.**  With sensor noise on, a live sensor never
   repeats its sample: a channel that holds its value for ``frozen_s`` is stuck.
   A channel whose mean square second difference (sample to sample, over
   ``noise_window_s``) exceeds its ``noise_threshold`` is noisier than its sensor.

Each family's statistic is its residual over its calibrated threshold.  While
any exceeds 1 (for ``persist_s``) the monitor's ``alarm`` stands; above
``pre_alarm`` of it, during the alarm and for ``settle_s`` after a sensor
isolation the actuator logic makes no isolation (:meth:`inhibit_mask`,
:meth:`FaultEvents.inhibit`).  When one sensor hypothesis holds for
``isolate_hold_s`` the monitor isolates ``sensor:<name>``, estimates the fault
(:attr:`estimate`) and from then on hands the loop the **reconstructed**
measurement (:meth:`SensorMonitor.corrected`): the gyro minus its estimated
bias; airspeed, alpha or sideslip from the force equations; height from the
integrated air-data climb rate; phi or theta minus its step; the accelerometer
minus its estimated bias (the throttle parity then uses it).  A **frozen** gyro is
reconstructed by a model-aided observer (:meth:`SensorMonitor._frozen_gyros`): the
kinematic filter's bias estimate follows a frozen rate a second late, and the
bank loop does not survive that lag.  A noisy channel keeps its noise.

Example
-------
>>> import numpy as np
>>> from uav_fdi.aircraft.params import load_aircraft
>>> from uav_fdi.dynamics.builtin import BuiltinBackend
>>> from uav_fdi.linear.trim import trim
>>> plant = BuiltinBackend()
>>> tp = trim(plant, 25.0, 100.0, 0.0)
>>> plant.reset(tp.x, tp.u)
>>> mon = SensorMonitor(plant.ac, dt=0.01, noise=False, settings=SensorMonitorSettings(arm_after_s=0.0))
>>> mon.reset(tp.x)
>>> f = plant.specific_force()
>>> for k in range(500):
...     y = tp.x.copy(); y[6] += np.radians(2.0)             # a q gyro reading 2 deg/s high
...     _ = mon.step(k * 0.01, y, f, tp.u, tp.u)
>>> mon.isolated, round(float(np.degrees(mon.estimate)), 1)
('sensor:q', 2.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from uav_fdi.batching import per_flight
from uav_fdi.dynamics.aero import AeroModel
from uav_fdi.dynamics.atmosphere import isa_density
from uav_fdi.dynamics.interface import SENSOR_NAMES, SENSOR_USER_UNITS, flight_path_sine
from uav_fdi.dynamics.one_aircraft import OneAircraft

__all__ = ["SensorMonitor", "SensorMonitorSettings", "FAMILIES"]

_PHI, _THETA, _V, _ALPHA, _BETA, _P, _Q, _R, _Z = range(9)
_GYROS = (_P, _Q, _R)
#: The residual families, in the order of :attr:`SensorMonitor.statistics`.
FAMILIES = ("kinematic", "lift", "side", "climb", "thrust", "baro", "noise", "frozen")
_KIN, _LIFT, _SIDE, _CLIMB, _THRUST, _BARO, _NOISE, _FROZEN = range(len(FAMILIES))
#: Below this fraction of its threshold the kinematic statistic is quiet: the gyro dead reckoning restarts.
_KIN_QUIET = 0.3
_G = 9.80665


@dataclass(frozen=True)
class SensorMonitorSettings:
    """Thresholds (SI) and time constants of the monitor; the calibrated values live in ``fdi.toml`` ``[sensors]``.

    The defaults are the Aerosonde's committed values (except the noise test).

    ``noise_threshold``: per channel (phi ... Z, accel_x), the mean square of the
    second difference of successive samples above which the channel is noisier
    than its sensor (SI units squared); infinite (no test) by default.

    Parameters
    ----------
    kinematic_rad_s : float
        Bandwidth of the kinematic (gyro) residuals, rad/s.
    gyro_bias_threshold_rad_s : float
        Gyro bias threshold, rad/s.
    force_lowpass_rad_s : float
        Low-pass of the force residuals, rad/s.
    lift_threshold_N, side_threshold_N : float
        Lift and side-force residual thresholds, N.
    climb_rad_s : float
        Bandwidth of the climb-rate residual, rad/s.
    climb_threshold_mps : float
        Climb-rate residual threshold, m/s.
    angle_window_s : float
        Window of the attitude drift test, s.
    angle_ramp_rad_s : float
        Largest slope of a steady attitude offset, rad/s.
    angle_threshold_rad : float
        Attitude offset threshold, rad.
    thrust_rad_s : float
        Bandwidth of the thrust residual, rad/s.
    thrust_threshold_mps2 : float
        Thrust residual threshold, m/s^2.
    baro_gps_lowpass_s : float
        Time constant of the barometer-GPS height comparison, s.
    baro_gps_threshold_m : float
        Barometer-GPS height threshold, m.
    noise_window_s : float
        Window of the noise test, s.
    noise_threshold : tuple of float
        The noise test's threshold per channel (see above).
    frozen_s : float
        A noisy channel unchanged this long is frozen, s.
    persist_s : float
        A sensor alarm rises after this long above threshold, s.
    isolate_hold_s : float
        One sensor candidate held this long isolates it, s.
    arm_after_s : float
        The monitor arms after this time, s.
    pre_alarm : float
        Fraction of a threshold above which the actuator logic waits.
    settle_s : float
        No actuator isolation this long after a sensor isolation, s.
    """

    kinematic_rad_s: float = 1.5
    gyro_bias_threshold_rad_s: float = math.radians(0.5)
    force_lowpass_rad_s: float = 3.0
    lift_threshold_N: float = 16.0
    side_threshold_N: float = 8.0
    climb_rad_s: float = 0.1
    climb_threshold_mps: float = 2.5
    angle_window_s: float = 1.0
    angle_ramp_rad_s: float = math.radians(0.25)
    angle_threshold_rad: float = math.radians(1.0)
    thrust_rad_s: float = 0.1
    thrust_threshold_mps2: float = 0.55
    baro_gps_lowpass_s: float = 10.0
    baro_gps_threshold_m: float = 10.0
    noise_window_s: float = 0.5
    noise_threshold: tuple = field(default=(math.inf,) * 10)  # off until calibrated (fdi.toml [sensors])
    frozen_s: float = 0.25
    persist_s: float = 0.05
    isolate_hold_s: float = 0.2
    arm_after_s: float = 8.0
    pre_alarm: float = 0.6
    settle_s: float = 3.0

    def to_dict(self) -> dict:
        return {f.name: (list(getattr(self, f.name)) if f.name == "noise_threshold" else getattr(self, f.name))
                for f in fields(self)}


class SensorMonitor:
    """The residual families, the sensor hypotheses and the reconstruction (see the module docstring).

    One flight: ``step`` takes ``y`` (9,), ``f`` (3,), ``u_exp`` and ``u_hat``
    (6,).  A batch: ``reset(x0, n=N)``, then (N, 9), (N, 3), (N, 6) arrays.

    Parameters
    ----------
    ac : AircraftParams
    dt : float
        Sample period, s.
    noise : bool or array of bool
        Whether the sensors are noisy (the frozen-output test needs noise), per flight in a batch.
    settings : SensorMonitorSettings
    """

    detection_time_s = per_flight("detection_time_s", "time of the first sensor alarm (None: none)")
    isolated = per_flight("isolated", "the isolated sensor, 'sensor:<name>' (None: none)")
    isolation_time_s = per_flight("isolation_time_s", "time of the sensor isolation")
    candidates = per_flight("candidates", "the sensors still in the running while the alarm stands")
    alarm = per_flight("alarm", "whether the sensor alarm stands (the actuator logic makes no isolation then)")
    _single = True

    def __init__(self, ac, dt: float, noise=True, settings: SensorMonitorSettings | None = None):
        self.ac = ac
        self.aero = AeroModel(ac)
        self.dt = float(dt)
        self.noise = noise
        self.s = settings or SensorMonitorSettings()
        w = self.s.kinematic_rad_s
        self._l1, self._l2 = 2.0 * w, w * w
        wc = self.s.climb_rad_s
        self._c1, self._c2 = 2.0 * wc, wc * wc
        wt = self.s.thrust_rad_s
        self._t1, self._t2 = 2.0 * wt, wt * wt
        self._a_f = math.exp(-self.s.force_lowpass_rad_s * self.dt)
        self._ctrl3 = self.aero._ctrl[:3]  # (CL, CD, CY) per unit of each actuator
        self._one = OneAircraft(ac)
        self._a_n = math.exp(-self.dt / self.s.noise_window_s)
        self._a_m = math.exp(-self.dt / 1.0)
        self._noise_thr = np.asarray(self.s.noise_threshold, float)
        self._thr = np.array([self.s.gyro_bias_threshold_rad_s, self.s.lift_threshold_N, self.s.side_threshold_N,
                              self.s.climb_threshold_mps, self.s.thrust_threshold_mps2, self.s.baro_gps_threshold_m])
        self._a_g = math.exp(-self.dt / self.s.baro_gps_lowpass_s)
        self.reset()

    # -- state ----------------------------------------------------------------------------------------
    def reset(self, x0=None, n=None) -> None:
        self._single = n is None
        N = 1 if n is None else int(n)
        x0 = np.zeros(9) if x0 is None else np.asarray(x0, float)
        X = np.broadcast_to(x0, (N, 9))
        self._noisy = np.broadcast_to(np.asarray(self.noise, bool), (N,)).copy()
        self._att = X[:, [_PHI, _THETA]].copy()   # integrated attitude
        self._k = np.zeros((N, 2))                 # the attitude rates the gyros miss
        self._h = -X[:, _Z].copy()                 # integrated height
        self._hk = np.zeros(N)                     # the climb rate the air data miss, m/s
        self._vp = X[:, _V].copy()                 # airspeed integrated from the accelerometer
        self._vk = np.zeros(N)                     # the acceleration along the air velocity it misses, m/s^2
        self._rate = np.zeros((N, 2))              # attitude rates from the gyros (Euler's equations)
        self._dr = X[:, [_PHI, _THETA]].copy()     # gyro dead reckoning since the kinematic statistic rose
        self._dr_t0 = np.zeros(N)
        self._dr_sum = np.zeros((N, 7))            # sums for the line fit: n, t, t^2, D_phi, D_theta, tD_phi, tD_theta
        self._angle_bias = np.zeros(N)             # an isolated attitude channel's step, rad
        self._gyro_obs = np.zeros((N, 2))          # a frozen gyro's observer: (phi, theta or beta) and the rate
        self._bg = np.zeros(N)                     # low-passed barometric minus GPS height, m
        self._hg = np.full(N, np.nan)              # the last GPS height (NaN: none)
        self._rho_h = np.zeros((N, 3, 6))          # low-passed force parity per hypothesis, N
        self._rho = np.zeros((N, 3))               # ... of the hypothesis that explains the most
        self._alt = np.zeros((N, 2))               # low-passed drag-axis parity under H_V, H_alpha
        self._hat = X[:, [_V, _ALPHA, _BETA]].copy()  # low-passed V, alpha, beta from the force equations
        self._last = None
        self._dlast = np.zeros((N, 10))
        self._msd = np.zeros((N, 10))              # running mean square of sample-to-sample differences
        self._same = np.zeros((N, 10), dtype=int)
        self._over = np.zeros(N, dtype=int)
        self._cand = np.full(N, -1)
        self._cand_n = np.zeros(N, dtype=int)
        self._alarm = np.zeros(N, dtype=bool)
        self._index = np.full(N, -1)
        self._detection_time_s = [None] * N
        self._isolated = [None] * N
        self._isolation_time_s = [None] * N
        self._candidates = [[] for _ in range(N)]
        self._M = np.zeros((N, 2, 3))
        self._M_lp = None                          # M low-passed over 1 s: the kinematic fit waits while it moves
        self._y = X.copy()
        self._stats = np.zeros((N, len(FAMILIES)))
        self._family = np.full(N, -1)              # the family that made the isolation

    def set_noise(self, noise) -> None:
        """Whether the sensors are noisy (one flag, or one per flight): the frozen-output test needs noise."""
        self.noise = noise
        self._noisy = np.broadcast_to(np.asarray(noise, bool), self._noisy.shape).copy()

    _ROWS = ("_rho_h", "_noisy", "_att", "_k", "_h", "_hk", "_vp", "_vk", "_rate", "_dr", "_dr_t0", "_dr_sum",
             "_angle_bias", "_gyro_obs", "_bg", "_hg", "_rho", "_alt", "_hat", "_last", "_dlast", "_msd", "_same", "_over",
             "_cand", "_cand_n", "_alarm", "_index", "_M", "_M_lp", "_y", "_stats", "_family")
    _LISTS = ("_detection_time_s", "_isolated", "_isolation_time_s", "_candidates")

    def flight(self, i: int) -> "SensorMonitor":
        """Flight ``i`` of a batch as a one-flight monitor (state copied)."""
        import copy

        out = copy.copy(self)
        out._single = True
        for k in self._ROWS:
            v = getattr(self, k)
            setattr(out, k, None if v is None else v[i:i + 1].copy())
        for k in self._LISTS:
            setattr(out, k, [copy.deepcopy(getattr(self, k)[i])])
        return out

    def inhibit_mask(self, t: float) -> np.ndarray:
        """(N,) where the actuator logic must not isolate: a sensor statistic above ``pre_alarm``, the alarm,
        or less than ``settle_s`` since a sensor isolation (the observers settle on the reconstruction)."""
        iso_t = np.array([np.inf if v is None else v for v in self._isolation_time_s])
        # the baro-GPS statistic is left out of the pre-alarm: it moves with the GPS wander, over minutes, and a
        # barometer fault moves no actuator residual
        fast = np.delete(self._stats, _BARO, axis=1)
        return (self._alarm | (fast.max(axis=1) > self.s.pre_alarm) & (self._index < 0)
                | ((self._index >= 0) & (t - iso_t < self.s.settle_s)))

    def report(self, i: int = 0) -> dict:
        """Flight ``i``'s sensor diagnosis for the summary (the estimate in user units, named by its unit)."""
        est = self._fault_estimate(i)
        if est is not None:
            to_user, unit, _ = SENSOR_USER_UNITS[SENSOR_NAMES[self._index[i]]]
            est = {"value": to_user * est, "unit": unit}
        return {"detected_at_s": self._detection_time_s[i], "isolated": self._isolated[i],
                "isolation_time_s": self._isolation_time_s[i], "candidates": list(self._candidates[i]),
                "fault_estimate": est}

    @property
    def statistics(self):
        """Each family's statistic over its threshold at the last sample (a dict; 1 is the threshold)."""
        st = self._stats[0] if self._single else self._stats
        return dict(zip(FAMILIES, st.T if not self._single else st))

    # -- residual families ----------------------------------------------------------------------------
    def _kinematics(self, Y):
        if Y.shape[0] == 1:
            return self._kinematics_one(Y[0])
        phi, th = Y[:, _PHI], Y[:, _THETA]
        p, q, r = Y[:, _P], Y[:, _Q], Y[:, _R]
        sp, cp, tt = np.sin(phi), np.cos(phi), np.tan(th)
        rate = np.stack([p + tt * (q * sp + r * cp), q * cp - r * sp], axis=1)
        self._rate = rate
        e = Y[:, [_PHI, _THETA]] - self._att
        e[:, 0] = np.remainder(e[:, 0] + math.pi, 2 * math.pi) - math.pi
        self._k = self._k + self.dt * self._l2 * e
        self._att = self._att + self.dt * (rate + self._k + self._l1 * e)
        M = self._M
        M[:, 0, 0], M[:, 0, 1], M[:, 0, 2] = 1.0, tt * sp, tt * cp
        M[:, 1, 0], M[:, 1, 1], M[:, 1, 2] = 0.0, cp, -sp
        return np.linalg.norm(self._k, axis=1)

    def _kinematics_one(self, y):
        """:meth:`_kinematics` for one flight on floats."""
        phi, th, p, q, r = float(y[_PHI]), float(y[_THETA]), float(y[_P]), float(y[_Q]), float(y[_R])
        sp, cp, tt = math.sin(phi), math.cos(phi), math.tan(th)
        att, k, dt = self._att[0], self._k[0], self.dt
        e0 = phi - att[0]
        e0 = (e0 + math.pi) % (2 * math.pi) - math.pi
        e1 = th - att[1]
        k0 = k[0] + dt * self._l2 * e0
        k1 = k[1] + dt * self._l2 * e1
        k[0], k[1] = k0, k1
        r0, r1 = p + tt * (q * sp + r * cp), q * cp - r * sp
        self._rate[0, 0], self._rate[0, 1] = r0, r1
        att[0] = att[0] + dt * (r0 + k0 + self._l1 * e0)
        att[1] = att[1] + dt * (r1 + k1 + self._l1 * e1)
        M = self._M[0]
        M[0, 0], M[0, 1], M[0, 2] = 1.0, tt * sp, tt * cp
        M[1, 0], M[1, 1], M[1, 2] = 0.0, cp, -sp
        return np.array([math.hypot(k0, k1)])

    def _forces(self, Y, F_meas, u_exp, u_hat):
        """Force parities under each single-actuator hypothesis; the one that explains the most is kept.

        Before an isolation the UIDFOs' estimate of a *healthy* surface carries
        the other half's fault (its observer is fed a wrong known input), so the
        surfaces are taken as expected except one, at its estimate: hypothesis
        ``h`` (0 healthy, ``j`` = 1..5 surface ``j``).  An actuator fault is
        explained by its own hypothesis; an air-data fault by none.  The force
        coefficients are linear in the surfaces, so hypothesis ``j`` moves the
        healthy parity by that surface's force derivative times its residual.
        """
        ac, N = self.ac, Y.shape[0]
        if N == 1:
            return self._forces_one(Y[0], F_meas[0], u_exp[0], u_hat[0])
        rho_air = isa_density(-Y[:, _Z])
        mf = ac.mass_kg * F_meas
        da = 1e-4
        # one model call: expected surfaces at the measured state, and alpha + da for the lift slope
        F, _ = self.aero.forces_moments(np.tile(Y[:, _V], 2), np.concatenate([Y[:, _ALPHA], Y[:, _ALPHA] + da]),
                                        np.tile(Y[:, _BETA], 2), np.tile(Y[:, 5:8], (2, 1)), np.tile(u_exp, (2, 1)),
                                        np.tile(rho_air, 2))
        F0, dFz = F[:N], (F[N:, 2] - F[:N, 2]) / da
        qS = 0.5 * rho_air * Y[:, _V] ** 2 * ac.wing_area_m2
        ca, sa = np.cos(Y[:, _ALPHA]), np.sin(Y[:, _ALPHA])
        dC = (u_hat - u_exp)[:, None, :] * self._ctrl3[None]          # (N, 3, 6): dCL, dCD, dCY per surface
        dF = qS[:, None, None] * np.stack([-dC[:, 1] * ca[:, None] + dC[:, 0] * sa[:, None], dC[:, 2],
                                           -dC[:, 1] * sa[:, None] - dC[:, 0] * ca[:, None]], axis=1)
        dF[..., 0] = 0.0                                               # h = 0: healthy (the throttle is not a force here)
        par = (mf - F0)[:, :, None] - dF                              # (N, 3, 6)
        a = self._a_f
        self._rho_h = a * self._rho_h + (1.0 - a) * par
        score = np.maximum(np.abs(self._rho_h[:, 2]) / self._thr[1], np.abs(self._rho_h[:, 1]) / self._thr[2])
        best = np.argmin(score, axis=1)
        rows = np.arange(N)
        self._rho = self._rho_h[rows, :, best]
        Fb = F0 + dF[rows, :, best]
        # the lift equation solved for V (lift ~ V^2) and for alpha (one Newton step on the lift slope)
        ratio = np.where(Fb[:, 2] < 0, mf[:, 2] / np.where(Fb[:, 2] < 0, Fb[:, 2], -1.0), 1.0)
        vh = Y[:, _V] * np.sqrt(np.clip(ratio, 0.05, 20.0))
        ah = Y[:, _ALPHA] + (mf[:, 2] - Fb[:, 2]) / np.where(dFz != 0, dFz, -1.0)
        sb = np.array(u_exp, float)
        sb[rows, best] = u_hat[rows, best]
        F2, _ = self.aero.forces_moments(np.concatenate([vh, Y[:, _V]]), np.concatenate([Y[:, _ALPHA], ah]),
                                         np.tile(Y[:, _BETA], 2), np.tile(Y[:, 5:8], (2, 1)), np.tile(sb, (2, 1)),
                                         np.tile(rho_air, 2))
        dFy = ac.aero["CY_beta"] * qS
        bh = Y[:, _BETA] + (mf[:, 1] - Fb[:, 1]) / np.where(dFy != 0, dFy, 1.0)
        self._alt = a * self._alt + (1.0 - a) * (mf[:, :1] - np.stack([F2[:N, 0], F2[N:, 0]], axis=1))
        self._hat = a * self._hat + (1.0 - a) * np.stack([vh, ah, bh], axis=1)

    def _forces_one(self, y, f, u_exp, u_hat):
        """:meth:`_forces` for one flight on floats (the same arithmetic; the vector form costs 1 ms a step)."""
        one, ac, a = self._one, self.ac, self._a_f
        V, al, be, p, q, r = (float(v) for v in y[2:8])
        rho_air = one.density(-float(y[_Z]))
        ue = [float(v) for v in u_exp]
        m = ac.mass_kg
        mf = (m * float(f[0]), m * float(f[1]), m * float(f[2]))
        da = 1e-4
        F0 = one.forces_moments(V, al, be, p, q, r, ue, rho_air)[0]
        Fz_da = one.forces_moments(V, al + da, be, p, q, r, ue, rho_air)[0][2]
        qS = 0.5 * rho_air * (V * V) * ac.wing_area_m2
        ca, sa = math.cos(al), math.sin(al)
        ctrl = self._ctrl3
        rh = self._rho_h[0]
        par = (mf[0] - F0[0], mf[1] - F0[1], mf[2] - F0[2])
        best, best_score, dFb = 0, math.inf, (0.0, 0.0, 0.0)
        tz, ty = self._thr[1], self._thr[2]
        for j in range(6):
            if j == 0:
                d = (0.0, 0.0, 0.0)
            else:
                dl = float(u_hat[j]) - ue[j]
                cl, cd, cy = ctrl[0, j] * dl, ctrl[1, j] * dl, ctrl[2, j] * dl
                d = (qS * (-cd * ca + cl * sa), qS * cy, qS * (-cd * sa - cl * ca))
            for i in range(3):
                rh[i, j] = a * rh[i, j] + (1.0 - a) * (par[i] - d[i])
            score = max(abs(rh[2, j]) / tz, abs(rh[1, j]) / ty)
            if score < best_score:
                best, best_score, dFb = j, score, d
        self._rho[0] = rh[:, best]
        Fb = (F0[0] + dFb[0], F0[1] + dFb[1], F0[2] + dFb[2])
        ratio = mf[2] / Fb[2] if Fb[2] < 0 else 1.0
        vh = V * math.sqrt(min(max(ratio, 0.05), 20.0))
        dFz = (Fz_da - F0[2]) / da
        ah = al + (mf[2] - Fb[2]) / (dFz if dFz != 0 else -1.0)
        sb = list(ue)
        sb[best] = float(u_hat[best])
        Fv = one.forces_moments(vh, al, be, p, q, r, sb, rho_air)[0][0]
        Fa = one.forces_moments(V, ah, be, p, q, r, sb, rho_air)[0][0]
        dFy = ac.aero["CY_beta"] * qS
        bh = be + (mf[1] - Fb[1]) / (dFy if dFy != 0 else 1.0)
        alt, hat = self._alt[0], self._hat[0]
        alt[0] = a * alt[0] + (1.0 - a) * (mf[0] - Fv)
        alt[1] = a * alt[1] + (1.0 - a) * (mf[0] - Fa)
        hat[0] = a * hat[0] + (1.0 - a) * vh
        hat[1] = a * hat[1] + (1.0 - a) * ah
        hat[2] = a * hat[2] + (1.0 - a) * bh

    def _climb(self, Y):
        if Y.shape[0] == 1:
            return self._climb_one(Y[0])
        hdot = Y[:, _V] * flight_path_sine(Y[:, _PHI], Y[:, _THETA], Y[:, _ALPHA], Y[:, _BETA])
        e = -Y[:, _Z] - self._h
        # an isolated barometer no longer steers the height: the GPS does, else the air data alone
        lost = self._index == _Z
        e[lost] = np.where(np.isfinite(self._hg[lost]), self._hg[lost] - self._h[lost], 0.0)
        self._hk = np.where(lost & ~np.isfinite(self._hg), 0.0, self._hk + self.dt * self._c2 * e)
        self._h = self._h + self.dt * (hdot + self._hk + self._c1 * e)
        return np.abs(self._hk)

    def _climb_one(self, y):
        """:meth:`_climb` for one flight on floats."""
        phi, th, V, al, be = (float(v) for v in y[:5])
        hdot = V * flight_path_sine(phi, th, al, be)
        h, hk = float(self._h[0]), float(self._hk[0])
        if self._index[0] == _Z:
            hg = float(self._hg[0])
            if math.isfinite(hg):
                e = hg - h
                hk = hk + self.dt * self._c2 * e
            else:
                e, hk = 0.0, 0.0
        else:
            e = -float(y[_Z]) - h
            hk = hk + self.dt * self._c2 * e
        self._hk[0] = hk
        self._h[0] = h + self.dt * (hdot + hk + self._c1 * e)
        return np.array([abs(hk)])

    def _dead_reckoning(self, t, Y, quiet):
        """Gyro-only attitude since the kinematic statistic rose, and the line fit of measured minus it.

        A gyro bias makes ``D = measured - dead-reckoned`` a ramp (slope ``-M b``);
        a step in an attitude channel makes it a constant (the step), which the
        PI filter's integral alone cannot tell from a short gyro bias.
        """
        if quiet.any():
            self._dr[quiet] = self._att[quiet]
            self._dr_t0[quiet] = t
            self._dr_sum[quiet] = 0.0
        live = ~quiet
        if not live.any():
            return
        self._dr[live] += self.dt * self._rate[live]
        D = Y[live][:, [_PHI, _THETA]] - self._dr[live]
        D[:, 0] = np.remainder(D[:, 0] + math.pi, 2 * math.pi) - math.pi
        tau = (t - self._dr_t0[live])[:, None]
        self._dr_sum[live] += np.concatenate([np.ones_like(tau), tau, tau * tau, D, tau * D], axis=1)

    def _line_fit(self, i):
        """(slope (2,), mean (2,)) of ``D`` over flight ``i``'s dead-reckoning window; None while it is short."""
        n, st, stt = self._dr_sum[i, :3]
        sd, std = self._dr_sum[i, 3:5], self._dr_sum[i, 5:7]
        den = n * stt - st * st
        if n < 3 or den <= 0.0:
            return None
        return (n * std - st * sd) / den, sd / n

    def _thrust(self, Y, F_meas):
        """The accelerometer's specific force along the air velocity against the pitot's airspeed rate.

        ``V' = f . e_V - g sin(gamma)`` (constant wind) with ``e_V`` the air
        velocity's direction in body axes: a complementary filter integrates it
        and follows the pitot; its integral state is the acceleration the
        accelerometer adds along ``e_V`` (an ``accel_x`` bias ``b`` gives about
        ``b cos(alpha) cos(beta)``).  A thrust change moves both sides alike.
        Gusts are in it as the wind's rate of change.
        """
        phi, th, V, al, be = (Y[:, k] for k in range(5))
        ca, sa, cb, sb = np.cos(al), np.sin(al), np.cos(be), np.sin(be)
        fw = F_meas[:, 0] * ca * cb + F_meas[:, 1] * sb + F_meas[:, 2] * sa * cb
        sg = flight_path_sine(phi, th, al, be)
        e = V - self._vp
        e[self._index == _V] = 0.0  # an isolated pitot no longer steers it
        self._vk = self._vk + self.dt * self._t2 * e
        self._vp = self._vp + self.dt * (fw - _G * sg + self._vk + self._t1 * e)
        return np.abs(self._vk)

    #: Natural frequency (rad/s) of a frozen gyro's observer (damping 1).
    GYRO_OBSERVER_RAD_S = 6.0

    def _frozen_gyros(self, Y, F_meas, u_exp):
        """Advance the observer of each flight whose isolated gyro is frozen.

        The rate's derivative is Euler's rotational equation with the
        aerodynamic moments of the model at the measured air data, the other
        gyros and the *expected* surface positions (the commands through the
        servo model; the UIDFOs' estimates are made from the faulty gyro, and
        fed back they make the two estimators a loop that diverges).  No
        linearisation: its trim offsets alone put 1-3 deg/s on the rate.  The correction is the
        attitude angle the rate drives (phi for p, theta for q) or, for r, the
        sideslip (``beta' = (f_y + g cos(theta) sin(phi)) / V + p sin(alpha) - r cos(alpha)``).
        """
        rows = np.flatnonzero(np.isin(self._index, _GYROS) & (self._family == _FROZEN))
        if not rows.size:
            return
        one = self._one
        J, Ji = one.J, one.Jinv
        w = self.GYRO_OBSERVER_RAD_S
        l1, l2 = 2.0 * w, w * w
        for i in rows:
            j, o = int(self._index[i]), self._gyro_obs[i]
            y = [float(v) for v in Y[i]]
            y[j] = float(o[1])
            phi, th, V, al, be, p, q, r = y[:8]
            V = max(V, 1.0)
            _, mom = one.forces_moments(V, al, be, p, q, r, [float(v) for v in u_exp[i]], one.density(-y[_Z]))
            wv = (p, q, r)
            Jw = [sum(J[a][b] * wv[b] for b in range(3)) for a in range(3)]
            gyro = (wv[1] * Jw[2] - wv[2] * Jw[1], wv[2] * Jw[0] - wv[0] * Jw[2], wv[0] * Jw[1] - wv[1] * Jw[0])
            k = _GYROS.index(j)
            rate_dot = sum(Ji[k][b] * (mom[b] - gyro[b]) for b in range(3))
            if j == _P:
                meas, aux_rate, gain = phi, p + math.tan(th) * (q * math.sin(phi) + r * math.cos(phi)), 1.0
            elif j == _Q:
                meas, aux_rate, gain = th, q * math.cos(phi) - r * math.sin(phi), math.cos(phi)
            else:
                meas = be
                aux_rate = (float(F_meas[i, 1]) + _G * math.cos(th) * math.sin(phi)) / V + p * math.sin(al) \
                    - r * math.cos(al)
                gain = -math.cos(al)
            e = meas - o[0]
            if j == _P:
                e = (e + math.pi) % (2 * math.pi) - math.pi
            o[0] += self.dt * (aux_rate + l1 * e)
            o[1] += self.dt * (rate_dot + l2 * e / gain)

    def _samples(self, Y, F_meas):
        v = np.concatenate([Y, F_meas[:, :1]], axis=1)
        if self._last is None:
            self._last = v
        d = v - self._last
        d[:, _PHI] = np.remainder(d[:, _PHI] + math.pi, 2 * math.pi) - math.pi
        self._same = np.where(d == 0.0, self._same + 1, 0)
        # second differences: white noise has 6 sigma^2 of them, a manoeuvre's smooth motion almost none
        # (first differences of the rate gyros in a rudder hard-over are ten times their noise)
        d2 = d - self._dlast
        self._msd = self._a_n * self._msd + (1.0 - self._a_n) * d2 * d2
        self._last, self._dlast = v, d
        frozen = (self._same * self.dt >= self.s.frozen_s) & self._noisy[:, None]
        return frozen, self._msd / self._noise_thr

    # -- step ------------------------------------------------------------------------------------------
    def step(self, t: float, y, f, u_exp, u_hat, h_gps=None):
        """Update with this sample; returns the measurements to use (reconstructed once a sensor is isolated).

        ``h_gps`` (m, up; (N,) in a batch): the GPS height, the barometer's reference (None: no GPS).
        """
        N = len(self._index)
        Y = np.asarray(y, float).reshape(N, 9)
        F_meas = np.asarray(f, float).reshape(N, 3)
        self._y = Y
        if h_gps is not None:
            self._hg = np.asarray(h_gps, float).reshape(N)
            self._bg = self._a_g * self._bg + (1.0 - self._a_g) * (-Y[:, _Z] - self._hg)
        kin = self._kinematics(Y)
        self._M_lp = self._M.copy() if self._M_lp is None else self._a_m * self._M_lp + (1.0 - self._a_m) * self._M
        self._forces(Y, F_meas, np.asarray(u_exp, float).reshape(N, 6), np.asarray(u_hat, float).reshape(N, 6))
        Yc = self.corrected(Y) if (self._index >= 0).any() else Y  # the air-data filters on the reconstruction
        climb = self._climb(Yc)
        thrust = self._thrust(Yc, F_meas)
        frozen, noise = self._samples(Y, F_meas)
        st = self._stats
        st[:, _KIN] = kin / self._thr[0]
        st[:, _LIFT] = np.abs(self._rho[:, 2]) / self._thr[1]
        st[:, _SIDE] = np.abs(self._rho[:, 1]) / self._thr[2]
        st[:, _CLIMB] = climb / self._thr[3]
        st[:, _THRUST] = thrust / self._thr[4]
        st[:, _BARO] = np.abs(self._bg) / self._thr[5]
        st[:, _NOISE] = noise.max(axis=1)
        st[:, _FROZEN] = frozen.any(axis=1) * 2.0
        self._dead_reckoning(t, Y, (st[:, _KIN] < _KIN_QUIET) | (self._index >= 0))
        self._frozen_gyros(Y, F_meas, np.asarray(u_exp, float).reshape(N, 6))
        out = self.corrected(Y)
        if t < self.s.arm_after_s:
            return out.reshape(np.shape(y))
        live = self._index < 0
        over = live & (st.max(axis=1) > 1.0)
        self._over = np.where(over, self._over + 1, 0)
        rise = self._over * self.dt >= self.s.persist_s
        for i in np.flatnonzero(rise & ~self._alarm & live):
            if self._detection_time_s[i] is None:
                self._detection_time_s[i] = float(t)
        self._alarm = np.where(live, rise, self._alarm)
        for i in np.flatnonzero(live & ~self._alarm & (self._cand >= 0)):
            self._cand[i], self._cand_n[i], self._candidates[i] = -1, 0, []
        for i in np.flatnonzero(self._alarm & live):
            cands = self._hypotheses(i, frozen[i], noise[i], t)
            self._candidates[i] = [f"sensor:{SENSOR_NAMES[c]}" for c in cands]
            one = cands[0] if len(cands) == 1 else -1
            self._cand_n[i] = self._cand_n[i] + 1 if (one >= 0 and one == self._cand[i]) else int(one >= 0)
            self._cand[i] = one
            if one >= 0 and self._cand_n[i] * self.dt >= self.s.isolate_hold_s:
                self._family[i] = int(np.argmax(st[i, :_FROZEN])) if not frozen[i].any() else _FROZEN
                if one in (_PHI, _THETA) and self._family[i] == _KIN:
                    self._angle_bias[i] = self._line_fit(i)[1][(_PHI, _THETA).index(one)]
                if one == _Z and np.isfinite(self._hg[i]):  # the height restarts from the GPS it follows from now
                    self._h[i], self._hk[i] = self._hg[i], 0.0
                if one in _GYROS and self._family[i] == _FROZEN:  # the observer starts at the frozen reading
                    aux = {_P: _PHI, _Q: _THETA, _R: _BETA}[one]
                    self._gyro_obs[i] = (Y[i, aux], Y[i, one])
                self._isolated[i] = f"sensor:{SENSOR_NAMES[one]}"
                self._isolation_time_s[i] = float(t)
                self._index[i] = one
                out[i] = self.corrected(Y[i:i + 1], rows=[i])[0]
        return out.reshape(np.shape(y))

    def _hypotheses(self, i, frozen, noise, t) -> list:
        """Candidate sensors of flight ``i`` (indices into SENSOR_NAMES)."""
        if frozen.any():
            return [int(c) for c in np.flatnonzero(frozen)]
        st = self._stats[i]
        fam = int(np.argmax(st[:_FROZEN]))
        if fam == _NOISE:
            return [int(np.argmax(noise))]
        if fam == _THRUST:
            return [len(SENSOR_NAMES) - 1]  # accel_x
        if fam == _BARO:
            return [_Z]
        if fam == _KIN:
            # a gyro bias is a ramp of measured minus dead-reckoned attitude, an attitude step a constant:
            # wait for the window that tells them apart (attitude noise ~0.3 deg: the slope's error is
            # ~0.1 deg/s over 1 s)
            if t - self._dr_t0[i] < self.s.angle_window_s - 1e-9:
                return []
            fit = self._line_fit(i)
            if fit is None:
                return []
            slope, level = fit
            if np.linalg.norm(slope) < self.s.angle_ramp_rad_s:
                j = int(np.argmax(np.abs(level)))
                return [(_PHI, _THETA)[j]] if abs(level[j]) >= self.s.angle_threshold_rad else []
            M, k, thr = self._M[i], self._k[i], self._thr[0]
            # the fit compares k, which settles in about 2 s, with the kinematic matrix of *now*: while the
            # attitude moves (a roll-in, a roll-out) an r bias seen in the bank fits q after it; wait
            if np.max(np.abs(M - self._M_lp[i])) > 0.05:
                return []
            fits = []
            for j, g in enumerate(_GYROS):
                c = M[:, j]
                cc = float(c @ c)
                b = -float(c @ k) / cc if cc > 1e-12 else 0.0
                miss = float(np.linalg.norm(-k - c * b)) / thr
                fits.append((miss, g, b))
            # a gyro bias beyond 30 deg/s is not a bias (the rate would be far off its range)
            ok = sorted(x for x in fits if x[0] < 0.5 and abs(x[2]) < math.radians(30.0))
            if len(ok) > 1 and ok[1][0] - ok[0][0] < 0.3:
                return [x[1] for x in ok]
            return [ok[0][1]] if ok else []
        if fam == _SIDE:
            return [_BETA]
        if fam == _CLIMB:
            return [_Z]
        # lift: airspeed or alpha, by the drag axis each reconstruction leaves
        dv, da = np.abs(self._alt[i])
        return [_V] if dv < da else [_ALPHA]

    def _gyro_bias(self, rows, g):
        c = self._M[rows, :, _GYROS.index(g)]
        cc = np.sum(c * c, axis=-1)
        return -np.sum(c * self._k[rows], axis=-1) / np.where(cc > 1e-12, cc, 1.0)

    def _fault_estimate(self, i: int):
        """Flight ``i``'s reading minus reconstruction of the isolated sensor (SI); None before an isolation,
        for the accelerometer, and for a noisy channel (no fault size to estimate)."""
        j = self._index[i]
        if j < 0 or self._family[i] == _NOISE:
            return None
        if j > _Z:  # accel_x: the integral state along e_V, back to the body x axis
            y = self._y[i]
            return float(-self._vk[i] / max(math.cos(y[_ALPHA]) * math.cos(y[_BETA]), 0.5))
        y = self._y[i:i + 1]
        return float(y[0, j] - self.corrected(y, rows=[i])[0, j])

    @property
    def estimate(self):
        """The isolated sensor's current fault estimate (SI: reading minus reconstruction), None before."""
        return self._fault_estimate(0) if self._single else [self._fault_estimate(i) for i in range(len(self._index))]

    def corrected(self, y, rows=None) -> np.ndarray:
        """``y`` (rows ``rows`` of the batch) with each isolated sensor's reading replaced by its reconstruction."""
        Y = np.array(y, float).reshape(-1, 9)
        rows = np.arange(len(self._index)) if rows is None else np.asarray(rows)
        idx = self._index[rows]
        if not (idx >= 0).any():
            return Y
        for a in np.flatnonzero(idx >= 0):
            i, j = rows[a], idx[a]
            if j in _GYROS and self._family[i] == _FROZEN:
                Y[a, j] = self._gyro_obs[i, 1]
            elif j in _GYROS:
                Y[a, j] -= self._gyro_bias([i], j)[0]
            elif j in (_V, _ALPHA, _BETA):
                Y[a, j] = self._hat[i, (_V, _ALPHA, _BETA).index(j)]
            elif j == _Z:
                Y[a, j] = -self._h[i]
            elif j in (_PHI, _THETA) and self._family[i] == _KIN:
                Y[a, j] -= self._angle_bias[i]
        return Y

    def corrected_f_x(self, f_x):
        """The body-x specific force (m/s^2; (N,) in a batch) with an isolated ``accel_x`` bias removed."""
        f = np.array(f_x, float).reshape(-1)
        for i in np.flatnonzero(self._index == len(SENSOR_NAMES) - 1):
            if self._family[i] == _THRUST:
                f[i] -= self._fault_estimate(i)
        return f.reshape(np.shape(f_x))
