"""Fly the UIDFO and the sliding mode observer estimators side by side and write docs/smo-vs-uidfo.md.

Usage (from the repository root)::

    python benchmarks/smo_comparison.py [--out docs/smo-vs-uidfo.md] [--calibrate] [--no-fault-free]

The faulted flights are the isolation-table cases of ``tests/test_isolation_table.py``
(``isolation_case``: trim 25 m/s at 100 m, light turbulence, sensor noise, seed 5, onset
12 s, 17 s flights, every actuator and fault type), flown on every available back-end
once with ``[diagnosis] estimator = "uidfo"`` and once with ``"smo"``; the fault-free
campaign is that module's too (20 one-minute flights, moderate turbulence).  Flights run
in two forked processes (the test module's ``flights``).

``--calibrate`` first reruns the SMO threshold calibration
(:func:`uav_fdi.studies.calibrate.calibrate_smo`, ~30 one-minute flights), prints
the values to commit in ``fdi.toml`` ``[smo]`` and reports them; the
comparison flights always use the committed values.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from uav_fdi.threads import limit_blas_threads  # noqa: E402

limit_blas_threads()  # before numpy loads: one BLAS thread per flight process

import numpy as np  # noqa: E402
import test_isolation_table as T  # noqa: E402

from uav_fdi.aircraft.params import ACTUATOR_NAMES  # noqa: E402
from uav_fdi.diagnosis import smo_residuals as S  # noqa: E402
from uav_fdi.diagnosis.config import load_fdi_defaults  # noqa: E402
from uav_fdi.studies.calibrate import calibrate_smo  # noqa: E402

__all__ = ["comparison_specs", "observer_throttle_specs", "fault_free_comparison_specs", "main"]

ESTIMATORS = ("smo", "uidfo")
_STUCK = ("stuck_at", "stuck")


def comparison_specs(backends=None):
    """``((estimator, backend, actuator, fault type), backend, scenario)`` for every isolation cell."""
    out = []
    for est in ESTIMATORS:
        for b in backends or T.BACKENDS:
            for a in ACTUATOR_NAMES:
                for ft in T.FAULT_TYPES:
                    faults, cmds = T.isolation_case(a, ft)
                    out.append(((est, b, a, ft), b, T.scenario_dict(f"cmp-{est}-{a}-{ft}", faults, cmds,
                                                                    diagnosis={"estimator": est})))
    return out


def observer_throttle_specs(backends=None):
    """The throttle cells with ``throttle_channel = "uidfo"``: the SMO's own throttle residual."""
    out = []
    for est in ("smo",):
        for b in backends or T.BACKENDS:
            for ft in T.FAULT_TYPES:
                faults, cmds = T.isolation_case("throttle", ft)
                out.append(((est, "observer-throttle", b, ft), b, T.scenario_dict(
                    f"cmp-{est}-throttle-{ft}-observer", faults, cmds,
                    diagnosis={"estimator": est, "throttle_channel": "uidfo"})))
    return out


def fault_free_comparison_specs(backends=None):
    """The fault-free campaign of the test module, with each estimator."""
    out = []
    for est in ESTIMATORS:
        for (_, b, s), be, d in T.fault_free_specs():
            if be in (backends or T.BACKENDS):
                d = dict(d, diagnosis={"estimator": est})
                out.append(((est, "fault-free", b, s), be, d))
    return out


def _t(v, fmt="{:.2f}"):
    return "—" if v is None else fmt.format(v)


def _cell(r, a):
    f = T.figures(r)
    s = r["summary"]
    if f["isolated"] == a:
        iso = a
    elif f["isolated"]:
        iso = f"**{f['isolated']}**"
    else:
        iso = "detected, not isolated" if s["detected"] else "not detected"
    j = ACTUATOR_NAMES.index(a)
    rmse = s["estimation_rmse_deg"][a]
    return (f"{_t(f['detection_delay_s'])} | {iso} | {_t(f['isolation_delay_s'])} | "
            f"{_t(rmse, '{:.2f}')} {T._UNIT[j]} | {f['false_alarms']}")


def isolation_rows(R, backend):
    rows = ["| actuator | fault | departure (s) | SMO: detection delay (s) | isolated | isolation delay (s) | "
            "estimate RMSE | false alarms | UIDFO: detection delay (s) | isolated | isolation delay (s) | "
            "estimate RMSE | false alarms |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    notes = []
    for a in ACTUATOR_NAMES:
        for ft in T.FAULT_TYPES:
            rs, ru = R[("smo", backend, a, ft)], R[("uidfo", backend, a, ft)]
            dep = T.figures(rs)["departure_time_s"]
            rows.append(f"| {a} | {ft} | {_t(dep)} | {_cell(rs, a)} | {_cell(ru, a)} |")
            for est, r in (("SMO", rs), ("UIDFO", ru)):
                if r["summary"]["isolated"] != a:
                    notes.append(f"* {est}, {a} {ft}: {T.why_not_isolated(r, a)}")
    return rows, notes


def score(R, est, backend, types=None):
    """(isolated right, cells, median isolation delay, max isolation delay, false alarms) over the cells."""
    ok, delays, fa, n = 0, [], 0, 0
    for a in ACTUATOR_NAMES:
        for ft in types or T.FAULT_TYPES:
            r = R[(est, backend, a, ft)]
            f = T.figures(r)
            n += 1
            fa += f["false_alarms"]
            if f["isolated"] == a:
                ok += 1
                if f["isolation_delay_s"] is not None:
                    delays.append(f["isolation_delay_s"])
    med = float(np.median(delays)) if delays else None
    return ok, n, med, (max(delays) if delays else None), fa


def _user(d):
    return " | ".join(f"{d[a]:.3f}" for a in ACTUATOR_NAMES)


def _committed():
    """The committed calibration record with the thresholds and kappa of fdi.toml [smo]."""
    cfg = load_fdi_defaults("aerosonde")
    scale = [100.0] + [180.0 / math.pi] * 5
    return dict(S.SMO_CALIBRATION, threshold={a: round(v * u, 3) for a, v, u in zip(ACTUATOR_NAMES, cfg.smo_sigma, scale)},
                kappa={a: round(v, 3) for a, v in zip(ACTUATOR_NAMES, cfg.smo_kappa)})


def calibration_section(cal):
    src = cal if cal is not None else _committed()
    L = ["## Thresholds used for the SMO", "",
         "Same method as `uav-fdi calibrate` steps 2 and 3 (`calibrate_smo` in "
         "`uav_fdi/studies/calibrate.py` reuses its helpers), with the SMO estimator: floors = "
         f"{src['margin']:g} x the persistence-filtered ({src['persist_s']:g} s) fault-free peak after arming "
         f"({src['arm_after_s']:g} s) over calm-air flights with the calibration manoeuvres at "
         f"{'/'.join(f'{v:g}' for v in src['airspeeds_mps'])} m/s, seeds "
         f"{', '.join(map(str, src['seeds']))}, {src['duration_s']:g} s, sensor noise, on "
         f"{' and '.join(src['backends'])}; kappa = {src['kappa_margin']:g} x the factor on the running RMS "
         "needed in light and moderate turbulence at 25 m/s (at least 4).  Persistence, hold, RMS window and "
         "arming are those of `aircraft/aerosonde/fdi.toml`.  One set of values for both back-ends, as for "
         "the UIDFO.", "",
         "One departure from the UIDFO's method: the right and left aileron, and the right and left elevator, "
         "take the larger peak and the larger kappa of their pair (`symmetric_pairs`).  Their residuals are "
         "driven equally and oppositely by manoeuvres and gusts, and the derived table tells right from left "
         "only by a 2-3 % difference in G, so the side with the lower threshold decides.  With unequal values "
         "from the three seeds (aileron floors 1.218 / 1.363 deg; a roll-out in moderate turbulence then "
         "needed kappa 7.17 on the right aileron and none on the left: kappa 10.75 / 6.54) the JSBSim "
         "right-aileron stuck_at case was isolated as aileron_left.", ""]
    if cal is not None:
        L += [f"Calibration rerun by this script: {len(cal['flights'])} flights, {cal['wall_time_s']:.0f} s wall.", ""]
    else:
        L += ["Peaks committed in `SMO_CALIBRATION`, floors and kappa in `aircraft/aerosonde/fdi.toml` `[smo]` "
              "(`python benchmarks/smo_comparison.py --calibrate` reruns the calibration).", ""]
    L += ["| | " + " | ".join(["throttle %"] + [f"{a} deg" for a in ACTUATOR_NAMES[1:]]) + " |",
          "|---" * 7 + "|"]
    for b, v in src["peak_by_backend"].items():
        L.append(f"| calm-air peak, {b} | {_user(v)} |")
    L += [f"| calm-air peak (max) | {_user(src['peak'])} |",
          f"| **SMO floor** | {_user(src['threshold'])} |",
          f"| SMO kappa needed | {_user(src['kappa_needed'])} |",
          f"| **SMO kappa** | {_user(src['kappa'])} |"]
    return L


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "smo-vs-uidfo.md"))
    ap.add_argument("--calibrate", action="store_true", help="rerun the SMO threshold calibration first")
    ap.add_argument("--no-fault-free", action="store_true", help="skip the fault-free campaign")
    args = ap.parse_args(argv)
    cal = None
    if args.calibrate:
        cal = calibrate_smo(progress=lambda f: print("  calibration flight", json.dumps(f), flush=True))
        print("fdi.toml [smo] threshold =", {a: cal["threshold"][a] for a in ACTUATOR_NAMES})
        print("fdi.toml [smo] kappa =", {a: cal["kappa"][a] for a in ACTUATOR_NAMES})
    wall0 = time.perf_counter()
    specs = (comparison_specs() + observer_throttle_specs()
             + ([] if args.no_fault_free else fault_free_comparison_specs()))
    R = T.flights(specs)
    wall = time.perf_counter() - wall0
    any_u = R[("uidfo", T.BACKENDS[0], "rudder", "stuck_at")]
    any_s = R[("smo", T.BACKENDS[0], "rudder", "stuck_at")]
    thr_u = np.asarray(any_u["summary"]["thresholds"]) * T._USER
    thr_s = np.asarray(any_s["summary"]["thresholds"]) * T._USER
    L = ["# Sliding mode observers vs UIDFO on the UAV", "",
         f"Generated by `python benchmarks/smo_comparison.py` ({_dt.date.today().isoformat()}, {len(R)} flights, "
         f"{wall:.0f} s wall on 2 processes).  Estimator: `uav_fdi/diagnosis/smo_residuals.py` "
         "(`SMOResidualGenerator`, `design_group_smos`, `dc_signatures_smo`, `smo_diagnosis`; select it in a "
         "scenario with `[diagnosis] estimator = \"smo\"`).  Tests: `tests/test_smo_uav.py` (linear "
         "reconstruction; nonlinear stuck-at faults on both back-ends).  Design report of the two observers: "
         "`uav-fdi design --method smo --trim trim/builtin_25mps_100m.json` (`docs/smo-design.md`).", "",
         "## Design", "",
         "* Two Edwards-Spurgeon observers (`DiscreteSMO`, chapter 4 LMI design, W = 0.08 I, V = 0.2 I), the "
         "paper's two groups: observer 1 reconstructs throttle, aileron_right, elevator_right (the other group "
         "known = expected positions), observer 2 the reverse.  Deviation coordinates about the trim, C = I.  "
         "Gust directions (unit V, alpha, beta rates; alpha, beta only with the throttle) are added to M, as "
         "for the UIDFO.",
         "* rho = 1.5 x `rho_bound(alpha = 1)` = 1.5 x ||P0 C M||: sliding is guaranteed for unknown inputs up "
         "to norm 1 (throttle fraction, rad, gust rates), above any actuator deviation (surfaces +-25 deg = "
         "0.44 rad).  delta = rho / 1000 rad/s: inside the boundary layer the injection is the linear gain "
         "rho/delta on e_y (G_n = P0^-1 with C = I), and the reconstruction's DC gain is "
         "M^+ w (wI + G_l - A)^-1 M with w = 1000 rad/s (close to I, see G below).",
         "* Residual r = LP(f_hat) - LP(L(u_exp - u0)), LP first order at 3 rad/s (throttle) and 5 rad/s "
         "(surfaces), L a first-order lag at w; G from `dc_signatures_smo` (linear model of the flight's own "
         "trim, constant input error on actuator j, 6 s).",
         "* Throttle: with `throttle_channel = \"accelerometer\"` (the default in `fdi.toml`) both estimators "
         "take the throttle residual, its threshold and its row of G from the accelerometer parity equation "
         "(`uav_fdi/diagnosis/throttle_parity.py`), so the throttle rows below compare the same channel; the "
         "section 'The SMO's own throttle' shows the SMO's own throttle reconstruction instead.", ""]
    L += calibration_section(cal)
    L += ["| UIDFO floor (fdi.toml, as flown) | " + " | ".join(f"{x:.3f}" for x in thr_u) + " |",
          "", "The throttle entries of the SMO calibration are its own throttle residual (`throttle_channel = "
          "\"uidfo\"`); with the default accelerometer channel the SMO flies `fdi.toml`'s throttle floor and "
          "kappa.  Floors actually flown by the SMO in the isolation cases (from the flight summaries): "
          + ", ".join(f"{a} {x:.3f}" for a, x in zip(ACTUATOR_NAMES, thr_s)) + ".", ""]

    L += ["## DC fault signatures G (flight trims, 25 m/s)", "",
          "Steady residual i (rows) per unit error on actuator j (columns), as used by the derived table.  "
          "Within a group both estimators decouple; a fault in one group leaks into the other observer's "
          "residuals (it is a known input there), which the derived table uses.", ""]
    short = ["thr", "ail_r", "ail_l", "elev_r", "elev_l", "rud"]
    for b in T.BACKENDS:
        for est in ESTIMATORS:
            G = np.asarray(R[(est, b, "rudder", "stuck_at")]["G"])
            L += [f"{b}, {est.upper()}:", "", "| residual \\ fault | " + " | ".join(short) + " |",
                  "|---" * 7 + "|"]
            L += [f"| {short[i]} | " + " | ".join(f"{v:.3f}" for v in G[i]) + " |" for i in range(6)]
            L.append("")

    L += ["## Isolation: the isolation-table cases, side by side", "",
          f"Cases of `tests/test_isolation_table.py::isolation_case`: trim 25 m/s at 100 m, light turbulence, "
          f"sensor noise, seed {T.SEED}, onset {T.ONSET:g} s, {T.DURATION:g} s flights, derived table.  "
          "`stuck_at` 8 deg (throttle 0 %), `float` to 0, `hardover` to the max limit, `stuck` at the onset "
          "position (`stuck` and the `float` of ailerons and rudder get a manoeuvre at onset + 0.5 s).  "
          "Departure: the true position differs from the expected one by 2 deg (10 % throttle).  Delays from "
          "departure (detection delay 0 when the detection came first).  Estimate RMSE: the faulty actuator's "
          "estimate minus its true position from onset + 1 s.  Bold: isolated to the wrong actuator.  A negative "
          "isolation delay: isolated before the deviation reached 2 deg.", "",
          "| back-end | estimator | stuck faults (stuck_at, stuck) isolated | median / max isolation delay (s) | "
          "all fault types isolated | median / max isolation delay (s) | false alarms |",
          "|---|---|---|---|---|---|---|"]
    for b in T.BACKENDS:
        for est in ESTIMATORS:
            ok1, n1, med1, mx1, _ = score(R, est, b, _STUCK)
            ok2, n2, med2, mx2, fa = score(R, est, b)
            L.append(f"| {b} | {est.upper()} | {ok1}/{n1} | {_t(med1)} / {_t(mx1)} | {ok2}/{n2} | "
                     f"{_t(med2)} / {_t(mx2)} | {fa} |")
    L.append("")
    diff = []
    for b in T.BACKENDS:
        for a in ACTUATOR_NAMES:
            for ft in T.FAULT_TYPES:
                fs, fu = T.figures(R[("smo", b, a, ft)]), T.figures(R[("uidfo", b, a, ft)])
                if fs["isolated"] != fu["isolated"]:
                    diff.append(f"* {b}, {a} {ft}: SMO {fs['isolated'] or 'none'}, UIDFO {fu['isolated'] or 'none'}")
                elif fs["isolated"] == a and abs(fs["isolation_delay_s"] - fu["isolation_delay_s"]) >= 0.1:
                    faster = "SMO" if fs["isolation_delay_s"] < fu["isolation_delay_s"] else "UIDFO"
                    diff.append(f"* {b}, {a} {ft}: both isolated, {faster} earlier by "
                                f"{abs(fs['isolation_delay_s'] - fu['isolation_delay_s']):.2f} s")
    L += ["Cells where the isolation differs, or differs in time by 0.1 s or more:", ""] + (diff or ["* none"]) + [""]
    for b in T.BACKENDS:
        rows, notes = isolation_rows(R, b)
        L += [f"### {b}", ""] + rows + [""]
        if notes:
            L += ["Cases not isolated (measured):", ""] + notes + [""]

    L += ["## The SMO's own throttle (`throttle_channel = \"uidfo\"`)", "",
          "The throttle cells again, with the SMO's own throttle reconstruction as the throttle residual "
          "instead of the accelerometer parity equation (the default `throttle_channel` of `fdi.toml`, used "
          "above by both estimators), and the SMO's own calibrated throttle floor and kappa (table above).  "
          "The UIDFO is not shown: `fdi.toml`'s throttle floor and kappa are now calibrated for the parity "
          "residual, so its own-throttle configuration has no calibrated threshold.", "",
          "| back-end | fault | departure (s) | SMO: detection delay (s) | isolated | isolation delay (s) | "
          "estimate RMSE | false alarms | peak \\|r\\|/sigma after onset | throttle threshold at the end (%) |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for b in T.BACKENDS:
        for ft in T.FAULT_TYPES:
            rs = R[("smo", "observer-throttle", b, ft)]
            L.append(f"| {b} | {ft} | {_t(T.figures(rs)['departure_time_s'])} | {_cell(rs, 'throttle')} | "
                     f"{rs['peak_ratio_after'][0]:.2f} | {rs['sigma'][-1, 0] * 100:.1f} |")
    L += ["", "The SMO's throttle floor flown here is "
          f"{R[('smo', 'observer-throttle', T.BACKENDS[0], 'stuck_at')]['summary']['thresholds'][0] * 100:.3g} % "
          "(the UIDFO's own throttle floor was 21.4 % before the parity channel replaced it): an observer's "
          "throttle estimate sees horizontal gusts and airspeed noise along the throttle's V direction.", ""]

    if not args.no_fault_free:
        L += ["## Fault-free campaign", "",
              f"The test module's campaign: one-minute flights, moderate turbulence, sensor noise, seeds "
              f"{T.FAULT_FREE_SEEDS[0]}-{T.FAULT_FREE_SEEDS[-1]}, two thirds with manoeuvres.", "",
              "| back-end | estimator | flights | flights with alarms | alarms | isolations | "
              "largest \\|r\\|/sigma per actuator (after arming) |", "|---|---|---|---|---|---|---|"]
        for b in T.BACKENDS:
            for est in ESTIMATORS:
                ff = [R[k] for k in R if k[:3] == (est, "fault-free", b)]
                worst = np.max([r["peak_ratio_before"] for r in ff], axis=0)
                L.append(f"| {b} | {est.upper()} | {len(ff)} | {sum(1 for r in ff if r['summary']['false_alarms'])} | "
                         f"{sum(r['summary']['false_alarms'] for r in ff)} | "
                         f"{sum(1 for r in ff if r['summary']['isolated'])} | "
                         + ", ".join(f"{a} {v:.2f}" for a, v in zip(ACTUATOR_NAMES, worst)) + " |")
        L.append("")
    Path(args.out).write_text("\n".join(L) + "\n")
    print(f"wrote {args.out} ({len(R)} flights, {wall:.0f} s)")


if __name__ == "__main__":
    main()
