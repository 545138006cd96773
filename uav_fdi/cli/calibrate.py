"""``uav-fdi calibrate``: observer design choice and thresholds from fault-free flights (:mod:`uav_fdi.studies.calibrate`)."""

from __future__ import annotations

import json
import math
import sys

from uav_fdi.errors import UserInputError

__all__ = ["register"]


def _csv(conv, name):
    def parse(text):
        try:
            vals = [conv(t) for t in text.split(",") if t.strip()]
        except ValueError:
            raise UserInputError(f"{name}: expected a comma-separated list, got {text!r}") from None
        if not vals:
            raise UserInputError(f"{name}: give at least one value")
        return vals
    return parse


def _run_calibrate(args) -> int:
    from uav_fdi.diagnosis.config import fdi_file
    from uav_fdi.studies.calibrate import calibrate, write_fdi_file

    backends = _csv(str, "--backends")(args.backends)
    bad = [b for b in backends if b not in ("builtin", "jsbsim")]
    if bad:
        raise UserInputError(f"--backends: unknown back-end(s) {', '.join(bad)}; choose from builtin, jsbsim")
    from uav_fdi.validation import MAX_AIRSPEED_MPS, integer, number, output_path

    seeds = [integer(v, "--seeds", lo=0, hi=2**32 - 1) for v in _csv(int, "--seeds")(args.seeds)]
    speeds = [number(v, "--airspeeds-mps", lo=0.0, lo_open=True, hi=MAX_AIRSPEED_MPS, unit="m/s")
              for v in _csv(float, "--airspeeds-mps")(args.airspeeds_mps)]
    if len(seeds) * len(speeds) * len(backends) > 1000:
        raise UserInputError(f"--seeds, --airspeeds-mps, --backends: {len(seeds) * len(speeds) * len(backends)} "
                             "calibration flight groups, more than the 1000 allowed; give fewer values")
    if not (math.isfinite(args.duration_s) and args.duration_s >= 15.0):
        raise UserInputError(f"--duration-s: give at least 15 s (the logic arms at 8 s), got {args.duration_s}")
    if args.duration_s > 3600.0:
        raise UserInputError(f"--duration-s: {args.duration_s:g} s is out of range; allowed: [15, 3600] s")
    if not (math.isfinite(args.margin) and 1.0 <= args.margin <= 100.0):
        raise UserInputError(f"--margin: must be in [1, 100], got {args.margin}")
    out = output_path(args.out if args.out else fdi_file(args.aircraft), "--out", overwrite=True)  # before the flights

    def progress(f):
        if not args.json:
            print(f"  flown: {f['backend']} {f['airspeed_mps']:g} m/s, turbulence {f['turbulence']}, seed {f['seed']}",
                  file=sys.stderr, flush=True)

    cfg = calibrate(args.aircraft, backends=tuple(backends), airspeeds=tuple(speeds), seeds=tuple(seeds),
                    duration_s=args.duration_s, margin=args.margin, progress=progress,
                    throttle_channel=args.throttle_channel)
    write_fdi_file(cfg, out)
    report = {"written": str(out), "thresholds": dict(zip(
        ("throttle_pct", "aileron_right_deg", "aileron_left_deg", "elevator_right_deg", "elevator_left_deg",
         "rudder_deg"), [cfg.sigma[0] * 100] + [math.degrees(v) for v in cfg.sigma[1:]])),
        "kappa": list(cfg.kappa), "bandwidths_rad_s": list(cfg.bandwidths_rad_s),
        "free_pole_rad_s": cfg.free_pole_rad_s, "calibration": cfg.notes}
    if args.json:
        print(json.dumps(report))
    else:
        print(f"wrote {out}")
        for k, v in report["thresholds"].items():
            print(f"  threshold floor {k:<20} {v:8.3f}")
        print("  kappa " + ", ".join(f"{v:.2f}" for v in cfg.kappa))
    return 0


def register(sub) -> None:
    """Add the ``calibrate`` sub-command to the ``uav-fdi`` parser's sub-parsers ``sub``."""
    p = sub.add_parser("calibrate", help="set the diagnosis thresholds from fault-free flights",
                       description="Choose the observer bandwidth and free pole (analytic), fly fault-free flights "
                                   "(calm air with manoeuvres at each airspeed; light and moderate turbulence) and "
                                   "write thresholds to aircraft/<name>/fdi.toml (or --out).")
    p.add_argument("--aircraft", default="aerosonde", help="aircraft folder name or path (default: aerosonde)")
    p.add_argument("--backends", default="builtin,jsbsim", help="comma-separated back-ends (default: both)")
    p.add_argument("--airspeeds-mps", default="20,25,30", help="trim airspeeds of the calm-air flights (m/s)")
    p.add_argument("--seeds", default="11,12,13", help="comma-separated seeds (noise and turbulence)")
    p.add_argument("--duration-s", type=float, default=60.0, help="length of each flight, s (default 60)")
    p.add_argument("--margin", type=float, default=1.25, help="factor on the measured peaks (default 1.25)")
    p.add_argument("--throttle-channel", choices=["accelerometer", "uidfo"], default="accelerometer",
                   help="throttle residual: the accelerometer parity equation (default) or the paper's UIDFO")
    p.add_argument("--out", help="write here instead of aircraft/<name>/fdi.toml")
    p.add_argument("--json", action="store_true", help="print one JSON object with the result")
    p.set_defaults(func=_run_calibrate)
