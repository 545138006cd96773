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

import numpy as np

from uav_fdi.alfa.command import CommandModel, identify_commands
from uav_fdi.alfa.evaluate import MIN_FAULT_FREE_FLIGHTS, Detector, calibrate
from uav_fdi.alfa.identify import (PlantModel, ResponseModel, identify_plant, identify_response, load_model,
                                   save_model)
from uav_fdi.errors import UserInputError

__all__ = ["build", "detector_from_file", "plant_from_file"]


def build(records):
    """Identify all models and thresholds from ``records`` (read with outputs). Returns (payload, detector)."""
    records = list(records)
    fault_free = [r for r in records if r.failure is None]
    if len(fault_free) < MIN_FAULT_FREE_FLIGHTS:
        raise UserInputError(f"alfa: thresholds need at least {MIN_FAULT_FREE_FLIGHTS} fault-free flights, "
                             f"got {len(fault_free)}")
    cmd = identify_commands(records)
    resp = identify_response(records)
    det = calibrate(cmd, resp, fault_free)
    plant = identify_plant(fault_free)
    payload = {"aircraft": "carbonz-t28", "format": 1, "command_model": cmd.to_dict(),
               "response_model": resp.to_dict(), "detector": det.to_dict(), "plant_model": plant.to_dict()}
    return payload, det


def detector_from_file(path=None, *, glr=False) -> Detector:
    """The evaluation's models and thresholds from the model file (``glr``: also alarm on the GLRs)."""
    d = load_model(path)
    try:
        cmd = CommandModel.from_dict(d["command_model"])
        resp = ResponseModel.from_dict(d["response_model"])
        dd = d["detector"]
        return Detector(cmd=cmd, resp=resp, sigma_z=np.array(dd["sigma_z"]), thresholds=np.array(dd["thresholds"]),
                        flights=list(dd["flights"]), glr=bool(glr))
    except (KeyError, TypeError) as exc:
        raise UserInputError(f"alfa: model file has no field {exc}; regenerate it with "
                             "benchmarks/alfa_eval.py --identify") from None


def plant_from_file(path=None) -> PlantModel:
    """The identified T-28 plant model of a model file (default: the committed ``aircraft/carbonz-t28/model.json``)."""
    return PlantModel.from_dict(load_model(path)["plant_model"])


def write(records, path):
    payload, det = build(records)
    return save_model(payload, path), det
