"""Reproduction of the VTOL numbers of Tan's thesis chapter 6 and why gamma is not reproducible.

Run as ``python benchmarks/smo_robust_reproduction.py [--no-scs]``.  Prints markdown
tables (used in docs/smo-robust.md):

1. thesis value, ours (cvxpy + Clarabel, defaults) and the difference for §6.6.1 (robust
   actuator reconstruction), §6.6.2 (secondary observer, filters 2 I and 15 I, both
   assignments) and §6.6.3 (single observer, A_f3 = 20 I);
2. the sensitivity of gamma, W_sc, cond(P), the largest gain and the fastest sliding pole to
   the solver tolerance (Clarabel's tol_gap_abs = tol_gap_rel = tol_feas) and to a second
   solver (SCS, eps_abs = eps_rel); a design whose solution fails the numerical re-check is
   re-solved with a larger strictness margin (the "margin" column) or reported as failed;
3. the §6.6.2 secondary-observer chain simulated end to end (:func:`secondary_chain`;
   ``--chain-only`` runs only this).
"""

import argparse
import re
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uav_fdi.threads import limit_blas_threads  # noqa: E402

limit_blas_threads()

import numpy as np  # noqa: E402
from uav_fdi.errors import DesignError  # noqa: E402
from uav_fdi.observers.sliding_mode.robust_reconstruction import design_smo_robust  # noqa: E402
from uav_fdi.observers.sliding_mode.examples import (VT_A, VT_B, VT_C, VT_F, VT_GAMMA, VT_GAMMA_A,  # noqa: E402
                                            VT_GAMMA_B, VT_GN_A, VT_GN_B, VT_M, VT_P0_A, VT_P0_B,
                                            VT_Q, VT_WSC, VT_WSC_A, VT_WSC_B)
from uav_fdi.observers.sliding_mode.sensor import augment_secondary, design_sensor_smo_robust  # noqa: E402

__all__ = ["cases", "main"]


def cases():
    """``{name: design(**kw) -> SMODesign}`` for the three chapter 6 VTOL designs."""
    primary = design_smo_robust(VT_A, VT_M, VT_C, VT_Q, B=VT_B)

    def secondary(a1, a2):
        def f(**kw):
            aug = augment_secondary(primary, VT_F, a1, a2, Q=VT_Q)
            return design_smo_robust(aug.A, aug.M, aug.C, aug.Q, **kw)
        return f

    return {
        "§6.6.1": lambda **kw: design_smo_robust(VT_A, VT_M, VT_C, VT_Q, B=VT_B, **kw),
        "§6.6.2 (A_f1 = 2 I, A_f2 = 15 I)": secondary(2.0, 15.0),
        "§6.6.2 (A_f1 = 15 I, A_f2 = 2 I)": secondary(15.0, 2.0),
        "§6.6.3": lambda **kw: design_sensor_smo_robust(VT_A, VT_C, VT_F, VT_Q, B=VT_B, A_f3=20.0,
                                                        **kw)[1],
    }


PRINTED = {"§6.6.1": (VT_GAMMA, VT_WSC), "§6.6.2": (VT_GAMMA_A, VT_WSC_A),
           "§6.6.3": (VT_GAMMA_B, VT_WSC_B)}


def _fmt(v):
    return "[" + ", ".join(f"{x:.4f}" for x in np.ravel(v)) + "]"


def reproduction_table(cs):
    print("| design | quantity | thesis | ours | difference |")
    print("|---|---|---|---|---|")
    for name, f in cs.items():
        g_th, w_th = PRINTED[name.split(" ")[0]]
        d = f()
        w = d.W_sc[0]
        print(f"| {name} | γ | {g_th:.4e} | {d.objective:.4e} | ratio {d.objective / g_th:.3g} |")
        print(f"| {name} | M_0^-1 (last entry of W_sc) | {w_th[2]:.4f} | {w[2]:.4f} | "
              f"{abs(w[2] - w_th[2]):.1e} |")
        print(f"| {name} | W_1 (sorted) | {_fmt(np.sort(w_th[:2]))} | {_fmt(np.sort(w[:2]))} | "
              f"{np.abs(np.sort(w[:2]) - np.sort(w_th[:2])).max():.1e} |")
        print(f"| {name} | cond(P), max abs G_n, fastest sliding pole | — | {np.linalg.cond(d.P):.2e}, "
              f"{np.abs(d.G_n).max():.3g}, {d.sliding_poles.real.min():.4g} | — |")
    for name, Gn, P0 in (("§6.6.2", VT_GN_A, VT_P0_A), ("§6.6.3", VT_GN_B, VT_P0_B)):
        err = np.abs(np.linalg.inv(Gn[4:]) - P0).max()
        print(f"| {name} printed | inv(rows 5-7 of G_n) = P_0 | — | — | {err:.2e} "
              f"({err / np.abs(P0).max():.1e} of the largest entry) |")


def sensitivity_table(cs, scs=True):
    runs = [("Clarabel", None, {"tol_gap_abs": t, "tol_gap_rel": t, "tol_feas": t}, f"tol {t:g}")
            for t in (1e-3, 1e-4, 1e-5, 1e-6, 1e-8, 1e-10)]
    if scs:
        runs += [("SCS", "SCS", {"eps_abs": e, "eps_rel": e, "max_iters": 100000}, f"eps {e:g}")
                 for e in (1e-4, 1e-6, 1e-8)]
    print("| design | solver | setting | γ | W_sc | cond(P) | max abs G_n | fastest sliding pole | margin | time (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, f in cs.items():
        for solver_name, solver, opts, label in runs:
            t0 = time.perf_counter()
            try:
                d = f(solver=solver, solver_opts=opts)
            except DesignError as exc:
                msg = str(exc)
                status = re.search(r"status '([^']*)'", msg)
                why = f"status {status.group(1)}" if status else msg[:90]
                print(f"| {name} | {solver_name} | {label} | failed: {why} | | | | | | "
                      f"{time.perf_counter() - t0:.1f} |")
                continue
            print(f"| {name} | {solver_name} | {label} | {d.objective:.3e} | {_fmt(d.W_sc)} | "
                  f"{np.linalg.cond(d.P):.2e} | {np.abs(d.G_n).max():.3g} | "
                  f"{d.sliding_poles.real.min():.4g} | {d.margin:.2g} | {time.perf_counter() - t0:.1f} |")
        sys.stdout.flush()


def secondary_chain(tol_primary=1e-4, tol_secondary=1e-5, rho=2000.0, rho_a=2000.0, h=1e-3):
    """§6.6.2 end to end: a sensor-3 fault on the uncertain VTOL (6.65), the primary robust
    observer run on y, its P0^-1 nu filtered by 2 I then 15 I (exact), the secondary robust
    observer run on z_2.  Prints the max reconstruction error per 1 s window.

    With the default Clarabel tolerance the primary's gains (4e5) need an impractical rho to
    keep sliding under the sensor fault; the designs here use looser tolerances (smaller
    gains), with rho chosen by hand as in the thesis.
    """
    from uav_fdi.observers.sliding_mode.examples import vtol_sensor_fault_flight
    from uav_fdi.observers.sliding_mode.observer import run_smo
    from uav_fdi.observers.sliding_mode.sensor import filter_signals

    def tol(t):
        return {"tol_gap_abs": t, "tol_gap_rel": t, "tol_feas": t}

    d = design_smo_robust(VT_A, VT_M, VT_C, VT_Q, B=VT_B, solver_opts=tol(tol_primary))
    aug = augment_secondary(d, VT_F, 2.0, 15.0, Q=VT_Q)
    da = design_smo_robust(aug.A, aug.M, aug.C, aug.Q, solver_opts=tol(tol_secondary))
    t, f, U, Y = vtol_sensor_fault_flight(8.0, 2.0, 5.0, h)
    t0 = time.perf_counter()
    r1 = run_smo(d, Y, U, rate_hz=1 / h, rho=rho, delta=1e-5, x0=np.zeros(4))
    s = np.linalg.solve(d.P0, r1.nu.T).T
    z2 = filter_signals(filter_signals(s, 2.0, h, z0=np.zeros(3)), 15.0, h, z0=np.zeros(3))
    r2 = run_smo(da, z2, None, rate_hz=1 / h, rho=rho_a, delta=5e-6, x0=np.zeros(7))
    wall = time.perf_counter() - t0
    err = np.abs(r2.f_hat[:, 0] - f)
    print(f"primary: gamma {d.objective:.3g}, max |G_n| {np.abs(d.G_n).max():.3g}, rho {rho:g}; "
          f"secondary: gamma {da.objective:.3g}, max |G_n| {np.abs(da.G_n).max():.3g}, rho {rho_a:g}; "
          f"{t.size} samples at {1 / h:g} Hz, {wall:.1f} s for both observers")
    print(f"primary max |e_y| after 1 s {np.abs(r1.e_y[t >= 1]).max():.2e}; secondary "
          f"{np.abs(r2.e_y[t >= 1]).max():.2e}")
    print("| window (s) | " + " | ".join(f"{a}-{a + 1}" for a in range(8)) + " |")
    print("|---" * 9 + "|")
    print("| max abs(f_hat - f) | " + " | ".join(
        f"{err[(t >= a) & (t < a + 1)].max():.2e}" for a in range(8)) + " |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-scs", action="store_true", help="skip the (slow) SCS runs")
    ap.add_argument("--chain-only", action="store_true",
                    help="only the §6.6.2 end-to-end simulation (secondary_chain)")
    args = ap.parse_args(argv)
    if not args.chain_only:
        cs = cases()
        reproduction_table(cs)
        print()
        sensitivity_table(cs, scs=not args.no_scs)
        print()
    secondary_chain()


if __name__ == "__main__":
    main()
