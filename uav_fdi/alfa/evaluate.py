"""Detection and isolation of the ALFA failures, and the evaluation over a folder of flights.

Per flight, without reading its logged outputs (rc-out, vfr_hud):

1. intended commands ``u_hat`` from :class:`~uav_fdi.alfa.command.CommandModel`;
2. predicted rates, specific force and thrust-minus-drag ``y_hat = K u_hat + E s`` from
   :class:`~uav_fdi.alfa.identify.ResponseModel`; residual ``r = y - y_hat``
   (p, q, r, f_x, f_y, f_z, energy rate, along-path specific force), each minus its slow causal mean
   (time constant :data:`BASELINE_TAU_S`: trim and wind offsets of the flight)
   and divided by its fault-free standard deviation;
3. detection: the mean of each normalised residual of :data:`DETECT_OUTPUTS`
   over the last 1 s (:data:`WINDOWS_S`), armed :data:`CHANNEL_ARM_S` after the
   record start; and the thrust-loss channel, a one-sided CUSUM of the energy
   deficit (:func:`thrust_cusum`: the mean residual of the energy rate and of
   the along-path specific force, predicted with the largest intended throttle
   of the last :data:`THRUST_HOLD_S`), armed :data:`THRUST_ARM_S` after the record
   start (every ALFA sequence begins with an idle descent).  All of them are held
   at 0 for :data:`ENVELOPE_HOLD_S` after an excursion below the flight envelope
   (:func:`flight_envelope`, :func:`in_envelope`: the airspeed below the fault-free
   flights' lowest by more than a margin).  An alarm when any
   statistic exceeds its threshold.  With ``Detector.glr`` also when the 2 s mean log-likelihood
   gain of a failure hypothesis against "healthy" (:func:`glr_increments`)
   exceeds its threshold.  Thresholds from fault-free data only (the fault-free
   flights and the failure flights before their onsets; :func:`calibrate`,
   :func:`extreme_value_threshold`): the largest value of each statistic in
   each fault-free segment, a Gumbel distribution fitted to those maxima, and the
   level an unseen fault-free flight passes with probability :data:`FALSE_ALARM_P`
   shared among the statistics of its family;
4. isolation: for each failure hypothesis of the dataset (engine off, one or both
   ailerons stuck at 0, elevator stuck at 0, rudder stuck at 0 or hard over) the
   residual is recomputed with that actuator's filtered command replaced by the
   stuck value from ``t_alarm - ISOLATION_LOOKBACK_S`` on, over the window
   ``[t_alarm - ISOLATION_LOOKBACK_S, t_alarm + ISOLATION_HORIZON_S]``; the
   hypothesis with the smallest normalised squared residual is isolated, provided it
   explains the data better than the healthy hypothesis.  Hypotheses whose
   prediction cannot be told apart (identical signature columns) are both
   candidates and none is isolated; the side of an aileron is never guessed
   (:func:`isolate`).  An alarm of the thrust CUSUM with quiet surface channels
   (:data:`SURFACE_OUTPUTS`) is named ``throttle``.

Example
-------
>>> sorted(HYPOTHESES)[:3]
['aileron_left', 'aileron_left+aileron_right', 'aileron_right']
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_fdi.alfa.command import CommandModel
from uav_fdi.alfa.identify import RESPONSE_OUTPUTS, ResponseModel, response_measured
from uav_fdi.alfa.reader import ACTUATORS, FlightRecord
from uav_fdi.alfa.signals import LP_TAU_S, airborne_mask, fault_free_time, flight_signals, lowpass
from uav_fdi.errors import UserInputError

__all__ = ["HYPOTHESES", "Detector", "FlightResult", "residuals", "calibrate", "evaluate_flight",
           "summarize", "extreme_value_threshold", "BASELINE_TAU_S", "WINDOWS_S", "FALSE_ALARM_P", "FALSE_ALARM_LEAD_S",
           "BASELINE", "MIN_FAULT_FREE_FLIGHTS", "thrust_deficit", "thrust_cusum", "detection_stats", "isolate",
           "stat_names", "n_channel_stats", "THRUST_OUTPUTS", "THRUST_ARM_S", "THRUST_MIN_ARMED_S", "CUSUM_DRIFT_MPS2",
           "DETECT_OUTPUTS", "SURFACE_OUTPUTS", "SIDE_MARGIN", "THRUST_STAT", "CHANNEL_ARM_S", "THRUST_HOLD_S",
           "ENVELOPE_HOLD_S", "ENVELOPE_AIRSPEED_MARGIN_MPS", "running_max", "flight_envelope", "in_envelope",
           "PRE_ONSET_MARGIN_S"]

BASELINE_TAU_S = 20.0
WINDOWS_S = (1.0,)  # (1.0, 3.0) was tried on the 31 flights: no engine detected, more false alarms
#: Probability that an unseen fault-free flight raises an alarm of one family of statistics (the thrust CUSUM;
#: the channel window means; the GLRs), shared equally among the family's statistics (Bonferroni): each threshold
#: is the level that an unseen fault-free flight's largest value of its statistic passes with probability
#: ``FALSE_ALARM_P / (statistics in the family)`` (:func:`extreme_value_threshold`).
FALSE_ALARM_P = 0.01
#: Fault-free flights needed to fit the thresholds' extreme-value distribution.
MIN_FAULT_FREE_FLIGHTS = 3
GLR_WINDOW_S = 2.0
GLR_FLOOR = 1.0            # smallest GLR threshold (mean gain per sample), fixed a priori
ISOLATION_LOOKBACK_S = 1.0
ISOLATION_HORIZON_S = 2.0
FALSE_ALARM_LEAD_S = 0.5   # the ground truth lags the injection by up to 0.5 s
#: Outputs of the response model that measure thrust minus drag per unit mass (the thrust-loss channel).
THRUST_OUTPUTS = ("energy", "f_path")
#: The thrust-loss channel is armed this long after the record start: every ALFA sequence begins with an
#: idle descent (about its first 15 s), the deepest fault-free energy deficit of the data.
THRUST_ARM_S = 30.0
#: A fault-free flight enters the thrust channel's threshold only with at least this much armed, fault-free time, s.
THRUST_MIN_ARMED_S = 10.0
#: The channel window means are armed this long after the record start (the idle descent and the filters'
#: start-up transient at the start of every sequence).
CHANNEL_ARM_S = 15.0
#: Outputs whose 1 s window means alarm (the thrust outputs alarm through the CUSUM instead).
DETECT_OUTPUTS = ("p", "q", "r", "f_y", "f_z")
#: Outputs that a surface failure moves first: "quiet" when none of their statistics is above its threshold.
SURFACE_OUTPUTS = ("p", "q", "r", "f_y")
#: A single aileron is named only if the other side's hypothesis explains the isolation window worse by more
#: than this fraction of the improvement over "healthy"; otherwise both ailerons are the candidates.
SIDE_MARGIN = 0.1
#: Drift of the one-sided CUSUM on the energy deficit, m/s^2 (about half the loss of cruise thrust per mass).
CUSUM_DRIFT_MPS2 = 0.5
#: The thrust-loss channel predicts the thrust with the largest intended throttle of the last this many seconds:
#: after a thrust loss the autopilot answers the energy deficit with more throttle, never less, while the
#: autopilot model (identified on fault-free flight, where nose down goes with throttle back) predicts less
#: throttle as soon as the aircraft pitches down; held, that fault-free correlation cannot absorb the deficit.
THRUST_HOLD_S = 2.0
#: The flight envelope (:func:`flight_envelope`, :func:`in_envelope`): an excursion is flight with the airspeed
#: below the lowest airspeed of the fault-free calibration flights minus this margin (three times the 1.26 m/s
#: spread of the airspeed against the pitot, the wind check in docs/alfa.md), m/s ...
ENVELOPE_AIRSPEED_MARGIN_MPS = 3.8
#: ... and the thrust and surface channels are held at 0 for this long after an excursion (about half the period
#: of the slow oscillatory mode identified on these flights, 10-13 s), s.
ENVELOPE_HOLD_S = 5.0
#: A failure flight enters the thresholds' calibration up to this long before its onset (its fault-free part).
PRE_ONSET_MARGIN_S = 1.0

#: Hypothesis -> (actuator indices in ACTUATORS, stuck value of the normalised command).
HYPOTHESES = {
    "throttle": ((0,), 0.0),
    "aileron_left": ((1,), 0.0),
    "aileron_right": ((2,), 0.0),
    "aileron_left+aileron_right": ((1, 2), 0.0),
    "elevator": ((3,), 0.0),
    "rudder_zero": ((4,), 0.0),
    "rudder_left": ((4,), -1.0),
    "rudder_right": ((4,), 1.0),
}

#: Published baseline (Keipour, Mousaei & Scherer, ICRA 2019, RLS, 22 flights): detection time, s.
BASELINE = {
    "engine": {"flights": 7, "mean_s": 2.28, "max_s": 3.37},
    "rudder": {"flights": 3, "mean_s": 0.21, "max_s": 0.25},
    "elevator": {"flights": 2, "mean_s": 0.36, "max_s": 0.36},
    "aileron": {"flights": 4, "mean_s": 3.31, "max_s": 5.6},
    "rudder + aileron": {"flights": 1, "mean_s": 3.48, "max_s": 3.48},
    "all": {"flights": 22, "mean_s": 2.02, "max_s": 5.6, "accuracy": 0.8636, "precision": 0.8823,
            "recall": 0.8823, "isolation": None},
}


def _isolated_name(h):
    return "rudder" if h.startswith("rudder") else h


def residuals(rec: FlightRecord, cmd: CommandModel, resp: ResponseModel, S=None):
    """Intended commands, predicted outputs and residuals of one flight (no logged output read).

    Returns a dict: ``S`` (signals), ``u_hat`` (K, 5 filtered intended commands),
    ``y`` and ``y_hat`` (K, 8), ``r`` (raw residual), ``base`` (its slow mean),
    ``z`` (normalised residual), ``mask`` (airborne samples), and ``r_thrust``, ``base_thrust`` (K, 2): the
    residual of the :data:`THRUST_OUTPUTS` predicted with the intended throttle held over :data:`THRUST_HOLD_S`
    (:func:`running_max`) and its slow mean (the thrust-loss channel's input, :func:`thrust_deficit`).

    Parameters
    ----------
    rec : FlightRecord
        The flight (its logged outputs, if read, are not used).
    cmd : CommandModel
        Autopilot model giving the intended commands.
    resp : ResponseModel
        Response model giving the predicted outputs (rad/s, m/s^2) and their ``sigma``.
    S : dict, optional
        :func:`~uav_fdi.alfa.signals.flight_signals` of ``rec`` (computed if None).
    """
    S = S if S is not None else flight_signals(rec)
    u_hat = cmd.predict(rec, S)
    y = response_measured(S)
    y_hat = resp.predict(S, u_hat)
    r = y - y_hat
    dt = 1.0 / rec.rate_hz
    mask = airborne_mask(rec) & np.all(np.isfinite(r), axis=1)
    r_m = np.where(mask[:, None], r, np.nan)
    base = lowpass(r_m, dt, BASELINE_TAU_S)
    z = (r - base) / resp.sigma
    idx = [RESPONSE_OUTPUTS.index(o) for o in THRUST_OUTPUTS]
    u_hold = u_hat.copy()
    u_hold[:, 0] = running_max(u_hat[:, 0], max(int(round(THRUST_HOLD_S * rec.rate_hz)), 1))
    r_thrust = (y - resp.predict(S, u_hold))[:, idx]
    base_thrust = lowpass(np.where(mask[:, None], r_thrust, np.nan), dt, BASELINE_TAU_S)
    return {"S": S, "u_hat": u_hat, "y": y, "y_hat": y_hat, "r": r, "base": base, "z": z, "mask": mask,
            "r_thrust": r_thrust, "base_thrust": base_thrust}


def running_max(x, n):
    """Causal running maximum of the last ``n`` samples of ``x`` (NaN samples ignored; NaN if all are NaN).

    Parameters
    ----------
    x : array_like
        Samples (1-D).
    n : int
        Window length, samples (>= 1).

    Example
    -------
    >>> running_max(np.array([0.0, 1.0, 5.0, 2.0, 3.0, 0.0, 0.0]), 3).tolist()
    [0.0, 1.0, 5.0, 5.0, 5.0, 3.0, 3.0]
    """
    from numpy.lib.stride_tricks import sliding_window_view

    x = np.asarray(x, float)
    padded = np.concatenate([np.full(n - 1, -np.inf), np.where(np.isfinite(x), x, -np.inf)])
    out = sliding_window_view(padded, n).max(axis=1)
    return np.where(np.isfinite(out), out, np.nan)


def flight_envelope(records, arm_s=CHANNEL_ARM_S) -> dict:
    """The normal flight envelope of fault-free ``records``: their lowest airspeed.

    Over their airborne, fault-free samples from ``arm_s`` on (the idle descent at the start of a sequence
    left out).  :func:`in_envelope` applies it with the margin :data:`ENVELOPE_AIRSPEED_MARGIN_MPS` and the hold
    :data:`ENVELOPE_HOLD_S`.  Only the low-airspeed edge bounds it: a stall-like manoeuvre leaves the envelope
    there, while an aircraft whose elevator stuck pitches up beyond the fault-free pitch range before it slows
    down (so a pitch bound would disarm the channels at that failure).

    Parameters
    ----------
    records : list of FlightRecord
        Fault-free flights.
    arm_s : float
        Samples before this time of a sequence are left out, s.

    Returns
    -------
    dict
        ``airspeed_min_mps``, ``airspeed_margin_mps``, ``hold_s``.
    """
    V = []
    for rec in records:
        S = flight_signals(rec)
        ok = airborne_mask(rec) & fault_free_time(rec) & (rec.t_s >= arm_s)
        V.append(S["x"][ok, 0])
    V = np.concatenate(V)
    V = V[np.isfinite(V)]
    if V.size == 0:
        raise UserInputError("alfa: the flight envelope needs airborne fault-free samples after "
                             f"{arm_s:g} s; the fault-free flights have none")
    return {"airspeed_min_mps": float(V.min()), "airspeed_margin_mps": ENVELOPE_AIRSPEED_MARGIN_MPS,
            "hold_s": ENVELOPE_HOLD_S}


def in_envelope(R, rec: FlightRecord, env):
    """Samples where the channels are armed by the flight envelope ``env`` (:func:`flight_envelope`; all if None).

    An *excursion* is a run of samples with the airspeed below ``airspeed_min_mps - airspeed_margin_mps``.  The
    channels are held (False) for ``hold_s`` seconds after an excursion ends (the recovery from it: the pitot at
    a high angle of attack, the slow oscillation after it), and during an excursion that begins within such a
    hold.  An excursion that begins in armed flight stays armed: a thrust loss in a climb is itself what slows
    the aircraft below the envelope, and its first seconds are the evidence.

    Parameters
    ----------
    R : dict
        :func:`residuals` of the flight (its ``S["x"]`` airspeed column is used).
    rec : FlightRecord
        The flight (its ``t_s``).
    env : dict or None
        :func:`flight_envelope`.

    Example
    -------
    >>> V = np.array([15.0, 8.0, 8.0, 15.0, 8.0, 15.0, 15.0, 15.0, 15.0, 15.0])
    >>> R = {"S": {"x": np.column_stack([V, np.zeros((10, 5))])}}
    >>> rec = type("Rec", (), {"t_s": np.arange(10.0), "rate_hz": 1.0})()
    >>> in_envelope(R, rec, {"airspeed_min_mps": 12.0, "airspeed_margin_mps": 3.0, "hold_s": 2.0}).astype(int).tolist()
    [1, 1, 1, 0, 0, 0, 0, 1, 1, 1]
    """
    x = R["S"]["x"]
    if env is None:
        return np.ones(len(x), dtype=bool)
    below = x[:, 0] < env["airspeed_min_mps"] - env["airspeed_margin_mps"]  # NaN airspeed: not below
    t = np.asarray(rec.t_s, float)
    armed = np.ones(len(x), dtype=bool)
    hold_until, was_below, held = -np.inf, False, False
    for k in range(len(x)):
        if below[k]:
            if not was_below:
                held = t[k] < hold_until
            armed[k] = not held
        else:
            if was_below:
                hold_until = t[k] + env["hold_s"]
            armed[k] = t[k] >= hold_until
        was_below = bool(below[k])
    return armed


def thrust_deficit(R):
    """The energy deficit, m/s^2: minus the mean of the baseline-removed residuals of :data:`THRUST_OUTPUTS`.

    The residuals are those of the thrust prediction with the held intended throttle (``R["r_thrust"]``, see
    :data:`THRUST_HOLD_S`) when :func:`residuals` gave them, else those of ``R["r"]``.

    Parameters
    ----------
    R : dict
        :func:`residuals` of the flight: ``r_thrust`` and ``base_thrust``, or ``r`` and ``base`` (m/s^2).
    """
    if "r_thrust" in R:
        return -np.mean(R["r_thrust"] - R["base_thrust"], axis=1)
    idx = [RESPONSE_OUTPUTS.index(o) for o in THRUST_OUTPUTS]
    return -np.mean((R["r"] - R["base"])[:, idx], axis=1)


def thrust_cusum(R, t_s, rate_hz, *, drift=CUSUM_DRIFT_MPS2, arm_s=THRUST_ARM_S, armed=None):
    """One-sided CUSUM of the energy deficit: ``S_k = max(0, S_{k-1} + (d_k - drift) dt)`` (m/s).

    ``d`` is :func:`thrust_deficit`; ``S`` is held at 0 before ``arm_s`` and
    outside the airborne mask (and where ``armed``, if given, is False).  ``S`` is the energy lost beyond the drift,
    expressed as airspeed: it grows by about (deficit - drift) per second after a
    thrust loss.

    Parameters
    ----------
    R : dict
        :func:`residuals` of the flight (its ``mask`` and thrust residuals, m/s^2).
    t_s : array_like
        Time of each sample from the record start (K,), s.
    rate_hz : float
        Grid rate, Hz.
    drift : float
        Drift subtracted from the deficit, m/s^2 (default :data:`CUSUM_DRIFT_MPS2`).
    arm_s : float
        ``S`` is 0 before this time, s (default :data:`THRUST_ARM_S`).
    armed : array_like of bool, optional
        Samples (K,) where the CUSUM may run (e.g. :func:`in_envelope`); everywhere if None.
    """
    d = thrust_deficit(R)
    dt = 1.0 / rate_hz
    ok = R["mask"] & np.isfinite(d) & (np.asarray(t_s) >= arm_s)
    if armed is not None:
        ok &= armed
    out = np.zeros(len(d))
    s = 0.0
    for k in range(len(d)):
        s = max(0.0, s + (d[k] - drift) * dt) if ok[k] else 0.0
        out[k] = s
    return out


def window_stats(z, mask, rate_hz, glr=None, thrust=None):
    """The detection statistics side by side: :func:`window_stat` of each :data:`DETECT_OUTPUTS` channel for each
    window of :data:`WINDOWS_S`, the thrust CUSUM (:func:`thrust_cusum`, given as ``thrust``; zeros if None), then
    the GLR columns (if given)."""
    det = [RESPONSE_OUTPUTS.index(o) for o in DETECT_OUTPUTS]
    cols = [window_stat(z[:, det], mask, int(round(w * rate_hz))) for w in WINDOWS_S]
    cols.append((np.zeros(len(z)) if thrust is None else np.asarray(thrust, float))[:, None])
    if glr is not None:
        cols.append(glr_stat(glr, mask, int(round(GLR_WINDOW_S * rate_hz))))
    return np.hstack(cols)


def detection_stats(R, rec: FlightRecord, resp: ResponseModel, env=None):
    """All detection statistics of one flight (:func:`window_stats` with the thrust CUSUM and the GLRs).

    The channel windows and the thrust CUSUM are armed only inside the flight envelope ``env``
    (:func:`in_envelope`; everywhere if None).

    Parameters
    ----------
    R : dict
        :func:`residuals` of the flight.
    rec : FlightRecord
        The flight (its time ``t_s``, s, and ``rate_hz``, Hz).
    resp : ResponseModel
        Response model of the residuals (its gains and ``sigma`` set the GLR signatures).
    env : dict, optional
        Flight envelope (:func:`flight_envelope`); None arms everywhere.
    """
    inside = in_envelope(R, rec, env)
    return window_stats(R["z"], R["mask"] & (rec.t_s >= CHANNEL_ARM_S) & inside, rec.rate_hz,
                        glr_increments(R, resp), thrust_cusum(R, rec.t_s, rec.rate_hz, armed=inside))


def glr_increments(R, resp):
    """Per-sample log-likelihood gain of each hypothesis against "healthy" (K, len(HYPOTHESES)).

    Hypothesis H (actuators ``idx`` stuck at ``value``) shifts the normalised
    residual by ``s = K_H (value - u_hat) / sigma``; its gain is
    ``2 z . s - |s|^2`` (Gaussian residuals of unit variance): positive where
    the residual looks like that shift.
    """
    z = np.nan_to_num(R["z"])
    out = np.zeros((z.shape[0], len(HYPOTHESES)))
    for c, (idx, value) in enumerate(HYPOTHESES.values()):
        dev = np.zeros_like(R["u_hat"])
        for j in idx:
            dev[:, j] = value - R["u_hat"][:, j]
        s = np.nan_to_num((dev @ resp.K.T) / resp.sigma)
        out[:, c] = 2.0 * np.sum(z * s, axis=1) - np.sum(s * s, axis=1)
    return out


def _window_mean(x, mask, n):
    """Mean of the last n samples of each channel, samples outside ``mask`` counted as missing
    (NaN until n valid samples)."""
    K, m = x.shape
    out = np.full((K, m), np.nan)
    c = np.cumsum(np.vstack([np.zeros((1, m)), np.where(mask[:, None], x, 0.0)]), axis=0)
    cnt = np.cumsum(np.concatenate([[0], mask.astype(int)]))
    k = np.arange(n - 1, K)
    full = (cnt[k + 1] - cnt[k + 1 - n]) == n
    out[k[full]] = (c[k[full] + 1] - c[k[full] + 1 - n]) / n
    return out


def glr_stat(inc, mask, n):
    """Mean of the gains over the last n samples, floored at 0 (NaN until n valid samples)."""
    return np.maximum(_window_mean(inc, mask, n), 0.0)


def window_stat(z, mask, n):
    """|mean of the last n samples| of each channel (NaN until n valid samples)."""
    return np.abs(_window_mean(z, mask, n))


def stat_names():
    """Names of the detection statistics (columns of :func:`window_stats`): channels, thrust CUSUM, then GLRs."""
    return ([f"{o} ({w:g} s)" for w in WINDOWS_S for o in DETECT_OUTPUTS] + [THRUST_STAT]
            + [f"GLR {h}" for h in HYPOTHESES])


#: Name of the thrust-loss statistic in :func:`stat_names`.
THRUST_STAT = "energy deficit CUSUM"


def n_channel_stats():
    """Number of statistics that always alarm (channel windows and the thrust CUSUM); the GLRs follow."""
    return len(WINDOWS_S) * len(DETECT_OUTPUTS) + 1


@dataclass
class Detector:
    """Thresholds per residual channel and the models they belong to.

    Attributes
    ----------
    cmd : CommandModel
        Autopilot model (intended commands).
    resp : ResponseModel
        Response model (predicted outputs).
    sigma_z : ndarray
        Standard deviation (8,) of the normalised, baseline-removed residual on the fault-free flights
        (dimensionless), order :data:`~uav_fdi.alfa.identify.RESPONSE_OUTPUTS`.
    thresholds : ndarray
        One per statistic of :func:`stat_names`: the channel window means (dimensionless), the thrust CUSUM
        (m/s), then the GLRs (mean log-likelihood gain per sample).
    flights : list of str
        Names of the fault-free calibration flights.
    glr : bool
        Also alarm on the per-hypothesis GLR statistics.
    envelope : dict or None
        :func:`flight_envelope` (``airspeed_min_mps`` and ``airspeed_margin_mps``, m/s, ``hold_s``, s): where
        the channels are armed; None: everywhere.
    pre_onset_flights : list of str or None
        Failure flights whose part before the onset entered the thresholds.
    """

    cmd: CommandModel
    resp: ResponseModel
    sigma_z: np.ndarray       # std of the normalised, baseline-removed residual on the fault-free flights
    thresholds: np.ndarray    # per statistic of stat_names(): channel window means, then GLRs
    flights: list
    glr: bool = False         # also alarm on the per-hypothesis GLR statistics
    envelope: dict | None = None  # flight_envelope(): where the channels are armed (None: everywhere)
    pre_onset_flights: list = None  # failure flights whose part before the onset entered the thresholds

    def to_dict(self):
        return {"outputs": list(DETECT_OUTPUTS), "thrust_outputs": list(THRUST_OUTPUTS), "thrust_arm_s": THRUST_ARM_S,
                "channel_arm_s": CHANNEL_ARM_S, "cusum_drift_mps2": CUSUM_DRIFT_MPS2, "windows_s": list(WINDOWS_S), "baseline_tau_s": BASELINE_TAU_S,
                "false_alarm_p": FALSE_ALARM_P, "statistics": stat_names(), "glr_window_s": GLR_WINDOW_S,
                "glr_floor": GLR_FLOOR, "thresholds": self.thresholds.tolist(), "sigma_z": self.sigma_z.tolist(),
                "flights": self.flights, "thrust_hold_s": THRUST_HOLD_S, "envelope": self.envelope,
                "pre_onset_flights": list(self.pre_onset_flights or []), "pre_onset_margin_s": PRE_ONSET_MARGIN_S}


def extreme_value_threshold(peaks, p: float = FALSE_ALARM_P) -> np.ndarray:
    """Per statistic, the level that an unseen fault-free flight's largest value passes with probability ``p``.

    ``peaks`` (flights, statistics) are the largest values of each statistic in each fault-free flight.  A
    Gumbel distribution (the limit law of maxima) is fitted to them by moments, ``beta = s sqrt(6) / pi``,
    ``mu = mean - 0.5772 beta``, and its ``1 - p`` quantile ``mu - beta ln(-ln(1 - p))`` is returned.  (With
    ten flights and ``p = 0.01`` it lies above their largest value: the largest of ten is near the 0.9 quantile.)
    Ten flights fit it loosely: on Gumbel data, an unseen flight passed the threshold fitted to ten others in
    2.7 % of 1728 trials for ``p = 0.01`` (``tests/test_alfa_eval.py``).

    Parameters
    ----------
    peaks : array_like
        Largest value of each statistic in each fault-free flight (flights, statistics), in the statistic's
        unit; NaN where a flight has no value (left out).
    p : float
        Probability, per statistic, that an unseen fault-free flight passes the threshold (default
        :data:`FALSE_ALARM_P`).

    Example
    -------
    >>> float(extreme_value_threshold([[1.0], [1.2], [0.9], [1.1]], p=0.01)[0]) > 1.2
    True
    """
    peaks = np.asarray(peaks, float)  # NaN: a flight without a value of that statistic (left out)
    beta = np.nanstd(peaks, axis=0, ddof=1) * math.sqrt(6.0) / math.pi
    mu = np.nanmean(peaks, axis=0) - np.euler_gamma * beta
    return mu - beta * math.log(-math.log(1.0 - p))


def calibrate(cmd: CommandModel, resp: ResponseModel, fault_free, pre_onset=(), *, envelope=True,
              shared=True) -> Detector:
    """Thresholds from fault-free data only (:func:`extreme_value_threshold` of each flight's largest
    windowed statistics).

    Parameters
    ----------
    cmd, resp : CommandModel, ResponseModel
        The models the statistics are computed with.
    fault_free : list of FlightRecord
        Fault-free flights (their mislabelled tails left out).  They also set the flight envelope
        (:func:`flight_envelope`) and the normalised residuals' spread ``sigma_z``.
    pre_onset : list of FlightRecord
        Failure flights whose part up to :data:`PRE_ONSET_MARGIN_S` before the onset enters the thresholds
        as one more fault-free segment each (a flight under test must not be among them).
    envelope : bool
        Arm the channels only inside the flight envelope of ``fault_free`` (False: everywhere).
    shared : bool
        Share :data:`FALSE_ALARM_P` among the statistics of a family (False: each statistic gets all of it).
    """
    if len(fault_free) < MIN_FAULT_FREE_FLIGHTS:
        raise UserInputError(f"calibrate: the thresholds need at least {MIN_FAULT_FREE_FLIGHTS} fault-free flights "
                             f"(got {len(fault_free)}); add fault-free flights to the folder")
    for rec in fault_free:
        if rec.failure is not None:
            raise ValueError(f"calibrate: {rec.name} is not a fault-free flight")
    for rec in pre_onset:
        if rec.onset_s is None:
            raise ValueError(f"calibrate: {rec.name} has no failure onset")
    env = flight_envelope(fault_free) if envelope else None
    peaks, zs, thrust_peaks = [], [], []
    n_ch = n_channel_stats()
    for rec in list(fault_free) + list(pre_onset):
        R = residuals(rec, cmd, resp)
        ok = fault_free_time(rec)  # a mislabelled tail never sets a threshold
        if rec.onset_s is not None:
            ok &= rec.t_s < rec.onset_s - PRE_ONSET_MARGIN_S
        R["mask"] = R["mask"] & ok
        W = detection_stats(R, rec, resp, env)
        if np.any(R["mask"]):
            peaks.append(np.nanmax(np.where(R["mask"][:, None], W, np.nan), axis=0))
        armed = R["mask"] & (rec.t_s >= THRUST_ARM_S) & in_envelope(R, rec, env)
        if armed.sum() >= THRUST_MIN_ARMED_S * rec.rate_hz:
            thrust_peaks.append(float(W[armed, n_ch - 1].max()))
        if rec.failure is None:
            zs.append(R["z"][R["mask"]])
    peaks = np.array(peaks)
    n_win = n_channel_stats() - 1
    thr = np.empty(peaks.shape[1])
    thr[:n_win] = extreme_value_threshold(peaks[:, :n_win], FALSE_ALARM_P / (n_win if shared else 1))
    if len(thrust_peaks) < MIN_FAULT_FREE_FLIGHTS:
        raise UserInputError(f"calibrate: the thrust-loss threshold needs at least {MIN_FAULT_FREE_FLIGHTS} fault-free "
                             f"flights with {THRUST_MIN_ARMED_S:g} s of flight after {THRUST_ARM_S:g} s "
                             f"(got {len(thrust_peaks)})")
    thr[n_ch - 1] = extreme_value_threshold(np.array(thrust_peaks)[:, None], FALSE_ALARM_P)[0]
    p_glr = FALSE_ALARM_P / (len(HYPOTHESES) if shared else 1)
    thr[n_ch:] = np.maximum(extreme_value_threshold(peaks[:, n_ch:], p_glr), GLR_FLOOR)
    return Detector(cmd=cmd, resp=resp, sigma_z=np.vstack(zs).std(axis=0), thresholds=thr,
                    flights=[r.name for r in fault_free], envelope=env,
                    pre_onset_flights=[r.name for r in pre_onset])


@dataclass
class FlightResult:
    """The outcome of :func:`evaluate_flight` on one flight (``to_json`` gives its JSON form).

    Attributes
    ----------
    flight : str
        Sequence name.
    failure : str or None
        Ground-truth failure label, None for a fault-free flight.
    failed : tuple of str
        Failed actuators (names of :data:`~uav_fdi.alfa.reader.ACTUATORS`), empty if none.
    onset_s : float or None
        Failure onset, s from the record start.
    detected : bool
        A failure flight raised an alarm from :data:`FALSE_ALARM_LEAD_S` before its onset on.
    detection_time_s : float or None
        Time of that alarm, s from the record start.
    detection_delay_s : float or None
        Detection time minus onset, s.
    isolated : str or None
        Isolated actuator(s) (``throttle``, ``elevator``, ``rudder``, an aileron or both joined by ``+``), None
        if none is isolated or the flight is fault free.
    candidates : list of str
        Candidate actuators: those whose hypotheses explain the isolation window within 10 % of the best
        improvement over ``healthy`` (both ailerons when the side is not told apart); empty for a fault-free
        flight.
    false_alarms : int
        Alarms (rising edges) before the onset minus :data:`FALSE_ALARM_LEAD_S` (in a fault-free flight, before
        its mislabelled tail, if any).
    channel : str or None
        Statistic (:func:`stat_names`) furthest above its threshold at the first alarm.
    costs : dict
        Hypothesis (``healthy`` and those of :data:`HYPOTHESES`) -> normalised squared residual over the
        isolation window (dimensionless); empty without an alarm.
    alarm_times_s : list of float
        Time of every alarm (rising edge), s from the record start.
    series : dict
        Time series for the figure (``t_s``, ``x``, ``ref``, ``u_hat``, ``z``, ``W``, ``thresholds``,
        ``alarm``); empty when not kept.
    unlabelled_from_s : float or None
        Start of the mislabelled tail of a fault-free flight, s from the record start.
    unlabelled_alarm_s : float or None
        First alarm in that tail, s from the record start.
    alarm_channels : list of str or None
        The statistic furthest above its threshold at each alarm of ``alarm_times_s``.
    """

    flight: str
    failure: str | None
    failed: tuple
    onset_s: float | None
    detected: bool
    detection_time_s: float | None
    detection_delay_s: float | None
    isolated: str | None
    candidates: list
    false_alarms: int
    channel: str | None
    costs: dict
    alarm_times_s: list
    series: dict
    unlabelled_from_s: float | None = None
    unlabelled_alarm_s: float | None = None
    alarm_channels: list = None  # the statistic furthest above its threshold at each alarm of alarm_times_s

    def to_json(self):
        return {"flight": self.flight, "failure": self.failure, "onset_s": _r(self.onset_s),
                "detected": self.detected, "detection_time_s": _r(self.detection_time_s),
                "detection_delay_s": _r(self.detection_delay_s), "isolated": self.isolated,
                "candidates": self.candidates, "false_alarms": self.false_alarms,
                "detecting_channel": self.channel, "true_actuators": list(self.failed),
                "isolation_correct": self.isolation_correct(),
                "unlabelled_from_s": _r(self.unlabelled_from_s), "unlabelled_alarm_s": _r(self.unlabelled_alarm_s),
                "alarms": [[_r(t, 2), c] for t, c in zip(self.alarm_times_s, self.alarm_channels or [])],
                "hypothesis_costs": {k: round(v, 2) for k, v in self.costs.items()}}

    def isolation_correct(self):
        if self.failure is None:
            return None
        truth = "+".join(self.failed)
        return self.isolated == truth


def _r(v, nd=3):
    return None if v is None else round(float(v), nd)


def _hypothesis_costs(R, resp, rec, t_alarm):
    t = rec.t_s
    k0 = int(np.searchsorted(t, t_alarm - ISOLATION_LOOKBACK_S))
    k1 = int(np.searchsorted(t, t_alarm + ISOLATION_HORIZON_S))
    k0 = max(k0, 1)
    sl = slice(k0, k1)
    mask = R["mask"][sl]
    base = R["base"][k0 - 1]  # frozen before the hypothesised onset
    decay = np.exp(-(t[sl] - t[k0]) / LP_TAU_S)[:, None]
    costs = {}
    S_sl = {k: v[sl] for k, v in R["S"].items()}

    def cost(u):
        e = (R["y"][sl] - base - resp.predict(S_sl, u)) / resp.sigma
        return float(np.sum(e[mask] ** 2))

    costs["healthy"] = cost(R["u_hat"][sl])
    for h, (idx, value) in HYPOTHESES.items():
        u = R["u_hat"][sl].copy()
        for j in idx:
            u[:, j] = value + (u[0, j] - value) * decay[:, 0]
        costs[h] = cost(u)
    return costs


_AILERONS = ("aileron_left", "aileron_right", "aileron_left+aileron_right")


def isolate(costs):
    """Isolated actuator(s) and candidates from the hypothesis costs of :func:`_hypothesis_costs`.

    The hypothesis with the smallest cost is isolated if it beats "healthy"; those within 10 % of its
    improvement are candidates; a tie between different actuators isolates none.  The side of an aileron is
    never guessed: a single aileron (or the pair) is named only if each other aileron hypothesis costs more by
    :data:`SIDE_MARGIN` of the improvement; otherwise nothing is isolated and both ailerons are the candidates.
    Returns ``(isolated or None, candidates)``.

    Parameters
    ----------
    costs : dict
        Hypothesis name (``healthy`` and those of :data:`HYPOTHESES`) -> normalised squared residual.

    Example
    -------
    >>> isolate({"healthy": 10.0, "throttle": 2.0, "aileron_left": 9.0, "aileron_right": 9.0,
    ...          "aileron_left+aileron_right": 9.5, "elevator": 9.0, "rudder_zero": 9.0, "rudder_left": 9.9,
    ...          "rudder_right": 9.9})
    ('throttle', ['throttle'])
    >>> isolate({"healthy": 10.0, "throttle": 9.0, "aileron_left": 4.0, "aileron_right": 4.5,
    ...          "aileron_left+aileron_right": 6.0, "elevator": 9.0, "rudder_zero": 9.0, "rudder_left": 9.9,
    ...          "rudder_right": 9.9})
    (None, ['aileron_left', 'aileron_right'])
    """
    hyp = {h: c for h, c in costs.items() if h != "healthy"}
    best = min(hyp, key=hyp.get)
    gain = costs["healthy"] - hyp[best]
    if not gain > 0:
        return None, []
    tol = 1e-6 * max(1.0, abs(hyp[best]))
    near = sorted((h for h, c in hyp.items() if c - hyp[best] <= max(0.1 * gain, tol)), key=hyp.get)
    candidates = list(dict.fromkeys(_isolated_name(h) for h in near))
    ties = [h for h in near if hyp[h] - hyp[best] <= tol]
    isolated = _isolated_name(best) if len({_isolated_name(h) for h in ties}) == 1 else None
    if best in _AILERONS:
        others = [hyp[h] - hyp[best] for h in _AILERONS if h != best]
        if min(others) <= SIDE_MARGIN * gain:
            isolated = None
            candidates = ["aileron_left", "aileron_right"] + [c for c in candidates if c not in _AILERONS]
    return isolated, candidates


def evaluate_flight(rec: FlightRecord, det: Detector, *, keep_series=True) -> FlightResult:
    """Detect and isolate on one flight (read with ``outputs=False`` or not: outputs are ignored).

    An alarm raised by the thrust-loss CUSUM while every :data:`SURFACE_OUTPUTS` statistic is below its threshold
    (an energy deficit with quiet surface residuals) is named ``throttle``; any other alarm is isolated by the
    hypothesis costs (:func:`isolate`).  In a flight with a mislabelled tail (``rec.unlabelled_from_s``) an alarm
    after that time is reported as ``unlabelled_alarm_s``, not as a false alarm.

    Parameters
    ----------
    rec : FlightRecord
        The flight.
    det : Detector
        Models and thresholds.
    keep_series : bool
        Keep the time series for the figure.
    """
    R = residuals(rec, det.cmd, det.resp)
    W = detection_stats(R, rec, det.resp, det.envelope)
    over = np.nan_to_num(W / det.thresholds, nan=0.0)
    n_ch = n_channel_stats()
    if not det.glr:
        over[:, n_ch:] = 0.0  # GLRs drawn, not used
    alarm = np.any(over > 1.0, axis=1)
    t = rec.t_s
    rising = np.flatnonzero(alarm & ~np.concatenate([[False], alarm[:-1]]))
    alarm_times = [float(t[k]) for k in rising]
    alarm_channels = [stat_names()[int(np.argmax(over[k]))] for k in rising]
    onset = rec.onset_s
    unl = rec.unlabelled_from_s if onset is None else None
    unl_alarm = None
    if onset is None:
        lim = np.inf if unl is None else unl - FALSE_ALARM_LEAD_S
        false_alarms = int(np.sum(t[rising] < lim))
        first = int(rising[0]) if rising.size and t[rising[0]] < lim else None
        if unl is not None:
            late = rising[t[rising] >= lim]
            unl_alarm = float(t[late[0]]) if late.size else None
    else:
        false_alarms = int(np.sum(t[rising] < onset - FALSE_ALARM_LEAD_S))
        after = np.flatnonzero(alarm & (t >= onset - FALSE_ALARM_LEAD_S))
        first = int(after[0]) if after.size else None
    detected = first is not None and onset is not None
    t_det = float(t[first]) if first is not None else None
    isolated, candidates, costs, channel = None, [], {}, None
    if first is not None:
        names = stat_names()
        channel = names[int(np.argmax(over[first]))]
        costs = _hypothesis_costs(R, det.resp, rec, t_det)
        surface = [names.index(f"{o} ({w:g} s)") for w in WINDOWS_S for o in SURFACE_OUTPUTS]
        if over[first, n_ch - 1] > 1.0 and np.all(over[first, surface] <= 1.0):
            isolated, candidates = "throttle", ["throttle"]
        else:
            isolated, candidates = isolate(costs)
    series = {}
    if keep_series:
        series = {"t_s": t, "x": R["S"]["x"], "ref": R["S"]["ref"], "u_hat": R["u_hat"], "z": R["z"], "W": W,
                  "thresholds": det.thresholds, "alarm": alarm}
    return FlightResult(flight=rec.name, failure=rec.failure, failed=rec.failed, onset_s=onset, detected=detected,
                        detection_time_s=t_det if detected else None,
                        detection_delay_s=(t_det - onset) if detected else None,
                        isolated=isolated if onset is not None else None,
                        candidates=candidates if onset is not None else [], false_alarms=false_alarms,
                        channel=channel, costs=costs, alarm_times_s=alarm_times, series=series,
                        unlabelled_from_s=unl, unlabelled_alarm_s=unl_alarm, alarm_channels=alarm_channels)


def failure_group(failure):
    """Group label of a ground-truth failure for the summary table."""
    if failure is None:
        return "none"
    if failure == "engine":
        return "engine"
    if failure.startswith("rudder"):
        return "rudder"
    if failure == "elevator":
        return "elevator"
    if " then " in failure:
        return "aileron (left, then right)"
    if failure == "aileron_left+aileron_right":
        return "aileron (both)"
    return "aileron (one)"


def summarize(results) -> dict:
    """Per failure type: flights, detected, delay mean/max, isolation accuracy, false alarms; and overall.

    Parameters
    ----------
    results : list of FlightResult
        One per evaluated flight (:func:`evaluate_flight`); delays are reported in s.
    """
    groups = {}
    for res in results:
        groups.setdefault(failure_group(res.failure), []).append(res)
    out = {}

    def block(rs):
        fail = [r for r in rs if r.failure is not None]
        delays = [r.detection_delay_s for r in fail if r.detected]
        iso = [r.isolation_correct() for r in fail]
        return {"flights": len(rs), "detected": sum(r.detected for r in fail),
                "delay_mean_s": _r(np.mean(delays)) if delays else None,
                "delay_max_s": _r(np.max(delays)) if delays else None,
                "isolation_accuracy": _r(np.mean(iso)) if iso else None,
                "false_alarms": int(sum(r.false_alarms for r in rs)),
                "flights_with_false_alarm": int(sum(r.false_alarms > 0 for r in rs))}

    for g, rs in sorted(groups.items()):
        out[g] = block(rs)
    out["all failures"] = block([r for r in results if r.failure is not None])
    out["all"] = block(list(results))
    return {"per_type": out, "baseline_keipour_icra2019": BASELINE,
            "settings": {"windows_s": list(WINDOWS_S), "false_alarm_p": FALSE_ALARM_P,
                         "thrust_arm_s": THRUST_ARM_S, "cusum_drift_mps2": CUSUM_DRIFT_MPS2,
                         "thrust_hold_s": THRUST_HOLD_S, "envelope_hold_s": ENVELOPE_HOLD_S,
                         "envelope_airspeed_margin_mps": ENVELOPE_AIRSPEED_MARGIN_MPS,
                         "pre_onset_margin_s": PRE_ONSET_MARGIN_S,
                         "baseline_tau_s": BASELINE_TAU_S, "filter_tau_s": LP_TAU_S,
                         "false_alarm_lead_s": FALSE_ALARM_LEAD_S, "actuators": list(ACTUATORS)}}
