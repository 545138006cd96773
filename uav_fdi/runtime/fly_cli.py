"""The ``uav-fdi fly`` sub-command: fly a scenario file, write a log, report.

``uav-fdi fly SCENARIO.toml [--backend B] [--log-dir DIR] [--json]``

Text output: one line per figure; ``--json``: exactly one JSON object with
``scenario``, ``backend``, ``duration_s``, ``max_abs_tracking_error``
(``airspeed_mps``, ``altitude_m``, ``bank_deg``; true state against the
commanded reference, after each command has had 15 s to settle),
``saturated_fraction`` (per actuator), ``log`` (path of the ``.npz`` log)
and more (see :func:`uav_fdi.runtime.loop.fly`).
"""

from __future__ import annotations

import json
import sys

from uav_fdi.runtime.scenario import BACKENDS

__all__ = ["register", "run"]


def register(subparsers) -> None:
    """Add the ``fly`` sub-command to an argparse sub-parsers object."""
    p = subparsers.add_parser(
        "fly", help="fly a scenario file in closed loop and write a log",
        description="Fly a TOML scenario (trim, autopilot references, turbulence, sensor noise) in closed loop "
                    "on a dynamics back-end at the scenario's rate; write the time series (.npz) and a JSON "
                    "summary into the log folder and print the tracking figures.",
    )
    p.add_argument("scenario", help="scenario TOML file (examples in scenarios/)")
    p.add_argument("--backend", choices=list(BACKENDS), default=None,
                   help="dynamics back-end, overriding the scenario's `backend`")
    p.add_argument("--log-dir", default=None, help="folder for the log files (default: logs/ in the current folder)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object instead of text")
    p.set_defaults(func=run)


def run(args) -> int:
    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import load_scenario

    sc = load_scenario(args.scenario)
    res = fly(sc, backend=args.backend, log_dir=args.log_dir)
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
    w(f"log: {s['log']}\nsummary: {s['summary_file']}\n")
    return 0 if s["aborted"] is None else 1
