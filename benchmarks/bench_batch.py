"""Flights per minute: built-in one by one (``fly``) against batched (``fly_batch``, N = 100 and 1000), one run.

Every flight: 20 s (``--quick``: 10 s), 25 m/s, sensor noise, light turbulence,
diagnosis on (the aircraft's ``fdi.toml``), one fault at 10-11.8 s (``--quick``:
9-9.8 s) cycling over the six actuators and the seven fault types, its own
seed.  The one-by-one rate comes from the first few flights of the same list;
the script also checks that those flights equal their batched twins (1e-9).

::

    python benchmarks/bench_batch.py            # about 2 min on an idle 2-core machine
    python benchmarks/bench_batch.py --quick    # under 1 min
    python benchmarks/bench_batch.py --blas-threads 1
    python benchmarks/bench_batch.py --airspeed-steps   # every other flight: airspeed step at 2 s

With ``--airspeed-steps`` the flights differ in their prefiltered airspeed,
so each is scheduled (gains, measurement-filter model) on its own: the
batched step is slower than when the whole batch shares one schedule.

``--blas-threads`` sets ``OPENBLAS_NUM_THREADS`` (and OMP/MKL) before numpy
loads: on a shared 2-core machine OpenBLAS threads on the loop's small
matrices can cost more than they give.  More methods (JSBSim, a process pool)
go into ``METHODS``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def _args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="10 s flights, fewer one-by-one flights (under 1 min)")
    p.add_argument("--one-by-one", type=int, default=None, help="flights flown one by one (default 5, quick 3)")
    p.add_argument("--sizes", type=int, nargs="+", default=[100, 1000], help="batch sizes (default 100 1000)")
    p.add_argument("--blas-threads", type=int, default=None, help="set OPENBLAS/OMP/MKL_NUM_THREADS")
    p.add_argument("--airspeed-steps", action="store_true", help="every other flight: airspeed step to 27 m/s at 2 s")
    return p.parse_args(argv)


ACTUATORS = ("throttle", "aileron_right", "aileron_left", "elevator_right", "elevator_left", "rudder")
FAULTS = (("stuck_at", {"value_deg": 0.0}), ("hardover", {}), ("float", {}), ("stuck", {}),
          ("bias", {"value_deg": 3.0}), ("loss_of_effectiveness", {"effectiveness": 0.0}),
          ("drift", {"value_deg": 4.0, "rate_per_s": 1.0}))


def scenarios(n: int, duration_s: float, onset_s: float, spread_s: float, airspeed_steps=False) -> list:
    """``n`` scenarios with one fault each (actuator and type cycling, onsets over ``spread_s``), seeds 0..n-1."""
    from uav_fdi.runtime.scenario import parse_scenario

    out = []
    for k in range(n):
        actuator = ACTUATORS[k % len(ACTUATORS)]
        ftype, extra = FAULTS[k % len(FAULTS)]
        extra = dict(extra)
        if actuator == "throttle" and "value_deg" in extra:
            extra["value_pct"] = 5.0 * extra.pop("value_deg")
        fault = dict(actuator=actuator, type=ftype, t_s=onset_s + spread_s * (k % 10) / 10, **extra)
        doc = {"name": f"bench-{k}", "duration_s": duration_s, "seed": k,
               "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
               "environment": {"turbulence": "light", "sensor_noise": True}, "fault": [fault]}
        if airspeed_steps and k % 2:
            doc["command"] = [{"t_s": 2.0, "airspeed_mps": 27.0}]
        out.append(parse_scenario(doc))
    return out


def one_by_one(scs, cfg):
    from uav_fdi.runtime.loop import fly

    return [fly(sc, "builtin", write_log=False, diagnosis_config=cfg) for sc in scs]


def batched(scs, cfg):
    from uav_fdi.runtime.batch import fly_batch

    return fly_batch(scs, "builtin", diagnosis_config=cfg)


#: (label, function(scenarios, config) -> results, number of flights or None for "the one-by-one count")
METHODS = [("built-in one by one", one_by_one, None)]


def main(argv=None) -> int:
    args = _args(argv)
    if args.blas_threads is not None:
        if "numpy" in sys.modules:
            raise SystemExit("--blas-threads must be set before numpy is imported")
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[var] = str(args.blas_threads)
    import numpy as np

    from uav_fdi.diagnosis.config import load_fdi_defaults

    duration, onset, spread = (10.0, 9.0, 0.9) if args.quick else (20.0, 10.0, 2.0)
    n_single = args.one_by_one or (3 if args.quick else 5)
    sizes = sorted(args.sizes)
    cfg = load_fdi_defaults("aerosonde")
    scs = scenarios(max(sizes + [n_single]), duration, onset, spread, args.airspeed_steps)
    methods = list(METHODS) + [(f"built-in batched N={n}", batched, n) for n in sizes]
    print(f"{duration:g} s flights, sensor noise, light turbulence, diagnosis on, one fault each"
          f"{', airspeed steps in every other flight' if args.airspeed_steps else ''}; "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, {os.cpu_count()} CPUs")
    batched([scs[0]], cfg)  # warm-up: imports, trim files
    rows, results = [], {}
    for label, fn, n in methods:
        n = n or n_single
        t0 = time.perf_counter()
        results[label] = fn(scs[:n], cfg)
        wall = time.perf_counter() - t0
        rows.append((label, n, wall, 60.0 * n / wall))
    base = rows[0][3]
    print(f"{'method':<28}{'flights':>8}{'wall s':>9}{'flights/min':>13}{'x one-by-one':>14}")
    for label, n, wall, rate in rows:
        print(f"{label:<28}{n:>8}{wall:>9.1f}{rate:>13.0f}{rate / base:>14.1f}")
    ref, big = results[rows[0][0]], results[rows[-1][0]]
    worst = max(float(np.nanmax(np.abs(getattr(a, k) - getattr(b, k))))
                for a, b in zip(ref, big) for k in ("x_true", "u_bar", "u_hat", "residual"))
    same = all(a.summary["isolated"] == b.summary["isolated"] and a.summary["detection_time_s"] ==
               b.summary["detection_time_s"] for a, b in zip(ref, big))
    print(f"first {len(ref)} flights, one by one vs {rows[-1][0]}: max |difference| {worst:.2g}, "
          f"same detection and isolation: {same}")
    return 0 if worst <= 1e-9 and same else 1


if __name__ == "__main__":
    sys.exit(main())
