"""Fault-tolerant flight: every actuator stuck or hard over, flown without and with reconfiguration.

Run from the repository root::

    python benchmarks/ftc.py                         # both back-ends, 25 m/s, seed 3
    python benchmarks/ftc.py --airspeed 22 --seed 9 --backends builtin

Every flight: 40 s at the airspeed and 100 m, light turbulence, sensor noise, the fault at 10 s,
then the isolation table's manoeuvres (a 20 deg bank at 14 s, level at 22 s, +10 m at 26 s).
Faults per actuator: ``stuck_at`` +8 deg and -8 deg (the throttle: stuck at 40 % and cut to 0 %)
and ``hardover`` (to the maximum).  Each flight is flown with ``[ftc] reconfigure = false`` and
``true``; the tracking is ``post_fault_tracking`` (from the reconfiguration, or the isolation, or the
onset, + 5 s).  A reconfigured flight succeeds as :func:`uav_fdi.runtime.ftc.reconfiguration_success`
says: it does not depart, its height stays within +-3 m (a glide excepted), its airspeed RMS is at most
1 m/s (a held throttle excepted: the airspeed is then the thrust's) and its bank is within 3 deg of the
command after settling.
"""

from __future__ import annotations

import argparse
import time
from multiprocessing import Pool

MANOEUVRES = [{"t_s": 14.0, "bank_deg": 20.0}, {"t_s": 22.0, "bank_deg": 0.0}, {"t_s": 26.0, "altitude_m": 110.0}]
ACTUATORS = ("throttle", "aileron_right", "aileron_left", "elevator_right", "elevator_left", "rudder")


def faults_of(actuator):
    if actuator == "throttle":
        return [("stuck 40 %", {"type": "stuck_at", "value_pct": 40.0}), ("cut (0 %)", {"type": "float"}),
                ("hardover", {"type": "hardover"})]
    return [("stuck +8 deg", {"type": "stuck_at", "value_deg": 8.0}),
            ("stuck -8 deg", {"type": "stuck_at", "value_deg": -8.0}), ("hardover", {"type": "hardover"})]


def flight_doc(name, backend, airspeed, seed, duration_s, faults, reconfigure):
    """The benchmarks' scenario: level at the airspeed and 100 m, light turbulence, sensor noise, the manoeuvres."""
    doc = {"name": name, "backend": backend, "duration_s": duration_s, "seed": seed,
           "trim": {"airspeed_mps": airspeed, "altitude_m": 100.0},
           "environment": {"sensor_noise": True, "turbulence": "light"}, "command": MANOEUVRES,
           "ftc": {"reconfigure": reconfigure}}
    if faults:
        doc["fault"] = list(faults)
    return doc


def fly_and_pick(doc, keys):
    """Fly ``doc`` (one BLAS thread); returns (scenario, result, the summary's ``keys`` and ``wall_s``)."""
    from uav_fdi.threads import limit_blas_threads

    limit_blas_threads()
    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import parse_scenario

    t0 = time.perf_counter()
    sc = parse_scenario(doc, source="bench")
    r = fly(sc, write_log=False)
    return sc, r, {**{k: r.summary.get(k) for k in keys}, "wall_s": time.perf_counter() - t0}


def _fly(job):
    backend, actuator, fault, airspeed, seed, reconfigure = job
    faults = [] if actuator is None else [dict(actuator=actuator, t_s=10.0, **fault)]
    sc, r, out = fly_and_pick(flight_doc("ftc", backend, airspeed, seed, 40.0, faults, reconfigure),
                              ("isolated", "isolation_time_s", "ftc_mode", "reconfigured_at_s", "post_fault_tracking",
                               "aborted", "reconfiguration", "ftc_reason"))
    if actuator is None:  # the reference: the same window as a fault at 10 s isolated at once (+ 5 s)
        from uav_fdi.runtime.ftc import post_fault_tracking

        out["post_fault_tracking_from_15s"] = post_fault_tracking(
            r.t, r.x_true, r.reference_filtered, 15.0, [c.t_s for c in sc.commands if c.bank_deg is not None])
    return out


def _cells(o):
    tr = o["post_fault_tracking"]
    if tr["from_s"] is None:  # no fault: the tracking from 15 s
        tr = o["post_fault_tracking_from_15s"]
    if o["aborted"]:
        return "departed", "-", "-"
    f = (lambda v, p=2: "-" if v is None else f"{v:.{p}f}")
    return f(tr["airspeed_rms_mps"]), f(tr["altitude_max_abs_m"], 1), f(tr["bank_max_abs_deg"], 1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--backends", nargs="+", default=["builtin", "jsbsim"])
    ap.add_argument("--airspeed", type=float, default=25.0)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    from uav_fdi.runtime.ftc import reconfiguration_success

    jobs, keys = [], []
    for be in a.backends:
        jobs.append((be, None, None, a.airspeed, a.seed, False))  # the same flight without a fault
        keys.append((be, None, None, False))
        for act in ACTUATORS:
            for name, f in faults_of(act):
                for rec in (False, True):
                    jobs.append((be, act, f, a.airspeed, a.seed, rec))
                    keys.append((be, act, name, rec))
    t0 = time.perf_counter()
    with Pool(a.workers) as pool:
        res = dict(zip(keys, pool.map(_fly, jobs, chunksize=1)))
    wall = time.perf_counter() - t0
    print(f"Fault-tolerant flight, light turbulence, {a.airspeed:g} m/s, seed {a.seed} (`python benchmarks/ftc.py`):\n")
    print("| back-end | actuator | fault | isolated | mode | airspeed RMS (m/s) off / on | height max (m) off / on "
          "| bank max (deg) off / on | reconfiguration | success |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    wins = total = 0
    for be in a.backends:
        ref = res[(be, None, None, False)]
        print(f"| {be} | none | no fault (reference, from 15 s) | - | nominal | {_cells(ref)[0]} | {_cells(ref)[1]} | "
              f"{_cells(ref)[2]} | - | - |")
        for act in ACTUATORS:
            for name, _ in faults_of(act):
                off, on = res[(be, act, name, False)], res[(be, act, name, True)]
                c0, c1 = _cells(off), _cells(on)
                plan = on.get("reconfiguration")
                if plan:
                    what = (f"trim at {plan['airspeed_mps']:.1f} m/s, held at "
                            + (f"{100 * plan['failed_position']:.0f} %" if act == "throttle"
                               else f"{plan['failed_position'] * 57.29578:+.1f} deg")
                            + f", bank {plan['trim_bank_deg']:+.1f} deg"
                            + (f", sink {plan['sink_rate_mps']:.2f} m/s" if plan["sink_rate_mps"] is not None else ""))
                else:
                    what = (on.get("ftc_reason") or "-").split(": ", 1)[-1][:160]
                isolated = on["isolated"] in ACTUATORS
                ok = reconfiguration_success(on)
                wins += ok and isolated
                total += isolated
                verdict = ("yes" if ok else "no") if isolated else "n/a (not isolated)"
                print(f"| {be} | {act} | {name} | {on['isolated'] or 'none'} | {on['ftc_mode']} | {c0[0]} / {c1[0]} | "
                      f"{c0[1]} / {c1[1]} | {c0[2]} / {c1[2]} | {what} | {verdict} |")
    print(f"\nreconfiguration success: {wins} of {total} isolated faults; {len(jobs)} flights in {wall:.0f} s on "
          f"{a.workers} workers")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
