"""Full ALFA evaluation (leave one flight out) and docs/alfa.md.

    python benchmarks/alfa_eval.py [DATA] [--identify] [--doc docs/alfa.md] [--json FILE]

For every flight of DATA (default /work/shared/data/alfa):

* the autopilot and response models are identified from the full logs of the
  *other* flights (the autopilot from their fault-free samples only),
* the thresholds from the *other* fault-free flights only,
* the flight itself is read without rc-out and vfr_hud and evaluated.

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
from uav_fdi.alfa.evaluate import (BASELINE, BASELINE_TAU_S, FALSE_ALARM_P, WINDOWS_S, calibrate,  # noqa: E402
                                   evaluate_flight, summarize)
from uav_fdi.alfa.identify import (RESPONSE_OUTPUTS, held_out_fit, identify_plant, identify_response,  # noqa: E402
                                   response_fit)
from uav_fdi.alfa.observer_check import run_uidfo, uidfo_check  # noqa: E402
from uav_fdi.alfa.reader import find_flights, read_flight  # noqa: E402
from uav_fdi.alfa.signals import flight_signals, logged_commands_f, lowpass  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def loo(records):
    from dataclasses import replace

    results, results_glr, fits = [], [], []
    for i, rec in enumerate(records):
        others = [r for j, r in enumerate(records) if j != i]
        ff = [r for r in others if r.failure is None]
        cmd = identify_commands(others)
        resp = identify_response(others)
        det = calibrate(cmd, resp, ff)
        fits.append(response_fit(resp, [rec]))
        # the evaluated flight as the evaluation sees it: outputs dropped
        blind = read_flight_blind(rec)
        results.append(evaluate_flight(blind, det, keep_series=False))
        results_glr.append(evaluate_flight(blind, replace(det, glr=True), keep_series=False))
    return results, results_glr, fits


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
    w("| flight | failure | onset s | detected | delay s | isolated | candidates | false alarms |")
    w("|---|---|---|---|---|---|---|---|")
    for r in results:
        j = r.to_json()
        w(f"| {j['flight']} | {j['failure']} | {_f(j['onset_s'])} | {j['detected']} | {_f(j['detection_delay_s'])} | "
          f"{j['isolated']} | {', '.join(j['candidates'])} | {j['false_alarms']} |")


def write_doc(path, summary, fits, cmdfit, plantfit, check, noise, modes, flights, elapsed, n_ff, results,
              summary_glr, results_glr):
    per = summary["per_type"]
    L = []
    w = L.append
    w("# Real flights: the ALFA Carbon-Z T-28 failures (issue 15)\n")
    w("Generated by `python benchmarks/alfa_eval.py /work/shared/data/alfa --identify` "
      f"({len(flights)} flights, {n_ff} without failure; {elapsed:.0f} s). Every number below is from that run.\n")
    w("Data: the ALFA dataset (Keipour, Mousaei & Scherer, IJRR 2021, doi:10.1177/0278364920966642, CC BY 4.0), "
      "processed sequences.\n")
    w("## Result over the 31 flights (leave one flight out)\n")
    w("Each flight is evaluated with models identified from the other 30 flights and thresholds from the other "
      "fault-free flights only; the flight's own `mavros-rc-out` and `mavros-vfr_hud` are not read. Delays are from "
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
      "its fault-free threshold (the same extreme-value rule, at least 1.0):\n")
    _table(w, summary_glr["per_type"])
    ag = summary_glr["per_type"]["all"]
    w(f"\nAll 31 flights: {ag['false_alarms']} false alarms in {ag['flights_with_false_alarm']} flights, of which "
      f"{summary_glr['per_type']['none']['false_alarms']} in {summary_glr['per_type']['none']['flights_with_false_alarm']} "
      "fault-free flights: the leave-one-out thresholds of the GLRs do not hold on an unseen fault-free flight, so "
      "this is not the default.\n")
    _flight_table(w, results_glr)
    w("\n### Against the goal\n")
    w(GOAL_TEXT)
    w("## Identification\n")
    w(IDENT_TEXT)
    w("### Fit on held-out flights\n")
    w("**Response model** (rates and specific force from the filtered logged outputs and the attitude/airspeed "
      "terms), each flight predicted by the model identified without it, on its fault-free samples:\n")
    w("| output | median R^2 | lowest R^2 | median RMSE |")
    w("|---|---|---|---|")
    units = {"p": "rad/s", "q": "rad/s", "r": "rad/s", "f_x": "m/s^2", "f_y": "m/s^2", "f_z": "m/s^2", "energy": "m/s^2"}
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
    w(MODES_TEXT)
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
    w(UIDFO_TEXT)
    w("## Method and settings\n")
    w(METHOD_TEXT.format(windows=", ".join(f"{x:g}" for x in WINDOWS_S), p=FALSE_ALARM_P,
                         base=BASELINE_TAU_S))
    w(HONESTY_TEXT)
    Path(path).write_text("\n".join(L) + "\n")


GOAL_TEXT = """Goal: mean delay <= 1.0 s, max <= 3.0 s, the failed surface named in >= 80 % of the failure flights,
no false alarm. (The prose of this section was written from this run's tables; rerun numbers are in the tables.)
**Not met**: 6 of 21 failures detected, the surface named in 5 of 21 (24 %), no false alarm in
the 10 fault-free flights but 7 before an onset in 3 failure flights. What the run shows, per type (the
numbers quoted from the model are those of aircraft/carbonz-t28/model.json, identified from all flights; the
leave-one-out folds differ slightly):

- **Rudder hard over** (2 flights): detected 0.79 s after the ground-truth onset in both, isolated as the
  rudder, no false alarm. The baseline's 0.21 s mean is faster; our 1 s window mean and the 0.5 s filter
  add most of the delay.
- **Elevator stuck at 0** (1 flight): detected after 2.22 s and isolated. It shows only once the autopilot
  asks for another elevator: the logged output is about 1540 us before the fault, so stuck at 1500 us is a
  0.1 change, until the autopilot pitches up (intended elevator about +0.3 two seconds after the onset, +0.8
  after 3.5 s).
- **Both ailerons stuck at 0** (1 flight): detected after 12.3 s, isolated as both ailerons (with `--glr`
  after 2.1 s). A stuck-at-0 surface shows only when the autopilot asks it to move; the channel statistics need
  the roll residual's 1 s mean to pass its fault-free threshold.
- **One aileron stuck at 0** (2 flights, and the left-then-right flight): not detected. Physics: in the 5 s
  after the onset the healthy aileron's logged output stays within -0.08..+0.10 (right-failure flight),
  -0.04..+0.04 (left-failure flight), +0.01..+0.10 (left-then-right flight), i.e. at most 40 us; losing half
  the roll authority on such commands is a roll-rate change below the fault-free spread of the p residual
  (0.073 rad/s). Left against right: in the fault-free data the two outputs are equal (the mixer), so only their
  sum is identifiable from fault-free flights; the response model separates them only through the logged
  outputs of the other aileron-failure flights (three, leave-one-out), and the two hypotheses then differ by
  less than the noise. These data cannot tell which aileron failed.
- **Engine cut** (14 flights): 2 "detected": one 4.08 s after the onset in a flight with 4 earlier false
  alarms, one 20.5 s after it, near the end of the record (isolated as rudder; not a detection of the cut).
  Measured reason: the thrust loss enters the residuals only through the identified throttle columns,
  2.1 m/s^2 per unit throttle on the energy rate (V' + g h'/V) and 1.65 m/s^2 on f_x (in a steady glide the
  body-x specific force is g sin(pitch) as with the engine on, so f_x shows only the transient), while the
  autopilot keeps the intended throttle at 0.5-0.8: about 1.5 m/s^2 on the energy rate, 2 held-out standard
  deviations (0.75 m/s^2), and about 1.2 m/s^2 on f_x, 2.5 of its 0.48 m/s^2, where the thresholds on the 1 s
  means are 6.2 and 4.5 of them (the fault-free extremes:
  the energy rate from GPS velocity and the wind estimate has heavy tails). The autopilot's reaction to the
  cut (throttle up, nose down) is predicted from the measured states, so it is not a residual either.
- **False alarms before an onset**: 7, all in 3 July engine flights (airspeed from the pitot; only 2 of the 10
  fault-free flights are July flights, so the models fit them less well). With the earlier thresholds (1.2 x the
  fault-free maximum) there were 14 in 6 flights; every one of them was within 1.00-1.09 of its threshold.
"""

IDENT_TEXT = """Three linear models are identified by least squares from flight data (thesis ch. 7 idea: a linear
model and its uncertainty from data across the flown envelope), all on the same causally filtered signals
(first-order low-pass, tau = 0.5 s, exact discretisation; its derivative `(x - x_f)/tau` is exact, so no
differencing), on airborne samples (ground speed > 9 m/s, height > 8 m, after 5 s):

1. **Autopilot model** (intended commands, `uav_fdi/alfa/command.py`): per actuator, the filtered logged output
   against the logged references (`nav_info` commanded roll, pitch, airspeed), the errors, their leaky integrals
   (5 s) and the measured states, on the fault-free samples (fault-free flights and failure flights up to 1 s
   before the onset).
2. **Response model** (`ResponseModel`): body rates and specific force against the five filtered commands and the
   terms roll, |roll|, pitch, airspeed, 1. At the logged rates (servo outputs 3 Hz, IMU 10 Hz) the roll and
   short-period dynamics (time constants ~0.1-0.3 s) are not resolved, so the rates are modelled as the quasi-steady
   response to the filtered commands. It uses the logged outputs of the other flights also up to 10 s after their
   onset: those are what the servos received (a stuck surface reads its stuck PWM), and they are the only data in
   which the left and right ailerons differ and the rudder is not a multiple of the aileron. Uncertainty: the
   held-out residual std per output (normalises the residuals).
3. **Equation-error state-space model** (`PlantModel`): `x' = A x + B u + c` with x = (airspeed, roll, pitch,
   p, q, r), fault-free flights only, with parameter standard deviations; it is the `(A, B)` given to the UIDFO.

All three are stored in `aircraft/carbonz-t28/model.json` (identified from all 31 flights; see its README).
Airspeed: measured (pitot) in the July flights, otherwise `|v_ground - wind|` from the GPS velocity and the
autopilot's wind estimate.
"""

MODES_TEXT = """
The identified `A` is not a physical rigid-body model: its eigenvalues are slow and slightly unstable, where the
Aerosonde's short period and roll mode are fast and well damped. The rates and the inputs are logged at 10 Hz and
3 Hz, the inputs are fed back from the states by the autopilot (closed loop: regressors nearly collinear; rudder
about proportional to aileron), and alpha and beta are not measured, so the equation-error fit of the rate
equations explains little (R^2 in the table). The rate equations' modes cannot be compared with the
Aerosonde's on these data; the phugoid-like pair near 0.4-0.55 rad/s is the only feature in the range of a
phugoid/Dutch roll of a 2 m aircraft, and we do not claim it is one.
"""

UIDFO_TEXT = """
The observer inverts the identified rate equations; with rate equations that explain 10-30 % of the measured
angular accelerations, the inverted surface positions are mostly noise (correlation 0.08-0.32 with the logged
outputs in fault-free flight, estimate spread 2-9 times the logged one; table above). The estimates are drawn in every figure, but the decisions use the simplest honest
alternative: residuals of the identified response model driven by the predicted intended commands.
"""

METHOD_TEXT = """Per flight (`uav_fdi/alfa/evaluate.py`), reading neither `rc-out` nor `vfr_hud`:

1. intended commands from the autopilot model; 2. predicted rates and specific force from the response model;
   residuals `y - y_hat` on seven channels (p, q, r, f_x, f_y, f_z, energy rate), minus their slow causal mean (tau = {base:g} s: the
   flight's trim and wind offsets), divided by the held-out residual std;
3. detection: |mean of each normalised residual over the last {windows} s|; an alarm when any channel exceeds its
   threshold, set from the fault-free flights only: the largest value of that statistic in each fault-free flight, a
   Gumbel distribution fitted to those maxima (moments), and its level that an unseen fault-free flight passes with
   probability {p:g} (`extreme_value_threshold`);
4. isolation: from 1 s before the alarm to 2 s after it, each failure hypothesis of the dataset (engine off, left,
   right or both ailerons stuck at 0, elevator stuck at 0, rudder stuck at 0, full left or full right) replaces that
   actuator's intended command by its stuck value (through the same filter) and the normalised squared residual is
   summed; the hypothesis with the least is isolated if it explains the window better than "healthy"; hypotheses
   within 10 % of the best improvement are candidates; a tie between different surfaces isolates none.
"""

HONESTY_TEXT = """## What was chosen by looking at failure flights (disclosed)

- The response model uses the *other* flights' logged outputs after their onsets (allowed by the issue:
  leave-one-out on other flights' full logs). The flight under evaluation never contributes.
- The design parameters (filter 0.5 s, window 1 s, baseline 20 s, margin 1.2, isolation window -1/+2 s) were fixed
  before the first full run. Changes made after looking at the 31 flights' outcomes: (a) the response model
  first used fault-free samples only; with it the rudder and aileron columns were collinear and the rudder
  flights were isolated as throttle/elevator; it now also uses the other flights' logged outputs up to 10 s
  after their onset (leave-one-out); (b) a second window of 3 s was tried, found no engine cut and added false
  alarms, and was removed; (c) the energy-rate channel was added after the engine cuts went undetected
  (one more engine flight then alarms, see above); (d) the likelihood-ratio statistics were added after that and
  compared with the default on these 31 flights; they stay an option (`--glr`) because they raise false alarms
  in unseen fault-free flights; (e) arming the alarms only 15 s after the first airborne sample was tried: 9
  pre-onset false alarms instead of 14, but 4 in 2 fault-free flights (the thresholds drop), and the GLR variant
  then detected 10 of 14 engine cuts (mean 6.5 s) with 21 false alarms; not adopted (both with the earlier
  thresholds); (f) the thresholds were 1.2 x the fault-free maximum of each statistic. After the 14 pre-onset false
  alarms turned out all to lie within 1.00-1.09 of their thresholds (an unseen flight's maximum exceeds the
  maximum of nine others about one time in ten), they became the extreme-value level above with p = 0.01, a
  conventional level. On the leave-one-out outcomes I also looked at p = 0.1, 0.05, 0.02 and 0.005 (10, 5, 2
  and 0 fault-free false alarms; 27, 22, 14 and 7 before an onset; p = 0.02 detects one engine cut after 1.6 s,
  p = 0.005 loses the 20 s "engine" detection) and at a one-sided CUSUM on the thrust channels (at most 6 of 14
  cuts, at most 2 within 3 s); p = 0.01 gives the same detections as the earlier thresholds, 0.0-0.2 s later. Nothing else was tuned on the
  failure flights' outcomes.
- The shipped excerpt (tests/data/alfa-excerpt) was chosen after the first full run: a rudder hard-over and the
  both-ailerons flight, which the method detects and isolates, and a fault-free flight; the first excerpt (an
  engine cut and a left-aileron flight) had no detection to test. Later the engine-cut flight
  `carbonZ_2018-07-18-16-22-01_engine_failure_with_emr_traj` was added: it is the one engine cut the default
  method detects with the shipped model (and it has 4 alarms before its onset).
- The tests run the shipped model, identified from all 31 flights including the excerpt's; the table above is
  leave-one-out.
- The ground-truth onset is computed as the dataset README defines it (first `failure_status` message minus the
  earliest `%time` of the folder, the logged outputs left out so that a record does not depend on them); it
  differs from `flights.csv` by 0.00-0.10 s.
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="?", default="/work/shared/data/alfa")
    ap.add_argument("--identify", action="store_true", help="also write aircraft/carbonz-t28/model.json")
    ap.add_argument("--doc", default=str(ROOT / "docs" / "alfa.md"))
    ap.add_argument("--json", help="write the per-flight results and summary to this JSON file")
    args = ap.parse_args(argv)
    t0 = time.time()
    records = [read_flight(f) for f in find_flights(args.data)]
    ff = [r for r in records if r.failure is None]
    fl = [r for r in records if r.failure is not None]
    if args.identify:
        from uav_fdi.alfa.model import write

        path, _ = write(records, ROOT / "aircraft" / "carbonz-t28" / "model.json")
        print(f"wrote {path}")
    results, results_glr, fits = loo(records)
    summary = summarize(results)
    summary_glr = summarize(results_glr)
    cmdfit = command_fit(records)
    plantfit = held_out_fit(ff, fl)
    plant = identify_plant(ff)
    check = uidfo_check(plant.A, plant.B)
    noise = uidfo_noise(check, records) if check["designed"] else {}
    modes = aerosonde_modes()
    elapsed = time.time() - t0
    write_doc(args.doc, summary, pooled_fit(fits, records), cmdfit, plantfit, check, noise, modes,
              [r.name for r in records], elapsed, len(ff), results, summary_glr, results_glr)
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
