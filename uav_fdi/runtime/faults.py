"""Actuator fault models, applied between the controller's command and the actuator.

Every fault acts on the command that reaches an actuator's servo model (lag,
rate and position limits), identically on both back-ends:

======================  ==================================================================
``stuck``               lock in place: hold the true position at onset
``stuck_at``            lock at ``value_deg`` (``value_pct`` for the throttle)
``float``               the surface goes to zero deflection; the throttle to 0 (engine cut)
``hardover``            to the ``side = "max"`` or ``"min"`` position limit
``loss_of_effectiveness``  the actuator delivers ``effectiveness`` x its command (0: total)
``bias``                command + ``value_deg`` (``value_pct``)
``drift``               command + value (1 - exp(-rate_per_s (t - t_s))), the incipient
                        profile of the robot paper
======================  ==================================================================

The scenario contract (``[[fault]]`` tables, registered with
:func:`uav_fdi.runtime.scenario.register_table`)::

    [[fault]]
    actuator = "elevator_right"
    type = "stuck_at"
    t_s = 40.0
    value_deg = 0.0

Example
-------
>>> import numpy as np
>>> f = parse_faults([{"actuator": "rudder", "type": "bias", "t_s": 1.0, "value_deg": 2.0}], "[[fault]]")
>>> inj = FaultInjector(f)
>>> float(np.degrees(inj.apply(2.0, np.zeros(6), np.zeros(6))[5]))
2.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.errors import UserInputError
from uav_fdi.runtime.fault_values import MAX_DRIFT_RATE_PER_S, drift_rate, finite_number  # noqa: F401
from uav_fdi.runtime.sensor_faults import SensorFault, parse_sensor_fault
from uav_fdi.validation import known_keys

__all__ = ["FAULT_TYPES", "Fault", "FaultInjector", "parse_faults", "SensorFault"]

FAULT_TYPES = ("stuck", "stuck_at", "float", "hardover", "loss_of_effectiveness", "bias", "drift")
_NEEDS_VALUE = ("stuck_at", "bias", "drift")
_KEYS = {"actuator", "type", "t_s", "value_deg", "value_pct", "effectiveness", "rate_per_s", "side", "beyond_limits"}
#: Largest fault value: a surface deflection (deg) and a throttle fraction (pct); with ``beyond_limits = true``
#: up to the second pair (a study of impossible positions, still finite).
MAX_VALUE_DEG, MAX_VALUE_PCT = 90.0, 100.0
MAX_BEYOND_DEG, MAX_BEYOND_PCT = 360.0, 1000.0


@dataclass(frozen=True)
class Fault:
    """One actuator fault (SI inside: ``value`` in rad, or a throttle fraction).

    Attributes
    ----------
    actuator : str
        The faulty actuator, one of ``ACTUATOR_NAMES`` (``throttle``,
        ``aileron_right``, ``aileron_left``, ``elevator_right``,
        ``elevator_left``, ``rudder``).
    type : str
        One of :data:`FAULT_TYPES`.
    t_s : float
        The onset, s from the start of the flight.
    value : float
        The position of ``stuck_at``, the offset of ``bias``, the final
        offset of ``drift``: rad for a surface, a fraction (0..1 in range) for
        the throttle.  Default 0.0 (unused by the other types).
    effectiveness : float
        The fraction of its command the actuator still delivers
        (``loss_of_effectiveness`` only, in [0, 1); default 1.0: all of it).
    rate_per_s : float
        The drift rate, 1/s (``drift`` only; default 0.0).
    side : str
        The position limit of a ``hardover``, ``"max"`` (default) or ``"min"``.
    beyond_limits : bool
        The value was allowed beyond the actuator's range (a study of
        impossible positions); default False.
    """

    actuator: str
    type: str
    t_s: float
    value: float = 0.0
    effectiveness: float = 1.0
    rate_per_s: float = 0.0
    side: str = "max"
    beyond_limits: bool = False

    @property
    def index(self) -> int:
        return ACTUATOR_NAMES.index(self.actuator)

    def to_dict(self) -> dict:
        """The fault as a user would write it (degrees / percent)."""
        d = {"actuator": self.actuator, "type": self.type, "t_s": self.t_s}
        if self.type in _NEEDS_VALUE:
            if self.actuator == "throttle":
                d["value_pct"] = 100.0 * self.value
            else:
                d["value_deg"] = math.degrees(self.value)
        if self.type == "loss_of_effectiveness":
            d["effectiveness"] = self.effectiveness
        if self.type == "drift":
            d["rate_per_s"] = self.rate_per_s
        if self.type == "hardover":
            d["side"] = self.side
        if self.beyond_limits:
            d["beyond_limits"] = True
        return d


def parse_faults(value, where: str = "[[fault]]") -> tuple[Fault, ...]:
    """Validate ``[[fault]]`` tables; every error names the key and the fix.

    Tables that name a ``sensor`` are sensor faults
    (:mod:`uav_fdi.runtime.sensor_faults`); they follow the actuator faults in
    the result, and :func:`~uav_fdi.runtime.scenario.parse_scenario` files them
    under ``extensions["sensor_fault"]``.

    Onsets against the flight's duration are checked by
    :func:`uav_fdi.runtime.scenario.parse_scenario`, which knows the duration.

    Parameters
    ----------
    value : list of dict
        The ``[[fault]]`` tables as read: ``actuator`` (or ``sensor``),
        ``type``, ``t_s`` (s) and the type's keys in user units
        (``value_deg`` for a surface, ``value_pct`` for the throttle,
        ``effectiveness`` 0..1, ``rate_per_s`` 1/s, ``side``,
        ``beyond_limits``).
    where : str, optional
        The tables' place in the file, the start of every message (default
        ``"[[fault]]"``; table ``k`` is ``where[k]``).

    Returns
    -------
    tuple of Fault and SensorFault
        The actuator faults (values in SI), then the sensor faults; at most
        one per actuator and one per sensor.
    """
    if not isinstance(value, list):
        raise UserInputError(f"{where}: write faults as [[fault]] tables (an array of tables)")
    faults, sensors = [], []
    for k, t in enumerate(value):
        w = f"{where}[{k}]"
        if not isinstance(t, dict):
            raise UserInputError(f"{w}: expected a table with actuator (or sensor), type and t_s")
        if "sensor" in t:
            if "actuator" in t:
                raise UserInputError(f"{w}: names both an actuator and a sensor; one fault per table")
            sensors.append(parse_sensor_fault(t, w))
            continue
        known_keys(t, sorted(_KEYS), w, place="in a [[fault]] table")
        for key in ("actuator", "type", "t_s"):
            if key not in t:
                raise UserInputError(f"{w}.{key}: missing; every fault needs actuator, type and t_s")
        act, typ = t["actuator"], t["type"]
        if act not in ACTUATOR_NAMES:
            raise UserInputError(f"{w}.actuator: unknown actuator {act!r}; choose one of {', '.join(ACTUATOR_NAMES)}")
        if typ not in FAULT_TYPES:
            raise UserInputError(f"{w}.type: unknown fault type {typ!r}; choose one of {', '.join(FAULT_TYPES)}")
        t_s = finite_number(t, "t_s", w)
        if t_s < 0:
            raise UserInputError(f"{w}.t_s: onset must be >= 0 s, got {t_s}")
        throttle = act == "throttle"
        unit_key, other_key = ("value_pct", "value_deg") if throttle else ("value_deg", "value_pct")
        if other_key in t:
            raise UserInputError(f"{w}.{other_key}: not for the {act}; give {unit_key} instead")
        beyond = t.get("beyond_limits", False)
        if not isinstance(beyond, bool):
            raise UserInputError(f"{w}.beyond_limits: must be true or false, got {beyond!r}")
        value = 0.0
        if typ in _NEEDS_VALUE:
            if unit_key not in t:
                raise UserInputError(f"{w}.{unit_key}: missing; a {typ} fault needs {unit_key}")
            raw = finite_number(t, unit_key, w)
            if throttle:
                top = MAX_BEYOND_PCT if beyond else MAX_VALUE_PCT
                lo = 0.0 if (typ == "stuck_at" and not beyond) else -top
                unit = "%"
            else:
                top = MAX_BEYOND_DEG if beyond else MAX_VALUE_DEG
                lo, unit = -top, "deg"
            if not lo <= raw <= top:
                hint = "" if beyond else "; for a study beyond the actuator's range add `beyond_limits = true`"
                raise UserInputError(f"{w}.{unit_key}: {raw:g} {unit} is out of range; allowed: [{lo:g}, {top:g}] "
                                     f"{unit}{hint}")
            value = raw / 100.0 if throttle else math.radians(raw)
        elif unit_key in t:
            raise UserInputError(f"{w}.{unit_key}: not used by a {typ} fault; remove it")
        eff = 1.0
        if typ == "loss_of_effectiveness":
            if "effectiveness" not in t:
                raise UserInputError(f"{w}.effectiveness: missing; give the remaining effectiveness 0..1")
            eff = finite_number(t, "effectiveness", w)
            if not 0.0 <= eff < 1.0:
                raise UserInputError(f"{w}.effectiveness: must be in [0, 1), got {eff}")
        elif "effectiveness" in t:
            raise UserInputError(f"{w}.effectiveness: only for loss_of_effectiveness faults; remove it")
        rate = drift_rate(t, w, typ)
        side = "max"
        if typ == "hardover":
            side = t.get("side", "max")
            if side not in ("max", "min"):
                raise UserInputError(f"{w}.side: must be \"max\" or \"min\", got {side!r}")
        elif "side" in t:
            raise UserInputError(f"{w}.side: only for hardover faults; remove it")
        faults.append(Fault(act, typ, t_s, value, eff, rate, side, beyond))
    seen = {}
    for f in faults:
        if f.actuator in seen:
            raise UserInputError(f"{where}: two faults on {f.actuator}; give at most one fault per actuator")
        seen[f.actuator] = f
    names = [f.sensor for f in sensors]
    for n in names:
        if names.count(n) > 1:
            raise UserInputError(f"{where}: two faults on sensor {n}; give at most one fault per sensor")
    return tuple(faults) + tuple(sensors)


class FaultInjector:
    """Turns controller commands into what the actuators receive, given the faults.

    Parameters
    ----------
    faults : sequence of Fault, or a sequence of N such sequences
        The faults of one flight, or of each of N flights stepped together
        (then ``u_cmd`` and ``positions`` of :meth:`apply` are (N, 6), row ``i``
        gets the faults ``faults[i]``).
    u_min, u_max : array (6,), optional
        Position limits (for ``hardover``); default: the default aircraft's.

    Example
    -------
    >>> import numpy as np
    >>> f = parse_faults([{"actuator": "throttle", "type": "float", "t_s": 1.0}])
    >>> inj = FaultInjector([f, ()])              # two flights, the second fault-free
    >>> inj.apply(2.0, np.full((2, 6), 0.5), np.zeros((2, 6)))[:, 0].tolist()
    [0.0, 0.5]
    """

    def __init__(self, faults, u_min=None, u_max=None):
        faults = tuple(faults)
        self._single = not faults or isinstance(faults[0], Fault)
        flights = [faults] if self._single else [tuple(f) for f in faults]
        self.faults = faults if self._single else tuple(flights)
        if u_min is None or u_max is None:
            from uav_fdi.aircraft.params import load_aircraft

            ac = load_aircraft()
            u_min, u_max = ac.u_min, ac.u_max
        self.u_min, self.u_max = np.asarray(u_min, float), np.asarray(u_max, float)
        n = len(flights)
        self._onset = np.full((n, 6), np.inf)  # inf: no fault on that actuator
        self._kind = np.full((n, 6), -1)
        self._value = np.zeros((n, 6))  # stuck_at/bias/drift value, hardover limit, effectiveness
        self._rate = np.zeros((n, 6))
        for i, fl in enumerate(flights):
            for f in fl:
                j = f.index
                if np.isfinite(self._onset[i, j]):
                    raise UserInputError(f"faults: two faults on {f.actuator}; give at most one fault per actuator")
                self._onset[i, j], self._kind[i, j] = f.t_s, FAULT_TYPES.index(f.type)
                if f.type == "hardover":
                    self._value[i, j] = self.u_max[j] if f.side == "max" else self.u_min[j]
                elif f.type == "loss_of_effectiveness":
                    self._value[i, j] = f.effectiveness
                else:
                    self._value[i, j] = f.value
                self._rate[i, j] = f.rate_per_s
        self._first_onset = float(self._onset.min())  # inf without faults
        self._masks = {k: self._kind == FAULT_TYPES.index(k) for k in FAULT_TYPES}
        self._drift = [tuple(ij) for ij in np.argwhere(self._masks["drift"])]
        # one flight: (actuator, type, onset, value, rate) of each fault, for the float step (_apply_one)
        self._one = [(int(j), FAULT_TYPES[self._kind[0, j]], float(self._onset[0, j]), float(self._value[0, j]),
                      float(self._rate[0, j])) for j in np.flatnonzero(self._kind[0] >= 0)] if self._single else None
        self.reset()

    def active(self, t: float) -> list:
        """Faults active at ``t`` (per flight in a batch)."""
        act = [[f for f in fl if t >= f.t_s] for fl in ([self.faults] if self._single else self.faults)]
        return act[0] if self._single else act

    def apply(self, t: float, u_cmd, positions) -> np.ndarray:
        """Command reaching the actuators at time ``t`` (``positions``: true, for ``stuck``)."""
        u = np.array(u_cmd, dtype=float)
        if t < self._first_onset:
            return u
        if self._single and u.ndim == 1:
            return self._apply_one(t, u, positions)
        U = u.reshape(-1, 6)  # a view: writes go to u
        on = t >= self._onset
        m = self._masks
        new = on & m["stuck"] & ~self._latched
        if new.any():
            self._stuck[new] = np.broadcast_to(np.asarray(positions, float).reshape(-1, 6), new.shape)[new]
            self._latched |= new
        for kind in ("stuck", "stuck_at", "float", "hardover"):
            k = on & m[kind]
            U[k] = self._stuck[k] if kind == "stuck" else self._value[k]
        k = on & m["loss_of_effectiveness"]
        U[k] = self._value[k] * U[k]
        k = on & m["bias"]
        U[k] = U[k] + self._value[k]
        for i, j in self._drift:  # math.exp: the drift profile as documented, not numpy's exp (1 ulp apart)
            if t >= self._onset[i, j]:
                U[i, j] = U[i, j] + self._value[i, j] * (1.0 - math.exp(-self._rate[i, j] * (t - self._onset[i, j])))
        return u

    def _apply_one(self, t: float, u: np.ndarray, positions) -> np.ndarray:
        """:meth:`apply` of one flight after the first onset: the same arithmetic on Python floats, fault by
        fault (at most one per actuator, so the order of the types does not matter)."""
        v = u.tolist()
        for j, kind, onset, value, rate in self._one:
            if t < onset:
                continue
            if kind == "stuck":
                if not self._latched[0, j]:
                    self._stuck[0, j] = float(np.asarray(positions, float).reshape(6)[j])
                    self._latched[0, j] = True
                v[j] = float(self._stuck[0, j])
            elif kind == "loss_of_effectiveness":
                v[j] = value * v[j]
            elif kind == "bias":
                v[j] = v[j] + value
            elif kind == "drift":
                v[j] = v[j] + value * (1.0 - math.exp(-rate * (t - onset)))
            else:  # stuck_at, float, hardover: a fixed value
                v[j] = value
        return np.array(v)

    def reset(self) -> None:
        self._stuck = np.zeros(self._onset.shape)
        self._latched = np.zeros(self._onset.shape, dtype=bool)
