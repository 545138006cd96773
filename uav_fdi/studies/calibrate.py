"""Calibration of the diagnosis: observer design choice and thresholds from fault-free flights.

``uav-fdi calibrate`` does three things and writes ``aircraft/<name>/fdi.toml``:

1. **Design choice (analytic).**  For candidate surface bandwidths and free
   x_b poles it computes, on the linear model at 25 m/s, the residual noise
   under the sensor noise model (:func:`~uav_fdi.diagnosis.incidence.residual_noise_std`)
   and the DC fault signatures, and keeps the design whose smallest
   isolation margin between two actuators (in noise-based thresholds, for the
   reference fault) is largest, among designs whose surface residual noise
   stays below 0.3 deg RMS.  The throttle channel runs at ``throttle_bandwidth``
   (default 3 rad/s) with a residual low-pass at the same frequency: its
   observer sees horizontal gusts and airspeed noise directly, and a slower
   one would take more than a second to see an engine cut.
2. **Floors** from calm-air flights with sensor noise and manoeuvres (airspeed,
   height and bank changes) at the scenario trims, on each back-end: the
   persistence-filtered peak of each residual (the largest value held for
   ``persist_s``), times ``margin``.
3. **kappa** (per actuator) from flights in light and moderate turbulence:
   the smallest factor on the running RMS that keeps every
   persistence-filtered residual below ``max(floor, kappa s(t))`` after
   arming, times ``kappa_margin`` (1.5: a handful of seeds sees only part of
   the turbulence's tail), and at least ``KAPPA_MIN``.

Example
-------
>>> choice = choose_design("aerosonde", surface_bandwidths=(10.0,), free_poles=(-5.0,))
>>> choice["free_pole_rad_s"], choice["bandwidths_rad_s"][1]
(-5.0, 10.0)
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.diagnosis.config import DiagnosisConfig, load_fdi_defaults, write_fdi_toml
from uav_fdi.diagnosis.incidence import dc_signatures, isolation_margins, residual_noise_std
from uav_fdi.diagnosis.logic import IsolationLogic
from uav_fdi.diagnosis.noise_model import fit_noise_models, write_noise_model
from uav_fdi.diagnosis.residuals import ResidualGenerator
from uav_fdi.linear.linearize import trim_and_linearize
from uav_fdi.runtime.loop import fly
from uav_fdi.runtime.scenario import parse_scenario
from uav_fdi.runtime.sensors import NOISE_SIGMA

__all__ = ["choose_design", "calibrate", "calm_air_peaks", "turbulence_kappa_needed", "write_fdi_file",
           "persistence_peak", "calibrate_smo"]

_TO_USER = np.array([100.0] + [180.0 / math.pi] * 5)
#: Smallest kappa written (channels that turbulence never pushed above their floor).
KAPPA_MIN = 4.0
MANOEUVRES = [{"t_s": 10.0, "airspeed_mps": 2.0}, {"t_s": 25.0, "bank_deg": 20.0}, {"t_s": 38.0, "bank_deg": 0.0},
              {"t_s": 45.0, "altitude_m": 10.0}]


def persistence_peak(r: np.ndarray, n: int) -> np.ndarray:
    """Per column, the largest |r| that is exceeded by n consecutive samples (running min, then max).

    Parameters
    ----------
    r : ndarray (n, k)
        The residuals, one column per channel.
    n : int
        The number of consecutive samples.
    """
    a = np.abs(r)
    if a.shape[0] < n:
        return np.zeros(a.shape[1])
    return sliding_window_view(a, n, axis=0).min(axis=-1).max(axis=0)


def _running_rms(r: np.ndarray, dt: float, cfg: DiagnosisConfig) -> np.ndarray:
    """The running RMS the isolation logic would use at each sample (its own code, replayed)."""
    logic = IsolationLogic(np.eye(6, dtype=int), np.zeros(6), dt, persist_s=cfg.persist_s, kappa=1.0,
                           tau_s=cfg.rms_window_s, arm_after_s=math.inf)
    out = np.empty_like(r)
    for k in range(r.shape[0]):
        logic.step(k * dt, r[k])
        out[k] = logic.sigma  # floor 0, kappa 1: the RMS itself
    return out


def choose_design(aircraft="aerosonde", surface_bandwidths=(5.0, 10.0, 20.0), free_poles=(-1.0, -2.0, -5.0, -10.0),
                  noise_limit_deg=0.3, backend="builtin", throttle_bandwidth=3.0) -> dict:
    """Analytic choice of the surface bandwidth and free pole (step 1 of the module docstring).

    Parameters
    ----------
    aircraft : str
        Aircraft name or folder.
    surface_bandwidths : sequence of float
        Candidate bandwidths of the surface channels, rad/s.
    free_poles : sequence of float
        Candidate free poles of the x_b block, rad/s (negative).
    noise_limit_deg : float
        Largest surface residual noise a candidate may have, deg RMS.
    backend : str
        The back-end whose linear model at 25 m/s is used.
    throttle_bandwidth : float
        Bandwidth of the throttle channel and its residual low-pass, rad/s.
    """

    lm = trim_and_linearize(backend, 25.0, 100.0, aircraft=aircraft)
    base = DiagnosisConfig()
    lowpass = (throttle_bandwidth, 0.0, 0.0, 0.0, 0.0, 0.0)
    rows = []
    for bw in surface_bandwidths:
        for fp in free_poles:
            bws = (throttle_bandwidth,) + (bw,) * 5
            gen = ResidualGenerator(lm, bandwidths_rad_s=bws, free_pole_rad_s=fp, residual_lowpass_rad_s=lowpass)
            noise = residual_noise_std(gen, NOISE_SIGMA)
            G = dc_signatures(gen)
            margins = isolation_margins(G, 5.0 * noise, base.delta_ref)
            worst = min(margins, key=margins.get)
            rows.append({"surface_bandwidth_rad_s": bw, "free_pole_rad_s": fp,
                         "noise_std": dict(zip(ACTUATOR_NAMES, (noise * _TO_USER).round(4).tolist())),
                         "min_margin": round(margins[worst], 3), "min_pair": worst,
                         "margins": {k: round(v, 2) for k, v in margins.items()}})
    ok = [r for r in rows if max(list(r["noise_std"].values())[1:]) < noise_limit_deg] or rows
    best = max(ok, key=lambda r: r["min_margin"])
    return {"bandwidths_rad_s": (throttle_bandwidth,) + (best["surface_bandwidth_rad_s"],) * 5,
            "residual_lowpass_rad_s": lowpass,
            "free_pole_rad_s": best["free_pole_rad_s"], "chosen": best, "candidates": rows}


def _flight(backend, v, turbulence, seed, duration_s, manoeuvres, cfg):

    cmds = []
    if manoeuvres:
        for c in MANOEUVRES:
            if c["t_s"] >= duration_s:
                continue
            d = dict(c)
            if "airspeed_mps" in d:
                d["airspeed_mps"] = v + d["airspeed_mps"]
            if "altitude_m" in d:
                d["altitude_m"] = 100.0 + d["altitude_m"]
            cmds.append(d)
    sc = parse_scenario({"name": "calibrate", "backend": backend, "duration_s": duration_s, "seed": seed,
                         "trim": {"airspeed_mps": v, "altitude_m": 100.0},
                         "environment": {"turbulence": turbulence, "sensor_noise": True},
                         "command": cmds})
    # residuals only: the logic never flags with infinite thresholds
    return fly(sc, write_log=False, diagnosis_config=dataclasses.replace(cfg, threshold_scale=math.inf,
                                                                        active_isolation=False))


def _persist_samples(cfg, r) -> int:
    return max(1, int(round(cfg.persist_s / (r.t[1] - r.t[0]))))


def _kept(r, be, v, turbulence) -> dict:
    """What the hypothesis noise model needs of a calibration flight."""
    return {"backend": be, "airspeed_mps": v, "turbulence": turbulence, "diagnosis": r.diagnosis, "r": r.residual,
            "y": r.x_meas, "u_exp": r.u_expected}


def calm_air_peaks(cfg, backends, airspeeds, seeds, duration_s, flights, progress=None, keep=None) -> dict:
    """Step 2's flights: per back-end, the persistence-filtered residual peaks after arming.

    Calm air with sensor noise and :data:`MANOEUVRES`, at every airspeed and
    seed; one record per flight is appended to ``flights``.

    Parameters
    ----------
    cfg : DiagnosisConfig
        The diagnosis settings flown (residuals only).
    backends : sequence of str
        The back-ends to fly.
    airspeeds : sequence of float
        The airspeeds, m/s.
    seeds : sequence of int
        The seeds flown at each airspeed.
    duration_s : float
        Length of each flight, s.
    flights : list
        Each flight's record is appended to it.
    progress : callable, optional
        Called with each flight's record.
    keep : list, optional
        When given, what the hypothesis noise model needs of each flight is appended to it.
    """
    peaks = {}
    for be in backends:
        peaks[be] = np.zeros(6)
        for v in airspeeds:
            for s in seeds:
                r = _flight(be, v, "none", s, duration_s, True, cfg)
                peak = persistence_peak(r.residual[r.t >= cfg.arm_after_s], _persist_samples(cfg, r))
                peaks[be] = np.maximum(peaks[be], peak)
                if keep is not None:
                    keep.append(_kept(r, be, v, "none"))
                flights.append({"backend": be, "airspeed_mps": v, "turbulence": "none", "seed": s,
                                "peak": dict(zip(ACTUATOR_NAMES, (peak * _TO_USER).round(3).tolist()))})
                if progress:
                    progress(flights[-1])
    return peaks


def turbulence_kappa_needed(cfg, floors, backends, turbulence, seeds, duration_s, flights, progress=None,
                            keep=None):
    """Step 3's flights at 25 m/s: the smallest factor on the running RMS that keeps every
    persistence-filtered residual above ``floors`` below the threshold, per actuator.

    Parameters
    ----------
    cfg : DiagnosisConfig
        The diagnosis settings flown (residuals only).
    floors : array_like (6,)
        The thresholds' floors (SI).
    backends : sequence of str
        The back-ends to fly.
    turbulence : sequence of str
        The turbulence levels.
    seeds : sequence of int
        The seeds flown at each level.
    duration_s : float
        Length of each flight, s.
    flights : list
        Each flight's record is appended to it.
    progress : callable, optional
        Called with each flight's record.
    keep : list, optional
        When given, what the hypothesis noise model needs of each flight is appended to it.
    """
    kappa_needed = np.zeros(6)
    arm = cfg.arm_after_s
    for be in backends:
        for turb in turbulence:
            for s in seeds:
                r = _flight(be, 25.0, turb, s, duration_s, True, cfg)
                n_on = _persist_samples(cfg, r)
                rms = _running_rms(r.residual, r.t[1] - r.t[0], cfg)
                m = r.t >= arm
                held = sliding_window_view(np.abs(r.residual[m]), n_on, axis=0).min(axis=-1)
                ratio = np.where(held > floors, held / np.maximum(rms[m][n_on - 1:], 1e-12), 0.0)
                need = ratio.max(axis=0)
                kappa_needed = np.maximum(kappa_needed, need)
                if keep is not None:
                    keep.append(_kept(r, be, 25.0, turb))
                flights.append({"backend": be, "airspeed_mps": 25.0, "turbulence": turb, "seed": s,
                                "kappa_needed": dict(zip(ACTUATOR_NAMES, need.round(3).tolist())),
                                "peak": dict(zip(ACTUATOR_NAMES, (held.max(axis=0) * _TO_USER).round(3).tolist()))})
                if progress:
                    progress(flights[-1])
    return kappa_needed


def calibrate(aircraft="aerosonde", backends=("builtin", "jsbsim"), airspeeds=(20.0, 25.0, 30.0),
              turbulence=("light", "moderate"), seeds=(11, 12, 13), duration_s=60.0, margin=1.25, design=None,
              progress=None, kappa_margin=1.5, throttle_channel="accelerometer") -> DiagnosisConfig:
    """Run the calibration flights and return the calibrated :class:`DiagnosisConfig`.

    Parameters
    ----------
    aircraft : str
        Aircraft name or folder.
    backends : sequence of str
        The back-ends to fly.
    airspeeds : sequence of float
        The calm-air flights' airspeeds, m/s (step 2).
    turbulence : sequence of str
        The turbulence levels of the kappa flights (step 3).
    seeds : sequence of int
        The seeds flown at each condition.
    duration_s : float
        Length of each flight, s.
    margin : float
        Factor on the calm-air peaks giving the floors.
    design : dict, optional
        The design choice (:func:`choose_design`); default computed.
    progress : callable, optional
        Called with each flight's record as it is flown.
    kappa_margin : float
        Factor on the kappa the turbulent flights needed.
    throttle_channel : str
        ``"accelerometer"`` or ``"uidfo"``: where the throttle residual comes from.
    """
    t0 = time.perf_counter()
    design = design or choose_design(aircraft)
    arm = 8.0
    base = dataclasses.replace(DiagnosisConfig(), bandwidths_rad_s=tuple(design["bandwidths_rad_s"]),
                               residual_lowpass_rad_s=tuple(design["residual_lowpass_rad_s"]),
                               free_pole_rad_s=float(design["free_pole_rad_s"]), throttle_channel=throttle_channel,
                               arm_after_s=arm)
    flights, kept = [], []
    floors = margin * np.max(list(calm_air_peaks(base, backends, airspeeds, seeds, duration_s, flights,
                                                 progress, keep=kept).values()), axis=0)
    kappa_needed = turbulence_kappa_needed(base, floors, backends, turbulence, seeds, duration_s, flights, progress,
                                           keep=kept)
    # the hypothesis logic's noise model from the same fault-free flights (uav_fdi.diagnosis.noise_model)

    noise, noise_notes = fit_noise_models(kept, base.hypothesis, kept[0]["diagnosis"].dt, arm,
                                          rms_window_s=base.rms_window_s)
    kappa = np.maximum(kappa_margin * kappa_needed, KAPPA_MIN)
    notes = {"margin": margin, "kappa_margin": kappa_margin, "duration_s": duration_s, "backends": list(backends), "airspeeds_mps": list(airspeeds),
             "turbulence": ["none", *turbulence], "seeds": list(seeds),
             "kappa_needed": dict(zip(ACTUATOR_NAMES, kappa_needed.round(3).tolist())),
             "wall_time_s": round(time.perf_counter() - t0, 1), "flights": flights,
             "design_choice": design["chosen"], "noise_model": noise_notes}
    # the hypothesis tests are the default wherever their noise model was calibrated
    return dataclasses.replace(base, sigma=tuple(floors.tolist()), kappa=tuple(kappa.tolist()), arm_after_s=arm,
                               source="calibration", notes=notes, noise_model=noise,
                               method="hypothesis" if noise else base.method)


def write_fdi_file(cfg: DiagnosisConfig, path: Path) -> Path:
    """Write the calibration: ``fdi.toml`` (:func:`~uav_fdi.diagnosis.config.write_fdi_toml`, comments of an
    existing file kept) and, with a noise model, ``residual_noise.json`` beside it.

    Parameters
    ----------
    cfg : DiagnosisConfig
        The calibrated settings.
    path : Path
        The ``fdi.toml`` to write.
    """
    write_fdi_toml(cfg, path)
    if cfg.noise_model:
        write_noise_model(cfg.noise_model, Path(path).with_name("residual_noise.json"), cfg.notes.get("noise_model"))
    return Path(path)


def _pair_max(v):
    """Right and left aileron (1, 2) and elevator (3, 4) set to the larger value of their pair."""
    v = np.array(v, dtype=float)
    for i, j in ((1, 2), (3, 4)):
        v[i] = v[j] = max(v[i], v[j])
    return v


def calibrate_smo(aircraft="aerosonde", backends=("builtin", "jsbsim"), airspeeds=(20.0, 25.0, 30.0),
                  turbulence=("light", "moderate"), seeds=(11, 12, 13), duration_s=60.0, margin=1.25,
                  kappa_margin=1.5, symmetric_pairs=True, progress=None, estimator="smo") -> dict:
    """Threshold floors and kappa of the SMO (or SOSM) residuals, by steps 2 and 3 of ``uav-fdi calibrate``.

    ``estimator`` is ``"smo"`` (``fdi.toml`` ``[smo]``) or ``"sosm"`` (the
    super-twisting bank, ``[sosm]``); the method is the same for both.

    The flights, manoeuvres and formulas are those of
    :func:`calibrate` (its helpers are reused), with
    ``estimator = "smo"`` and the logic settings (persistence, RMS window,
    arming) of the aircraft's ``fdi.toml`` and the SMO's own throttle residual
    (``throttle_channel = "uidfo"``, the observer's estimate):

    * floors = ``margin`` x the largest persistence-filtered residual after
      arming over calm-air flights with the calibration manoeuvres at every
      airspeed, seed and back-end;
    * kappa = ``kappa_margin`` x the smallest factor on the running RMS that
      keeps every persistence-filtered residual above its floor below
      ``kappa s(t)``, over light and moderate turbulence at 25 m/s, at least
      :data:`KAPPA_MIN`;
    * ``symmetric_pairs`` (the one departure from the UIDFO's calibration):
      the right and left aileron, and the right and left elevator, get the
      larger peak and the larger kappa of their pair.  Manoeuvres and gusts
      drive the two residuals of a pair equally and oppositely, and the
      derived table tells right from left mostly by a 2-3 % difference in
      G, so a lower threshold on one side decides the isolation: with the
      unequal floors of three seeds (1.22 / 1.36 deg) a roll-out in
      moderate turbulence raised the right aileron's kappa to 10.7 against
      6.5 on the left, and a JSBSim right-aileron fault was then isolated
      as the left aileron (docs/smo-vs-uidfo.md).

    Parameters
    ----------
    aircraft : str
        Aircraft name or folder.
    backends : sequence of str
        The back-ends to fly.
    airspeeds : sequence of float
        The calm-air flights' airspeeds, m/s.
    turbulence : sequence of str
        The turbulence levels of the kappa flights.
    seeds : sequence of int
        The seeds flown at each condition.
    duration_s : float
        Length of each flight, s.
    margin : float
        Factor on the calm-air peaks giving the floors.
    kappa_margin : float
        Factor on the kappa the turbulent flights needed.
    symmetric_pairs : bool
        Give each left/right pair the larger floor and kappa of the two (see above).
    progress : callable, optional
        Called with each flight's record as it is flown.
    estimator : str
        ``"smo"`` or ``"sosm"``.

    Returns
    -------
    dict
        ``threshold``, ``peak`` and ``peak_by_backend`` (throttle %, surfaces
        deg), ``kappa``,
        ``kappa_needed`` (per actuator), ``flights`` (one record each) and
        the settings used.  The aircraft's ``fdi.toml`` ``[smo]`` and
        :data:`~uav_fdi.diagnosis.smo_residuals.SMO_CALIBRATION`
        hold the committed result (``python benchmarks/smo_comparison.py
        --calibrate`` reruns it).

    Example
    -------
    >>> cal = calibrate_smo(backends=("builtin",), airspeeds=(25.0,), seeds=(11,),
    ...                     turbulence=("light",), duration_s=15.0)  # doctest: +SKIP
    >>> sorted(cal["threshold"])[:2]  # doctest: +SKIP
    ['aileron_left', 'aileron_right']
    """

    t0 = time.perf_counter()
    # the throttle entries are the SMO's own throttle residual (throttle_channel "uidfo": the observer's);
    # with the accelerometer channel smo_config keeps fdi.toml's throttle values instead
    if estimator not in ("smo", "sosm"):
        raise ValueError(f"estimator: 'smo' or 'sosm', got {estimator!r}")
    base = dataclasses.replace(load_fdi_defaults(aircraft), estimator=estimator, throttle_channel="uidfo")
    if estimator == "sosm" and base.sosm_sigma is None:  # a first calibration: the residuals do not use them
        base = dataclasses.replace(base, sosm_sigma=base.sigma, sosm_kappa=base.kappa)
    arm = base.arm_after_s
    flights = []
    by_backend = calm_air_peaks(base, backends, airspeeds, seeds, duration_s, flights, progress)
    peaks = np.max(list(by_backend.values()), axis=0)
    if symmetric_pairs:
        peaks = _pair_max(peaks)
    floors = margin * peaks
    kappa_needed = turbulence_kappa_needed(base, floors, backends, turbulence, seeds, duration_s, flights, progress)
    if symmetric_pairs:
        kappa_needed = _pair_max(kappa_needed)
    kappa = np.maximum(kappa_margin * kappa_needed, KAPPA_MIN)

    def user(x):
        return dict(zip(ACTUATOR_NAMES, (np.asarray(x) * _TO_USER).round(3).tolist()))

    return {"threshold": user(floors), "peak": user(peaks),
            "peak_by_backend": {be: user(v) for be, v in by_backend.items()},
            "kappa": dict(zip(ACTUATOR_NAMES, kappa.round(3).tolist())),
            "kappa_needed": dict(zip(ACTUATOR_NAMES, kappa_needed.round(3).tolist())),
            "estimator": estimator,
            "margin": margin, "kappa_margin": kappa_margin, "symmetric_pairs": bool(symmetric_pairs),
            "backends": list(backends),
            "airspeeds_mps": list(airspeeds), "turbulence": ["none", *turbulence], "seeds": list(seeds),
            "duration_s": duration_s, "persist_s": base.persist_s, "arm_after_s": arm,
            "flights": flights, "wall_time_s": round(time.perf_counter() - t0, 1)}
