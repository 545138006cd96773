"""Import a stock JSBSim aircraft: find its actuators, copy the model, write an ``aircraft.toml``.

``uav-fdi aircraft import-jsbsim MODEL --out FOLDER`` (:func:`import_jsbsim_model`) reads a JSBSim model
(a name in JSBSim's own ``aircraft/`` folder, or a model folder or XML file), parses its flight control
system (``<flight_control>``, ``<system>`` and ``<autopilot>`` components, inline or in their files) and
its ``<propulsion>``, and finds the actuators: each standard command property

* ``fcs/throttle-cmd-norm`` (one engine) or ``fcs/throttle-cmd-norm[n]`` (several: ``throttle_1`` ...),
* ``fcs/aileron-cmd-norm``, ``fcs/elevator-cmd-norm``, ``fcs/rudder-cmd-norm``,

and the position properties it drives, found by following the component chains from the command (a
component's ``<input>``, its function's ``<property>``, a switch's ``value``) to properties whose names end
in ``-pos-rad`` or ``-pos-norm`` (a throttle the FCS does not touch: JSBSim's own pass-through to
``fcs/throttle-pos-norm[n]``).  A command that drives several positions (the aileron: left and right) is a
ganged group, one actuator for isolation.  The limits come from evaluating the chain at the command's ends
(-1, +1; throttles 0, 1) through the components' ``<clipto>``, ``<range>``/``<domain>``, gains and biases;
where a component on the chain cannot be evaluated statically, from a component that normalises the
position's ``-pos-deg`` (its ``<domain>``), else a default of +/-20 deg, said in ``limits_from``.

The model is copied (its aircraft folder, and the engine, thruster and systems files it names) into
``FOLDER/jsbsim/`` laid out as a JSBSim root (``aircraft/<model>/``, ``engine/``, ``systems/``); the
originals are only read.

The ``aircraft.toml`` of an imported model
------------------------------------------
The user may edit it (e.g. limits); :func:`load_imported_aircraft` checks every key.

``name``
    The aircraft's name (the model's name).
``description``
    One line: which model, imported from where.
``[jsbsim]``
    ``model`` the JSBSim model name; ``path`` the copied model XML relative to the folder
    (``jsbsim/aircraft/<model>/<model>.xml``: its JSBSim root is ``jsbsim``); ``source`` the file it was
    imported from (information only).
``[[actuator]]`` (one table per actuator, in the order of the input vector U)
    ``name`` (``throttle``, ``throttle_1`` ..., ``aileron``, ``elevator``, ``rudder``);
    ``kind`` (``"engine"`` or ``"surface"``); ``command`` the JSBSim command property (a ``-cmd-norm``,
    -1..1 for surfaces, 0..1 for throttles); ``positions`` the position properties the command drives (a
    list: the ganged group); ``position_signs`` +1 or -1 per position: how each moves for a positive
    command (the actuator's position U is the mean of sign x position: for the aileron
    (left - right) / 2); ``min_deg``/``max_deg`` (surfaces) or ``min``/``max`` (engines, fraction) U at the
    command's ends; ``limits_from`` where the limits came from (information only); ``mirror`` (optional)
    another actuator that is this one's mirror image across the plane of symmetry (a declared pair; the
    importer writes none: a stock surface driven by one command is one actuator).

Example
-------
>>> import jsbsim, os
>>> found = find_actuators(Path(os.path.dirname(jsbsim.__file__)) / "aircraft" / "c172x" / "c172x.xml")
>>> [a.name for a in found.actuators]
['throttle', 'aileron', 'elevator', 'rudder']
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from uav_fdi.errors import UserInputError
from uav_fdi.validation import MAX_NAME_LEN, known_keys, number, read_text, safe_name

__all__ = [
    "SURFACE_COMMANDS",
    "ImportedActuator",
    "ImportedAircraft",
    "FoundModel",
    "jsbsim_data_root",
    "resolve_model",
    "find_actuators",
    "import_jsbsim_model",
    "is_imported_aircraft",
    "load_imported_aircraft",
]

#: Actuator name -> the standard JSBSim command property of that surface.
SURFACE_COMMANDS = {
    "aileron": "fcs/aileron-cmd-norm",
    "elevator": "fcs/elevator-cmd-norm",
    "rudder": "fcs/rudder-cmd-norm",
}
#: Deflection limits assumed when the FCS cannot be evaluated statically, rad.
_DEFAULT_LIMIT_RAD = math.radians(20.0)
_POSITION = re.compile(r"-pos-(rad|norm)(\[\d+\])?$")


@dataclass(frozen=True)
class ImportedActuator:
    """One actuator of an imported JSBSim model (SI: surfaces in rad, engines as a fraction).

    Attributes
    ----------
    name : str
        ``throttle``, ``throttle_1`` ..., ``aileron``, ``elevator``, ``rudder``.
    kind : str
        ``"engine"`` or ``"surface"``.
    command : str
        The JSBSim command property.
    positions : tuple of str
        The position properties the command drives (the ganged group).
    position_signs : tuple of float
        +1 or -1 per position: its direction for a positive command.
    min, max : float
        The actuator's position U (mean of sign x position) at the command's ends; rad or fraction.
    limits_from : str
        Where the limits came from.
    mirror : str or None
        The declared mirror actuator, if any.
    """

    name: str
    kind: str
    command: str
    positions: tuple
    position_signs: tuple
    min: float
    max: float
    limits_from: str = ""
    mirror: str | None = None


@dataclass(frozen=True)
class ImportedAircraft:
    """An imported JSBSim aircraft read from its ``aircraft.toml``.

    Attributes
    ----------
    name : str
        The aircraft's name.
    description : str
        One line about it.
    folder : Path
        The folder holding ``aircraft.toml``.
    model : str
        The JSBSim model's name.
    model_path : Path
        The copied model XML (absolute).
    actuators : tuple of ImportedActuator
        In the order of the input vector U.
    """

    name: str
    description: str
    folder: Path
    model: str
    model_path: Path
    actuators: tuple

    @property
    def jsbsim_root(self) -> Path:
        """The JSBSim root folder of the copied model (holds ``aircraft/<model>/``)."""
        return self.model_path.parents[2]

    @property
    def actuator_names(self) -> tuple:
        return tuple(a.name for a in self.actuators)

    @property
    def engine_count(self) -> int:
        return sum(a.kind == "engine" for a in self.actuators)


@dataclass
class FoundModel:
    """What :func:`find_actuators` found in a model.

    Attributes
    ----------
    model : str
        The model's name.
    xml_path : Path
        Its XML file.
    actuators : list of ImportedActuator
        The actuators found.
    files : dict
        Relative destination (under the new JSBSim root) -> source Path of each engine/systems file needed.
    engines : int
        Number of ``<engine>`` elements.
    positions_in_aero : dict
        Position property -> whether ``<aerodynamics>`` reads it (information).
    """

    model: str
    xml_path: Path
    actuators: list
    files: dict = field(default_factory=dict)
    engines: int = 0
    positions_in_aero: dict = field(default_factory=dict)


def jsbsim_data_root() -> Path:
    """The JSBSim root shipped with the ``jsbsim`` wheel (holds ``aircraft/``, ``engine/``, ``systems/``)."""
    import jsbsim

    return Path(os.path.dirname(jsbsim.__file__))


def resolve_model(model, root=None) -> tuple[Path, list[Path]]:
    """The XML file of ``model`` and the JSBSim roots to look for its engine and systems files in.

    Parameters
    ----------
    model : str or Path
        A model name in ``root/aircraft/`` (default root: the wheel's), or a model folder, or its XML file.
    root : str or Path, optional
        A JSBSim root folder (holds ``aircraft/``); default the ``jsbsim`` wheel's.

    Raises
    ------
    UserInputError
        No such model; the message names it and where it looked.
    """
    text = str(model).strip()
    if not text:
        raise UserInputError("MODEL: empty; give a JSBSim model name (e.g. c172x) or a model folder or XML file")
    if root is not None:
        root = Path(root).expanduser()
        if not (root / "aircraft").is_dir():
            raise UserInputError(f"--root: {root} is not a JSBSim root folder (it has no aircraft/ folder); give the "
                                 "folder that holds aircraft/, engine/ and systems/")
    base = root if root is not None else jsbsim_data_root()
    p = Path(text).expanduser()
    if p.is_file() and p.suffix.lower() == ".xml":
        xml = p.resolve()
    elif p.is_dir() and (p / f"{p.resolve().name}.xml").is_file():
        xml = (p / f"{p.resolve().name}.xml").resolve()
    elif "/" not in text and "\\" not in text and (base / "aircraft" / text / f"{text}.xml").is_file():
        xml = (base / "aircraft" / text / f"{text}.xml").resolve()
    else:
        known = sorted(d.name for d in (base / "aircraft").iterdir() if (d / f"{d.name}.xml").is_file()) \
            if (base / "aircraft").is_dir() else []
        close = [k for k in known if k.lower().startswith(text.lower()[:3])][:8]
        hint = f" (similar: {', '.join(close)})" if close else ""
        raise UserInputError(f"MODEL: no JSBSim model {text!r}: neither {base / 'aircraft' / text / (text + '.xml')} "
                             f"nor a model folder or XML file {p}{hint}; give a model name of {base / 'aircraft'} "
                             "(e.g. c172x), --root DIR for another JSBSim root, or the path of a model XML")
    roots = [root] if root is not None else []
    guess = xml.parents[2] if len(xml.parents) > 2 else None
    if guess is not None and xml.parent.parent.name == "aircraft" and guess not in roots:
        roots.append(guess)
    wheel = jsbsim_data_root()
    if wheel not in roots:
        roots.append(wheel)
    return xml, roots


def _parse(path: Path, what: str) -> ET.Element:
    try:
        return ET.fromstring(read_text(path, what, what="JSBSim XML file"))
    except ET.ParseError as exc:
        raise UserInputError(f"{what}: {path} is not well-formed XML ({exc}); give a JSBSim model file") from None


def _xml_name(name: str) -> str:
    return name if name.lower().endswith(".xml") else name + ".xml"


def _find_file(name: str, aircraft_dir: Path, roots, sub: str, extra: str) -> Path | None:
    """JSBSim's search order: the aircraft folder, its ``extra`` subfolder, then ``<root>/<sub>``."""
    fname = _xml_name(name)
    for d in [aircraft_dir, aircraft_dir / extra] + [Path(r) / sub for r in roots]:
        if (d / fname).is_file():
            return (d / fname).resolve()
    return None


def _norm(prop: str) -> tuple[str, float]:
    """A property reference as (canonical name, sign): ``-fcs/x[0]`` -> ("fcs/x", -1)."""
    s = prop.strip()
    sign = 1.0
    if s.startswith("-"):
        sign, s = -1.0, s[1:].strip()
    s = s.lstrip("/")
    if s.endswith("[0]"):
        s = s[:-3]
    return s, sign


def _component_property(name: str) -> str:
    """The property a component writes its output to (JSBSim: ``fcs/<name>`` unless the name is a path)."""
    n = name.strip()
    if "/" in n:
        return _norm(n)[0]
    return "fcs/" + re.sub(r"\s+", "-", n.lower())


def _num(el, tag, default=None):
    """The number in child ``tag`` of ``el``; None when absent, NaN when not a number (a property)."""
    c = el.find(tag)
    if c is None or c.text is None:
        return default
    try:
        return float(c.text.strip())
    except ValueError:
        return math.nan


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except (TypeError, ValueError):
        return False


@dataclass
class _Component:
    tag: str
    prop: str
    inputs: list  # (property, sign)
    outputs: list
    el: ET.Element


def _components(el: ET.Element) -> list:
    """Every FCS component inside ``el`` (any element with a ``name`` inside a ``<channel>``), in order."""
    out = []
    for ch in el.iter("channel"):
        for c in ch:
            name = c.get("name")
            if not name or not isinstance(c.tag, str):
                continue
            inputs = [_norm(i.text) for i in c.findall("input") if i.text and i.text.strip()]
            for f in c.iter("function"):
                for p in f.iter():
                    if p.tag in ("property", "p") and p.text and p.text.strip():
                        inputs.append(_norm(p.text))
            for t in list(c.iter("default")) + list(c.iter("test")):
                v = t.get("value")
                if v and not _is_number(v):
                    inputs.append(_norm(v))
            outputs = [_norm(o.text)[0] for o in c.findall("output") if o.text and o.text.strip()]
            out.append(_Component(c.tag, _component_property(name), inputs, outputs, c))
    return out


def _clip(el, v):
    cl = el.find("clipto")
    if cl is None:
        return v
    lo, hi = _num(cl, "min"), _num(cl, "max")
    if (lo is not None and math.isnan(lo)) or (hi is not None and math.isnan(hi)):
        return math.nan
    if lo is not None:
        v = max(v, lo)
    if hi is not None:
        v = min(v, hi)
    return v


def _evaluate(comp: _Component, values: dict) -> float:
    """The steady output of one component with its inputs from ``values`` (missing: 0); NaN if unknown."""
    el, tag = comp.el, comp.tag

    def val(i):
        prop, sign = comp.inputs[i]
        return sign * values.get(prop, 0.0)

    if not comp.inputs:
        return math.nan
    if tag == "summer":
        v = sum(val(i) for i in range(len(comp.inputs))) + (_num(el, "bias", 0.0))
    elif tag in ("pure_gain", "aerosurface_scale"):
        x, gain = val(0), _num(el, "gain", 1.0)
        if tag == "pure_gain":
            v = gain * x
        else:
            dom, rng = el.find("domain"), el.find("range")
            in_lo, in_hi = (_num(dom, "min", -1.0), _num(dom, "max", 1.0)) if dom is not None else (-1.0, 1.0)
            out_lo, out_hi = (_num(rng, "min", -1.0), _num(rng, "max", 1.0)) if rng is not None else (-1.0, 1.0)
            zero_centered = (el.findtext("zero_centered") or "true").strip().lower() not in ("false", "0")
            try:
                if zero_centered:
                    v = 0.0 if x == 0 else (x / in_hi * out_hi if x > 0 else x / in_lo * out_lo)
                else:
                    v = out_lo + (x - in_lo) / (in_hi - in_lo) * (out_hi - out_lo)
            except ZeroDivisionError:
                return math.nan
            v *= gain
    elif tag in ("actuator", "lag_filter", "sensor"):
        v = val(0) + (_num(el, "bias", 0.0) if tag == "actuator" else 0.0)
    elif tag == "lead_lag_filter":
        c2, c4 = _num(el, "c2", 1.0), _num(el, "c4", 1.0)
        if c4 == 0:
            return math.nan
        v = val(0) * c2 / c4
    elif tag == "deadband":
        w, gain, x = _num(el, "width", 0.0), _num(el, "gain", 1.0), val(0)
        v = gain * (0.0 if abs(x) < w / 2 else x - math.copysign(w / 2, x))
    else:  # switch, fcs_function, pid, integrator, kinematic, scheduled_gain, ...: not evaluated statically
        return math.nan
    return _clip(el, v)


def _run_fcs(components, inputs: dict) -> dict:
    """Property values after one pass, in order, of the components downstream of ``inputs``.

    Every other property (autopilot outputs, trims, sensors) is 0: the chain from the command is
    evaluated with the rest of the FCS at rest.
    """
    values = dict(inputs)
    live = set(inputs)
    for c in components:
        if not any(p in live for p, _ in c.inputs):
            continue
        live.update([c.prop] + c.outputs)
        v = _evaluate(c, values)
        values[c.prop] = v
        for o in c.outputs:
            values[o] = v
    return values


def _downstream(components, start: str) -> list:
    """Position properties reached from ``start`` along the component chains (stopping at each position)."""
    found, seen, frontier = [], {start}, [start]
    while frontier:
        nxt = []
        for prop in frontier:
            for c in components:
                if any(p == prop for p, _ in c.inputs):
                    for o in [c.prop] + c.outputs:
                        if o in seen:
                            continue
                        seen.add(o)
                        if _POSITION.search(o) and "cmd" not in o:
                            found.append(o)
                        else:
                            nxt.append(o)
        frontier = nxt
    return found


def _deg_domain(components, position: str):
    """Limits (rad) of a position from a component that normalises its ``-pos-deg`` (the ``<domain>``)."""
    deg = re.sub(r"-pos-rad$", "-pos-deg", position)
    for c in components:
        if any(p == deg for p, _ in c.inputs) and c.el.find("domain") is not None:
            lo, hi = _num(c.el.find("domain"), "min"), _num(c.el.find("domain"), "max")
            if lo is not None and hi is not None and math.isfinite(lo) and math.isfinite(hi) and lo < hi:
                return math.radians(lo), math.radians(hi)
    return None


def _surface(components, name: str, cmd: str) -> ImportedActuator | None:
    positions = _downstream(components, cmd)
    if not positions:
        return None
    rad = [p for p in positions if p.endswith("-pos-rad") or re.search(r"-pos-rad\[\d+\]$", p)]
    positions = rad or positions
    ends = [_run_fcs(components, {cmd: c}) for c in (-1.0, 0.0, 1.0)]
    lo_v = [ends[0].get(p, math.nan) for p in positions]
    hi_v = [ends[2].get(p, math.nan) for p in positions]
    known = all(math.isfinite(a) and math.isfinite(b) and a != b for a, b in zip(lo_v, hi_v))
    if known:
        signs = tuple(1.0 if b > a else -1.0 for a, b in zip(lo_v, hi_v))
        u_lo = sum(s * a for s, a in zip(signs, lo_v)) / len(positions)
        u_hi = sum(s * b for s, b in zip(signs, hi_v)) / len(positions)
        src = "FCS components (clipto, range, gain, bias) evaluated at command -1 and +1"
    else:
        signs = tuple(-1.0 if "right" in p else 1.0 for p in positions) if name == "aileron" and len(positions) > 1 \
            else tuple(1.0 for _ in positions)
        doms = [_deg_domain(components, p) for p in positions]
        if all(d is not None for d in doms):
            u_lo = sum(min(s * d[0], s * d[1]) for s, d in zip(signs, doms)) / len(positions)
            u_hi = sum(max(s * d[0], s * d[1]) for s, d in zip(signs, doms)) / len(positions)
            src = "the -pos-deg normaliser's <domain> (the chain holds a component not evaluated statically)"
        else:
            u_lo, u_hi = -_DEFAULT_LIMIT_RAD, _DEFAULT_LIMIT_RAD
            src = "default +/-20 deg (the chain holds a component not evaluated statically): check and edit"
    lo, hi = min(u_lo, u_hi), max(u_lo, u_hi)
    return ImportedActuator(name, "surface", cmd, tuple(positions), signs, lo, hi, src)


def _engine(components, name: str, cmd: str, index: int, n: int) -> ImportedActuator:
    positions = _downstream(components, cmd) + (_downstream(components, f"{cmd}[0]") if n == 1 else [])
    positions = [p for p in positions if "throttle" in p] or positions
    if not positions:
        pos = "fcs/throttle-pos-norm" if n == 1 else f"fcs/throttle-pos-norm[{index}]"
        return ImportedActuator(name, "engine", cmd, (pos,), (1.0,), 0.0, 1.0,
                                "JSBSim's own throttle pass-through (command = position, 0..1)")
    ends = [_run_fcs(components, {cmd: c}) for c in (0.0, 1.0)]
    vals = [(ends[0].get(p, math.nan), ends[1].get(p, math.nan)) for p in positions]
    if all(math.isfinite(a) and math.isfinite(b) for a, b in vals):
        lo = sum(a for a, _ in vals) / len(vals)
        hi = sum(b for _, b in vals) / len(vals)
        return ImportedActuator(name, "engine", cmd, tuple(positions), tuple(1.0 for _ in positions),
                                max(0.0, min(lo, hi)), min(1.0, max(lo, hi)), "FCS components evaluated at 0 and 1")
    return ImportedActuator(name, "engine", cmd, tuple(positions), tuple(1.0 for _ in positions), 0.0, 1.0,
                            "default 0..1 (the chain holds a component not evaluated statically)")


def find_actuators(xml_path, roots=None) -> FoundModel:
    """Parse a JSBSim model and find its actuators and the files it needs.

    Parameters
    ----------
    xml_path : str or Path
        The model's XML file (``<model>/<model>.xml``).
    roots : list of Path, optional
        JSBSim roots to look for engine and systems files in (default: the wheel's).

    Raises
    ------
    UserInputError
        Not a JSBSim model, a file it names is missing, or no recognisable flight control system.
    """
    xml_path = Path(xml_path)
    roots = list(roots) if roots is not None else [jsbsim_data_root()]
    model = xml_path.stem
    where = f"JSBSim model {model!r} ({xml_path})"
    doc = _parse(xml_path, where)
    if doc.tag != "fdm_config":
        raise UserInputError(f"{where}: not a JSBSim aircraft model (root element <{doc.tag}>, not <fdm_config>); "
                             "give the aircraft's main XML file")
    adir = xml_path.parent
    files: dict = {}
    fcs_trees = []
    for tag, sub, extra in (("system", "systems", "Systems"), ("autopilot", "systems", "Systems"),
                            ("flight_control", "systems", "Systems")):
        for el in doc.findall(tag):
            fname = el.get("file")
            if fname:
                src = _find_file(fname, adir, roots, sub, extra)
                if src is None:
                    raise UserInputError(f"{where}: <{tag} file=\"{fname}\"> names a file found neither in {adir} "
                                         f"nor in {', '.join(str(Path(r) / sub) for r in roots)}; give --root DIR")
                if adir not in src.parents:
                    files[f"{sub}/{src.name}"] = src
                fcs_trees.append(_parse(src, f"{where}: {tag} file {src}"))
            fcs_trees.append(el)
    prop_el = doc.find("propulsion")
    engines = prop_el.findall("engine") if prop_el is not None else []
    for el in engines:
        for part in [el] + el.findall("thruster"):
            fname = part.get("file")
            if not fname:
                continue
            src = _find_file(fname, adir, roots, "engine", "Engines")
            if src is None:
                raise UserInputError(f"{where}: <{part.tag} file=\"{fname}\"> names a file found neither in {adir} "
                                     f"nor in {', '.join(str(Path(r) / 'engine') for r in roots)}; give --root DIR")
            if adir not in src.parents:
                files[f"engine/{src.name}"] = src
    components = [c for t in fcs_trees for c in _components(t)]
    actuators = []
    n = len(engines)
    for i in range(n):
        cmd = "fcs/throttle-cmd-norm" if n == 1 else f"fcs/throttle-cmd-norm[{i}]"
        actuators.append(_engine(components, "throttle" if n == 1 else f"throttle_{i + 1}", cmd, i, n))
    surfaces = [s for s in (_surface(components, nm, c) for nm, c in SURFACE_COMMANDS.items()) if s is not None]
    if not surfaces:
        missing = ", ".join(SURFACE_COMMANDS.values())
        what = "has no <flight_control> or <system> components" if not components else \
            f"has {len(components)} FCS components, but none of {missing} drives a -pos-rad or -pos-norm property"
        raise UserInputError(f"{where}: no recognisable flight control system: the model {what}; import a model "
                             "whose FCS maps the standard commands onto surface positions (e.g. c172x)")
    actuators += surfaces
    aero = doc.find("aerodynamics")
    aero_text = ET.tostring(aero, encoding="unicode") if aero is not None else ""
    in_aero = {p: bool(re.search(re.escape(p) + r"(?![\w-])", aero_text)) for a in surfaces for p in a.positions}
    return FoundModel(model, xml_path, actuators, files, n, in_aero)


def _toml_value(v) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(round(v, 9))
    return str(v)


def _toml_text(name: str, description: str, jsb: dict, actuators) -> str:
    lines = ["# imported by `uav-fdi aircraft import-jsbsim`; keys: see uav_fdi.aircraft.jsbsim_import", "",
             f"name = {_toml_value(name)}", f"description = {_toml_value(description)}", "", "[jsbsim]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in jsb.items()]
    for a in actuators:
        lines += ["", "[[actuator]]", f"name = {_toml_value(a.name)}", f"kind = {_toml_value(a.kind)}",
                  f"command = {_toml_value(a.command)}", f"positions = {_toml_value(list(a.positions))}",
                  f"position_signs = {_toml_value([int(s) for s in a.position_signs])}"]
        if a.kind == "surface":
            lines += [f"min_deg = {_toml_value(math.degrees(a.min))}", f"max_deg = {_toml_value(math.degrees(a.max))}"]
        else:
            lines += [f"min = {_toml_value(float(a.min))}", f"max = {_toml_value(float(a.max))}"]
        lines.append(f"limits_from = {_toml_value(a.limits_from)}")
        if a.mirror:
            lines.append(f"mirror = {_toml_value(a.mirror)}")
    return "\n".join(lines) + "\n"


def import_jsbsim_model(model, out, root=None) -> dict:
    """Import a stock JSBSim model into the aircraft folder ``out``.

    Parameters
    ----------
    model : str or Path
        A model name in JSBSim's ``aircraft/`` folder (the wheel's, or ``root``'s), or a model folder or XML.
    out : str or Path
        The new aircraft folder (must not exist, or be empty).
    root : str or Path, optional
        The JSBSim root folder to look the model (and its engine and systems files) up in.

    Returns
    -------
    dict
        ``aircraft_toml``, ``folder``, ``model``, ``source``, ``engines``, ``actuators`` (one dict each:
        name, kind, command, positions, position_signs, min/max (rad or fraction), min_deg/max_deg for
        surfaces, limits_from), ``copied`` (files under ``out``), ``positions_in_aerodynamics``.

    Raises
    ------
    UserInputError
        Bad model, no recognisable FCS, ``out`` not empty.
    """
    xml, roots = resolve_model(model, root)
    found = find_actuators(xml, roots)
    safe_name(found.model, f"MODEL {model}: model name", max_len=MAX_NAME_LEN)
    out = Path(out).expanduser()
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise UserInputError(f"--out: {out} exists and is not an empty folder; give a new folder")
    dest_root = out / "jsbsim"
    dest_ac = dest_root / "aircraft" / found.model
    try:
        out.mkdir(parents=True, exist_ok=True)
        shutil.copytree(xml.parent, dest_ac, ignore=shutil.ignore_patterns("__pycache__"))
        if xml.name != f"{found.model}.xml":  # pragma: no cover - stem is the model name by construction
            shutil.copy2(xml, dest_ac / f"{found.model}.xml")
        for rel, src in sorted(found.files.items()):
            (dest_root / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest_root / rel)
    except OSError as exc:
        raise UserInputError(f"--out: cannot write into {out} ({exc.strerror or exc}); choose another folder") from None
    rel_model = (dest_ac / f"{found.model}.xml").relative_to(out).as_posix()
    desc = f"JSBSim model {found.model} imported from {xml}"
    jsb = {"model": found.model, "path": rel_model, "source": str(xml)}
    toml_path = out / "aircraft.toml"
    toml_path.write_text(_toml_text(found.model, desc, jsb, found.actuators))
    load_imported_aircraft(out)  # what was written reads back
    copied = sorted(p.relative_to(out).as_posix() for p in dest_root.rglob("*") if p.is_file())
    acts = []
    for a in found.actuators:
        d = {"name": a.name, "kind": a.kind, "command": a.command, "positions": list(a.positions),
             "position_signs": list(a.position_signs), "min": a.min, "max": a.max, "limits_from": a.limits_from}
        if a.kind == "surface":
            d.update(min_deg=math.degrees(a.min), max_deg=math.degrees(a.max))
        acts.append(d)
    return {"aircraft_toml": str(toml_path), "folder": str(out.resolve()), "model": found.model, "source": str(xml),
            "engines": found.engines, "actuators": acts, "copied": copied,
            "positions_in_aerodynamics": found.positions_in_aero}


def _read_doc(folder: Path) -> tuple[Path, dict]:
    path = folder / "aircraft.toml"
    text = read_text(path, "aircraft", what="aircraft.toml")
    try:
        return path, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserInputError(f"{path}: malformed TOML ({exc}); fix the syntax at that line") from None


def is_imported_aircraft(folder) -> bool:
    """Whether the aircraft folder's ``aircraft.toml`` is an imported JSBSim model (``[jsbsim]``/``[[actuator]]``).

    Parameters
    ----------
    folder : str or Path
        An aircraft folder.
    """
    path = Path(folder) / "aircraft.toml"
    if not path.is_file():
        return False
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False  # the six-actuator loader reports the problem
    return "jsbsim" in doc or "actuator" in doc


def _actuator(t, i: int, path: Path) -> ImportedActuator:
    where = f"{path}: [[actuator]] #{i + 1}"
    if not isinstance(t, dict):
        raise UserInputError(f"{where}: not a table")
    known_keys(t, ("name", "kind", "command", "positions", "position_signs", "min_deg", "max_deg", "min", "max",
                   "limits_from", "mirror"), "actuator", prefix=f"{where}: ")
    for k in ("name", "kind", "command", "positions"):
        if k not in t:
            raise UserInputError(f"{where}: `{k}` missing; add it (see uav_fdi.aircraft.jsbsim_import)")
    name = t["name"]
    safe_name(name, f"{where}.name")
    kind = t["kind"]
    if kind not in ("engine", "surface"):
        raise UserInputError(f"{where}.kind: {kind!r}; write kind = \"engine\" or kind = \"surface\"")
    cmd = t["command"]
    if not isinstance(cmd, str) or not cmd.startswith("fcs/"):
        raise UserInputError(f"{where}.command: {cmd!r} is not a JSBSim fcs/ property; e.g. \"fcs/elevator-cmd-norm\"")
    pos = t["positions"]
    if not isinstance(pos, list) or not pos or not all(isinstance(p, str) and p for p in pos):
        raise UserInputError(f"{where}.positions: expected a non-empty list of property names, got {pos!r}")
    signs = t.get("position_signs", [1] * len(pos))
    if not isinstance(signs, list) or len(signs) != len(pos) or any(s not in (1, -1) for s in signs):
        raise UserInputError(f"{where}.position_signs: expected one 1 or -1 per position ({len(pos)}), got {signs!r}")
    if kind == "surface":
        for k in ("min", "max"):
            if k in t:
                raise UserInputError(f"{where}.{k}: a surface's limits are in degrees: write {k}_deg")
        lo_deg = number(t.get("min_deg"), f"{where}.min_deg", lo=-90.0, hi=90.0, unit="deg",
                        fix="a surface deflects at most 90 deg")
        hi_deg = number(t.get("max_deg"), f"{where}.max_deg", lo=-90.0, hi=90.0, unit="deg",
                        fix="a surface deflects at most 90 deg")
        lo, hi = math.radians(lo_deg), math.radians(hi_deg)
    else:
        for k in ("min_deg", "max_deg"):
            if k in t:
                raise UserInputError(f"{where}.{k}: an engine's limits are a fraction: write {k[:3]} (0..1)")
        lo = number(t.get("min", 0.0), f"{where}.min", lo=0.0, hi=1.0, fix="the throttle is a fraction 0..1")
        hi = number(t.get("max", 1.0), f"{where}.max", lo=0.0, hi=1.0, fix="the throttle is a fraction 0..1")
    if not lo < hi:
        raise UserInputError(f"{where}: min must be below max (got {lo} >= {hi})")
    mirror = t.get("mirror")
    return ImportedActuator(name, kind, cmd, tuple(pos), tuple(float(s) for s in signs), lo, hi,
                            str(t.get("limits_from", "")), mirror)


def load_imported_aircraft(folder) -> ImportedAircraft:
    """Read and check the ``aircraft.toml`` of an imported JSBSim model.

    Parameters
    ----------
    folder : str or Path
        The aircraft folder (written by :func:`import_jsbsim_model`).

    Raises
    ------
    UserInputError
        A missing or ill-typed key, or the copied model is gone; the message names the key.
    """
    folder = Path(folder).expanduser().resolve()
    path, doc = _read_doc(folder)
    known_keys(doc, ("name", "description", "jsbsim", "actuator"), "", prefix=f"{path}: ")
    name = doc.get("name")
    if not isinstance(name, str) or not name:
        raise UserInputError(f"{path}: `name` missing or not a string; add name = \"{folder.name}\"")
    safe_name(name, f"{path}: name", max_len=MAX_NAME_LEN)
    jsb = doc.get("jsbsim")
    if not isinstance(jsb, dict):
        raise UserInputError(f"{path}: [jsbsim] table missing; add model = \"...\" and path = \"jsbsim/aircraft/"
                             "<model>/<model>.xml\"")
    known_keys(jsb, ("model", "path", "source"), "jsbsim", prefix=f"{path}: ")
    model, rel = jsb.get("model"), jsb.get("path")
    if not isinstance(model, str) or not model:
        raise UserInputError(f"{path}: [jsbsim].model missing; add the JSBSim model's name")
    if not isinstance(rel, str) or not rel:
        raise UserInputError(f"{path}: [jsbsim].path missing; add path = \"jsbsim/aircraft/{model}/{model}.xml\"")
    mp = (folder / rel).resolve()
    if folder not in mp.parents or mp.name != f"{model}.xml" or mp.parent.name != model \
            or mp.parents[1].name != "aircraft":
        raise UserInputError(f"{path}: [jsbsim].path {rel!r} must be <root>/aircraft/{model}/{model}.xml inside "
                             f"{folder}; import the model again with `uav-fdi aircraft import-jsbsim`")
    if not mp.is_file():
        raise UserInputError(f"{path}: [jsbsim].path {rel!r}: {mp} does not exist; import the model again with "
                             f"`uav-fdi aircraft import-jsbsim {model} --out DIR`")
    tables = doc.get("actuator")
    if not isinstance(tables, list) or not tables:
        raise UserInputError(f"{path}: no [[actuator]] tables; an imported model needs at least one actuator")
    acts = tuple(_actuator(t, i, path) for i, t in enumerate(tables))
    names = [a.name for a in acts]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise UserInputError(f"{path}: actuator name(s) {', '.join(dup)} appear more than once; names must differ")
    cmds = [a.command for a in acts]
    dupc = sorted({c for c in cmds if cmds.count(c) > 1})
    if dupc:
        raise UserInputError(f"{path}: command(s) {', '.join(dupc)} drive more than one actuator; one command each")
    for a in acts:
        if a.mirror is None:
            continue
        if a.mirror not in names or a.mirror == a.name:
            raise UserInputError(f"{path}: actuator {a.name}: mirror {a.mirror!r} is not another actuator; name one "
                                 f"of {', '.join(n for n in names if n != a.name)}, or remove the key")
        if acts[names.index(a.mirror)].mirror != a.name:
            raise UserInputError(f"{path}: actuator {a.mirror}: {a.name} names it as its mirror, so it must name "
                                 f"{a.name}: add mirror = \"{a.name}\" there")
    return ImportedAircraft(name, str(doc.get("description", "")), folder, model, mp, acts)
