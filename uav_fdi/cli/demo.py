"""``uav-fdi demo``: the UAV paper's fault scenario without and with the correction (:mod:`uav_fdi.studies.demo`)."""

from __future__ import annotations

__all__ = ["register"]


def _run_demo(args) -> int:
    from uav_fdi.studies.demo import run_demo
    from uav_fdi.validation import output_path

    from uav_fdi.aircraft.params import resolve_aircraft

    aircraft = None if args.aircraft is None else resolve_aircraft(args.aircraft, "--aircraft")  # before any output
    out = output_path(args.out_dir, "--out-dir", folder=True)
    run_demo(backend=args.backend, out_dir=out, ftc=args.ftc, aircraft=aircraft, uncalibrated=args.uncalibrated)
    return 0


def register(sub) -> None:
    """Add the ``demo`` sub-command to the ``uav-fdi`` parser's sub-parsers ``sub``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers object of the ``uav-fdi`` parser
        (``parser.add_subparsers()``), to which the sub-command is added.
    """
    p = sub.add_parser("demo", help="the paper's fault scenario without and with correction (figures in logs/demo)",
                       description="Fly the UAV paper's scenario (right elevator locks at 0 deg at t = 40 s) "
                                   "without and with the correction, write logs and Figs. 5-6-style plots into "
                                   "--out-dir and print the summary.")
    p.add_argument("--backend", choices=["builtin", "jsbsim"], default=None,
                   help="dynamics back-end (default: the scenario's, jsbsim)")
    p.add_argument("--aircraft", default=None, metavar="NAME|DIR",
                   help="aircraft folder name (under aircraft/) or path (default: the scenario's, aerosonde)")
    p.add_argument("--uncalibrated", action="store_true",
                   help="run the diagnosis of an aircraft that was never calibrated on placeholder thresholds "
                        "(refused without it; every output then says so)")
    p.add_argument("--out-dir", default="logs/demo", help="output folder (default logs/demo)")
    p.add_argument("--ftc", action="store_true",
                   help="fly it a third time with [ftc] reconfigure = true and add its figures (docs/ftc.md)")
    p.set_defaults(func=_run_demo)
