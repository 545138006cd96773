"""``uav-fdi aircraft``: generate or check the JSBSim XML from an aircraft's ``aircraft.toml``."""

from __future__ import annotations

import shlex
import sys

__all__ = ["register"]


def _cmd_aircraft(args) -> int:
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
    """Add the ``aircraft`` sub-command to the ``uav-fdi`` parser's sub-parsers ``sub``."""
    p = sub.add_parser("aircraft", help="generate or check the JSBSim XML from aircraft.toml",
                       description="Generate the JSBSim model files from the aircraft's parameter file, or check "
                                   "that the committed files are up to date.")
    p.add_argument("action", choices=["generate", "check"], help="generate: write the XML; check: compare only")
    p.add_argument("--aircraft", default="aerosonde", help="aircraft folder name or path (default: aerosonde)")
    p.set_defaults(func=_cmd_aircraft)
