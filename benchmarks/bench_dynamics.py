"""Steps per second of the dynamics back-ends, measured side by side in one run.

Run: ``python benchmarks/bench_dynamics.py [--seconds S]``.  Each back-end flies
the trimmed aircraft (25 m/s, 100 m) with constant commands at 100 Hz; the
built-in model is timed at N = 1 and N = 1000 (aircraft-steps per second).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from uav_fdi.dynamics.builtin import BuiltinBackend
from uav_fdi.dynamics.jsbsim_backend import JSBSimBackend
from uav_fdi.linear.trim import trim


def _time(plant, steps, u):
    plant.set_commands(u)
    t0 = time.perf_counter()
    for _ in range(steps):
        plant.set_commands(u)
        plant.step()
    return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per back-end (default 20)")
    args = ap.parse_args(argv)
    steps = int(args.seconds * 100)
    tp = trim(BuiltinBackend(), 25.0, 100.0)
    rows = []

    js = JSBSimBackend(rate_hz=100.0)
    js.reset(tp.x, tp.u)
    dt = _time(js, steps, tp.u)
    rows.append(("jsbsim", 1, steps / dt, steps / dt))

    for n in (1, 1000):
        b = BuiltinBackend(rate_hz=100.0, n=n)
        b.reset(np.tile(tp.x, (n, 1)), np.tile(tp.u, (n, 1)))
        k = steps if n == 1 else max(steps // 10, 50)
        dt = _time(b, k, np.tile(tp.u, (n, 1)))
        rows.append((f"builtin N={n}", n, k / dt, n * k / dt))

    print(f"{'back-end':<16} {'batch':>6} {'steps/s':>12} {'aircraft-steps/s':>18} {'x real time':>12}")
    for name, n, sps, asps in rows:
        print(f"{name:<16} {n:>6} {sps:>12.0f} {asps:>18.0f} {asps / 100.0:>12.0f}")
    base = rows[0][3]
    print("ratios to JSBSim (aircraft-steps/s): " + ", ".join(f"{r[0]} {r[3] / base:.2f}" for r in rows[1:]))


if __name__ == "__main__":
    main()
