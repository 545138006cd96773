"""Diagnosis settings: the aircraft's committed defaults and a scenario's ``[diagnosis]`` table.

Defaults live beside the aircraft in ``aircraft/<name>/fdi.toml`` (written by
``uav-fdi calibrate``): observer bandwidths and free pole, residual low-pass,
thresholds, persistence, and the reference fault size of the derived table.
A scenario may override a few switches::

    [diagnosis]
    enabled = true          # run the observers and the logic (default true)
    correction = true       # feed the isolated actuator's estimate to the other observer
    table = "derived"       # derived | paper (Table I)
    estimator = "uidfo"     # uidfo | smo (sliding mode observers, uav_fdi.diagnosis.smo_residuals)
    throttle_channel = "accelerometer"  # accelerometer (parity on the body-x force) | uidfo (the paper's)
    threshold_scale = 1.0   # multiply every threshold
    method = "hypothesis"   # hypothesis (whitened single-fault tests) | thresholds (per-channel, the paper's)

Example
-------
>>> cfg = load_fdi_defaults("aerosonde")
>>> len(cfg.sigma)
6
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from uav_fdi.aircraft.params import ACTUATOR_NAMES, aircraft_dir
from uav_fdi.errors import UserInputError
from uav_fdi.validation import number, read_text

__all__ = ["DiagnosisConfig", "HypothesisSettings", "load_fdi_defaults", "parse_diagnosis_table", "TABLES",
           "THROTTLE_CHANNELS", "METHODS", "fdi_file", "noise_model_file", "NoiseModel", "load_noise_model"]

TABLES = ("derived", "paper")
#: Largest threshold_scale of a scenario's [diagnosis] table (beyond it detection could never fire).
MAX_THRESHOLD_SCALE = 1e3
_SWITCHES = {"enabled", "correction", "table", "threshold_scale", "estimator", "throttle_channel", "method"}
ESTIMATORS = ("uidfo", "smo")
#: Detection and isolation logic: uav_fdi.diagnosis.hypothesis or uav_fdi.diagnosis.logic.
METHODS = ("hypothesis", "thresholds")
#: Where the throttle residual comes from (uav_fdi.diagnosis.throttle_parity for "accelerometer").
THROTTLE_CHANNELS = ("accelerometer", "uidfo")


@dataclass(frozen=True)
class HypothesisSettings:
    """Settings of the hypothesis-testing logic (:mod:`uav_fdi.diagnosis.hypothesis`), fdi.toml ``[hypothesis]``."""

    window_s: float = 0.25
    consistent_chi2: float = 60.0
    margin: float = 25.0
    isolate_hold_s: float = 0.2
    beta: float = 0.1


@dataclass(frozen=True)
class NoiseModel:
    """Calm-air floor matrices of the hypothesis residuals' window means, per trim airspeed, for one back-end.

    ``floors[a]`` (7, 6, 6): hypothesis (healthy, then each actuator) by residual
    channel, SI (throttle fraction, rad), at ``airspeeds_mps[a]``; linear
    interpolation between airspeeds, the nearest one outside.  ``detect_chi2``:
    the detection threshold calibrated with these floors.
    """

    airspeeds_mps: tuple
    floors: np.ndarray = field(repr=False)
    detect_chi2: float = math.inf
    source: str = ""

    def at(self, airspeed_mps: float) -> np.ndarray:
        v = np.asarray(self.airspeeds_mps, float)
        if len(v) == 1:
            return self.floors[0].copy()
        x = float(np.clip(airspeed_mps, v[0], v[-1]))
        k = int(np.clip(np.searchsorted(v, x) - 1, 0, len(v) - 2))
        w = (x - v[k]) / (v[k + 1] - v[k])
        return (1.0 - w) * self.floors[k] + w * self.floors[k + 1]


@dataclass(frozen=True)
class DiagnosisConfig:
    """Everything the diagnosis needs (SI inside: thresholds in rad / throttle fraction)."""

    bandwidths_rad_s: tuple = (1.0, 10.0, 10.0, 10.0, 10.0, 10.0)
    free_pole_rad_s: float = -5.0
    gust_decoupling: bool = True
    gust_bandwidth_rad_s: float = 20.0
    residual_lowpass_rad_s: tuple = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    sigma: tuple = (0.1,) + (math.radians(1.0),) * 5
    persist_s: float = 0.05
    isolate_hold_s: float = 0.25
    kappa: tuple = (0.0,) * 6
    rms_window_s: float = 5.0
    arm_after_s: float = 0.0
    delta_ref: tuple = (0.2,) + (math.radians(5.0),) * 5
    enabled: bool = True
    correction: bool = True
    table: str = "derived"
    threshold_scale: float = 1.0
    estimator: str = "uidfo"
    throttle_channel: str = "uidfo"
    method: str = "thresholds"
    hypothesis: HypothesisSettings = field(default_factory=HypothesisSettings)
    noise_model: dict | None = field(default=None, repr=False)  # back-end name -> NoiseModel
    source: str = "built-in defaults"
    notes: dict = field(default_factory=dict)

    @property
    def thresholds(self) -> np.ndarray:
        return np.asarray(self.sigma, float) * self.threshold_scale


def fdi_file(aircraft: str = "aerosonde") -> Path:
    return aircraft_dir(aircraft) / "fdi.toml"


def noise_model_file(aircraft: str = "aerosonde") -> Path:
    """``aircraft/<name>/residual_noise.json``, beside fdi.toml (written by ``uav-fdi calibrate``)."""
    return aircraft_dir(aircraft) / "residual_noise.json"


def load_noise_model(path: Path) -> dict:
    """Read a residual noise model file: ``{back-end: NoiseModel}``; clear errors for a malformed one."""
    import json

    try:
        doc = json.loads(Path(path).read_text())
        backends = doc["backends"]
        if not isinstance(backends, dict) or not backends:
            raise TypeError("'backends' must be a non-empty table")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserInputError(f"{path}: cannot read the residual noise model ({exc}); rerun `uav-fdi calibrate`") \
            from None
    out = {}
    for be, m in backends.items():
        where = f"{path}: backends.{be}"
        try:
            v = tuple(float(a) for a in m["airspeeds_mps"])
            F = np.asarray(m["floors"], float)
            h = float(m["detect_chi2"])
        except (KeyError, TypeError, ValueError) as exc:
            raise UserInputError(f"{where}: malformed ({exc}); rerun `uav-fdi calibrate`") from None
        if F.shape != (len(v), 7, 6, 6) or not np.all(np.isfinite(F)) or list(v) != sorted(set(v)):
            raise UserInputError(f"{where}.floors: expected ({len(v)}, 7, 6, 6) finite matrices for increasing "
                                 f"airspeeds, got shape {F.shape}; rerun `uav-fdi calibrate`")
        if np.any(np.linalg.eigvalsh(0.5 * (F + np.swapaxes(F, -1, -2))) <= 0):
            raise UserInputError(f"{where}.floors: every floor matrix must be symmetric positive definite; "
                                 "rerun `uav-fdi calibrate`")
        if not (math.isfinite(h) and h > 0):
            raise UserInputError(f"{where}.detect_chi2: expected a positive finite number, got {h!r}")
        out[be] = NoiseModel(airspeeds_mps=v, floors=F, detect_chi2=h, source=str(path))
    return out


def _positive(table: dict, key: str, where: str, default: float) -> float:
    v = table.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise UserInputError(f"{where}.{key}: expected a positive finite number, got {v!r}")
    return float(v)


def _hypothesis_settings(doc: dict, path) -> HypothesisSettings:
    hyp = doc.get("hypothesis", {})
    where = f"{path}: hypothesis"
    allowed = {f.name for f in dataclasses.fields(HypothesisSettings)}
    extra = sorted(set(hyp) - allowed)
    if extra:
        raise UserInputError(f"{where}: unknown key(s) {', '.join(extra)}; allowed: {', '.join(sorted(allowed))}")
    d = HypothesisSettings()
    kw = {k: _positive(hyp, k, where, getattr(d, k)) for k in ("window_s", "consistent_chi2", "margin",
                                                                "isolate_hold_s")}
    beta = hyp.get("beta", d.beta)
    if isinstance(beta, bool) or not isinstance(beta, (int, float)) or not math.isfinite(beta) or beta < 0:
        raise UserInputError(f"{where}.beta: expected a number >= 0, got {beta!r}")
    return HypothesisSettings(beta=float(beta), **kw)


def _vec6(table: dict, key: str, where: str, deg: bool) -> tuple:
    """Six values given per actuator: throttle in percent, surfaces in degrees."""
    sub = table.get(key)
    if not isinstance(sub, dict) or set(sub) != set(ACTUATOR_NAMES):
        raise UserInputError(f"{where}.{key}: give one value for each of {', '.join(ACTUATOR_NAMES)}")
    out = []
    for a in ACTUATOR_NAMES:
        v = sub[a]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise UserInputError(f"{where}.{key}.{a}: expected a number, got {v!r}")
        number(v, f"{where}.{key}.{a}", lo=-1e6, hi=1e6)
        out.append(float(v) / 100.0 if (deg and a == "throttle") else (math.radians(v) if deg else float(v)))
    return tuple(out)


def _num(table: dict, key: str, where: str, lo: float, hi: float) -> float:
    """A finite number within [lo, hi] (KeyError when missing, reported by the caller)."""
    return number(table[key], f"{where}.{key}", lo=lo, hi=hi, fix="rerun `uav-fdi calibrate` or fix the value")


def _bool(table: dict, key: str, where: str) -> bool:
    if not isinstance(table[key], bool):
        raise UserInputError(f"{where}.{key}: expected true or false, got {table[key]!r}")
    return table[key]


def _choice(v, allowed, where: str) -> str:
    if v not in allowed:
        raise UserInputError(f"{where}: {v!r} is not one of {', '.join(allowed)}")
    return v


def load_fdi_defaults(aircraft: str = "aerosonde") -> DiagnosisConfig:
    """Read ``aircraft/<name>/fdi.toml``; built-in defaults if the file does not exist."""
    path = fdi_file(aircraft)
    if not path.is_file():
        return DiagnosisConfig()
    try:
        doc = tomllib.loads(read_text(path, "fdi.toml", what="fdi.toml"))
    except tomllib.TOMLDecodeError as exc:
        raise UserInputError(f"{path}: malformed TOML ({exc}); rerun `uav-fdi calibrate` or fix the line") from None
    try:
        obs, logic, table = doc["observers"], doc["logic"], doc["table"]
        cfg = DiagnosisConfig(
            bandwidths_rad_s=_vec6(obs, "bandwidth_rad_s", "observers", deg=False),
            free_pole_rad_s=_num(obs, "free_pole_rad_s", f"{path}: observers", -1e6, 0.0),
            gust_decoupling=_bool(obs, "gust_decoupling", f"{path}: observers"),
            gust_bandwidth_rad_s=_num(obs, "gust_bandwidth_rad_s", f"{path}: observers", 0.0, 1e6),
            residual_lowpass_rad_s=_vec6(obs, "residual_lowpass_rad_s", "observers", deg=False),
            sigma=_vec6(logic, "threshold", "logic", deg=True),
            persist_s=_num(logic, "persist_s", f"{path}: logic", 0.0, 3600.0),
            isolate_hold_s=_num(logic, "isolate_hold_s", f"{path}: logic", 0.0, 3600.0),
            kappa=((_num(logic, "kappa", f"{path}: logic", 0.0, 1e6),) * 6
                   if isinstance(logic.get("kappa"), (int, float)) else _vec6(logic, "kappa", "logic", deg=False)),
            rms_window_s=_num(logic, "rms_window_s", f"{path}: logic", 0.0, 3600.0),
            arm_after_s=_num(logic, "arm_after_s", f"{path}: logic", 0.0, 3600.0),
            delta_ref=_vec6(table, "reference_fault", "table", deg=True),
            throttle_channel=_choice(obs.get("throttle_channel", "uidfo"), THROTTLE_CHANNELS,
                                     f"{path}: observers.throttle_channel"),
            method=_choice(logic.get("method", "thresholds"), METHODS, f"{path}: logic.method"),
            hypothesis=_hypothesis_settings(doc, path),
            source=str(path),
            notes=dict(doc.get("calibration", {})),
        )
    except KeyError as exc:
        raise UserInputError(f"{path}: missing {exc}; rerun `uav-fdi calibrate` to rewrite it") from None
    except UserInputError as exc:  # name the file in every message
        if str(path) in str(exc):
            raise
        raise UserInputError(f"{path}: {exc}") from None
    noise = noise_model_file(aircraft)
    if noise.is_file():
        cfg = replace(cfg, noise_model=load_noise_model(noise))
    elif cfg.method == "hypothesis":
        raise UserInputError(f"{path}: logic.method = \"hypothesis\" needs the residual noise model {noise}; "
                             "rerun `uav-fdi calibrate`, or set method = \"thresholds\"")
    return cfg


def parse_diagnosis_table(value, where: str = "[diagnosis]") -> dict:
    """Validate a scenario's ``[diagnosis]`` table (switches only)."""
    extra = sorted(set(value) - _SWITCHES)
    if extra:
        raise UserInputError(f"{where}: unknown key(s) {', '.join(extra)}; allowed: {', '.join(sorted(_SWITCHES))}")
    out = {}
    for key in ("enabled", "correction"):
        if key in value:
            if not isinstance(value[key], bool):
                raise UserInputError(f"{where}.{key}: expected true or false, got {value[key]!r}")
            out[key] = value[key]
    for key, allowed in (("table", TABLES), ("estimator", ESTIMATORS), ("throttle_channel", THROTTLE_CHANNELS),
                         ("method", METHODS)):
        if key in value:
            out[key] = _choice(value[key], allowed, f"{where}.{key}")
    if "threshold_scale" in value:
        v = value["threshold_scale"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise UserInputError(f"{where}.threshold_scale: expected a positive number, got {v!r}")
        out["threshold_scale"] = number(v, f"{where}.threshold_scale", lo=0.0, lo_open=True, hi=MAX_THRESHOLD_SCALE,
                                        fix="an infinite or huge scale means detection can never fire")
    return out


def with_overrides(cfg: DiagnosisConfig, overrides: dict) -> DiagnosisConfig:
    return replace(cfg, **overrides)
