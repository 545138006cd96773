"""A second fault after a reconfiguration: what the re-armed diagnosis finds.

Run from the repository root::

    python benchmarks/second_fault.py                       # both back-ends, 25 m/s, seed 3
    python benchmarks/second_fault.py --backends builtin --seed 9 --workers 2

Every flight: 50 s at the airspeed and 100 m, light turbulence, sensor noise, ``[ftc] reconfigure =
true``; a first fault at 10 s (one the reconfiguration flies: a surface stuck at 8 deg, or the throttle
stuck at 40 %), the isolation table's manoeuvres (a 20 deg bank at 14 s, level at 22 s, +10 m at 26 s),
then at 30 s a second fault on each other actuator (a 5 deg bias, the throttle stuck at 60 %),
or none.  After the reconfiguration the diagnosis holds the first actuator as a known input at its
estimated position and re-arms ``rearm_after_s`` (3 s) later
(:meth:`uav_fdi.diagnosis.monitor.Diagnosis.hold`).  The table gives, per flight: the second
detection and isolation (or the ambiguity set), the delay from the second onset, the FTC mode at the
end ("2 held": re-trimmed and flown on four surfaces), whether the flight departed, and the tracking
from the second event + 5 s to the end.  With no second fault, any second event is a false alarm.
"""

from __future__ import annotations

import argparse
import math
import time
from multiprocessing import Pool

from ftc import ACTUATORS, flight_doc, fly_and_pick  # benchmarks/ftc.py: the same flights and manoeuvres

FIRST = [("aileron_right", {"type": "stuck_at", "value_deg": 8.0}),
         ("elevator_left", {"type": "stuck_at", "value_deg": 8.0}),
         ("rudder", {"type": "stuck_at", "value_deg": -8.0}),
         ("throttle", {"type": "stuck_at", "value_pct": 40.0})]
SECOND_ONSET_S = 30.0


def second_fault_of(actuator):
    if actuator == "throttle":
        return {"type": "stuck_at", "value_pct": 60.0}
    return {"type": "bias", "value_deg": 5.0}


def _fly(job):
    backend, first, first_fault, second, airspeed, seed = job
    faults = [dict(actuator=first, t_s=10.0, **first_fault)]
    if second is not None:
        faults.append(dict(actuator=second, t_s=SECOND_ONSET_S, **second_fault_of(second)))
    _, r, out = fly_and_pick(flight_doc("second-fault", backend, airspeed, seed, 50.0, faults, True),
                             ("isolated", "diagnosis_events", "ftc_mode", "reconfigured_at_s", "second_fault",
                              "aborted", "post_fault_tracking", "ftc_events"))
    s = r.summary
    if s.get("second_fault") and not s.get("aborted"):  # the tracking from the second event + 5 s
        from uav_fdi.runtime.ftc import SETTLE_AFTER_S, post_fault_tracking

        plan = s.get("reconfiguration") or {}
        out["after_second"] = post_fault_tracking(
            r.t, r.x_true, r.reference_filtered, s["second_fault"]["t_s"] + SETTLE_AFTER_S,
            bank_offset_rad=math.radians(plan.get("trim_bank_deg", 0.0)))
    return out


def verdict(job, o):
    """(second-event text, delay text, right?) of one flight."""
    second = job[3]
    later = o["diagnosis_events"][1:]
    if o["reconfigured_at_s"] is None:
        return "not reconfigured", "-", None
    if not later:
        return ("nothing (missed)" if second else "nothing"), "-", second is None
    ev = later[0]
    what = ev["isolated"] or "detected, not isolated"
    if second is None or ev["detection_time_s"] < SECOND_ONSET_S:
        return f"false alarm: {what} at {ev['detection_time_s']:.1f} s", "-", False
    delay = (ev["isolation_time_s"] or ev["detection_time_s"]) - SECOND_ONSET_S
    return what, f"{delay:.2f}", ev["isolated"] == second


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--backends", nargs="+", default=["builtin", "jsbsim"])
    ap.add_argument("--airspeed", type=float, default=25.0)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    jobs = [(b, first, ff, second, args.airspeed, args.seed) for b in args.backends for first, ff in FIRST
            for second in (None, *[a for a in ACTUATORS if a != first])]
    t0 = time.perf_counter()
    with Pool(args.workers) as pool:
        outs = pool.map(_fly, jobs, chunksize=1)
    print(f"{len(jobs)} flights, {time.perf_counter() - t0:.0f} s on {args.workers} worker(s); airspeed "
          f"{args.airspeed:g} m/s, seed {args.seed}, second fault at {SECOND_ONSET_S:g} s\n")
    print("| back-end | first fault | second fault | second event | delay (s) | right | FTC mode at the end | departed "
          "| after the second: height max (m) / airspeed RMS (m/s) / bank max (deg) |")
    print("|---|---|---|---|---|---|---|---|---|")
    right = total = 0
    for job, o in zip(jobs, outs):
        what, delay, ok = verdict(job, o)
        first = f"{job[1]} {next(iter(v for k, v in job[2].items() if k.startswith('value')))}"
        total += ok is not None
        right += bool(ok)
        a = o.get("after_second")
        after = "-" if a is None else (f"{a['altitude_max_abs_m']:.1f} / {a['airspeed_rms_mps']:.2f} / "
                                       f"{a['bank_max_abs_deg']:.1f}")
        mode = o["ftc_mode"] + (" (2 held)" if any(len(e.get("held", ())) == 2 for e in o["ftc_events"]) else "")
        print(f"| {job[0]} | {first} | {job[3] or 'none'} | {what} | {delay} | {'yes' if ok else 'no' if ok is not None else '-'} "
              f"| {mode} | {'yes' if o['aborted'] else 'no'} | {after} |")
    print(f"\n{right} of {total} reconfigured flights right (second fault isolated, or nothing when there is none)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
