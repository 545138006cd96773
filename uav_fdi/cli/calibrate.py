"""``uav-fdi calibrate``: observer design choice and thresholds from fault-free flights (:mod:`uav_fdi.studies.calibrate`)."""

from __future__ import annotations

import json
import math
import sys

from uav_fdi import defaults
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
    from uav_fdi.aircraft.params import resolve_aircraft
    from uav_fdi.diagnosis.config import fdi_file
    from uav_fdi.studies.calibrate import (MIN_ALTITUDE_M, CalibrationInterrupted, calibrate, default_work_dir,
                                           write_fdi_file)

    backends = _csv(str, "--backends")(args.backends)
    bad = [b for b in backends if b not in ("builtin", "jsbsim")]
    if bad:
        raise UserInputError(f"--backends: unknown back-end(s) {', '.join(bad)}; choose from builtin, jsbsim")
    from uav_fdi.validation import MAX_AIRSPEED_MPS, MAX_ALTITUDE_M, integer, number, output_path

    seeds = [integer(v, "--seeds", lo=0, hi=2**32 - 1) for v in _csv(int, "--seeds")(args.seeds)]
    speeds = None
    if args.airspeeds_mps is not None:
        speeds = [number(v, "--airspeeds-mps", lo=0.0, lo_open=True, hi=MAX_AIRSPEED_MPS, unit="m/s")
                  for v in _csv(float, "--airspeeds-mps")(args.airspeeds_mps)]
    n_groups = len(seeds) * (3 if speeds is None else len(speeds)) * len(backends)
    if n_groups > 1000:
        raise UserInputError(f"--seeds, --airspeeds-mps, --backends: {n_groups} "
                             "calibration flight groups, more than the 1000 allowed; give fewer values")
    altitude = None
    if args.altitude_m is not None:
        altitude = number(args.altitude_m, "--altitude-m", lo=MIN_ALTITUDE_M, hi=MAX_ALTITUDE_M - 10.0, unit="m",
                          fix=f"give an altitude within {MIN_ALTITUDE_M:g}..{MAX_ALTITUDE_M - 10.0:g} m (the "
                              "calibration manoeuvres climb 10 m), or leave --altitude-m out (100 m)")
    estimators = _csv(str, "--estimators")(args.estimators)  # checked by calibrate, before any flight
    if not (math.isfinite(args.duration_s) and args.duration_s >= 15.0):
        raise UserInputError(f"--duration-s: give at least 15 s (the logic arms at 8 s), got {args.duration_s}")
    if args.duration_s > 3600.0:
        raise UserInputError(f"--duration-s: {args.duration_s:g} s is out of range; allowed: [15, 3600] s")
    if not (math.isfinite(args.margin) and 1.0 <= args.margin <= 100.0):
        raise UserInputError(f"--margin: must be in [1, 100], got {args.margin}")
    aircraft = resolve_aircraft(args.aircraft, "--aircraft")
    out = output_path(args.out if args.out else fdi_file(aircraft), "--out", overwrite=True)  # before the flights
    work = output_path(args.work_dir if args.work_dir else default_work_dir(aircraft, out), "--work-dir",
                       folder=True, create=False)
    try:
        cfg = calibrate(aircraft, backends=tuple(backends), airspeeds=None if speeds is None else tuple(speeds),
                        seeds=tuple(seeds), duration_s=args.duration_s, margin=args.margin,
                        throttle_channel=args.throttle_channel, altitude_m=altitude, estimators=tuple(estimators),
                        work_dir=work, show_progress=True, stream=sys.stderr)
    except CalibrationInterrupted as exc:
        print(str(exc), file=sys.stderr)
        return 130
    write_fdi_file(cfg, out, work_dir=work)  # the work folder goes once the files are written
    report = {"written": str(out), "thresholds": dict(zip(
        ("throttle_pct", "aileron_right_deg", "aileron_left_deg", "elevator_right_deg", "elevator_left_deg",
         "rudder_deg"), [cfg.sigma[0] * 100] + [math.degrees(v) for v in cfg.sigma[1:]])),
        "kappa": list(cfg.kappa), "bandwidths_rad_s": list(cfg.bandwidths_rad_s),
        "free_pole_rad_s": cfg.free_pole_rad_s, "calibration": cfg.notes}
    if args.json:
        print(json.dumps(report))
    else:
        env, notes = cfg.notes["envelope"], cfg.notes
        print(f"wrote {out}")
        print(f"  airspeeds {', '.join(f'{v:g}' for v in notes['airspeeds_mps'])} m/s ({env['airspeeds']}), "
              f"turbulence flights at {env['turbulence_airspeed_mps']:g} m/s, altitude {env['altitude_m']:g} m; "
              f"{notes['flights_flown']} flights flown, {notes['flights_reused']} reused, "
              f"{notes['wall_time_s']:g} s")
        for k, v in report["thresholds"].items():
            print(f"  threshold floor {k:<20} {v:8.3f}")
        print("  kappa " + ", ".join(f"{v:.2f}" for v in cfg.kappa))
        for est in [e for e in notes["estimators"] if e != "uidfo"]:
            print(f"  [{est}] threshold " + ", ".join(f"{v:g}" for v in notes[est]["threshold"].values())
                  + "; kappa " + ", ".join(f"{v:.2f}" for v in notes[est]["kappa"].values()))
    return 0


def register(sub) -> None:
    """Add the ``calibrate`` sub-command to the ``uav-fdi`` parser's sub-parsers ``sub``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers object of the ``uav-fdi`` parser
        (``parser.add_subparsers()``), to which the sub-command is added.
    """
    p = sub.add_parser("calibrate", help="set the diagnosis thresholds from fault-free flights",
                       description="Choose the observer bandwidth and free pole (analytic), fly fault-free flights "
                                   "(calm air with manoeuvres at each airspeed; light and moderate turbulence) at "
                                   "airspeeds and an altitude where the aircraft trims, for the UIDFO, SMO and SOSM "
                                   "estimators, and write thresholds to aircraft/<name>/fdi.toml (or --out).  "
                                   "Finished flights are kept in --work-dir: the same command after a failure or "
                                   "Ctrl-C flies only the rest.")
    p.add_argument("--aircraft", default="aerosonde", help="aircraft folder name or path (default: aerosonde)")
    p.add_argument("--backends", default="builtin,jsbsim", help="comma-separated back-ends (default: both)")
    p.add_argument("--airspeeds-mps", default=None,
                   help="trim airspeeds of the calm-air flights (m/s); the turbulence flights fly the middle one "
                        "(default: searched where the aircraft trims with margin, e.g. 20,25,30 for aerosonde)")
    p.add_argument("--altitude-m", type=float, default=None,
                   help="altitude of every calibration flight, m (default 100, where the aircraft trims)")
    p.add_argument("--estimators", default="uidfo,smo,sosm",
                   help="estimators to calibrate: uidfo ([logic] and the noise model, required), smo ([smo]), "
                        "sosm ([sosm]) (default: all three)")
    p.add_argument("--seeds", default="11,12,13", help="comma-separated seeds (noise and turbulence)")
    p.add_argument("--duration-s", type=float, default=defaults.CALIBRATION_DURATION_S,
                   help=f"length of each flight, s (default {defaults.CALIBRATION_DURATION_S:g})")
    p.add_argument("--margin", type=float, default=defaults.CALIBRATION_MARGIN,
                   help=f"factor on the measured peaks (default {defaults.CALIBRATION_MARGIN:g})")
    p.add_argument("--throttle-channel", choices=["accelerometer", "uidfo"], default="accelerometer",
                   help="throttle residual: the accelerometer parity equation (default) or the paper's UIDFO")
    p.add_argument("--out", help="write here instead of aircraft/<name>/fdi.toml")
    p.add_argument("--work-dir", help="keep each finished flight here, so that a rerun after a failure or Ctrl-C "
                                      "flies only the rest; removed on success (default: .calibration-<aircraft> "
                                      "beside --out, or beside the aircraft folder)")
    p.add_argument("--json", action="store_true", help="print one JSON object with the result")
    p.set_defaults(func=_run_calibrate)
