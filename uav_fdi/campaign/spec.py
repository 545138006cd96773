"""Campaign specs (TOML): a base scenario, axes to sweep, fault-free flights and explicit scenario files.

::

    [campaign]
    name = "surfaces"                  # optional (default: the spec file's stem)
    chunk_size = 25                    # built-in flights per task (default: auto)
    timeseries = true                  # write each flight's .npz time series (default true)
    scenarios = ["../paper-elevator-lock.toml"]   # flown as they are (optional)

    [base]                             # a scenario document: the keys of a scenario file
    file = "../turbulence.toml"        # optional: start from a scenario file; keys here override it
    duration_s = 12.5

    [sweep]                            # every combination of the values is one flight
    actuator = ["aileron_right", "rudder"]
    fault_type = ["stuck_at", "hardover"]
    value_deg = [5.0]                  # only where the fault type uses it
    onset_s = [9.5]
    airspeed_mps = [22.0, 25.0]
    seed = { start = 1, count = 4 }    # or a list

    [fault_free]                       # fault-free flights: one per combination of the flight axes
    seed = [101, 102]                  # optional: flight axes replaced for them

Flight axes (:data:`FLIGHT_AXES`) set a scenario key of every flight;
fault axes (:data:`FAULT_AXES`) build its one ``[[fault]]``.  A fault
parameter axis applies only to the fault types that use it (``value_deg``
for ``stuck_at``, ``bias`` and ``drift`` on surfaces, ``value_pct`` for
them on the throttle, ``effectiveness`` for ``loss_of_effectiveness``,
``rate_per_s`` for ``drift``, ``side`` for ``hardover``), so a sweep of
several fault types multiplies each only by its own parameters.

Every generated scenario is validated by
:func:`~uav_fdi.runtime.scenario.parse_scenario` before any flight starts; a
bad combination fails with that flight's axis values in the message.  Fault
onsets must come after the diagnosis arms (``arm_after_s`` of the
aircraft's ``fdi.toml``), and fault-free flights must last longer than that.

Each flight's identity is :func:`flight_key`, a hash of the canonical JSON of
its resolved scenario document; the campaign's identity (:attr:`CampaignSpec.spec_id`)
hashes the sorted flight keys, so chunking, worker count and comments in the
file do not change it but any change to what is flown does.

Example
-------
>>> spec = parse_campaign({"base": {"duration_s": 12.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}},
...                        "sweep": {"actuator": ["rudder"], "fault_type": ["float", "hardover"],
...                                  "onset_s": [9.0], "seed": [1, 2]},
...                        "fault_free": {}}, source="doc.toml")
>>> len(spec.flights), sum(f.fault_free for f in spec.flights)
(6, 2)
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.errors import UserInputError
from uav_fdi.runtime.faults import FAULT_TYPES
from uav_fdi.runtime.scenario import BACKENDS, DEFAULT_RATE_HZ, TURBULENCE_LEVELS, load_scenario, parse_scenario
from uav_fdi.validation import MAX_NAME_LEN, known_keys, read_bytes, safe_name

__all__ = ["CampaignSpec", "Flight", "FLIGHT_AXES", "FAULT_AXES", "load_campaign", "parse_campaign", "flight_key",
           "canonical_json", "MAX_FLIGHTS", "CampaignSize"]

#: Flight axes: name -> (path of the scenario key, value kind, allowed values or None).
#: Values of the diagnosis switches are checked by the scenario parser.
FLIGHT_AXES = {
    "backend": (("backend",), "choice", BACKENDS),
    "altitude_m": (("trim", "altitude_m"), "number", None),
    "airspeed_mps": (("trim", "airspeed_mps"), "number", None),
    "duration_s": (("duration_s",), "number", None),
    "turbulence": (("environment", "turbulence"), "choice", TURBULENCE_LEVELS),
    "sensor_noise": (("environment", "sensor_noise"), "bool", None),
    "estimator": (("diagnosis", "estimator"), "string", None),
    "table": (("diagnosis", "table"), "string", None),
    "correction": (("diagnosis", "correction"), "bool", None),
    "threshold_scale": (("diagnosis", "threshold_scale"), "number", None),
    "method": (("diagnosis", "method"), "string", None),
    "sensor_monitor": (("diagnosis", "sensor_monitor"), "bool", None),
    "active_isolation": (("diagnosis", "active_isolation"), "bool", None),
    "seed": (("seed",), "seed", None),
}
#: Fault axes: name -> (value kind, allowed values or None).
FAULT_AXES = {
    "actuator": ("choice", ACTUATOR_NAMES),
    "fault_type": ("choice", FAULT_TYPES),
    "onset_s": ("number", None),
    "value_deg": ("number", None),
    "value_pct": ("number", None),
    "effectiveness": ("number", None),
    "rate_per_s": ("number", None),
    "side": ("choice", ("max", "min")),
}
# What each fault type takes besides actuator, type and onset (parse_faults re-checks every generated fault).
_VALUE_TYPES = ("stuck_at", "bias", "drift")
_REQUIRED = {"loss_of_effectiveness": ("effectiveness",), "drift": ("rate_per_s",)}
_OPTIONAL = {"hardover": ("side",)}
#: More flights than this is surely a mistake in the spec.
MAX_FLIGHTS = 1_000_000

_TOP = ("campaign", "base", "sweep", "fault_free")
_CAMPAIGN_KEYS = ("name", "chunk_size", "timeseries", "scenarios")
_USES = {"value_deg": "stuck_at, bias or drift on a surface", "value_pct": "stuck_at, bias or drift on the throttle",
         "effectiveness": "loss_of_effectiveness", "rate_per_s": "drift", "side": "hardover"}
_EXAMPLE = {"actuator": '["rudder"]', "fault_type": '["float"]', "onset_s": "[10.0]", "value_deg": "[5.0]",
            "value_pct": "[30.0]", "effectiveness": "[0.5]", "rate_per_s": "[0.5]"}
_SHORT = {"airspeed_mps": "V", "altitude_m": "h", "duration_s": "T", "seed": "s", "onset_s": "t",
          "threshold_scale": "k", "effectiveness": "eff", "rate_per_s": "r"}


@dataclass(frozen=True)
class Flight:
    """One flight of a campaign: its resolved scenario document and where it came from.

    Parameters
    ----------
    key : str
        The flight's identity (:func:`flight_key` of ``doc``).
    index : int
        Its place in spec order.
    name : str
        The scenario name.
    doc : dict
        The resolved scenario document.
    axes : dict
        The sweep axes' values that made it.
    backend : str
        The back-end it flies on.
    fault_free : bool
        Whether it is one of the fault-free flights.
    source : str, optional
        The scenario file of an explicit flight.
    """

    key: str
    index: int
    name: str
    doc: dict = field(repr=False)
    axes: dict
    backend: str
    fault_free: bool
    source: str | None = None  # the scenario file of an explicit flight


@dataclass
class CampaignSpec:
    """A validated campaign: its flights in spec order and run options.

    Parameters
    ----------
    name : str
        The campaign's name (its ``[campaign] name``).
    flights : list of Flight
        The flights, in spec order.
    chunk_size : int, optional
        Flights per task of the runner; None: the runner's choice.
    timeseries : bool
        Whether each flight's log keeps its time series.
    path : Path, optional
        The spec file it was read from.
    """

    name: str
    flights: list
    chunk_size: int | None = None
    timeseries: bool = True
    path: Path | None = None

    @property
    def spec_id(self) -> str:
        """Hash of the sorted flight keys: what is flown, not how."""
        return hashlib.sha256("\n".join(sorted(f.key for f in self.flights)).encode()).hexdigest()[:16]


def _canon(obj):
    if isinstance(obj, dict):
        return {str(k): _canon(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_canon(v) for v in obj]
    if isinstance(obj, int) and not isinstance(obj, bool) and abs(obj) < 2 ** 53:
        return float(obj)  # `25` and `25.0` in a TOML file are the same scenario
    return obj


def canonical_json(doc: dict) -> str:
    """The canonical JSON text of a scenario document (sorted keys, numbers as floats).

    Parameters
    ----------
    doc : dict
        The scenario document.
    """
    return json.dumps(_canon(doc), sort_keys=True, separators=(",", ":"), ensure_ascii=True, default=str)


def flight_key(doc: dict) -> str:
    """Stable identity of a flight: the first 16 hex digits of the SHA-256 of :func:`canonical_json`.

    Parameters
    ----------
    doc : dict
        The scenario document.
    """
    return hashlib.sha256(canonical_json(doc).encode()).hexdigest()[:16]


class _Spec:
    def __init__(self, source):
        self.source = source

    def fail(self, key, msg):
        raise UserInputError(f"campaign {self.source}: {key}: {msg}")

    def unknown(self, table, allowed, where, what="key"):
        known_keys(table, allowed, where[:-1], prefix=f"campaign {self.source}: ", what=what)

    def table(self, doc, key):
        v = doc.get(key, {})
        if not isinstance(v, dict):
            self.fail(key, f"must be a table ([{key}] section), got {type(v).__name__} {v!r}")
        return v

    def value(self, name, where, v, kind, choices):
        if kind == "number":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                self.fail(where, f"must be a finite number, got {v!r}; write it without quotes")
            return float(v)
        if kind == "seed":
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                self.fail(where, f"must be a non-negative integer, got {v!r}")
            return v
        if kind == "bool":
            if not isinstance(v, bool):
                self.fail(where, f"must be true or false, got {v!r}")
            return v
        if not isinstance(v, str):
            self.fail(where, f"must be a string, got {type(v).__name__} {v!r}; write it in quotes")
        if choices is not None and v not in choices:
            close = difflib.get_close_matches(v, choices, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            self.fail(where, f"unknown value {v!r}{hint}; choose among {', '.join(map(repr, choices))}")
        return v

    def axis(self, table, name, where, kind, choices):
        raw = table[name]
        full = f"{where}{name}"
        if kind == "seed" and isinstance(raw, dict):
            self.unknown(raw, ("start", "count"), f"{full}.")
            start = self.value(name, f"{full}.start", raw.get("start", 0), "seed", None)
            count = raw.get("count")
            if isinstance(count, bool) or not isinstance(count, int) or count < 1:
                self.fail(f"{full}.count", f"must be a positive integer, got {count!r}; write e.g. "
                                           f"`{name} = {{ start = 1, count = 10 }}`")
            if count > MAX_FLIGHTS:  # before the list is built
                self.fail(f"{full}.count", f"{count:,} seeds is more than the {MAX_FLIGHTS:,} flights a campaign may "
                                           "have; give a smaller count")
            return list(range(start, start + count))
        if not isinstance(raw, list):
            self.fail(full, f"must be a list of values, got {type(raw).__name__} {raw!r}; write e.g. "
                            f"`{name} = [{raw!r}]`".replace("'", '"'))
        if not raw:
            self.fail(full, "empty list: a sweep axis needs at least one value; give values or remove the axis")
        vals = [self.value(name, f"{full}[{i}]", v, kind, choices) for i, v in enumerate(raw)]
        for i, v in enumerate(vals):
            if v in vals[:i]:
                self.fail(f"{full}[{i}]", f"{v!r} is listed twice; list each value once")
        return vals


def _set(doc: dict, path: tuple, value) -> None:
    for k in path[:-1]:
        sub = doc.get(k)
        if not isinstance(sub, dict):
            sub = doc[k] = {}
        doc = sub
    doc[path[-1]] = value


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def _read_toml(path: Path, what: str) -> dict:
    if not path.exists():
        raise UserInputError(f"{what} {path}: file not found; check the path (relative paths are relative to the "
                             "campaign spec's folder)")
    data = read_bytes(path, what, what=f"{what} file")
    try:
        return tomllib.loads(data.decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise UserInputError(f"{what} {path}: not valid TOML ({exc}); fix the syntax at that line") from None
    except UnicodeDecodeError:
        raise UserInputError(f"{what} {path}: not a text file; give a UTF-8 TOML file") from None


def _label(name: str, v) -> str:
    if isinstance(v, bool):
        return name if v else f"no_{name}"
    if isinstance(v, float):
        text = f"{v:g}"
        return f"{text}deg" if name == "value_deg" else f"{text}pct" if name == "value_pct" else \
            f"{_SHORT.get(name, '')}{text}"
    return f"{_SHORT.get(name, '')}{v}"


def _fault_params(actuator: str, ftype: str) -> tuple[tuple, tuple]:
    """(required, optional) parameter axes of a fault type on an actuator."""
    req = (("value_pct" if actuator == "throttle" else "value_deg"),) if ftype in _VALUE_TYPES else ()
    return req + _REQUIRED.get(ftype, ()), _OPTIONAL.get(ftype, ())


def _aircraft_key(value, where: str, folder: Path):
    """A scenario's ``aircraft`` value read from ``folder`` (a name stays a name; a path becomes absolute)."""
    if not isinstance(value, (str, Path)):
        return value  # parse_scenario says what is wrong with it
    from uav_fdi.aircraft.params import resolve_aircraft

    return resolve_aircraft(value, where, base=folder)


def _arming(sc, cache: dict):
    """(diagnosis enabled, arm_after_s, fdi file) of a parsed scenario; an uncalibrated aircraft is refused here,
    before anything flies (:func:`~uav_fdi.diagnosis.config.require_calibration`)."""
    from uav_fdi.diagnosis.config import fdi_file, load_fdi_defaults, require_calibration, with_overrides

    if sc.aircraft not in cache:
        cache[sc.aircraft] = (load_fdi_defaults(sc.aircraft), fdi_file(sc.aircraft))
    cfg, path = cache[sc.aircraft]
    cfg = require_calibration(with_overrides(cfg, sc.extensions.get("diagnosis", {})), sc.aircraft)
    return cfg.enabled, cfg.arm_after_s, path


@dataclass(frozen=True)
class CampaignSize:
    """What a campaign will fly, counted before any flight is built: flights and simulated seconds by back-end.

    Parameters
    ----------
    n_flights : int
        The number of flights.
    simulated_s : dict
        Simulated seconds by back-end.
    """

    n_flights: int
    simulated_s: dict

    def wall_s(self, workers: int = 1) -> float:
        """Rough wall time on ``workers`` cores from the measured speeds (:data:`SIMULATED_S_PER_WALL_S`)."""
        return sum(t / SIMULATED_S_PER_WALL_S.get(b, SIMULATED_S_PER_WALL_S["jsbsim"])
                   for b, t in self.simulated_s.items()) / max(1, workers)


#: Simulated flight seconds per wall-clock second and worker at 100 Hz (docs/campaigns.md, "Speed": built-in
#: batched N = 100 flights of 12.5 s in 6.0 s; JSBSim 10 flights in 9.2 s); estimates scale with rate_hz.
SIMULATED_S_PER_WALL_S = {"builtin": 200.0, "jsbsim": 13.0}


def _size(c, base, sweep, ff, faults_swept, has_ff, files) -> CampaignSize:
    """Count the flights (and their simulated seconds) from the axis lengths, without building them."""
    flight_sweep = {n: v for n, v in sweep.items() if n in FLIGHT_AXES}
    if faults_swept:
        n_items = 0
        for a, t in itertools.product(sweep["actuator"], sweep["fault_type"]):
            req, opt = _fault_params(a, t)
            n_items += len(sweep["onset_s"]) * math.prod(len(sweep[p]) for p in req + opt if p in sweep)
    else:
        n_items = 1 if base else 0
    groups = [(flight_sweep, n_items)]
    if has_ff and base:
        groups.append(({**flight_sweep, **ff}, 1))
    n, sim = len(files), {}
    for axes, items in groups:
        k = math.prod(len(v) for v in axes.values()) * items
        n += k
        if n > MAX_FLIGHTS:
            c.fail("sweep", f"{n:,} flights or more, above the {MAX_FLIGHTS:,} a campaign may have; sweep fewer "
                            "values")
        durations = axes.get("duration_s") or [base.get("duration_s", 0.0)]
        backends = axes.get("backend") or [base.get("backend", "builtin")]
        rate = base.get("rate_hz", DEFAULT_RATE_HZ)
        rate = rate if isinstance(rate, (int, float)) and not isinstance(rate, bool) else DEFAULT_RATE_HZ
        for b in backends:
            t = k / len(backends) * sum(d for d in durations if isinstance(d, (int, float))) / len(durations)
            sim[b] = sim.get(b, 0.0) + t * rate / 100.0
    if files:
        sim["builtin"] = sim.get("builtin", 0.0)
    return CampaignSize(n_flights=n, simulated_s=sim)


def parse_campaign(doc: dict, source="<dict>", base_dir=None, confirm=None) -> CampaignSpec:
    """Validate a campaign document and resolve (and validate) every flight.

    ``base_dir`` resolves the relative paths in the spec (default: the current folder).
    ``confirm``, if given, is called with the :class:`CampaignSize` before any
    flight is built (it may raise, e.g. to ask for ``--yes``).

    Parameters
    ----------
    doc : dict
        The campaign document (a parsed spec file).
    source : str
        Where it came from, for the error messages.
    base_dir : str or Path, optional
        The folder the spec's relative paths are relative to.
    confirm : callable, optional
        Called with the :class:`CampaignSize` before any flight is built.
    """
    c = _Spec(source)
    base_dir = Path(".") if base_dir is None else Path(base_dir)
    c.unknown(doc, _TOP, "", "table")
    camp = c.table(doc, "campaign")
    c.unknown(camp, _CAMPAIGN_KEYS, "campaign.")
    name = camp.get("name", Path(str(source)).stem if source != "<dict>" else "campaign")
    if not isinstance(name, str) or not name.strip():
        c.fail("campaign.name", f"must be a non-empty string, got {name!r}")
    try:  # the name becomes the default output folder logs/campaigns/<name> and the flights' names
        safe_name(name, "campaign.name", max_len=MAX_NAME_LEN)
    except UserInputError as exc:
        c.fail("campaign.name", str(exc).split(": ", 1)[1] + ("" if "name" in camp else
                                                             "; or set [campaign] name"))
    chunk = camp.get("chunk_size")
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1):
        c.fail("campaign.chunk_size", f"must be a positive integer, got {chunk!r}; e.g. `chunk_size = 25`")
    timeseries = camp.get("timeseries", True)
    if not isinstance(timeseries, bool):
        c.fail("campaign.timeseries", f"must be true or false, got {timeseries!r}")
    files = camp.get("scenarios", [])
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        c.fail("campaign.scenarios", f"must be a list of scenario file paths, got {files!r}")

    sweep_raw = c.table(doc, "sweep")
    has_base = "base" in doc
    if "sweep" in doc and not sweep_raw:
        c.fail("sweep", "empty: give at least one axis (e.g. `seed = [1, 2]`) or remove [sweep]")
    if (sweep_raw or "fault_free" in doc) and not has_base:
        c.fail("base", "missing: [sweep] and [fault_free] vary a base scenario; add a [base] table with the "
                       "scenario keys (duration_s, [base.trim], ...) or `file = \"scenario.toml\"`")
    if not has_base and not files:
        c.fail("campaign", "nothing to fly: give a [base] scenario with a [sweep], or campaign.scenarios = "
                           "[\"scenario.toml\", ...]")
    flight_axes, fault_axes = list(FLIGHT_AXES), list(FAULT_AXES)
    c.unknown(sweep_raw, flight_axes + fault_axes, "sweep.", "axis")
    sweep = {}
    for n in flight_axes:
        if n in sweep_raw:
            _path, kind, choices = FLIGHT_AXES[n]
            sweep[n] = c.axis(sweep_raw, n, "sweep.", kind, choices)
    for n in fault_axes:
        if n in sweep_raw:
            kind, choices = FAULT_AXES[n]
            sweep[n] = c.axis(sweep_raw, n, "sweep.", kind, choices)
    ff_raw = c.table(doc, "fault_free")
    c.unknown(ff_raw, flight_axes, "fault_free.", "axis")
    ff = {n: c.axis(ff_raw, n, "fault_free.", *FLIGHT_AXES[n][1:]) for n in flight_axes if n in ff_raw}

    base = {}
    if has_base:
        b = doc["base"]
        if isinstance(b, str):
            b = {"file": b}
        if not isinstance(b, dict):
            c.fail("base", f"must be a table of scenario keys or a scenario file path, got {b!r}")
        b = dict(b)
        if "file" in b:
            f = b.pop("file")
            if not isinstance(f, str):
                c.fail("base.file", f"must be a scenario file path (a string), got {f!r}")
            base = _merge(_read_toml(base_dir / f, "base scenario"), b)
            if "aircraft" in base and "aircraft" not in b:  # a base file's relative path: from the file's folder
                base["aircraft"] = _aircraft_key(base["aircraft"], f"base scenario {f}: aircraft", (base_dir / f).parent)
        else:
            base = copy.deepcopy(b)
        if "aircraft" in base:  # the spec's own relative path: from the spec's folder
            base["aircraft"] = _aircraft_key(base["aircraft"], f"{source}: base.aircraft", base_dir)
        base["name"] = b.get("name", name)  # flights are named after the campaign, not the base file
        base.setdefault("backend", "builtin")

    faults_swept = any(n in sweep for n in fault_axes)
    if faults_swept:
        for n in ("actuator", "fault_type", "onset_s"):
            if n not in sweep:
                c.fail(f"sweep.{n}", f"missing: a fault sweep needs actuator, fault_type and onset_s; add e.g. "
                                     f"`{n} = {_EXAMPLE[n]}`")
        if base.get("fault"):
            c.fail("base.fault", "the base scenario has [[fault]] sections and [sweep] sweeps faults; remove one")
        used = set()
        for a, t in itertools.product(sweep["actuator"], sweep["fault_type"]):
            req, opt = _fault_params(a, t)
            used.update(req + opt)
            for p in req:
                if p not in sweep:
                    c.fail(f"sweep.{p}", f"missing: fault_type {t!r} on {a} needs it; add e.g. `{p} = {_EXAMPLE[p]}`")
        for p in ("value_deg", "value_pct", "effectiveness", "rate_per_s", "side"):
            if p in sweep and p not in used:
                c.fail(f"sweep.{p}", "no combination of sweep.actuator and sweep.fault_type uses it; remove it, or add "
                                     "a fault type (and actuator) that does: " + _USES[p])

    size = _size(c, base, sweep, ff, faults_swept, "fault_free" in doc, files)
    if confirm is not None:
        confirm(size)

    flights: list[tuple[dict, dict, bool, str | None]] = []  # (doc, axes, fault_free, source)

    def product(axes_values: dict, fault_items, shown, label=None):
        names = [n for n in flight_axes if n in axes_values]
        for combo in itertools.product(*(axes_values[n] for n in names)):
            ax = dict(zip(names, combo))
            d0 = copy.deepcopy(base)
            for n, v in ax.items():
                _set(d0, FLIGHT_AXES[n][0], v)
            for fax, faults in fault_items:
                d = copy.deepcopy(d0)
                if faults is None:
                    d.pop("fault", None)
                else:
                    d["fault"] = copy.deepcopy(faults)
                a = {**ax, **fax}
                parts = [_label(n, v) for n, v in a.items() if n in shown]
                d["name"] = "-".join([base["name"], *([label] if label else []), *parts])
                flights.append((d, a, faults is None, None))
                if len(flights) > MAX_FLIGHTS:
                    c.fail("sweep", f"more than {MAX_FLIGHTS} flights; sweep fewer values")

    if has_base:
        flight_sweep = {n: v for n, v in sweep.items() if n in FLIGHT_AXES}
        base_faulted = bool(base.get("fault"))
        if faults_swept:
            items = []
            for a, t in itertools.product(sweep["actuator"], sweep["fault_type"]):
                req, opt = _fault_params(a, t)
                params = [p for p in req + opt if p in sweep]
                for onset in sweep["onset_s"]:
                    for combo in itertools.product(*(sweep[p] for p in params)):
                        items.append(({"actuator": a, "fault_type": t, "onset_s": onset, **dict(zip(params, combo))},
                                      [{"actuator": a, "type": t, "t_s": onset, **dict(zip(params, combo))}]))
        else:
            items = [({}, base["fault"] if base_faulted else None)]
        shown = {n for n, v in sweep.items() if len(v) > 1} | ({"actuator", "fault_type"} if faults_swept else set())
        product(flight_sweep, items, shown)
        if "fault_free" in doc:
            if not (faults_swept or base_faulted):
                c.fail("fault_free", "every flight is fault-free already (the base scenario has no [[fault]] and the "
                                     "sweep sweeps no fault); remove [fault_free] or sweep the seeds in [sweep]")
            ff_axes = {**flight_sweep, **ff}
            product(ff_axes, [({}, None)], {n for n, v in ff_axes.items() if len(v) > 1}, label="fault_free")

    for f in files:
        p = base_dir / f
        sc = load_scenario(p)
        d = copy.deepcopy(sc.document)
        d.setdefault("backend", sc.backend)
        d["aircraft"] = sc.aircraft  # resolved from the scenario file's folder
        flights.append((d, {"scenario": str(f)}, not (sc.extensions.get("fault") or sc.extensions.get("sensor_fault")),
                        str(p)))

    out, seen, cache = [], {}, {}
    for i, (d, axes, free, src) in enumerate(flights):
        where = src if src else f"{source} flight [{', '.join(f'{k}={v}' for k, v in axes.items()) or 'base'}]"
        sc = parse_scenario(d, source=where)
        enabled, arm, fdi_path = _arming(sc, cache)
        if enabled and not free:
            onset = min(x.t_s for x in (*sc.extensions.get("fault", ()), *sc.extensions.get("sensor_fault", ())))
            if onset <= arm:
                key = "sweep.onset_s" if src is None else f"campaign.scenarios: {src}: fault t_s"
                c.fail(key, f"onset {onset:g} s is not after the diagnosis arms (arm_after_s = {arm:g} s in "
                            f"{fdi_path}), so the fault could not be detected; give onsets later than {arm:g} s")
        if enabled and free and sc.duration_s <= arm:
            key = "duration_s" if src is None else f"campaign.scenarios: {src}: duration_s"
            c.fail(key, f"a fault-free flight of {sc.duration_s:g} s ends before the diagnosis arms (arm_after_s = "
                        f"{arm:g} s in {fdi_path}) and measures no false alarms; make it longer than {arm:g} s")
        k = flight_key(d)
        if k in seen:
            c.fail("sweep" if src is None else "campaign.scenarios",
                   f"{where} is the same flight as {seen[k]}; each flight must differ in some axis value")
        seen[k] = where
        out.append(Flight(key=k, index=i, name=sc.name, doc=d, axes=axes, backend=sc.backend, fault_free=free,
                          source=src))
    return CampaignSpec(name=name, flights=out, chunk_size=chunk, timeseries=timeseries)


def load_campaign(path, confirm=None, uncalibrated: bool = False) -> CampaignSpec:
    """Read and validate a campaign spec file; relative paths in it are relative to its folder.

    ``confirm``: see :func:`parse_campaign`.

    Parameters
    ----------
    path : str or Path
        The campaign spec (TOML).
    confirm : callable, optional
        Called with the :class:`CampaignSize` before any flight is built (see :func:`parse_campaign`).
    uncalibrated : bool
        Fly the diagnosis of an aircraft without calibration on placeholders (``campaign --uncalibrated``:
        ``[diagnosis] uncalibrated = true`` in the base scenario; every flight's summary says so).
    """
    p = Path(path)
    doc = _read_toml(p, "campaign")
    if uncalibrated and isinstance(doc.get("base"), dict):
        base = doc["base"]
        if isinstance(base.get("diagnosis", {}), dict):
            base["diagnosis"] = {**base.get("diagnosis", {}), "uncalibrated": True}
    spec = parse_campaign(doc, source=str(p), base_dir=p.parent, confirm=confirm)
    spec.path = p
    return spec
