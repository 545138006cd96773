"""``uav-fdi aircraft``: generate or check the JSBSim XML from an aircraft's ``aircraft.toml``, or import a
stock JSBSim model (``import-jsbsim MODEL --out FOLDER``, :mod:`uav_fdi.aircraft.jsbsim_import`)."""

from __future__ import annotations

import json
import math
import shlex
import sys

from uav_fdi.errors import UserInputError

__all__ = ["register"]


def _print_import(r: dict, out) -> None:
    w = out.write
    w(f"imported JSBSim model {r['model']} from {r['source']}\n")
    w(f"  {r['engines']} engine(s); {len(r['actuators'])} actuators:\n")
    for a in r["actuators"]:
        lim = (f"{a['min_deg']:.2f} .. {a['max_deg']:.2f} deg" if a["kind"] == "surface"
               else f"{a['min']:.2f} .. {a['max']:.2f}")
        group = ", ".join(f"{'-' if s < 0 else '+'}{p}" for p, s in zip(a["positions"], a["position_signs"]))
        gang = " (ganged: one actuator for isolation)" if len(a["positions"]) > 1 else ""
        w(f"  {a['name']:>10} [{a['kind']}] {a['command']} -> {group}{gang}; {lim}\n")
        w(f"  {'':>10} limits from {a['limits_from']}\n")
    unused = [p for p, used in r["positions_in_aerodynamics"].items() if not used]
    if unused:
        w(f"  not read by <aerodynamics> directly: {', '.join(unused)}\n")
    w(f"wrote {r['aircraft_toml']} and {len(r['copied'])} model files under {r['folder']}/jsbsim\n")


def _cmd_import(args) -> int:
    from uav_fdi.aircraft.jsbsim_import import import_jsbsim_model

    if not args.model:
        raise UserInputError("aircraft import-jsbsim: MODEL missing; e.g. `uav-fdi aircraft import-jsbsim c172x "
                             "--out my-c172x`")
    if not args.out:
        raise UserInputError("aircraft import-jsbsim: --out FOLDER missing; give the new aircraft folder")
    r = import_jsbsim_model(args.model, args.out, root=args.root)
    if args.json:
        sys.stdout.write(json.dumps(r, default=lambda v: None if isinstance(v, float) and not math.isfinite(v)
                                    else str(v)) + "\n")
    else:
        _print_import(r, sys.stdout)
    return 0


def _cmd_aircraft(args) -> int:
    if args.action == "import-jsbsim":
        return _cmd_import(args)
    for opt in ("model", "out", "root"):
        if getattr(args, opt):
            raise UserInputError(f"aircraft {args.action}: {'MODEL' if opt == 'model' else '--' + opt} is only for "
                                 "import-jsbsim")
    from uav_fdi.aircraft.jsbsim_xml import check_generated, generate_jsbsim_model
    from uav_fdi.aircraft.params import load_aircraft

    ac = load_aircraft(args.aircraft)
    if args.action == "generate":
        for p in generate_jsbsim_model(ac, ac.folder / "jsbsim"):
            print(f"wrote {p}")
        return 0
    stale = check_generated(ac)
    if stale:
        fix = f"uav-fdi aircraft generate --aircraft {shlex.quote(str(args.aircraft))}"
        print("out of date: " + ", ".join(map(str, stale)) + f"; run `{fix}`", file=sys.stderr)
        return 1
    print(f"{ac.name}: generated JSBSim files are up to date")
    return 0


def register(sub) -> None:
    """Add the ``aircraft`` sub-command to the ``uav-fdi`` parser's sub-parsers ``sub``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``uav-fdi`` parser's sub-parsers.
    """
    p = sub.add_parser("aircraft", help="generate or check the JSBSim XML from aircraft.toml; import a JSBSim model",
                       description="Generate the JSBSim model files from the aircraft's parameter file, or check "
                                   "that the committed files are up to date; or import a stock JSBSim model "
                                   "(import-jsbsim MODEL --out FOLDER): find its actuators, copy the model and "
                                   "write an aircraft.toml.")
    p.add_argument("action", choices=["generate", "check", "import-jsbsim"],
                   help="generate: write the XML; check: compare only; import-jsbsim: import a stock JSBSim model")
    p.add_argument("model", nargs="?", default=None,
                   help="import-jsbsim: a model name in JSBSim's aircraft folder (e.g. c172x), or a model folder/XML")
    p.add_argument("--aircraft", default="aerosonde", help="aircraft folder name or path (default: aerosonde)")
    p.add_argument("--out", help="import-jsbsim: the new aircraft folder")
    p.add_argument("--root", help="import-jsbsim: a JSBSim root folder (holds aircraft/, engine/, systems/); "
                                  "default the jsbsim package's")
    p.add_argument("--json", action="store_true", help="import-jsbsim: print one JSON object")
    p.set_defaults(func=_cmd_aircraft)
