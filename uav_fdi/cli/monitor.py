"""The ``uav-fdi monitor`` sub-command: diagnose from a telemetry stream, emit the status stream.

``uav-fdi monitor --telemetry CONNECTION [--mavlink OUT] [--trim FILE] [--aircraft NAME|DIR] [--tlog FILE]
[--rate-hz HZ] [--json]``

The aircraft (its limits and ``fdi.toml``) is the trim file's: the folder it records (``aircraft_folder``,
written by ``uav-fdi trim --aircraft DIR --out FILE``), or for older files the folder of its ``aircraft``
name under ``aircraft/``.  ``--aircraft`` names it explicitly; a trim file made for another aircraft is
an error.

``CONNECTION`` is a ``.tlog`` file (replayed as fast as it reads) or
``udpin:HOST:PORT`` (live; waits up to ``--wait-s`` for the first datagram, ends
when none came for ``--timeout-s``, or on Ctrl-C).  Text output: the samples processed, detection and isolation,
the warnings by kind; ``--json``: exactly one JSON object
(:meth:`uav_fdi.mavlink.monitor.TelemetryMonitor.result`).  Warnings go to
stderr.  Exit code 0 when the stream was read, 2 for bad options and for a
stream without usable telemetry (an empty or foreign file, random bytes): that
is not an all-clear.  Replaying a ``.tlog``, the warnings are printed after the
replay, and not at all when it ends in that error (its message counts them).

Example
-------
>>> import argparse
>>> sub = argparse.ArgumentParser().add_subparsers()
>>> register(sub)
"""

from __future__ import annotations

import json
import math
import sys

from uav_fdi import defaults
from uav_fdi.errors import UserInputError

__all__ = ["register", "run"]


def _default_trim():
    from uav_fdi.control.autopilot import TRIM_DIR

    return TRIM_DIR / "builtin_25mps_100m.json"


def register(subparsers) -> None:
    """Add the ``monitor`` sub-command to an argparse sub-parsers object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-parsers object of the ``uav-fdi`` parser
        (``parser.add_subparsers()``), to which the sub-command is added.
    """
    p = subparsers.add_parser(
        "monitor", help="run the diagnosis on a MAVLink telemetry stream (live or .tlog)",
        description="Consume the telemetry of an aircraft (live UDP or a .tlog), rebuild the measurements and "
                    "the commanded inputs, run the observers and the isolation logic, and emit the diagnosis "
                    "status stream. Missing, late, duplicated, out-of-order and corrupted messages are counted "
                    "and reported on stderr.")
    p.add_argument("--telemetry", required=True, metavar="CONNECTION",
                   help="a .tlog file, or udpin:HOST:PORT to listen on (e.g. udpin:127.0.0.1:14551)")
    p.add_argument("--mavlink", metavar="OUT", default=None,
                   help="send the status stream to udpout:HOST:PORT (default: no network output)")
    p.add_argument("--tlog", metavar="FILE", default=None, help="also write the status stream to this new .tlog")
    p.add_argument("--trim", metavar="FILE", default=None,
                   help="linear model the observers are designed on (default: trim/builtin_25mps_100m.json)")
    p.add_argument("--uncalibrated", action="store_true",
                   help="monitor an aircraft that was never calibrated on the package's placeholder thresholds "
                        "(refused without it; every output then says so)")
    p.add_argument("--aircraft", default=None, metavar="NAME|DIR",
                   help="aircraft folder name (under aircraft/) or path; must be the one the --trim file was made "
                        "for (default: the trim file's)")
    p.add_argument("--rate-hz", type=float, default=None,
                   help="telemetry rate; observers are discretised at it (default: inferred from the stream)")
    p.add_argument("--hold-s", type=float, default=defaults.TELEMETRY_HOLD_S,
                   help="longest a missing measurement is held before the diagnosis is suspended "
                        f"(default {defaults.TELEMETRY_HOLD_S:g})")
    p.add_argument("--sysid", type=int, default=None,
                   help="system id of the aircraft to follow (default: any) and of the status stream (default 1)")
    p.add_argument("--wait-s", type=float, default=None,
                   help="live input: how long to wait for the first datagram (default 60)")
    p.add_argument("--timeout-s", type=float, default=None,
                   help="live input: stop after this long without a datagram (default 10)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object instead of text")
    p.set_defaults(func=run)


def _positive(v, where, hi=None):
    if v is not None and not (math.isfinite(v) and v > 0):
        raise UserInputError(f"{where}: expected a positive number, got {v:g}")
    if v is not None and hi is not None and v > hi:
        raise UserInputError(f"{where}: {v:g} s is out of range; allowed: (0, {hi:g}] s")


def _no_telemetry(res, telemetry) -> str:
    warn = res["warnings"]
    seen = ", ".join(f"{k} {v}" for k, v in sorted(warn.items())) if warn else "no warnings"
    return (f"--telemetry: no usable telemetry in {telemetry} ({res['messages']} MAVLink messages, "
            f"{res['messages_used']} used; {seen}), so nothing was diagnosed; give a telemetry .tlog written by "
            "`uav-fdi fly SCENARIO --telemetry none` or a live udpin:HOST:PORT stream")


def run(args) -> int:
    """Run ``uav-fdi monitor`` with the parsed options; the exit code.

    Parameters
    ----------
    args : argparse.Namespace
        The options parsed by the parser that :func:`register` builds.

    Returns
    -------
    int
        The exit code (0 on success).
    """
    from pathlib import Path

    from uav_fdi.linear.linearize import load_linear_model
    from uav_fdi.mavlink.link import check_rate, open_output
    from uav_fdi.mavlink.monitor import TelemetryMonitor
    from uav_fdi.mavlink.sources import open_source, run_tlog, run_udp
    from uav_fdi.mavlink.status import StatusStream
    from uav_fdi.mavlink.tlog import TlogWriter

    import io

    from uav_fdi.mavlink.warning_log import WarningLog
    from uav_fdi.validation import output_path, readable_file

    source = open_source(args.telemetry)
    if source[0] == "tlog":
        readable_file(source[1], "--telemetry", what="telemetry .tlog")
    if args.rate_hz is not None:
        check_rate(args.rate_hz, "--rate-hz", 1000.0)
    _positive(args.hold_s, "--hold-s", 60.0)
    _positive(args.timeout_s, "--timeout-s", 86400.0)
    _positive(args.wait_s, "--wait-s", 86400.0)
    if source[0] == "tlog":  # options of a live stream are an error on a replay, not silently ignored
        for opt, v in (("--wait-s", args.wait_s), ("--timeout-s", args.timeout_s)):
            if v is not None:
                raise UserInputError(f"{opt}: only applies to a live udpin:HOST:PORT stream, not to the .tlog "
                                     f"{args.telemetry}; remove {opt}")
    wait_s = 60.0 if args.wait_s is None else args.wait_s
    timeout_s = 10.0 if args.timeout_s is None else args.timeout_s
    if args.sysid is not None and not 1 <= args.sysid <= 255:
        raise UserInputError(f"--sysid: must be 1..255, got {args.sysid}")
    trim = args.trim or _default_trim()
    if args.trim is None and not trim.is_file():
        raise UserInputError(f"--trim: the default trim file {trim} is missing from this installation; give one "
                             "with --trim FILE (write it with `uav-fdi trim --airspeed-mps 25 --altitude-m 100 "
                             "--out trim.json`)")
    lm = load_linear_model(trim)
    from uav_fdi.cli.trim import check_trim_aircraft

    aircraft = check_trim_aircraft(trim, args.aircraft)
    out = open_output(args.mavlink, "--mavlink")
    status, tlog = None, None
    if args.tlog:
        path = output_path(args.tlog, "--tlog", overwrite=False)
        tlog = TlogWriter(path)
    if out is not None or tlog is not None:
        status = StatusStream(out, tlog, sysid=args.sysid or 1)
    # a replay prints its warnings after the replay: none before an error line
    buffered = io.StringIO() if source[0] == "tlog" else None
    mon = TelemetryMonitor(lm, rate_hz=args.rate_hz, hold_s=args.hold_s, source_system=args.sysid, status=status,
                           warnings=None if buffered is None else WarningLog(stream=buffered), aircraft=aircraft,
                           uncalibrated=args.uncalibrated)
    try:
        res = run_tlog(mon, source[1]) if source[0] == "tlog" else run_udp(mon, source[1], source[2],
                                                                           timeout_s, wait_s)
    finally:
        if out is not None:
            out.close()
    if not res["frames_processed"]:
        if args.tlog:  # the status .tlog this run created holds no diagnosis: do not leave it behind
            Path(args.tlog).unlink(missing_ok=True)
        raise UserInputError(_no_telemetry(res, args.telemetry))
    if buffered is not None and buffered.getvalue():
        sys.stderr.write(buffered.getvalue())
    res["telemetry"] = str(args.telemetry)
    res["trim"] = str(trim)
    res["aircraft"] = str(mon.ac.folder)
    if args.tlog:
        res["tlog"] = str(args.tlog)
    if args.json:
        sys.stdout.write(json.dumps(res) + "\n")
        return 0
    w = sys.stdout.write
    w(f"monitor: {res['frames_processed']} samples at {res['rate_hz']:g} Hz, t = {res['first_t_s']:.2f} .. "
      f"{res['last_t_s']:.2f} s ({res['messages']} messages, {res['messages_used']} used)\n")
    if not res["calibrated"]:
        w(f"UNCALIBRATED aircraft {mon.ac.name} ({mon.ac.folder}): the package's placeholder thresholds (--uncalibrated); the "
          "verdicts below are not to be trusted (run uav-fdi calibrate)\n")
    if res["detected"]:
        w(f"detected at t = {res['detection_time_s']:.2f} s (first flag {res['first_flag']})\n")
        w(f"isolated: {res['isolated']} at t = {res['isolation_time_s']:.2f} s\n" if res["isolated"] else
          "not isolated\n")
    else:
        w("no fault detected\n")
    if res["suspensions_s"]:
        w("suspended: " + ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in res["suspensions_s"]) + "\n")
    warn = res["warnings"]
    w("warnings: " + (", ".join(f"{k} {v}" for k, v in sorted(warn.items())) if warn else "none") + "\n")
    if status is not None:
        s = res["status"]
        w(f"status stream: {s['messages']} messages" + (f" to {s['output']} ({s['datagrams_dropped']} dropped)"
                                                        if "output" in s else "")
          + (f", tlog {args.tlog}" if args.tlog else "") + "\n")
    return 0
