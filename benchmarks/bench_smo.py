"""Benchmark of the sliding mode observer: LMI design times and per-step cost.

Run as ``python benchmarks/bench_smo.py``.  Prints, for the thesis examples,
the wall time of the cvxpy + Clarabel design (problem construction included)
and Clarabel's own solve time, then the per-step cost of
:meth:`DiscreteSMO.step` and of :func:`run_smo` (exact and scalar schemes).
"""

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from uav_fdi.observers.smo_examples import (AC_A, AC_B, AC_C, THESIS, V_49, VT_B, VT_C, VT_M, VT_Q,  # noqa: E402
                      VT_A)
from uav_fdi.observers.smo_design import design_smo, design_smo_robust  # noqa: E402
from uav_fdi.observers.smo_observer import DiscreteSMO, run_smo  # noqa: E402

__all__ = ["main"]


def _best(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main():
    print(f"{'design':<34}{'wall [ms]':>10}{'solver [ms]':>12}{'objective':>12}")
    for name, (W, kw, *_r) in THESIS.items():
        t, d = _best(lambda: design_smo(AC_A, AC_B, AC_C, W=W, V=V_49, **kw), 5)
        print(f"{'aircraft §' + name:<34}{t * 1e3:>10.1f}{d.solver_time * 1e3:>12.1f}"
              f"{d.objective:>12.4f}")
    t, d = _best(lambda: design_smo_robust(VT_A, VT_M, VT_C, VT_Q, B=VT_B), 5)
    print(f"{'VTOL §6.6.1 (chapter 6)':<34}{t * 1e3:>10.1f}{d.solver_time * 1e3:>12.1f}"
          f"{d.objective:>12.3g}")
    d = design_smo(AC_A, AC_B, AC_C, W=THESIS["4.9.1"][0], V=V_49)
    print(f"\n{'runtime (aircraft §4.9.1)':<34}{'us/step':>10}")
    rng = np.random.default_rng(0)
    Y = 1e-2 * rng.normal(size=(2000, 4))
    for scheme in ("exact", "scalar"):
        for rate in (100.0, 1000.0):
            obs = DiscreteSMO(d, rate, rho=50.0, delta=1e-5, scheme=scheme)
            t0 = time.perf_counter()
            for y in Y:
                obs.step(y)
            ts = (time.perf_counter() - t0) / len(Y)
            t0 = time.perf_counter()
            run_smo(d, Y, rate_hz=rate, rho=50.0, delta=1e-5, scheme=scheme)
            tr = (time.perf_counter() - t0) / len(Y)
            print(f"{f'step, {scheme}, {rate:.0f} Hz':<34}{ts * 1e6:>10.1f}")
            print(f"{f'run_smo, {scheme}, {rate:.0f} Hz':<34}{tr * 1e6:>10.1f}")


if __name__ == "__main__":
    main()
