"""The autopilot: both PI loops together, gain-scheduled in airspeed, saturated.

Structure (per control step ``dt``, SI and radians inside)::

    r_f, r_f'  = reference prefilter(r)          # airspeed, height, bank
    sigma      = clip(V_ref_f, schedule range)    # scheduling variable
    x0, u0     = trim(sigma) + climb/turn feed-forward(r_f, r_f')
    x0[V] = V_ref_f,  x0[Z] = -h_ref_f
    x_hat      = measurement filter estimate at t_k (gyros raw, the rest filtered)
    u_lon      = u0_lon - K_lon(sigma) (x_hat_lon - x0_lon) - Ki_lon(sigma) xi_lon
    u_lat      = u0_lat - K_lat(sigma) (x_hat_lat - x0_lat) - Ki_lat(sigma) xi_lat
    xi'        = r_f - [V_meas, Z_hat, phi_meas]  (frozen while a loop's actuator saturates)
    u_bar      = clip(u, u_min, u_max)
    filter step (y_k, u_bar held over the step)

* The measurement filter (:mod:`uav_fdi.control.measurement_filter`) is a
  model-aided complementary filter on the scheduled linear model; without
  it the state feedback turns the sensor noise into servo chatter (10 deg
  RMS on the elevator).  ``measurement_filter=False`` restores raw feedback.

* The gains come from :func:`~uav_fdi.control.longitudinal.design_longitudinal`
  and :func:`~uav_fdi.control.lateral.design_lateral` at each trim point of
  the schedule (the committed ``trim/<backend>_<V>mps_100m.json`` files, or
  trims computed on the scenario's back-end); gains, trim states and inputs
  are interpolated linearly in the prefiltered airspeed reference.
* The prefilter is a critically damped second-order filter per channel
  (natural frequencies :data:`PREFILTER_RAD_S`), discretised exactly; it
  keeps the commands well inside the actuator limits on reference steps.
* Feed-forward from the linear model: the steady coordinated turn per radian
  of bank (:func:`~uav_fdi.control.lateral.coordinated_turn_offsets`) and the
  alpha, theta, throttle and elevator that give the prefiltered airspeed
  and height rates (:func:`rate_feedforward`).
* ``u_bar`` (the saturated command) is what is sent to the actuators and what
  the diagnosis compares with; the unsaturated ``u`` is kept too.
* Batches: ``reset(..., n=N)`` gives every state (references, prefilter,
  integrators, measurement filter) a leading axis of N flights flown by the
  same design; :meth:`Autopilot.update` then takes ``y`` (N, 9), and
  :meth:`Autopilot.set_reference` changes the references of chosen flights.
  Each flight is scheduled at its own prefiltered airspeed.

Example
-------
>>> ap = Autopilot.from_trim_files("builtin")  # doctest: +SKIP
>>> ap.reset(x_trim, airspeed_mps=25.0, altitude_m=100.0)  # doctest: +SKIP
>>> u_bar = ap.update(y)  # doctest: +SKIP
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uav_fdi import defaults
from uav_fdi.batching import clip, matvec, stack_last
from uav_fdi.control.lateral import LAT_INPUT_INDEX, LAT_STATE_INDEX, coordinated_turn_offsets, design_lateral
from uav_fdi.control.longitudinal import (
    LON_INPUT_INDEX,
    LON_STATE_INDEX,
    LoopDesign,
    design_longitudinal,
)
from uav_fdi.control.measurement_filter import FilterModel, MeasurementFilter
from uav_fdi.control.one_flight import filter_step, prefilter_step
from uav_fdi.errors import UserInputError
from uav_fdi.lazy import lazy_module

sla = lazy_module("scipy.linalg")

__all__ = ["Autopilot", "SchedulePoint", "ReferenceFilter", "rate_feedforward", "PREFILTER_RAD_S",
           "SCHEDULE_AIRSPEEDS_MPS", "TRIM_DIR", "ENERGY_FILTER_GAINS_RAD_S"]

# where the rows of rate_feedforward (alpha, theta, throttle, elevator) go: x0[alpha], x0[theta], u0[throttle], both
# elevator halves of u0
_FF_X, _FF_FROM_X = np.array([3, 1]), np.array([0, 1])
_FF_U, _FF_FROM_U = np.array([0, 3, 4]), np.array([2, 3, 3])

#: Natural frequency (rad/s) of the reference prefilter: airspeed, height, bank.
PREFILTER_RAD_S = (1.2, 0.5, 3.0)
#: Measurement-filter gains (phi, theta, V, alpha, beta; rad/s) of the ``airspeed_loop = "energy"`` design: the
#: airspeed estimate follows the pitot at 5 rad/s instead of 1 (with 1 rad/s the estimate lags the gusts and
#: was the largest single part of the airspeed error in turbulence; 10 rad/s gained little more and put 1.4 %
#: of sample-to-sample noise on the throttle).  The other channels as in FILTER_GAINS_RAD_S.
ENERGY_FILTER_GAINS_RAD_S = (1.0, 1.0, 5.0, 1.0, 10.0)
#: Feed back the inertial angle of attack (from the filtered climb rate) instead of the vane's.
INERTIAL_ALPHA = False
#: Airspeeds of the default gain schedule (the committed trim points).
SCHEDULE_AIRSPEEDS_MPS = (20.0, 25.0, 30.0)


def _trim_dir() -> Path:
    """The committed trim files: the repository's ``trim/`` in a checkout, else the copy installed with the
    package (``uav_fdi/trim_data``, mapped from ``trim/`` in pyproject.toml)."""
    repo = Path(__file__).resolve().parents[2] / "trim"
    if (repo / "builtin_25mps_100m.json").is_file():
        return repo
    return Path(__file__).resolve().parents[1] / "trim_data"


#: Folder of the committed trim files (gain schedule, monitor default).
TRIM_DIR = _trim_dir()


def rate_feedforward(lm) -> np.ndarray:
    """Offsets giving prescribed airspeed and down-position rates (linear model).

    Solves the V, alpha, q and Z rows of ``A dx + B du = [V', 0, 0, Z']``
    for ``dx = (alpha, theta)`` and ``du = (throttle, symmetric elevator)``.

    Parameters
    ----------
    lm : LinearModel
        The linear model about the trim.

    Returns
    -------
    F : ndarray (4, 2)
        ``[d alpha, d theta, d throttle, d elevator] = F @ [V', Z']``.
    """
    A, B = np.asarray(lm.A, float), np.asarray(lm.B, float)
    rows = [2, 3, 6, 8]
    M = np.column_stack([A[rows, 3], A[rows, 1], B[rows, 0], B[rows, 3] + B[rows, 4]])
    R = np.zeros((4, 2))
    R[0, 0] = 1.0
    R[3, 1] = 1.0
    return np.linalg.solve(M, R)


@dataclass
class SchedulePoint:
    """Designs and feed-forward at one trim of the gain schedule.

    Parameters
    ----------
    airspeed_mps : float
        The trim airspeed, m/s.
    lon, lat : LoopDesign
        The longitudinal and lateral PI loops designed there.
    x0 : ndarray (9,)
        The trimmed state.
    u0 : ndarray (6,)
        The trimmed input.
    turn_dx, turn_du : ndarray
        State and input offsets of a coordinated turn, per rad of bank.
    rate_ff : ndarray (4, 2)
        Feed-forward of the airspeed and down-position rates (:func:`rate_feedforward`).
    filter_model : FilterModel
        The measurement filter's linear data at this trim.
    """

    airspeed_mps: float
    lon: LoopDesign
    lat: LoopDesign
    x0: np.ndarray
    u0: np.ndarray
    turn_dx: np.ndarray
    turn_du: np.ndarray
    rate_ff: np.ndarray
    filter_model: FilterModel

    @classmethod
    def from_linear_model(cls, lm, lon_eigenvalues=None, lat_eigenvalues=None,
                          filter_gains=None, airspeed_loop="throttle") -> "SchedulePoint":
        lon = design_longitudinal(lm, lon_eigenvalues, airspeed_loop=airspeed_loop)
        lat = design_lateral(lm, lat_eigenvalues)
        dx, du = coordinated_turn_offsets(lm)
        x0, u0 = np.array(lm.trim.x, float), np.array(lm.trim.u, float)
        return cls(float(lm.trim.airspeed_mps), lon, lat, x0, u0, dx, du, rate_feedforward(lm),
                   FilterModel(lm.A, lm.B, x0, u0, filter_gains))


class ReferenceFilter:
    """Critically damped second-order prefilter per channel, exact discretisation.

    ``r_f'' = w^2 (r - r_f) - 2 w r_f'``; the step is the exact zero-order-hold
    discretisation (``expm``) at ``dt``.

    Parameters
    ----------
    omegas : array_like
        The natural frequency of each channel, rad/s.
    dt : float
        Step, s.
    """

    def __init__(self, omegas, dt: float):
        self.omegas = np.asarray(omegas, float)
        self.dt = float(dt)
        k = len(self.omegas)
        self._Ad = np.zeros((k, 2, 2))
        self._Bd = np.zeros((k, 2))
        for i, w in enumerate(self.omegas):
            Ac = np.array([[0.0, 1.0], [-w * w, -2.0 * w]])
            Bc = np.array([0.0, w * w])
            M = sla.expm(np.block([[Ac, Bc[:, None]], [np.zeros((1, 3))]]) * self.dt)
            self._Ad[i], self._Bd[i] = M[:2, :2], M[:2, 2]
        #: per channel ((Ad00, Ad01, Ad10, Ad11), (Bd0, Bd1)) as floats, for the one-flight step
        self.floats = tuple((tuple(self._Ad[i].ravel().tolist()), tuple(self._Bd[i].tolist())) for i in range(k))
        self.state = np.zeros((k, 2))

    def reset(self, values) -> None:
        """Rest at ``values`` (k,), or (N, k) for N flights."""
        v = np.asarray(values, float)
        self.state = np.stack([v, np.zeros(v.shape)], axis=-1)

    def step(self, targets) -> None:
        t = np.asarray(targets, float)
        self.state = np.einsum("kij,...kj->...ki", self._Ad, self.state) + self._Bd * t[..., None]

    @property
    def value(self) -> np.ndarray:
        return self.state[..., 0]

    @property
    def rate(self) -> np.ndarray:
        return self.state[..., 1]


class Autopilot:
    """Longitudinal + lateral PI autopilot with airspeed gain scheduling.

    Parameters
    ----------
    points : list of SchedulePoint
        Designs at one or more trim airspeeds.
    u_min, u_max : array_like (6,)
        Actuator limits (saturation of the commands).
    dt : float
        Control period, s.
    prefilter_rad_s : tuple of 3 floats, optional
        Prefilter natural frequencies (airspeed, height, bank); ``None``
        entries or 0 disable that channel's prefilter (steps pass through).
    measurement_filter : bool, optional
        Feed back the :class:`~uav_fdi.control.measurement_filter.MeasurementFilter`
        estimate (default) instead of the raw measurement (``False``: the
        unfiltered design, kept for comparison; it chatters under sensor noise).
    """

    def __init__(self, points, u_min, u_max, dt: float, prefilter_rad_s=PREFILTER_RAD_S, measurement_filter=True):
        if not points:
            raise UserInputError("gain schedule: needs at least one design point")
        self.points = sorted(points, key=lambda p: p.airspeed_mps)
        self.speeds = np.array([p.airspeed_mps for p in self.points])
        self.u_min = np.asarray(u_min, float)
        self.u_max = np.asarray(u_max, float)
        self.dt = float(dt)
        self.prefilter = ReferenceFilter(prefilter_rad_s, dt)
        self._lon_x, self._lon_u = list(LON_STATE_INDEX), list(LON_INPUT_INDEX)
        self._lat_x, self._lat_u = list(LAT_STATE_INDEX), list(LAT_INPUT_INDEX)
        self.xi_lon = np.zeros(2)
        self.xi_lat = np.zeros(1)
        self.target = np.array([self.speeds[0], 100.0, 0.0])
        self.u = np.zeros(6)
        self.u_bar = np.zeros(6)
        self.use_filter = bool(measurement_filter)
        #: one flight on its schedule steps on Python floats (:mod:`uav_fdi.control.one_flight`); False: the array
        #: code, which batches run and which the float step is tested against
        self.float_step = True
        self.inertial_alpha = INERTIAL_ALPHA
        self.filter = MeasurementFilter(dt)
        self._fm_cache = {}
        names = ("K_lon", "Ki_lon", "K_lat", "Ki_lat", "x0", "u0", "turn_dx", "turn_du", "rate_ff", "K", "Ki")
        vals = [(p.lon.K, p.lon.Ki, p.lat.K, p.lat.Ki, p.x0, p.u0, p.turn_dx, p.turn_du, p.rate_ff,
                 *self._full_gains(p)) for p in self.points]
        vals = vals + vals[-1:] if len(vals) == 1 else vals  # two rows even for one point: (1 - 0) a + 0 a
        # the schedule's values stacked by point: interpolation is (1 - w) v[j] + w v[j + 1]
        self._stacks = {n: np.stack([v[i] for v in vals]) for i, n in enumerate(names)}
        #: last state estimate fed back (nine-state X)
        self.x_hat = np.full(9, np.nan)
        self._lon_mask = np.isin(np.arange(6), self._lon_u)
        for p in self.points:  # the schedule points' filter discretisations, made now (and kept by the design cache)
            p.filter_model.zoh(self.dt)
        self._sched_last = (None, None)  # (airspeed, scheduled values) of the last one-flight step
        self._sched_law = (None, None)  # (airspeed, the law as one matrix) of the last one-flight float step
        #: the reconfigured law flown instead of the schedule (:meth:`reconfigure`), or None
        self.law = None
        self._blend = None  # bumpless transfer: the offset still added to the law's command
        self._blend_decay = 1.0
        self._frozen = {}  # held actuator -> the command it keeps (reconfigure)
        self._locked = np.zeros(3, bool)  # reference channels set_reference leaves alone
        self._limits = None  # (bank_max_rad, altitude_lo_m, altitude_hi_m) of the conservative mode

    def _full_gains(self, p):
        """Both loops' gains as one (6, 9) state gain and one (6, 3) integrator gain (``xi = [xi_lon, xi_lat]``).

        ``u = u0 - K e - Ki xi`` then gives both loops in two products; the
        entries outside each loop's rows and columns are exact zeros.
        """
        K, Ki = np.zeros((6, 9)), np.zeros((6, 3))
        K[np.ix_(self._lon_u, self._lon_x)] = p.lon.K
        K[np.ix_(self._lat_u, self._lat_x)] = p.lat.K
        Ki[np.ix_(self._lon_u, [0, 1])] = p.lon.Ki
        Ki[np.ix_(self._lat_u, [2])] = p.lat.Ki
        return K, Ki

    # ------------------------------------------------------------ builders

    @classmethod
    def from_linear_models(cls, models, aircraft, dt, lon_eigenvalues=None, lat_eigenvalues=None,
                           filter_gains=None, airspeed_loop="throttle", **kw) -> "Autopilot":
        """Design at each linear model (list of LinearModel); eigenvalue dicts as in the loop designers.

        ``airspeed_loop``: the longitudinal structure, ``"throttle"`` (default) or ``"energy"``
        (:func:`~uav_fdi.control.longitudinal.design_longitudinal`); ``"energy"`` also takes
        :data:`ENERGY_FILTER_GAINS_RAD_S` for the measurement filter unless ``filter_gains`` is given.
        """
        if airspeed_loop == "energy" and filter_gains is None:
            filter_gains = ENERGY_FILTER_GAINS_RAD_S
        pts = [SchedulePoint.from_linear_model(lm, lon_eigenvalues, lat_eigenvalues, filter_gains, airspeed_loop)
               for lm in models]
        return cls(pts, aircraft.u_min, aircraft.u_max, dt, **kw)

    @classmethod
    def from_trim_files(cls, backend="builtin", airspeeds=SCHEDULE_AIRSPEEDS_MPS, altitude_m=100.0, dt=defaults.DT_S,
                        aircraft=None, trim_dir=TRIM_DIR, **kw) -> "Autopilot":
        """Design from the committed trim files ``trim/<backend>_<V>mps_<h>m.json``."""
        from uav_fdi.aircraft.params import load_aircraft
        from uav_fdi.linear.linearize import load_linear_model, trim_file_name

        models = [load_linear_model(Path(trim_dir) / trim_file_name(backend, v, altitude_m)) for v in airspeeds]
        ac = aircraft if aircraft is not None else load_aircraft(models[0].trim.aircraft)
        return cls.from_linear_models(models, ac, dt, **kw)

    @classmethod
    def for_backend(cls, backend, altitude_m, airspeeds=SCHEDULE_AIRSPEEDS_MPS, dt=None, **kw) -> "Autopilot":
        """Design at trims computed on ``backend`` itself at ``altitude_m`` (its own dynamics)."""
        from uav_fdi.linear.linearize import linearize
        from uav_fdi.linear.trim import TrimPoint, trim

        models = []
        for v in airspeeds:
            if backend.name == "jsbsim":
                from uav_fdi.linear.jsbsim_trim import trim_jsbsim

                out = trim_jsbsim(backend, v, altitude_m, 0.0)
                if isinstance(out, tuple):
                    x, u, info = out
                    tp = TrimPoint(aircraft=backend.ac.name, backend="jsbsim", airspeed_mps=float(v),
                                   altitude_m=float(altitude_m), bank_rad=0.0, x=x, u=u,
                                   psi_dot_rad_s=info.get("psi_dot_rad_s", 0.0), residual=info.get("residual", {}),
                                   method=info.get("method", "jsbsim"))
                else:
                    tp = out
            else:
                tp = trim(backend, v, altitude_m, 0.0)
            models.append(linearize(backend, tp))
        return cls.from_linear_models(models, backend.ac, backend.dt if dt is None else dt, **kw)

    # ------------------------------------------------------------ schedule

    def _segment(self, sigma):
        """(j, w) with value = (1 - w) point[j] + w point[j + 1], clamped to the schedule; ``sigma`` may be an array."""
        s = self.speeds
        if np.ndim(sigma) == 0:
            if len(s) == 1 or sigma <= s[0]:
                return 0, 0.0
            if sigma >= s[-1]:
                return len(s) - 2, 1.0
            j = int(np.searchsorted(s, sigma)) - 1
            return j, (sigma - s[j]) / (s[j + 1] - s[j])
        if len(s) == 1:
            return np.zeros(np.shape(sigma), int), np.zeros(np.shape(sigma))
        j = np.clip(np.searchsorted(s, sigma) - 1, 0, len(s) - 2)
        return j, np.where(sigma <= s[0], 0.0, np.where(sigma >= s[-1], 1.0, (sigma - s[j]) / (s[j + 1] - s[j])))

    def scheduled(self, airspeed_mps):
        """Interpolated (K_lon, Ki_lon, K_lat, Ki_lat, x0, u0, turn_dx, turn_du, rate_ff) at an airspeed.

        ``airspeed_mps`` may be one value per flight (N,): every entry then has
        a leading batch axis, except when all flights share one airspeed (then
        the one-flight values, shared).
        """
        sigma = np.asarray(airspeed_mps, float)
        if sigma.ndim == 0:
            return self._at(float(sigma))
        keys, index = np.unique(sigma, return_inverse=True)  # interpolate at the distinct airspeeds only
        if len(keys) == 1:
            return self._at(float(keys[0]))
        return {n: v[index.reshape(sigma.shape)] for n, v in self._interpolated(keys).items()}

    def _at(self, v: float) -> dict:
        last_v, last = self._sched_last
        if v != last_v:  # the reference airspeed mostly holds still: interpolate when it moves
            last = self._interpolated(v)
            self._sched_last = (v, last)
        return last

    def _law_at(self, v: float) -> np.ndarray:
        """The scheduled law at airspeed ``v`` as one (6, 18) matrix ``G`` (cached while ``v`` holds):
        ``u = G [x_hat (9), xi (3), phi_r, V_r', -h_r', V_r, -h_r, 1]`` is :meth:`update`'s unsaturated command
        (x0 and u0 with the turn offsets and the rate feed-forward, x0's airspeed and height the references)."""
        last_v, last = self._sched_law
        if v != last_v:
            g = self._at(v)
            K, Ki = g["K"], g["Ki"]
            keep = np.ones(9)
            keep[[2, 8]] = 0.0  # x0's airspeed and height are the references, not the trim's
            ffx, ffu = np.zeros((9, 2)), np.zeros((6, 2))
            ffx[_FF_X] = g["rate_ff"][_FF_FROM_X]
            ffu[_FF_U] = g["rate_ff"][_FF_FROM_U]
            last = np.column_stack([-K, -Ki, g["turn_du"] + K @ (keep * g["turn_dx"]), ffu + K @ (keep[:, None] * ffx),
                                    K[:, 2], K[:, 8], g["u0"] + K @ (keep * g["x0"])])
            self._sched_law = (v, last)
        return last

    def _interpolated(self, sigma):
        j, w = self._segment(sigma)
        if np.ndim(w) == 0:  # one airspeed: scalar weights
            return {n: (1.0 - w) * v[j] + w * v[j + 1] for n, v in self._stacks.items()}
        out = {}
        for n, v in self._stacks.items():
            wb = w.reshape(w.shape + (1,) * (v.ndim - 1))
            out[n] = (1.0 - wb) * v[j] + wb * v[j + 1]
        return out

    def _filter_model_at(self, key: float, cache: dict) -> FilterModel:
        fm = self._fm_cache.get(key) or cache.get(key)
        if fm is None:
            j, w = self._segment(key)
            p, q = self.points[j], self.points[min(j + 1, len(self.points) - 1)]
            fm = p.filter_model if w == 0.0 else q.filter_model if w == 1.0 else \
                p.filter_model.interpolate(q.filter_model, w)
        cache[key] = fm
        return fm

    def filter_model(self, airspeed_mps) -> FilterModel:
        """Measurement-filter model interpolated at an airspeed (cached while the airspeed is unchanged).

        One airspeed per flight (N,) gives one model per flight
        (:meth:`~uav_fdi.control.measurement_filter.FilterModel.stack`), or the
        shared model when all flights fly at the same airspeed.
        """
        v = np.asarray(airspeed_mps, float)
        cache = {}
        if v.ndim == 0:
            fm = self._filter_model_at(float(v), cache)
        else:
            keys, index = np.unique(v, return_inverse=True)
            models = [self._filter_model_at(float(k), cache) for k in keys]
            fm = models[0] if len(models) == 1 else FilterModel.stack(models, index.ravel())
        self._fm_cache = cache  # only this step's airspeeds
        return fm

    # ------------------------------------------------------------ running

    def set_reference(self, airspeed_mps=None, altitude_m=None, bank_rad=None, flights=None) -> None:
        """Change the references (None keeps a channel); they pass the prefilter.

        In a batch, ``flights`` (indices) chooses the flights (default all).
        """
        rows = Ellipsis if flights is None else flights
        for i, v in enumerate((airspeed_mps, altitude_m, bank_rad)):
            if v is not None and not self._locked[i]:
                self.target[rows, i] = float(v)
        if self._limits is not None:
            bank, lo, hi = self._limits
            self.target[..., 2] = np.clip(self.target[..., 2], -bank, bank)
            self.target[..., 1] = np.clip(self.target[..., 1], lo, hi)

    def limit_references(self, bank_max_rad: float, altitude_lo_m: float, altitude_hi_m: float) -> None:
        """Clamp the bank and height references, now and for every later :meth:`set_reference` (one flight)."""
        self._limits = (float(bank_max_rad), float(altitude_lo_m), float(altitude_hi_m))
        self.set_reference()

    def reconfigure(self, law, blend_s: float = 1.0) -> None:
        """Fly ``law`` (a :class:`~uav_fdi.control.reconfigure.ReconfiguredLaw`) from the next step on (one flight).

        The switch is bumpless: at the first step of the law the integrators
        are set to the values that bring its command closest to the last one
        sent, and what is left of the difference is added and decays with the
        time constant ``blend_s``.  The airspeed reference is set to the law's
        trim airspeed and locked (and the height reference too when the law
        does not track the height: a glide).  Reference limits of a
        conservative mode are lifted: the law is for the isolated failure.

        A held actuator keeps the **last command** it was sent (a newly held one: the command of this
        step; one held by an earlier law: its frozen command), not its estimated position: a stuck
        surface ignores it either way, and one with a bias or a loss of effectiveness then stays where
        its position was estimated (commanding the estimate would move it by the bias again).
        """
        if self.target.ndim != 1:
            raise ValueError("reconfigure: one flight only (not a batch)")
        frozen = {} if self.law is None else self._frozen
        self._frozen = {j: frozen.get(j, float(self.u_bar[j])) for j in law.failed}
        self.law = law
        self._blend = None
        self._blend_decay = float(np.exp(-self.dt / blend_s)) if blend_s > 0 else 0.0
        self._limits = None
        self._locked = np.zeros(3, bool)
        self.set_reference(airspeed_mps=law.airspeed_mps)
        self._locked = np.array([True, "Z" not in law.tracked, False])

    def reset(self, airspeed_mps, altitude_m, bank_rad=0.0, n=None) -> None:
        """Start at steady references (prefilter at rest, integrators zero, the healthy schedule, no reference
        limits); ``n``: a batch of n flights."""
        self.law, self._blend, self._limits = None, None, None
        self._frozen = {}  # held actuator -> the command it keeps (reconfigure)
        self._locked = np.zeros(3, bool)
        self.target = np.array([airspeed_mps, altitude_m, bank_rad], float)
        if n is not None:
            self.target = np.tile(self.target, (n, 1))
        self.prefilter.reset(self.target)
        lead = self.target.shape[:-1]
        self.xi_lon = np.zeros(lead + (2,))
        self.xi_lat = np.zeros(lead + (1,))
        g = self.scheduled(airspeed_mps)
        self.u = np.broadcast_to(g["u0"] + bank_rad * g["turn_du"], lead + (6,)).copy()
        self.u_bar = clip(self.u, self.u_min, self.u_max)
        x0 = g["x0"] + bank_rad * g["turn_dx"]
        x0[2], x0[8] = airspeed_mps, -altitude_m
        self.filter.reset(np.broadcast_to(x0, lead + (9,)))
        self.x_hat = np.full(lead + (9,), np.nan)

    @property
    def reference(self) -> np.ndarray:
        """Prefiltered references (airspeed m/s, altitude m, bank rad)."""
        return self.prefilter.value.copy()

    def update(self, y) -> np.ndarray:
        """One control step from the measured nine-state ``y``; returns ``u_bar``.

        The reference prefilter advances by one step first.
        """
        y = np.asarray(y, float)
        if self.float_step and y.ndim == 1 and self.law is None and self.use_filter and not self.inertial_alpha:
            return self._update_one(y)
        self.prefilter.step(self.target)
        ref, rate = self.prefilter.value, self.prefilter.rate
        V_r, h_r, phi_r = ref[..., 0], ref[..., 1], ref[..., 2]
        if self.law is not None:
            return self._update_law(y, V_r, h_r, phi_r, rate)
        g = self.scheduled(V_r)  # shared, not to be changed in place
        single = y.ndim == 1
        phi_c = phi_r if single else phi_r[..., None]
        x0 = g["x0"] + phi_c * g["turn_dx"]
        u0 = g["u0"] + phi_c * g["turn_du"]
        rates = np.array([rate[0], -rate[1]]) if single else stack_last([rate[..., 0], -rate[..., 1]])
        ff = matvec(g["rate_ff"], rates)  # (alpha, theta, throttle, elevators) feed-forward of the reference rates
        x0[..., _FF_X] += ff[..., _FF_FROM_X]
        u0[..., _FF_U] += ff[..., _FF_FROM_U]
        x0[..., 2] = V_r
        x0[..., 8] = -h_r
        x_hat = (self.filter.feedback_estimate(y) if self.inertial_alpha else self.filter.estimate(y)) \
            if self.use_filter else y
        e = x_hat - x0
        xi = np.concatenate([self.xi_lon, self.xi_lat], axis=-1)
        u = u0 - matvec(g["K"], e) - matvec(g["Ki"], xi)
        u_bar = clip(u, self.u_min, self.u_max)
        sat = u_bar != u
        # conditional integration (anti-windup): hold a loop's integrators while it saturates
        hold_lon = (sat & self._lon_mask).any(axis=-1)[..., None]
        hold_lat = (sat & ~self._lon_mask).any(axis=-1)[..., None]
        err_lon = stack_last([V_r - y[..., 2], -h_r - x_hat[..., 8]])
        self.xi_lon = np.where(hold_lon, self.xi_lon, self.xi_lon + self.dt * err_lon)
        self.xi_lat = np.where(hold_lat, self.xi_lat, self.xi_lat + self.dt * (phi_r - y[..., 0])[..., None])
        self.u, self.u_bar, self.x_hat = u, u_bar, x_hat
        if self.use_filter:
            self.filter.step(y, u_bar, self.filter_model(V_r))
        return u_bar.copy()

    def _update_one(self, y: np.ndarray) -> np.ndarray:
        """:meth:`update` of one flight on its schedule, in Python floats (:mod:`uav_fdi.control.one_flight`):
        the same steps, the law's linear part as one product (:meth:`_law_at`)."""
        yl = y.tolist()
        (V_r, V_rate), (h_r, h_rate), (phi_r, _) = prefilter_step(self.prefilter, self.target.tolist())
        flt = self.filter
        x_hat = yl.copy()  # flt.estimate(y)
        x_hat[0:5] = flt.z.tolist()
        x_hat[8] = -float(flt.hz[0])
        xi_lon, xi_lat = self.xi_lon.tolist(), self.xi_lat.tolist()
        u = self._law_at(V_r) @ np.array(x_hat + xi_lon + xi_lat + [phi_r, V_rate, -h_rate, V_r, -h_r, 1.0])
        u_bar = clip(u, self.u_min, self.u_max)
        ub = u_bar.tolist()
        sat = [a != b for a, b in zip(ub, u.tolist())]
        dt = self.dt
        if not any(map(sat.__getitem__, self._lon_u)):  # anti-windup: hold a loop's integrators while it saturates
            self.xi_lon = np.array([xi_lon[0] + dt * (V_r - yl[2]), xi_lon[1] + dt * (-h_r - x_hat[8])])
        if not any(map(sat.__getitem__, self._lat_u)):
            self.xi_lat = np.array([xi_lat[0] + dt * (phi_r - yl[0])])
        self.u, self.u_bar, self.x_hat = u, u_bar, np.array(x_hat)
        filter_step(flt, yl, ub, self.filter_model(V_r))
        return u_bar.copy()

    def _update_law(self, y, V_r, h_r, phi_r, rate) -> np.ndarray:
        """:meth:`update` with the reconfigured law (one flight); the bank reference is about the trim's bank."""
        L = self.law
        rates = np.array([rate[0], -rate[1]])
        x0 = L.x0 + phi_r * L.turn_dx + L.ff_x @ rates
        u0 = L.u0 + phi_r * L.turn_du + L.ff_u @ rates
        x_hat = self.filter.estimate(y) if self.use_filter else y
        x0[2] = V_r if "V" in L.tracked else L.x0[2]
        x0[8] = -h_r if "Z" in L.tracked else x_hat[8]
        c = u0 - L.K @ (x_hat - x0)
        xi = np.concatenate([self.xi_lon, self.xi_lat])
        healthy = L.healthy
        if self._blend is None:  # first step of the law: integrators closest to the last command, the rest blended
            tr = L.tracks
            sol = np.linalg.lstsq(L.Ki[np.ix_(healthy, tr)], (c - self.u_bar)[healthy], rcond=None)[0]
            xi = np.zeros(3)
            xi[tr] = sol
            self.xi_lon, self.xi_lat = xi[:2].copy(), xi[2:].copy()
            self._blend = np.where(healthy, self.u_bar - (c - L.Ki @ xi), 0.0)
        u = c - L.Ki @ xi + self._blend
        self._blend = self._blend * self._blend_decay
        for j, v in self._frozen.items():
            u[j] = v
        u_bar = clip(u, self.u_min, self.u_max)
        # anti-windup: the allocation mixes the axes (pitch moves the ailerons too), so any healthy actuator
        # at its limit holds every integrator
        if not ((u_bar != u) & healthy).any():
            err = np.array([V_r - y[2], -h_r - x_hat[8], phi_r + L.x0[0] - y[0]]) * L.tracks
            self.xi_lon = self.xi_lon + self.dt * err[:2]
            self.xi_lat = self.xi_lat + self.dt * err[2:]
        self.u, self.u_bar, self.x_hat = u, u_bar, x_hat
        if self.use_filter:  # the filter's model takes the held actuators where they are, not their frozen commands
            at = u_bar.copy()
            at[list(L.failed)] = L.positions
            self.filter.step(y, at, self.filter_model(V_r))
        return u_bar.copy()

    def flight(self, i: int) -> "Autopilot":
        """Flight ``i`` of a batch as a one-flight autopilot (its state copied)."""
        out = copy.copy(self)
        for k in ("target", "xi_lon", "xi_lat", "u", "u_bar", "x_hat"):
            setattr(out, k, getattr(self, k)[i].copy())
        out._locked = self._locked.copy()
        out._frozen = dict(self._frozen)
        out.prefilter = copy.copy(self.prefilter)
        out.prefilter.state = self.prefilter.state[i].copy()
        out.filter = copy.copy(self.filter)
        out.filter.z, out.filter.hz = self.filter.z[i].copy(), self.filter.hz[i].copy()
        out.filter._model = None
        out._fm_cache = {}
        return out

    def summary(self) -> str:
        return "\n\n".join(p.lon.summary() + "\n" + p.lat.summary() for p in self.points)
