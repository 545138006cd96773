"""The value checks shared by actuator and sensor ``[[fault]]`` tables (errors name the key and the fix).

Example
-------
>>> drift_rate({"rate_per_s": 0.5}, "[[fault]][0]", "drift")
0.5
"""

from __future__ import annotations

import math

from uav_fdi.errors import UserInputError

__all__ = ["finite_number", "drift_rate", "MAX_DRIFT_RATE_PER_S"]

#: Fastest drift, 1/s.
MAX_DRIFT_RATE_PER_S = 1000.0


def finite_number(t: dict, key: str, where: str) -> float:
    """``t[key]`` as a float; a bool, a string or a non-finite value is an error naming ``where.key``.

    Parameters
    ----------
    t : dict
        The ``[[fault]]`` table as read; must hold ``key``.
    key : str
        The key whose value is read (in whatever unit the key names).
    where : str
        The table's place in the file (e.g. ``"[[fault]][0]"``), the start of
        every message.

    Returns
    -------
    float
        The value, unconverted.
    """
    v = t[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise UserInputError(f"{where}.{key}: expected a finite number, got {v!r}")
    return float(v)


def drift_rate(t: dict, where: str, fault_type: str) -> float:
    """The ``rate_per_s`` of a drift fault (required, in (0, 1000] 1/s); 0 for other types (where it is an error).

    Parameters
    ----------
    t : dict
        The ``[[fault]]`` table as read.
    where : str
        The table's place in the file (e.g. ``"[[fault]][0]"``), the start of
        every message.
    fault_type : str
        The fault's ``type``; only ``"drift"`` takes a rate.

    Returns
    -------
    float
        The drift rate, 1/s; 0.0 for a fault that is not a drift.
    """
    if fault_type != "drift":
        if "rate_per_s" in t:
            raise UserInputError(f"{where}.rate_per_s: only for drift faults; remove it")
        return 0.0
    if "rate_per_s" not in t:
        raise UserInputError(f"{where}.rate_per_s: missing; a drift fault needs rate_per_s > 0 (1/s)")
    rate = finite_number(t, "rate_per_s", where)
    if not 0 < rate <= MAX_DRIFT_RATE_PER_S:
        raise UserInputError(f"{where}.rate_per_s: {rate:g} is out of range; allowed: (0, {MAX_DRIFT_RATE_PER_S:g}] 1/s")
    return rate
