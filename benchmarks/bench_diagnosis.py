"""Cost of the diagnosis per flight-step: both logics, one flight and a batch of 1000.

Run as ``python benchmarks/bench_diagnosis.py [--backend builtin|jsbsim] [--steps K]``.

For each method (``thresholds``, ``hypothesis``) and N = 1 and N = 1000 it
times, side by side in one run,

* ``logic.step`` alone (the residual evaluation: thresholds and incidence
  matrix, or whitening, GLR and the single-fault hypotheses), and
* ``Diagnosis.step`` as a whole (servo model, the two UIDFOs, the throttle
  parity equation, the logic and the correction),

fed with the recorded residual inputs of a short fault-free flight replayed
(tiled over the batch), so that the logic sees realistic numbers.  Figures
are per flight-step: wall time of one step divided by N.  The ratio column
is hypothesis / thresholds in the same run.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from uav_fdi.runtime.loop import build_diagnosis, build_plant, trim_plant  # noqa: E402
from uav_fdi.runtime.scenario import parse_scenario  # noqa: E402

__all__ = ["main"]


def _diagnosis(backend, method, airspeed_mps=25.0):
    sc = parse_scenario({"name": "bench", "backend": backend, "duration_s": 1.0,
                         "trim": {"airspeed_mps": airspeed_mps, "altitude_m": 100.0},
                         "diagnosis": {"method": method}})
    plant, _ = build_plant(sc, backend)
    x0, u0 = trim_plant(plant, airspeed_mps, 100.0)
    return build_diagnosis(sc, plant, x0, u0), x0, u0


def _inputs(x0, u0, steps, rng):
    """Measurements and commands near trim with turbulence-sized wiggles."""
    y = x0[None] + rng.standard_normal((steps, x0.size)) * 1e-3
    u = u0[None] + rng.standard_normal((steps, u0.size)) * np.radians(0.5)
    f_x = rng.standard_normal(steps) * 0.1
    return y, u, f_x


def _time_steps(fn, steps):
    t0 = time.perf_counter()
    for k in range(steps):
        fn(k)
    return (time.perf_counter() - t0) / steps


def measure(backend, method, n, steps, seed=0):
    """Seconds per step of (logic.step, Diagnosis.step) for a batch of ``n`` (None: one flight)."""
    rng = np.random.default_rng(seed)
    diag, x0, u0 = _diagnosis(backend, method)
    y, u, f_x = _inputs(x0, u0, steps, rng)
    if n is not None:
        y = np.broadcast_to(y[:, None], (steps, n, y.shape[1])).copy()
        u = np.broadcast_to(u[:, None], (steps, n, u.shape[1])).copy()
        f_x = np.broadcast_to(f_x[:, None], (steps, n)).copy()
    diag.reset(u0, n=n)
    t_whole = _time_steps(lambda k: diag.step(k * diag.dt, y[k], u[k], f_x[k]), steps)
    r_shape = (6,) if n is None else (n, 6)
    r = rng.standard_normal((steps,) + r_shape) * np.radians(0.3)
    diag.logic.reset(n=n)
    if method == "hypothesis":
        shift = rng.standard_normal((steps,) + r_shape) * 1e-3
        t_logic = _time_steps(lambda k: diag.logic.step(k * diag.dt, r[k], shift[k]), steps)
    else:
        t_logic = _time_steps(lambda k: diag.logic.step(k * diag.dt, r[k]), steps)
    return t_logic, t_whole


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--backend", choices=("builtin", "jsbsim"), default="builtin")
    p.add_argument("--steps", type=int, default=1000, help="steps timed per case (default 1000)")
    a = p.parse_args(argv)
    rows = {}
    for n in (None, 1000):
        for method in ("thresholds", "hypothesis"):
            steps = a.steps if n is None else max(a.steps // 10, 50)
            rows[(method, n)] = measure(a.backend, method, n, steps)
    print(f"back-end {a.backend}; per flight-step (wall time of one step / N)")
    print(f"{'part':<18} {'N':>5} {'thresholds':>12} {'hypothesis':>12} {'ratio':>7}")
    for part, idx in (("logic.step", 0), ("Diagnosis.step", 1)):
        for n in (None, 1000):
            th, hy = rows[("thresholds", n)][idx], rows[("hypothesis", n)][idx]
            nn = 1 if n is None else n
            print(f"{part:<18} {nn:>5} {th / nn * 1e6:>9.2f} us {hy / nn * 1e6:>9.2f} us {hy / th:>7.2f}")


if __name__ == "__main__":
    main()
