"""Benchmark of the sliding mode observer: LMI design times and per-step cost.

Run as ``python benchmarks/bench_smo.py [--repeat N]``.  For every SMO design of the
package -- the thesis examples (§4.9.1-§4.9.6, VTOL §6.6.1) and the two observers of the
UAV's two-group configuration on each committed 25 m/s trim (the flight's SMO estimator,
with gust directions) -- it solves the design ``N`` times (default 20) and prints the
median and the maximum of the wall time of the cvxpy + Clarabel design (problem
construction and numerical re-check included) and of Clarabel's own solve time; then
the per-step cost of :meth:`DiscreteSMO.step` and of :func:`run_smo` (exact and scalar
schemes).  "margin" is the LMI strictness margin finally used: above 1e-7 when the numerical
re-check forced a re-solve (whose time the problem.solve column includes).
"""

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uav_fdi.threads import limit_blas_threads  # noqa: E402

limit_blas_threads()  # as the uav-fdi command and the tests: one BLAS thread

import numpy as np  # noqa: E402
from uav_fdi.diagnosis.smo_residuals import design_group_smos  # noqa: E402
from uav_fdi.linear.linearize import load_linear_model  # noqa: E402
from uav_fdi.observers.sliding_mode import design_smo, design_smo_robust  # noqa: E402
from uav_fdi.observers.sliding_mode.examples import (AC_A, AC_B, AC_C, THESIS, V_49, VT_A, VT_B, VT_C,  # noqa: E402
                                            VT_M, VT_Q)
from uav_fdi.observers.sliding_mode.observer import DiscreteSMO, run_smo  # noqa: E402

__all__ = ["main", "designs", "time_design"]


def designs():
    """``{name: callable returning a list of SMODesign}`` for every SMO design of the package."""
    out = {}
    for name, (W, kw, *_r) in THESIS.items():
        out[f"aircraft §{name}"] = lambda W=W, kw=kw: [design_smo(AC_A, AC_B, AC_C, W=W, V=V_49, **kw)]
    out["VTOL §6.6.1 (chapter 6)"] = lambda: [design_smo_robust(VT_A, VT_M, VT_C, VT_Q, B=VT_B)]
    for backend in ("builtin", "jsbsim"):
        path = ROOT / "trim" / f"{backend}_25mps_100m.json"
        if path.is_file():
            lm = load_linear_model(path)
            out[f"UAV {backend} 25 m/s"] = lambda lm=lm: [
                g.design for g in design_group_smos(lm.A, lm.B, lm.input_names)]
    return out


def time_design(fn, repeat):
    """Over ``repeat`` calls: wall time of the call, and per design the solve and Clarabel times.

    Returns ``(wall (repeat,), solve (repeat, k), clarabel (repeat, k), last designs)``; ``solve``
    is the wall time of ``problem.solve`` (cvxpy compilation included, re-solves added).
    """
    wall, solve, clar, ds = [], [], [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        ds = fn()
        wall.append(time.perf_counter() - t0)
        solve.append([d.solve_time for d in ds])
        clar.append([np.nan if d.solver_time is None else d.solver_time for d in ds])
    return np.array(wall), np.array(solve), np.array(clar), ds


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20, help="solves per design (default 20)")
    args = ap.parse_args(argv)
    print(f"{args.repeat} calls per design; times in ms, median / max")
    print(f"{'design':<40}{'design call':>16}{'problem.solve':>16}{'Clarabel':>16}{'objective':>11}"
          f"{'margin':>9}")
    for name, fn in designs().items():
        wall, solve, clar, ds = time_design(fn, args.repeat)
        for k, d in enumerate(ds):
            label = name if len(ds) == 1 else f"{name}, observer {k + 1}"
            call = f"{np.median(wall) * 1e3:.1f} / {wall.max() * 1e3:.1f}" if k == 0 else "(both)"
            print(f"{label:<40}{call:>16}"
                  f"{f'{np.median(solve[:, k]) * 1e3:.1f} / {solve[:, k].max() * 1e3:.1f}':>16}"
                  f"{f'{np.median(clar[:, k]) * 1e3:.1f} / {clar[:, k].max() * 1e3:.1f}':>16}"
                  f"{d.objective:>11.4g}{d.margin:>9.0e}")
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
