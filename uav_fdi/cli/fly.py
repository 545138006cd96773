"""The ``uav-fdi fly`` sub-command: fly a scenario file, write a log, report.

``uav-fdi fly SCENARIO.toml [--backend B] [--aircraft NAME|DIR] [--log-dir DIR] [--json] [--mavlink OUT]
[--telemetry OUT] [--sysid N] [--status-rate-hz HZ] [--heartbeat-hz HZ] [--telemetry-rate-hz HZ] [--realtime [--speed X]]``

Text output: one line per figure; ``--json``: exactly one JSON object with
``scenario``, ``backend``, ``duration_s``, ``max_abs_tracking_error``
(``airspeed_mps``, ``altitude_m``, ``bank_deg``; true state against the
commanded reference, after each command has had 15 s to settle),
``saturated_fraction`` (per actuator), ``log`` (path of the ``.npz`` log)
and more (see :func:`uav_fdi.runtime.loop.fly`).

MAVLink (``docs/mavlink.md``): ``--mavlink OUT`` sends the diagnosis status
stream, ``--telemetry OUT`` what the simulated autopilot publishes, to
``udpout:HOST:PORT`` or ``none`` (only the ``.tlog``); the ``.tlog`` files go
beside the log with its stem (``.tlog``, ``-telemetry.tlog``).  ``--realtime``
paces the flight at the wall clock.
"""

from __future__ import annotations

import json
import math
import sys

from uav_fdi.errors import UserInputError
from uav_fdi.runtime.scenario import BACKENDS

__all__ = ["register", "run"]


def register(subparsers) -> None:
    """Add the ``fly`` sub-command to an argparse sub-parsers object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-parsers object of the ``uav-fdi`` parser
        (``parser.add_subparsers()``), to which the sub-command is added.
    """
    p = subparsers.add_parser(
        "fly", help="fly a scenario file in closed loop and write a log",
        description="Fly a TOML scenario (trim, autopilot references, turbulence, sensor noise) in closed loop "
                    "on a dynamics back-end at the scenario's rate; write the time series (.npz) and a JSON "
                    "summary into the log folder and print the tracking figures.",
    )
    p.add_argument("scenario", help="scenario TOML file (examples in scenarios/)")
    p.add_argument("--backend", choices=list(BACKENDS), default=None,
                   help="dynamics back-end, overriding the scenario's `backend`")
    p.add_argument("--aircraft", default=None, metavar="NAME|DIR",
                   help="aircraft folder name (under aircraft/) or path, overriding the scenario's `aircraft` "
                        "(whose relative paths are read from the scenario's folder)")
    p.add_argument("--uncalibrated", action="store_true",
                   help="fly the diagnosis of an aircraft that was never calibrated on the package's placeholder "
                        "thresholds (refused without it; every output then says so)")
    p.add_argument("--log-dir", default=None, help="folder for the log files (default: logs/ in the current folder)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object instead of text")
    m = p.add_argument_group("MAVLink", "status and telemetry streams (docs/mavlink.md); each also writes a .tlog "
                                        "beside the log")
    m.add_argument("--mavlink", metavar="OUT", default=None,
                   help="send the diagnosis status stream to udpout:HOST:PORT (e.g. udpout:127.0.0.1:14550), "
                        "or 'none' for the .tlog only")
    m.add_argument("--telemetry", metavar="OUT", default=None,
                   help="also publish the simulated autopilot's telemetry (ATTITUDE, VFR_HUD, AOA_SSA, ...) to "
                        "udpout:HOST:PORT or 'none' (.tlog only); `uav-fdi monitor` consumes it")
    m.add_argument("--sysid", type=int, default=None,
                   help="with --mavlink or --telemetry: MAVLink system id of the aircraft (default 1)")
    m.add_argument("--status-rate-hz", type=float, default=None,
                   help="with --mavlink: rate of the estimated positions, residuals and fault mask (default 10)")
    m.add_argument("--heartbeat-hz", type=float, default=None, help="with --mavlink: HEARTBEAT rate (default 1)")
    m.add_argument("--telemetry-rate-hz", type=float, default=None,
                   help="with --telemetry: rate of the telemetry the monitor needs (default: the loop rate)")
    m.add_argument("--realtime", action="store_true", help="pace the flight at the wall clock (for a live GCS)")
    m.add_argument("--speed", type=float, default=None,
                   help="with --realtime: times faster than real time (default 1)")
    p.set_defaults(func=run)


#: Pacing factors of --realtime (a tiny factor would pace a flight for longer than anyone waits).
MIN_SPEED, MAX_SPEED = 0.01, 1000.0

#: Options that apply only together with another: option -> (attribute, the option it needs, needed attribute).
_NEEDS = (
    ("--speed", "speed", "--realtime", ("realtime",)),
    ("--status-rate-hz", "status_rate_hz", "--mavlink", ("mavlink",)),
    ("--heartbeat-hz", "heartbeat_hz", "--mavlink", ("mavlink",)),
    ("--telemetry-rate-hz", "telemetry_rate_hz", "--telemetry", ("telemetry",)),
    ("--sysid", "sysid", "--mavlink or --telemetry", ("mavlink", "telemetry")),
)


def check_options(args) -> None:
    """Options given without the option they belong to are an error, not silently ignored."""
    for opt, attr, needs, needed in _NEEDS:
        if getattr(args, attr) is not None and not any(getattr(args, n) not in (None, False) for n in needed):
            raise UserInputError(f"{opt}: only applies with {needs}; add {needs.split(' or ')[0]} or remove {opt}")
    # the rates are checked against the loop rate by fly_with_mavlink, before the flight
    if args.speed is not None and not (math.isfinite(args.speed) and args.speed > 0):
        raise UserInputError(f"--speed: expected a positive number, got {args.speed:g}")
    if args.speed is not None and not MIN_SPEED <= args.speed <= MAX_SPEED:  # 1e-300 would never end
        raise UserInputError(f"--speed: {args.speed:g} is out of range; allowed: [{MIN_SPEED:g}, {MAX_SPEED:g}] "
                             "times real time")
    if args.sysid is not None and not 1 <= args.sysid <= 255:
        raise UserInputError(f"--sysid: must be 1..255, got {args.sysid}")


def _fly(args, sc):
    from uav_fdi.runtime.loop import fly

    if args.mavlink is None and args.telemetry is None and not args.realtime:
        return fly(sc, backend=args.backend, log_dir=args.log_dir)
    from uav_fdi.mavlink.flight import fly_with_mavlink

    return fly_with_mavlink(sc, backend=args.backend, log_dir=args.log_dir, mavlink=args.mavlink,
                            telemetry=args.telemetry, sysid=1 if args.sysid is None else args.sysid,
                            status_rate_hz=10.0 if args.status_rate_hz is None else args.status_rate_hz,
                            heartbeat_hz=1.0 if args.heartbeat_hz is None else args.heartbeat_hz,
                            telemetry_rate_hz=args.telemetry_rate_hz, realtime=args.realtime,
                            speed=1.0 if args.speed is None else args.speed)


def run(args) -> int:
    """Run ``uav-fdi fly`` with the parsed options; the exit code.

    Parameters
    ----------
    args : argparse.Namespace
        The options parsed by the parser that :func:`register` builds.

    Returns
    -------
    int
        The exit code (0 on success).
    """
    from uav_fdi.runtime.scenario import load_scenario

    from uav_fdi.runtime.loop import check_log_dir

    check_options(args)
    sc = load_scenario(args.scenario, aircraft=args.aircraft)
    if args.uncalibrated:
        from uav_fdi.runtime.scenario import with_diagnosis

        sc = with_diagnosis(sc, uncalibrated=True)
    from uav_fdi.runtime.loop import check_calibrated

    check_calibrated(sc)
    for v, where in ((args.status_rate_hz, "--status-rate-hz"), (args.heartbeat_hz, "--heartbeat-hz"),
                     (args.telemetry_rate_hz, "--telemetry-rate-hz")):
        if v is not None:
            from uav_fdi.mavlink.link import check_rate  # pymavlink loads only for a MAVLink flight (30 ms)

            check_rate(v, where, sc.rate_hz)
    from uav_fdi.validation import output_path

    output_path(args.log_dir or "logs", "--log-dir", folder=True)  # all options checked: only now is it made
    check_log_dir(args.log_dir)
    res = _fly(args, sc)
    s = res.summary
    if args.json:
        sys.stdout.write(json.dumps(s) + "\n")
        return 0 if s["aborted"] is None else 1
    w = sys.stdout.write
    w(f"{s['scenario']} on {s['backend']}: {s['duration_s']:g} s at {s['rate_hz']:g} Hz, turbulence "
      f"{s['turbulence']}, sensor noise {'on' if s['sensor_noise'] else 'off'}\n")
    if s["aborted"]:
        w(f"ABORTED: {s['aborted']}\n")
    e = s["max_abs_tracking_error"]

    def f(v, unit):
        return "n/a (no settled window)" if v is None else f"{v:.3f} {unit}"

    w(f"max |tracking error| (after {s['settle_window_s']:g} s settling): airspeed {f(e['airspeed_mps'], 'm/s')}, "
      f"altitude {f(e['altitude_m'], 'm')}, bank {f(e['bank_deg'], 'deg')}\n")
    w("saturated fraction: " + ", ".join(f"{k} {v:.3f}" for k, v in s["saturated_fraction"].items()) + "\n")
    w("command range: " + ", ".join(f"{k} [{a:.3g}, {b:.3g}]" for k, (a, b) in s["command_range"].items())
      + f" ({s['command_range_units']})\n")
    w(f"gain schedule: {s['gain_schedule']['source']} at {s['gain_schedule']['airspeeds_mps']} m/s\n")
    from uav_fdi.diagnosis.metrics import diagnosis_lines

    for line in diagnosis_lines(s):
        w(line + "\n")
    w(f"log: {s['log']}\nsummary: {s['summary_file']}\n")
    for key, tlog, label in (("mavlink_status", "tlog", "mavlink status"),
                             ("mavlink_telemetry", "telemetry_tlog", "mavlink telemetry")):
        if key in s:
            r = s[key]
            net = (f" to {r['output']}: {r['datagrams_sent']} sent, {r['datagrams_dropped']} dropped"
                   if "output" in r else " (no network output)")
            w(f"{label}: {r['messages']} messages{net}; tlog {s[tlog]}\n")
    if "realtime" in s:
        w(f"realtime: x{s['realtime']['speed']:g}, {s['realtime']['late_steps']} steps behind schedule\n")
    return 0 if s["aborted"] is None else 1
