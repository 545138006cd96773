"""``uav-fdi check``: what a linear model's actuators allow the diagnosis to isolate, for any actuator set.

From a trim file (``--trim``), a trim made on the fly (``--backend B --airspeed-mps V [--aircraft A]``) or a
user's system (``--system FILE.json``), it prints :func:`~uav_fdi.linear.isolability.actuator_structure`:

* whether the measurements determine every actuator's position (rank of C B), and the groups that share
  one signature (one actuator for isolation: ganged surfaces, two engines on the centreline);
* the pair table, in the gust-whitened metric of the flight condition's turbulence: ``passive`` (the
  passive tests separate the pair), ``active`` (a declared mirrored pair too close for them: what active
  isolation separates), ``weak`` (close and not mirrored: long to separate), ``none`` (one signature);
* for the package's six-actuator format, the rank and invariant zeros of the UAV paper's two observer groups.

Exit 0 when every actuator can be isolated from every other (passively or actively), 1 otherwise (the
table says which pairs cannot), 2 for bad input.
"""

from __future__ import annotations

import json
import sys

import numpy as np

from uav_fdi.errors import UserInputError

__all__ = ["register", "run", "check_report"]

_MARK = {"passive": "P", "active": "A", "weak": "w", "none": "-"}


def _aircraft_facts(aircraft) -> tuple[dict, float | None]:
    """(declared mirrors by name, wing span or None) of an aircraft: the package's format or an imported model."""
    from uav_fdi.aircraft.jsbsim_import import is_imported_aircraft, load_imported_aircraft
    from uav_fdi.aircraft.params import aircraft_dir, load_aircraft

    if is_imported_aircraft(aircraft_dir(aircraft)):  # its span is the JSBSim model's, not read here
        ac, span = load_imported_aircraft(aircraft), None
    else:
        ac = load_aircraft(aircraft)
        span = float(ac.wing_span_m)
    return {a.name: a.mirror for a in ac.actuators if a.mirror is not None}, span


def _source(args):
    """(A, B, C, input names, airspeed or None, altitude or None, mirrors, span, description) of the options."""
    from uav_fdi.validation import MAX_AIRSPEED_MPS, MAX_ALTITUDE_M, number

    given = [k for k in ("trim", "backend", "system") if getattr(args, k)]
    if len(given) != 1:
        raise UserInputError("check: give exactly one model source: --trim FILE, --backend B --airspeed-mps V "
                             f"[--aircraft A], or --system FILE.json (got {len(given)})")
    if args.system:
        from uav_fdi.cli.system_file import load_system, read_json_object

        if args.aircraft:
            raise UserInputError("--aircraft: not used with --system (the system file is the model); drop it")
        doc = read_json_object("--system", args.system)
        if not isinstance(doc.get("B"), list) or not doc["B"] or not isinstance(doc["B"][0], list):
            raise UserInputError(f"--system {args.system}: needs \"B\", n x m (one column per actuator)")
        # every actuator is what the diagnosis must tell apart: all of B's columns are the unknown inputs
        m = load_system(system=args.system, G_columns=",".join(str(j) for j in range(len(doc["B"][0]))))
        V = None if args.airspeed_mps is None else number(args.airspeed_mps, "--airspeed-mps", lo=0.0, lo_open=True,
                                                          hi=MAX_AIRSPEED_MPS, unit="m/s")
        h = 100.0 if args.altitude_m is None else number(args.altitude_m, "--altitude-m", lo=0.0,
                                                         hi=MAX_ALTITUDE_M, unit="m")
        return m["A"], m["B"], m["C"], list(m["input_names"]), V, h, {}, None, f"system {args.system}"
    if args.trim:
        from uav_fdi.cli.trim import check_trim_aircraft
        from uav_fdi.linear.linearize import load_linear_model

        if args.airspeed_mps is not None or args.altitude_m is not None:
            raise UserInputError("--airspeed-mps, --altitude-m: the trim file gives the flight condition; drop them")
        lm = load_linear_model(args.trim)
        try:
            aircraft = check_trim_aircraft(args.trim, args.aircraft)
        except UserInputError:
            if args.aircraft:
                raise
            aircraft = None  # an aircraft no longer at hand: no declared mirrors, no span
        mirrors, span = _aircraft_facts(aircraft) if aircraft is not None else ({}, None)
        what = f"trim file {args.trim} ({lm.trim.aircraft}, {lm.trim.backend})"
    else:
        from uav_fdi.aircraft.params import resolve_aircraft
        from uav_fdi.linear.linearize import trim_and_linearize

        if args.airspeed_mps is None:
            raise UserInputError("--backend needs --airspeed-mps V (and optionally --altitude-m H)")
        aircraft = resolve_aircraft(args.aircraft or "aerosonde", "--aircraft")
        V = number(args.airspeed_mps, "--airspeed-mps", lo=0.0, lo_open=True, hi=MAX_AIRSPEED_MPS, unit="m/s")
        h = 100.0 if args.altitude_m is None else number(args.altitude_m, "--altitude-m", lo=0.0,
                                                         hi=MAX_ALTITUDE_M, unit="m")
        lm = trim_and_linearize(backend=args.backend, airspeed_mps=V, altitude_m=h, aircraft=aircraft)
        mirrors, span = _aircraft_facts(aircraft)
        what = f"{lm.trim.aircraft} on {lm.trim.backend}"
    return (lm.A, lm.B, np.eye(9), list(lm.input_names), lm.trim.airspeed_mps, lm.trim.altitude_m, mirrors, span,
            what)


def check_report(args) -> dict:
    """The ``check`` result of the parsed options (what ``--json`` prints).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options (:func:`register`).
    """
    from uav_fdi.linear.isolability import PAPER_GROUPS, actuator_structure, gust_directions, isolability_report

    A, B, C, names, V, h, mirrors, span, what = _source(args)
    for a, b in (s.split(":", 1) if ":" in s else (s, "") for s in args.mirror or ()):
        if a not in names or b not in names or a == b:
            raise UserInputError(f"--mirror: {a}:{b} must name two actuators of the model ({', '.join(names)})")
        mirrors[a], mirrors[b] = b, a
    whiten = args.turbulence != "none" and V is not None and A.shape == (9, 9)
    gusts = gust_directions(A, V, h, args.turbulence, span_m=span) if whiten else None
    out = {"model": what, "airspeed_mps": V, "altitude_m": h, "turbulence": args.turbulence if whiten else None,
           "mirrors": mirrors, **actuator_structure(A, B, C, names, mirrors, gusts)}
    if sorted(names) == sorted(n for g in PAPER_GROUPS for n in g):
        out["paper_observers"] = isolability_report(A, B, C, names=tuple(names))["groups"]
    pairs = out["pairs"]
    out["isolable"] = all(pairs[i][j] in ("passive", "active") for i in range(len(names)) for j in range(len(names))
                          if i != j)
    return out


def _text(r: dict, w) -> None:
    names = r["names"]
    w(f"check: {r['model']}, {len(names)} actuators: {', '.join(names)}\n")
    full = r["rank_CB"] == len(names)
    w(f"  rank C B = {r['rank_CB']} of {len(names)}: " + ("every actuator's position is determined by the measured "
                                                         "states\n" if full else "not every actuator's position is "
                                                         "determined by the measured states\n"))
    for g in r["groups"]:
        if len(g) > 1:
            w(f"  one signature: {{{', '.join(g)}}} cannot be told apart (one actuator for isolation)\n")
    metric = (f"gust-whitened, {r['turbulence']} turbulence at {r['airspeed_mps']:g} m/s" if r["turbulence"]
              else "unwhitened (no flight condition)")
    w(f"  pairs ({metric}): P passive, A active (declared mirrors), w weak, - one signature; angle in deg\n")
    width = max(len(n) for n in names)
    w(" " * (width + 4) + "".join(f"{n[:10]:>12}" for n in names) + "\n")
    ang = r["whitened_angle_deg"]
    for i, a in enumerate(names):
        cells = "".join(f"{'':>12}" if i == j else f"{_MARK[r['pairs'][i][j]] + ' ' + format(ang[i][j], '.1f'):>12}"
                        for j in range(len(names)))
        w(f"    {a:<{width}}{cells}\n")
    if "paper_observers" in r:
        for k, g in enumerate(r["paper_observers"], 1):
            z = ", ".join(f"{re:.3g}{im:+.3g}j" if im else f"{re:.3g}" for re, im in g["invariant_zeros"]) or "none"
            w(f"  paper observer {k} ({', '.join(g['inputs'])}): rank C B = {g['rank_CB']}, invariant zeros {z}\n")
    w("  every actuator can be isolated from every other\n" if r["isolable"] else
      "  not every pair can be isolated (the table says which)\n")


def run(args) -> int:
    """Run ``uav-fdi check`` with the parsed options; 0 when everything is isolable, else 1.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options (:func:`register`).
    """
    r = check_report(args)
    if args.json:
        sys.stdout.write(json.dumps(r) + "\n")
    else:
        _text(r, sys.stdout.write)
    return 0 if r["isolable"] else 1


def register(sub) -> None:
    """Add the ``check`` sub-command to the ``uav-fdi`` parser's sub-parsers ``sub``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``uav-fdi`` parser's sub-parsers.
    """
    p = sub.add_parser("check", help="what the actuators of a linear model allow the diagnosis to isolate",
                       description="Report, for any actuator set, which actuators' positions the measurements "
                                   "determine, which share one signature, and the pair table in the gust-whitened "
                                   "metric (passive / active / weak / none).  Exit 1 when a pair cannot be "
                                   "isolated.")
    src = p.add_argument_group("linear model (choose one source)")
    src.add_argument("--trim", metavar="FILE", help="trim JSON (uav-fdi trim --out), any number of inputs")
    src.add_argument("--backend", metavar="B", choices=("builtin", "jsbsim"), help="trim on the fly on this back-end")
    src.add_argument("--system", metavar="FILE.json", help="a user's linear system (A, B, optional C, input_names)")
    p.add_argument("--aircraft", metavar="NAME|DIR", default=None,
                   help="the aircraft (with --backend: the one to trim; with --trim: checked against the file)")
    p.add_argument("--airspeed-mps", type=float, default=None, help="flight condition of --backend (and of the "
                                                                   "whitening for --system)")
    p.add_argument("--altitude-m", type=float, default=None, help="altitude, m (default 100)")
    p.add_argument("--turbulence", choices=("none", "light", "moderate", "severe"), default="light",
                   help="the turbulence of the whitened metric (default light; none: unwhitened)")
    p.add_argument("--mirror", action="append", metavar="A:B",
                   help="declare a mirrored pair (besides the aircraft file's own); may be repeated")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)
