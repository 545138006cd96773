"""Scenario files (TOML): the flight contract that later issues extend.

::

    name = "climb-and-turn"
    backend = "jsbsim"            # or "builtin"
    aircraft = "aerosonde"        # optional (default aerosonde): a folder under aircraft/ (or
                                  # $UAV_FDI_AIRCRAFT_PATH), or a path, relative to this file's folder
    duration_s = 60.0
    rate_hz = 100.0               # optional (default 100)
    seed = 1                      # optional (default 0)
    [trim]
    airspeed_mps = 25.0
    altitude_m = 100.0
    [environment]                 # optional
    turbulence = "light"          # none | light | moderate | severe
    sensor_noise = true           # default false
    [sensors]                     # optional
    rate_hz = 50.0                # sample rate, at most the loop rate
    bias = { Z_m = 0.5 }          # fixed biases, keys as in NOISE_SIGMA_USER, and accel_x_mps2 ... accel_z_mps2
    [controller]                  # optional
    schedule = "auto"             # auto | trim-files | backend
    airspeed_loop = "throttle"    # throttle (default) | energy (docs/ftc.md, "The airspeed loop in rough air")
    [[command]]                   # reference changes, time-ordered
    t_s = 10.0
    airspeed_mps = 27.0           # any of airspeed_mps, altitude_m, bank_deg

Paths in a scenario file are read from the file's folder, not from the current one: ``aircraft``, when
it is not the name of a folder under the aircraft root (:func:`~uav_fdi.aircraft.params.aircraft_root`),
is such a path (the scenario's only path key; logs go to ``fly --log-dir``).  The parsed
:attr:`Scenario.aircraft` is the name or the folder's absolute path.

Validation is strict: an unknown key, a wrong type, an unknown back-end, a
command after ``duration_s``, a non-positive airspeed ... raise
:class:`~uav_fdi.errors.UserInputError` naming the key and the fix.

Extending: a later module registers its own top-level table with
:func:`register_table` (e.g. ``register_table("fault", parse_fault,
array=True)`` for ``[[fault]]``); its parsed value appears in
``Scenario.extensions["fault"]``.

Example
-------
>>> s = parse_scenario({"name": "x", "duration_s": 5.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}})
>>> s.backend, s.rate_hz, s.commands
('builtin', 100.0, [])
"""

from __future__ import annotations

import copy

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

from uav_fdi import defaults
from uav_fdi.errors import UserInputError
from uav_fdi.validation import MAX_AIRSPEED_MPS, MAX_ALTITUDE_M, MAX_FLIGHT_NAME_LEN, check_name, known_keys, read_bytes

__all__ = ["Scenario", "Command", "load_scenario", "with_diagnosis", "parse_scenario", "register_table", "BACKENDS", "DEFAULT_RATE_HZ",
           "TURBULENCE_LEVELS", "SCHEDULES", "AIRSPEED_LOOPS"]

BACKENDS = ("builtin", "jsbsim")
#: Loop rate of a scenario that gives no ``rate_hz``: :data:`uav_fdi.defaults.RATE_HZ`.
DEFAULT_RATE_HZ = defaults.RATE_HZ
TURBULENCE_LEVELS = ("none", "light", "moderate", "severe")
SCHEDULES = ("auto", "trim-files", "backend")
#: The longitudinal designs (:data:`uav_fdi.control.longitudinal.AIRSPEED_LOOPS`; not imported, to keep this
#: module light).
AIRSPEED_LOOPS = ("throttle", "energy")
BIAS_KEYS = ("phi_deg", "theta_deg", "V_mps", "alpha_deg", "beta_deg", "p_deg_s", "q_deg_s", "r_deg_s", "Z_m")
#: Accelerometer biases (body axes, m/s^2), in the same ``[sensors] bias`` table.
ACCEL_BIAS_KEYS = ("accel_x_mps2", "accel_y_mps2", "accel_z_mps2")
MAX_BANK_DEG = 60.0
#: Loop rates a scenario may ask for, Hz (the actuators' lags are 20-50 ms; MAVLink caps at 1000 Hz).
MIN_RATE_HZ, MAX_RATE_HZ = 10.0, 1000.0
#: Most steps of one flight: every step keeps ~100 floats of time series (~0.75 GB at this bound).
MAX_STEPS = 1_000_000
#: Largest sensor bias per key (a bias beyond these is a typo, not a sensor fault).
BIAS_LIMITS = {"phi_deg": 180.0, "theta_deg": 90.0, "V_mps": MAX_AIRSPEED_MPS, "alpha_deg": 90.0, "beta_deg": 90.0,
               "p_deg_s": 1000.0, "q_deg_s": 1000.0, "r_deg_s": 1000.0, "Z_m": MAX_ALTITUDE_M,
               "accel_x_mps2": 100.0, "accel_y_mps2": 100.0, "accel_z_mps2": 100.0}

_TOP_KEYS = ("name", "backend", "aircraft", "duration_s", "rate_hz", "seed", "trim", "environment", "sensors",
             "controller", "command")
# name -> (parser(value, where) -> object, array)
_EXTENSIONS: dict[str, tuple[Callable, bool]] = {}


def register_table(name: str, parser: Callable, array: bool = False) -> None:
    """Accept a new top-level table ``[name]`` (or ``[[name]]`` if ``array``).

    ``parser(value, where)`` gets the raw TOML value (a dict, or a list of
    dicts) and a location string for messages; it returns the parsed object
    (stored in ``Scenario.extensions[name]``) or raises UserInputError.

    Parameters
    ----------
    name : str
        The table's top-level key; not one of the built-in scenario keys
        (a ValueError).  Registering a name again replaces its parser.
    parser : callable
        ``parser(value, where) -> object``.
    array : bool, optional
        The table is an array of tables, ``[[name]]`` (default False: one
        ``[name]`` table).
    """
    if name in _TOP_KEYS:
        raise ValueError(f"{name!r} is a built-in scenario key")
    _EXTENSIONS[name] = (parser, bool(array))


@dataclass
class Command:
    """A reference change at ``t_s`` (None: channel unchanged). Bank in degrees.

    Attributes
    ----------
    t_s : float
        When the change takes effect, s from the start of the flight.
    airspeed_mps : float or None
        The new airspeed reference, m/s; None (default): unchanged.
    altitude_m : float or None
        The new altitude reference, m; None (default): unchanged.
    bank_deg : float or None
        The new bank reference, deg (not SI: as the file gives it); None
        (default): unchanged.
    """

    t_s: float
    airspeed_mps: float | None = None
    altitude_m: float | None = None
    bank_deg: float | None = None


@dataclass
class Scenario:
    """A validated scenario: the flight contract of a scenario file (built by :func:`parse_scenario`).

    Attributes
    ----------
    name : str
        The flight's name (part of the log file names).
    duration_s : float
        The flight's length, s.
    airspeed_mps : float
        The trim airspeed (the initial airspeed reference), m/s.
    altitude_m : float
        The trim altitude (the initial altitude reference), m.
    backend : str
        ``"builtin"`` (default) or ``"jsbsim"``.
    aircraft : str
        A name under the aircraft root, or an aircraft folder's absolute path
        (default ``"aerosonde"``).
    rate_hz : float
        The loop rate, Hz (default :data:`DEFAULT_RATE_HZ`).
    seed : int
        The seed of the flight's gusts, sensor noise and noise faults
        (default 0).
    turbulence : str
        One of :data:`TURBULENCE_LEVELS` (default ``"none"``).
    sensor_noise : bool
        Add the sensors' white noise (default False).
    sensor_rate_hz : float or None
        The sensors' sample rate, Hz; None (default): the loop rate.
    sensor_bias : dict
        Fixed sensor biases in user units, keyed as ``BIAS_KEYS`` (deg, m/s,
        deg/s, m of height) and ``ACCEL_BIAS_KEYS`` (m/s^2); default none.
    schedule : str
        The autopilot's gain schedule, one of :data:`SCHEDULES` (default
        ``"auto"``).
    airspeed_loop : str
        The longitudinal design, one of :data:`AIRSPEED_LOOPS` (default
        ``"throttle"``).
    commands : list of Command
        The reference changes, in time order; default none.
    extensions : dict
        The registered tables' parsed values by name (``"fault"``,
        ``"sensor_fault"``, ``"diagnosis"``, ``"ftc"``, ...); default empty.
    path : pathlib.Path or None
        The scenario file it was read from; None (default) for a document
        built in code.
    document : dict
        The TOML document as given (copied into the logs); default empty.
    """

    name: str
    duration_s: float
    airspeed_mps: float
    altitude_m: float
    backend: str = "builtin"
    aircraft: str = "aerosonde"
    rate_hz: float = DEFAULT_RATE_HZ
    seed: int = 0
    turbulence: str = "none"
    sensor_noise: bool = False
    sensor_rate_hz: float | None = None
    sensor_bias: dict = field(default_factory=dict)
    schedule: str = "auto"
    airspeed_loop: str = "throttle"
    commands: list = field(default_factory=list)
    extensions: dict = field(default_factory=dict)
    path: Path | None = None
    document: dict = field(default_factory=dict, repr=False)  # the TOML document as given (for logs)

    def reference_at(self, t: float) -> tuple[float, float, float]:
        """Commanded (airspeed m/s, altitude m, bank deg) in force at time t."""
        v, h, b = self.airspeed_mps, self.altitude_m, 0.0
        for c in self.commands:
            if c.t_s <= t + 1e-12:
                v = c.airspeed_mps if c.airspeed_mps is not None else v
                h = c.altitude_m if c.altitude_m is not None else h
                b = c.bank_deg if c.bank_deg is not None else b
        return v, h, b


# ------------------------------------------------------------------ checks


class _Ctx:
    def __init__(self, source):
        self.source = source

    def fail(self, key, msg):
        raise UserInputError(f"scenario {self.source}: {key}: {msg}")

    def unknown(self, table: dict, allowed, where):
        place = "in a [[command]] section" if where.startswith("command[") else None
        known_keys(table, allowed, where[:-1], prefix=f"scenario {self.source}: ", place=place)

    def number(self, table, key, where, *, required=False, default=None, positive=False, nonneg=False, unit="",
               hi=None, lo=None):
        full = f"{where}{key}"
        if key not in table:
            if required:
                self.fail(full, f"missing; add `{key} = <number>`{' in ' + unit if unit else ''}")
            return default
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(full, f"must be a number{' (' + unit + ')' if unit else ''}, got {type(v).__name__} {v!r}; "
                            f"write e.g. `{key} = {default if default is not None else 1.0}` without quotes")
        v = float(v)
        if not math.isfinite(v):
            self.fail(full, f"must be finite, got {v!r}")
        if positive and v <= 0:
            self.fail(full, f"must be positive, got {v:g}; give a value > 0{' ' + unit if unit else ''}")
        if nonneg and v < 0:
            self.fail(full, f"must not be negative, got {v:g}")
        if (hi is not None and v > hi) or (lo is not None and v < lo):
            low = lo if lo is not None else (0 if (positive or nonneg) else None)
            rng = f"{'(' if positive else '['}{low:g}, {hi:g}]" if low is not None and hi is not None else \
                (f"<= {hi:g}" if hi is not None else f">= {lo:g}")
            self.fail(full, f"{v:g}{' ' + unit if unit else ''} is out of range; allowed: {rng}"
                            f"{' ' + unit if unit else ''}")
        return v

    def string(self, table, key, where, *, choices=None, default=None, required=False):
        full = f"{where}{key}"
        if key not in table:
            if required:
                self.fail(full, f"missing; add `{key} = \"...\"`")
            return default
        v = table[key]
        if not isinstance(v, str):
            self.fail(full, f"must be a string, got {type(v).__name__} {v!r}; write it in quotes")
        if choices is not None and v not in choices:
            self.fail(full, f"unknown value {v!r}; choose one of {', '.join(repr(c) for c in choices)}")
        return v

    def table(self, doc, key, where="", required=False):
        full = f"{where}{key}"
        if key not in doc:
            if required:
                self.fail(full, f"missing table; add a [{key}] section")
            return {}
        v = doc[key]
        if not isinstance(v, dict):
            self.fail(full, f"must be a table ([{key}] section), got {type(v).__name__} {v!r}")
        return v


def parse_scenario(doc: dict, source="<dict>", base_dir=None) -> Scenario:
    """Validate a parsed TOML document and build the :class:`Scenario`.

    Parameters
    ----------
    doc : dict
        The document, shaped like a scenario file.
    source : str
        Where it came from, for the messages.
    base_dir : str or Path, optional
        The folder a relative ``aircraft`` path is read from (a scenario file's folder); default the
        current folder.
    """
    c = _Ctx(source)
    allowed = _TOP_KEYS + tuple(_EXTENSIONS)
    c.unknown(doc, allowed, "")
    name = c.string(doc, "name", "", required=True)
    try:
        check_name(name, "name", max_len=MAX_FLIGHT_NAME_LEN)
    except UserInputError as exc:
        c.fail("name", str(exc).split(": ", 1)[1])
    backend = c.string(doc, "backend", "", choices=BACKENDS, default="builtin")
    aircraft = _aircraft(c, doc, source, base_dir)
    duration = c.number(doc, "duration_s", "", required=True, positive=True, unit="s")
    rate = c.number(doc, "rate_hz", "", default=DEFAULT_RATE_HZ, lo=MIN_RATE_HZ, hi=MAX_RATE_HZ, unit="Hz")
    if duration * rate > MAX_STEPS:
        c.fail("duration_s", f"{duration:g} s at {rate:g} Hz is {duration * rate:.3g} steps, more than the "
                             f"{MAX_STEPS:,} a flight may take; give duration_s <= {MAX_STEPS / rate:g} s "
                             "(or split the flight)")
    if duration * rate < 1:
        c.fail("duration_s", f"{duration:g} s at {rate:g} Hz is less than one step; give duration_s >= "
                             f"{1.0 / rate:g} s")
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        c.fail("seed", f"must be a non-negative integer, got {seed!r}; write e.g. `seed = 1`")

    trim = c.table(doc, "trim", required=True)
    c.unknown(trim, ("airspeed_mps", "altitude_m"), "trim.")
    v0 = c.number(trim, "airspeed_mps", "trim.", required=True, positive=True, unit="m/s", hi=MAX_AIRSPEED_MPS)
    h0 = c.number(trim, "altitude_m", "trim.", required=True, nonneg=True, unit="m")
    if h0 > MAX_ALTITUDE_M:
        c.fail("trim.altitude_m", f"{h0:g} m is above the 10000 m the atmosphere model covers; give 0..10000")

    env = c.table(doc, "environment")
    c.unknown(env, ("turbulence", "sensor_noise"), "environment.")
    turb = c.string(env, "turbulence", "environment.", choices=TURBULENCE_LEVELS, default="none")
    noise = env.get("sensor_noise", False)
    if not isinstance(noise, bool):
        c.fail("environment.sensor_noise", f"must be true or false, got {noise!r}")

    sens = c.table(doc, "sensors")
    c.unknown(sens, ("rate_hz", "bias"), "sensors.")
    srate = c.number(sens, "rate_hz", "sensors.", positive=True, unit="Hz", lo=1.0, hi=MAX_RATE_HZ)
    if srate is not None and srate > rate + 1e-9:
        c.fail("sensors.rate_hz", f"{srate:g} Hz exceeds the loop rate_hz {rate:g}; give at most {rate:g}")
    bias = c.table(sens, "bias", "sensors.")
    c.unknown(bias, BIAS_KEYS + ACCEL_BIAS_KEYS, "sensors.bias.")
    bias = {k: c.number(bias, k, "sensors.bias.", lo=-BIAS_LIMITS[k], hi=BIAS_LIMITS[k], unit=_unit(k)) for k in bias}

    ctl = c.table(doc, "controller")
    c.unknown(ctl, ("schedule", "airspeed_loop"), "controller.")
    schedule = c.string(ctl, "schedule", "controller.", choices=SCHEDULES, default="auto")
    airspeed_loop = c.string(ctl, "airspeed_loop", "controller.", choices=AIRSPEED_LOOPS, default="throttle")

    cmds_raw = doc.get("command", [])
    if not isinstance(cmds_raw, list) or not all(isinstance(x, dict) for x in cmds_raw):
        c.fail("command", "must be an array of tables: write each reference change as a [[command]] section")
    commands = []
    last = -math.inf
    for i, cm in enumerate(cmds_raw, 1):
        w = f"command[{i}]."
        c.unknown(cm, ("t_s", "airspeed_mps", "altitude_m", "bank_deg"), w)
        t = c.number(cm, "t_s", w, required=True, nonneg=True, unit="s")
        if t > duration:
            c.fail(f"{w}t_s", f"{t:g} s is beyond duration_s = {duration:g} s; give a time within 0..{duration:g} "
                              "or lengthen duration_s")
        if t < last:
            c.fail(f"{w}t_s", f"{t:g} s is earlier than the previous command ({last:g} s); list [[command]] "
                              "sections in time order")
        last = t
        v = c.number(cm, "airspeed_mps", w, positive=True, unit="m/s", hi=MAX_AIRSPEED_MPS)
        h = c.number(cm, "altitude_m", w, nonneg=True, unit="m")
        b = c.number(cm, "bank_deg", w, unit="deg")
        if v is None and h is None and b is None:
            c.fail(w[:-1], "sets no reference; give at least one of airspeed_mps, altitude_m, bank_deg")
        if h is not None and h > 10000:
            c.fail(f"{w}altitude_m", f"{h:g} m is above 10000 m; give 0..10000")
        if b is not None and abs(b) > MAX_BANK_DEG:
            c.fail(f"{w}bank_deg", f"|{b:g}| deg exceeds the autopilot's {MAX_BANK_DEG:g} deg; give a smaller bank")
        commands.append(Command(t, v, h, b))

    ext = {}
    for key, (parser, array) in _EXTENSIONS.items():
        if key in doc:
            val = doc[key]
            if array and not (isinstance(val, list) and all(isinstance(x, dict) for x in val)):
                c.fail(key, f"must be an array of tables: write [[{key}]] sections")
            if not array and not isinstance(val, dict):
                c.fail(key, f"must be a table: write a [{key}] section")
            ext[key] = parser(val, f"scenario {source}: {key}")
    if "fault" in ext:  # [[fault]] tables naming a sensor are the sensor faults
        sensor = tuple(f for f in ext["fault"] if hasattr(f, "sensor"))
        ext["fault"] = tuple(f for f in ext["fault"] if not hasattr(f, "sensor"))
        if sensor:
            ext["sensor_fault"] = sensor
    for f in ext.get("sensor_fault", ()):
        if f.t_s >= duration:
            c.fail("fault.t_s", f"sensor {f.sensor}: onset {f.t_s:g} s is not before the end of the flight "
                                 f"(duration_s = {duration:g}); choose an earlier onset")
    for k, f in enumerate(ext.get("fault", ())):
        if getattr(f, "t_s", 0.0) >= duration:
            c.fail(f"fault[{k}].t_s", f"onset {f.t_s:g} s is not before the end of the flight (duration_s = "
                                    f"{duration:g}); choose an earlier onset")

    for k, f in enumerate(ext.get("fault", ())):
        if getattr(f, "type", None) == "stuck_at" and not f.beyond_limits:
            lo, hi = _actuator_range(aircraft, f.index)
            if not lo - 1e-12 <= f.value <= hi + 1e-12:
                if f.actuator == "throttle":
                    shown, rng = f"{100 * f.value:g} %", f"[{100 * lo:g}, {100 * hi:g}] %"
                    key = "value_pct"
                else:
                    shown, rng = f"{math.degrees(f.value):g} deg", f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg"
                    key = "value_deg"
                c.fail(f"fault[{k}].{key}", f"{shown} lies outside the {f.actuator}'s limits {rng} of aircraft "
                                            f"{aircraft!r}; give a position within them, or add `beyond_limits = "
                                            "true` to the fault for a study beyond the limits")

    return Scenario(
        name=name, duration_s=duration, airspeed_mps=v0, altitude_m=h0, backend=backend, aircraft=aircraft,
        rate_hz=rate, seed=seed, turbulence=turb, sensor_noise=noise, sensor_rate_hz=srate, sensor_bias=bias,
        schedule=schedule, airspeed_loop=airspeed_loop, commands=commands, extensions=ext, document=copy.deepcopy(dict(doc)),
    )


def _aircraft(c: _Ctx, doc: dict, source, base_dir) -> str:
    """The ``aircraft`` key: a name under the aircraft root, or a path from ``base_dir`` made absolute."""
    from uav_fdi.aircraft.params import resolve_aircraft

    if "aircraft" not in doc:  # the default: loaded (and checked) by the flight, as before
        return "aerosonde"
    value = c.string(doc, "aircraft", "")
    return resolve_aircraft(value, f"scenario {source}: aircraft", base=base_dir)


def _unit(key: str) -> str:
    for suffix, unit in (("_deg_s", "deg/s"), ("_deg", "deg"), ("_mps2", "m/s^2"), ("_mps", "m/s"), ("_m", "m")):
        if key.endswith(suffix):
            return unit
    return ""


_RANGES: dict = {}


def _actuator_range(aircraft: str, index: int) -> tuple[float, float]:
    """(min, max) position of actuator ``index`` of ``aircraft`` (SI), read once per aircraft."""
    from uav_fdi.aircraft.params import aircraft_root, load_aircraft

    key = (aircraft, str(aircraft_root()))
    if key not in _RANGES:
        ac = load_aircraft(aircraft)
        _RANGES[key] = (ac.u_min, ac.u_max)
    lo, hi = _RANGES[key]
    return float(lo[index]), float(hi[index])


def with_diagnosis(sc: Scenario, **switches) -> Scenario:
    """``sc`` with ``[diagnosis]`` switches set on top of its own (e.g. ``uncalibrated=True`` for ``--uncalibrated``).

    Parameters
    ----------
    sc : Scenario
        A parsed scenario.
    **switches
        Validated ``[diagnosis]`` switches (:func:`~uav_fdi.diagnosis.config.parse_diagnosis_table`).

    Examples
    --------
    >>> sc = parse_scenario({"name": "s", "duration_s": 1.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}})
    >>> with_diagnosis(sc, uncalibrated=True).extensions["diagnosis"]
    {'uncalibrated': True}
    """
    return replace(sc, extensions={**sc.extensions, "diagnosis": {**sc.extensions.get("diagnosis", {}), **switches}})


def load_scenario(path, aircraft=None) -> Scenario:
    """Read and validate a scenario TOML file.

    Parameters
    ----------
    path : str or Path
        The scenario file; its relative paths (``aircraft``) are read from its folder.
    aircraft : str, optional
        Replaces the file's ``aircraft`` (``fly --aircraft``): a name under the aircraft root or a path
        from the current folder.
    """
    p = Path(path)
    if not p.exists():
        raise UserInputError(f"scenario {p}: file not found; give the path of a .toml scenario file "
                             "(examples in scenarios/)")
    data = read_bytes(p, "scenario", what="scenario file")
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise UserInputError(f"scenario {p}: not valid TOML ({exc}); fix the syntax at that line") from None
    except UnicodeDecodeError:
        raise UserInputError(f"scenario {p}: not a text file; give a UTF-8 TOML scenario file") from None
    if aircraft is not None:
        from uav_fdi.aircraft.params import resolve_aircraft

        doc["aircraft"] = resolve_aircraft(aircraft, "--aircraft")
    s = parse_scenario(doc, source=str(p), base_dir=p.resolve().parent)
    s.path = p
    return s
