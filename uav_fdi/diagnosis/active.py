"""Active isolation: a small designed excitation that only the healthy members of a candidate set can follow.

Passive residual tests cannot tell the two halves of a split surface apart in
turbulence in useful time: on this kind of aircraft the elevator halves differ
only by a small rolling moment, which gusts mask.  When the logic reports a
candidate set (an ambiguity such as ``{elevator_right, elevator_left}``), this
module asks the aircraft instead.  It adds a small sinusoid ``a d cos(w t)`` to
the autopilot's command (after the control law, before the actuators), in a
direction ``d`` over the candidates that makes the hypotheses' responses as
different as possible.  A stuck, floating or weakened actuator does not follow
its share of it; the observers see the difference.

**The response each hypothesis predicts** comes from the linear model through
the observers.  For the linear model the residuals depend only on the fault,
``r = R(z) (u_true - u_expected)``, not on the control law or the flight path:
under "actuator ``j`` is faulty and follows the excitation with gain ``1 - s``"
the residuals respond to ``-s d_j a cos(w t)`` on ``j`` through ``j``'s residual
paths; under "healthy" they do not respond at all.  :func:`probe_responses`
computes those paths once at design time, by driving the exact discrete plant
model and a copy of the residual generator with a unit sinusoid on each
actuator (the servo model's lag included), segment by segment.

**Lock-in.**  The residuals are demodulated over segments of one excitation
period (an integer number of samples): a least-squares fit of
``[1, t, sin w t, cos w t]`` per segment, so that constant and linearly drifting
residuals (the fault's own slow part, the closed loop's reaction) do not leak
into the sine and cosine amplitudes.  The same demodulation runs on every
quiet segment of the flight, which gives the noise covariance of those
amplitudes at the excitation frequency in the flight's own turbulence.

**Sequential test.**  With ``z_k`` the demodulated residuals of the
candidates' channels in segment ``k`` of the probe, ``m_h[k]`` the predicted
response of hypothesis ``h`` per unit ``s`` and ``W`` the inverse noise
covariance, the generalised likelihood ratio statistic of each hypothesis is
``J_h = min_s sum_k |z_k - s m_h[k]|^2_W`` (``s`` in ``[s_min, s_max]``; ``J`` of
"healthy" is ``sum_k |z_k|^2_W``).  After each segment the best hypothesis is
declared once every other one is worse by ``2 ln((1 - p) / p)`` (``p``: the
target error probability) and the best is consistent with the noise
(chi-squared); otherwise the probe goes on until ``max_duration_s`` and ends
with the set unchanged (time-out).  Verdicts: one actuator (isolated), "no
fault" (every member follows: the alarm is retracted and re-armed), "timeout".

**Design.**  For each candidate set the direction ``d`` over its members and
the amplitude are chosen from the linear model: the separation of the
hypotheses' steady responses per unit of ride cost, where the ride cost is the
larger of ``|delta n_z| / max_nz_g`` and ``|delta theta| / max_theta_deg`` under
the worst hypothesis (the open-loop frequency response at ``w``, with the servo
lag; at the excitation frequency the autopilot barely reacts).  The mirrored
elevators get an antisymmetric command (the sign of the pitch response names
the stuck half), the mirrored ailerons a symmetric one.  At the start the
amplitude is the smallest that reaches the target error probability in half of
``max_duration_s`` with the learned noise, capped by ``amplitude_deg``, the ride
limits and the surfaces' travel; a member whose command is saturated is not
excited (the probe waits).

Batches: :meth:`ActiveIsolation.reset` takes ``n``; the demodulation and the
noise statistics run for all flights at once, the probes' tests flight by
flight at segment ends (probes are rare).

Example
-------
>>> s = ActiveSettings()
>>> s.enabled, s.frequency_rad_s, s.error_probability
(True, 20.0, 0.001)
>>> segment_samples(20.0, 0.01)
31
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from uav_fdi.errors import UserInputError
from uav_fdi.validation import known_keys, number

__all__ = ["MIN_SERVO_GAIN", "ActiveSettings", "parse_active_table", "segment_samples", "waveform",
           "demodulation_matrix", "probe_responses", "ProbePlan", "design_probe", "ActiveIsolation", "VERDICTS", "G0"]

#: Standard gravity, m/s^2.
G0 = 9.80665
#: Smallest gain of an actuator's servo lag at the excitation frequency for it to be excited (the surfaces'
#: 0.05 s lag passes 0.70 at 20 rad/s, an engine's 0.1 s lag 0.44).
MIN_SERVO_GAIN = 0.5
#: A probe's verdicts besides an actuator's name.
VERDICTS = ("no fault", "timeout", "saturated", "ended")


@dataclass(frozen=True)
class ActiveSettings:
    """Settings of active isolation (a scenario's ``[diagnosis.active]`` table; degrees at this boundary only).

    Attributes
    ----------
    enabled : bool
        Whether the diagnosis may probe at all (with ``DiagnosisConfig.active_isolation``); default True.
    amplitude_deg : float
        The largest excitation per surface, deg (converted to rad where the probe is designed); default 6.
    frequency_rad_s : float
        The excitation frequency, rad/s (rounded to a whole number of samples per period,
        :func:`segment_samples`); default 20.
    max_duration_s : float
        A probe without a verdict by then ends as "timeout", s; default 3.
    error_probability : float
        The target probability of a wrong verdict (dimensionless, in (0, 1)); default 1e-3.
    max_nz_g : float
        Ride limit on the excitation's own change of load factor ``|delta n_z|``, in g; default 0.05.
    max_theta_deg : float
        Ride limit on the excitation's own change of pitch angle ``|delta theta|``, deg; default 0.2.
    min_loss : float
        The smallest loss of following (1 - effectiveness, dimensionless) that counts as a fault; default 0.5.
    holdoff_s : float
        After a verdict other than an isolation, no new probe of the same set for this long, s; default 5.
    trigger_fraction : float
        A pre-alarm probe starts when the passive statistic passes this fraction of its threshold and its
        likeliest hypothesis has a mirrored partner (dimensionless; 0: probes only on an alarm's candidate
        set); default 0.5.
    settle_s : float
        How long the candidate set must stand before a probe starts, s (probes start at segment ends);
        default 0.
    model_error : float
        Relative model error of the predicted responses (dimensionless); default 0.1.
    noise_window_s : float
        Time constant of the exponential window of the demodulated noise statistics, s; default 10.
    learn_after_s : float
        The noise statistics learn only after this time (the observers' start transient), s; default 2.
    """

    enabled: bool = True
    amplitude_deg: float = 6.0
    frequency_rad_s: float = 20.0
    max_duration_s: float = 3.0
    error_probability: float = 1e-3
    max_nz_g: float = 0.05
    max_theta_deg: float = 0.2
    min_loss: float = 0.5
    holdoff_s: float = 5.0
    #: a pre-alarm probe starts when the passive statistic passes this fraction of its threshold and its likeliest
    #: hypothesis has a mirrored partner (0: probes only on an alarm's candidate set)
    trigger_fraction: float = 0.5
    #: how long the candidate set must stand before a probe starts, s (probes start at segment ends)
    settle_s: float = 0.0
    #: relative model error of the predicted responses
    model_error: float = 0.1
    #: exponential window of the demodulated noise statistics, s
    noise_window_s: float = 10.0
    #: noise statistics learn only after this time (the observers' start transient), s
    learn_after_s: float = 2.0


#: The user's keys of ``[diagnosis.active]`` and their ranges (SI where the name says so).
_RANGES = {
    "amplitude_deg": (0.0, 15.0, "deg"),
    "frequency_rad_s": (2.0, 60.0, "rad/s"),
    "max_duration_s": (0.2, 60.0, "s"),
    "error_probability": (1e-9, 0.1, ""),
}


def parse_active_table(value, where: str = "[diagnosis.active]") -> dict:
    """Validate a scenario's ``[diagnosis.active]`` table; returns the fields it sets.

    Parameters
    ----------
    value : dict
        The table as read from the scenario file; the user's keys are ``amplitude_deg`` (deg),
        ``frequency_rad_s`` (rad/s), ``max_duration_s`` (s) and ``error_probability`` (dimensionless), each a
        number in its range.  Anything else is a :class:`~uav_fdi.errors.UserInputError`.
    where : str, optional
        The table's name in error messages; default ``"[diagnosis.active]"``.

    Examples
    --------
    >>> parse_active_table({"amplitude_deg": 3.0})
    {'amplitude_deg': 3.0}
    """
    if not isinstance(value, dict):
        raise UserInputError(f"{where}: expected a table with {', '.join(_RANGES)}")
    known_keys(value, sorted(_RANGES), where.strip("[]"))
    out = {}
    for key, (lo, hi, unit) in _RANGES.items():
        if key in value:
            v = value[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise UserInputError(f"{where}.{key}: expected a number in ({lo:g}, {hi:g}] {unit}, got {v!r}")
            out[key] = number(v, f"{where}.{key}", lo=lo, lo_open=True, hi=hi, unit=unit)
    return out


def segment_samples(frequency_rad_s: float, dt: float) -> int:
    """Samples in one excitation period, rounded (at least 8).

    Parameters
    ----------
    frequency_rad_s : float
        The excitation frequency, rad/s.
    dt : float
        Sample period, s.
    """
    return max(8, int(round(2.0 * math.pi / (frequency_rad_s * dt))))


def waveform(k, n: int) -> np.ndarray:
    """The unit excitation at samples ``k`` (>= 0) of a probe: ``cos(2 pi k / n)``.

    A sine started from rest has a mean: its first integral, the pitch or roll rate it drives, is
    ``(1 - cos) / w`` and never returns, so the attitude drifts for as long as the probe lasts (a 6 deg
    elevator probe moved the pitch 0.4 deg in flight, three times the steady response).  A cosine's
    integral is ``sin / w``, zero-mean; its step at the start is smoothed by the servo lag.  A probe ends
    at a period's end, where the rate the excitation drove is back to zero.

    Parameters
    ----------
    k : array_like of int
        Samples since the probe's start.
    n : int
        Samples per period (:func:`segment_samples`).

    Examples
    --------
    >>> np.round(waveform(np.arange(0, 8, 2), 8), 3) + 0.0
    array([ 1.,  0., -1.,  0.])
    """
    return np.cos(2.0 * np.pi * np.asarray(k, float) / n)


def demodulation_matrix(n: int) -> np.ndarray:
    """(2, n): the sine and cosine rows of the least-squares fit of ``[1, k, k^2, sin, cos]`` over one period of n samples.

    Applied to a segment it gives the sine and cosine amplitudes, exactly blind to a constant, a ramp and a parabola
    (the fault's own slow part and the closed loop's reaction to it).

    Parameters
    ----------
    n : int
        Samples in one period (the segment length, :func:`segment_samples`).

    Examples
    --------
    >>> P = demodulation_matrix(32)
    >>> k = np.arange(32)
    >>> np.round(P @ (3.0 + 0.1 * k + 0.01 * k ** 2 + 2.0 * np.sin(2 * np.pi * k / 32)), 9) + 0.0
    array([2., 0.])
    """
    k = np.arange(n) - (n - 1) / 2.0
    ph = 2.0 * np.pi * np.arange(n) / n
    X = np.column_stack([np.ones(n), k, k ** 2, np.sin(ph), np.cos(ph)])
    return np.linalg.pinv(X)[3:]


def probe_responses(lm, generator, dt: float, n_seg: int, n_segments: int, time_constants_s, actuators) -> np.ndarray:
    """The residuals' complex gain at the excitation frequency for a fault on each actuator.

    The exact discrete model of the plant (``lm``: ``A``, ``B`` about its trim;
    matrix exponential, zero-order hold) is driven by the probe's own
    :func:`waveform` through a first-order servo lag on one actuator at a time (expected
    positions unchanged: the residuals see it as a fault on that actuator), and
    a copy of the residual generator is stepped on its measurements.  Both the
    servo position and the residuals are demodulated over the last of
    ``n_segments`` periods (the observers' transient has decayed); the ratio is
    the gain.  Returns ``F`` (2, n_u, channels), complex: a fault
    ``Im(c e^{i w t})`` on actuator ``j`` gives residuals ``Im(F[1, j] c e^{i w t})``
    (sine amplitude the real part, cosine amplitude the imaginary part) once
    settled; ``F[0]`` is the same ratio over the first period of an
    excitation that starts from rest (the observers' transient).

    Parameters
    ----------
    lm : LinearModel
        The linear model the observers were designed on (``A``, ``B``, trim ``x0``, ``u0``; SI: rad, m/s,
        rad/s, m, throttle fraction).
    generator : ResidualGenerator
        The residual generator (deep-copied and reset for each actuator, never stepped itself); its ``step``
        takes the measured state and the expected positions and returns the residuals second.
    dt : float
        Sample period, s.
    n_seg : int
        Samples in one excitation period (:func:`segment_samples`).
    n_segments : int
        Periods simulated per actuator; the settled gain is taken over the last one.
    time_constants_s : sequence of float
        The actuators' first-order servo time constants (n_u,), s.
    actuators : iterable of int
        Indices of the actuators to drive; the other rows of the result stay zero.
    """
    from scipy.linalg import expm

    nx, nu = lm.B.shape
    M = expm(np.block([[lm.A, lm.B], [np.zeros((nu, nx + nu))]]) * dt)
    Ad, Bd = M[:nx, :nx], M[:nx, nx:]
    P = demodulation_matrix(n_seg)
    steps = n_seg * n_segments + 1  # the residual of a sample goes with the position of the sample before
    wave = waveform(np.arange(steps), n_seg)
    lag = np.exp(-dt / np.asarray(time_constants_s, float))
    n_ch = np.asarray(generator.r).shape[-1]
    out = np.zeros((2, nu, n_ch), complex)
    for j in actuators:
        gen = copy.deepcopy(generator)
        gen.reset()
        x, pos = np.zeros(nx), 0.0
        rs, ps = np.empty((steps, n_ch)), np.empty(steps)
        for k in range(steps):
            rs[k] = gen.step(lm.x0 + x, lm.u0)[1]
            pos = lag[j] * pos + (1.0 - lag[j]) * wave[k]
            ps[k] = pos
            x = Ad @ x + Bd[:, j] * pos
        for a, (r_seg, p_seg) in enumerate(((rs[1:n_seg + 1], ps[:n_seg]), (rs[-n_seg:], ps[-n_seg - 1:-1]))):
            zr, zp = P @ r_seg, P @ p_seg
            out[a, j] = (zr[0] + 1j * zr[1]) / (zp[0] + 1j * zp[1])
    return out


@dataclass(frozen=True)
class ProbePlan:
    """The designed probe of one candidate set.

    Attributes
    ----------
    members : tuple of int
        The candidate set's actuator indices.
    direction : numpy.ndarray
        The excitation direction (n_u,): nonzero over the members only, largest entry 1 in magnitude
        (so the amplitude is the largest surface's); dimensionless.
    channels : tuple of int
        The residual channels tested.
    max_amplitude_rad : float
        The largest amplitude the ride limits and the user's ``amplitude_deg`` allow, rad.
    ride_per_rad : tuple of float
        ``(|delta n_z|, |delta theta|)`` per rad of amplitude under the worst hypothesis: g/rad and rad/rad.
    separation : float
        The smallest distance between two hypotheses' residual responses per rad of amplitude (unit channel
        weights; residuals in SI, throttle fraction or rad).
    """

    members: tuple
    direction: np.ndarray
    channels: tuple
    max_amplitude_rad: float
    ride_per_rad: tuple
    separation: float


def _ride_gains(lm, w: float, time_constants_s) -> tuple:
    """Complex (n_z in g, theta rad) per unit input of each actuator at frequency ``w`` (open loop, servo lag)."""
    nx = lm.A.shape[0]
    G = np.linalg.solve(1j * w * np.eye(nx) - lm.A, lm.B)
    G = G / (1.0 + 1j * w * np.asarray(time_constants_s, float))[None, :]
    names = list(lm.state_names)
    V = float(lm.x0[names.index("V")])
    q, alpha, theta = G[names.index("q")], G[names.index("alpha")], G[names.index("theta")]
    nz = V * (q - 1j * w * alpha) / G0  # load factor change: V (theta' - alpha') / g in level flight
    return nz, theta


def _directions(n: int, count: int) -> np.ndarray:
    """Candidate directions over ``n`` members: a half circle for two, sign patterns and seeded draws beyond."""
    if n == 2:
        ang = np.linspace(0.0, np.pi, count, endpoint=False)
        dirs = np.column_stack([np.cos(ang), np.sin(ang)])
    else:
        signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * n)).reshape(n, -1).T
        dirs = np.vstack([signs, np.random.default_rng(n).standard_normal((4 * count, n))])
    return dirs / np.abs(dirs).max(axis=1, keepdims=True)


def design_probe(members, F, lm, w: float, time_constants_s, settings: ActiveSettings, n_u: int,
                 n_directions: int = 72) -> ProbePlan | None:
    """The probe of the candidate set ``members`` (see the module docstring), or None if no direction splits it.

    Parameters
    ----------
    members : iterable of int
        The candidate set's actuator indices (also the residual channels tested).
    F : numpy.ndarray
        The settled residual gains of :func:`probe_responses` (n_u, channels), complex: residual (throttle
        fraction or rad) per unit of actuator position (throttle fraction or rad).
    lm : LinearModel
        The linear model (``A``, ``B``, ``x0``, ``state_names``) for the ride gains: open-loop frequency
        response at ``w``.
    w : float
        The excitation frequency, rad/s.
    time_constants_s : sequence of float
        The actuators' first-order servo time constants (n_u,), s.
    settings : ActiveSettings
        The amplitude cap and ride limits (``amplitude_deg``, ``max_nz_g``, ``max_theta_deg``).
    n_u : int
        Number of actuators (the length of the direction).
    n_directions : int, optional
        How many candidate directions to try (for two members, evenly spaced over a half circle); default 72.
    """
    members = tuple(int(j) for j in members)
    channels = members
    nz_g, th = _ride_gains(lm, w, time_constants_s)
    servo = 1.0 / (1.0 + 1j * w * np.asarray(time_constants_s, float))
    Fm = F[:, list(channels)]
    best, best_score = None, 0.0
    cap = math.radians(settings.amplitude_deg)
    for d_m in _directions(len(members), n_directions):
        d = np.zeros(n_u)
        d[list(members)] = d_m
        resp = [np.zeros(len(channels), complex)] + [-d[j] * servo[j] * Fm[j] for j in members]
        sep = min(float(np.sum(np.abs(a - b) ** 2)) for i, a in enumerate(resp) for b in resp[i + 1:])
        # ride under each hypothesis: the members that follow (all, or all but the faulty one)
        follow = [d] + [np.where(np.arange(n_u) == j, 0.0, d) for j in members]
        ride_nz = max(abs(complex(nz_g @ f)) for f in follow)
        ride_th = max(abs(complex(th @ f)) for f in follow)
        limit = min(cap, settings.max_nz_g / max(ride_nz, 1e-12),
                    math.radians(settings.max_theta_deg) / max(ride_th, 1e-12))
        score = sep * limit ** 2
        if score > best_score * (1.0 + 1e-9):
            best, best_score = (d, limit, (ride_nz, ride_th), sep), score
    if best is None or best[3] <= 1e-12:
        return None
    d, limit, ride, sep = best
    return ProbePlan(members=members, direction=d, channels=channels, max_amplitude_rad=float(limit),
                     ride_per_rad=(float(ride[0]), float(ride[1])), separation=float(math.sqrt(sep)))


class _Run:
    """One flight's probe in progress: the sums of its sequential test."""

    def __init__(self, plan, amplitude, k0, t0, W):
        self.plan, self.amplitude, self.k0, self.t0 = plan, float(amplitude), int(k0), float(t0)
        self.W = W
        self.n = 0  # segments tested
        self.C = 0.0
        self.A = np.zeros(len(plan.members))
        self.B = np.zeros(len(plan.members))
        self.n_features = 2 * len(plan.channels)
        self.J = None


class ActiveIsolation:
    """Designed probes of the logic's candidate sets, for one flight or a batch (see the module docstring).

    Parameters
    ----------
    lm : LinearModel
        The linear model the observers were designed on.
    generator : ResidualGenerator
        The flight's residual generator (copied, never stepped).
    ac : AircraftParams
        Actuator limits and servo time constants.
    dt : float
        Sample period, s.
    settings : ActiveSettings
    probe_actuators : sequence of int, optional
        The actuators that may be excited.  Default: those whose servo lag passes at least half of the
        excitation's amplitude (:data:`MIN_SERVO_GAIN`); an engine is too slow for it.
    names : sequence of str, optional
        Actuator names, input order (default: the linear model's ``input_names``).
    partners : dict, optional
        Mirrored partners by index (default: the aircraft's declared mirrors,
        :meth:`~uav_fdi.aircraft.params.AircraftParams.mirrored_partners`, among the probed actuators).
    """

    _ROWS = ("_acc", "_acc_u", "_cov", "_w", "offset", "_amp", "_dir", "_k0", "_probing", "_clipped")

    def __init__(self, lm, generator, ac, dt, settings: ActiveSettings, probe_actuators=None, names=None,
                 partners=None):
        self.settings = settings
        self.dt = float(dt)
        self.names = tuple(lm.input_names if names is None else names)
        self.n_seg = segment_samples(settings.frequency_rad_s, dt)
        self.w = 2.0 * math.pi / (self.n_seg * dt)
        self.max_segments = max(3, int(math.ceil(settings.max_duration_s / (self.n_seg * dt))))
        if probe_actuators is None:
            gain = np.abs(1.0 / (1.0 + 1j * self.w * np.asarray(ac.time_constants_s, float)))
            probe_actuators = np.flatnonzero(gain >= MIN_SERVO_GAIN)
        self.probe_actuators = tuple(int(j) for j in probe_actuators)
        #: mirrored partners by index (declared in aircraft.toml), the pre-alarm probes' pairs
        self.partners = ac.mirrored_partners(self.probe_actuators) if partners is None else dict(partners)
        self.u_min, self.u_max = np.asarray(ac.u_min, float), np.asarray(ac.u_max, float)
        self.time_constants_s = np.asarray(ac.time_constants_s, float)
        self._servo = 1.0 / (1.0 + 1j * self.w * self.time_constants_s)
        self.lm = lm
        #: residual gains at the excitation frequency (:func:`probe_responses`), (n_u, channels) complex
        self.F = probe_responses(lm, generator, dt, self.n_seg, 6, self.time_constants_s, self.probe_actuators)
        self._P = demodulation_matrix(self.n_seg)
        self._plans = {}
        self._b = math.exp(-self.n_seg * dt / settings.noise_window_s)
        self._threshold = 2.0 * math.log((1.0 - settings.error_probability) / settings.error_probability)
        from scipy.stats import chi2

        self._consistent = {n: float(chi2.ppf(1.0 - 1e-6, n)) for n in range(1, 2 * len(self.names) * (
            self.max_segments + 1) + 1)}
        self.reset()

    # -- design ----------------------------------------------------------------------------------------
    def plan(self, members) -> ProbePlan | None:
        """The probe of a candidate set (designed on first use, then kept)."""
        key = tuple(sorted(int(j) for j in members))
        if key not in self._plans:
            ok = len(key) >= 2 and all(j in self.probe_actuators for j in key)
            self._plans[key] = design_probe(key, self.F[1], self.lm, self.w, self.time_constants_s, self.settings,
                                            len(self.u_min)) if ok else None
        return self._plans[key]

    # -- state -----------------------------------------------------------------------------------------
    def reset(self, n=None):
        self._single = n is None
        N, m = 1 if n is None else int(n), len(self.names)
        self._k = 0
        self._acc = np.zeros((N, 2, m))
        self._acc_u = np.zeros((N, 2, m))
        self._cov = np.zeros((N, 2 * m, 2 * m))
        self._w = np.zeros(N)
        self.offset = np.zeros((N, m))
        self._amp = np.zeros(N)
        self._dir = np.zeros((N, m))
        self._k0 = np.zeros(N, dtype=int)
        self._probing = np.zeros(N, dtype=bool)
        self._clipped = np.zeros(N, dtype=bool)  # a member's command (the law's) reached its limit during the probe
        #: the autopilot's own command of the last step, before the excitation (kept by :meth:`excite`)
        self.autopilot_command = None
        self.any_probing = False
        self._runs = {}
        self._since = {}  # flight -> (set, time first seen) of the candidate set waiting for a probe
        self._holdoff = [{} for _ in range(N)]  # set -> time until which it is not probed again
        self.probes = [[] for _ in range(N)]  # per flight: the finished probes (dicts)
        self.retractions = [[] for _ in range(N)]
        self._requests = {}  # flight -> candidate set asked for by :meth:`request`, started at the next segment end

    def flight(self, i: int) -> "ActiveIsolation":
        """Flight ``i`` of a batch as a one-flight object (its state copied)."""
        out = copy.copy(self)
        out._single = True
        for k in self._ROWS:
            setattr(out, k, getattr(self, k)[i:i + 1].copy())
        out._runs = {0: copy.deepcopy(self._runs[i])} if i in self._runs else {}  # the batch steps on
        if self.autopilot_command is not None:
            out.autopilot_command = np.asarray(self.autopilot_command, float).reshape(len(self._w), -1)[i:i + 1].copy()
        out.any_probing = bool(out._probing.any())
        out._since, out._holdoff = ({0: self._since[i]} if i in self._since else {}), [dict(self._holdoff[i])]
        out._requests = {0: self._requests[i]} if i in self._requests else {}
        out.probes, out.retractions = [list(self.probes[i])], [list(self.retractions[i])]
        return out

    def probes_of(self, i: int = 0) -> list:
        """Flight ``i``'s probes: the finished ones, then the one in progress (``verdict`` None)."""
        out = list(self.probes[i])
        if i in self._runs:
            out.append(self._report(self._runs[i], None, None))
        return out

    def request(self, members, flight: int = 0) -> None:
        """Probe the set ``members`` (actuator names or indices) of ``flight`` at the next segment end.

        A probe asked for, not started by the logic: a built-in test at a chosen moment (before a landing, or
        on a ground station's command), or a measurement of what a probe can tell once started.  It starts only
        when the flight is not already probing, no actuator is isolated and no member is at a stop (else the
        request stands); its verdict counts like a pre-alarm's: an actuator named is also the detection, and
        "no fault" retracts nothing.

        Parameters
        ----------
        members : sequence of str or int
            The candidate set: two or more of the probed actuators, by name or input index.
        flight : int, optional
            The flight of a batch (default 0, the only flight of one).

        A hook asks for it from its ``on_step`` (``flight.diagnosis.active.request(pair)``):
        ``benchmarks/probe_ceiling.py`` and ``tests/test_active_isolation.py`` do.
        """
        idx = tuple(sorted(self.names.index(m) if isinstance(m, str) else int(m) for m in members))
        if self.plan(idx) is None:
            raise ValueError(f"no probe splits {[self.names[j] for j in idx]}: the set needs two or more of the "
                             f"probed actuators {[self.names[j] for j in self.probe_actuators]}")
        self._requests[int(flight)] = idx

    @property
    def probing(self):
        return bool(self._probing[0]) if self._single else self._probing.copy()

    # -- step ------------------------------------------------------------------------------------------
    def excite(self, u_bar):
        """The command to send while a probe runs: the autopilot's ``u_bar`` plus the excitation (``u_bar`` itself
        when no probe runs).  The autopilot's own command is kept: a member it holds at a stop ends the probe as
        "saturated".

        Near a stop the excitation is clipped symmetrically, to the command's distance from its nearer stop: it
        keeps zero mean, so it adds no steady moment (clipping one side at the travel limit would, and the
        aircraft's pitch and height would drift during the probe)."""
        if not self.any_probing:
            return u_bar
        self.autopilot_command = u_bar
        head = np.maximum(np.minimum(self.u_max - u_bar, u_bar - self.u_min), 0.0)
        return u_bar + np.clip(self.command_offset(), -head, head)

    def command_offset(self):
        """The excitation to add to the command about to be sent: (n_u,) or (N, n_u)."""
        return self.offset[0] if self._single else self.offset

    def step(self, t: float, r, u_expected, logic, u_bar) -> None:
        """After the logic's step at ``t``: demodulate, run the probes' tests, start or end probes.

        ``r``: the residuals; ``u_expected``: the expected positions they were computed with; ``u_bar``: the command
        of the last step (the excitation's headroom).  Each (n_u,) or (N, n_u).
        """
        N = self._acc.shape[0]
        R = np.asarray(r, float).reshape(N, -1)
        j = self._k % self.n_seg
        p = self._P[:, j][None, :, None]
        self._acc += p * R[:, None, :]
        if self.any_probing:
            self._acc_u += p * np.asarray(u_expected, float).reshape(N, -1)[:, None, :]
            if self.autopilot_command is not None:
                # the law's own command at a stop: that surface is saturated (the excitation's own symmetric clipping
                # near a stop is not: the expected positions, and so the predictions, are clipped alike)
                rows = np.flatnonzero(self._probing)
                ub = np.asarray(self.autopilot_command, float).reshape(N, -1)[rows]
                at_limit = (ub >= self.u_max - 1e-9) | (ub <= self.u_min + 1e-9)
                self._clipped[rows] |= np.any(at_limit & (self._dir[rows] != 0.0), axis=1)
        self._k += 1
        if self.any_probing:
            rows = np.flatnonzero(self._probing)
            wave = waveform(self._k - self._k0[rows], self.n_seg)  # the command of the next sample
            self.offset[rows] = (self._amp[rows] * wave)[:, None] * self._dir[rows]
        if self._k % self.n_seg:
            return
        z, zu = self._acc.copy(), self._acc_u.copy()
        self._acc[...] = 0.0
        self._acc_u[...] = 0.0
        alarm = logic.alarm_mask()
        quiet = ~self._probing & ~alarm & (t >= self.settings.learn_after_s)
        if quiet.any():
            q = np.flatnonzero(quiet)
            b = self._b
            zq = z[q].reshape(len(q), -1)
            self._cov[q] = b * self._cov[q] + (1.0 - b) * (zq[:, :, None] * zq[:, None, :])
            self._w[q] = b * self._w[q] + (1.0 - b)
        for i in list(self._runs):
            self._test(i, t, z[i], zu[i], logic)
        self._maybe_start(t, logic, alarm, np.asarray(u_bar, float).reshape(N, -1))

    # -- probes ----------------------------------------------------------------------------------------
    def _features(self, channels) -> np.ndarray:
        """Indices into the flattened (sine, cosine) x channel amplitudes: the channels' sines, then cosines."""
        m = len(self.names)
        return np.array([*channels, *(m + c for c in channels)], dtype=int)

    def _noise(self, i, channels):
        idx = self._features(channels)
        return self._cov[i][np.ix_(idx, idx)] / max(self._w[i], 1e-12)

    def _maybe_start(self, t, logic, alarm, u_bar):
        idle = ~self._probing & (logic._isolated_index < 0)
        waiting = alarm & idle & (logic._cands_mask.sum(axis=1) >= 2)
        sets = {int(i): tuple(np.flatnonzero(logic._cands_mask[i]).tolist()) for i in np.flatnonzero(waiting)}
        trigger = self.settings.trigger_fraction
        if trigger > 0.0 and hasattr(logic, "_D") and t >= logic.arm_after_s:
            # a pre-alarm: the passive statistic at a fraction of its threshold, its likeliest hypothesis one of a
            # mirrored pair -- the probe, not the alarm, decides whether there is a fault
            pre = idle & ~alarm & (np.asarray(logic._D) > trigger * logic.detect_chi2)
            for i in np.flatnonzero(pre):
                best = int(np.argmin(logic._J[i, 1:]))
                if best in self.partners:
                    sets[int(i)] = tuple(sorted((best, self.partners[best])))
        asked = {}
        for i in [i for i in self._requests if idle[i]]:
            asked[i] = sets[i] = self._requests.pop(i)
        self._since = {i: s for i, s in self._since.items() if i in sets}
        for i, members in sets.items():
            if i not in self._since or self._since[i][0] != members:
                self._since[i] = (members, t)
            if i not in asked and t - self._since[i][1] < self.settings.settle_s - 1e-9:
                continue
            if i not in asked and t < self._holdoff[i].get(members, -np.inf):
                continue
            if logic._inhibit is not None and logic._inhibit[i]:
                continue
            plan = self.plan(members)
            if plan is None or self._w[i] <= 0.0:
                continue
            amp = self._amplitude(i, plan, u_bar[i])
            if amp is None:
                continue
            self._start(i, plan, amp, t, trigger="request" if i in asked else "alarm" if alarm[i] else "pre-alarm")
        for i, members in asked.items():  # not started (a member at a stop, the logic inhibited): the request waits
            if not self._probing[i]:
                self._requests.setdefault(i, members)

    def _responses(self, plan, c, first=False):
        """Each member hypothesis' residual response (features) to the members' demodulated positions ``c``.

        ``first``: the first period of the probe (the observers' transient gains)."""
        ch = list(plan.channels)
        F = self.F[0 if first else 1]
        out = []
        for j in plan.members:
            m = -F[j, ch] * c[j]
            out.append(np.concatenate([m.real, m.imag]))
        return np.array(out)

    def _weights(self, i, plan, amplitude):
        """Inverse covariance of the tested features: the learned noise plus the predicted responses' model error."""
        steady = np.abs(self._responses(plan, plan.direction * self._servo)).max(axis=0)
        cov = self._noise(i, plan.channels) + np.diag((self.settings.model_error * amplitude * steady) ** 2 + 1e-14)
        return np.linalg.inv(cov)

    def _amplitude(self, i, plan, u_bar):
        """The probe's amplitude for flight ``i`` (None: a member is saturated).

        The smallest amplitude whose expected statistic reaches the decision threshold in half of
        ``max_duration_s`` between the two closest hypotheses (a member at the smallest loss that counts against
        "healthy", or two members), capped by the ride limits and ``amplitude_deg``; near a stop the loop clips the
        excitation symmetrically (:meth:`excite`).
        """
        d = plan.direction
        members = list(plan.members)
        head = np.minimum(self.u_max - u_bar, u_bar - self.u_min)[members]
        if np.any(head <= math.radians(0.5)):  # a member at (or within half a degree of) its stop
            return None
        # near a stop the loop clips the excitation symmetrically, and so are the expected positions that predict
        # the responses: the amplitude is not cut to the headroom here
        cap = plan.max_amplitude_rad
        unit = [np.zeros(2 * len(plan.channels))] + list(
            self.settings.min_loss * self._responses(plan, d * self._servo))
        segments = max(1.0, 0.5 * self.settings.max_duration_s / (self.n_seg * self.dt))
        amp = cap
        for a in np.linspace(min(math.radians(0.5), cap), cap, 12):
            W = self._weights(i, plan, a)
            d2 = min(float((x - y) @ W @ (x - y)) for k, x in enumerate(unit) for y in unit[k + 1:]) * a * a
            if d2 * segments >= self._threshold:
                amp = float(a)
                break
        return amp

    def _start(self, i, plan, amp, t, trigger="alarm"):
        run = _Run(plan, amp, self._k, t, self._weights(i, plan, amp))
        run.trigger = trigger
        self._runs[i] = run
        self._probing[i] = True
        self._clipped[i] = False
        self.any_probing = True
        self._amp[i], self._dir[i], self._k0[i] = amp, plan.direction, self._k
        self.offset[i] = 0.0  # the excitation starts with the next sample

    def _test(self, i, t, z_seg, zu_seg, logic):
        run = self._runs[i]
        plan = run.plan
        run.n += 1
        z = z_seg[:, list(plan.channels)].reshape(-1)
        m = self._responses(plan, zu_seg[0] + 1j * zu_seg[1], first=run.n == 1)
        Wz = run.W @ z
        run.C += float(z @ Wz)
        run.A += m @ Wz
        run.B += np.einsum("hf,fg,hg->h", m, run.W, m)
        s = np.clip(run.A / np.maximum(run.B, 1e-30), self.settings.min_loss, 1.5)
        J = np.concatenate([[run.C], run.C - 2.0 * s * run.A + s ** 2 * run.B])
        run.J = J
        order = np.argsort(J)
        best, gap = int(order[0]), float(J[order[1]] - J[order[0]])
        tested = run.n
        consistent = tested > 0 and J[best] <= self._consistent[run.n_features * tested]
        verdict = None
        if logic._isolated_index[i] >= 0:
            verdict = "ended"
        elif self._clipped[i]:  # a saturated member cannot follow: its response says nothing of a fault
            verdict = "saturated"
        elif tested >= 1 and gap > self._threshold and consistent:
            verdict = "no fault" if best == 0 else self.names[plan.members[best - 1]]
        elif run.n >= self.max_segments:
            verdict = "timeout"
        if verdict is not None:
            self._finish(i, t, verdict, logic)

    def _report(self, run, t_end, verdict) -> dict:
        plan = run.plan
        ride_nz, ride_th = plan.ride_per_rad
        return {"start_s": run.t0, "end_s": t_end, "trigger": run.trigger,
                "surfaces": [self.names[j] for j in plan.members],
                "direction": {self.names[j]: round(float(plan.direction[j]), 4) for j in plan.members},
                "amplitude_deg": math.degrees(run.amplitude), "frequency_rad_s": self.w, "verdict": verdict,
                "segments": run.n, "predicted_nz_g": ride_nz * run.amplitude,
                "predicted_theta_deg": math.degrees(ride_th * run.amplitude),
                "statistics": None if run.J is None else [float(v) for v in run.J]}

    def _finish(self, i, t, verdict, logic):
        run = self._runs.pop(i)
        self._probing[i] = False
        self.any_probing = bool(self._probing.any())
        self.offset[i] = 0.0
        self.probes[i].append(self._report(run, float(t), verdict))
        members = run.plan.members
        if verdict in self.names:
            if not logic._detected[i]:  # a pre-alarm's probe: the verdict is the detection
                logic.assign_detection(i, float(t), "+".join(self.names[j] for j in members))
            logic.assign_isolation(i, self.names.index(verdict), float(t))
        elif verdict == "no fault" and run.trigger in ("pre-alarm", "request"):
            self._holdoff[i][members] = float(t) + self.settings.holdoff_s
        elif verdict == "no fault":
            logic.retract(i, float(t), relearn_after_s=getattr(logic, "rms_delay_s", 0.0))
            self.retractions[i].append(float(t))
            self._holdoff[i][members] = float(t) + self.settings.holdoff_s
        elif verdict == "saturated":  # try again once the autopilot's command has left the limit
            self._holdoff[i][members] = float(t) + min(1.0, self.settings.holdoff_s)
        else:
            self._holdoff[i][members] = float(t) + self.settings.holdoff_s
        self._since.pop(i, None)
