"""Full ALFA evaluation (leave one flight out) and docs/alfa.md.

    python benchmarks/alfa_eval.py [DATA] [--identify] [--sensitivity] [--doc docs/alfa.md] [--json FILE]

For every flight of DATA (default /work/shared/data/alfa):

* the autopilot and response models are identified from the full logs of the
  *other* flights (the autopilot from their fault-free samples only),
* the thresholds from the fault-free data of the *other* flights only (their fault-free flights, and their
  failure flights up to 1 s before the onset), the flight envelope from their fault-free flights,
* the flight itself is read without rc-out and vfr_hud and evaluated.

``--sensitivity`` also reruns the loop with each choice made after looking at the outcomes moved (the
"Sensitivity" table of docs/alfa.md; about a minute more).

``--identify`` also writes aircraft/carbonz-t28/model.json from all flights
(what ``uav-fdi alfa`` uses by default).
"""

from __future__ import annotations

from uav_fdi.threads import limit_blas_threads

limit_blas_threads()

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from uav_fdi.alfa.command import identify_commands  # noqa: E402
from uav_fdi.alfa.evaluate import (BASELINE, BASELINE_TAU_S, CHANNEL_ARM_S, CUSUM_DRIFT_MPS2, DETECT_OUTPUTS,  # noqa: E402
                                   ENVELOPE_AIRSPEED_MARGIN_MPS, ENVELOPE_HOLD_S, FALSE_ALARM_P, PRE_ONSET_MARGIN_S,
                                   SIDE_MARGIN, THRUST_ARM_S, THRUST_HOLD_S, THRUST_MIN_ARMED_S, WINDOWS_S, calibrate,
                                   evaluate_flight, summarize)
from uav_fdi.alfa.identify import (RESPONSE_OUTPUTS, held_out_fit, identify_plant, identify_response,  # noqa: E402
                                   response_fit)
from uav_fdi.alfa.observer_check import run_uidfo, uidfo_check  # noqa: E402
from uav_fdi.alfa.reader import find_flights, read_flight  # noqa: E402
from uav_fdi.alfa.signals import flight_signals, logged_commands_f, lowpass  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def fold_models(records):
    """Per flight, the autopilot and response models identified from the other flights, and the response model's
    fit on that flight."""
    out = []
    for i, rec in enumerate(records):
        others = [r for j, r in enumerate(records) if j != i]
        resp = identify_response(others)
        out.append((identify_commands(others), resp, response_fit(resp, [rec])))
    return out


def loo(records, *, pre_onset=True, envelope=True, shared=True, models=None, glr=True):
    """Leave one flight out: models from the other flights, thresholds from their fault-free data (the fault-free
    flights and, with ``pre_onset``, the other failure flights up to their onset); ``envelope``: arm the channels
    inside the flight envelope only; ``shared``: the false-alarm probability shared within a family of statistics.
    ``models``: the :func:`fold_models` to reuse."""
    from dataclasses import replace

    models = models if models is not None else fold_models(records)
    results, results_glr, fits = [], [], []
    for i, rec in enumerate(records):
        others = [r for j, r in enumerate(records) if j != i]
        ff = [r for r in others if r.failure is None]
        cmd, resp, fit = models[i]
        det = calibrate(cmd, resp, ff, [r for r in others if r.failure is not None] if pre_onset else (),
                        envelope=envelope, shared=shared)
        fits.append(fit)
        # the evaluated flight as the evaluation sees it: outputs dropped
        blind = read_flight_blind(rec)
        results.append(evaluate_flight(blind, det, keep_series=False))
        if glr:
            results_glr.append(evaluate_flight(blind, replace(det, glr=True), keep_series=False))
    return results, results_glr, fits


#: The choices varied one at a time in the sensitivity table: (label, settings of uav_fdi.alfa.evaluate, loo options).
SENSITIVITY = [
    ("as run", {}, {}),
    ("thrust prediction with the intended throttle itself (no hold; the earlier channel)", {"THRUST_HOLD_S": 0.0}, {}),
    ("throttle hold 1 s", {"THRUST_HOLD_S": 1.0}, {}),
    ("throttle hold 3 s", {"THRUST_HOLD_S": 3.0}, {}),
    ("no flight envelope", {}, {"envelope": False}),
    ("envelope hold 0 s", {"ENVELOPE_HOLD_S": 0.0}, {}),
    ("envelope hold 2 s", {"ENVELOPE_HOLD_S": 2.0}, {}),
    ("envelope hold 10 s", {"ENVELOPE_HOLD_S": 10.0}, {}),
    ("envelope margin 0 m/s", {"ENVELOPE_AIRSPEED_MARGIN_MPS": 0.0}, {}),
    ("envelope margin 2 m/s", {"ENVELOPE_AIRSPEED_MARGIN_MPS": 2.0}, {}),
    ("envelope margin 5 m/s", {"ENVELOPE_AIRSPEED_MARGIN_MPS": 5.0}, {}),
    ("thresholds from the fault-free flights only (no pre-onset segments)", {}, {"pre_onset": False}),
    ("p = 0.01 for every statistic (not shared within a family)", {}, {"shared": False}),
    ("p = 0.05", {"FALSE_ALARM_P": 0.05}, {}),
    ("p = 0.002", {"FALSE_ALARM_P": 0.002}, {}),
]


def sensitivity(records, models):
    """The leave-one-out outcome with one choice changed at a time (:data:`SENSITIVITY`)."""
    import uav_fdi.alfa.evaluate as ev

    rows = []
    for label, settings, opts in SENSITIVITY:
        saved = {k: getattr(ev, k) for k in settings}
        try:
            for k, v in settings.items():
                setattr(ev, k, v)
            res, _, _ = loo(records, models=models, glr=False, **opts)
        finally:
            for k, v in saved.items():
                setattr(ev, k, v)
        rows.append((label, res))
    return rows


def read_flight_blind(rec):
    """The record without its logged outputs (same object otherwise)."""
    from dataclasses import replace

    return replace(rec, pwm_us=None, throttle_out=None)


def command_fit(records):
    """Leave-one-flight-out fit of the autopilot model per actuator group (fault-free samples)."""
    from uav_fdi.alfa.command import COMMAND_FEATURES, command_regressors
    from uav_fdi.alfa.identify import fault_free_mask

    out = {g: {"err": [], "y": []} for g in COMMAND_FEATURES}
    idx = {"throttle": [0], "aileron": [1, 2], "elevator": [3], "rudder": [4]}
    for i, rec in enumerate(records):
        others = [r for j, r in enumerate(records) if j != i]
        cmd = identify_commands(others)
        u_f = logged_commands_f(rec)
        R = command_regressors(rec)
        m = fault_free_mask(rec)
        for g in COMMAND_FEATURES:
            y = u_f[:, idx[g]].mean(axis=1)
            p = R[g] @ cmd.coef[g]
            mm = m & np.isfinite(y) & np.isfinite(p)
            out[g]["err"].append(y[mm] - p[mm])
            out[g]["y"].append(y[mm])
    res = {}
    for g, d in out.items():
        e, y = np.concatenate(d["err"]), np.concatenate(d["y"])
        res[g] = {"r2": float(1 - e.var() / y.var()), "rmse": float(np.sqrt((e ** 2).mean())), "std": float(y.std())}
    return res


def pooled_fit(fits, records):
    """Per output: R^2 pooled over held-out flights (weighted by samples via rmse/std)."""
    out = {}
    for n in RESPONSE_OUTPUTS:
        r2 = [f[n]["r2"] for f, r in zip(fits, records) if np.isfinite(f[n]["r2"])]
        rmse = [f[n]["rmse"] for f in fits]
        out[n] = {"r2_median": float(np.median(r2)), "r2_min": float(np.min(r2)), "rmse_median": float(np.median(rmse))}
    return out


def uidfo_noise(check, records):
    """Correlation of the UIDFO surface estimates with the logged outputs, fault-free samples."""
    from uav_fdi.alfa.identify import fault_free_mask

    est, act = [], []
    for rec in records:
        S = flight_signals(rec)
        u = logged_commands_f(rec)
        e = lowpass(run_uidfo(check["_design"], S["x"], u[:, 0], rec.rate_hz), 1.0 / rec.rate_hz)
        m = fault_free_mask(rec) & np.all(np.isfinite(e), 1)
        est.append(e[m])
        act.append(np.column_stack([u[m, 1] + u[m, 2], u[m, 3], u[m, 4]]))
    est, act = np.vstack(est), np.vstack(act)
    return {n: {"corr": float(np.corrcoef(est[:, j], act[:, j])[0, 1]), "std_estimate": float(est[:, j].std()),
                "std_logged": float(act[:, j].std())} for j, n in enumerate(["aileron sum", "elevator", "rudder"])}


def aerosonde_modes():
    from uav_fdi.linear.linearize import trim_and_linearize
    from uav_fdi.linear.modes import named_modes

    lm = trim_and_linearize("builtin", 25.0, 100.0, 0.0)
    return named_modes(lm.A)


def wind_table(records):
    """The wind sign against the pitot, per July flight (airspeed measured) and pooled."""
    from uav_fdi.alfa.reader import air_velocity, wind_check

    rows, pooled = [], {1.0: [], 0.0: [], -1.0: []}
    for rec in records:
        if not rec.airspeed_valid:
            continue
        rows.append((rec.name, wind_check(rec)))
        ok = (np.isfinite(rec.airspeed_mps) & (rec.airspeed_mps > 8.0) & np.all(np.isfinite(rec.wind_ned_mps), 1)
              & np.all(np.isfinite(rec.vel_ned_mps), 1))
        for k in pooled:
            pooled[k].append(rec.airspeed_mps[ok] - np.linalg.norm(air_velocity(rec.vel_ned_mps[ok],
                                                                                k * rec.wind_ned_mps[ok]), axis=1))
    return rows, {k: float(np.std(np.concatenate(v))) for k, v in pooled.items()}


def label_check(records, results):
    """The measured check of each label correction (reads the logged throttle output of that flight only)."""
    from uav_fdi.alfa.identify import fault_free_mask
    from uav_fdi.alfa.reader import RC_CHANNELS, label_corrections

    out = []
    by_name = {r.flight: r for r in results}
    for name, corr in label_corrections().items():
        rec = next((r for r in records if r.name == name), None)
        if rec is None:
            continue
        S = flight_signals(rec)
        thr = rec.pwm_us[:, RC_CHANNELS["throttle"]]
        at_max = np.isfinite(thr) & (thr >= 1690.0)
        k = len(thr)
        while k > 0 and (at_max[k - 1] or not np.isfinite(thr[k - 1])):
            k -= 1
        t_max = float(rec.t_s[k]) if k < len(thr) else None
        tail = rec.t_s >= (t_max if t_max is not None else np.inf)
        fpath = S["fpath_f"]
        V = S["x_f"][:, 0]
        energy = S["xdot_f"][:, 0] + 9.80665 * S["climb_f"] / np.where(V > 1.0, V, np.nan)
        ref_f, ref_n = [], 0
        for other in records:
            if other.name == name:
                continue
            so = flight_signals(other)
            m = fault_free_mask(other) & (other.pwm_us[:, RC_CHANNELS["throttle"]] >= 1690.0) & np.isfinite(so["fpath_f"])
            ref_f.append(so["fpath_f"][m])
            ref_n += int(m.sum())
        ref_f = np.concatenate(ref_f) if ref_f else np.array([np.nan])
        t0 = corr["unlabelled_from_s"]
        before = (rec.t_s >= t0 - 12.0) & (rec.t_s < t0)
        after = (rec.t_s >= t0) & (rec.t_s < (t_max if t_max is not None else t0 + 6.0))
        res = by_name.get(name)
        out.append({"flight": name, "unlabelled_from_s": t0, "throttle_max_from_s": t_max,
                    "end_s": float(rec.t_s[-1]), "fpath_tail": float(np.nanmean(fpath[tail])),
                    "energy_tail": float(np.nanmean(energy[tail])), "fpath_ref": float(np.nanmean(ref_f)),
                    "ref_samples": ref_n, "energy_before": float(np.nanmean(energy[before])),
                    "energy_after": float(np.nanmean(energy[after])),
                    "tail_alarm_s": None if res is None else res.unlabelled_alarm_s,
                    "false_alarms_before": None if res is None else res.false_alarms})
    return out


def _f(v, nd=2):
    return "-" if v is None else f"{v:.{nd}f}"


def _table(w, per):
    w("| failure | flights | detected | delay mean | delay max | isolation accuracy | false alarms (flights) | "
      "baseline (Keipour 2019) mean / max |")
    w("|---|---|---|---|---|---|---|---|")
    base_map = {"engine": "engine", "rudder": "rudder", "elevator": "elevator", "aileron (one)": "aileron",
                "aileron (both)": "aileron", "aileron (left, then right)": "aileron", "all failures": "all"}
    for g, b in per.items():
        if g == "all":
            continue
        bl = BASELINE.get(base_map.get(g, ""), None)
        bls = f"{bl['mean_s']:.2f} s / {bl['max_s']:.2f} s ({bl['flights']} flights)" if bl else "-"
        w(f"| {g} | {b['flights']} | {b['detected']} | {_f(b['delay_mean_s'])} s | {_f(b['delay_max_s'])} s | "
          f"{_f(b['isolation_accuracy'])} | {b['false_alarms']} ({b['flights_with_false_alarm']}) | {bls} |")


def _flight_table(w, results):
    w("| flight | failure | onset s | detected | delay s | detecting statistic | isolated | candidates | false alarms |")
    w("|---|---|---|---|---|---|---|---|---|")
    for r in results:
        j = r.to_json()
        fail = j["failure"] if j["unlabelled_from_s"] is None else f"None (unlabelled from {j['unlabelled_from_s']:g} s)"
        chan = j["detecting_channel"] if j["detected"] else "-"
        w(f"| {j['flight']} | {fail} | {_f(j['onset_s'])} | {j['detected']} | {_f(j['detection_delay_s'])} | "
          f"{chan} | {j['isolated']} | {', '.join(j['candidates'])} | {j['false_alarms']} |")


def write_doc(path, summary, fits, cmdfit, plantfit, check, noise, modes, flights, elapsed, n_ff, results,
              summary_glr, results_glr, winds=None, labels=None, k_thr=(float("nan"), float("nan")), diag=None,
              sens=None, command="python benchmarks/alfa_eval.py /work/shared/data/alfa --identify"):
    per = summary["per_type"]
    L = []
    w = L.append
    w("# Real flights: the ALFA Carbon-Z T-28 failures\n")
    w(f"Generated by `{command}` "
      f"({len(flights)} flights, {n_ff} without failure; {elapsed:.0f} s). Every number below is from that run, "
      "except where a paragraph says it was measured during development.\n")
    w("Data: the ALFA dataset (Keipour, Mousaei & Scherer, IJRR 2021, doi:10.1177/0278364920966642, CC BY 4.0), "
      "processed sequences.\n")
    w("## Result over the 31 flights (leave one flight out)\n")
    w("Each flight is evaluated with models identified from the other 30 flights and thresholds from the fault-free "
      "data of the other flights only (the fault-free flights, and the failure flights up to 1 s before their "
      "onsets); the flight's own `mavros-rc-out` and `mavros-vfr_hud` are not read. Delays are from "
      "the ground-truth onset (which lags the injection by up to 0.5 s); a false alarm is an alarm more than 0.5 s "
      "before the onset, or any alarm in a fault-free flight.\n")
    _table(w, per)
    a = per["all"]
    w(f"\nAll 31 flights: {a['false_alarms']} false alarms in {a['flights_with_false_alarm']} flights. The baseline "
      "(RLS on the attitude dynamics, 22 flights, 5 without failure) detects with a mean of 2.02 s (max 5.6 s), "
      "accuracy 86.36 %, and never names the surface; its aileron row pools one-aileron and both-aileron flights.\n")
    w("### Per flight\n")
    _flight_table(w, results)
    w("\n### With the likelihood-ratio statistics (`uav-fdi alfa --glr`)\n")
    w("Same models and folds; alarms also when the 2 s mean log-likelihood gain of a failure hypothesis (its "
      "actuator stuck at the hypothesised value, signature from the response model) against healthy exceeds "
      "its fault-free threshold (the same extreme-value rule, the 8 GLRs sharing p as one family, at least 1.0):\n")
    _table(w, summary_glr["per_type"])
    ag = summary_glr["per_type"]["all"]
    def _lim(r):
        if r.onset_s is not None:
            return r.onset_s - 0.5
        return r.unlabelled_from_s - 0.5 if r.unlabelled_from_s is not None else np.inf

    fa_glr = [f"{r.flight} at {t:.1f} s ({c})" for r in results_glr
              for t, c in zip(r.alarm_times_s, r.alarm_channels or []) if t < _lim(r)]
    w(f"\nAll 31 flights: {ag['false_alarms']} false alarms in {ag['flights_with_false_alarm']} flights, of which "
      f"{summary_glr['per_type']['none']['false_alarms']} in {summary_glr['per_type']['none']['flights_with_false_alarm']} "
      "fault-free flights" + (f" ({'; '.join(fa_glr)})" if fa_glr else "") + ". The GLRs add a third family of "
      "statistics (a third share of the false-alarm probability)" + (", and their leave-one-out thresholds do not "
      "hold on these flights, so this is not the default.\n" if ag["false_alarms"] else ".\n"))
    _flight_table(w, results_glr)
    w("\n### Against the goal\n")
    w(goal_text(summary, results, diag))
    if sens:
        w("### Sensitivity: each choice made after looking at the outcomes, undone or moved\n")
        w("The default detector with one setting changed at a time (same folds; false alarms counted as above):\n")
        sensitivity_table(w, sens)
        w("")
    if winds is not None:
        rows, pooled = winds
        w("## The wind convention, checked against the pitot\n")
        w("`mavros-wind_estimation` points where the wind comes *from*: the air velocity is the GPS ground velocity "
          "**plus** the wind vector (`uav_fdi.alfa.reader.air_velocity`). Checked on the flights whose pitot reads "
          "(July 2018): the spread (standard deviation) of pitot - |v_ground + s wind| over the samples above 8 m/s, "
          "and the factor k that fits |v_ground + k wind| to the pitot best (`uav_fdi.alfa.reader.wind_check`):\n")
        w("| flight | samples | s = +1 (used) | s = 0 (no wind) | s = -1 (the earlier reading) | fitted k |")
        w("|---|---|---|---|---|---|")
        for name, c in rows:
            w(f"| {name} | {c['samples']} | {c['plus']:.2f} m/s | {c['none']:.2f} m/s | {c['minus']:.2f} m/s | "
              f"{c['k']:+.2f} |")
        ks = [c["k"] for _, c in rows]
        w(f"\nPooled over the {len(rows)} flights: {pooled[1.0]:.2f} m/s with ground + wind, {pooled[0.0]:.2f} m/s "
          f"with the wind ignored, {pooled[-1.0]:.2f} m/s with ground - wind; k lies in 0.75..1.15 in "
          f"{sum(0.75 <= k <= 1.15 for k in ks)} of {len(ks)} flights (median {np.median(ks):+.2f}). The September and "
          "October flights (no pitot) take their airspeed and their air-path direction from ground + wind.\n")
    if labels:
        w("## A mislabelled flight (label check)\n")
        w("`aircraft/carbonz-t28/label_corrections.json` names each flight whose label is corrected and the time "
          "from which it is; the reader sets `FlightRecord.unlabelled_from_s`. Those samples are left out of every "
          "fault-free calibration (the autopilot and response models, the thresholds), and an alarm there is "
          "reported as `unlabelled_alarm_s`, not as a false alarm. How the tail was found (this check reads that "
          "flight's logged throttle output, which the evaluation never does):\n")
        for c in labels:
            w(f"- `{c['flight']}` (labelled no failure, {c['end_s']:.1f} s long), unlabelled from "
              f"{c['unlabelled_from_s']:g} s: the logged throttle output sits at its maximum (>= 1690 us) from "
              f"{_f(c['throttle_max_from_s'], 1)} s to the end, while the along-path specific force averages "
              f"{c['fpath_tail']:+.2f} m/s^2 there (energy rate {c['energy_tail']:+.2f} m/s^2). In the fault-free "
              f"samples of the other flights at that throttle ({c['ref_samples']} samples) it averages "
              f"{c['fpath_ref']:+.2f} m/s^2: full throttle gave a deficit, i.e. little or no thrust. The energy rate "
              f"averages {c['energy_before']:+.2f} m/s^2 in the 12 s before {c['unlabelled_from_s']:g} s and "
              f"{c['energy_after']:+.2f} m/s^2 from then until the throttle reaches its maximum. The detector (leave "
              f"one flight out) raises {c['false_alarms_before']} alarm(s) before {c['unlabelled_from_s']:g} s and "
              f"its first alarm in the tail at {_f(c['tail_alarm_s'], 1)} s.")
        w("")
    w("## Identification\n")
    w(IDENT_TEXT)
    w("### Fit on held-out flights\n")
    w("**Response model** (rates and specific force from the filtered logged outputs and the attitude/airspeed "
      "terms), each flight predicted by the model identified without it, on its fault-free samples:\n")
    w("| output | median R^2 | lowest R^2 | median RMSE |")
    w("|---|---|---|---|")
    units = {"p": "rad/s", "q": "rad/s", "r": "rad/s", "f_x": "m/s^2", "f_y": "m/s^2", "f_z": "m/s^2", "energy": "m/s^2", "f_path": "m/s^2"}
    for n, v in fits.items():
        w(f"| {n} | {v['r2_median']:.2f} | {v['r2_min']:.2f} | {v['rmse_median']:.3f} {units[n]} |")
    w("\n**Autopilot (intended-command) model**, leave one flight out, fault-free samples, normalised PWM "
      "(surfaces -1..1, throttle 0..1):\n")
    w("| actuator | R^2 | RMSE | std of the logged output |")
    w("|---|---|---|---|")
    for g, v in cmdfit.items():
        w(f"| {g} | {v['r2']:.2f} | {v['rmse']:.3f} | {v['std']:.3f} |")
    w("\n**Equation-error state-space model** `x' = A x + B u + c` (x = airspeed, roll, pitch, p, q, r), identified "
      "on the 10 fault-free flights, tested on the pre-onset samples of the 21 failure flights:\n")
    w("| equation | R^2 | RMSE | std |")
    w("|---|---|---|---|")
    for n, v in plantfit.items():
        w(f"| {n} | {v['r2']:.2f} | {v['rmse']:.3f} | {v['std']:.3f} |")
    w("\n### Identified modes beside the simulated Aerosonde\n")
    ev = check["A_eigenvalues"]
    w("Eigenvalues of the identified `A` (T-28, equation error, fault-free flights): " +
      ", ".join(f"{re:+.3f}{im:+.3f}j" for re, im in ev) + " rad/s.\n")
    w("Aerosonde (built-in model, 25 m/s, 100 m, `uav-fdi trim`):\n")
    w("| mode | eigenvalues | natural frequency rad/s | damping |")
    w("|---|---|---|---|")
    for name, m in modes.items():
        evs = ", ".join(f"{re:.3f}{im:+.3f}j" for re, im in m["eigenvalues"])
        w(f"| {name} | {evs} | {m['natural_frequency_rad_s']:.3f} | {m['damping']:.3f} |")
    w(modes_text(ev))
    w("## The UIDFO on this aircraft (C != I)\n")
    w(f"System: the identified `(A, B)`; measured: roll, pitch, p, q, r (no airspeed in the September flights, no "
      f"angle of attack or sideslip anywhere), so `C` is 5 x 6; unknown inputs: aileron (left + right, their columns "
      f"are identical), elevator, rudder; known input: the intended throttle. rank(G) = {check['rank_G']}, "
      f"rank(CG) = {check['rank_CG']} (condition (i) holds, cond(CG) = {check['cond_CG']:.0f}); "
      f"invariant zeros: {check.get('invariant_zeros')}; design "
      f"{'succeeded' if check['designed'] else 'refused: ' + str(check['reason'])}.")
    if check["designed"]:
        w(f" Error eigenvalues {[round(e[0], 2) for e in check['error_eigenvalues']]} rad/s (bandwidth 3 rad/s), run "
          f"at 10 Hz (`DiscreteUIDFO`, exact discretisation, spectral radius {check['discrete_spectral_radius']:.3f}).\n")
    w("\nThe existence conditions hold, but the estimates are not usable on these data: on the fault-free samples of "
      "all flights, the low-passed UIDFO surface estimates against the logged outputs:\n")
    w("| input | correlation | std of the estimate | std of the logged output |")
    w("|---|---|---|---|")
    for n, v in noise.items():
        w(f"| {n} | {v['corr']:.2f} | {v['std_estimate']:.3f} | {v['std_logged']:.3f} |")
    w(uidfo_text(noise, plantfit))
    w("## Method and settings\n")
    w(METHOD_TEXT.format(windows=", ".join(f"{x:g}" for x in WINDOWS_S), p=FALSE_ALARM_P,
                         base=BASELINE_TAU_S, carm=CHANNEL_ARM_S, tarm=THRUST_ARM_S, drift=CUSUM_DRIFT_MPS2,
                         tmin=THRUST_MIN_ARMED_S, side=SIDE_MARGIN, detect=", ".join(DETECT_OUTPUTS),
                         k_energy=k_thr[0], k_path=k_thr[1], cut=0.25 * (k_thr[0] + k_thr[1]), hold=THRUST_HOLD_S,
                         margin=ENVELOPE_AIRSPEED_MARGIN_MPS, ehold=ENVELOPE_HOLD_S,
                         nwin=len(WINDOWS_S) * len(DETECT_OUTPUTS), p2=2 * FALSE_ALARM_P, pre=PRE_ONSET_MARGIN_S))
    w(HONESTY_TEXT.format(hold=THRUST_HOLD_S))
    Path(path).write_text("\n".join(L) + "\n")


IDENT_TEXT = """Three linear models are identified by least squares from flight data (thesis ch. 7 idea: a linear
model and its uncertainty from data across the flown envelope), all on the same causally filtered signals
(first-order low-pass, tau = 0.5 s, exact discretisation; its derivative `(x - x_f)/tau` is exact, so no
differencing), on airborne samples (ground speed > 9 m/s, height > 8 m, after 5 s):

1. **Autopilot model** (intended commands, `uav_fdi/alfa/command.py`): per actuator, the filtered logged output
   against the logged references (`nav_info` commanded roll, pitch, airspeed), the errors, their leaky integrals
   (5 s) and the measured states, on the fault-free samples (fault-free flights and failure flights up to 1 s
   before the onset).
2. **Response model** (`ResponseModel`): body rates, specific force, the energy rate V' + g h'/V and the
   specific force along the air path against the five filtered commands and the terms roll, |roll|, pitch,
   airspeed, 1. At the logged rates (servo outputs 3 Hz, IMU 10 Hz) the roll and
   short-period dynamics (time constants ~0.1-0.3 s) are not resolved, so the rates are modelled as the quasi-steady
   response to the filtered commands. It uses the logged outputs of the other flights also up to 10 s after their
   onset: those are what the servos received (a stuck surface reads its stuck PWM), and they are the only data in
   which the left and right ailerons differ and the rudder is not a multiple of the aileron. Uncertainty: the
   held-out residual std per output (normalises the residuals).
3. **Equation-error state-space model** (`PlantModel`): `x' = A x + B u + c` with x = (airspeed, roll, pitch,
   p, q, r), fault-free flights only, with parameter standard deviations; it is the `(A, B)` given to the UIDFO.

All three are stored in `aircraft/carbonz-t28/model.json` (identified from all 31 flights; see its README).
Airspeed: measured (pitot) in the July flights, otherwise `|v_ground + wind|` from the GPS velocity and the
autopilot's wind estimate (see the wind check above). The mislabelled tail (label check above) is left out of
every fault-free sample set.
"""

def modes_text(ev):
    """The identified modes against the Aerosonde's, from this run's eigenvalues."""
    ev = np.array([complex(re, im) for re, im in ev])
    osc = sorted({round(abs(e.imag), 2) for e in ev if abs(e.imag) > 1e-6})
    unstable = int(np.sum(ev.real > 0))
    return f"""
The identified `A` is not a physical rigid-body model: its eigenvalues are slow ({unstable} of {len(ev)} with a
positive real part, the fastest {np.max(np.abs(ev)):.2f} rad/s), where the Aerosonde's short period and roll mode
are fast and well damped. The rates and the inputs are logged at 10 Hz and 3 Hz, the inputs are fed back from the
states by the autopilot (closed loop: regressors nearly collinear; rudder about proportional to aileron), and alpha
and beta are not measured, so the equation-error fit of the rate equations explains little (R^2 in the table). The
rate equations' modes cannot be compared with the Aerosonde's on these data; the oscillatory pairs (imaginary parts
{", ".join(f"{x:.2f}" for x in osc)} rad/s) are in the range of a phugoid of a 2 m aircraft, and we do not claim
they are one.
"""


def uidfo_text(noise, plantfit):
    """Why the UIDFO estimates are not used, from this run's figures."""
    if not noise:
        return "\n"
    corr = [v["corr"] for v in noise.values()]
    ratio = [v["std_estimate"] / v["std_logged"] for v in noise.values()]
    r2 = [plantfit[f"d{s}/dt"]["r2"] for s in ("p", "q", "r")]
    worst = min(noise, key=lambda n: noise[n]["corr"])
    return f"""
The observer inverts the identified rate equations; those explain {100 * min(r2):.0f}-{100 * max(r2):.0f} % of the
measured angular accelerations (equation-error table), so the inverted surface positions are noisy: correlation
{min(corr):.2f} to {max(corr):.2f} with the logged outputs in fault-free flight, estimate spread {min(ratio):.1f}-{max(ratio):.1f}
times the logged one (table above; the {worst} is the worst). The estimates are drawn in every figure, but the
decisions use the residuals of the identified response model driven by the predicted intended commands.
"""


METHOD_TEXT = """Per flight (`uav_fdi/alfa/evaluate.py`), reading neither `rc-out` nor `vfr_hud`:

1. intended commands from the autopilot model; 2. predicted rates, specific force and thrust minus drag from the
   response model; residuals `y - y_hat` on eight channels (p, q, r, f_x, f_y, f_z, the energy rate V' + g h'/V and
   the IMU's specific force along the air path), minus their slow causal mean (tau = {base:g} s: the flight's trim
   and wind offsets), divided by the held-out residual std;
3. detection, two kinds of statistic, each against a threshold from fault-free data only:
   - |mean of each normalised residual of {detect} over the last {windows} s|, armed {carm:g} s after
     the record start;
   - the thrust-loss channel: the energy deficit d (minus the mean of the baseline-removed residuals of the energy
     rate and of the along-path specific force, m/s^2) in a one-sided CUSUM, S = max(0, S + (d - {drift:g} m/s^2) dt);
     the drift is about half the loss of cruise thrust per unit mass (fixed before the run; for scale, the
     response model identified from all flights has throttle gains of {k_energy:.2f} and {k_path:.2f} m/s^2 per unit
     throttle on the two thrust outputs, so a cut at a cruise throttle of 0.5 removes about
     {cut:.1f} m/s^2). **The thrust prediction holds the intended throttle**: it uses the largest intended throttle of
     the last {hold:g} s, not the current one. After a thrust loss the autopilot answers the energy deficit with more
     throttle, never less; but the autopilot model, identified on fault-free flight where nose-down goes with throttle
     back (its pitch terms), predicts less throttle as soon as the aircraft pitches down after the cut, and so
     predicts part of the deficit away. Held, a drop of the predicted throttle reaches the thrust prediction only
     {hold:g} s later; a real throttle reduction in fault-free flight costs a short deficit, which the fault-free
     thresholds include. **Arming rule**: S is held at 0 for the first {tarm:g} s of a sequence. Every ALFA
     sequence begins with an idle descent (about its first 15 s) whose deficit is the deepest of the fault-free
     data; in two flights the throttle was still back until 27 s (measured on the residuals: deficits of 0.3-1.5
     m/s^2 at 19-27 s while the logged vfr_hud throttle read 0.44-0.57). A cut in the first {tarm:g} s of a sequence would
     be missed (the earliest ALFA onset here is at 49.9 s);
   - **flight envelope** (`flight_envelope`, `in_envelope`): an *excursion* is a stretch of flight with the
     airspeed below the lowest airspeed of the fault-free calibration flights (after {carm:g} s) minus {margin:g} m/s
     (three times the 1.26 m/s spread of ground + wind airspeed against the pitot, the wind check below). The
     window means and the CUSUM are held at 0 for {ehold:g} s after an excursion ends (about half the period of the
     slow oscillatory pair identified below, 10-13 s: the recovery from it, with the pitot at a high angle of
     attack, is outside what the models were identified on), and during an excursion that begins within such a
     hold; the CUSUM restarts from 0 after. An excursion that begins in armed flight stays armed: a thrust loss in
     a climb is itself what slows the aircraft below the edge, and its first seconds are the evidence. So a
     stall-like manoeuvre can raise an alarm only while its first excursion lasts, and not during its recovery.
     Only the low-airspeed edge bounds it: a pitch bound would also disarm the channels when a stuck elevator
     pitches the aircraft up (the elevator flight passes the fault-free pitch maximum 1.7 s after its onset, before
     its q alarm);
   - threshold rule (false-alarm rule): the statistics form families (the thrust CUSUM; the {nwin} window means;
     with `--glr`, the 8 GLRs). Each family may alarm in an unseen fault-free flight with probability {p:g},
     shared equally among its statistics (Bonferroni): the largest value of each statistic in each fault-free
     segment (armed, fault-free part only; for the CUSUM only segments with at least {tmin:g} s armed), a Gumbel
     distribution fitted to those maxima (moments), and its level passed with probability {p:g} / (statistics in
     the family) (`extreme_value_threshold`). So an unseen fault-free flight raises some alarm of the default
     detector with probability at most about {p2:g} (two families). The fault-free segments are the fault-free flights
     and the failure flights up to {pre:g} s before their onset (their fault-free part by the ground truth, as
     for the autopilot model). Under leave one flight out, the flight under test never contributes; the envelope
     comes from the fault-free flights only;
4. naming: an alarm of the thrust CUSUM while none of the surface statistics (p, q, r, f_y) is above its threshold
   (an energy deficit with quiet surface residuals) is named `throttle`. Any other alarm is isolated by the
   hypotheses: from 1 s before the alarm to 2 s after it, each failure hypothesis of the dataset (engine off, left,
   right or both ailerons stuck at 0, elevator stuck at 0, rudder stuck at 0, full left or full right) replaces that
   actuator's intended command by its stuck value (through the same filter) and the normalised squared residual is
   summed; the hypothesis with the least is isolated if it explains the window better than "healthy"; hypotheses
   within 10 % of the best improvement are candidates; a tie between different surfaces isolates none. **The side
   of an aileron is never guessed**: a single aileron or the pair is named only if every other aileron hypothesis
   costs more by {side:.0%} of the improvement; otherwise nothing is isolated and the candidates are both ailerons.

Input topics read for the flight under test: `mavros-imu-data_raw`, `mavros-nav_info-{{roll,pitch,yaw,airspeed}}`,
`mavros-local_position-velocity`, `mavros-wind_estimation`, `mavros-global_position-rel_alt` and the ground truth
`failure_status-*` (for scoring only). Not read: `mavros-rc-out`, `mavros-vfr_hud`. Keipour's baseline (RLS on the
attitude dynamics) used the attitude and its commands; it detects and does not name the surface.
"""

HONESTY_TEXT = """## What was chosen by looking at the flights (disclosed)

- The response model uses the *other* flights' logged outputs after their onsets (leave-one-out on other
  flights' full logs). The flight under evaluation never contributes.
- Fixed before any run on the failure flights: the filter (0.5 s), the 1 s window, the 20 s baseline, p = 0.01,
  the isolation window (-1/+2 s), the CUSUM drift (0.5 m/s^2, about half of the cruise thrust per unit mass).
- Chosen in the first pass after looking at leave-one-out outcomes of the 31 flights (figures of that pass, CUSUM
  alone, thresholds from the fault-free flights only, no envelope, no throttle hold):
  (a) the thrust residual: on the raw combined signal 8-10 of 14 cuts (means 10.5-12.6 s), on the signal minus a
  throttle-only prediction 14 of 14 (mean 4.9 s, max 11.0 s, 2 false alarms before an onset), on the full
  response-model residual 14 of 14 (mean 4.1 s, max 10.9 s, 1); the last was kept. Armed at 20 s it detected 12
  of 14. (b) The thrust channel's arming time: 20 s (the README's idle descent plus 5 s) left fault-free maxima at
  20-27 s where the throttle was still back (14-16-55, 17-55-30_2), so it became 30 s; 25 s and 30 s then gave the
  same outcome. (c) Flights with less than 10 s armed enter the CUSUM threshold no more (their maxima are 0 by
  construction and lowered it). (d) The channel window means are armed 15 s after the record start (the README's
  idle descent): with them armed from the start, 4 alarms at 7-12 s (ratios 1.00-1.03) were false alarms; at 30 s
  the thresholds of the shortest fault-free flights became undefined. (e) The side margin of the ailerons (10 %,
  the candidate band) replaced a first 50 %; both give the candidate pair for the both-ailerons flight. (f) The
  body-x specific force f_x no longer alarms through its 1 s mean (its three alarms were all false, ratios
  1.01-1.06, and in a steady glide f_x returns to g sin(pitch)); it stays a residual channel of the isolation.
  (g) Also tried and not adopted: the CUSUM's baseline with 10, 40 and 60 s instead of 20 s (10-12 of 14 cuts, max
  13.6-15.8 s), the intended throttle or the pitch term taken as 20 s means in the thrust prediction (12 of 14), and
  a drift of 0.65 m/s^2 (mean 2.8 s, max 10.6 s, but 6 false alarms before an onset and 1 in a fault-free flight).
  The energy-rate and along-path channels alarm only through the CUSUM (their 1 s means are noisier than the
  accumulated deficit).
- Chosen in this revision after looking at leave-one-out outcomes (all of the following; the table "Sensitivity"
  above gives this run's outcome with each choice undone or moved):
  (h) **the throttle hold** of the thrust prediction ({hold:g} s). Why it was looked for: after a cut the predicted
  throttle fell from about 0.55 to 0.34 within 3 s (the pitch terms of the autopilot model), and the predicted
  thrust-minus-drag with it by 0.5-1.1 m/s^2 in 16-22-01, 16-37-39_2 and 16-29-45. Measured during development
  (CUSUM alone, first-pass calibration; not regenerated by this script): a hold of 1, 2, 3, 5, 8 s gave 14, 14, 13,
  13, 12 of 14 cuts, means 3.0, 3.2, 3.2, 4.5, 7.0 s, max 10.7-15.7 s; 2 s, between the 1-3 s it takes the
  autopilot to pitch down after a cut, was kept rather than the best mean. Also measured and not adopted: a thrust
  prediction from the references only (airspeed error, its integral, airspeed, roll terms; 12 of 14, mean 10.4 s),
  the same with the commanded roll (12 of 14, 11.9 s), a throttle model without its pitch terms (12 of 14, 10.9 s),
  one with the commanded but not the measured pitch (14 of 14, mean 3.7 s, max 8.3 s, but 4 false alarms in 3
  flights); a GLR with unknown onset and unknown size of the deficit (windows 1-10 s, normalised by sqrt(n) or n)
  instead of the CUSUM (10-13 of 14, means 4.3-7.4 s); an induced-drag term tan^2(roll) in the thrust prediction
  (mean 2.9 s, max 10.6 s: the maximum did not move, and it changes the model format). (i) **The flight envelope**:
  looked for because of the stall-like manoeuvre of 16-39-00_2 (64-72 s, airspeed down to 7.5 m/s), whose alarms
  (q at 68.5 s, the CUSUM at 71.0 s) were false alarms. A first envelope that also bounded the pitch (the fault-free
  maximum) missed the elevator failure, so the pitch bound was dropped; the margin (three times the measured airspeed
  spread) and the hold (half the identified slow period) were stated from those figures, and the table shows the
  outcome for other values. The next version held the channels during every excursion as well: the same
  leave-one-out outcome (measured during development), but with the shipped model (all 31 flights) the
  excerpt's engine cut 16-22-01, which slows from 17 to 8.3 m/s in the 2 s after its onset, was found at 13.2 s instead of 1.0 s (its CUSUM stood at
  0.994 of the threshold when the airspeed crossed the edge). Holding only after an excursion (and during one that
  begins within a hold) is the rule kept; it was chosen after that outcome on that one flight, for the reason
  given under Method. (j) **Thresholds from the failure flights' fault-free parts as well**: only 7 of the 10
  fault-free flights have 10 s of flight after the CUSUM's arming, so its threshold came from 7 maxima; the
  failure flights add 21 fault-free segments. Without the envelope, the stall-like manoeuvre set the CUSUM
  threshold (measured during development before the throttle hold: 13 of 14 cuts, mean 6.2 s; with it: the
  Sensitivity row "no flight envelope"), so (j) came after (i). (k) **The false-alarm probability shared within a
  family** (Bonferroni): with p = 0.01 for each statistic the f_y window mean of 16-22-01 alarmed at 48.3 s (1.03
  times its threshold, in a turn reversal from +45 to -16 deg of roll), as the rule allows: six statistics at 0.01
  each allow about 6 % per flight, about two flights in 31. Sharing p = 0.01 among all six statistics (the CUSUM
  included; measured during development, with the first envelope rule) gave 0 false alarms and 18 of 21 named, but
  engine cuts at mean 4.6 s, max 13.4 s; sharing it within
  each family (the CUSUM keeps 0.01, the five window means share 0.01) was kept: at most about 2 % per unseen
  fault-free flight by the rule.
- The GLR variant (`--glr`) with the thresholds of this revision (each GLR at p = 0.01 / 8): listed above; it stays
  off by default.
- The shipped excerpt (tests/data/alfa-excerpt) was chosen in earlier work: a rudder hard-over, the both-ailerons
  flight, a fault-free flight, and the engine-cut flight `carbonZ_2018-07-18-16-22-01_engine_failure_with_emr_traj`
  (a July flight with a pitot, which the wind check also uses).
- The tests run the shipped model, identified from all 31 flights including the excerpt's; the tables above are
  leave-one-out. Within a fold, the calibration flights' residuals are computed with models that were identified
  on those same flights (as in the first pass), so the thresholds are set on in-sample residuals.
- The ground-truth onset is computed as the dataset README defines it (first `failure_status` message minus the
  earliest `%time` of the folder, the logged outputs left out so that a record does not depend on them); it
  differs from `flights.csv` by 0.00-0.10 s.
"""


def goal_text(summary, results, diag=None):
    """The targets against this run's figures (all numbers computed here)."""
    per = summary["per_type"]
    fail = [r for r in results if r.failure is not None]
    eng = [r for r in fail if r.failure == "engine"]
    eng_named = [r for r in eng if r.detected and r.isolated == "throttle"]
    delays = [r.detection_delay_s for r in eng_named]
    pre = sum(r.false_alarms for r in fail)
    pre_flights = [r.flight for r in fail if r.false_alarms]
    ff = [r for r in results if r.failure is None]
    ff_fa = sum(r.false_alarms for r in ff)
    named = sum(bool(r.isolation_correct()) for r in fail)
    singles = [r for r in fail if r.failure in ("aileron_left", "aileron_right") or " then " in (r.failure or "")]
    wrong_side = [r.flight for r in singles if r.isolated in ("aileron_left", "aileron_right")
                  and r.isolated != r.failed[0]]
    both = [r for r in fail if r.failure == "aileron_left+aileron_right"]

    def ok(c):
        return "met" if c else "**not met**"

    L = ["| target | measured | |", "|---|---|---|"]
    L.append(f"| engine cuts: >= 13 of 14 detected and named throttle | {len(eng_named)} of {len(eng)} | "
             f"{ok(len(eng_named) >= 13)} |")
    if delays:
        L.append(f"| engine: mean delay <= 3.5 s | {np.mean(delays):.2f} s | {ok(np.mean(delays) <= 3.5)} |")
        L.append(f"| engine: max delay <= 8 s | {np.max(delays):.2f} s | {ok(np.max(delays) <= 8.0)} |")
    L.append(f"| 0 false alarms before any onset | {pre} in {len(pre_flights)} flights | {ok(pre == 0)} |")
    L.append(f"| 0 false alarms in the fault-free flights | {ff_fa} | {ok(ff_fa == 0)} |")
    for g in ("rudder", "elevator"):
        b = per.get(g)
        if b:
            L.append(f"| {g}: detected and named | {b['detected']} of {b['flights']} detected, isolation "
                     f"{_f(b['isolation_accuracy'])}, mean {_f(b['delay_mean_s'])} s | "
                     f"{ok(b['detected'] == b['flights'] and b['isolation_accuracy'] == 1.0)} |")
    for r in both:
        d = r.detection_delay_s
        L.append(f"| both ailerons named as the pair within 3 s | detected after {_f(d)} s, isolated {r.isolated}, "
                 f"candidates {', '.join(r.candidates) or '-'} | "
                 f"{ok(r.isolated == 'aileron_left+aileron_right' and d is not None and d <= 3.0)} |")
    L.append(f"| single ailerons: no wrong side | wrong side in {len(wrong_side)} of {len(singles)} | "
             f"{ok(not wrong_side)} |")
    L.append(f"| failed actuator named in >= 75 % of failure flights, 0 false alarms | {named} of {len(fail)} "
             f"({100.0 * named / len(fail):.0f} %), {pre + ff_fa} false alarms | "
             f"{ok(named >= 0.75 * len(fail) and pre + ff_fa == 0)} |")
    fa = []
    for r in results:
        lim = r.onset_s - 0.5 if r.onset_s is not None else (r.unlabelled_from_s - 0.5 if r.unlabelled_from_s
                                                              is not None else np.inf)
        for t, c in zip(r.alarm_times_s, r.alarm_channels or []):
            if t < lim:
                fa.append(f"{r.flight} at {t:.1f} s ({c})")
    L.append("")
    L.append("False alarms of this run: " + ("; ".join(fa) if fa else "none") + ".")
    return "\n".join(L) + "\n\n" + (goal_notes(diag) if diag else "") + "\n"


def goal_notes(diag):
    """What stands in the way, from this run's figures (:func:`diagnostics`)."""
    eng = diag["engine"]
    slow = max(eng, key=lambda e: e["delay_s"] if e["delay_s"] is not None else np.inf)
    others = [e for e in eng if e is not slow]
    L = ["What stands in the way (measured on this run; see the per-flight table):", ""]
    L.append(
        f"- **Engine, max delay**: the slowest cut is {slow['flight']} ({_f(slow['delay_s'])} s). Its energy deficit "
        f"(the CUSUM's input) averages {slow['d4']:+.2f} m/s^2 over the 4 s after the onset and {slow['d10']:+.2f} "
        f"over 10 s, against the drift of {CUSUM_DRIFT_MPS2:g} m/s^2; the other {len(others)} cuts average "
        f"{min(e['d4'] for e in others):+.2f} to {max(e['d4'] for e in others):+.2f} (4 s) and "
        f"{min(e['d10'] for e in others):+.2f} to {max(e['d10'] for e in others):+.2f} (10 s). Its largest roll "
        f"angle in the 5 s after the onset is {slow['roll_deg']:.0f} deg (a bank turn: the drag the response model "
        "predicts from the roll terms is what the cut's deficit is measured against). With the deficit near the "
        "drift for 10 s, the CUSUM needs about that long at a threshold that holds the fault-free false-alarm "
        "level; with p = 0.05 it is found within 8 s, at the price of false alarms in other flights (Sensitivity "
        "table, when generated), and a drift of 0.4 m/s^2 did not shorten it (10.5 s, measured during "
        "development with the CUSUM alone).")
    for a in diag["ailerons"]:
        L.append(
            f"- **{a['failure']}** ({a['flight']}): detected "
            f"{'after ' + _f(a['delay_s']) + ' s' if a['delay_s'] is not None else 'never'}"
            f", isolated {a['isolated']}. In the first {a['horizon']:g} s after the onset the largest statistic "
            f"reaches {a['ratio']:.2f} times its threshold ({a['stat']}), while the roll command moves by "
            f"{a['roll_cmd_deg']:.0f} deg in that window: the stuck surface has not yet moved any residual out of the "
            "fault-free range.")
    L.append("- **Single ailerons**: no side is named that the data do not separate. Left and right are equal in "
             "fault-free flight (the mixer), so the sides are separable only through the other aileron-failure "
             "flights' logged outputs; the isolation never names a side it cannot tell (both ailerons as "
             "candidates).")
    return "\n".join(L) + "\n"


def diagnostics(records, models, results):
    """Figures for :func:`goal_notes`: per engine cut the mean energy deficit after the onset; per aileron failure
    the largest statistic over its threshold in the first 3 s (same folds as the evaluation)."""
    from uav_fdi.alfa.evaluate import detection_stats, residuals, stat_names, thrust_deficit

    by = {r.flight: r for r in results}
    eng, ail = [], []
    for i, rec in enumerate(records):
        if rec.failure is None or not (rec.failure == "engine" or "aileron" in rec.failure):
            continue
        cmd, resp, _ = models[i]
        blind = read_flight_blind(rec)
        R = residuals(blind, cmd, resp)
        t = blind.t_s - blind.onset_s
        res = by[rec.name]
        if rec.failure == "engine":
            d = thrust_deficit(R)
            roll = np.degrees(np.nanmax(np.abs(R["S"]["x"][(t >= 0) & (t < 5), 1])))
            eng.append({"flight": rec.name, "delay_s": res.detection_delay_s, "roll_deg": float(roll),
                        "d4": float(np.nanmean(d[(t >= 0) & (t < 4)])),
                        "d10": float(np.nanmean(d[(t >= 0) & (t < 10)]))})
            continue
        others = [r for j, r in enumerate(records) if j != i]
        det = calibrate(cmd, resp, [r for r in others if r.failure is None],
                        [r for r in others if r.failure is not None])
        W = detection_stats(R, blind, resp, det.envelope)
        horizon = 3.0
        win = (t >= -0.5) & (t <= horizon)
        ratio = np.nan_to_num(W[win] / det.thresholds)[:, :len(WINDOWS_S) * len(DETECT_OUTPUTS) + 1]
        k = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        rc = np.degrees(R["S"]["ref"][win, 0])
        ail.append({"flight": rec.name, "failure": rec.failure, "delay_s": res.detection_delay_s,
                    "isolated": res.isolated, "horizon": horizon, "ratio": float(ratio[k]), "stat": stat_names()[k[1]],
                    "roll_cmd_deg": float(np.nanmax(rc) - np.nanmin(rc))})
    return {"engine": eng, "ailerons": ail}


def sensitivity_table(w, rows):
    w("| choice | engine named | engine mean / max | named (all failures) | false alarms (flights) | both ailerons |")
    w("|---|---|---|---|---|---|")
    for label, res in rows:
        fail = [r for r in res if r.failure is not None]
        eng = [r for r in fail if r.failure == "engine"]
        named = [r for r in eng if r.detected and r.isolated == "throttle"]
        d = [r.detection_delay_s for r in named]
        both = [r for r in fail if r.failure == "aileron_left+aileron_right"]
        b = both[0] if both else None
        fa = sum(r.false_alarms for r in res)
        n_fa = sum(r.false_alarms > 0 for r in res)
        w(f"| {label} | {len(named)} of {len(eng)} | {_f(np.mean(d) if d else None)} / {_f(max(d) if d else None)} s | "
          f"{sum(bool(r.isolation_correct()) for r in fail)} of {len(fail)} | {fa} ({n_fa}) | "
          + (f"{_f(b.detection_delay_s)} s, {b.isolated}" if b is not None and b.detected else "-") + " |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="?", default="/work/shared/data/alfa")
    ap.add_argument("--identify", action="store_true", help="also write aircraft/carbonz-t28/model.json")
    ap.add_argument("--doc", default=str(ROOT / "docs" / "alfa.md"))
    ap.add_argument("--json", help="write the per-flight results and summary to this JSON file")
    ap.add_argument("--sensitivity", action="store_true",
                    help="also rerun the evaluation with each choice made after looking at the outcomes moved "
                         "(about 15 more runs of the leave-one-out loop)")
    args = ap.parse_args(argv)
    t0 = time.time()
    records = [read_flight(f) for f in find_flights(args.data)]
    ff = [r for r in records if r.failure is None]
    fl = [r for r in records if r.failure is not None]
    if args.identify:
        from uav_fdi.alfa.model import write

        path, _ = write(records, ROOT / "aircraft" / "carbonz-t28" / "model.json")
        print(f"wrote {path}")
    models = fold_models(records)
    results, results_glr, fits = loo(records, models=models)
    summary = summarize(results)
    summary_glr = summarize(results_glr)
    cmdfit = command_fit(records)
    plantfit = held_out_fit(ff, fl)
    plant = identify_plant(ff)
    check = uidfo_check(plant.A, plant.B)
    noise = uidfo_noise(check, records) if check["designed"] else {}
    modes = aerosonde_modes()
    winds = wind_table(records)
    resp_all = identify_response(records)
    k_thr = tuple(float(resp_all.K[RESPONSE_OUTPUTS.index(o), 0]) for o in ("energy", "f_path"))
    labels = label_check(records, results)
    diag = diagnostics(records, models, results)
    sens = sensitivity(records, models) if args.sensitivity else None
    elapsed = time.time() - t0
    command = f"python benchmarks/alfa_eval.py {args.data}" + (" --identify" if args.identify else "") + (
        " --sensitivity" if args.sensitivity else "")
    write_doc(args.doc, summary, pooled_fit(fits, records), cmdfit, plantfit, check, noise, modes,
              [r.name for r in records], elapsed, len(ff), results, summary_glr, results_glr, winds, labels, k_thr,
              diag, sens, command)
    print(f"wrote {args.doc}")
    for g, b in summary["per_type"].items():
        print(g, b)
    if args.json:
        check.pop("_design", None)
        Path(args.json).write_text(json.dumps({"flights": [r.to_json() for r in results], "summary": summary,
                                               "response_fit": fits, "command_fit": cmdfit, "plant_fit": plantfit,
                                               "uidfo": check, "uidfo_noise": noise}, indent=1) + "\n")


if __name__ == "__main__":
    main()
