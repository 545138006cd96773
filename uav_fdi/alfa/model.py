"""The identified Carbon-Z T-28 models as one file (``aircraft/carbonz-t28/model.json``).

:func:`build` identifies everything from a set of flights (their full logs):
the autopilot (fault-free samples), the response model (fault-free samples and
the logged outputs up to 10 s after an onset), the thresholds (fault-free
flights only) and the equation-error plant model with its UIDFO check.
:func:`detector_from_file` loads what the evaluation needs.

Example
-------
>>> det = detector_from_file()  # doctest: +SKIP
"""

from __future__ import annotations

import math

import numpy as np

from uav_fdi.alfa.command import CommandModel, identify_commands
from uav_fdi.alfa.evaluate import MIN_FAULT_FREE_FLIGHTS, Detector, calibrate, stat_names
from uav_fdi.alfa.identify import (RESPONSE_OUTPUTS, PlantModel, ResponseModel, identify_plant, identify_response,
                                   load_model, model_path, save_model)
from uav_fdi.errors import UserInputError

__all__ = ["build", "detector_from_file", "plant_from_file"]


def build(records):
    """Identify all models and thresholds from ``records`` (read with outputs). Returns (payload, detector).

    The thresholds come from the fault-free flights and the failure flights' parts before their onsets; the
    flight envelope from the fault-free flights (:func:`~uav_fdi.alfa.evaluate.calibrate`).

    Parameters
    ----------
    records : iterable of FlightRecord
        Fault-free and failure flights read with their logged outputs (``outputs=True``), at least
        :data:`~uav_fdi.alfa.evaluate.MIN_FAULT_FREE_FLIGHTS` of them fault-free.
    """
    records = list(records)
    fault_free = [r for r in records if r.failure is None]
    if len(fault_free) < MIN_FAULT_FREE_FLIGHTS:
        raise UserInputError(f"alfa: thresholds need at least {MIN_FAULT_FREE_FLIGHTS} fault-free flights, "
                             f"got {len(fault_free)}")
    cmd = identify_commands(records)
    resp = identify_response(records)
    det = calibrate(cmd, resp, fault_free, [r for r in records if r.failure is not None])
    plant = identify_plant(fault_free)
    payload = {"aircraft": "carbonz-t28", "format": 1, "command_model": cmd.to_dict(),
               "response_model": resp.to_dict(), "detector": det.to_dict(), "plant_model": plant.to_dict()}
    return payload, det


def _model_error(path, key, value, valid):
    shown = repr(value)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return UserInputError(f"alfa: model file {path}: {key} = {shown}; expected {valid}; regenerate it with "
                          "benchmarks/alfa_eval.py --identify")


def _vector(d, key, path, n, where):
    """``d[key]`` as a finite positive float vector of length ``n``, or a :class:`UserInputError` naming it."""
    valid = f"a list of {n} finite numbers > 0"
    if key not in d:
        raise UserInputError(f"alfa: model file {path} has no {where}.{key}; expected {valid}; regenerate it "
                             "with benchmarks/alfa_eval.py --identify")
    v = d[key]
    if not isinstance(v, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        raise _model_error(path, f"{where}.{key}", v, valid)
    a = np.array(v, dtype=float)
    if a.shape != (n,):
        raise _model_error(path, f"{where}.{key}", v, f"{valid} (got {a.size})")
    bad = np.flatnonzero(~(np.isfinite(a) & (a > 0)))
    if bad.size:
        k = int(bad[0])
        raise _model_error(path, f"{where}.{key}[{k}]", v[k], "a finite number > 0")
    return a


def _section(d, key, path):
    if not isinstance(d, dict) or key not in d:
        raise UserInputError(f"alfa: model file {path} has no {key!r} section; expected the sections command_model, "
                             "response_model, detector and plant_model; regenerate it with "
                             "benchmarks/alfa_eval.py --identify")
    if not isinstance(d[key], dict):
        raise _model_error(path, key, d[key], "an object")
    return d[key]


def _envelope(dd, path):
    """The detector's flight envelope (``detector.envelope``): three finite numbers, the margin and hold >= 0."""
    keys = ("airspeed_min_mps", "airspeed_margin_mps", "hold_s")
    valid = "an object with " + ", ".join(keys) + " (finite numbers; margin and hold >= 0)"
    env = dd.get("envelope")
    if not isinstance(env, dict):
        raise _model_error(path, "detector.envelope", env, valid)
    out = {}
    for k in keys:
        v = env.get(k)
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or (k != keys[0] and v < 0):
            raise _model_error(path, f"detector.envelope.{k}", v, "a finite number" + (" >= 0" if k != keys[0] else ""))
        out[k] = float(v)
    return out


def detector_from_file(path=None, *, glr=False) -> Detector:
    """The evaluation's models and thresholds from the model file (``glr``: also alarm on the GLRs).

    Every section is checked before use: the thresholds are one finite positive number per detection statistic
    (:func:`~uav_fdi.alfa.evaluate.stat_names`), ``sigma_z`` one per residual channel, the flight envelope
    (:func:`~uav_fdi.alfa.evaluate.flight_envelope`) three finite numbers, and a ``plant_model`` section must be
    present; a bad value is a :class:`UserInputError` naming the file, the key, the value and
    the valid range.

    Parameters
    ----------
    path : path, optional
        The model file (default ``aircraft/carbonz-t28/model.json``).
    glr : bool
        Also alarm on the per-hypothesis likelihood ratios.
    """
    shown = path if path else model_path()
    d = load_model(path)
    for key in ("command_model", "response_model", "detector", "plant_model"):
        _section(d, key, shown)
    dd = d["detector"]
    thresholds = _vector(dd, "thresholds", shown, len(stat_names()), "detector")
    sigma_z = _vector(dd, "sigma_z", shown, len(RESPONSE_OUTPUTS), "detector")
    envelope = _envelope(dd, shown)
    try:
        cmd = CommandModel.from_dict(d["command_model"])
        resp = ResponseModel.from_dict(d["response_model"])
        flights = list(dd["flights"])
    except (KeyError, TypeError) as exc:
        raise UserInputError(f"alfa: model file {shown} has no field {exc}; regenerate it with "
                             "benchmarks/alfa_eval.py --identify") from None
    if resp.K.shape != (len(RESPONSE_OUTPUTS), 5) or resp.sigma.shape != (len(RESPONSE_OUTPUTS),):
        raise _model_error(shown, "response_model.K", resp.K.shape, f"{len(RESPONSE_OUTPUTS)} x 5 gains and "
                           f"{len(RESPONSE_OUTPUTS)} sigma values (outputs {', '.join(RESPONSE_OUTPUTS)})")
    _vector(d["response_model"], "sigma", shown, len(RESPONSE_OUTPUTS), "response_model")
    return Detector(cmd=cmd, resp=resp, sigma_z=sigma_z, thresholds=thresholds, flights=flights, glr=bool(glr),
                    envelope=envelope, pre_onset_flights=list(dd.get("pre_onset_flights", [])))


def plant_from_file(path=None) -> PlantModel:
    """The identified T-28 plant model of a model file (default: the committed ``aircraft/carbonz-t28/model.json``).

    Parameters
    ----------
    path : path, optional
        The model file (default ``aircraft/carbonz-t28/model.json``).
    """
    shown = path if path else model_path()
    return PlantModel.from_dict(_section(load_model(path), "plant_model", shown))


def write(records, path):
    payload, det = build(records)
    return save_model(payload, path), det
