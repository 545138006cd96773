"""The ``uav-fdi campaign`` sub-command: fly a campaign spec in parallel, resumably, and summarise it.

``uav-fdi campaign SPEC.toml [--workers N] [--scheduler ADDRESS] [--out DIR] [--resume]
[--chunk-size N] [--no-timeseries]``

Prints a progress bar (flights done, rate, ETA) on stderr, then the summary
table; writes ``results.jsonl``, ``summary.json``, ``summary.csv``,
``confusion.csv``, ``confusion.png``, ``delays.png`` and the flights' logs
(``flights/``) into the campaign folder.  Exit codes: 0 every flight flown, 1
some flight failed (listed) or a worker died, 2 bad input (nothing already in
the results file changes), 130 interrupted (finished flights saved; rerun
with ``--resume``).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

__all__ = ["register", "run"]


def _positive_int(name):
    def conv(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected a positive integer, got {text!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name}: expected a positive integer, got {text!r}")
        return v
    return conv


def register(subparsers) -> None:
    """Add the ``campaign`` sub-command to an argparse sub-parsers object."""
    p = subparsers.add_parser(
        "campaign", help="fly a campaign of many flights in parallel and summarise the diagnosis",
        description="Fly every flight of a campaign spec (a base scenario, axes to sweep, fault-free flights, "
                    "scenario files; see docs/campaigns.md) on a local process pool or a Dask cluster. Each "
                    "finished flight is appended to DIR/results.jsonl, so an interrupted campaign continues with "
                    "--resume. Prints and saves the summary: isolation confusion matrix, detection delays, false "
                    "alarms per flight hour, estimation RMSE.",
    )
    p.add_argument("spec", help="campaign spec TOML file (example in scenarios/campaigns/)")
    p.add_argument("--workers", type=_positive_int("--workers"), default=None,
                   help="worker processes (default: the number of CPUs); with --scheduler local, the "
                        "LocalCluster's workers")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on Dask: a scheduler address (tcp://host:8786) or `local` for a LocalCluster "
                        "(needs the dask extra: pip install \"uav-fdi[dask]\")")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="campaign folder (default: logs/campaigns/<campaign name>)")
    p.add_argument("--resume", action="store_true",
                   help="continue the results already in DIR, flying only the flights not finished")
    p.add_argument("--chunk-size", type=_positive_int("--chunk-size"), default=None,
                   help="built-in flights per task, flown as one batch (default: the spec's campaign.chunk_size, "
                        "else one task per worker, at most 100 flights each)")
    p.add_argument("--no-timeseries", action="store_true",
                   help="write no per-flight time series, only the summaries in results.jsonl")
    p.set_defaults(func=run)


def run(args) -> int:
    from uav_fdi.campaign.runner import CampaignFailed, CampaignInterrupted, run_campaign
    from uav_fdi.campaign.spec import load_campaign
    from uav_fdi.campaign.summary import format_summary

    spec = load_campaign(args.spec)
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in spec.name)
    out = Path(args.out) if args.out else Path("logs") / "campaigns" / safe
    workers = args.workers or len(os.sched_getaffinity(0))
    try:
        res = run_campaign(spec, out, workers=workers, scheduler=args.scheduler, resume=args.resume,
                           chunk_size=args.chunk_size, timeseries=False if args.no_timeseries else None,
                           progress=True)
    except CampaignInterrupted as exc:
        print(str(exc), file=sys.stderr)
        return 130
    except CampaignFailed as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    w = sys.stdout.write
    w(format_summary(res.summary))
    if res.flown:
        w(f"this run: {res.flown} flights in {res.wall_s:.1f} s ({res.flights_per_min:.1f} flights/min, "
          f"{res.workers} workers, chunks of {res.chunk_size})" +
          (f", {res.resumed_from} already done" if res.resumed_from else "") + "\n")
    else:
        w(f"nothing to fly: all {res.resumed_from} flights were already done\n")
    w(f"results: {res.paths['results']}\nsummary: {res.paths['json']}, {res.paths['csv']}, {res.paths['confusion']}\n")
    if "confusion_png" in res.paths:
        w(f"figures: {res.paths['confusion_png']}, {res.paths['delays_png']}\n")
    return 1 if res.summary["failed"] else 0
