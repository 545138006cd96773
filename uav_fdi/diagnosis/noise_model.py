"""The hypothesis logic's residual noise model: calm-air floor matrices and the detection threshold.

:mod:`uav_fdi.diagnosis.hypothesis` whitens the window means of the
hypothesis residuals with ``Sigma_h = F_h + S_h``: ``S_h`` is learned on line,
``F_h`` is the calm-air floor written here, per trim airspeed:

* ``F_h(V)``: the mean of ``ebar_h ebar_h^T`` after arming over the calm-air
  calibration flights at ``V`` (sensor noise, manoeuvres: airspeed, bank and
  height changes; both back-ends pooled), plus a small diagonal
  ``regularisation`` (the directions that neither noise nor manoeuvres fill,
  e.g. the difference of the two elevator residuals on the built-in model, are
  not trusted below it).
* ``detect_chi2``: ``margin`` times the largest detection statistic ``J_0``
  seen after arming in every fault-free calibration flight (calm and
  turbulent), and at least the chi-squared(6) quantile of the design
  false-alarm rate (:func:`~uav_fdi.diagnosis.hypothesis.chi2_exceedance_rate`).

The file ``aircraft/<name>/residual_noise.json`` holds the airspeeds, the
floors (SI: throttle fraction, rad; shape (airspeeds, 7, 6, 6)) and how they
were made.

Example
-------
>>> import numpy as np
>>> F = floors_from_moments({25.0: [np.eye(6)[None].repeat(7, 0) * 1e-6]}, regularisation=np.zeros(6))
>>> F.floors.shape, F.airspeeds_mps
((1, 7, 6, 6), (25.0,))
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from uav_fdi import defaults
from uav_fdi.diagnosis.config import NoiseModel
from uav_fdi.diagnosis.hypothesis import HypothesisBank, HypothesisLogic, hypothesis_names

__all__ = ["REGULARISATION", "hypothesis_series", "window_moments", "floors_from_moments", "max_statistic",
           "write_noise_model", "fit_noise_models", "chi2_rate_per_hour"]

#: Diagonal added to every floor matrix (throttle fraction, rad): 0.3 % and 0.03 deg, squared.
REGULARISATION = np.array([0.003] + [math.radians(0.03)] * 5)


def _parity_shifts(diag, y, u_exp, r):
    if diag.parity is None:
        return None
    diag.parity.corrected[...] = False
    return diag.parity.hypothesis_shift(np.asarray(y, float), np.asarray(u_exp, float),
                                        np.asarray(u_exp, float) + np.asarray(r, float))


def hypothesis_series(diag, r, y, u_exp) -> np.ndarray:
    """The hypothesis residuals ``eps`` (n, 7, 6) of a recorded flight, replayed on its diagnosis' design.

    Parameters
    ----------
    diag : Diagnosis
        The recorded flight's diagnosis (its design).
    r : ndarray (n, 6)
        The recorded residuals.
    y : ndarray (n, 9)
        The recorded measurements.
    u_exp : ndarray (n, 6)
        The recorded expected actuator positions.
    """
    bank = HypothesisBank.from_generator(diag.gen, diag.parity)
    bank.reset()
    r = np.asarray(r, float)
    ps = _parity_shifts(diag, y, u_exp, r)
    return np.array([bank.step(r[k], None if ps is None else ps[k]) for k in range(len(r))])


def window_moments(eps, dt, window_s, start_s) -> np.ndarray:
    """Mean of ``ebar ebar^T`` (7, 6, 6) after ``start_s``, ``ebar`` the exponential window mean of ``eps``.

    Parameters
    ----------
    eps : ndarray (n, 7, 6)
        The hypothesis residuals (:func:`hypothesis_series`).
    dt : float
        Sample time, s.
    window_s : float
        Time constant of the exponential window, s.
    start_s : float
        The moments are taken after this time, s.
    """
    b = math.exp(-dt / window_s)
    eb = np.zeros(eps.shape[1:])
    acc = np.zeros(eps.shape[1:] + eps.shape[-1:])
    n = 0
    for k in range(len(eps)):
        eb = b * eb + (1.0 - b) * eps[k]
        if k * dt >= start_s:
            acc += np.einsum("hi,hj->hij", eb, eb)
            n += 1
    return acc / max(n, 1)


def floors_from_moments(moments_by_airspeed: dict, regularisation=REGULARISATION, source="") -> NoiseModel:
    """Floors: per airspeed, the mean of the flights' moments plus ``diag(regularisation^2)``.

    Parameters
    ----------
    moments_by_airspeed : dict
        ``{airspeed_mps: [moments of each flight]}`` (:func:`window_moments`).
    regularisation : array_like (6,)
        Added as ``diag(regularisation^2)`` (throttle fraction, rad).
    source : str
        Where the floors came from, kept in the model.
    """
    v = sorted(moments_by_airspeed)
    reg = np.diag(np.asarray(regularisation, float) ** 2)
    F = np.array([np.mean(moments_by_airspeed[a], axis=0) + reg[None] for a in v])
    F = 0.5 * (F + np.swapaxes(F, -1, -2))
    return NoiseModel(airspeeds_mps=tuple(float(a) for a in v), floors=F, source=source)


def max_statistic(diag, noise: NoiseModel, settings, records, dt, arm_after_s,
                  rms_window_s=defaults.RMS_WINDOW_S) -> list:
    """Largest detection statistic after arming in each fault-free record ``(r, y, u_exp)`` (one design, batched).

    Parameters
    ----------
    diag : Diagnosis
        The design the records are replayed on.
    noise : NoiseModel
        The floors to whiten with.
    settings : HypothesisSettings
        The hypothesis logic's settings.
    records : list of tuple
        ``(r, y, u_exp)`` of each fault-free flight.
    dt : float
        Sample time, s.
    arm_after_s : float
        The logic arms after this time, s.
    rms_window_s : float
        Time constant of the running RMS, s.
    """
    n = min(len(rec[0]) for rec in records)
    logic = HypothesisLogic(HypothesisBank.from_generator(diag.gen, diag.parity), noise.at(diag.lm.trim.airspeed_mps),
                            dt, window_s=settings.window_s, detect_chi2=math.inf, consistent_chi2=math.inf,
                            margin=settings.margin, isolate_hold_s=settings.isolate_hold_s,
                            rms_window_s=rms_window_s, arm_after_s=arm_after_s, beta=settings.beta,
                            prior=noise.turbulence_prior, prior_weight=noise.prior_weight)
    logic.reset(n=len(records))
    R = np.stack([np.asarray(rec[0], float)[:n] for rec in records], 1)
    P = [_parity_shifts(diag, rec[1][:n], rec[2][:n], rec[0][:n]) for rec in records]
    P = None if P[0] is None else np.stack(P, 1)
    peak = np.zeros(len(records))
    for k in range(n):
        logic.step(k * dt, R[k], None if P is None else P[k])
        if k * dt >= arm_after_s:
            peak = np.maximum(peak, logic._D)
    return peak.tolist()


def write_noise_model(models: dict, path, notes: dict | None = None) -> Path:
    """Write ``residual_noise.json`` (atomically) from ``{back-end: NoiseModel}``.

    Parameters
    ----------
    models : dict
        ``{back-end: NoiseModel}``.
    path : str or Path
        The file to write.
    notes : dict, optional
        Notes stored with the models (how they were fitted).
    """
    path = Path(path)
    doc = {"what": "calm-air floor matrices of the hypothesis residuals' window means and the detection "
                   "threshold, per back-end (uav_fdi.diagnosis.noise_model)",
           "units": "SI: throttle fraction, rad (squared)", "hypotheses": list(hypothesis_names()),
           "backends": {be: {"airspeeds_mps": list(m.airspeeds_mps), "detect_chi2": m.detect_chi2,
                             "floors": np.asarray(m.floors).tolist(),
                             **({} if m.turbulence_prior is None else {
                                 "turbulence_prior": np.asarray(m.turbulence_prior).tolist(),
                                 "prior_weight": m.prior_weight})} for be, m in sorted(models.items())},
           "notes": notes or {}}
    tmp = Path(str(path) + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    tmp.replace(path)
    return path


#: Initial weight of the turbulence prior in the learned statistics, a fraction of a full window.
PRIOR_WEIGHT = 1.0


def fit_noise_models(flights, settings, dt, arm_after_s, margin=defaults.CALIBRATION_MARGIN,
                     regularisation=REGULARISATION,
                     rms_window_s=defaults.RMS_WINDOW_S, prior_weight=PRIOR_WEIGHT) -> tuple:
    """Per back-end noise models from fault-free calibration flights; returns ``(models, notes)``.

    ``flights``: dicts with ``backend``, ``airspeed_mps``, ``turbulence``, ``diagnosis`` (the flight's
    :class:`~uav_fdi.diagnosis.monitor.Diagnosis`, or an equal design, e.g. rebuilt for a flight kept
    on disk) and the recorded ``r``, ``y``, ``u_exp``; optionally ``moments``, the flight's
    :func:`window_moments` already computed (the same numbers, without replaying the flight for them).
    Floors come from the calm-air flights; ``detect_chi2`` is ``margin`` times the largest
    statistic of every flight of that back-end replayed with those floors.

    Parameters
    ----------
    flights : list of dict
        The calibration flights (see above).
    settings : HypothesisSettings
        The hypothesis logic's settings.
    dt : float
        Sample time, s.
    arm_after_s : float
        The logic arms after this time, s.
    margin : float
        Factor on the largest fault-free statistic giving ``detect_chi2``.
    regularisation : array_like (6,)
        Added to the floors as ``diag(regularisation^2)``.
    rms_window_s : float
        Time constant of the running RMS, s.
    prior_weight : float
        Initial weight of the turbulence prior (the mean of ``ebar ebar^T`` after arming over the flights in
        turbulence, where the learned statistics start), a fraction of a full learning window.
    """
    from collections import defaultdict

    def flight_moments(f):
        if f.get("moments") is not None:
            return np.asarray(f["moments"], float)
        eps = hypothesis_series(f["diagnosis"], f["r"], f["y"], f["u_exp"])
        return window_moments(eps, dt, settings.window_s, arm_after_s)

    moments = defaultdict(lambda: defaultdict(list))
    for f in flights:
        if f["turbulence"] == "none":
            moments[f["backend"]][f["airspeed_mps"]].append(flight_moments(f))
    models, notes = {}, {}
    for be, mom in moments.items():
        base = floors_from_moments(mom, regularisation)
        rough = [flight_moments(f) for f in flights if f["backend"] == be and f["turbulence"] != "none"]
        if rough:
            prior = np.mean(rough, axis=0)
            prior = 0.5 * (prior + np.swapaxes(prior, -1, -2))
            base = NoiseModel(airspeeds_mps=base.airspeeds_mps, floors=base.floors, turbulence_prior=prior,
                              prior_weight=float(prior_weight))
        groups = defaultdict(list)
        for f in flights:
            if f["backend"] == be:
                groups[f["airspeed_mps"]].append(f)
        peaks = []
        for _, fs in sorted(groups.items()):
            peaks += max_statistic(fs[0]["diagnosis"], base, settings, [(f["r"], f["y"], f["u_exp"]) for f in fs],
                                   dt, arm_after_s, rms_window_s)
        h = margin * max(peaks)
        models[be] = NoiseModel(airspeeds_mps=base.airspeeds_mps, floors=base.floors, detect_chi2=h,
                                turbulence_prior=base.turbulence_prior, prior_weight=base.prior_weight)
        notes[be] = {"flights": len(peaks), "calm_flights": sum(len(v) for v in mom.values()),
                     "max_statistic": round(max(peaks), 3), "margin": margin, "detect_chi2": round(h, 3),
                     "nominal_false_alarm_per_hour": chi2_rate_per_hour(h, settings.window_s)}
    return models, notes


def chi2_rate_per_hour(threshold, window_s, dof=1) -> float:
    """Nominal up-crossings per hour of a chi-squared(dof) window-mean statistic above ``threshold``.

    Parameters
    ----------
    threshold : float
        The statistic's threshold.
    window_s : float
        Time constant of the window mean, s.
    dof : int
        Degrees of freedom of the chi-squared statistic.
    """
    from uav_fdi.diagnosis.hypothesis import chi2_exceedance_rate

    return float(3600.0 * chi2_exceedance_rate(threshold, dof, window_s))
