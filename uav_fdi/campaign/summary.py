"""Campaign statistics from the finished flights: what a diagnosis scheme is judged by.

Per true actuator and fault type (one group per combination flown):

* outcomes: ``detected``, ``isolated_correct``, ``isolated_wrong``,
  ``not_isolated`` (detected, no unique signature) and ``not_detected``
  (including flights whose only alarm came before the onset), their rates
  ``detection_rate`` and ``isolation_accuracy`` (correct / flights);
* ``detection_delay_s``: median, 95th percentile (linear interpolation) and
  maximum of the flights' ``detection_delay_s`` (from the 2 deg / 10 %
  departure to the detection; see :mod:`uav_fdi.diagnosis.metrics`);
* ``estimation_rmse``: the faulty actuator's estimation RMSE pooled over the
  group's flights (root of the mean square; throttle in percent, surfaces in
  degrees) and its maximum;
* false alarms before the onset, per monitored hour (the time between the
  diagnosis arming and the onset).

The fault-free flights give the false-alarm rate: logic states raised per
monitored flight hour (flight time after ``arm_after_s``), the flights with
any alarm and those that even isolated an actuator.  The confusion matrix
counts faulted flights by true actuator (rows) and outcome (columns: the
isolated actuator, ``not isolated``, ``not detected``), over all fault types
and per type.  A flight with several faults has the row ``a+b`` and counts as
correct when it isolates one of them.

The summary is a function of the records alone (sorted, exact sums), so an
interrupted and resumed campaign gives the same summary as an uninterrupted
one; wall times are kept apart, under ``timing``.

Example
-------
>>> rec = {"key": "k1", "index": 0, "arm_after_s": 8.0, "summary": {
...     "faults": [{"actuator": "rudder", "type": "float", "t_s": 10.0}], "detected": True, "isolated": "rudder",
...     "detection_delay_s": 0.2, "false_alarms": 0, "duration_s": 12.0, "aborted": None,
...     "estimation_rmse_deg": {"rudder": 0.5}, "wall_time_s": 1.0}}
>>> s = campaign_summary({"k1": rec})
>>> g = s["groups"][0]
>>> g["actuator"], g["fault_type"], g["isolation_accuracy"], g["detection_delay_s"]["median"]
('rudder', 'float', 1.0, 0.2)
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.runtime.faults import FAULT_TYPES

__all__ = ["campaign_summary", "flight_outcome", "format_summary", "write_summary", "label_order", "OUTCOMES",
           "NOT_ISOLATED", "NOT_DETECTED"]

NOT_ISOLATED = "not isolated"
NOT_DETECTED = "not detected"
#: Columns of the confusion matrix.
OUTCOMES = (*ACTUATOR_NAMES, NOT_ISOLATED, NOT_DETECTED)
_CSV_COLUMNS = ("actuator", "fault_type", "flights", "detected", "isolated_correct", "isolated_wrong", "not_isolated",
                "not_detected", "aborted", "detection_rate", "isolation_accuracy", "delay_median_s", "delay_p95_s",
                "delay_max_s", "estimation_rmse", "estimation_rmse_max", "rmse_unit", "false_alarms",
                "monitored_hours", "false_alarms_per_hour")


def flight_outcome(summary: dict) -> str | None:
    """The confusion-matrix column of a flight (None: the flight ran no diagnosis).

    Parameters
    ----------
    summary : dict
        A flight's summary.
    """
    if "detected" not in summary:
        return None
    if not summary["detected"]:
        return NOT_DETECTED
    return summary["isolated"] if summary["isolated"] is not None else NOT_ISOLATED


def _stats(values) -> dict:
    v = np.sort(np.asarray(values, float))
    if not v.size:
        return {"n": 0, "median": None, "p95": None, "max": None}
    return {"n": int(v.size), "median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "max": float(v[-1])}


def _rate(count, hours):
    return count / hours if hours > 0 else None


def label_order(label: str, table) -> tuple:
    """Sort key of a row label (``a`` or ``a+b``): single labels first, in the order of ``table``.

    Parameters
    ----------
    label : str
        The row label.
    table : sequence of str
        The single labels in their order.
    """
    parts = label.split("+")
    return (len(parts), [table.index(p) if p in table else len(table) for p in parts], label)


def _probes(recs) -> dict:
    """Active isolation's probes over the flights: how many, by trigger and by verdict."""
    probes = [p for r in recs for p in (r["summary"].get("probes") or ())]
    verdicts, triggers = {}, {}
    for p in probes:
        v = "running" if p["verdict"] is None else p["verdict"]
        verdicts[v] = verdicts.get(v, 0) + 1
        triggers[p.get("trigger", "alarm")] = triggers.get(p.get("trigger", "alarm"), 0) + 1
    return {"probes": len(probes), "flights_probed": sum(bool(r["summary"].get("probes")) for r in recs),
            "verdicts": dict(sorted(verdicts.items())), "triggers": dict(sorted(triggers.items())),
            "retractions": sum(len(r["summary"].get("retracted_at_s") or ()) for r in recs)}


def _group(recs, actuator, fault_type) -> dict:
    """Statistics of faulted flights (``actuator``: their common row label, or "all")."""
    outcomes = [flight_outcome(r["summary"]) for r in recs]
    correct = sum(o in r["_actuator"].split("+") for o, r in zip(outcomes, recs))
    not_iso = outcomes.count(NOT_ISOLATED)
    not_det = outcomes.count(NOT_DETECTED)
    delays = [r["summary"]["detection_delay_s"] for r in recs
              if r["summary"]["detected"] and r["summary"].get("detection_delay_s") is not None]
    single = actuator in ACTUATOR_NAMES  # RMSE in one unit, of one actuator
    rmse = [r["summary"]["estimation_rmse_deg"].get(actuator) for r in recs] if single else []
    rmse = [x for x in rmse if x is not None]
    onset = [min(f["t_s"] for f in r["summary"]["faults"]) for r in recs]
    hours = math.fsum(max(0.0, t - r["arm_after_s"]) for t, r in zip(onset, recs)) / 3600.0
    alarms = sum(r["summary"]["false_alarms"] for r in recs)
    n = len(recs)
    iso_delays = [r["summary"]["isolation_time_s"] - r["summary"]["departure_time_s"] for o, r in zip(outcomes, recs)
                  if o in r["_actuator"].split("+") and r["summary"].get("departure_time_s") is not None]
    sets = {}
    for o, r in zip(outcomes, recs):  # the ambiguity sets of the detected, not isolated flights
        if o == NOT_ISOLATED and r["summary"].get("candidates"):
            label = "+".join(r["summary"]["candidates"])
            sets[label] = sets.get(label, 0) + 1
    return {
        "actuator": actuator, "fault_type": fault_type, "flights": n,
        "detected": n - not_det, "isolated_correct": correct, "isolated_wrong": n - not_det - not_iso - correct,
        "not_isolated": not_iso, "not_detected": not_det,
        "aborted": sum(r["summary"].get("aborted") is not None for r in recs),
        "aborted_ground": sum(r["summary"].get("aborted") == "ground" for r in recs),
        "detection_rate": (n - not_det) / n, "isolation_accuracy": correct / n,
        "detection_delay_s": _stats(delays),
        # from the 2 deg / 10 % departure to the isolation, over the correctly isolated flights
        "isolation_delay_s": _stats(iso_delays),
        "candidates": dict(sorted(sets.items())),
        "ambiguous_with_truth": sum(o == NOT_ISOLATED and bool(set(r["_actuator"].split("+"))
                                                                & set(r["summary"].get("candidates") or ()))
                                    for o, r in zip(outcomes, recs)),
        # a wrong answer besides a wrong isolation: a reported candidate set that leaves the truth out
        "candidates_without_truth": sum(o == NOT_ISOLATED and bool(r["summary"].get("candidates")) and not (
            set(r["_actuator"].split("+")) & set(r["summary"]["candidates"])) for o, r in zip(outcomes, recs)),
        "active_isolation": _probes(recs),
        "estimation_rmse": {"pooled": math.sqrt(math.fsum(x * x for x in rmse) / len(rmse)) if rmse else None,
                            "max": max(rmse) if rmse else None,
                            "unit": None if not single else ("%" if actuator == "throttle" else "deg")},
        "false_alarms_before_onset": alarms, "monitored_hours_before_onset": hours,
        "false_alarms_per_hour_before_onset": _rate(alarms, hours),
    }


def _ftc(recs) -> dict | None:
    """Fault-tolerant flight over the flights with an ``[ftc]`` table: modes, success, post-fault tracking."""
    from uav_fdi.runtime.ftc import FTC_MODES, reconfiguration_success

    f = [r for r in recs if "ftc_mode" in r["summary"]]
    if not f:
        return None
    rec = [r for r in f if r["summary"].get("reconfigured_at_s") is not None]
    track = {k: _stats([r["summary"]["post_fault_tracking"][k] for r in rec
                        if r["summary"]["post_fault_tracking"].get(k) is not None])
             for k in ("airspeed_rms_mps", "altitude_max_abs_m", "bank_max_abs_deg")}
    return {"flights": len(f), "modes": {m: sum(r["summary"]["ftc_mode"] == m for r in f) for m in FTC_MODES},
            "reconfigured": len(rec), "succeeded": sum(reconfiguration_success(r["summary"]) for r in rec),
            "reconfigured_on_wrong_isolation": sum(
                r["summary"].get("isolated") not in [x["actuator"] for x in r["summary"].get("faults", ())]
                for r in rec),
            # what the re-armed diagnosis found after the reconfiguration (a false alarm in a one-fault flight)
            "second_faults": sum(r["summary"].get("second_fault") is not None for r in f),
            "post_fault_tracking_reconfigured": track}


def _confusion(recs, rows) -> list:
    m = np.zeros((len(rows), len(OUTCOMES)), int)
    for r in recs:
        m[rows.index(r["_actuator"]), OUTCOMES.index(flight_outcome(r["summary"]))] += 1
    return m.tolist()


def campaign_summary(records, name=None, spec_id=None, n_flights=None) -> dict:
    """Statistics of a campaign's finished flights (``records``: by key, as in the results file).

    Parameters
    ----------
    records : dict
        The finished flights' records, by key (:func:`~uav_fdi.campaign.results.read_results`).
    name : str, optional
        The campaign's name.
    spec_id : str, optional
        The spec's identity (:attr:`~uav_fdi.campaign.spec.CampaignSpec.spec_id`).
    n_flights : int, optional
        The number of flights in the spec (the records may be fewer).
    """
    recs = sorted(records.values() if isinstance(records, dict) else records,
                  key=lambda r: (r.get("index", 0), r["key"]))
    failed = [r for r in recs if r.get("error")]
    flown = [r for r in recs if not r.get("error")]
    diagnosed = [r for r in flown if "detected" in r["summary"]]
    faulted, free, sensor = [], [], []
    for r in diagnosed:
        faults = sorted(r["summary"]["faults"], key=lambda f: (f["t_s"], f["actuator"]))
        if r["summary"].get("sensor_faults") and not faults:  # tabulated apart: neither actuator faults nor fault-free
            sensor.append(r)
        elif faults:
            faulted.append({**r, "_actuator": "+".join(f["actuator"] for f in faults),
                            "_type": "+".join(f["type"] for f in faults)})
        else:
            free.append(r)
    actuators = sorted({r["_actuator"] for r in faulted}, key=lambda a: label_order(a, ACTUATOR_NAMES))
    types = sorted({r["_type"] for r in faulted}, key=lambda t: label_order(t, FAULT_TYPES))
    groups = []
    for a in actuators:
        for t in types:
            g = [r for r in faulted if r["_actuator"] == a and r["_type"] == t]
            if g:
                groups.append(_group(g, a, t))
    total = _group(faulted, "all", "all") if faulted else None
    ff_hours = math.fsum(r["summary"]["duration_s"] for r in free) / 3600.0
    mon_hours = math.fsum(max(0.0, r["summary"]["duration_s"] - r["arm_after_s"]) for r in free) / 3600.0
    ff_alarms = sum(r["summary"]["false_alarms"] for r in free)
    by_act = {a: 0 for a in ACTUATOR_NAMES}
    for r in free:
        for fl in r["summary"].get("false_alarm_flags", []):
            by_act[fl["actuator"]] = by_act.get(fl["actuator"], 0) + 1
    walls = [r["summary"].get("wall_time_s") for r in flown if r["summary"].get("wall_time_s") is not None]
    return {
        "campaign": name, "spec_id": spec_id, "n_flights": n_flights if n_flights is not None else len(recs),
        "finished": len(recs), "failed": len(failed), "undiagnosed": len(flown) - len(diagnosed),
        "faulted_flights": len(faulted), "fault_free_flights": len(free),
        # flights whose diagnosis ran on placeholder thresholds (an aircraft never calibrated, --uncalibrated)
        "uncalibrated_flights": sum(r["summary"].get("calibrated") is False for r in diagnosed),
        "sensor_fault_flights": {"flights": len(sensor),
                                 "isolated_right": sum(r["summary"].get("isolated") == "sensor:" +
                                                       r["summary"]["sensor_faults"][0]["sensor"] for r in sensor),
                                 "read_as_actuator": sum(r["summary"].get("isolated") is not None and not
                                                         str(r["summary"]["isolated"]).startswith("sensor:")
                                                         for r in sensor)},
        "groups": groups, "all_faults": total, "ftc": _ftc(diagnosed),
        "confusion": {
            "rows": actuators, "columns": list(OUTCOMES), "all": _confusion(faulted, actuators),
            "by_fault_type": {t: _confusion([r for r in faulted if r["_type"] == t], actuators) for t in types},
        },
        "fault_free": {
            "flights": len(free), "flight_hours": ff_hours, "monitored_hours": mon_hours,
            "false_alarms": ff_alarms, "false_alarms_per_hour": _rate(ff_alarms, mon_hours),
            "flights_with_alarm": sum(r["summary"]["false_alarms"] > 0 or bool(r["summary"]["detected"])
                                      for r in free),
            "false_isolations": sum(r["summary"].get("isolated") is not None for r in free),
            "aborted": sum(r["summary"].get("aborted") is not None for r in free),
            "aborted_ground": sum(r["summary"].get("aborted") == "ground" for r in free),
            "alarms_by_actuator": by_act,
            "active_isolation": _probes(free),
        },
        "failures": [{"key": r["key"], "name": r.get("name"), "error": r["error"]} for r in failed],
        "timing": {"flight_wall_time_s_total": math.fsum(walls),
                   "flight_wall_time_s_median": float(np.median(walls)) if walls else None},
    }


def _fmt(v, spec=".2f"):
    return "-" if v is None else format(v, spec)


def _short(a: str) -> str:
    return {"throttle": "thr", "aileron_right": "ail_r", "aileron_left": "ail_l", "elevator_right": "elv_r",
            "elevator_left": "elv_l", "rudder": "rud", NOT_ISOLATED: "not_iso", NOT_DETECTED: "not_det"}.get(a, a)


def _probe_text(a: dict) -> str:
    return (f"{a['probes']} probes in {a['flights_probed']} flights ("
            + ", ".join(f"{k} {v}" for k, v in a["triggers"].items()) + "); verdicts "
            + ", ".join(f"{k} {v}" for k, v in a["verdicts"].items()) + f"; {a['retractions']} alarms retracted")


def format_summary(s: dict) -> str:
    """The summary as a text table (what ``uav-fdi campaign`` prints).

    Parameters
    ----------
    s : dict
        A campaign summary (:func:`campaign_summary`).
    """
    out = [f"campaign {s['campaign']}: {s['finished']} of {s['n_flights']} flights finished ({s['faulted_flights']} "
           f"with a fault, {s['fault_free_flights']} fault-free, {s['failed']} failed)"]
    if s.get("uncalibrated_flights"):
        out.append(f"UNCALIBRATED: {s['uncalibrated_flights']} flights diagnosed on the package's placeholder "
                   "thresholds (--uncalibrated); their figures are not the aircraft's (run uav-fdi calibrate)")
    if s["groups"]:
        out.append(f"{'actuator':<15} {'fault type':<22} {'n':>4} {'det':>5} {'iso':>5} {'wrong':>5} {'no iso':>6} "
                   f"{'no det':>6} {'delay med / p95 / max s':>24} {'est. RMSE':>12}")
        for g in s["groups"] + [s["all_faults"]]:
            d, e = g["detection_delay_s"], g["estimation_rmse"]
            rm = "-" if e["pooled"] is None else f"{e['pooled']:.2f} {e['unit']}"
            out.append(f"{g['actuator']:<15} {g['fault_type']:<22} {g['flights']:>4} {g['detection_rate']:>5.0%} "
                       f"{g['isolation_accuracy']:>5.0%} {g['isolated_wrong']:>5} {g['not_isolated']:>6} "
                       f"{g['not_detected']:>6} {_fmt(d['median']):>8} {_fmt(d['p95']):>7} {_fmt(d['max']):>7} "
                       f"{rm:>12}")
        c = s["confusion"]
        out.append("confusion, all fault types (rows: true actuator; columns: isolated)")
        out.append(f"{'':<15}" + "".join(f"{_short(k):>8}" for k in c["columns"]))
        for a, row in zip(c["rows"], c["all"]):
            out.append(f"{a:<15}" + "".join(f"{v:>8}" for v in row))
    if s["all_faults"] and s["all_faults"]["active_isolation"]["probes"]:
        out.append("active isolation, faulted flights: " + _probe_text(s["all_faults"]["active_isolation"]))
    ff = s["fault_free"]
    if ff["flights"]:
        out.append(f"fault-free: {ff['flights']} flights, {ff['monitored_hours']:.3f} monitored flight hours, "
                   f"{ff['false_alarms']} false alarms ({_fmt(ff['false_alarms_per_hour'], '.1f')} per hour), "
                   f"{ff['flights_with_alarm']} flights with an alarm, {ff['false_isolations']} false isolations")
        if ff["active_isolation"]["probes"]:
            out.append("active isolation, fault-free flights: " + _probe_text(ff["active_isolation"]))
    ft = s.get("ftc")
    if ft:
        tr = ft["post_fault_tracking_reconfigured"]
        out.append(f"fault-tolerant flight: {ft['flights']} flights, modes "
                   + ", ".join(f"{m} {n}" for m, n in ft["modes"].items())
                   + f"; {ft['succeeded']} of {ft['reconfigured']} reconfigurations met the limits, "
                   f"{ft['reconfigured_on_wrong_isolation']} on a wrong isolation, "
                   f"{ft.get('second_faults', 0)} with a second fault diagnosed after it; median airspeed RMS "
                   f"{_fmt(tr['airspeed_rms_mps']['median'])} m/s, height error max "
                   f"{_fmt(tr['altitude_max_abs_m']['max'], '.1f')} m, bank error max "
                   f"{_fmt(tr['bank_max_abs_deg']['max'], '.1f')} deg")
    for f in s["failures"]:
        out.append(f"FAILED {f['name']}: {f['error']}")
    return "\n".join(out) + "\n"


def _csv_row(g: dict) -> dict:
    d, e = g["detection_delay_s"], g["estimation_rmse"]
    return {**{k: g[k] for k in _CSV_COLUMNS[:11]}, "delay_median_s": d["median"], "delay_p95_s": d["p95"],
            "delay_max_s": d["max"], "estimation_rmse": e["pooled"], "estimation_rmse_max": e["max"],
            "rmse_unit": e["unit"], "false_alarms": g["false_alarms_before_onset"],
            "monitored_hours": g["monitored_hours_before_onset"],
            "false_alarms_per_hour": g["false_alarms_per_hour_before_onset"]}


def write_summary(s: dict, folder) -> dict:
    """Write ``summary.json``, ``summary.csv`` (one row per group, the faulted total and the fault-free
    flights) and ``confusion.csv`` into ``folder``; returns their paths.

    Parameters
    ----------
    s : dict
        A campaign summary (:func:`campaign_summary`).
    folder : str or Path
        The campaign's output folder.
    """
    folder = Path(folder)
    paths = {"json": folder / "summary.json", "csv": folder / "summary.csv", "confusion": folder / "confusion.csv"}
    tmp = {k: p.with_name(p.name + ".tmp") for k, p in paths.items()}
    tmp["json"].write_text(json.dumps(s, indent=2) + "\n")
    with open(tmp["csv"], "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=_CSV_COLUMNS)
        w.writeheader()
        for g in s["groups"] + ([s["all_faults"]] if s["all_faults"] else []):
            w.writerow({k: "" if v is None else v for k, v in _csv_row(g).items()})
        ff = s["fault_free"]
        if ff["flights"]:
            w.writerow({"actuator": "none", "fault_type": "fault-free", "flights": ff["flights"],
                        "detected": ff["flights_with_alarm"], "isolated_wrong": ff["false_isolations"],
                        "aborted": ff["aborted"], "false_alarms": ff["false_alarms"],
                        "monitored_hours": ff["monitored_hours"],
                        "false_alarms_per_hour": "" if ff["false_alarms_per_hour"] is None
                        else ff["false_alarms_per_hour"]})
    with open(tmp["confusion"], "w", newline="") as fh:
        w = csv.writer(fh)
        c = s["confusion"]
        w.writerow(["fault_type", "true_actuator", *c["columns"]])
        for t, m in [("all", c["all"]), *c["by_fault_type"].items()]:
            for a, row in zip(c["rows"], m):
                w.writerow([t, a, *row])
    for k, p in paths.items():
        tmp[k].replace(p)  # a reader never sees a half-written summary
    return paths
