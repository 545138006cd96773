"""Sensor fault models, applied to the measurements between the sensors and their users.

A ``[[fault]]`` table with ``sensor`` instead of ``actuator`` corrupts one
measured channel: a state of X (``phi``, ``theta``, ``V``, ``alpha``, ``beta``,
``p``, ``q``, ``r``, ``Z``) or the accelerometer's ``accel_x``.  Everything
downstream (the autopilot's filter, the observers, the diagnosis, the logs'
``x_meas``) sees the faulty value, on both back-ends alike:

==========  ======================================================================
``bias``    reading + ``value``
``drift``   reading + ``value`` (1 - exp(-``rate_per_s`` (t - t_s))): the actuator
            drift's profile, an incipient offset that grows to ``value``
``stuck``   frozen: the reading at the onset, held (a blocked pitot, a jammed vane)
``noise``   reading + white noise of standard deviation ``value`` (seeded)
==========  ======================================================================

Values carry their units, as the actuator faults' do: ``value_mps`` (V),
``value_deg`` (phi, theta, alpha, beta), ``value_deg_s`` (p, q, r), ``value_m``
(Z, given as a *height* error: +10 reads 10 m high), ``value_mps2`` (accel_x)::

    [[fault]]
    sensor = "V"
    type = "bias"
    t_s = 30.0
    value_mps = 3.0

Example
-------
>>> import numpy as np
>>> f = parse_sensor_fault({"sensor": "q", "type": "bias", "t_s": 1.0, "value_deg_s": 2.0}, "[[fault]][0]")
>>> inj = SensorFaultInjector([f])
>>> y, a = inj.apply(2.0, np.zeros(9), np.zeros(3))
>>> round(float(np.degrees(y[6])), 6), f.name
(2.0, 'sensor:q')
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_fdi.dynamics.interface import SENSOR_NAMES, SENSOR_USER_UNITS
from uav_fdi.errors import UserInputError
from uav_fdi.runtime.fault_values import drift_rate, finite_number
from uav_fdi.validation import known_keys

__all__ = ["SENSOR_NAMES", "SENSOR_FAULT_TYPES", "SensorFault", "SensorFaultInjector",
           "parse_sensor_fault"]

SENSOR_FAULT_TYPES = ("bias", "drift", "stuck", "noise")
#: Largest |value| per user unit: beyond these a value is a typo, not a sensor fault.
_MAX_VALUE = {"value_deg": 90.0, "value_mps": 50.0, "value_deg_s": 360.0, "value_m": 1000.0, "value_mps2": 100.0}
_VALUE_KEYS = tuple(sorted(set(k for _, _, k in SENSOR_USER_UNITS.values())))
_KEYS = ("sensor", "type", "t_s", "rate_per_s", *_VALUE_KEYS)
_NEEDS_VALUE = ("bias", "drift", "noise")


@dataclass(frozen=True)
class SensorFault:
    """One sensor fault (SI inside: ``value`` in rad, m/s, rad/s, m of Z, m/s^2).

    Attributes
    ----------
    sensor : str
        The corrupted channel, one of :data:`SENSOR_NAMES` (the nine states of
        X and ``accel_x``).
    type : str
        One of :data:`SENSOR_FAULT_TYPES`: ``bias``, ``drift``, ``stuck``,
        ``noise``.
    t_s : float
        The onset, s from the start of the flight.
    value : float
        The offset (``bias``; the final offset of a ``drift``) or the noise's
        standard deviation (``noise``), SI in the sensor's unit: rad, m/s,
        rad/s, m of Z (positive down, so a height error changes sign),
        m/s^2.  Default 0.0 (unused by ``stuck``).
    rate_per_s : float
        The drift rate, 1/s (``drift`` only; default 0.0).
    """

    sensor: str
    type: str
    t_s: float
    value: float = 0.0
    rate_per_s: float = 0.0

    @property
    def name(self) -> str:
        """How the diagnosis names it: ``sensor:<name>``."""
        return f"sensor:{self.sensor}"

    @property
    def channel(self) -> int:
        """Index into ``[y (9), accel_x]``."""
        return SENSOR_NAMES.index(self.sensor)

    def to_dict(self) -> dict:
        """The fault as a user would write it (user units)."""
        d = {"sensor": self.sensor, "type": self.type, "t_s": self.t_s}
        if self.type in _NEEDS_VALUE:
            to_user, _, key = SENSOR_USER_UNITS[self.sensor]
            d[key] = self.value * to_user + 0.0
        if self.type == "drift":
            d["rate_per_s"] = self.rate_per_s
        return d


def parse_sensor_fault(t: dict, where: str) -> SensorFault:
    """Validate one ``[[fault]]`` table that names a ``sensor``; every error names the key and the fix.

    Parameters
    ----------
    t : dict
        The table as read: ``sensor``, ``type``, ``t_s`` (s), the value in the
        sensor's user unit (``value_deg``, ``value_mps``, ``value_deg_s``,
        ``value_m`` as a height, ``value_mps2``) and, for a drift,
        ``rate_per_s`` (1/s).
    where : str
        The table's place in the file (e.g. ``"[[fault]][0]"``), the start of
        every message.

    Returns
    -------
    SensorFault
        The fault, its value converted to SI.
    """
    known_keys(t, sorted(_KEYS), where, place="in a sensor [[fault]] table")
    for key in ("sensor", "type", "t_s"):
        if key not in t:
            raise UserInputError(f"{where}.{key}: missing; every sensor fault needs sensor, type and t_s")
    s, typ = t["sensor"], t["type"]
    if s not in SENSOR_NAMES:
        raise UserInputError(f"{where}.sensor: unknown sensor {s!r}; choose one of {', '.join(SENSOR_NAMES)}")
    if typ not in SENSOR_FAULT_TYPES:
        raise UserInputError(f"{where}.type: unknown sensor fault type {typ!r}; choose one of "
                             f"{', '.join(SENSOR_FAULT_TYPES)}")
    t_s = finite_number(t, "t_s", where)
    if t_s < 0:
        raise UserInputError(f"{where}.t_s: onset must be >= 0 s, got {t_s}")
    to_user, _, key = SENSOR_USER_UNITS[s]
    for other in _VALUE_KEYS:
        if other != key and other in t:
            raise UserInputError(f"{where}.{other}: not the unit of sensor {s!r}; give {key} instead")
    value = 0.0
    if typ in _NEEDS_VALUE:
        if key not in t:
            raise UserInputError(f"{where}.{key}: missing; a {typ} fault on {s} needs {key}")
        raw = finite_number(t, key, where)
        top = _MAX_VALUE[key]
        lo = 0.0 if typ == "noise" else -top
        if not lo <= raw <= top or (typ == "noise" and raw == 0.0):
            what = "(0" if typ == "noise" else f"[{lo:g}"
            raise UserInputError(f"{where}.{key}: {raw:g} is out of range for a {typ} fault; allowed: "
                                 f"{what}, {top:g}]")
        value = raw / to_user
    elif key in t:
        raise UserInputError(f"{where}.{key}: not used by a stuck fault (it holds the reading at the onset); "
                             "remove it")
    return SensorFault(s, typ, t_s, value, drift_rate(t, where, typ))


class SensorFaultInjector:
    """Corrupts measurements ``y`` (9,) and the accelerometer's ``f`` (3,) as the faults say (one flight).

    ``seed``: the generator of the ``noise`` faults (one draw per noise fault and step after its onset).

    Parameters
    ----------
    faults : iterable of SensorFault
        The flight's sensor faults; at most one per sensor.
    seed : int or numpy.random.Generator, optional
        The seed of the noise faults' generator, or the generator itself
        (default 0).
    """

    def __init__(self, faults, seed=0):
        self.faults = tuple(faults)
        seen = set()
        for f in self.faults:
            if f.sensor in seen:
                raise UserInputError(f"faults: two faults on sensor {f.sensor}; give at most one fault per sensor")
            seen.add(f.sensor)
        self._seed = seed
        self.reset()

    def reset(self) -> None:
        self._held = {}
        self.rng = self._seed if isinstance(self._seed, np.random.Generator) else np.random.default_rng(self._seed)

    def __bool__(self) -> bool:
        return bool(self.faults)

    def apply(self, t: float, y, f):
        """``(y, f)`` as the faulty sensors report them at time ``t`` (copies; the inputs are not changed)."""
        y = np.array(y, dtype=float)
        f = np.array(f, dtype=float)
        for fl in self.faults:
            if t < fl.t_s:
                continue
            arr, i = (f, 0) if fl.sensor == "accel_x" else (y, fl.channel)
            if fl.type == "stuck":
                arr[..., i] = self._held.setdefault(fl.sensor, float(arr[..., i]))
            elif fl.type == "bias":
                arr[..., i] += fl.value
            elif fl.type == "drift":
                arr[..., i] += fl.value * (1.0 - math.exp(-fl.rate_per_s * (t - fl.t_s)))
            else:
                arr[..., i] += fl.value * self.rng.standard_normal()
        return y, f
