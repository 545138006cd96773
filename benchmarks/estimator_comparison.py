"""The three estimators side by side (UIDFO, SMO, SOSM) and docs/estimators.md.

Usage (from the repository root)::

    python benchmarks/estimator_comparison.py [--out docs/estimators.md] [--calibrate] [--quick]
    python benchmarks/estimator_comparison.py --jsbsim-campaign

Two sets of flights, each flown once per ``[diagnosis] estimator``:

* the isolation-table cases of ``tests/test_isolation_table.py`` (every
  actuator and fault type, both back-ends) and that module's fault-free
  campaign (one-minute flights in moderate turbulence), in two forked processes;
* the project's 200-flight campaign ``scenarios/campaigns/surfaces-200.toml``
  (built-in back-end, four fault types, two airspeeds, four seeds, eight
  fault-free flights), through :func:`uav_fdi.campaign.runner.run_campaign`
  with two workers.

Per estimator: isolation over the faults that depart by the 2 deg / 10 %
criterion (correct, wrong, detected but not isolated, missed), isolation
delays from the departure, false alarms, and the faulty actuator's estimation
RMSE.  ``--calibrate`` first reruns the SOSM threshold calibration
(:func:`uav_fdi.studies.calibrate.calibrate_smo` with ``estimator="sosm"``) and
prints the values to commit in ``fdi.toml`` ``[sosm]``; the comparison always
flies the committed values.  ``--quick`` flies the built-in isolation cases only
(a smoke run of the script).

``--jsbsim-campaign`` flies instead the 25 m/s third of ``scenarios/campaigns/jsbsim-360.toml`` (light and
moderate turbulence, two seeds, every actuator and its five fault types: 120 faulted flights) with each
estimator and the thresholds method, and with the UIDFO and the hypothesis method, and prints the table
(docs/diagnosis.md quotes it): the isolation table's single seed at one airspeed is not the general case.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from uav_fdi.threads import limit_blas_threads  # noqa: E402

limit_blas_threads()  # before numpy loads: one BLAS thread per flight process

import numpy as np  # noqa: E402
import test_isolation_table as T  # noqa: E402

from uav_fdi.aircraft.params import ACTUATOR_NAMES  # noqa: E402
from uav_fdi.diagnosis.config import load_fdi_defaults  # noqa: E402

__all__ = ["ESTIMATORS", "table_specs", "campaign_records", "outcome_stats", "main"]

ESTIMATORS = ("uidfo", "smo", "sosm")
LABEL = {"uidfo": "UIDFO", "smo": "SMO", "sosm": "SOSM"}
CAMPAIGN = ROOT / "scenarios" / "campaigns" / "surfaces-200.toml"


def table_specs(backends, fault_free=True):
    """``((estimator, kind, backend, ...), backend, scenario)``: the isolation cells and the fault-free flights."""
    out = []
    for est in ESTIMATORS:
        for b in backends:
            for a in ACTUATOR_NAMES:
                for ft in T.FAULT_TYPES:
                    faults, cmds = T.isolation_case(a, ft)
                    out.append(((est, "cell", b, a, ft), b, T.scenario_dict(f"cmp-{est}-{a}-{ft}", faults, cmds,
                                                                            diagnosis={"estimator": est})))
            if fault_free:
                for (_, bb, s), be, d in T.fault_free_specs():
                    if be == b:
                        out.append(((est, "fault-free", b, s), be, dict(d, diagnosis={"estimator": est})))
    return out


def campaign_records(est, workers=2, path=CAMPAIGN, method=None, airspeeds_mps=None, fault_free=True):
    """A campaign (default surfaces-200) flown with ``estimator`` (and ``method``): its records and wall time.

    ``airspeeds_mps`` replaces the spec's swept airspeeds; ``fault_free=False`` drops its fault-free flights.
    """
    from uav_fdi.campaign.results import read_results
    from uav_fdi.campaign.runner import run_campaign
    from uav_fdi.campaign.spec import parse_campaign

    doc = tomllib.loads(path.read_text())
    doc["campaign"]["name"] = f"{doc['campaign']['name']}-{est}" + (f"-{method}" if method else "")
    doc["base"]["diagnosis"] = {"estimator": est, **({"method": method} if method else {})}
    if airspeeds_mps is not None:
        doc["sweep"]["airspeed_mps"] = list(airspeeds_mps)
    if not fault_free:
        doc.pop("fault_free", None)
    spec = parse_campaign(doc, source=str(path), base_dir=path.parent)
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        run_campaign(spec, out, workers=workers, figures=False, timeseries=False, stream=open("/dev/null", "w"))
        wall = time.perf_counter() - t0
        _, records, _ = read_results(Path(out) / "results.jsonl")
    return [r for r in records.values()], wall


def _record_view(s):
    """(true actuator or None, departure, detection, isolation, isolated, false alarms before onset, rmse)."""
    faults = s.get("faults") or []
    a = faults[0]["actuator"] if faults else None
    rmse = (s.get("estimation_rmse_deg") or s.get("estimation_rmse") or {}).get(a) if a else None
    return a, s.get("departure_time_s"), s.get("detection_time_s"), s.get("isolation_time_s"), s.get("isolated"), \
        s.get("false_alarms", 0), rmse


def outcome_stats(summaries):
    """Counts and delays over flight summaries: departing faults, correct/wrong/not isolated/missed, fault-free."""
    st = {"faulted": 0, "departing": 0, "correct": 0, "wrong": 0, "not_isolated": 0, "missed": 0, "delays": [],
          "wrong_cases": [], "fault_free": 0, "ff_alarmed": 0, "ff_isolated": 0, "alarms_before_onset": 0,
          "rmse": []}
    for s in summaries:
        a, dep, det, iso_t, iso, fa, rmse = _record_view(s)
        if a is None:
            st["fault_free"] += 1
            st["ff_alarmed"] += bool(fa)
            st["ff_isolated"] += bool(iso)
            continue
        st["faulted"] += 1
        st["alarms_before_onset"] += bool(fa)
        if rmse is not None:
            st["rmse"].append(rmse)
        if dep is None:
            continue
        st["departing"] += 1
        if iso == a:
            st["correct"] += 1
            st["delays"].append(iso_t - dep)
        elif iso:
            st["wrong"] += 1
            st["wrong_cases"].append(f"{a} {s['faults'][0]['type']} as {iso} ({s.get('scenario')})")
        elif det is not None:
            st["not_isolated"] += 1
        else:
            st["missed"] += 1
    return st


def _t(v, fmt="{:.2f}"):
    return "—" if v is None else fmt.format(v)


def _stats_row(name, st):
    d = np.array(st["delays"])
    med, p95, mx = ((float(np.median(d)), float(np.percentile(d, 95)), float(d.max())) if d.size else (None,) * 3)
    pct = 100.0 * st["correct"] / st["departing"] if st["departing"] else float("nan")
    rmse = float(np.median(st["rmse"])) if st["rmse"] else None
    return (f"| {name} | {st['departing']} | {st['correct']} ({pct:.1f} %) | **{st['wrong']}** | "
            f"{st['not_isolated']} | {st['missed']} | {_t(med)} / {_t(p95)} / {_t(mx)} | "
            f"{st['ff_alarmed']}/{st['fault_free']} ({st['ff_isolated']} isolated) | {st['alarms_before_onset']} | "
            f"{_t(rmse)} |")


_STATS_HEAD = ["| estimator | departing faults | isolated right | wrong | detected, not isolated | missed | "
               "isolation delay median / p95 / max (s) | fault-free flights with an alarm | faulted flights "
               "with an alarm before the onset | estimate RMSE, median (deg or %) |",
               "|---|---|---|---|---|---|---|---|---|---|"]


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
    return f"{iso} | {_t(f['isolation_delay_s'])} | {_t(s['estimation_rmse_deg'][a])} {T._UNIT[j]}"


def calibration_section(cal, cfg):
    scale = [100.0] + [180.0 / math.pi] * 5
    floor = dict(zip(ACTUATOR_NAMES, (v * u for v, u in zip(cfg.sosm_sigma, scale))))
    kappa = dict(zip(ACTUATOR_NAMES, cfg.sosm_kappa))
    L = ["## Thresholds of the SOSM", "",
         "Measured by `calibrate_smo(estimator=\"sosm\")` (`uav_fdi/studies/calibrate.py`): the SMO's method, "
         "itself steps 2 and 3 of `uav-fdi calibrate` -- floors = 1.25 x the persistence-filtered fault-free "
         "peak after arming over calm-air flights with the calibration manoeuvres (20/25/30 m/s, seeds 11-13, "
         "60 s, sensor noise, built-in and JSBSim); kappa = 1.5 x the factor on the running RMS needed in light "
         "and moderate turbulence at 25 m/s (at least 4); mirrored pairs take the larger value of the pair.  "
         "Committed in `aircraft/aerosonde/fdi.toml` `[sosm]`; the measured peaks in "
         "`uav_fdi/diagnosis/sosm_residuals.py` `SOSM_CALIBRATION`.", "",
         "| | " + " | ".join(["throttle %"] + [f"{a} deg" for a in ACTUATOR_NAMES[1:]]) + " |", "|---" * 7 + "|"]
    src = cal
    if src is None:
        from uav_fdi.diagnosis.sosm_residuals import SOSM_CALIBRATION as src
    for b, v in src.get("peak_by_backend", {}).items():
        L.append(f"| calm-air peak, {b} | " + " | ".join(f"{v[a]:.3f}" for a in ACTUATOR_NAMES) + " |")
    L += ["| **SOSM floor** | " + " | ".join(f"{floor[a]:.3f}" for a in ACTUATOR_NAMES) + " |",
          "| **SOSM kappa** | " + " | ".join(f"{kappa[a]:.3f}" for a in ACTUATOR_NAMES) + " |", "",
          "With `throttle_channel = \"accelerometer\"` (the default) every estimator flies the parity equation's "
          "throttle residual, with `fdi.toml`'s `[logic]` throttle floor and kappa.", ""]
    return L


def jsbsim_campaign_table():
    """``--jsbsim-campaign``: the JSBSim campaign's 25 m/s third per estimator and method, as markdown rows."""
    path = ROOT / "scenarios" / "campaigns" / "jsbsim-360.toml"
    rows = list(_STATS_HEAD)
    for est, method in [(e, "thresholds") for e in ESTIMATORS] + [("uidfo", "hypothesis")]:
        recs, wall = campaign_records(est, path=path, method=method, airspeeds_mps=[25.0], fault_free=False)
        st = outcome_stats([r["summary"] for r in recs if "summary" in r])
        rows.append(_stats_row(f"{LABEL[est]}, {method}", st) + f" <!-- {wall:.0f} s -->")
        for w in st["wrong_cases"]:
            print(f"  {LABEL[est]}, {method}, wrong: {w}", flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "estimators.md"))
    ap.add_argument("--calibrate", action="store_true", help="rerun the SOSM threshold calibration first")
    ap.add_argument("--quick", action="store_true", help="built-in isolation cells only, no campaign")
    ap.add_argument("--jsbsim-campaign", action="store_true",
                    help="only the 25 m/s third of the JSBSim campaign per estimator; print the table")
    args = ap.parse_args(argv)
    if args.jsbsim_campaign:
        print("\n".join(jsbsim_campaign_table()))
        return
    cal = None
    if args.calibrate:
        from uav_fdi.studies.calibrate import calibrate_smo

        cal = calibrate_smo(estimator="sosm", progress=lambda f: print("  calibration flight", json.dumps(f),
                                                                      flush=True))
        cal.pop("flights")
        print("SOSM_CALIBRATION =", json.dumps(cal))
        print("fdi.toml [sosm] threshold =", cal["threshold"])
        print("fdi.toml [sosm] kappa =", cal["kappa"])
    backends = ("builtin",) if args.quick else T.BACKENDS
    t0 = time.perf_counter()
    R = T.flights(table_specs(backends, fault_free=not args.quick))
    wall_table = time.perf_counter() - t0
    camp, wall_camp = {}, {}
    if not args.quick:
        for est in ESTIMATORS:
            recs, wall_camp[est] = campaign_records(est)
            camp[est] = [r["summary"] for r in recs if "summary" in r]
            print(f"campaign {est}: {len(camp[est])} flights in {wall_camp[est]:.0f} s", flush=True)

    cfg = load_fdi_defaults("aerosonde")
    L = ["# The three estimators on the UAV: UIDFO, SMO and SOSM", "",
         f"Generated by `python benchmarks/estimator_comparison.py` ({_dt.date.today().isoformat()}; "
         f"{len(R)} isolation-table and fault-free flights in {wall_table:.0f} s on 2 processes"
         + (f", the 200-flight campaign three times in {sum(wall_camp.values()):.0f} s" if camp else "") + ").", "",
         "* **UIDFO** (`estimator = \"uidfo\"`, the default): the paper's two Unknown Input Decoupled Functional "
         "Observers (`uav_fdi/diagnosis/residuals.py`).",
         "* **SMO** (`\"smo\"`): two Edwards-Spurgeon sliding mode observers, LMI design "
         "(`uav_fdi/diagnosis/smo_residuals.py`, docs/smo-vs-uidfo.md).  One flight at a time: campaigns fly it "
         "with `fly`, not batched.",
         "* **SOSM** (`\"sosm\"`): two super-twisting (second-order sliding mode) observers, the robot paper's "
         "SOSM on the UAV (`uav_fdi/diagnosis/sosm_residuals.py`, `uav_fdi/observers/sliding_mode/super_twisting.py`).  The "
         "same two groups and gust directions; each observer runs on the exact ZOH discrete model of the "
         "aircraft with an implicit super-twisting step (closed form per state, no numerical chattering), the "
         "gains from Levant's rule on the actuators' rate limits; the reconstruction is the equivalent "
         "injection itself, low-passed like the others' residuals.  Batched like the UIDFO.", "",
         "All three share the isolation logic (`method = \"thresholds\"`, derived table) and the accelerometer "
         "throttle channel; each has its own calibrated floors and kappa.", ""]
    L += calibration_section(cal, cfg)

    L += ["## The isolation-table flights", "",
          f"Cases of `tests/test_isolation_table.py::isolation_case`: trim 25 m/s at 100 m, light turbulence, "
          f"sensor noise, seed {T.SEED}, onset {T.ONSET:g} s, {T.DURATION:g} s flights; every actuator with "
          "`stuck_at`, `float`, `hardover`, `stuck`.  Fault-free: the module's one-minute flights in moderate "
          f"turbulence, seeds {T.FAULT_FREE_SEEDS[0]}-{T.FAULT_FREE_SEEDS[-1]}.  Delays from the 2 deg / 10 % "
          "departure; estimate RMSE of the faulty actuator from onset + 1 s.", ""]
    for b in backends:
        L += [f"### {b}", ""] + _STATS_HEAD
        for est in ESTIMATORS:
            summ = [R[k]["summary"] for k in R if k[0] == est and k[2] == b]
            L.append(_stats_row(LABEL[est], outcome_stats(summ)))
        L += ["", "| actuator | fault | " + " | ".join(f"{LABEL[e]}: isolated | delay (s) | RMSE" for e in ESTIMATORS)
              + " |", "|---|---|" + "---|" * (3 * len(ESTIMATORS))]
        for a in ACTUATOR_NAMES:
            for ft in T.FAULT_TYPES:
                L.append(f"| {a} | {ft} | " + " | ".join(_cell(R[(e, "cell", b, a, ft)], a) for e in ESTIMATORS)
                         + " |")
        L.append("")
    if camp:
        L += ["## The 200-flight campaign (`scenarios/campaigns/surfaces-200.toml`)", "",
              "Built-in back-end, light turbulence, sensor noise, 23 and 27 m/s, seeds 1-4, onset 9.5 s, 12.5 s "
              "flights; every actuator with `stuck_at` (5 deg, throttle 60 %), `float`, `hardover` and "
              "`loss_of_effectiveness` (50 %); eight fault-free flights.", ""] + _STATS_HEAD
        for est in ESTIMATORS:
            L.append(_stats_row(LABEL[est], outcome_stats(camp[est])))
        L.append("")
        for est in ESTIMATORS:
            w = outcome_stats(camp[est])["wrong_cases"]
            if w:
                L += [f"{LABEL[est]} wrong isolations: " + "; ".join(w), ""]
        L += ["Wall time of the campaign (two workers): " + ", ".join(f"{LABEL[e]} {wall_camp[e]:.0f} s"
                                                                    for e in ESTIMATORS) + ".", ""]
    Path(args.out).write_text("\n".join(L) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
