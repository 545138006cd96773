"""Benchmark of the observer design and the discrete observer.

Run as ``python benchmarks/bench_observers.py``.  Prints the design time of one
UIDFO (closed-form and fmincon-style tuning) on the Aerosonde-like linear
model, the per-step cost of :class:`DiscreteUIDFO.step` and of the array
function, and the tuning figures at lambda = -1000 beside the paper's.
"""

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from uav_fdi.observers import (DiscreteUIDFO, aerosonde_like_linear_model,  # noqa: E402
                               design_uidfo, run_discrete_uidfo)

__all__ = ["main"]


def _timeit(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    A, B = aerosonde_like_linear_model()
    G, Bk = B[:, [0, 1, 3]], B[:, [2, 4, 5]]
    rows = []
    t_cf = _timeit(lambda: design_uidfo(A, G, np.eye(9), Bk, bandwidth_rad_s=1000.0), 20)
    t_fm = _timeit(lambda: design_uidfo(A, G, np.eye(9), Bk, bandwidth_rad_s=1000.0,
                                        tuning="fmincon"), 3)
    rows.append(("design, closed-form tuning", t_cf * 1e3, "ms"))
    rows.append(("design, fmincon-style tuning (SLSQP)", t_fm * 1e3, "ms"))
    d = design_uidfo(A, G, np.eye(9), Bk, bandwidth_rad_s=1000.0)
    obs = DiscreteUIDFO(d, 100.0)
    rng = np.random.default_rng(0)
    K = 20000
    Y = rng.standard_normal((K, 9)) * 1e-3
    U = rng.standard_normal((K, 3)) * 1e-3
    t0 = time.perf_counter()
    for k in range(K):
        obs.step(Y[k], U[k])
    rows.append(("DiscreteUIDFO.step (100 Hz, FOH y)", (time.perf_counter() - t0) / K * 1e6, "us"))
    t_arr = _timeit(lambda: run_discrete_uidfo(d, Y, U), 3)
    rows.append(("run_discrete_uidfo per sample", t_arr / K * 1e6, "us"))
    t_disc = _timeit(lambda: DiscreteUIDFO(d, 100.0), 20)
    rows.append(("discretisation (expm of augmented matrices)", t_disc * 1e3, "ms"))
    print(f"{'item':<46} {'time':>10}")
    for name, val, unit in rows:
        print(f"{name:<46} {val:>8.3f} {unit}")

    d_fm = design_uidfo(A, G, np.eye(9), Bk, bandwidth_rad_s=1000.0, tuning="fmincon")
    print()
    print("observer 1, desired eigenvalues of (7): -1000 (x3)")
    print(f"{'tuning':<16} {'|eig (7)|':>28} {'H(0) diagonal':>28} {'J':>10}")
    print(f"{'paper (fmincon)':<16} {'1037 1037 1045':>28} {'0.9670 0.9944 0.9885':>28} "
          f"{'>= 1.7e-3':>10}")
    for name, des in (("fmincon-style", d_fm), ("closed-form", d)):
        eig = " ".join(f"{abs(v):.4f}" for v in des.tuning.eigenvalues)
        h0 = " ".join(f"{v:.4f}" for v in np.diag(des.H0))
        print(f"{name:<16} {eig:>28} {h0:>28} {des.J:>10.3g}")


if __name__ == "__main__":
    main()
