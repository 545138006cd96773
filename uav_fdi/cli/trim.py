"""``uav-fdi trim``: trim and linearise at a flight condition; report modes and isolability.

The named modes are a report: when a set of eigenvalues does not have the pattern they are named by (a
directionally unstable airframe, ...), the report says so (``modes_unnamed`` in ``--json``) and the trim file
is written all the same.  A trim file of an aircraft outside the aircraft root (``--aircraft DIR``) records
the folder as ``aircraft_folder``, so that ``uav-fdi monitor`` and ``uav-fdi design`` find it
(:func:`trim_file_aircraft`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from uav_fdi.errors import UserInputError

__all__ = ["register", "trim_file_aircraft", "check_trim_aircraft", "trim_payload"]


def _aircraft_folder(aircraft) -> str | None:
    """The absolute folder of ``aircraft`` when its name alone does not find it under the aircraft root."""
    from uav_fdi.aircraft.params import aircraft_dir, aircraft_root, load_aircraft

    folder = aircraft_dir(aircraft)
    name = load_aircraft(folder).name
    by_name = aircraft_root() / name
    if by_name.is_dir() and by_name.resolve() == folder:
        return None  # committed trim files stay free of the checkout's path
    return str(folder)


def trim_file_aircraft(path, data: dict | None = None) -> str:
    """The aircraft a trim file was made for: its ``aircraft_folder``, or (older files) its ``aircraft`` name.

    Parameters
    ----------
    path : str or Path
        The trim file (for the messages).
    data : dict, optional
        Its parsed JSON; read from ``path`` when not given.

    Returns
    -------
    str
        The folder's absolute path, or the name of a folder under the aircraft root.

    Raises
    ------
    UserInputError
        The recorded folder is gone (give ``--aircraft``), or the name is not a folder under the aircraft root.
    """
    from uav_fdi.aircraft.params import aircraft_root

    if data is None:
        from uav_fdi.cli.system_file import read_json_object

        data = read_json_object("--trim", path)
    folder = data.get("aircraft_folder")
    name = data.get("aircraft")
    if folder is not None:
        if not isinstance(folder, str) or not Path(folder).is_dir():
            raise UserInputError(f"--trim: {path} was made for the aircraft folder {folder!r}, which does not exist "
                                 "(moved?); give the aircraft with --aircraft NAME|DIR")
        return str(Path(folder).resolve())
    if not isinstance(name, str) or not name:
        raise UserInputError(f"--trim: {path} names no aircraft (`aircraft` key); write it with `uav-fdi trim --out`")
    if not (aircraft_root() / name).is_dir():
        raise UserInputError(f"--trim: {path} was made for aircraft {name!r}, which is no folder under "
                             f"{aircraft_root()}; give its folder with --aircraft DIR")
    return name


def check_trim_aircraft(path, aircraft, data: dict | None = None) -> str:
    """The aircraft of the trim file ``path``, checked against ``--aircraft`` (when given).

    Parameters
    ----------
    path : str or Path
        The trim file.
    aircraft : str or None
        The ``--aircraft`` option (a name or a path), or None: the trim file's own aircraft.
    data : dict, optional
        The trim file's parsed JSON.

    Returns
    -------
    str
        A name under the aircraft root or an absolute folder: what to load the aircraft from.

    Raises
    ------
    UserInputError
        The trim file was made for another aircraft (by name, or by folder when it records one).
    """
    from uav_fdi.aircraft.params import aircraft_root, load_aircraft, resolve_aircraft

    if data is None:
        from uav_fdi.cli.system_file import read_json_object

        data = read_json_object("--trim", path)
    if aircraft is None:
        return trim_file_aircraft(path, data)
    given = resolve_aircraft(aircraft, "--aircraft")
    ac = load_aircraft(given)
    name = data.get("aircraft")
    hint = (f"write a trim file for it with `uav-fdi trim --aircraft {aircraft} --airspeed-mps V --altitude-m H "
            "--out FILE` and give it with --trim FILE, or drop --aircraft")
    if name != ac.name:
        raise UserInputError(f"--aircraft: {aircraft} is aircraft {ac.name!r}, but the trim file {path} was made for "
                             f"aircraft {name!r}; {hint}")
    folder = data.get("aircraft_folder")
    if isinstance(folder, str):  # a recorded folder that is gone (moved): the name is all there is to check
        made_for = Path(folder).resolve() if Path(folder).is_dir() else None
    else:  # older files and in-tree aircraft: the folder of that name under the aircraft root
        by_name = aircraft_root() / str(name)
        made_for = by_name.resolve() if by_name.is_dir() else None
    if made_for is not None and made_for != ac.folder.resolve():
        raise UserInputError(f"--aircraft: {aircraft} is the folder {ac.folder}, but the trim file {path} was made "
                             f"for the aircraft folder {made_for} (same name {name!r}); {hint}")
    return given


def trim_payload(lm, backend_name: str) -> dict:
    """What ``uav-fdi trim`` reports (``--json``): the trim file's keys, the named modes, isolability.

    Parameters
    ----------
    lm : LinearModel
        The trim and linear model.
    backend_name : str
        The back-end it was trimmed on.

    Returns
    -------
    dict
        ``modes`` holds the modes that could be named, ``modes_unnamed`` one sentence per set that could not.
    """
    from uav_fdi.linear.isolability import isolability_report
    from uav_fdi.linear.modes import try_named_modes

    d = lm.to_dict()
    modes, unnamed = try_named_modes(lm.A)
    return {
        "aircraft": d["aircraft"],
        "backend": backend_name,
        "package_version": d["package_version"],
        "flight_condition": d["flight_condition"],
        "trim_method": d["trim_method"],
        "state_names": d["state_names"],
        "state_units": d["state_units"],
        "input_names": d["input_names"],
        "input_units": d["input_units"],
        "x": d["x"],
        "u": d["u"],
        "A": d["A"],
        "B": d["B"],
        "residual": d["residual"],
        "modes": modes,
        "modes_unnamed": unnamed,
        "isolability": isolability_report(lm.A, lm.B),
    }


def _print_trim_text(payload: dict, out) -> None:
    fc = payload["flight_condition"]
    w = out.write
    w(f"{payload['aircraft']} on {payload['backend']}: {fc['airspeed_mps']:g} m/s, {fc['altitude_m']:g} m, "
      f"bank {fc['bank_deg']:g} deg (trim: {payload['trim_method']})\n\n")
    w("trim state\n")
    for n, u, v in zip(payload["state_names"], payload["state_units"], payload["x"]):
        shown = f"{math.degrees(v):10.4f} deg" if u == "rad" else (
            f"{math.degrees(v):10.4f} deg/s" if u == "rad/s" else f"{v:10.4f} {u}")
        w(f"  {n:>6} {shown}\n")
    w("trim inputs\n")
    for n, u, v in zip(payload["input_names"], payload["input_units"], payload["u"]):
        shown = f"{math.degrees(v):10.4f} deg" if u == "rad" else f"{v:10.4f}"
        w(f"  {n:>15} {shown}\n")
    w("residual accelerations: " + ", ".join(f"{k} {v:.2e}" for k, v in payload["residual"].items()) + "\n\n")
    with np.printoptions(precision=4, suppress=True, linewidth=150):
        w("A =\n" + str(np.array(payload["A"])) + "\n")
        w("B =\n" + str(np.array(payload["B"])) + "\n\n")
    w("modes\n")
    for name, m in payload["modes"].items():
        ev = ", ".join(f"{re:.4f}{im:+.4f}j" for re, im in m["eigenvalues"])
        w(f"  {name:>12}: {ev}   wn {m['natural_frequency_rad_s']:.3f} rad/s, damping {m['damping']:.3f}\n")
    for text in payload["modes_unnamed"]:
        w(f"modes: {text}\n")
    iso = payload["isolability"]
    w(f"\nisolability: rank(B) {iso['rank_B']}, cond(B) {iso['cond_B']:.3g}, smallest column angle "
      f"{iso['min_column_angle_deg']:.2f} deg ({iso['min_pair']})\n")
    for pair, ang in iso["column_angles_deg"].items():
        w(f"  {pair:<30} {ang:7.2f} deg\n")
    for g in iso["groups"]:
        z = g["invariant_zeros"]
        w(f"  group {{{', '.join(g['inputs'])}}}: rank(C B) {g['rank_CB']}, invariant zeros "
          f"{'none' if not z else z}\n")


def _imported_folder(aircraft):
    """The folder of ``aircraft`` when it is an imported JSBSim model (``[jsbsim]``/``[[actuator]]``), else None."""
    from uav_fdi.aircraft.jsbsim_import import is_imported_aircraft
    from uav_fdi.aircraft.params import aircraft_dir

    try:
        folder = aircraft_dir(aircraft)
    except UserInputError:
        return None  # the six-actuator path reports it
    return folder if is_imported_aircraft(folder) else None


def _cmd_trim_imported(args, folder) -> int:
    """``uav-fdi trim`` of an imported stock JSBSim model (m actuators; :mod:`uav_fdi.linear.stock_jsbsim`)."""
    from uav_fdi.aircraft.jsbsim_import import load_imported_aircraft
    from uav_fdi.linear.linearize import readable_json
    from uav_fdi.linear.modes import try_named_modes
    from uav_fdi.linear.stock_jsbsim import no_builtin_message, trim_and_linearize_stock
    from uav_fdi.linear.trim import validate_condition
    from uav_fdi.validation import output_path

    ac = load_imported_aircraft(folder)
    if args.backend != "jsbsim":
        raise UserInputError(no_builtin_message(ac.name))
    if args.bank_deg != 0.0:
        raise UserInputError(f"--bank-deg: aircraft {ac.name} is an imported JSBSim model, trimmed straight and level "
                             "only so far; drop --bank-deg")
    validate_condition(args.airspeed_mps, args.altitude_m, 0.0)
    out = output_path(args.out, "--out", overwrite=True) if args.out else None
    d = trim_and_linearize_stock(ac, args.airspeed_mps, args.altitude_m)
    if out is not None:
        try:
            Path(out).write_text(readable_json(d) + "\n")
        except OSError as exc:
            raise UserInputError(f"--out: cannot write {out} ({exc.strerror}); choose another path") from None
    modes, unnamed = try_named_modes(np.array(d["A"]))
    payload = dict(d, modes=modes, modes_unnamed=unnamed)
    if args.json:
        sys.stdout.write(json.dumps(payload) + "\n")
        return 0
    w = sys.stdout.write
    fc = d["flight_condition"]
    w(f"{d['aircraft']} (imported JSBSim model) on jsbsim: {fc['airspeed_mps']:g} m/s, {fc['altitude_m']:g} m "
      f"(trim: {d['trim_method']})\n")
    for n, u, v in zip(d["state_names"], d["state_units"], d["x"]):
        w(f"  {n:>6} " + (f"{math.degrees(v):10.4f} deg" if u == "rad" else f"{v:10.4f} {u}") + "\n")
    for n, u, v, c in zip(d["input_names"], d["input_units"], d["u"], d["actuator_commands"]):
        w(f"  {n:>10} " + (f"{math.degrees(v):10.4f} deg" if u == "rad" else f"{v:10.4f}") +
          f"   ({c['command']} = {c['cmd']:.4f})\n")
    w("residual accelerations: " + ", ".join(f"{k} {v:.2e}" for k, v in d["residual"].items()) + "\n")
    with np.printoptions(precision=4, suppress=True, linewidth=150):
        w("A =\n" + str(np.array(d["A"])) + "\nB =\n" + str(np.array(d["B"])) + "\n")
    for name, m in modes.items():
        ev = ", ".join(f"{re:.4f}{im:+.4f}j" for re, im in m["eigenvalues"])
        w(f"  {name:>12}: {ev}   wn {m['natural_frequency_rad_s']:.3f} rad/s, damping {m['damping']:.3f}\n")
    for text in unnamed:
        w(f"modes: {text}\n")
    if args.out:
        w(f"\nwrote {args.out}\n")
    return 0


def _cmd_trim(args) -> int:
    from uav_fdi.linear.linearize import trim_and_linearize
    from uav_fdi.linear.trim import validate_condition
    from uav_fdi.validation import output_path

    imported = _imported_folder(args.aircraft)
    if imported is not None:  # a stock JSBSim model with its own actuators: before the six-actuator path
        return _cmd_trim_imported(args, imported)
    validate_condition(args.airspeed_mps, args.altitude_m, math.radians(args.bank_deg))
    out = output_path(args.out, "--out", overwrite=True) if args.out else None  # checked before the trim
    lm = trim_and_linearize(args.backend, args.airspeed_mps, args.altitude_m, math.radians(args.bank_deg),
                            aircraft=args.aircraft)
    payload = trim_payload(lm, args.backend)  # never fails on the modes: they are a report
    if out is not None:
        from uav_fdi.linear.linearize import readable_json

        d = lm.to_dict()
        folder = _aircraft_folder(args.aircraft)
        if folder is not None:
            d["aircraft_folder"] = folder
        try:
            Path(out).write_text(readable_json(d) + "\n")
        except OSError as exc:
            raise UserInputError(f"--out: cannot write {out} ({exc.strerror}); choose another path") from None
    if args.json:
        sys.stdout.write(json.dumps(payload) + "\n")
    else:
        _print_trim_text(payload, sys.stdout)
        if args.out:
            sys.stdout.write(f"\nwrote {args.out}\n")
    return 0


def _positive(name):
    # argparse prefixes the message with "argument NAME:", so the message does not repeat the name
    def conv(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        return v
    return conv


def register(sub) -> None:
    """Add the ``trim`` sub-command to the ``uav-fdi`` parser's sub-parsers ``sub``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers object of the ``uav-fdi`` parser
        (``parser.add_subparsers()``), to which the sub-command is added.
    """
    p = sub.add_parser("trim", help="trim and linearise at a flight condition",
                       description="Trim at an airspeed, altitude and bank angle, linearise (A 9x9, B 9x6 by "
                                   "central differences) and report modes and isolability.")
    p.add_argument("--backend", choices=["builtin", "jsbsim"], default="builtin",
                   help="dynamics back-end (default: builtin)")
    p.add_argument("--airspeed-mps", type=_positive("--airspeed-mps"), required=True, help="true airspeed, m/s")
    p.add_argument("--altitude-m", type=_positive("--altitude-m"), required=True, help="altitude above sea level, m")
    p.add_argument("--bank-deg", type=_positive("--bank-deg"), default=0.0,
                   help="bank angle of a steady level turn, deg (default 0: straight and level)")
    p.add_argument("--aircraft", default="aerosonde",
                   help="aircraft folder name or path (default: aerosonde); a path is recorded in the --out file")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object instead of text")
    p.add_argument("--out", help="also write the trim point and linear model to this JSON file")
    p.set_defaults(func=_cmd_trim)
