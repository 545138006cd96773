"""The airspeed loop in rough air: ``[controller] airspeed_loop = "throttle"`` against ``"energy"``.

Run from the repository root::

    python benchmarks/airspeed_loop.py                       # JSBSim and built-in, 26 m/s, moderate, seeds 1-5, 60 s
    python benchmarks/airspeed_loop.py --airspeed 22 --turbulence light --backends builtin
    python benchmarks/airspeed_loop.py --steps               # still-air steps: scenarios/airspeed-step.toml, height-step.toml

Every flight: straight and level at the airspeed and 100 m, sensor noise on, the turbulence level, the
seed.  Figures (true state against the prefiltered references, over the whole flight):

* ``V RMS``: airspeed error RMS, m/s (the target: at most 1 m/s);
* ``|h| max``: largest height error, m (the target: within 3 m);
* ``thr@0``: fraction of the time the throttle command sits at its lower limit (0);
* ``dthr``: sample-to-sample standard deviation of the throttle command (0..1);
* ``delev``: the same for the right elevator, deg.

``--steps``: the fault-free still-air step scenarios (no turbulence, no sensor noise) with each loop: the
step's overshoot, its settling time (last entry into +-0.2 m/s or +-0.5 m of the new reference), the other
channel's largest excursion, and the summary's ``max_abs_tracking_error`` (15 s after the command).

The flights run one at a time (the machine's cores are shared); ``--jobs N`` runs N in parallel.
"""

from __future__ import annotations

import argparse
import math
import time
from multiprocessing import Pool

LOOPS = ("throttle", "energy")


def _fly(job):
    from uav_fdi.threads import limit_blas_threads

    limit_blas_threads()
    import numpy as np

    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import parse_scenario

    backend, loop, airspeed, turbulence, seed, duration = job
    doc = {"name": "airspeed-loop", "backend": backend, "duration_s": duration, "seed": seed,
           "trim": {"airspeed_mps": airspeed, "altitude_m": 100.0},
           "environment": {"turbulence": turbulence, "sensor_noise": True},
           "controller": {"airspeed_loop": loop}}
    r = fly(parse_scenario(doc, source="bench"), write_log=False)
    e = r.x_true[:, 2] - r.reference_filtered[:, 0]
    h = -r.x_true[:, 8] - r.reference_filtered[:, 1]
    return {"v_rms": float(np.sqrt(np.mean(e ** 2))), "h_max": float(np.abs(h).max()),
            "thr0": float(np.mean(r.u_bar[:, 0] <= 0.0)), "dthr": float(np.diff(r.u_bar[:, 0]).std()),
            "delev": math.degrees(float(np.diff(r.u_bar[:, 3]).std())), "aborted": r.summary["aborted"]}


STEP_FILES = ("scenarios/airspeed-step.toml", "scenarios/height-step.toml")


def _step(job):
    import numpy as np

    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import load_scenario

    backend, loop, path = job
    sc = load_scenario(path)
    sc.airspeed_loop = loop
    r = fly(sc, backend, write_log=False)
    t, V, h = r.t, r.x_true[:, 2], -r.x_true[:, 8]
    c = sc.commands[0]
    after = t >= c.t_s
    if c.airspeed_mps is not None:
        y, y0, y1, tol, other, o0 = V, sc.airspeed_mps, c.airspeed_mps, 0.2, h, sc.altitude_m
    else:
        y, y0, y1, tol, other, o0 = h, sc.altitude_m, c.altitude_m, 0.5, V, sc.airspeed_mps
    sign = np.sign(y1 - y0)
    out = np.flatnonzero(after & (np.abs(y - y1) > tol))
    settle = float(t[out[-1]] + r.t[1] - c.t_s) if out.size else 0.0
    return {"overshoot": float(max(0.0, (sign * (y[after] - y1)).max())), "settle_s": settle,
            "coupling": float(np.abs(other - o0).max()), "tracking": r.summary["max_abs_tracking_error"],
            "aborted": r.summary["aborted"]}


def steps(backends):
    jobs = [(b, loop, f) for f in STEP_FILES for b in backends for loop in LOOPS]
    print("still-air steps (no turbulence, no sensor noise); settling: last entry into +-0.2 m/s or +-0.5 m")
    print("| scenario | back-end | loop | overshoot | settling (s) | other channel max dev | max abs error after 15 s "
          "(V m/s, h m) |")
    print("|---|---|---|---|---|---|---|")
    for j in jobs:
        r = _step(j)
        unit, other = ("m/s", "m") if "airspeed" in j[2] else ("m", "m/s")
        tr = r["tracking"]
        flag = "" if r["aborted"] is None else " (departure)"
        print(f"| {j[2].split('/')[-1]} | {j[0]} | {j[1]}{flag} | {r['overshoot']:.3f} {unit} | {r['settle_s']:.2f} | "
              f"{r['coupling']:.3f} {other} | {tr['airspeed_mps']:.3f}, {tr['altitude_m']:.3f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--backends", nargs="+", default=["jsbsim", "builtin"], choices=["jsbsim", "builtin"])
    ap.add_argument("--airspeed", type=float, default=26.0, help="m/s (default 26)")
    ap.add_argument("--turbulence", default="moderate", choices=["none", "light", "moderate", "severe"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--duration", type=float, default=60.0, help="s (default 60)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--steps", action="store_true", help="the still-air step scenarios instead")
    a = ap.parse_args(argv)
    if a.steps:
        return steps(a.backends)
    jobs = [(b, loop, a.airspeed, a.turbulence, s, a.duration) for b in a.backends for loop in LOOPS for s in a.seeds]
    t0 = time.perf_counter()
    if a.jobs > 1:
        with Pool(a.jobs) as pool:
            out = pool.map(_fly, jobs)
    else:
        out = [_fly(j) for j in jobs]
    res = dict(zip(jobs, out))
    print(f"{a.airspeed:g} m/s, 100 m, turbulence {a.turbulence}, sensor noise, {a.duration:g} s, seeds "
          f"{' '.join(map(str, a.seeds))}")
    seeds_hdr = " ".join(f"{'s' + str(s):>5}" for s in a.seeds)
    print(f"| back-end | loop | V RMS (m/s) {seeds_hdr} | mean | \\|h\\| max (m) {seeds_hdr} | max | thr@0 | dthr | "
          "delev (deg) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for b in a.backends:
        for loop in LOOPS:
            rows = [res[(b, loop, a.airspeed, a.turbulence, s, a.duration)] for s in a.seeds]
            v = [r["v_rms"] for r in rows]
            h = [r["h_max"] for r in rows]
            mean = lambda k: sum(r[k] for r in rows) / len(rows)  # noqa: E731
            flag = "" if all(r["aborted"] is None for r in rows) else " (departure)"
            print(f"| {b} | {loop}{flag} | {' '.join(f'{x:5.3f}' for x in v)} | {sum(v) / len(v):.3f} | "
                  f"{' '.join(f'{x:5.2f}' for x in h)} | {max(h):.2f} | {mean('thr0'):.3f} | {mean('dthr'):.4f} | "
                  f"{mean('delev'):.3f} |")
    print(f"wall time {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
