"""``uav-fdi reproduce``: list the reproductions, or run one.

Example
-------
>>> import argparse
>>> p = argparse.ArgumentParser(prog="uav-fdi")
>>> register(p.add_subparsers(dest="command"))
>>> p.parse_args(["reproduce", "--list"]).list
True
"""

from __future__ import annotations

import json
import math
import sys

from uav_fdi.errors import UserInputError
from uav_fdi.reproduce.registry import REGISTRY

__all__ = ["register", "puma_arguments", "run_puma"]


# ---- puma560-nsosm ----------------------------------------------------------------------
def puma_arguments(p):
    """Options of ``uav-fdi reproduce puma560-nsosm``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The ``puma560-nsosm`` sub-command's parser, to which ``--fault``,
        ``--json``, ``--out-dir``, ``--dt-s`` (s), ``--t-end-s`` (s) and
        ``--nsosm-switch`` are added.
    """
    p.add_argument("--fault", choices=["phi1", "phi2"], default="phi1",
                   help="phi1: the paper's fault (57), within the SOSM's bound; phi2: our stand-in for (58), "
                        "beyond it (default phi1)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object instead of text")
    p.add_argument("--out-dir", default="logs/reproduce/puma560-nsosm",
                   help="folder for the figures (default logs/reproduce/puma560-nsosm)")
    p.add_argument("--dt-s", type=float, default=1e-4,
                   help="fixed integration and sampling step, s (default 1e-4, the paper's)")
    p.add_argument("--t-end-s", type=float, default=20.0, help="simulated time, s (default 20; fault at 10 s)")
    p.add_argument("--nsosm-switch", choices=["latch", "literal"], default="latch",
                   help="NSOSM switch s_t of eq. (51): latch (default; stays 1 once |x_tilde_i| > omega) or "
                        "literal (1 only while |x_tilde_i| > omega)")


def run_puma(args) -> int:
    """Run ``uav-fdi reproduce puma560-nsosm``.

    Parameters
    ----------
    args : argparse.Namespace
        The options of :func:`puma_arguments`: ``fault``, ``json``,
        ``out_dir``, ``dt_s`` (integration step, s, in (0, 0.01]),
        ``t_end_s`` (simulated time, s) and ``nsosm_switch``.

    Returns
    -------
    int
        The exit code (0 on success).
    """
    from uav_fdi.reproduce.puma560_nsosm import Settings, metrics, simulate, step_count

    if not (math.isfinite(args.dt_s) and 0 < args.dt_s <= 1e-2):
        raise UserInputError(f"--dt-s: must be in (0, 0.01] s, got {args.dt_s:g}; the paper's step is 1e-4")
    s = Settings(dt_s=args.dt_s, t_end_s=args.t_end_s, nsosm_latch=args.nsosm_switch == "latch",
                 record_every=max(1, int(round(1e-3 / args.dt_s))))
    if not (math.isfinite(args.t_end_s) and args.t_end_s > s.t_fault_s + s.converged_after_s):
        raise UserInputError(f"--t-end-s: must exceed {s.t_fault_s + s.converged_after_s:g} s (fault at "
                             f"{s.t_fault_s:g} s, errors measured from {s.converged_after_s:g} s after it), "
                             f"got {args.t_end_s:g}")
    step_count(s.dt_s, s.t_end_s)  # at most 1,000,000 steps, like a flight: before anything is allocated
    from uav_fdi.validation import output_path

    out = output_path(args.out_dir, "--out-dir", folder=True)
    steps = int(round(s.t_end_s / s.dt_s))
    print(f"simulating {s.t_end_s:g} s at dt {s.dt_s:g} s ({steps} steps), fault-free and {args.fault} together",
          file=sys.stderr)
    r = simulate([None, args.fault], s)
    m = metrics(r, 1)
    free = metrics(r, 0)
    from uav_fdi.reproduce.puma560_plots import write_figures

    figures = write_figures(r, out)
    payload = {
        "fault": args.fault,
        "detection_time_s": m["detection_time_s"],
        "joints": m["joints"],
        "detection_delay_s": m["detection_delay_s"],
        "false_alarm_fault_free": free["detection_time_s"] is not None,
        "nsosm_switched": m["nsosm_switched"],
        "max_rate_rad_s3": m["max_rate_rad_s3"],
        "sosm_admissible_rate_rad_s3": m["sosm_admissible_rate_rad_s3"],
        "max_abs_eta_rad_s2": free["max_abs_eta_rad_s2"],
        "eta_bar_rad_s2": m["eta_bar_rad_s2"],
        "settings": s.to_dict(),
        "figures": [str(f) for f in figures],
    }
    if args.json:
        sys.stdout.write(json.dumps(payload) + "\n")
        return 0
    w = sys.stdout.write
    dt = payload["detection_time_s"]
    w(f"PUMA560 (3 joints), fault {args.fault} at {s.t_fault_s:g} s, dt {s.dt_s:g} s, {s.t_end_s:g} s, "
      f"NSOSM switch {args.nsosm_switch}\n")
    w(f"detection: {'none' if dt is None else f'{dt:.4f} s (delay {dt - s.t_fault_s:.4f} s)'}; "
      f"fault-free run: {'FALSE ALARM' if payload['false_alarm_fault_free'] else 'no alarm'}\n")
    w(f"NSOSM switched (sliding broken): {'yes' if m['nsosm_switched'] else 'no'}; max |d/dt(eta + gamma phi)| "
      + ", ".join(f"{v:.3g}" for v in m["max_rate_rad_s3"])
      + f" rad/s^3 (SOSM admissible < {m['sosm_admissible_rate_rad_s3']:.3f})\n\n")
    w(f"reconstruction error, rad/s^2 (RMS over [{s.t_fault_s + s.converged_after_s:g}, {s.t_end_s:g}] s; "
      f"peak over [{s.t_fault_s:g}, {s.t_end_s:g}] s)\n")
    w(f"{'joint':>5} {'RMS NN':>9} {'RMS SOSM':>9} {'RMS NSOSM':>10} {'peak NN':>9} {'peak SOSM':>10} "
      f"{'peak NSOSM':>11}\n")
    for j in m["joints"]:
        r_, p_ = j["rms_error"], j["peak_error"]
        w(f"{j['joint']:>5} {r_['nn']:9.4f} {r_['sosm']:9.4f} {r_['nsosm']:10.4f} {p_['nn']:9.4f} "
          f"{p_['sosm']:10.4f} {p_['nsosm']:11.4f}\n")
    w("\nfigures: " + ", ".join(payload["figures"]) + "\n")
    return 0


# ---- the sub-command --------------------------------------------------------------------
def _print_list() -> int:
    w = sys.stdout.write
    for rep in REGISTRY.values():
        w(f"{rep.name}\n    {rep.description}\n    run: {rep.how}\n")
        if rep.docs:
            w(f"    table: {rep.docs}\n")
    return 0


def _run(args) -> int:
    if args.list or not getattr(args, "name", None):
        return _print_list()
    rep = REGISTRY[args.name]
    if not rep.runs_in_cli:
        print(f"{rep.name} is run by: {rep.how}")
        return 0
    return RUNNERS[rep.name][1](args)


#: name -> (add_arguments(parser), run(args) -> int) of the reproductions ``uav-fdi reproduce NAME`` runs itself.
RUNNERS = {"puma560-nsosm": (puma_arguments, run_puma)}


def register(sub) -> None:
    """Add ``reproduce`` (and one sub-command per registered reproduction) to ``uav-fdi``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers object of the ``uav-fdi`` parser
        (``parser.add_subparsers()``), to which the sub-command is added.
    """
    p = sub.add_parser("reproduce", help="reproduce published results (--list shows them)",
                       description="Run a reproduction of a published result, or list them all with --list.")
    p.add_argument("--list", action="store_true", help="list every reproduction, with how to run it")
    p.set_defaults(func=_run, name=None)
    names = p.add_subparsers(dest="name", metavar="NAME", parser_class=type(p))
    for rep in REGISTRY.values():
        q = names.add_parser(rep.name, help=rep.description, description=rep.description)
        if rep.runs_in_cli:
            RUNNERS[rep.name][0](q)
        q.set_defaults(func=_run, list=False)
