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

from uav_fdi.batching import clip, per_flight
from uav_fdi.defaults import PERSIST_S, SENSOR_ARM_AFTER_S, SENSOR_ISOLATE_HOLD_S
from uav_fdi.dynamics.aero import AeroModel
from uav_fdi.dynamics.atmosphere import _LAPSE, _P0, _T0, G0
from uav_fdi.dynamics.atmosphere import _R as _R_AIR
from uav_fdi.dynamics.interface import SENSOR_NAMES, SENSOR_USER_UNITS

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
    persist_s: float = PERSIST_S
    isolate_hold_s: float = SENSOR_ISOLATE_HOLD_S
    arm_after_s: float = SENSOR_ARM_AFTER_S
    pre_alarm: float = 0.6
    settle_s: float = 3.0

    def to_dict(self) -> dict:
        return {f.name: (list(getattr(self, f.name)) if f.name == "noise_threshold" else getattr(self, f.name))
                for f in fields(self)}


#: The measured channel each complementary filter follows: the attitude (kinematic), the airspeed (thrust
#: axis), the height (climb rate, in Z: down).
_CF_COLS = np.array([_PHI, _THETA, _V, _Z])
_ACCEL = len(SENSOR_NAMES) - 1
#: What replaces an isolated sensor's reading (:meth:`SensorMonitor._regroup`): a frozen gyro's observer, a gyro
#: minus its bias, air data from the force equations, the integrated height, an attitude minus its step, and
#: (body-x force only) the accelerometer minus its bias.
_FIX_OBS, _FIX_BIAS, _FIX_AIR, _FIX_Z, _FIX_ANGLE, _FIX_ACCEL = range(6)
#: The families of the pre-alarm (all but the baro-GPS one).
_FAST = np.array([k for k in range(len(FAMILIES)) if k != _BARO])
#: Column layout of the first low-pass bank: force parity per hypothesis (3 x 6), M (2 x 3), the mean square
#: second differences (10), the barometric minus GPS height.
_LP_RHO, _LP_M, _LP_MSD, _LP_BG, _LP1 = slice(0, 18), slice(18, 24), slice(24, 34), 34, 35
#: The measured angles each step takes one sine and one cosine of: phi, theta, beta, alpha, alpha + da.
_ANG_COLS = np.array([_PHI, _THETA, _BETA, _ALPHA, _ALPHA])


class SensorMonitor:
    """The residual families, the sensor hypotheses and the reconstruction (see the module docstring).

    One flight: ``step`` takes ``y`` (9,), ``f`` (3,), ``u_exp`` and ``u_hat``
    (6,).  A batch: ``reset(x0, n=N)``, then (N, 9), (N, 3), (N, 6) arrays.  One
    flight is the batch of one: every step is the same array operations
    whatever N.  The four complementary filters (kinematic phi and theta,
    thrust axis, climb rate) are one stacked filter on (N, 4) arrays, the
    first-order low-passes two banks, and the aerodynamic model is evaluated
    at all the points a step needs in two array passes (:class:`~uav_fdi.dynamics.aero.AeroModel`'s
    :meth:`~uav_fdi.dynamics.aero.AeroModel.static` and :meth:`~uav_fdi.dynamics.aero.AeroModel.features`).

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
    #: Natural frequency (rad/s) of a frozen gyro's observer (damping 1).
    GYRO_OBSERVER_RAD_S = 6.0
    #: The step of alpha of the lift slope's finite difference, rad.
    _DA = 1e-4

    def __init__(self, ac, dt: float, noise=True, settings: SensorMonitorSettings | None = None):
        self.ac = ac
        self.aero = AeroModel(ac)
        self.dt = float(dt)
        self.noise = noise
        self.s = s = settings or SensorMonitorSettings()
        self._mass = float(ac.mass_kg)
        self._J, self._Jinv = np.asarray(ac.inertia_kgm2, float), np.linalg.inv(ac.inertia_kgm2)
        self._W3 = np.ascontiguousarray(self.aero.W[:, :3])      # (CL, CD, CY): their linear parts
        self._ctrl_ld = np.ascontiguousarray(self.aero._ctrl[:2].T)  # (6, 2): CL, CD per unit of each actuator
        hyp = self.aero._ctrl[:3].copy()
        hyp[:, 0] = 0.0  # hypothesis 0 is "healthy" (the throttle is not a force hypothesis)
        self._ctrl_hyp = hyp
        self._CY_beta = float(ac.aero["CY_beta"])
        # the stacked complementary filters, columns (phi, theta, V, Z): e = y - x (phi wrapped),
        # k <- k + dt w^2 e, x <- x + dt (drive + k + 2 w e)
        w = np.array([s.kinematic_rad_s, s.kinematic_rad_s, s.thrust_rad_s, s.climb_rad_s])
        self._cf_l1, self._cf_g2 = 2.0 * w, self.dt * (w * w)
        a1 = np.empty(_LP1)
        a1[_LP_RHO] = math.exp(-s.force_lowpass_rad_s * self.dt)
        a1[_LP_M] = math.exp(-self.dt / 1.0)
        a1[_LP_MSD] = math.exp(-self.dt / s.noise_window_s)
        a1[_LP_BG] = math.exp(-self.dt / s.baro_gps_lowpass_s)
        self._a1 = (a1, 1.0 - a1)
        a1n = a1.copy()
        a1n[_LP_BG] = 1.0  # without a GPS height the baro-GPS difference holds
        self._a1_nogps = (a1n, 1.0 - a1n)
        self._a2 = (a1[0], 1.0 - a1[0])
        self._noise_thr = np.asarray(s.noise_threshold, float)
        self._thr = np.array([s.gyro_bias_threshold_rad_s, s.lift_threshold_N, s.side_threshold_N,
                              s.climb_threshold_mps, s.thrust_threshold_mps2, s.baro_gps_threshold_m])
        self._thr_ls = self._thr[[1, 2]][:, None]     # lift, side
        self._thr_ct = self._thr[[3, 4]]              # climb, thrust
        self._thr_cb = self._thr[3:6].copy()          # climb, thrust, baro
        # a channel is frozen after this many unchanged samples (the least n with n dt >= frozen_s)
        n_fr = max(int(s.frozen_s / self.dt) - 1, 0)
        while n_fr * self.dt < s.frozen_s:
            n_fr += 1
        self._frozen_n = n_fr
        self.reset()

    # -- state ----------------------------------------------------------------------------------------
    def reset(self, x0=None, n=None) -> None:
        self._single = n is None
        N = 1 if n is None else int(n)
        x0 = np.zeros(9) if x0 is None else np.asarray(x0, float)
        X = np.broadcast_to(x0, (N, 9))
        self._noisy = np.broadcast_to(np.asarray(self.noise, bool), (N,)).copy()
        self._cf_x = X[:, _CF_COLS].copy()         # the filters' phi, theta, airspeed, Z (Z = -height)
        self._cf_k = np.zeros((N, 4))              # their integrals: the phi, theta rates the gyros miss; the
        #                                            acceleration along the air velocity the accelerometer misses;
        #                                            the sink rate the air data miss
        self._drive = np.zeros((N, 4))             # the filters' drives; columns 0-1 the gyros' attitude rates
        self._dr = X[:, [_PHI, _THETA]].copy()     # gyro dead reckoning since the kinematic statistic rose
        self._dr_t0 = np.zeros(N)
        self._dr_sum = np.zeros((N, 7))            # sums for the line fit: n, t, t^2, D_phi, D_theta, tD_phi, tD_theta
        self._angle_bias = np.zeros(N)             # an isolated attitude channel's step, rad
        self._gyro_obs = np.zeros((N, 2))          # a frozen gyro's observer: (phi, theta or beta) and the rate
        self._hg = np.full(N, np.nan)              # the last GPS height (NaN: none)
        self._lp = np.zeros((N, _LP1))             # low-pass bank 1 (columns _LP_*)
        self._lp_in = np.zeros((N, _LP1))          # its inputs; the kinematic matrix M of now lives there
        self._lp_in[:, _LP_M] = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._alt_hat = np.zeros((N, 5))           # low-pass bank 2: drag-axis parity under H_V, H_alpha; V, alpha, beta
        self._alt_hat[:, 2:] = X[:, [_V, _ALPHA, _BETA]]
        self._alt_hat_in = np.zeros((N, 5))
        self._last = None
        self._dlast = np.zeros((N, 10))
        self._same = np.zeros((N, 10), dtype=int)
        self._over = np.zeros(N, dtype=int)
        self._cand = np.full(N, -1)
        self._cand_n = np.zeros(N, dtype=int)
        self._cand_list = np.full((N, len(SENSOR_NAMES)), -1)  # the candidates in their order, -1 padded
        self._alarm = np.zeros(N, dtype=bool)
        self._index = np.full(N, -1)
        self._family = np.full(N, -1)              # the family that made the isolation
        self._iso_t = np.full(N, np.inf)
        self._detection_time_s = [None] * N
        self._isolated = [None] * N
        self._isolation_time_s = [None] * N
        self._M_started = False
        self._y = X.copy()
        self._stats = np.zeros((N, len(FAMILIES)))
        self._pending = False
        self._views()

    def _views(self) -> None:
        """Named views into the stacked arrays, the work buffers and the correction groups (after a reset or a copy)."""
        N = len(self._index)
        self._n, self._rows = N, np.arange(N)
        self._rho_h = self._lp[:, _LP_RHO].reshape(N, 3, 6)        # low-passed force parity per hypothesis, N
        self._M_lp = self._lp[:, _LP_M].reshape(N, 2, 3)           # M low-passed over 1 s
        self._msd = self._lp[:, _LP_MSD]                           # mean square of second differences
        self._bg = self._lp[:, _LP_BG]                             # low-passed barometric minus GPS height, m
        self._M = self._lp_in[:, _LP_M].reshape(N, 2, 3)
        self._par = self._lp_in[:, _LP_RHO].reshape(N, 3, 6)
        self._k, self._vk = self._cf_k[:, :2], self._cf_k[:, 2]
        self._att, self._vp = self._cf_x[:, :2], self._cf_x[:, 2]
        self._rate = self._drive[:, :2]
        self._ang = np.empty((N, 5))          # phi, theta, beta, alpha, alpha + da
        self._trig = np.empty((N, 2, 5))      # their sines, cosines
        self._ang_a = self._ang[:, 3:5]
        self._trig_a = (self._trig[:, 0, 3:5], self._trig[:, 1, 3:5])
        self._sc_phi = self._trig[:, :, 0]
        self._kk = np.empty((N, 2))
        self._phi_feat = np.ones((N, 12))
        self._F0 = np.empty((N, 3))
        self._dF = np.empty((N, 3, 6))
        self._sc = np.empty((N, 2, 2))
        self._den = np.empty((N, 2))
        self._V2 = np.empty((N, 2))
        self._upd = np.empty((N, 4))
        self._ang2 = np.empty((N, 2))
        self._trig2 = np.empty((N, 2, 2))
        self._sc2 = np.empty((N, 2, 2))
        self._regroup()

    #: Views and work buffers (rebuilt by :meth:`_views`, not pickled: a pickled view would be a copy).
    _DERIVED = ("_rho_h", "_M_lp", "_msd", "_bg", "_M", "_par", "_k", "_vk", "_att", "_vp", "_rate", "_ang", "_trig",
                "_phi_feat", "_F0", "_dF", "_sc", "_den", "_V2", "_upd", "_ang2", "_trig2", "_sc2", "_fix", "_fix_y",
                "_ang_a", "_trig_a", "_sc_phi", "_kk",
                "_fix_angles", "_rows_V", "_rows_Z", "_iso", "_n", "_rows", "_any_iso", "_fix_moving")

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k not in self._DERIVED}

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._views()

    @property
    def _h(self):
        """The integrated height, m (up)."""
        return -self._cf_x[:, 3]

    @property
    def _hk(self):
        """The climb rate the air data miss, m/s."""
        return -self._cf_k[:, 3]

    @property
    def _hat(self):
        """Low-passed V, alpha, beta from the force equations."""
        return self._alt_hat[:, 2:]

    @property
    def _alt(self):
        """Low-passed drag-axis parity under H_V, H_alpha, N."""
        return self._alt_hat[:, :2]

    @property
    def _candidates(self):
        return [[f"sensor:{SENSOR_NAMES[c]}" for c in row if c >= 0] for row in self._cand_list.tolist()]

    def _regroup(self) -> None:
        """The flights of each correction kind (:data:`_FIX_OBS` ...), with the column each replaces."""
        j, fam = self._index, self._family
        gyro = (j >= _P) & (j <= _R)
        kinds = {_FIX_OBS: gyro & (fam == _FROZEN), _FIX_BIAS: gyro & (fam != _FROZEN),
                 _FIX_AIR: (j >= _V) & (j <= _BETA), _FIX_Z: j == _Z,
                 _FIX_ANGLE: ((j == _PHI) | (j == _THETA)) & (fam == _KIN), _FIX_ACCEL: (j == _ACCEL) & (fam == _THRUST)}
        self._fix = [(k, np.flatnonzero(m), j[m]) for k, m in kinds.items() if m.any()]
        self._fix_y = [g for g in self._fix if g[0] != _FIX_ACCEL]
        self._fix_angles = any(g[0] == _FIX_ANGLE or (g[0] == _FIX_AIR and (g[2] != _V).any()) for g in self._fix)
        self._rows_V = np.flatnonzero(j == _V)
        self._rows_Z = np.flatnonzero(j == _Z)
        self._iso = j >= 0
        self._any_iso = bool(self._iso.any())
        self._fix_moving = any(g[0] in (_FIX_OBS, _FIX_BIAS, _FIX_Z) for g in self._fix_y)

    def set_noise(self, noise) -> None:
        """Whether the sensors are noisy (one flag, or one per flight): the frozen-output test needs noise."""
        self.noise = noise
        self._noisy = np.broadcast_to(np.asarray(noise, bool), self._noisy.shape).copy()

    _ROWS = ("_noisy", "_cf_x", "_cf_k", "_drive", "_dr", "_dr_t0", "_dr_sum", "_angle_bias", "_gyro_obs", "_hg",
             "_lp", "_lp_in", "_alt_hat", "_alt_hat_in", "_last", "_dlast", "_same", "_over", "_cand", "_cand_n",
             "_cand_list", "_alarm", "_index", "_family", "_iso_t", "_y", "_stats")
    _LISTS = ("_detection_time_s", "_isolated", "_isolation_time_s")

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
        out._pending = bool((out._alarm & (out._index < 0)).any() or ((out._cand >= 0) & (out._index < 0)).any())
        out._views()
        return out

    def inhibit_mask(self, t: float) -> np.ndarray:
        """(N,) where the actuator logic must not isolate: a sensor statistic above ``pre_alarm``, the alarm,
        or less than ``settle_s`` since a sensor isolation (the observers settle on the reconstruction)."""
        # the baro-GPS statistic is left out of the pre-alarm: it moves with the GPS wander, over minutes, and a
        # barometer fault moves no actuator residual
        fast = self._stats[:, _FAST].max(axis=1) > self.s.pre_alarm
        if not self._any_iso:
            return self._alarm | fast
        return self._alarm | (fast & ~self._iso) | (self._iso & (t - self._iso_t < self.s.settle_s))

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

    # -- step ------------------------------------------------------------------------------------------
    def step(self, t: float, y, f, u_exp, u_hat, h_gps=None):
        """Update with this sample; returns the measurements to use (reconstructed once a sensor is isolated).

        ``h_gps`` (m, up; (N,) in a batch): the GPS height, the barometer's reference (None: no GPS).
        """
        N, dt = self._n, self.dt
        Y = np.asarray(y, float).reshape(N, 9)
        Fm = np.asarray(f, float).reshape(N, 3)
        UE = np.asarray(u_exp, float).reshape(N, 6)
        UH = np.asarray(u_hat, float).reshape(N, 6)
        self._y = Y
        lp_in = self._lp_in
        a1, b1 = self._a1
        if h_gps is not None:
            self._hg = np.asarray(h_gps, float).reshape(N)
            np.subtract(-Y[:, _Z], self._hg, out=lp_in[:, _LP_BG])
        else:
            a1, b1 = self._a1_nogps
        # one sine and one cosine of every measured angle the step needs: phi, theta, beta, alpha, alpha + da
        ang, trig = self._ang, self._trig
        np.take(Y, _ANG_COLS, axis=1, out=ang)
        ang[:, 4] += self._DA
        np.sin(ang, out=trig[:, 0])
        np.cos(ang, out=trig[:, 1])
        sc_phi = self._sc_phi                                    # (sin phi, cos phi)
        # 1. attitude kinematics: the gyros' attitude rates (Euler) and M
        tt = np.tan(Y[:, _THETA])
        qr = Y[:, 6:8]
        a = qr * sc_phi                                          # q sin(phi), r cos(phi)
        b = qr * sc_phi[:, ::-1]                                 # q cos(phi), r sin(phi)
        rate = self._rate
        np.add(Y[:, _P], tt * (a[:, 0] + a[:, 1]), out=rate[:, 0])
        np.subtract(b[:, 0], b[:, 1], out=rate[:, 1])
        M = self._M
        np.multiply(sc_phi, tt[:, None], out=M[:, 0, 1:])
        M[:, 1, 1] = sc_phi[:, 1]
        np.negative(sc_phi[:, 0], out=M[:, 1, 2])
        # 2. air-data force parity: the model at (V, alpha) and (V, alpha + da), expected surfaces
        aero = self.aero
        V = Y[:, _V]
        tK = _T0 + _LAPSE * Y[:, _Z]
        rho = _P0 * (tK / _T0) ** (G0 / (_LAPSE * _R_AIR)) / (_R_AIR * tK)   # ISA density
        hqS = aero.half_S * rho
        qS = hqS * (V * V)
        C = aero.features(Y, UE, self._phi_feat) @ self._W3      # linear parts of CL, CD, CY
        cc = aero.static(self._ang_a, *self._trig_a, self._sc)
        cc += C[:, :2, None]                                     # (CL, CD) at both points
        rot = trig[:, :, 3:5]                                    # (sin, cos) at both points
        w1 = cc[:, 0:1] * rot                                    # CL sin, CL cos
        w2 = cc[:, 1:2] * rot[:, ::-1]                           # CD cos, CD sin
        fz = (w2[:, 1] + w1[:, 1]) * (-qS)[:, None]
        F0 = self._F0
        np.multiply(qS, w1[:, 0, 0] - w2[:, 0, 0], out=F0[:, 0])
        F0[:, 0] += aero.T_max * UE[:, 0]
        np.multiply(qS, C[:, 2], out=F0[:, 1])
        F0[:, 2] = fz[:, 0]
        mf = self._mass * Fm
        # hypothesis h: surface h at its estimate (the force derivatives times its residual; h = 0 healthy)
        dC = (UH - UE)[:, None, :] * self._ctrl_hyp
        r0 = trig[:, :, 3, None]
        a = dC[:, 0:1] * r0                                      # dCL sin, dCL cos
        b = dC[:, 1:2] * r0[:, ::-1]                             # dCD cos, dCD sin
        dF = self._dF
        np.subtract(a[:, 0], b[:, 0], out=dF[:, 0])
        dF[:, 1] = dC[:, 2]
        np.add(b[:, 1], a[:, 1], out=dF[:, 2])
        dF *= (qS[:, None] * (1.0, 1.0, -1.0))[:, :, None]
        np.subtract((mf - F0)[:, :, None], dF, out=self._par)
        frozen = self._samples(Y, Fm)
        # low-pass bank 1: force parities, M, second differences, baro - GPS
        lp = self._lp
        lp *= a1
        lp += b1 * lp_in
        if not self._M_started:
            self._M_lp[:] = M
            self._M_started = True
        noise = self._msd / self._noise_thr
        st = self._stats
        ab = np.abs(self._rho_h[:, 2:0:-1])                      # |lift|, |side| per hypothesis
        ab /= self._thr_ls
        best = np.maximum(ab[:, 0], ab[:, 1]).argmin(axis=1)     # the hypothesis that explains the most
        rows = self._rows
        st[:, _LIFT:_SIDE + 1] = ab[rows, :, best]
        Fb = F0 + dF[rows, :, best]
        # the lift equation solved for V (lift ~ V^2) and for alpha (one Newton step on the lift slope); sideslip
        neg = Fb[:, 2] < 0
        ratio = np.where(neg, mf[:, 2] / np.where(neg, Fb[:, 2], -1.0), 1.0)
        V2, den, hin = self._V2, self._den, self._alt_hat_in
        np.multiply(V, np.sqrt(clip(ratio, 0.05, 20.0)), out=V2[:, 0])
        V2[:, 1] = V
        np.divide(fz[:, 1] - fz[:, 0], self._DA, out=den[:, 0])
        np.multiply(self._CY_beta, qS, out=den[:, 1])
        den = np.where(den != 0, den, (-1.0, 1.0))
        np.add(Y[:, _ALPHA:_BETA + 1], (mf[:, 2:0:-1] - Fb[:, 2:0:-1]) / den, out=hin[:, 3:5])
        hin[:, 2] = V2[:, 0]
        # the drag axis under H_V (vh, alpha) and H_alpha (V, alpha_hat), the best hypothesis' surfaces
        sb = UE.copy()
        sb[rows, best] = UH[rows, best]
        ang2, trig2 = self._ang2, self._trig2
        ang2[:, 0] = Y[:, _ALPHA]
        ang2[:, 1] = hin[:, 3]
        np.sin(ang2, out=trig2[:, 0])
        np.cos(ang2, out=trig2[:, 1])
        cc2 = aero.static(ang2, trig2[:, 0], trig2[:, 1], self._sc2)
        cc2 += aero.lq_dq[:, None] * ((aero.bcb[1] * Y[:, _Q])[:, None] / (2.0 * V2))[:, None, :]
        cc2 += (sb @ self._ctrl_ld)[:, :, None]
        fx2 = (hqS[:, None] * (V2 * V2)) * (cc2[:, 0] * trig2[:, 0] - cc2[:, 1] * trig2[:, 1])
        fx2 += aero.T_max * sb[:, :1]
        np.subtract(mf[:, :1], fx2, out=hin[:, :2])
        hat = self._alt_hat
        hat *= self._a2[0]
        hat += self._a2[1] * hin
        # 3.-4. the complementary filters: attitude (gyros), airspeed (accelerometer), Z (air-data climb rate);
        # the air-data ones on the reconstruction
        Yc = self._correct(Y.copy()) if self._fix_y else Y
        if self._fix_angles:  # an angle reconstructed: the filters' own sines and cosines
            sph, cph, sth, cth, sbe, cbe, sal, cal = self._trig_of(Yc)
        else:
            sph, cph, sth, cth, sbe, cbe, sal, cal = (trig[:, 0, 0], trig[:, 1, 0], trig[:, 0, 1], trig[:, 1, 1],
                                                      trig[:, 0, 2], trig[:, 1, 2], trig[:, 0, 3], trig[:, 1, 3])
        cacb, sacb = cal * cbe, sal * cbe
        sg = cacb * sth - sbe * sph * cth - sacb * cph * cth     # flight_path_sine
        drive = self._drive
        fw = Fm[:, 0] * cacb + Fm[:, 1] * sbe + Fm[:, 2] * sacb
        np.subtract(fw, _G * sg, out=drive[:, 2])
        np.multiply(Yc[:, _V], sg, out=drive[:, 3])
        np.negative(drive[:, 3], out=drive[:, 3])
        X, K = self._cf_x, self._cf_k
        E = (Y if Yc is Y else np.concatenate([Y[:, :2], Yc[:, 2:]], axis=1))[:, _CF_COLS] - X
        E[:, 0] = np.remainder(E[:, 0] + math.pi, 2 * math.pi) - math.pi
        if self._rows_V.size:                                    # an isolated pitot no longer steers the airspeed
            E[self._rows_V, 2] = 0.0
        lost = self._rows_Z
        if lost.size:  # an isolated barometer no longer steers the height: the GPS does, else the air data alone
            hg = self._hg[lost]
            E[lost, 3] = np.where(np.isfinite(hg), -X[lost, 3] - hg, 0.0)
        K += self._cf_g2 * E
        if lost.size:
            K[lost, 3] = np.where(np.isfinite(self._hg[lost]), K[lost, 3], 0.0)
        upd = np.add(drive, K, out=self._upd)
        upd += self._cf_l1 * E
        upd *= dt
        X += upd
        # -- statistics
        kk = np.multiply(self._k, self._k, out=self._kk)
        kin = st[:, _KIN]
        np.sqrt(np.add(kk[:, 0], kk[:, 1], out=kin), out=kin)
        kin /= self._thr[0]
        cb = st[:, _CLIMB:_BARO + 1]
        np.abs(K[:, 3:1:-1], out=cb[:, :2])
        np.abs(self._bg, out=cb[:, 2])
        cb /= self._thr_cb
        np.max(noise, axis=1, out=st[:, _NOISE])
        np.multiply(np.logical_or.reduce(frozen, axis=1), 2.0, out=st[:, _FROZEN])
        self._dead_reckoning(t, Y, (st[:, _KIN] < _KIN_QUIET) | self._iso)
        if self._fix and self._fix[0][0] == _FIX_OBS:
            self._frozen_gyros(Y, Fm, UE, rho)
        # the reconstruction handed back: the filters' one (Yc) unless a kind moved since (the observer, the
        # kinematic integral, the integrated height)
        out = Yc if (Yc is not Y and not self._fix_moving) else self._correct(Y.copy())
        if t < self.s.arm_after_s:
            return out.reshape(np.shape(y))
        self._decide(t, Y, st, frozen, noise)
        if self._fix and self._iso_changed:
            out = self._correct(Y.copy())
        return out.reshape(np.shape(y))

    @staticmethod
    def _trig_of(Y):
        """sin, cos of phi, theta, beta, alpha of ``Y`` (the reconstruction's angles)."""
        a = Y[:, (_PHI, _THETA, _BETA, _ALPHA)]
        s, c = np.sin(a), np.cos(a)
        return s[:, 0], c[:, 0], s[:, 1], c[:, 1], s[:, 2], c[:, 2], s[:, 3], c[:, 3]

    def _samples(self, Y, F_meas):
        """The frozen channels (N, 10); the squared second differences into low-pass bank 1's inputs."""
        v = np.concatenate([Y, F_meas[:, :1]], axis=1)
        if self._last is None:
            self._last = v
        d = v - self._last
        d[:, _PHI] = np.remainder(d[:, _PHI] + math.pi, 2 * math.pi) - math.pi
        same = self._same
        same += 1
        same *= d == 0.0
        # second differences: white noise has 6 sigma^2 of them, a manoeuvre's smooth motion almost none
        # (first differences of the rate gyros in a rudder hard-over are ten times their noise)
        d2 = d - self._dlast
        np.multiply(d2, d2, out=self._lp_in[:, _LP_MSD])        # low-passed with bank 1
        self._last, self._dlast = v, d
        return (same >= self._frozen_n) & self._noisy[:, None]

    def _dead_reckoning(self, t, Y, quiet):
        """Gyro-only attitude since the kinematic statistic rose, and the line fit of measured minus it.

        A gyro bias makes ``D = measured - dead-reckoned`` a ramp (slope ``-M b``);
        a step in an attitude channel makes it a constant (the step), which the
        PI filter's integral alone cannot tell from a short gyro bias.
        """
        if quiet.all():
            self._dr[:] = self._att
            self._dr_t0.fill(t)
            self._dr_sum.fill(0.0)
            return
        q = quiet[:, None]
        self._dr = np.where(q, self._att, self._dr + self.dt * self._rate)
        self._dr_t0 = np.where(quiet, t, self._dr_t0)
        D = Y[:, :2] - self._dr
        D[:, 0] = np.remainder(D[:, 0] + math.pi, 2 * math.pi) - math.pi
        tau = (t - self._dr_t0)[:, None]
        inc = np.concatenate([np.ones_like(tau), tau, tau * tau, D, tau * D], axis=1)
        self._dr_sum = np.where(q, 0.0, self._dr_sum + inc)

    def _line_fit(self, i):
        """(slope (2,), mean (2,)) of ``D`` over flight ``i``'s dead-reckoning window; None while it is short."""
        n, st, stt = self._dr_sum[i, :3]
        sd, std = self._dr_sum[i, 3:5], self._dr_sum[i, 5:7]
        den = n * stt - st * st
        if n < 3 or den <= 0.0:
            return None
        return (n * std - st * sd) / den, sd / n

    def _frozen_gyros(self, Y, F_meas, u_exp, rho):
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
        _, rows, j = self._fix[0]
        o = self._gyro_obs[rows]
        y = Y[rows]
        r_ = np.arange(len(rows))
        y[r_, j] = o[:, 1]
        y[:, _V] = np.maximum(y[:, _V], 1.0)
        _, mom = self.aero.forces_moments_at(y, u_exp[rows], rho[rows])
        w = y[:, 5:8]
        gyro = np.cross(w, w @ self._J.T)
        k = j - _P
        rate_dot = np.sum(self._Jinv[k] * (mom - gyro), axis=1)
        phi, th, V, al, be, p, q, r = (y[:, c] for c in range(8))
        sp, cp = np.sin(phi), np.cos(phi)
        meas = np.choose(k, (phi, th, be))
        aux = np.choose(k, (p + np.tan(th) * (q * sp + r * cp), q * cp - r * sp,
                            (F_meas[rows, 1] + _G * np.cos(th) * sp) / V + p * np.sin(al) - r * np.cos(al)))
        gain = np.choose(k, (np.ones_like(phi), cp, -np.cos(al)))
        e = meas - o[:, 0]
        e = np.where(k == 0, np.remainder(e + math.pi, 2 * math.pi) - math.pi, e)
        wn = self.GYRO_OBSERVER_RAD_S
        o[:, 0] += self.dt * (aux + 2.0 * wn * e)
        o[:, 1] += self.dt * (rate_dot + wn * wn * e / gain)
        self._gyro_obs[rows] = o

    def _correct(self, Y):
        """``Y`` (N, 9), in place: each isolated sensor's reading replaced by its reconstruction."""
        for kind, rows, j in self._fix_y:  # one pass per kind of reconstruction (at most five), not per flight
            if kind == _FIX_OBS:
                Y[rows, j] = self._gyro_obs[rows, 1]
            elif kind == _FIX_BIAS:
                Y[rows, j] -= self._gyro_bias(rows, j)
            elif kind == _FIX_AIR:
                Y[rows, j] = self._alt_hat[rows, j]       # V, alpha, beta: columns 2-4 of both
            elif kind == _FIX_Z:
                Y[rows, _Z] = self._cf_x[rows, 3]
            else:
                Y[rows, j] -= self._angle_bias[rows]
        return Y

    def _gyro_bias(self, rows, j):
        """The bias of gyro ``j`` (one per row) of flights ``rows`` fitted to the kinematic integral."""
        c = self._M[rows, :, j - _P]
        cc = np.sum(c * c, axis=-1)
        return -np.sum(c * self._k[rows], axis=-1) / np.where(cc > 1e-12, cc, 1.0)

    # -- decisions -------------------------------------------------------------------------------------
    def _decide(self, t, Y, st, frozen, noise) -> None:
        """The alarm, the candidates of the flights in alarm and the isolations (all flights at once)."""
        self._iso_changed = False
        live = ~self._iso
        over = live & (st.max(axis=1) > 1.0)
        if not (self._pending or over.any()):
            self._over.fill(0)
            return
        self._over = (self._over + 1) * over
        rise = self._over * self.dt >= self.s.persist_s
        for i in np.flatnonzero(rise & ~self._alarm & live):  # the flights whose alarm rises now
            if self._detection_time_s[i] is None:
                self._detection_time_s[i] = float(t)
        self._alarm = np.where(live, rise, self._alarm)
        clear = live & ~self._alarm & (self._cand >= 0)
        self._cand[clear], self._cand_n[clear], self._cand_list[clear] = -1, 0, -1
        R = np.flatnonzero(self._alarm & live)
        if R.size:
            cl = self._hypotheses(R, frozen[R], noise[R], t)
            self._cand_list[R] = cl
            one = np.where((cl >= 0).sum(axis=1) == 1, cl[:, 0], -1)
            self._cand_n[R] = np.where((one >= 0) & (one == self._cand[R]), self._cand_n[R] + 1, one >= 0)
            self._cand[R] = one
            for i in R[(one >= 0) & (self._cand_n[R] * self.dt >= self.s.isolate_hold_s)]:
                self._isolate(i, int(self._cand[i]), t, Y, st, frozen)
        live = ~self._iso
        self._pending = bool((self._alarm & live).any() or ((self._cand >= 0) & live).any())

    def _isolate(self, i, one, t, Y, st, frozen) -> None:
        """Flight ``i`` isolates sensor ``one`` (an event: once a flight)."""
        fam = int(np.argmax(st[i, :_FROZEN])) if not frozen[i].any() else _FROZEN
        self._family[i] = fam
        if one in (_PHI, _THETA) and fam == _KIN:
            self._angle_bias[i] = self._line_fit(i)[1][(_PHI, _THETA).index(one)]
        if one == _Z and np.isfinite(self._hg[i]):  # the height restarts from the GPS it follows from now
            self._cf_x[i, 3], self._cf_k[i, 3] = -self._hg[i], 0.0
        if one in _GYROS and fam == _FROZEN:  # the observer starts at the frozen reading
            aux = {_P: _PHI, _Q: _THETA, _R: _BETA}[one]
            self._gyro_obs[i] = (Y[i, aux], Y[i, one])
        self._isolated[i] = f"sensor:{SENSOR_NAMES[one]}"
        self._isolation_time_s[i] = float(t)
        self._iso_t[i] = float(t)
        self._index[i] = one
        self._regroup()
        self._iso_changed = True

    def _hypotheses(self, R, frozen, noise, t) -> np.ndarray:
        """Candidate sensors of flights ``R`` (indices into SENSOR_NAMES, in their order; (len(R), 10), -1 padded)."""
        n_s = len(SENSOR_NAMES)
        st = self._stats[R]
        fam = np.argmax(st[:, :_FROZEN], axis=1)
        dv, da = np.abs(self._alt_hat[R, 0]), np.abs(self._alt_hat[R, 1])
        # one candidate per family: noise the noisiest channel, thrust accel_x, baro and climb Z, side beta,
        # lift airspeed or alpha by the drag axis each reconstruction leaves
        single = np.choose(fam, (np.full(len(R), -1), np.where(dv < da, _V, _ALPHA), np.full(len(R), _BETA),
                                 np.full(len(R), _Z), np.full(len(R), _ACCEL), np.full(len(R), _Z),
                                 np.argmax(noise, axis=1)))
        cl = np.full((len(R), n_s), -1)
        cl[:, 0] = single
        kin = fam == _KIN
        if kin.any():
            cl[kin, :3] = self._kinematic_candidates(R[kin], t)
        fz = frozen.any(axis=1)
        if fz.any():  # the frozen channels, in index order
            f = frozen[fz]
            order = np.argsort(~f, axis=1, kind="stable")
            cl[fz] = np.where(np.arange(n_s) < f.sum(axis=1)[:, None], order, -1)
        return cl

    def _kinematic_candidates(self, R, t) -> np.ndarray:
        """The kinematic family's candidates of flights ``R`` ((len(R), 3), -1 padded).

        A gyro bias is a ramp of measured minus dead-reckoned attitude, an attitude step a constant: wait for
        the window that tells them apart (attitude noise ~0.3 deg: the slope's error is ~0.1 deg/s over 1 s).
        """
        s = self.s
        out = np.full((len(R), 3), -1)
        ds = self._dr_sum[R]
        n, s_t, s_tt = ds[:, 0], ds[:, 1], ds[:, 2]
        den = n * s_tt - s_t * s_t
        fit = (t - self._dr_t0[R] >= s.angle_window_s - 1e-9) & (n >= 3) & (den > 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = (n[:, None] * ds[:, 5:7] - s_t[:, None] * ds[:, 3:5]) / den[:, None]
            level = ds[:, 3:5] / n[:, None]
        steady = fit & (np.sqrt(np.sum(slope * slope, axis=1)) < s.angle_ramp_rad_s)
        j = np.argmax(np.abs(level), axis=1)
        lev = np.abs(level[np.arange(len(R)), j])
        out[:, 0] = np.where(steady & (lev >= s.angle_threshold_rad), j, -1)  # phi (0) or theta (1)
        # the fit compares k, which settles in about 2 s, with the kinematic matrix of *now*: while the attitude
        # moves (a roll-in, a roll-out) an r bias seen in the bank fits q after it; wait
        M = self._M[R]
        ramp = fit & ~steady & (np.max(np.abs(M - self._M_lp[R]), axis=(1, 2)) <= 0.05)
        if ramp.any():
            k = self._k[R]
            cc = np.sum(M * M, axis=1)                                      # (R, 3): each gyro's column
            b = np.where(cc > 1e-12, -np.sum(M * k[:, :, None], axis=1) / np.where(cc > 1e-12, cc, 1.0), 0.0)
            res = -k[:, :, None] - M * b[:, None, :]
            miss = np.sqrt(np.sum(res * res, axis=1)) / self._thr[0]
            # a gyro bias beyond 30 deg/s is not a bias (the rate would be far off its range)
            ok = (miss < 0.5) & (np.abs(b) < math.radians(30.0))
            key = np.where(ok, miss, np.inf)
            order = np.argsort(key, axis=1, kind="stable")
            ks = np.take_along_axis(key, order, axis=1)
            n_ok = ok.sum(axis=1)
            several = (n_ok > 1) & (ks[:, 1] - ks[:, 0] < 0.3)
            keep = np.arange(3) < np.where(several, n_ok, np.minimum(n_ok, 1))[:, None]
            out[ramp] = np.where(keep, np.array(_GYROS)[order], -1)[ramp]
        return out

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
        return self._fault_estimate(0) if self._single else [self._fault_estimate(i) for i in range(self._n)]

    def corrected(self, y, rows=None) -> np.ndarray:
        """``y`` (rows ``rows`` of the batch) with each isolated sensor's reading replaced by its reconstruction."""
        Y = np.array(y, float).reshape(-1, 9)
        if not self._fix_y:
            return Y
        if rows is None:
            return self._correct(Y)
        full = np.array(self._y, float)
        full[rows] = Y
        return self._correct(full)[rows]

    def corrected_f_x(self, f_x):
        """The body-x specific force (m/s^2; (N,) in a batch) with an isolated ``accel_x`` bias removed."""
        f = np.array(f_x, float).reshape(-1)
        if self._fix and self._fix[-1][0] == _FIX_ACCEL:
            rows = self._fix[-1][1]
            y = self._y[rows]
            f[rows] += self._vk[rows] / np.maximum(np.cos(y[:, _ALPHA]) * np.cos(y[:, _BETA]), 0.5)
        return f.reshape(np.shape(f_x))
