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

Example
-------
>>> cfg = load_fdi_defaults("aerosonde")
>>> len(cfg.sigma)
6
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from uav_fdi.aircraft.params import ACTUATOR_NAMES, aircraft_dir
from uav_fdi.errors import UserInputError
from uav_fdi.validation import number, read_text

__all__ = ["DiagnosisConfig", "load_fdi_defaults", "parse_diagnosis_table", "TABLES", "THROTTLE_CHANNELS", "fdi_file"]

TABLES = ("derived", "paper")
#: Largest threshold_scale of a scenario's [diagnosis] table (beyond it detection could never fire).
MAX_THRESHOLD_SCALE = 1e3
_SWITCHES = {"enabled", "correction", "table", "threshold_scale", "estimator", "throttle_channel"}
ESTIMATORS = ("uidfo", "smo")
#: Where the throttle residual comes from (uav_fdi.diagnosis.throttle_parity for "accelerometer").
THROTTLE_CHANNELS = ("accelerometer", "uidfo")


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
    source: str = "built-in defaults"
    notes: dict = field(default_factory=dict)

    @property
    def thresholds(self) -> np.ndarray:
        return np.asarray(self.sigma, float) * self.threshold_scale


def fdi_file(aircraft: str = "aerosonde") -> Path:
    return aircraft_dir(aircraft) / "fdi.toml"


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
            source=str(path),
            notes=dict(doc.get("calibration", {})),
        )
    except KeyError as exc:
        raise UserInputError(f"{path}: missing {exc}; rerun `uav-fdi calibrate` to rewrite it") from None
    except UserInputError as exc:  # name the file in every message
        if str(path) in str(exc):
            raise
        raise UserInputError(f"{path}: {exc}") from None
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
    for key, allowed in (("table", TABLES), ("estimator", ESTIMATORS), ("throttle_channel", THROTTLE_CHANNELS)):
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
