"""The ``uav-fdi campaign`` sub-command: fly a campaign spec in parallel, resumably, and summarise it.

``uav-fdi campaign SPEC.toml [--workers N] [--scheduler ADDRESS] [--out DIR] [--resume]
[--chunk-size N] [--no-timeseries]``

Prints a progress bar (flights done, rate, ETA) on stderr, then the summary
table; writes ``results.jsonl``, ``summary.json``, ``summary.csv``,
``confusion.csv``, ``confusion.png``, ``delays.png`` and the flights' logs
(``flights/``) into the campaign folder; a folder that already holds any of
these files (but no results of this campaign) is refused, so nothing of the
user's is overwritten.  A campaign of more than :data:`CONFIRM_ABOVE` flights
prints its estimated wall time and needs ``--yes``.  Exit codes: 0 every flight flown, 1
some flight failed (listed) or a worker died, 2 bad input (nothing already in
the results file changes), 130 interrupted (finished flights saved; rerun
with ``--resume``).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

__all__ = ["register", "run", "confirm_size", "CONFIRM_ABOVE"]


#: Campaigns with more flights than this need --yes (the command prints its estimate of the wall time first).
CONFIRM_ABOVE = 100_000


def _positive_int(name, hi=100_000):
    # argparse prefixes "argument NAME:", so the message does not repeat the option name
    def conv(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
        if v > hi:
            raise argparse.ArgumentTypeError(f"expected a positive integer of at most {hi}, got {text!r}")
        return v
    return conv


def register(subparsers) -> None:
    """Add the ``campaign`` sub-command to an argparse sub-parsers object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-parsers object of the ``uav-fdi`` parser
        (``parser.add_subparsers()``), to which the sub-command is added.
    """
    p = subparsers.add_parser(
        "campaign", help="fly a campaign of many flights in parallel and summarise the diagnosis",
        description="Fly every flight of a campaign spec (a base scenario, axes to sweep, fault-free flights, "
                    "scenario files; see docs/campaigns.md) on a local process pool or a Dask cluster. Each "
                    "finished flight is appended to DIR/results.jsonl, so an interrupted campaign continues with "
                    "--resume. Prints and saves the summary: isolation confusion matrix, detection delays, false "
                    "alarms per flight hour, estimation RMSE.",
    )
    p.add_argument("spec", help="campaign spec TOML file (example in scenarios/campaigns/)")
    p.add_argument("--workers", type=_positive_int("--workers", 1024), default=None,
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
    p.add_argument("--yes", action="store_true",
                   help=f"fly a campaign of more than {CONFIRM_ABOVE:,} flights (without it, such a campaign only "
                        "prints its size and estimated wall time)")
    p.add_argument("--uncalibrated", action="store_true",
                   help="fly the diagnosis of an aircraft that was never calibrated on the package's placeholder "
                        "thresholds (refused without it; every summary then says calibrated: false)")
    p.set_defaults(func=run)


def confirm_size(size, yes: bool, workers: int, spec="the campaign", stream=None) -> None:
    """Refuse a campaign above :data:`CONFIRM_ABOVE` flights unless ``yes``; with ``yes``, print its estimate.

    ``size`` is the :class:`~uav_fdi.campaign.spec.CampaignSize` counted before the flights are built.

    Parameters
    ----------
    size : CampaignSize
        The campaign's flight count and cost estimate.
    yes : bool
        The user confirmed a large campaign (``--yes``).
    workers : int
        The number of workers, for the wall-time estimate.
    spec : str, optional
        How the message names the campaign (its spec file; default
        ``"the campaign"``).
    stream : file-like or None, optional
        Where the estimate is printed with ``yes``; None (default):
        ``sys.stderr``.

    Raises
    ------
    UserInputError
        Above :data:`CONFIRM_ABOVE` flights without ``yes``.
    """
    from uav_fdi.errors import UserInputError

    if size.n_flights <= CONFIRM_ABOVE:
        return
    est = _duration(size.wall_s(workers))
    if yes:
        print(f"campaign: {size.n_flights:,} flights, estimated wall time {est} on {workers} workers",
              file=sys.stderr if stream is None else stream)
        return
    raise UserInputError(f"campaign {spec}: {size.n_flights:,} flights, more than the {CONFIRM_ABOVE:,} flown "
                         f"without confirmation (estimated wall time {est} on {workers} workers); add --yes to fly "
                         "them, or sweep fewer values")


def _duration(s: float) -> str:
    """``3 h 20 min`` / ``12 min`` / ``40 s``."""
    if s >= 3600:
        return f"about {int(s // 3600)} h {int(s % 3600 // 60)} min"
    if s >= 60:
        return f"about {s / 60:.0f} min"
    return f"about {s:.0f} s"


def run(args) -> int:
    """Run ``uav-fdi campaign`` with the parsed options; the exit code.

    Parameters
    ----------
    args : argparse.Namespace
        The options parsed by the parser that :func:`register` builds.

    Returns
    -------
    int
        The exit code (0 on success).
    """
    from uav_fdi.campaign.runner import CampaignFailed, CampaignInterrupted, CampaignWriteFailed, run_campaign
    from uav_fdi.campaign.spec import load_campaign
    from uav_fdi.campaign.summary import format_summary

    from uav_fdi.errors import UserInputError

    workers = args.workers or len(os.sched_getaffinity(0))

    def confirm(size):
        confirm_size(size, yes=args.yes, workers=workers, spec=args.spec)

    spec = load_campaign(args.spec, confirm=confirm, uncalibrated=args.uncalibrated)
    out = Path(args.out) if args.out else Path("logs") / "campaigns" / spec.name  # the name is file-name-safe
    from uav_fdi.validation import output_path

    output_path(out, "--out", folder=True, create=False)  # names, parent writable; the runner makes it
    if args.resume and not (out / "results.jsonl").is_file():
        raise UserInputError(f"--resume: {out} holds no results.jsonl, so there is nothing to resume; check the "
                             "--out folder, or leave --resume out to start the campaign")
    try:
        res = run_campaign(spec, out, workers=workers, scheduler=args.scheduler, resume=args.resume,
                           chunk_size=args.chunk_size, timeseries=False if args.no_timeseries else None,
                           progress=True)
    except CampaignInterrupted as exc:
        print(str(exc), file=sys.stderr)
        return 128 + exc.signum  # 130 after SIGINT, 143 after SIGTERM
    except CampaignWriteFailed as exc:  # disk full, a file-size limit, permissions: resumable in place
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except CampaignFailed as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    w = sys.stdout.write
    w(format_summary(res.summary))
    if res.flown:
        w(f"this run: {res.flown} flights in {res.wall_s:.1f} s ({res.flights_per_min:.1f} flights/min, "
          f"{res.workers} workers, chunks of up to {res.chunk_size})" +
          (f", {res.resumed_from} already done" if res.resumed_from else "") + "\n")
    else:
        w(f"nothing to fly: all {res.resumed_from} flights were already done\n")
    w(f"results: {res.paths['results']}\nsummary: {res.paths['json']}, {res.paths['csv']}, {res.paths['confusion']}\n")
    if "confusion_png" in res.paths:
        w(f"figures: {res.paths['confusion_png']}, {res.paths['delays_png']}\n")
    return 1 if res.summary["failed"] else 0
