"""Aircraft parameter files: loading and validation.

An aircraft lives in ``aircraft/<name>/aircraft.toml``.  This module reads that
file into an :class:`AircraftParams` and checks every field at the boundary, so
that the dynamics back-ends can trust what they get.

Example
-------
>>> from uav_fdi.aircraft.params import load_aircraft
>>> ac = load_aircraft("aerosonde")
>>> ac.mass_kg
11.0
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from uav_fdi.errors import UserInputError
from uav_fdi.validation import MAX_NAME_LEN, inside, known_keys, number, read_text, safe_name

__all__ = [
    "ACTUATOR_NAMES",
    "SURFACE_NAMES",
    "ACTUATOR_KINDS",
    "ActuatorLimits",
    "AircraftParams",
    "aircraft_root",
    "aircraft_dir",
    "resolve_aircraft",
    "load_aircraft",
    "DEFAULT_AIRCRAFT",
]

#: The six actuators, in the order of the input vector U.
ACTUATOR_NAMES = (
    "throttle",
    "aileron_right",
    "aileron_left",
    "elevator_right",
    "elevator_left",
    "rudder",
)
#: The five control surfaces (all actuators but the throttle).
SURFACE_NAMES = ACTUATOR_NAMES[1:]
#: What an actuator is (``[actuators.<name>] kind``): an engine's thrust or a surface's deflection.
ACTUATOR_KINDS = ("engine", "surface")

DEFAULT_AIRCRAFT = "aerosonde"

_AERO_KEYS = (
    "CL0 CL_alpha CL_q CD_q CD_p Cm0 Cm_alpha Cm_q stall_blend_M stall_alpha0_rad "
    "CY0 CY_beta CY_p CY_r Cl0 Cl_beta Cl_p Cl_r Cn0 Cn_beta Cn_p Cn_r"
).split()
_CONTROL_KEYS = (
    "CL_delta_e CD_delta_e Cm_delta_e CY_delta_a Cl_delta_a Cn_delta_a "
    "CY_delta_r Cl_delta_r Cn_delta_r"
).split()


@dataclass(frozen=True)
class ActuatorLimits:
    """Position limits, rate limit and first-order lag of one actuator (SI).

    Parameters
    ----------
    name : str
        The actuator (one of :data:`ACTUATOR_NAMES`).
    min, max : float
        Position limits: throttle fraction 0..1, surfaces in rad.
    rate_limit : float
        Largest rate of travel, per second (fraction/s or rad/s).
    time_constant_s : float
        Time constant of the first-order servo lag, s.
    kind : str
        ``"engine"`` or ``"surface"`` (:data:`ACTUATOR_KINDS`).
    mirror : str or None
        The actuator's mirror image across the aircraft's plane of symmetry, where it has one (one half of a
        split surface): the pair whose passive signatures nearly coincide, which active isolation separates.
    """

    name: str
    min: float
    max: float
    rate_limit: float
    time_constant_s: float
    kind: str = "surface"
    mirror: str | None = None


@dataclass(frozen=True)
class AircraftParams:
    """Everything the dynamics back-ends need about one aircraft, in SI units.

    Parameters
    ----------
    name : str
        The aircraft's name (its folder under ``aircraft/``).
    description : str
        One line about the aircraft.
    folder : Path
        The folder holding its ``aircraft.toml``.
    mass_kg : float
        Mass, kg.
    inertia_kgm2 : ndarray (3, 3)
        Body inertia matrix, kg m^2.
    wing_area_m2, wing_span_m, mean_chord_m : float
        Reference area, span and mean aerodynamic chord.
    oswald_efficiency : float
        Oswald span efficiency of the induced drag.
    wing_ac_aft_of_cg_m : float
        Distance of the wing's aerodynamic centre behind the centre of gravity, m.
    aero : dict
        The aerodynamic coefficients of ``aircraft.toml`` (``[aero]``).
    published_controls : dict
        The published control derivatives (per rad) the per-surface ones are derived from.
    aileron_y_centroid_m, elevator_y_centroid_m : float
        Spanwise centroid of one aileron and of one elevator half, m.
    aileron_lift_centre_aft_of_ac_m : float
        Distance of an aileron's lift centre behind the wing's aerodynamic centre, m.
    max_thrust_N : float
        Static thrust at full throttle, N.
    actuators : tuple of ActuatorLimits
        The six actuators, in the order of :data:`ACTUATOR_NAMES`.
    raw : dict
        The parsed ``aircraft.toml`` document.
    """

    name: str
    description: str
    folder: Path
    mass_kg: float
    inertia_kgm2: np.ndarray  # 3x3 body inertia matrix
    wing_area_m2: float
    wing_span_m: float
    mean_chord_m: float
    oswald_efficiency: float
    wing_ac_aft_of_cg_m: float
    aero: dict
    published_controls: dict
    aileron_y_centroid_m: float
    aileron_lift_centre_aft_of_ac_m: float
    elevator_y_centroid_m: float
    max_thrust_N: float
    actuators: tuple[ActuatorLimits, ...]
    raw: dict = field(repr=False, default_factory=dict)

    @property
    def aspect_ratio(self) -> float:
        return self.wing_span_m**2 / self.wing_area_m2

    @property
    def u_min(self) -> np.ndarray:
        return np.array([a.min for a in self.actuators])

    @property
    def u_max(self) -> np.ndarray:
        return np.array([a.max for a in self.actuators])

    @property
    def rate_limits(self) -> np.ndarray:
        return np.array([a.rate_limit for a in self.actuators])

    @property
    def time_constants_s(self) -> np.ndarray:
        return np.array([a.time_constant_s for a in self.actuators])

    @property
    def digest(self) -> str:
        """A fingerprint of the aircraft's physics (``aircraft.toml`` parsed; name, description and the actuators'
        ``kind`` and ``mirror`` left out).

        A calibration records it (``fdi.toml`` ``[calibration] aircraft_digest``): thresholds measured on one
        airframe are not taken for another's, a copy edited since or the folder of another aircraft.
        """
        import hashlib
        import json

        data = {k: v for k, v in self.raw.items() if k not in ("name", "description")}
        if isinstance(data.get("actuators"), dict):  # what an actuator is called and mirrors is no physics
            data["actuators"] = {a: {k: v for k, v in t.items() if k not in ("kind", "mirror")}
                                 for a, t in data["actuators"].items() if isinstance(t, dict)}
        return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]

    @property
    def actuator_names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.actuators)

    def mirrored_partners(self, among=None) -> dict:
        """Index -> index of each actuator's declared mirror (``mirror`` in ``aircraft.toml``), both in ``among``.

        Parameters
        ----------
        among : sequence of int, optional
            The actuators considered (default: all).

        Examples
        --------
        >>> ac = load_aircraft("aerosonde")
        >>> ac.mirrored_partners()
        {1: 2, 2: 1, 3: 4, 4: 3}
        >>> ac.mirrored_partners(among=(0, 1, 2, 5))
        {1: 2, 2: 1}
        """
        names = self.actuator_names
        among = set(range(len(names)) if among is None else (int(j) for j in among))
        return {j: names.index(a.mirror) for j, a in enumerate(self.actuators)
                if a.mirror is not None and j in among and names.index(a.mirror) in among}


def aircraft_root() -> Path:
    """The default aircraft search folder.

    ``$UAV_FDI_AIRCRAFT_PATH`` if set; else the repository's ``aircraft/``
    folder when running from a checkout; else the copy installed with the
    package (``uav_fdi/aircraft_data``).
    """
    env = os.environ.get("UAV_FDI_AIRCRAFT_PATH")
    if env:
        return Path(env)
    repo = Path(__file__).resolve().parents[2] / "aircraft"
    if (repo / DEFAULT_AIRCRAFT / "aircraft.toml").is_file():
        return repo
    return Path(__file__).resolve().parents[1] / "aircraft_data"


def aircraft_dir(name_or_path: str | Path) -> Path:
    """Resolve an aircraft name (folder under ``aircraft/``) or a folder path.

    Parameters
    ----------
    name_or_path : str or Path
        An aircraft name (a folder under ``aircraft/``) or the path of an aircraft folder.
    """
    p = Path(name_or_path)
    if p.is_dir():
        return p.resolve()
    root = aircraft_root()
    candidate = root / str(name_or_path)
    if candidate.is_dir():
        return inside(root, str(name_or_path), "aircraft")
    raise UserInputError(
        f"aircraft: no aircraft folder {str(name_or_path)!r} (looked for {p} and {candidate}); "
        f"pass the name of a folder under {aircraft_root()} (e.g. {DEFAULT_AIRCRAFT!r}) or a path "
        "to a folder that holds aircraft.toml"
    )


def _is_bare_name(text: str) -> bool:
    """A folder name under the aircraft root, not a path (no separator, no ``.``/``~`` start)."""
    return bool(text) and not any(c in text for c in "/\\") and not text.startswith((".", "~"))


def resolve_aircraft(value: str | Path, where: str = "--aircraft", base: str | Path | None = None) -> str:
    """An aircraft option or key as the name of a folder under the aircraft root, or as an absolute path.

    A bare name (no path separator) that is a folder under :func:`aircraft_root` stays a name; anything
    else is a path, read from ``base`` when relative (default: the current folder) and returned absolute
    (or as the name, when it is a folder directly under the aircraft root).

    Parameters
    ----------
    value : str or Path
        What the user gave: ``"aerosonde"`` or ``"../my-plane"``.
    where : str
        The option or key, for the message (e.g. ``"--aircraft"``, ``"scenario s.toml: aircraft"``).
    base : str or Path, optional
        The folder relative paths are read from (a scenario's folder); default the current folder.

    Returns
    -------
    str
        The name, or the absolute path of the folder.

    Raises
    ------
    UserInputError
        Neither a folder under the aircraft root nor an existing folder; the message names ``where``.
    """
    text = str(value)
    root = aircraft_root()
    if not text.strip():
        raise UserInputError(f"{where}: empty; give an aircraft name (a folder under {root}, e.g. "
                             f"{DEFAULT_AIRCRAFT!r}) or the path of a folder that holds aircraft.toml")
    if _is_bare_name(text) and (root / text).is_dir():
        return text
    p = Path(text).expanduser()
    if not p.is_absolute():
        p = Path(os.path.normpath(Path(base if base is not None else Path.cwd()) / p))
    if p.is_dir():
        p = p.resolve()
        if root.is_dir() and p.parent == root.resolve():  # aircraft/aerosonde is the name aerosonde
            return p.name
        return str(p)
    from_where = f" (relative paths are read from {base})" if base is not None else ""
    raise UserInputError(
        f"{where}: no aircraft folder {text!r}: neither a folder under {root} nor the folder {p}{from_where}; "
        f"give the name of a folder under {root} (e.g. {DEFAULT_AIRCRAFT!r}) or the path of a folder that holds "
        "aircraft.toml"
    )


#: Upper bounds of the aircraft file's numbers (a small fixed-wing UAV; anything above is a typo).
_LIMITS = {
    "mass_kg": 1e4, "Jx_kgm2": 1e5, "Jy_kgm2": 1e5, "Jz_kgm2": 1e5, "wing_area_m2": 1e3, "wing_span_m": 100.0,
    "mean_chord_m": 20.0, "oswald_efficiency": 1.0, "max_thrust_N": 1e5, "y_centroid_m": 50.0,
    "rate_limit_deg_s": 1e4, "rate_limit_per_s": 1e3, "time_constant_s": 10.0,
}
#: Bound on the magnitude of every other number (aerodynamic coefficients, offsets).
_MAX_MAGNITUDE = 1e4


def _number(table: dict, key: str, where: str, *, positive=False, nonneg=False) -> float:
    if key not in table:
        raise UserInputError(f"{where}.{key}: missing; add `{key} = <number>` to [{where}]")
    hi = _LIMITS.get(key, _MAX_MAGNITUDE)
    lo = 0.0 if (positive or nonneg) else -_MAX_MAGNITUDE
    return number(table[key], f"{where}.{key}", lo=lo, lo_open=positive, hi=hi,
                  fix="correct the value in aircraft.toml")


def _table(doc: dict, key: str, where: str = "") -> dict:
    full = f"{where}.{key}" if where else key
    t = doc.get(key)
    if not isinstance(t, dict):
        raise UserInputError(f"[{full}]: missing table; the aircraft file needs a [{full}] section")
    return t


def _check_unknown(table: dict, allowed, where: str) -> None:
    known_keys(table, sorted(allowed), where)


def _mirror_by_name(name: str) -> str | None:
    """``x_left`` for ``x_right`` and back, among :data:`ACTUATOR_NAMES` (an aircraft file that declares no mirror)."""
    for a, b in (("_right", "_left"), ("_left", "_right")):
        if name.endswith(a) and name[:-len(a)] + b in ACTUATOR_NAMES:
            return name[:-len(a)] + b
    return None


def _actuator(tables: dict, name: str) -> ActuatorLimits:
    where = f"actuators.{name}"
    if name not in tables:
        raise UserInputError(f"[{where}]: missing; every one of {', '.join(ACTUATOR_NAMES)} needs a table")
    t = tables[name]
    kind = t.get("kind", "engine" if name == "throttle" else "surface")
    if kind != ("engine" if name == "throttle" else "surface"):
        raise UserInputError(f"[{where}].kind: {kind!r} is not this actuator's kind; the {name} is "
                             f"{'an engine' if name == 'throttle' else 'a surface'}: remove the key or write "
                             f"kind = \"{'engine' if name == 'throttle' else 'surface'}\"")
    mirror = t.get("mirror")
    if mirror is not None and (not isinstance(mirror, str) or mirror not in ACTUATOR_NAMES or mirror == name):
        raise UserInputError(f"[{where}].mirror: {mirror!r} is not another actuator of this aircraft; name one of "
                             f"{', '.join(a for a in ACTUATOR_NAMES if a != name)}, or remove the key")
    t = {k: v for k, v in t.items() if k not in ("kind", "mirror")}
    if name == "throttle":
        _check_unknown(t, {"min", "max", "rate_limit_per_s", "time_constant_s"}, where)
        lo = number(t.get("min"), f"{where}.min", lo=0.0, hi=1.0, fix="the throttle is a fraction 0..1") \
            if "min" in t else _number(t, "min", where)
        hi = number(t.get("max"), f"{where}.max", lo=0.0, hi=1.0, fix="the throttle is a fraction 0..1") \
            if "max" in t else _number(t, "max", where)
        rate = _number(t, "rate_limit_per_s", where, positive=True)
    else:
        _check_unknown(t, {"min_deg", "max_deg", "rate_limit_deg_s", "time_constant_s"}, where)
        for k in ("min_deg", "max_deg"):
            if k in t:
                number(t[k], f"{where}.{k}", lo=-90.0, hi=90.0, unit="deg", fix="a surface deflects at most 90 deg")
        lo = math.radians(_number(t, "min_deg", where))
        hi = math.radians(_number(t, "max_deg", where))
        rate = math.radians(_number(t, "rate_limit_deg_s", where, positive=True))
    if not lo < hi:
        raise UserInputError(f"[{where}]: min must be below max (got {lo} >= {hi})")
    tau = _number(t, "time_constant_s", where, positive=True)
    return ActuatorLimits(name, lo, hi, rate, tau, kind=kind, mirror=mirror)


def load_aircraft(name_or_path: str | Path = DEFAULT_AIRCRAFT) -> AircraftParams:
    """Load and validate ``aircraft.toml`` from an aircraft folder.

    Parameters
    ----------
    name_or_path : str or Path
        Folder name under the repository's ``aircraft/`` folder, or a path to a
        folder holding ``aircraft.toml``.

    Raises
    ------
    UserInputError
        Missing folder or file, TOML syntax error, missing or ill-typed field;
        the message names the field.
    """
    folder = aircraft_dir(name_or_path)
    path = folder / "aircraft.toml"
    if not path.exists():
        raise UserInputError(f"aircraft: {path} does not exist; every aircraft folder needs an aircraft.toml")
    text = read_text(path, "aircraft", what="aircraft.toml")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserInputError(f"{path}: malformed TOML ({exc}); fix the syntax at that line") from None

    if "jsbsim" in doc or "actuator" in doc:
        raise UserInputError(
            f"aircraft {doc.get('name', folder.name)!r} ({folder}): an imported JSBSim model ([jsbsim], "
            "[[actuator]]); it can be trimmed and linearised (uav-fdi trim --aircraft DIR --backend jsbsim) and "
            "checked (uav-fdi check --trim FILE), not yet flown, designed or calibrated: the flight loop, the "
            "controllers and the diagnosis run the package's own six-actuator format (docs/aircraft.md)")
    _check_unknown(
        doc, {"name", "description", "mass", "geometry", "aero", "surfaces", "propulsion", "actuators"}, "top level"
    )
    name = doc.get("name")
    if not isinstance(name, str) or not name:
        raise UserInputError(f"{path}: `name` missing or not a string; add name = \"{folder.name}\"")
    # the name becomes the JSBSim model's folder and file names (aircraft/<name>/<name>.xml)
    safe_name(name, f"{path}: name", max_len=MAX_NAME_LEN)

    mass = _table(doc, "mass")
    _check_unknown(mass, {"mass_kg", "Jx_kgm2", "Jy_kgm2", "Jz_kgm2", "Jxz_kgm2"}, "mass")
    m = _number(mass, "mass_kg", "mass", positive=True)
    jx = _number(mass, "Jx_kgm2", "mass", positive=True)
    jy = _number(mass, "Jy_kgm2", "mass", positive=True)
    jz = _number(mass, "Jz_kgm2", "mass", positive=True)
    jxz = _number(mass, "Jxz_kgm2", "mass")
    inertia = np.array([[jx, 0.0, -jxz], [0.0, jy, 0.0], [-jxz, 0.0, jz]])
    if np.any(np.linalg.eigvalsh(inertia) <= 0):
        raise UserInputError("[mass]: the inertia matrix is not positive definite; check Jxz_kgm2")

    geo = _table(doc, "geometry")
    gkeys = {"wing_area_m2", "wing_span_m", "mean_chord_m", "oswald_efficiency", "wing_ac_aft_of_cg_m"}
    _check_unknown(geo, gkeys, "geometry")
    aero_t = _table(doc, "aero")
    _check_unknown(aero_t, set(_AERO_KEYS) | {"published_controls"}, "aero")
    aero = {k: _number(aero_t, k, "aero") for k in _AERO_KEYS}
    pc_t = _table(aero_t, "published_controls", "aero")
    _check_unknown(pc_t, set(_CONTROL_KEYS), "aero.published_controls")
    pc = {k: _number(pc_t, k, "aero.published_controls") for k in _CONTROL_KEYS}

    surf = _table(doc, "surfaces")
    _check_unknown(surf, {"aileron", "elevator"}, "surfaces")
    ail = _table(surf, "aileron", "surfaces")
    _check_unknown(ail, {"y_centroid_m", "lift_centre_aft_of_ac_m"}, "surfaces.aileron")
    elev = _table(surf, "elevator", "surfaces")
    _check_unknown(elev, {"y_centroid_m"}, "surfaces.elevator")
    span = _number(geo, "wing_span_m", "geometry", positive=True)
    y_a = _number(ail, "y_centroid_m", "surfaces.aileron", positive=True)
    if y_a >= span / 2:
        raise UserInputError(f"surfaces.aileron.y_centroid_m: {y_a} m lies outside the semispan {span / 2} m")

    prop = _table(doc, "propulsion")
    _check_unknown(prop, {"max_thrust_N"}, "propulsion")
    act_t = _table(doc, "actuators")
    _check_unknown(act_t, set(ACTUATOR_NAMES), "actuators")
    actuators = tuple(_actuator(act_t, n) for n in ACTUATOR_NAMES)
    if not any("mirror" in act_t[n] for n in ACTUATOR_NAMES):  # a file from before the key: x_right <-> x_left
        actuators = tuple(replace(a, mirror=_mirror_by_name(a.name)) for a in actuators)
    for a in actuators:
        if a.mirror is not None and actuators[ACTUATOR_NAMES.index(a.mirror)].mirror != a.name:
            raise UserInputError(f"[actuators.{a.mirror}].mirror: {a.name} names {a.mirror} as its mirror, so "
                                 f"{a.mirror} must name {a.name}: add mirror = \"{a.name}\" there")

    return AircraftParams(
        name=name,
        description=str(doc.get("description", "")),
        folder=folder,
        mass_kg=m,
        inertia_kgm2=inertia,
        wing_area_m2=_number(geo, "wing_area_m2", "geometry", positive=True),
        wing_span_m=span,
        mean_chord_m=_number(geo, "mean_chord_m", "geometry", positive=True),
        oswald_efficiency=_number(geo, "oswald_efficiency", "geometry", positive=True),
        wing_ac_aft_of_cg_m=_number(geo, "wing_ac_aft_of_cg_m", "geometry"),
        aero=aero,
        published_controls=pc,
        aileron_y_centroid_m=y_a,
        aileron_lift_centre_aft_of_ac_m=_number(ail, "lift_centre_aft_of_ac_m", "surfaces.aileron"),
        elevator_y_centroid_m=_number(elev, "y_centroid_m", "surfaces.elevator", positive=True),
        max_thrust_N=_number(prop, "max_thrust_N", "propulsion", positive=True),
        actuators=actuators,
        raw=doc,
    )
