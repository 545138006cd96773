"""``uav-fdi trim``: trim and linearise at a flight condition; report modes and isolability."""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from uav_fdi.errors import UserInputError

__all__ = ["register"]


def _trim_payload(lm, backend_name: str) -> dict:
    from uav_fdi.linear.isolability import isolability_report
    from uav_fdi.linear.modes import named_modes

    d = lm.to_dict()
    return {
        "aircraft": d["aircraft"],
        "backend": backend_name,
        "package_version": d["package_version"],
        "flight_condition": d["flight_condition"],
        "trim_method": d["trim_method"],
        "state_names": d["state_names"],
        "state_units": d["state_units"],
        "input_names": d["input_names"],
        "input_units": d["input_units"],
        "x": d["x"],
        "u": d["u"],
        "A": d["A"],
        "B": d["B"],
        "residual": d["residual"],
        "modes": named_modes(lm.A),
        "isolability": isolability_report(lm.A, lm.B),
    }


def _print_trim_text(payload: dict, out) -> None:
    fc = payload["flight_condition"]
    w = out.write
    w(f"{payload['aircraft']} on {payload['backend']}: {fc['airspeed_mps']:g} m/s, {fc['altitude_m']:g} m, "
      f"bank {fc['bank_deg']:g} deg (trim: {payload['trim_method']})\n\n")
    w("trim state\n")
    for n, u, v in zip(payload["state_names"], payload["state_units"], payload["x"]):
        shown = f"{math.degrees(v):10.4f} deg" if u == "rad" else (
            f"{math.degrees(v):10.4f} deg/s" if u == "rad/s" else f"{v:10.4f} {u}")
        w(f"  {n:>6} {shown}\n")
    w("trim inputs\n")
    for n, u, v in zip(payload["input_names"], payload["input_units"], payload["u"]):
        shown = f"{math.degrees(v):10.4f} deg" if u == "rad" else f"{v:10.4f}"
        w(f"  {n:>15} {shown}\n")
    w("residual accelerations: " + ", ".join(f"{k} {v:.2e}" for k, v in payload["residual"].items()) + "\n\n")
    with np.printoptions(precision=4, suppress=True, linewidth=150):
        w("A =\n" + str(np.array(payload["A"])) + "\n")
        w("B =\n" + str(np.array(payload["B"])) + "\n\n")
    w("modes\n")
    for name, m in payload["modes"].items():
        ev = ", ".join(f"{re:.4f}{im:+.4f}j" for re, im in m["eigenvalues"])
        w(f"  {name:>12}: {ev}   wn {m['natural_frequency_rad_s']:.3f} rad/s, damping {m['damping']:.3f}\n")
    iso = payload["isolability"]
    w(f"\nisolability: rank(B) {iso['rank_B']}, cond(B) {iso['cond_B']:.3g}, smallest column angle "
      f"{iso['min_column_angle_deg']:.2f} deg ({iso['min_pair']})\n")
    for pair, ang in iso["column_angles_deg"].items():
        w(f"  {pair:<30} {ang:7.2f} deg\n")
    for g in iso["groups"]:
        z = g["invariant_zeros"]
        w(f"  group {{{', '.join(g['inputs'])}}}: rank(C B) {g['rank_CB']}, invariant zeros "
          f"{'none' if not z else z}\n")


def _cmd_trim(args) -> int:
    from uav_fdi.linear.linearize import trim_and_linearize
    from uav_fdi.linear.trim import validate_condition
    from uav_fdi.validation import output_path

    validate_condition(args.airspeed_mps, args.altitude_m, math.radians(args.bank_deg))
    out = output_path(args.out, "--out", overwrite=True) if args.out else None  # checked before the trim
    lm = trim_and_linearize(args.backend, args.airspeed_mps, args.altitude_m, math.radians(args.bank_deg),
                            aircraft=args.aircraft)
    if out is not None:
        try:
            lm.save(out)
        except OSError as exc:
            raise UserInputError(f"--out: cannot write {out} ({exc.strerror}); choose another path") from None
    payload = _trim_payload(lm, args.backend)
    if args.json:
        sys.stdout.write(json.dumps(payload) + "\n")
    else:
        _print_trim_text(payload, sys.stdout)
        if args.out:
            sys.stdout.write(f"\nwrote {args.out}\n")
    return 0


def _positive(name):
    # argparse prefixes the message with "argument NAME:", so the message does not repeat the name
    def conv(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        return v
    return conv


def register(sub) -> None:
    """Add the ``trim`` sub-command to the ``uav-fdi`` parser's sub-parsers ``sub``."""
    p = sub.add_parser("trim", help="trim and linearise at a flight condition",
                       description="Trim at an airspeed, altitude and bank angle, linearise (A 9x9, B 9x6 by "
                                   "central differences) and report modes and isolability.")
    p.add_argument("--backend", choices=["builtin", "jsbsim"], default="builtin",
                   help="dynamics back-end (default: builtin)")
    p.add_argument("--airspeed-mps", type=_positive("--airspeed-mps"), required=True, help="true airspeed, m/s")
    p.add_argument("--altitude-m", type=_positive("--altitude-m"), required=True, help="altitude above sea level, m")
    p.add_argument("--bank-deg", type=_positive("--bank-deg"), default=0.0,
                   help="bank angle of a steady level turn, deg (default 0: straight and level)")
    p.add_argument("--aircraft", default="aerosonde", help="aircraft folder name or path (default: aerosonde)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object instead of text")
    p.add_argument("--out", help="also write the trim point and linear model to this JSON file")
    p.set_defaults(func=_cmd_trim)
