"""Calibration of the diagnosis: observer design choice and thresholds from fault-free flights.

``uav-fdi calibrate`` does these steps and writes ``aircraft/<name>/fdi.toml``:

0. **Envelope** (:func:`flight_envelope`).  Unless the airspeeds are given,
   the package's trim (:func:`uav_fdi.linear.trim.trim`) on every back-end
   asked for finds the lowest airspeed ``V_min`` (on a 0.5 m/s grid) where
   the aircraft trims with margin, straight and in the manoeuvres' 20 deg
   bank: throttle at most :data:`THROTTLE_MARGIN` of its range and every
   surface within :data:`SURFACE_MARGIN` of its travel.  The calm-air
   airspeeds are ``V_min`` x :data:`SPEED_RATIOS` (1, 1.25, 1.5), squeezed
   evenly into the usable range when its top (less the manoeuvres' 2 m/s
   airspeed step) is lower; the turbulence flights fly the middle one.  The
   altitude is 100 m (then the others of :data:`ALTITUDES_M` if nothing trims
   there).  Every flight below, and the design choice, uses them.
1. **Design choice (analytic).**  For candidate surface bandwidths and free
   x_b poles it computes, on the linear model at the turbulence airspeed, the residual noise
   under the sensor noise model (:func:`~uav_fdi.diagnosis.incidence.residual_noise_std`)
   and the DC fault signatures, and keeps the design whose smallest
   isolation margin between two actuators (in noise-based thresholds, for the
   reference fault) is largest, among designs whose surface residual noise
   stays below 0.3 deg RMS.  The throttle channel runs at ``throttle_bandwidth``
   (default 3 rad/s) with a residual low-pass at the same frequency: its
   observer sees horizontal gusts and airspeed noise directly, and a slower
   one would take more than a second to see an engine cut.
2. **Floors** from calm-air flights with sensor noise and manoeuvres (airspeed,
   height and bank changes) at the envelope's airspeeds, on each back-end: the
   persistence-filtered peak of each residual (the largest value held for
   ``persist_s``), times ``margin``.
3. **kappa** (per actuator) from flights in light and moderate turbulence:
   the smallest factor on the running RMS that keeps every
   persistence-filtered residual below ``max(floor, kappa s(t))`` after
   arming, times ``kappa_margin`` (1.5: a handful of seeds sees only part of
   the turbulence's tail), and at least ``KAPPA_MIN``.
4. Steps 2 and 3 again for the sliding mode (``[smo]``) and super-twisting
   (``[sosm]``) estimators (:func:`calibrate_smo`), unless ``estimators``
   leaves them out.

**Resume.**  With a work folder (``work_dir``; the command's default is
``.calibration-<aircraft>`` beside the output file, or beside the aircraft
folder when the output lies in it, :func:`default_work_dir`) each flight's
kept result is written atomically to ``<work>/flights/<key>.json`` as soon as
it is flown: its peaks and its kappa curve (the kappa a floor would need,
for every floor), and for the UIDFO flights the inputs of the noise model's
replay (residuals, measurements and expected positions, ``<key>.npz``: the
detection threshold replays every flight with floors known only at the end).
The key is a digest of everything that determines the flight: estimator,
back-end, aircraft files, airspeed, altitude, turbulence, seed, duration,
manoeuvres, the diagnosis settings flown (design included) and the package's
code.  A rerun reuses the flights whose key it finds and flies the rest; the
result is the same as that of one uninterrupted run.  :func:`write_fdi_file`
writes the final files atomically and then removes the work folder.

Example
-------
>>> choice = choose_design("aerosonde", surface_bandwidths=(10.0,), free_poles=(-5.0,))
>>> choice["free_pole_rad_s"], choice["bandwidths_rad_s"][1]
(-5.0, 10.0)
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import pickle
import shutil
import time
from pathlib import Path

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from uav_fdi import defaults
from uav_fdi.aircraft.params import ACTUATOR_NAMES, aircraft_dir, load_aircraft
from uav_fdi.design_cache import code_digest, files_digest
from uav_fdi.diagnosis.config import DiagnosisConfig, load_fdi_defaults, write_fdi_toml
from uav_fdi.diagnosis.incidence import dc_signatures, isolation_margins, residual_noise_std
from uav_fdi.diagnosis.logic import IsolationLogic
from uav_fdi.diagnosis.noise_model import fit_noise_models, hypothesis_series, window_moments, write_noise_model
from uav_fdi.diagnosis.residuals import ResidualGenerator
from uav_fdi.errors import TrimError, UserInputError
from uav_fdi.linear.linearize import trim_and_linearize
from uav_fdi.linear.trim import make_backend, stall_speed_mps, trim
from uav_fdi.progress import progress_bar
from uav_fdi.runtime.loop import build_diagnosis, build_plant, fly, trim_plant
from uav_fdi.runtime.scenario import parse_scenario
from uav_fdi.runtime.sensors import NOISE_SIGMA
from uav_fdi.validation import MAX_AIRSPEED_MPS, MAX_ALTITUDE_M, number

__all__ = ["choose_design", "calibrate", "calm_air_peaks", "turbulence_kappa_needed", "write_fdi_file",
           "persistence_peak", "calibrate_smo", "flight_envelope", "default_work_dir", "CalibrationInterrupted",
           "ESTIMATORS", "KAPPA_MIN", "MANOEUVRES", "THROTTLE_MARGIN", "SURFACE_MARGIN", "SPEED_RATIOS",
           "ALTITUDES_M", "MIN_ALTITUDE_M"]

_TO_USER = np.array([100.0] + [180.0 / math.pi] * 5)
#: Smallest kappa written (channels that turbulence never pushed above their floor).
KAPPA_MIN = 4.0
MANOEUVRES = [{"t_s": 10.0, "airspeed_mps": 2.0}, {"t_s": 25.0, "bank_deg": 20.0}, {"t_s": 38.0, "bank_deg": 0.0},
              {"t_s": 45.0, "altitude_m": 10.0}]
#: The estimators ``calibrate`` can calibrate: the UIDFO (``[logic]``, the noise model), ``[smo]``, ``[sosm]``.
ESTIMATORS = ("uidfo", "smo", "sosm")
#: Largest trim throttle of a usable airspeed, a fraction of the throttle range (the rest: climbs, gusts).
THROTTLE_MARGIN = 0.8
#: Largest trim deflection of every surface at a usable airspeed (also in the manoeuvres' bank), a fraction of
#: its travel.
SURFACE_MARGIN = 0.75
#: The calm-air airspeeds as multiples of the lowest usable one (the middle one: the turbulence flights).
SPEED_RATIOS = (1.0, 1.25, 1.5)
#: Altitudes tried in turn when none is given, m.
ALTITUDES_M = (100.0, 1000.0)
#: The altitude of the calibration flights unless another is given or needed, m.
DEFAULT_ALTITUDE_M = ALTITUDES_M[0]
#: Lowest calibration altitude, m (the manoeuvres and the gusts need room above the ground).
MIN_ALTITUDE_M = 50.0
_SPEED_STEP_MPS = 0.5
_BANK_RAD = math.radians(max(abs(c.get("bank_deg", 0.0)) for c in MANOEUVRES))
_DV_MPS = max(abs(c.get("airspeed_mps", 0.0)) for c in MANOEUVRES)
_DH_M = max(abs(c.get("altitude_m", 0.0)) for c in MANOEUVRES)
_FORMAT = 1  # of the work folder's flight files


class CalibrationInterrupted(KeyboardInterrupt):
    """Ctrl-C during the calibration flights; the flights already flown are kept in the work folder.

    Parameters
    ----------
    done : int
        Flights finished (this run and earlier ones).
    total : int
        Flights of the whole calibration.
    work_dir : Path or None
        Where they are kept (None: not kept).
    """

    def __init__(self, done, total, work_dir):
        self.done, self.total, self.work_dir = done, total, work_dir
        where = (f"are kept in {work_dir}; run the same command again to fly only the rest" if work_dir
                 else "are not kept (no work folder)")
        super().__init__(f"interrupted: {done} of {total} calibration flights {where}")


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
                           rms_window_s=cfg.rms_window_s, arm_after_s=math.inf)
    out = np.empty_like(r)
    for k in range(r.shape[0]):
        logic.step(k * dt, r[k])
        out[k] = logic.sigma  # floor 0, kappa 1: the RMS itself
    return out


def choose_design(aircraft="aerosonde", surface_bandwidths=defaults.CALIBRATION_SURFACE_BANDWIDTHS_RAD_S,
                  free_poles=defaults.CALIBRATION_FREE_POLES_RAD_S,
                  noise_limit_deg=0.3, backend="builtin",
                  throttle_bandwidth=defaults.CALIBRATION_THROTTLE_BANDWIDTH_RAD_S, airspeed_mps=25.0,
                  altitude_m=100.0) -> dict:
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
        The back-end whose linear model is used.
    throttle_bandwidth : float
        Bandwidth of the throttle channel and its residual low-pass, rad/s.
    airspeed_mps : float
        Trim airspeed of the linear model, m/s (``calibrate``: the turbulence flights').
    altitude_m : float
        Trim altitude of the linear model, m.
    """

    lm = trim_and_linearize(backend, airspeed_mps, altitude_m, aircraft=aircraft)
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


# ------------------------------------------------------------------------------------------------ the envelope


def _plants(aircraft, backends) -> dict:
    out = {}
    for be in backends:
        try:
            out[be] = make_backend(be, aircraft)
        except ImportError as exc:
            raise UserInputError(f"--backends: the {be} back-end is not available ({exc}); leave it out") from None
    return out


def _trim_reason(plant, v, h, bank_rad) -> str | None:
    """None if ``plant`` trims at (v, h, bank) within the margins, else why not."""
    try:
        tp = trim(plant, v, h, bank_rad)
    except TrimError as exc:  # its reasons, without its advice (a speed to choose: the search's job)
        why = [w for w in str(exc).split(": ", 1)[-1].split("; ") if not w.startswith("choose")]
        return "; ".join(why)
    for a, u in zip(plant.ac.actuators, tp.u):  # the aircraft's own actuators, engines and surfaces by kind
        if a.kind == "engine" and u > a.min + THROTTLE_MARGIN * (a.max - a.min):
            return f"{a.name} {100 * u:.0f} %, above {100 * THROTTLE_MARGIN:.0f} % of its range"
        if a.kind == "surface" and not SURFACE_MARGIN * a.min <= u <= SURFACE_MARGIN * a.max:
            return f"{a.name} at {math.degrees(u):.1f} deg, beyond {100 * SURFACE_MARGIN:.0f} % of its travel"
    return None


def _grid(v) -> float:
    return float(round(v / _SPEED_STEP_MPS) * _SPEED_STEP_MPS)


def _search_speeds(plants, h):
    """(speeds, (v_min, v_top), None) at altitude ``h``, or (None, None, why not)."""
    memo = {}

    def why(v):  # the first reason a back-end does not trim at v (straight, then banked) within the margins
        v = _grid(v)
        if v > MAX_AIRSPEED_MPS:
            return f"{v:g} m/s is above the {MAX_AIRSPEED_MPS:g} m/s the aerodynamic model covers"
        if v not in memo:
            memo[v] = None
            for be, plant in plants.items():
                for bank in (0.0, _BANK_RAD):
                    r = _trim_reason(plant, v, h, bank)
                    if r is not None:
                        memo[v] = f"{be}" + (f" in a {math.degrees(bank):g} deg bank" if bank else "") + f", {r}"
                        break
                if memo[v] is not None:
                    break
        return memo[v]

    def flyable(v):  # v and the manoeuvres' faster speed both usable
        return why(v) is None and why(v + _DV_MPS) is None

    ac = next(iter(plants.values())).ac
    top = MAX_AIRSPEED_MPS - _DV_MPS
    v = max(_grid(stall_speed_mps(ac, h)[0] + _SPEED_STEP_MPS / 2), _SPEED_STEP_MPS)
    first, last_bad = v, None
    while v <= top and why(v) is not None:
        last_bad, v = v, _grid(v + 4 * _SPEED_STEP_MPS)
    if v > top:
        if last_bad is None:
            return None, None, f"no speed between the stall speed and {top:g} m/s"
        return None, None, (f"{first:g}..{last_bad:g} m/s every {4 * _SPEED_STEP_MPS:g} m/s; lowest: {why(first)}; "
                            f"highest: {why(last_bad)}")
    if last_bad is not None:  # the lowest usable speed, by bisection on the grid
        bad, good = last_bad, v
        while good - bad > _SPEED_STEP_MPS * 1.001:
            m = _grid((bad + good) / 2)
            if m in (bad, good):
                break
            bad, good = (bad, m) if why(m) is None else (m, good)
        v = good
    v_min = v
    ideal = [_grid(v_min * k) for k in SPEED_RATIOS]
    if all(flyable(s) for s in ideal):
        return ideal, (v_min, ideal[-1]), None
    if not flyable(v_min):  # narrower than the airspeed step: one speed
        return [v_min], (v_min, v_min), None
    good, bad = v_min, ideal[-1]
    while bad - good > _SPEED_STEP_MPS * 1.001:
        m = _grid((bad + good) / 2)
        if m in (bad, good):
            break
        good, bad = (m, bad) if flyable(m) else (good, m)
    speeds = sorted({_grid(s) for s in np.linspace(v_min, good, len(SPEED_RATIOS))})
    return speeds, (v_min, good), None


def flight_envelope(aircraft="aerosonde", backends=("builtin", "jsbsim"), airspeeds=None, altitude_m=None) -> dict:
    """The calibration's airspeeds and altitude (step 0 of the module docstring).

    Parameters
    ----------
    aircraft : str
        Aircraft name or folder.
    backends : sequence of str
        The back-ends that must trim there.
    airspeeds : sequence of float, optional
        The calm-air airspeeds, m/s; default searched.  Given ones are only checked to trim (no margins).
    altitude_m : float, optional
        The altitude, m; default 100 m (then the others of :data:`ALTITUDES_M`).

    Returns
    -------
    dict
        ``airspeeds_mps`` (the calm-air flights'), ``turbulence_airspeed_mps`` (the middle one),
        ``altitude_m``, ``airspeeds`` (``"searched"`` or ``"given"``) and, when searched,
        ``lowest_usable_airspeed_mps``.

    Raises
    ------
    UserInputError
        A bad altitude or airspeed, or no airspeed where the aircraft trims (the message says what was tried).
    """
    top_h = MAX_ALTITUDE_M - _DH_M
    fix = f"give an altitude within {MIN_ALTITUDE_M:g}..{top_h:g} m (the manoeuvres climb {_DH_M:g} m)"
    if altitude_m is not None:
        altitude_m = number(altitude_m, "--altitude-m", lo=MIN_ALTITUDE_M, hi=top_h, unit="m", fix=fix)
    name = aircraft_dir(aircraft).name
    plants = _plants(aircraft, backends)
    if airspeeds is not None:
        speeds = [number(v, "--airspeeds-mps", lo=0.0, lo_open=True, hi=MAX_AIRSPEED_MPS, unit="m/s")
                  for v in airspeeds]
        if not speeds:
            raise UserInputError("--airspeeds-mps: give at least one airspeed, or leave it out to search them")
        h = DEFAULT_ALTITUDE_M if altitude_m is None else altitude_m
        for v in sorted(set(speeds)):
            for be, plant in plants.items():
                try:
                    trim(plant, v, h)
                except TrimError as exc:
                    raise UserInputError(
                        f"--airspeeds-mps: aircraft {name!r} does not trim at {v:g} m/s and {h:g} m on {be} "
                        f"({str(exc).split(': ', 1)[-1]}); give airspeeds where it trims, or leave "
                        "--airspeeds-mps out to let calibrate search them") from None
        return {"airspeeds_mps": speeds, "turbulence_airspeed_mps": sorted(speeds)[(len(speeds) - 1) // 2],
                "altitude_m": h, "airspeeds": "given"}
    tried = []
    for h in (ALTITUDES_M if altitude_m is None else (altitude_m,)):
        speeds, usable, why = _search_speeds(plants, h)
        if speeds is not None:
            return {"airspeeds_mps": speeds, "turbulence_airspeed_mps": speeds[(len(speeds) - 1) // 2],
                    "altitude_m": h, "airspeeds": "searched", "lowest_usable_airspeed_mps": usable[0]}
        tried.append(f"at {h:g} m: {why}")
    raise UserInputError(
        f"aircraft {name!r}: no airspeed up to {MAX_AIRSPEED_MPS - _DV_MPS:g} m/s where it trims on "
        f"{', '.join(backends)} with throttle below {100 * THROTTLE_MARGIN:.0f} % and surfaces within "
        f"{100 * SURFACE_MARGIN:.0f} % of their travel, straight and in a {math.degrees(_BANK_RAD):g} deg bank; "
        f"tried {' / '.join(tried)}; check the mass, wing area, thrust and surface limits in its aircraft.toml "
        "(`uav-fdi trim` shows one trim), or give --airspeeds-mps to fly chosen speeds without these margins")


# ------------------------------------------------------------------------------------ flights and their store


def default_work_dir(aircraft, out) -> Path:
    """Where ``uav-fdi calibrate`` keeps finished flights: ``.calibration-<aircraft>`` beside ``out``.

    When ``out`` lies in the aircraft folder (the default ``aircraft/<name>/fdi.toml``) the work folder
    goes beside the aircraft folder instead: files in it would change the aircraft's digest, which keys
    the design cache and the flights.

    Parameters
    ----------
    aircraft : str
        Aircraft name or folder.
    out : str or Path
        The ``fdi.toml`` to write.
    """
    folder = aircraft_dir(aircraft)
    parent = Path(out).absolute().parent
    if parent == folder or folder in parent.parents:
        parent = folder.parent
    return parent / f".calibration-{folder.name}"


def _aircraft_files(aircraft) -> str:
    """Digest of the aircraft folder's files, but the calibration's own outputs and hidden files."""
    folder = aircraft_dir(aircraft)
    files = [p for p in folder.rglob("*") if p.is_file() and p.name not in ("fdi.toml", "residual_noise.json")
             and not p.name.endswith(".tmp") and "__pycache__" not in p.parts
             and not any(part.startswith(".") for part in p.relative_to(folder).parts)]
    return files_digest(files)


def _flight_config(cfg: DiagnosisConfig) -> DiagnosisConfig:
    # residuals only: the logic never flags with infinite thresholds
    return dataclasses.replace(cfg, threshold_scale=math.inf, active_isolation=False, sensor_monitor=False)


def _scenario(aircraft, backend, v, h, turbulence, seed, duration_s, manoeuvres):
    cmds = []
    if manoeuvres:
        for c in MANOEUVRES:
            if c["t_s"] >= duration_s:
                continue
            d = dict(c)
            if "airspeed_mps" in d:
                d["airspeed_mps"] = v + d["airspeed_mps"]
            if "altitude_m" in d:
                d["altitude_m"] = h + d["altitude_m"]
            cmds.append(d)
    doc = {"name": "calibrate", "backend": backend, "duration_s": duration_s, "seed": seed,
           "trim": {"airspeed_mps": v, "altitude_m": h},
           "environment": {"turbulence": turbulence, "sensor_noise": True}, "command": cmds}
    if str(aircraft) != "aerosonde":
        doc["aircraft"] = str(aircraft)
    return parse_scenario(doc)


def _flight(backend, v, turbulence, seed, duration_s, manoeuvres, cfg, aircraft="aerosonde", altitude_m=100.0):
    sc = _scenario(aircraft, backend, v, altitude_m, turbulence, seed, duration_s, manoeuvres)
    return fly(sc, write_log=False, diagnosis_config=_flight_config(cfg))


def _persist_samples(cfg, r) -> int:
    return max(1, int(round(cfg.persist_s / (r.t[1] - r.t[0]))))


def _kappa_curve(r, cfg):
    """Per actuator, the kappa any floor would need: ``(held, need)`` points, ``held`` falling, ``need`` rising.

    The flight's kappa for floors ``f`` is ``max(need[held > f])`` (0 if none): exactly the largest
    ratio of the persistence-filtered residual to the running RMS where the former exceeds ``f``.
    """
    n_on = _persist_samples(cfg, r)
    rms = _running_rms(r.residual, r.t[1] - r.t[0], cfg)
    m = r.t >= cfg.arm_after_s
    if m.sum() < n_on:
        return [[[], []] for _ in range(6)]
    held = sliding_window_view(np.abs(r.residual[m]), n_on, axis=0).min(axis=-1)
    ratio = held / np.maximum(rms[m][n_on - 1:], 1e-12)
    out = []
    for j in range(6):
        order = np.argsort(-held[:, j], kind="stable")
        h, q = held[order, j], ratio[order, j]
        cm = np.maximum.accumulate(q)
        keep = np.r_[True, cm[1:] > cm[:-1]]
        out.append([h[keep].tolist(), q[keep].tolist()])
    return out


def _need(curve, floors) -> np.ndarray:
    out = np.zeros(6)
    for j, (h, q) in enumerate(curve):
        h, q = np.asarray(h, float), np.asarray(q, float)
        sel = h > floors[j]
        out[j] = q[sel].max() if sel.any() else 0.0
    return out


class _Flights:
    """Flies the calibration flights, or reads them back from the work folder; counts and shows them."""

    def __init__(self, aircraft, work_dir=None, progress=None, show_progress=False, stream=None):
        self.aircraft = aircraft
        self.folder = None if work_dir is None else Path(work_dir) / "flights"
        self.progress, self.show, self.stream = progress, show_progress, stream
        self.memory = {}
        self.files = _aircraft_files(aircraft)
        self.done = self.total = self.flown = 0
        self.bar = None
        self.designs = {}

    def key(self, cfg, be, v, h, turb, seed, duration_s) -> dict:
        flown = _flight_config(cfg)
        return {"format": _FORMAT, "estimator": cfg.estimator, "backend": be, "aircraft": str(self.aircraft),
                "aircraft_files": self.files, "airspeed_mps": float(v), "altitude_m": float(h), "turbulence": turb,
                "seed": int(seed), "duration_s": float(duration_s), "manoeuvres": MANOEUVRES,
                "config": hashlib.sha256(pickle.dumps(flown, protocol=4)).hexdigest(), "code": code_digest()}

    def _paths(self, key):
        name = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:32]
        return self.folder / f"{name}.json", self.folder / f"{name}.npz"

    def get(self, key, arrays: bool):
        """The kept (stats, arrays) of a flight, or None."""
        text = json.dumps(key, sort_keys=True)
        if self.folder is None:
            return self.memory.get(text)
        pj, pn = self._paths(key)
        try:
            doc = json.loads(pj.read_text())
            if doc.get("key") != json.loads(text):
                return None
            arr = None
            if arrays:
                with np.load(pn, allow_pickle=False) as z:
                    arr = {k: z[k] for k in z.files}
            return doc["stats"], arr
        except (OSError, ValueError, KeyError):
            return None

    def _put(self, key, stats, arr):
        if self.folder is None:
            self.memory[json.dumps(key, sort_keys=True)] = (stats, arr)
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        pj, pn = self._paths(key)
        if arr is not None:
            tmp = pn.with_name(f"{pn.name}.{os.getpid()}.tmp")
            with open(tmp, "wb") as fh:
                np.savez(fh, **arr)
            tmp.replace(pn)
        tmp = pj.with_name(f"{pj.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"key": key, "stats": stats}) + "\n")
        tmp.replace(pj)  # the JSON last: it marks the flight finished

    def start(self, keys):
        """Count the flights of the whole calibration (``keys``) and those already kept; start the bar."""
        self.total = len(keys)
        self.done = sum(1 for k, arrays in keys if self.get(k, arrays) is not None)
        if self.show and self.done < self.total:
            self.bar = progress_bar(self.total, self.done, "calibrate", self.stream)

    def close(self):
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def flight(self, cfg, be, v, h, turb, seed, duration_s, noise: bool):
        """(stats, arrays, reused) of one flight: flown now, or read back."""
        key = self.key(cfg, be, v, h, turb, seed, duration_s)
        got = self.get(key, noise)
        if got is not None:
            return got[0], got[1], True
        if self.bar is not None:
            self.bar.set_postfix_str(f"{cfg.estimator} {be} {v:g} m/s {turb} seed {seed}", refresh=False)
        r = _flight(be, v, turb, seed, duration_s, True, cfg, self.aircraft, h)
        m = r.t >= cfg.arm_after_s
        stats = {"peak": persistence_peak(r.residual[m], _persist_samples(cfg, r)).tolist()}
        if turb != "none":
            stats["kappa_curve"] = _kappa_curve(r, cfg)
        arr = None
        if noise:  # what the hypothesis noise model needs (uav_fdi.diagnosis.noise_model)
            dt = r.diagnosis.dt
            eps = hypothesis_series(r.diagnosis, r.residual, r.x_meas, r.u_expected)
            stats["dt"] = dt
            arr = {"moments": window_moments(eps, dt, cfg.hypothesis.window_s, cfg.arm_after_s),
                   "r": np.asarray(r.residual, float), "y": np.asarray(r.x_meas, float),
                   "u_exp": np.asarray(r.u_expected, float)}
        self._put(key, stats, arr)
        self.done += 1
        self.flown += 1
        if self.bar is not None:
            self.bar.update(1)
        return stats, arr, False

    def design(self, cfg, be, v, h):
        """The flights' diagnosis design at (be, v, h) (the noise model's replay), from the design cache."""
        k = (cfg.estimator, be, float(v), float(h))
        if k not in self.designs:
            sc = _scenario(self.aircraft, be, v, h, "none", 0, 1.0, False)
            plant, _ = build_plant(sc, be)
            x0, u0 = trim_plant(plant, v, h)
            self.designs[k] = build_diagnosis(sc, plant, x0, u0, _flight_config(cfg))
        return self.designs[k]

    def report(self, record, reused):
        rec = {**record, "reused": reused}
        if self.progress:
            self.progress(rec)
        return rec


def _plan(cfg, backends, airspeeds, v_turb, h, turbulence, seeds, noise):
    """Every flight of one estimator, in the order flown: calm air, then turbulence."""
    calm = [(cfg, be, v, h, "none", s) for be in backends for v in airspeeds for s in seeds]
    rough = [(cfg, be, v_turb, h, t, s) for be in backends for t in turbulence for s in seeds]
    return [(p, noise) for p in calm + rough]


def _user(x) -> dict:
    return dict(zip(ACTUATOR_NAMES, (np.asarray(x) * _TO_USER).round(3).tolist()))


def _calm_peaks(run, cfg, backends, airspeeds, h, seeds, duration_s, flights, noise=False, kept=None) -> dict:
    peaks = {}
    for be in backends:
        peaks[be] = np.zeros(6)
        for v in airspeeds:
            for s in seeds:
                stats, arr, reused = run.flight(cfg, be, v, h, "none", s, duration_s, noise)
                peak = np.asarray(stats["peak"], float)
                peaks[be] = np.maximum(peaks[be], peak)
                if kept is not None:
                    kept.append({"backend": be, "airspeed_mps": v, "turbulence": "none", "stats": stats, **arr})
                flights.append(run.report({"estimator": cfg.estimator, "backend": be, "airspeed_mps": v,
                                           "altitude_m": h, "turbulence": "none", "seed": s,
                                           "peak": _user(peak)}, reused))
    return peaks


def _kappa_needed(run, cfg, floors, backends, v, h, turbulence, seeds, duration_s, flights, noise=False,
                  kept=None) -> np.ndarray:
    kappa_needed = np.zeros(6)
    for be in backends:
        for turb in turbulence:
            for s in seeds:
                stats, arr, reused = run.flight(cfg, be, v, h, turb, s, duration_s, noise)
                need = _need(stats["kappa_curve"], floors)
                kappa_needed = np.maximum(kappa_needed, need)
                if kept is not None:
                    kept.append({"backend": be, "airspeed_mps": v, "turbulence": turb, "stats": stats, **arr})
                flights.append(run.report({"estimator": cfg.estimator, "backend": be, "airspeed_mps": v,
                                           "altitude_m": h, "turbulence": turb, "seed": s,
                                           "kappa_needed": dict(zip(ACTUATOR_NAMES, need.round(3).tolist())),
                                           "peak": _user(stats["peak"])}, reused))
    return kappa_needed


def calm_air_peaks(cfg, backends, airspeeds, seeds, duration_s, flights, progress=None, aircraft="aerosonde",
                   altitude_m=100.0) -> dict:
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
    aircraft : str
        Aircraft name or folder.
    altitude_m : float
        Trim altitude, m.
    """
    run = _Flights(aircraft, progress=progress)
    return _calm_peaks(run, cfg, backends, airspeeds, altitude_m, seeds, duration_s, flights)


def turbulence_kappa_needed(cfg, floors, backends, turbulence, seeds, duration_s, flights, progress=None,
                            aircraft="aerosonde", airspeed_mps=25.0, altitude_m=100.0):
    """Step 3's flights: the smallest factor on the running RMS that keeps every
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
    aircraft : str
        Aircraft name or folder.
    airspeed_mps : float
        Trim airspeed, m/s.
    altitude_m : float
        Trim altitude, m.
    """
    run = _Flights(aircraft, progress=progress)
    return _kappa_needed(run, cfg, np.asarray(floors, float), backends, airspeed_mps, altitude_m, turbulence, seeds,
                         duration_s, flights)


def _pair_max(v):
    """Right and left aileron (1, 2) and elevator (3, 4) set to the larger value of their pair."""
    v = np.array(v, dtype=float)
    for i, j in ((1, 2), (3, 4)):
        v[i] = v[j] = max(v[i], v[j])
    return v


def _smo_base(base: DiagnosisConfig, estimator: str) -> DiagnosisConfig:
    """The settings an SMO / SOSM calibration flies: ``base``'s logic, the estimator's own throttle residual."""
    # the throttle entries are the SMO's own throttle residual (throttle_channel "uidfo": the observer's);
    # with the accelerometer channel smo_config keeps fdi.toml's throttle values instead
    cfg = dataclasses.replace(base, estimator=estimator, throttle_channel="uidfo")
    if getattr(cfg, f"{estimator}_sigma") is None:  # a first calibration: the residuals do not use them
        cfg = dataclasses.replace(cfg, **{f"{estimator}_sigma": cfg.sigma, f"{estimator}_kappa": cfg.kappa})
    return cfg


def _smo_thresholds(run, base, backends, airspeeds, v_turb, h, turbulence, seeds, duration_s, margin, kappa_margin,
                    symmetric_pairs):
    """(floors SI, kappa, the result dict of :func:`calibrate_smo`) of one SMO / SOSM calibration."""
    flights = []
    by_backend = _calm_peaks(run, base, backends, airspeeds, h, seeds, duration_s, flights)
    peaks = np.max(list(by_backend.values()), axis=0)
    if symmetric_pairs:
        peaks = _pair_max(peaks)
    floors = margin * peaks
    kappa_needed = _kappa_needed(run, base, floors, backends, v_turb, h, turbulence, seeds, duration_s, flights)
    if symmetric_pairs:
        kappa_needed = _pair_max(kappa_needed)
    kappa = np.maximum(kappa_margin * kappa_needed, KAPPA_MIN)
    out = {"threshold": _user(floors), "peak": _user(peaks),
           "peak_by_backend": {be: _user(v) for be, v in by_backend.items()},
           "kappa": dict(zip(ACTUATOR_NAMES, kappa.round(3).tolist())),
           "kappa_needed": dict(zip(ACTUATOR_NAMES, kappa_needed.round(3).tolist())),
           "estimator": base.estimator,
           "margin": margin, "kappa_margin": kappa_margin, "symmetric_pairs": bool(symmetric_pairs),
           "backends": list(backends),
           "airspeeds_mps": list(airspeeds), "turbulence_airspeed_mps": v_turb, "altitude_m": h,
           "turbulence": ["none", *turbulence], "seeds": list(seeds),
           "duration_s": duration_s, "persist_s": base.persist_s, "arm_after_s": base.arm_after_s,
           "flights": flights}
    return floors, kappa, out


def calibrate(aircraft="aerosonde", backends=("builtin", "jsbsim"), airspeeds=None,
              turbulence=("light", "moderate"), seeds=(11, 12, 13), duration_s=defaults.CALIBRATION_DURATION_S,
              margin=defaults.CALIBRATION_MARGIN, design=None, progress=None,
              kappa_margin=defaults.CALIBRATION_KAPPA_MARGIN, throttle_channel="accelerometer", altitude_m=None,
              estimators=ESTIMATORS, work_dir=None, show_progress=False, stream=None) -> DiagnosisConfig:
    """Run the calibration flights and return the calibrated :class:`DiagnosisConfig`.

    Parameters
    ----------
    aircraft : str
        Aircraft name or folder.
    backends : sequence of str
        The back-ends to fly.
    airspeeds : sequence of float, optional
        The calm-air flights' airspeeds, m/s (step 2); default searched (:func:`flight_envelope`).  The
        turbulence flights (step 3) fly the middle one.
    turbulence : sequence of str
        The turbulence levels of the kappa flights (step 3).
    seeds : sequence of int
        The seeds flown at each condition.
    duration_s : float
        Length of each flight, s.
    margin : float
        Factor on the calm-air peaks giving the floors.
    design : dict, optional
        The design choice (:func:`choose_design`); default computed at the turbulence flights' trim.
    progress : callable, optional
        Called with each flight's record (``"reused": True`` for one read back from ``work_dir``), after
        the flight is kept.
    kappa_margin : float
        Factor on the kappa the turbulent flights needed.
    throttle_channel : str
        ``"accelerometer"`` or ``"uidfo"``: where the throttle residual comes from.
    altitude_m : float, optional
        The altitude of every flight, m; default 100 m (:func:`flight_envelope`).
    estimators : sequence of str
        Which estimators to calibrate, among :data:`ESTIMATORS`; ``"uidfo"`` is required (``[logic]`` and
        the noise model), ``"smo"`` and ``"sosm"`` add the ``[smo]`` and ``[sosm]`` thresholds.
    work_dir : str or Path, optional
        Where each finished flight is kept (module docstring, "Resume"); default: nowhere.
    show_progress : bool
        A progress bar (flights done, time left) on ``stream``.
    stream : file, optional
        Where the bar goes (default stderr).

    Raises
    ------
    UserInputError
        Bad settings, or no envelope where the aircraft trims; before any flight.
    CalibrationInterrupted
        Ctrl-C: the flights already finished stay in ``work_dir``.
    """
    t0 = time.perf_counter()
    estimators = tuple(dict.fromkeys(estimators))
    bad = [e for e in estimators if e not in ESTIMATORS]
    if bad or "uidfo" not in estimators:
        raise UserInputError(f"--estimators: {', '.join(map(str, bad)) + ' unknown' if bad else 'uidfo missing'}; "
                             f"give a comma-separated list of {', '.join(ESTIMATORS)} that includes uidfo (its "
                             "[logic] thresholds and noise model are in every fdi.toml)")
    env = flight_envelope(aircraft, backends, airspeeds, altitude_m)
    speeds, v_turb, h = env["airspeeds_mps"], env["turbulence_airspeed_mps"], env["altitude_m"]
    design = design or choose_design(aircraft, airspeed_mps=v_turb, altitude_m=h)
    arm = defaults.CALIBRATION_ARM_AFTER_S
    base = dataclasses.replace(DiagnosisConfig(), bandwidths_rad_s=tuple(design["bandwidths_rad_s"]),
                               residual_lowpass_rad_s=tuple(design["residual_lowpass_rad_s"]),
                               free_pole_rad_s=float(design["free_pole_rad_s"]), throttle_channel=throttle_channel,
                               arm_after_s=arm)
    smo_bases = {e: _smo_base(base, e) for e in estimators if e != "uidfo"}
    run = _Flights(aircraft, work_dir, progress, show_progress, stream)
    plan = _plan(base, backends, speeds, v_turb, h, turbulence, seeds, True)
    for cfg in smo_bases.values():
        plan += _plan(cfg, backends, speeds, v_turb, h, turbulence, seeds, False)
    try:
        run.start([(run.key(*p, duration_s), noise) for p, noise in plan])
        flights, kept = [], []
        floors = margin * np.max(list(_calm_peaks(run, base, backends, speeds, h, seeds, duration_s, flights, True,
                                                  kept).values()), axis=0)
        kappa_needed = _kappa_needed(run, base, floors, backends, v_turb, h, turbulence, seeds, duration_s, flights,
                                     True, kept)
        extra, smo_notes = {}, {}
        for est, cfg in smo_bases.items():
            fl, kp, out = _smo_thresholds(run, cfg, backends, speeds, v_turb, h, turbulence, seeds, duration_s,
                                          margin, kappa_margin, True)
            extra[f"{est}_sigma"], extra[f"{est}_kappa"] = tuple(fl.tolist()), tuple(kp.tolist())
            flights += out.pop("flights")
            smo_notes[est] = {k: out[k] for k in ("threshold", "kappa", "kappa_needed", "peak_by_backend")}
    except KeyboardInterrupt:
        raise CalibrationInterrupted(run.done, run.total, work_dir) from None
    finally:
        run.close()
    # the hypothesis logic's noise model from the same fault-free flights (uav_fdi.diagnosis.noise_model),
    # replayed on the flights' design (rebuilt from the design cache: the flights may be from an earlier run)
    for f in kept:
        f["diagnosis"] = run.design(base, f["backend"], f["airspeed_mps"], h)
    noise, noise_notes = fit_noise_models(kept, base.hypothesis, kept[0]["stats"]["dt"], arm,
                                          rms_window_s=base.rms_window_s)
    kappa = np.maximum(kappa_margin * kappa_needed, KAPPA_MIN)
    envelope = {k: env[k] for k in ("altitude_m", "turbulence_airspeed_mps", "airspeeds", "lowest_usable_airspeed_mps")
                if k in env}
    notes = {"aircraft_digest": load_aircraft(aircraft).digest,  # what the thresholds were measured on
             "margin": margin, "kappa_margin": kappa_margin, "duration_s": duration_s, "backends": list(backends),
             "airspeeds_mps": list(speeds), "turbulence": ["none", *turbulence], "seeds": list(seeds),
             "kappa_needed": dict(zip(ACTUATOR_NAMES, kappa_needed.round(3).tolist())),
             "wall_time_s": round(time.perf_counter() - t0, 1), "envelope": envelope, "estimators": list(estimators),
             "flights_flown": run.flown, "flights_reused": run.total - run.flown, "flights": flights,
             "design_choice": design["chosen"], "noise_model": noise_notes, **smo_notes}
    # the hypothesis tests are the default wherever their noise model was calibrated
    return dataclasses.replace(base, sigma=tuple(floors.tolist()), kappa=tuple(kappa.tolist()), arm_after_s=arm,
                               source="calibration", notes=notes, noise_model=noise,
                               method="hypothesis" if noise else base.method, **extra)


def _shown(v):
    """Whole floats as integers, in nested dicts and lists too (as fdi.toml shows numbers)."""
    if isinstance(v, dict):
        return {k: _shown(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_shown(x) for x in v]
    if isinstance(v, float) and v.is_integer() and abs(v) < 1e15:
        return int(v)
    return v


#: What of the notes :func:`write_fdi_file` adds to fdi.toml's ``[calibration]`` besides what
#: :func:`~uav_fdi.diagnosis.config.write_fdi_toml` keeps.
_EXTRA_NOTES = ("envelope", "estimators")


def write_fdi_file(cfg: DiagnosisConfig, path: Path, work_dir=None) -> Path:
    """Write the calibration: ``fdi.toml`` (:func:`~uav_fdi.diagnosis.config.write_fdi_toml`, comments of an
    existing file kept, plus the envelope in ``[calibration.envelope]``) and, with a noise model,
    ``residual_noise.json`` beside it; each file atomically.  Then ``work_dir`` (the flights kept for a
    resume) is removed.

    Parameters
    ----------
    cfg : DiagnosisConfig
        The calibrated settings.
    path : Path
        The ``fdi.toml`` to write.
    work_dir : str or Path, optional
        The calibration's work folder, removed once both files are written.
    """
    import tomlkit

    path = Path(path)
    stage = path.with_name(f".fdi-{os.getpid()}.tmp")  # a whole new fdi.toml, moved into place at the end
    try:
        if path.is_file():
            shutil.copyfile(path, stage)
        write_fdi_toml(cfg, stage)
        extra = {k: cfg.notes[k] for k in _EXTRA_NOTES if k in cfg.notes}
        if extra:
            doc = tomlkit.parse(stage.read_text())
            if "calibration" not in doc:
                doc["calibration"] = tomlkit.table()
            for k, v in extra.items():
                doc["calibration"][k] = _shown(v)
            stage.write_text(tomlkit.dumps(doc))
        if cfg.noise_model:
            write_noise_model(cfg.noise_model, path.with_name("residual_noise.json"), cfg.notes.get("noise_model"))
        stage.replace(path)
    finally:
        stage.unlink(missing_ok=True)
    if work_dir is not None:
        shutil.rmtree(work_dir, ignore_errors=True)
    return path


def calibrate_smo(aircraft="aerosonde", backends=("builtin", "jsbsim"), airspeeds=(20.0, 25.0, 30.0),
                  turbulence=("light", "moderate"), seeds=(11, 12, 13), duration_s=defaults.CALIBRATION_DURATION_S,
                  margin=defaults.CALIBRATION_MARGIN, kappa_margin=defaults.CALIBRATION_KAPPA_MARGIN, symmetric_pairs=True,
                  progress=None, estimator="smo", altitude_m=100.0,
                  turbulence_airspeed_mps=None, config=None) -> dict:
    """Threshold floors and kappa of the SMO (or SOSM) residuals, by steps 2 and 3 of ``uav-fdi calibrate``.

    ``estimator`` is ``"smo"`` (``fdi.toml`` ``[smo]``) or ``"sosm"`` (the
    super-twisting bank, ``[sosm]``); the method is the same for both.
    ``uav-fdi calibrate`` runs it for both (with its envelope and its new
    logic settings) unless ``--estimators`` leaves them out.

    The flights, manoeuvres and formulas are those of
    :func:`calibrate` (its helpers are reused), with
    ``estimator = "smo"`` and the logic settings (persistence, RMS window,
    arming) of ``config`` (default the aircraft's ``fdi.toml``) and the SMO's own throttle residual
    (``throttle_channel = "uidfo"``, the observer's estimate):

    * floors = ``margin`` x the largest persistence-filtered residual after
      arming over calm-air flights with the calibration manoeuvres at every
      airspeed, seed and back-end;
    * kappa = ``kappa_margin`` x the smallest factor on the running RMS that
      keeps every persistence-filtered residual above its floor below
      ``kappa s(t)``, over light and moderate turbulence at the middle airspeed, at least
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
    altitude_m : float
        Altitude of every flight, m.
    turbulence_airspeed_mps : float, optional
        Airspeed of the turbulence flights, m/s; default the middle of ``airspeeds``.
    config : DiagnosisConfig, optional
        The logic settings to start from; default the aircraft's ``fdi.toml``.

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
    if estimator not in ("smo", "sosm"):
        raise ValueError(f"estimator: 'smo' or 'sosm', got {estimator!r}")
    base = _smo_base(load_fdi_defaults(aircraft) if config is None else config, estimator)
    v_turb = sorted(airspeeds)[(len(airspeeds) - 1) // 2] if turbulence_airspeed_mps is None \
        else turbulence_airspeed_mps
    run = _Flights(aircraft, progress=progress)
    _, _, out = _smo_thresholds(run, base, backends, airspeeds, v_turb, altitude_m, turbulence, seeds, duration_s,
                                margin, kappa_margin, symmetric_pairs)
    out["wall_time_s"] = round(time.perf_counter() - t0, 1)
    return out
