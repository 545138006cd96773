"""Active isolation measured: the campaigns of docs/active-isolation.md, both methods, with and without probes.

Runs (each resumable; ``--out`` keeps the campaign folders):

* ``split-jsbsim``: ``scenarios/campaigns/split-surfaces-jsbsim.toml`` (the four split surfaces x six fault
  types x 22.5 / 27.5 m/s x light / moderate x four seeds, plus 24 fault-free minutes), swept over
  ``method`` (hypothesis, thresholds) and ``active_isolation`` (on, off);
* ``large-builtin``: ``scenarios/campaigns/surfaces-large.toml`` (1920 built-in flights), swept the same way;
* ``free-builtin``: ``fault-free-600.toml`` (moderate turbulence, a turn and a climb in every minute, five
  airspeeds; 600 flight-minutes per method), with and without probes;
* ``free-jsbsim``: the same on JSBSim, 120 flight-minutes per method;
* ``ride``: every probed flight of ``split-jsbsim`` (default diagnosis) flown again without probes, same seed:
  the excitation's own effect on n_z (the accelerometer, whose noise is the same in both flights), pitch and
  height during each probe, and the tracking cost.

Then writes ``docs/active-isolation.md``: per back-end, method, probes on/off and turbulence level, the wrong
answers (a singleton that is not the truth, a candidate set without the truth), the departing stuck / stuck-at /
hard-over / loss-of-effectiveness faults named as the single right surface within 2.5 s of departure, the
singleton delays, the probes and their verdicts; the fault-free isolations and alarm rates with their 95 %
bounds.

Usage::

    python benchmarks/active_isolation.py [--workers 2] [--out logs/active-isolation] [--only NAME ...]
                                          [--no-run] [--ride-flights N]
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import statistics
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import tomlkit

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGNS = ROOT / "scenarios" / "campaigns"
DOC = ROOT / "docs" / "active-isolation.md"
DEPARTING = ("stuck", "stuck_at", "hardover", "loss_of_effectiveness")
NAMED_WITHIN_S = 2.5


def _variant(src: Path, out: Path, name: str, sweep: dict, base_extra: dict | None = None,
             seeds: int | None = None) -> Path:
    """A copy of the campaign spec ``src`` with more sweep axes (and base keys), written beside the results."""
    doc = tomlkit.parse(src.read_text())
    doc["campaign"]["name"] = name
    for k, v in sweep.items():
        doc["sweep"][k] = v
    for k, v in (base_extra or {}).items():
        doc["base"][k] = v
    if seeds is not None:
        doc["sweep"]["seed"]["count"] = seeds
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.toml"
    path.write_text(tomlkit.dumps(doc))
    return path


def _run(spec: Path, folder: Path, workers: int) -> None:
    resume = ["--resume"] if (folder / "results.jsonl").is_file() else []
    cmd = [sys.executable, "-m", "uav_fdi.cli", "campaign", str(spec), "--no-timeseries", "--workers", str(workers),
           "--out", str(folder), "--yes", *resume]
    print("$", " ".join(cmd[2:]), flush=True)
    subprocess.run(cmd, check=False)


def _read(path: Path) -> tuple:
    ok, failed = [], []
    with open(path) as fh:
        for line in fh:
            try:
                r = json.loads(line)
            except ValueError:
                continue  # a torn last row
            if r.get("kind") == "flight":
                (failed if r.get("error") else ok).append(r)
    return ok, failed


def _records(folder: Path) -> list:
    """The finished flights of a campaign folder, with those of ``<folder>-rerun`` (a campaign of the flights that
    failed, flown again after a fix: the passive hypothesis flights, whose designs once failed to pickle into the
    design cache in campaign workers) in place of the failed ones."""
    ok, failed = _read(folder / "results.jsonl")
    rerun = folder.with_name(folder.name + "-rerun") / "results.jsonl"
    if failed and rerun.is_file():
        extra, _ = _read(rerun)
        for r in extra:  # the rerun sweeps one method and probes off: tagged so the tables tell them apart
            r["axes"].setdefault("active_isolation", False)
        ok += extra
        print(f"{folder.name}: {len(failed)} failed flights replaced by {len(extra)} of {rerun.parent.name}")
    return ok


def _config(r) -> tuple:
    s = r["summary"]
    active = r["axes"].get("active_isolation", True)
    return (r["backend"], s.get("method"), "probes" if active else "passive")


def poisson_upper(k: int, exposure: float, level: float = 0.95) -> float:
    """One-sided upper bound of a Poisson rate with ``k`` events in ``exposure`` (the chi-squared form)."""
    from scipy.stats import chi2

    return float(chi2.ppf(level, 2 * k + 2) / 2.0 / exposure)


def faulted_table(recs) -> list:
    """Rows per (back-end, method, probes, turbulence) of the faulted flights."""
    rows = collections.defaultdict(list)
    for r in recs:
        if not r["fault_free"]:
            rows[_config(r) + (r["axes"].get("turbulence", r["summary"].get("turbulence")),)].append(r)
    out = []
    for key in sorted(rows):
        g = rows[key]
        wrong_single = wrong_set = named = departing = pair = not_det = 0
        delays, verdicts = [], collections.Counter()
        for r in g:
            s = r["summary"]
            truth = {f["actuator"] for f in s["faults"]}
            iso, cands = s.get("isolated"), s.get("candidates") or []
            if iso is not None and iso not in truth:
                wrong_single += 1
            elif iso is None and cands and not truth & set(cands):
                wrong_set += 1
            if iso is None and truth & set(cands) and len(cands) > 1:
                pair += 1
            if not s.get("detected"):
                not_det += 1
            dep = s.get("departure_time_s")
            if iso in truth and dep is not None:
                delays.append(s["isolation_time_s"] - dep)
            if s["faults"][0]["type"] in DEPARTING and dep is not None:
                departing += 1
                named += iso in truth and s["isolation_time_s"] - dep <= NAMED_WITHIN_S
            for p in s.get("probes") or ():
                verdicts["running" if p["verdict"] is None else
                         ("actuator" if p["verdict"] not in ("no fault", "timeout", "saturated", "ended")
                          else p["verdict"])] += 1
        out.append({"backend": key[0], "method": key[1], "probes": key[2], "turbulence": key[3], "flights": len(g),
                    "wrong_single": wrong_single, "wrong_set": wrong_set, "departing": departing,
                    "named_within": named, "named_rate": named / departing if departing else None,
                    "pair": pair, "not_detected": not_det,
                    "delay_median_s": statistics.median(delays) if delays else None,
                    "delay_max_s": max(delays) if delays else None, "verdicts": dict(sorted(verdicts.items()))})
    return out


def fault_free_table(recs) -> list:
    rows = collections.defaultdict(list)
    for r in recs:
        if r["fault_free"]:
            rows[_config(r)].append(r)
    out = []
    for key in sorted(rows):
        g = rows[key]
        minutes = sum(max(0.0, r["summary"]["duration_s"] - r["arm_after_s"]) for r in g) / 60.0
        alarms = sum(r["summary"]["false_alarms"] for r in g)
        iso = sum(r["summary"].get("isolated") is not None for r in g)
        probes = [p for r in g for p in r["summary"].get("probes") or ()]
        verdicts = collections.Counter("running" if p["verdict"] is None else p["verdict"] for p in probes)
        by_alarm = collections.Counter(p["verdict"] for p in probes if p.get("trigger") == "alarm")
        out.append({"backend": key[0], "method": key[1], "probes": key[2], "flights": len(g),
                    "monitored_min": minutes, "false_isolations": iso, "alarms": alarms,
                    "alarms_per_hour": alarms / (minutes / 60.0) if minutes else None,
                    "alarms_per_hour_95": poisson_upper(alarms, minutes / 60.0) if minutes else None,
                    "isolations_per_hour_95": poisson_upper(iso, minutes / 60.0) if minutes else None,
                    "n_probes": len(probes), "probes_per_min": len(probes) / minutes if minutes else None,
                    "verdicts": dict(sorted(verdicts.items())), "alarm_probe_verdicts": dict(by_alarm),
                    "retracted": sum(len(r["summary"].get("retracted_at_s") or ()) for r in g)})
    return out


def ride_study(recs, out: Path, limit: int | None = None) -> dict:
    """Fly the probed default-diagnosis flights again without probes; the probes' own effect on the ride."""
    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import parse_scenario

    probed = [r for r in recs if _config(r)[1:] == ("hypothesis", "probes") and r["summary"].get("probes")
              and not r["fault_free"]]
    if limit:  # the first ``limit`` of each turbulence level, in the campaign's order
        probed = [r for turb in ("light", "moderate") for r in [q for q in probed if q["axes"]["turbulence"] == turb][:limit]]
    spec = tomllib.loads((CAMPAIGNS / "split-surfaces-jsbsim.toml").read_text())
    rows = []
    for r in probed:
        doc = _flight_doc(spec, r)
        on = fly(parse_scenario(doc), write_log=False)
        doc["diagnosis"] = {**doc.get("diagnosis", {}), "active_isolation": False}
        off = fly(parse_scenario(doc), write_log=False)
        n = min(len(on.t), len(off.t))
        for p in on.summary["probes"]:
            end = p["end_s"] if p["end_s"] is not None else on.t[n - 1]
            m = (on.t[:n] >= p["start_s"]) & (on.t[:n] <= end)
            dnz = -(on.accel_meas[:n, 2] - off.accel_meas[:n, 2])[m] / 9.80665
            dth = np.degrees(on.x_true[:n, 1] - off.x_true[:n, 1])[m]
            dh = -(on.x_true[:n, 8] - off.x_true[:n, 8])[m]
            dv = (on.x_true[:n, 2] - off.x_true[:n, 2])[m]  # what the probe costs the tracking: airspeed, bank
            dphi = np.degrees(on.x_true[:n, 0] - off.x_true[:n, 0])[m]
            rows.append({"flight": r["name"], "turbulence": r["axes"]["turbulence"], "verdict": p["verdict"],
                         "amplitude_deg": p["amplitude_deg"], "duration_s": end - p["start_s"],
                         "nz_g": float(np.abs(dnz).max()), "theta_deg": float(np.abs(dth).max()),
                         "height_m": float(np.abs(dh).max()), "airspeed_mps": float(np.abs(dv).max()),
                         "bank_deg": float(np.abs(dphi).max()), "predicted_nz_g": p["predicted_nz_g"],
                         "predicted_theta_deg": p["predicted_theta_deg"]})
    (out / "ride.json").write_text(json.dumps(rows, indent=1) + "\n")
    return {"probes": len(rows), "rows": rows}


def _flight_doc(spec: dict, r: dict) -> dict:
    """The scenario of one campaign flight, rebuilt from its spec and axes (split-surfaces-jsbsim)."""
    import copy

    ax = r["axes"]
    doc = copy.deepcopy(spec["base"])
    doc["name"] = r["name"]
    doc["trim"]["airspeed_mps"] = ax["airspeed_mps"]
    doc["environment"]["turbulence"] = ax["turbulence"]
    doc["seed"] = ax["seed"]
    doc["diagnosis"] = {"method": ax.get("method", "hypothesis")}
    f = {"actuator": ax["actuator"], "type": ax["fault_type"], "t_s": ax["onset_s"]}
    if ax["fault_type"] in ("stuck_at", "bias"):
        f["value_deg"] = ax["value_deg"]
    if ax["fault_type"] == "loss_of_effectiveness":
        f["effectiveness"] = ax["effectiveness"]
    doc["fault"] = [f]
    return doc


PROSE = """## How it works

The halves of a split surface move the aircraft almost alike: the elevator halves differ only by a small rolling
moment, which gusts mask, so passive residual tests in turbulence report the pair (`{elevator_right,
elevator_left}`) rather than guess.  Active isolation then asks the aircraft.  A small sinusoid is added to the
autopilot's command, after the control law and before the actuators, in a direction over the candidates that
only the healthy ones can follow: **antisymmetric** on the elevators (with one half stuck, only the other moves, and
the sign of the pitch response names the stuck half: the full pitch effectiveness of a half elevator, not the
roll leak), **symmetric** on the ailerons (the healthy one alone rolls the aircraft, with a sign that names it).
In general the direction is the one with the largest distance between the hypotheses' predicted responses per
unit of ride cost (the worst hypothesis' |delta n_z| against 0.05 g and |delta theta| against 0.2 deg, from the
linear model at the probe frequency with the servo lag).

* **What each hypothesis predicts.**  For the linear model the residuals depend only on the fault, not on the
  control law: "actuator j is faulty and follows with gain 1 - s" predicts the residual response
  `-s F_j c_j`, with `F_j` the observers' complex gain at the probe frequency (computed once at design time by
  driving the exact discrete plant model and a copy of the residual generator with a unit sinusoid on j) and
  `c_j` the member's own demodulated expected position during the probe (so the autopilot's reaction to the
  excitation, which moves the commands too, is included).  "Healthy" predicts nothing.
* **Lock-in.**  Residuals and expected positions are demodulated over whole periods (about 20 rad/s, 31 samples
  at 100 Hz) by a least-squares fit of a constant, a ramp, a parabola, a sine and a cosine: the fault's own slow
  part and the loop's reaction to it do not leak in.  The same demodulation on every quiet period of the flight
  gives the noise covariance of the amplitudes in the flight's own turbulence.
* **Sequential test.**  After each period, the generalised likelihood ratio statistic of every hypothesis
  (`s` fitted in [0.5, 1.5]); a verdict when the best is better than every other by `2 ln((1 - p) / p)`
  (p = 1e-3: 13.8) and consistent with the noise: one surface (isolated), **no fault** (every member followed:
  the alarm is retracted and the logic re-arms), or, after `max_duration_s`, **timeout** (the set stays).
  A member whose command reaches its limit during the probe ends it as **saturated**: a surface at its stop
  cannot follow, and its silence says nothing.
* **The excitation.**  `a d cos(w t)`: a sine started from rest has a mean in its first integral (the pitch or
  roll rate it drives), and the attitude drifts for as long as the probe lasts; a cosine's is zero-mean.  Near a stop it is clipped symmetrically, to the command's distance from that stop, so that it adds no
  steady moment.
* **On request.**  `ActiveIsolation.request(members)` probes a set at the next period's end (a built-in test at a
  chosen moment); `benchmarks/probe_ceiling.py` uses it to measure what a probe can tell once started
  (`docs/probe-ceiling.md`).
* **When.**  On an alarm's candidate set of two or more, and on a *pre-alarm*: the passive statistic past half
  its threshold with a member of a mirrored pair the likeliest hypothesis; then the probe, not the alarm,
  decides whether there is a fault (its verdict is the detection).  Not on a saturated member, not while a
  sensor alarm stands, not again on the same set for 5 s after a verdict other than an isolation (1 s after
  "saturated").  The amplitude is the smallest that reaches the threshold in half of `max_duration_s` with the
  learned noise, within the ride limits, `amplitude_deg` and the travel.
* **What it cannot do.**  It tests whether a surface follows its command.  A bias (a surface that follows, offset)
  follows: its probe says "no fault", the alarm re-arms and the passive tests report the pair again.  It cannot
  excite an engine (too slow), and the telemetry monitor (`uav-fdi monitor`), which only listens, runs without it.
  It needs a passive statistic that rises first: stuck and weakened surfaces in moderate turbulence often raise
  none within seconds (the tables below count them as not detected).
* **The ride limits are a design figure.**  The amplitude is chosen so that the open-loop linear model at the
  probe frequency predicts at most 0.05 g and 0.2 deg.  Flown again without the probe (the Ride table below), the
  measured difference passes 0.05 g in 1 of 40 probes (0.067 g) and 0.2 deg of pitch in a quarter of them (0.30
  deg at most; `docs/probe-ceiling.md`).  The earlier sine start drifted the attitude during the probe (0.68 deg,
  0.08 g).  The tables below are from that earlier version.""".split("\n")


def _pct(x):
    return "-" if x is None else f"{100 * x:.1f} %"


def _s(x):
    return "-" if x is None else f"{x:.2f}"


def write_doc(tables: dict, ride: dict | None, path: Path = DOC) -> None:
    lines = ["# Active isolation: asking the aircraft which half failed", "",
             "Generated by `python benchmarks/active_isolation.py` (every figure below is from that run; the method "
             "is described in `uav_fdi/diagnosis/active.py` and below).", "", *PROSE, "",
             "## Faulted flights", "",
             "A *wrong answer* is a single actuator that is not the truth, or a candidate set without it.  "
             f"*Named* counts the departing stuck, stuck-at, hard-over and loss-of-effectiveness faults named as the "
             f"single right surface within {NAMED_WITHIN_S} s of departure (2 deg from where a healthy surface would "
             "be).  Delays: from departure to the isolation, over the right singletons.", "",
             "| campaign | back-end | method | probes | turbulence | flights | wrong single | wrong set | named "
             "within 2.5 s | pair (truth in it) | not detected | delay median / max s | probe verdicts |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, t in tables.items():
        for row in t.get("faulted", []):
            lines.append(f"| {name} | {row['backend']} | {row['method']} | {row['probes']} | {row['turbulence']} | "
                         f"{row['flights']} | {row['wrong_single']} | {row['wrong_set']} | {row['named_within']} / "
                         f"{row['departing']} ({_pct(row['named_rate'])}) | {row['pair']} | {row['not_detected']} | "
                         f"{_s(row['delay_median_s'])} / {_s(row['delay_max_s'])} | "
                         + ", ".join(f"{k} {v}" for k, v in row["verdicts"].items()) + " |")
    lines += ["", "## Fault-free flights", "",
              "Moderate turbulence with a turn and a climb in every minute (the split-surface and large campaigns' "
              "own fault-free flights are listed too).  Rates per monitored hour (after the logic arms), with the "
              "one-sided 95 % Poisson bound.", "",
              "| campaign | back-end | method | probes | flight-min | false isolations (95 % bound /h) | alarms "
              "(per h, 95 % bound) | probes (per min) | probe verdicts | probes of an alarm: verdicts | retracted |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, t in tables.items():
        for row in t.get("fault_free", []):
            lines.append(f"| {name} | {row['backend']} | {row['method']} | {row['probes']} | "
                         f"{row['monitored_min']:.0f} | {row['false_isolations']} ({row['isolations_per_hour_95']:.2f}) | "
                         f"{row['alarms']} ({row['alarms_per_hour']:.2f}, {row['alarms_per_hour_95']:.2f}) | "
                         f"{row['n_probes']} ({row['probes_per_min']:.2f}) | "
                         + ", ".join(f"{k} {v}" for k, v in row["verdicts"].items()) + " | "
                         + ", ".join(f"{k} {v}" for k, v in row["alarm_probe_verdicts"].items()) + f" | "
                         f"{row['retracted']} |")
    if ride:
        rows = ride["rows"]
        lines += ["", "## Ride", "",
                  f"{len(rows)} probes of the JSBSim split-surface campaign (default diagnosis), each flight flown "
                  "again without probes with the same seed: the difference is the excitation's own effect (the "
                  "accelerometer's noise is the same in both flights).", "",
                  "| turbulence | probes | max amplitude deg | max |delta n_z| g | max |delta theta| deg | "
                  "max |delta h| m | predicted n_z / theta max |", "|---|---|---|---|---|---|---|"]
        for turb in sorted({r["turbulence"] for r in rows}):
            g = [r for r in rows if r["turbulence"] == turb]
            lines.append(f"| {turb} | {len(g)} | {max(r['amplitude_deg'] for r in g):.2f} | "
                         f"{max(r['nz_g'] for r in g):.3f} | {max(r['theta_deg'] for r in g):.3f} | "
                         f"{max(r['height_m'] for r in g):.2f} | {max(r['predicted_nz_g'] for r in g):.3f} / "
                         f"{max(r['predicted_theta_deg'] for r in g):.3f} |")
    path.write_text("\n".join(lines) + "\n")
    print(f"wrote {path}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "logs" / "active-isolation")
    ap.add_argument("--only", nargs="*", default=None,
                    help="campaigns to run: split-jsbsim large-builtin free-builtin free-jsbsim ride")
    ap.add_argument("--no-run", action="store_true", help="only tabulate the results already in --out")
    ap.add_argument("--ride-flights", type=int, default=None,
                    help="probed flights per turbulence level flown again for the ride (default: all)")
    a = ap.parse_args(argv)
    out = a.out
    sweep = {"method": ["hypothesis", "thresholds"], "active_isolation": [True, False]}
    specs = {
        "split-jsbsim": _variant(CAMPAIGNS / "split-surfaces-jsbsim.toml", out, "split-jsbsim", sweep),
        "large-builtin": _variant(CAMPAIGNS / "surfaces-large.toml", out, "large-builtin", sweep),
        "free-builtin": _variant(CAMPAIGNS / "fault-free-600.toml", out, "free-builtin",
                                 {"active_isolation": [True, False]}),
        "free-jsbsim": _variant(CAMPAIGNS / "fault-free-jsbsim-60.toml", out, "free-jsbsim",
                                {"active_isolation": [True, False]}, seeds=24),
    }
    todo = a.only if a.only is not None else [*specs, "ride"]
    tables = {}
    for name, spec in specs.items():
        folder = out / name
        if name in todo and not a.no_run:
            _run(spec, folder, a.workers)
        if (folder / "results.jsonl").is_file():
            recs = _records(folder)
            tables[name] = {"faulted": faulted_table(recs), "fault_free": fault_free_table(recs)}
    ride = None
    if "ride" in todo and (out / "split-jsbsim" / "results.jsonl").is_file() and not a.no_run:
        ride = ride_study(_records(out / "split-jsbsim"), out, a.ride_flights)
    elif (out / "ride.json").is_file():
        ride = {"rows": json.loads((out / "ride.json").read_text())}
    (out / "tables.json").write_text(json.dumps(tables, indent=1) + "\n")
    write_doc(tables, ride)
    return 0


if __name__ == "__main__":
    sys.exit(main())
