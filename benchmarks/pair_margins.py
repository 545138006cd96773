"""Whitened margins of the single-fault hypotheses, per pair of surfaces and turbulence level.

Run as ``python benchmarks/pair_margins.py [--airspeed 25] [--flights 2]`` (about two minutes).

For each back-end, at one trim airspeed:

1. **Signatures.**  A unit step fault on surface ``j`` is run through the
   linearised plant, the flight's two UIDFOs and the hypothesis bank; after
   10 s (the free pole has settled) ``eps_k`` is what hypothesis ``k`` leaves
   unexplained when ``j`` is the truth (``eps_j`` itself is zero, the defining
   identity of the bank).  The throttle channel is left out: on the aircraft it
   is the accelerometer's parity residual, which sees surfaces only through
   their drag.
2. **Noise.**  ``Sigma_k`` is what the logic has learned at the end of
   fault-free flights (60 s, sensor noise, calm / light / moderate turbulence,
   seeds other than the calibration's): the calm-air floors plus the running
   covariance of the window means.
3. **Margins.**  ``m_jk = eps_k' Sigma_k^-1 eps_k`` per rad^2 of fault: twice the
   log-likelihood ratio of "k" against "j" grows as ``m_jk Delta^2``, so the
   smallest fault that the isolation (margin ``M`` of fdi.toml) can tell from
   its mirror is ``Delta_min = sqrt(M / m_jk)``; the smallest detectable one is
   ``sqrt(detect_chi2 / J_0)`` with ``J_0`` the healthy statistic per rad^2.

These are steady-state (DC) figures from the linear model: a transient fault
or a large one that leaves the linear range fares differently, and the
campaign tables are the measured truth.  They say where the physics leaves
room, and why a pair ends as an ambiguity set.
"""

import argparse
import copy
import math
import sys
from pathlib import Path

import numpy as np
import scipy.linalg

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from uav_fdi.diagnosis.hypothesis import HypothesisBank  # noqa: E402
from uav_fdi.runtime.batch import fly_batch  # noqa: E402
from uav_fdi.runtime.loop import fly  # noqa: E402
from uav_fdi.runtime.scenario import parse_scenario  # noqa: E402

__all__ = ["main", "unit_signatures", "learned_weights"]

SURFACES = tuple(range(1, 6))
PAIRS = ((1, 2), (3, 4), (1, 5), (2, 5), (1, 3), (2, 4))
LEVELS = ("none", "light", "moderate")


def _scenario(backend, airspeed_mps, turbulence, seed, duration_s=60.0):
    """A fault-free flight of the margins (hypothesis method, correction off)."""
    return parse_scenario({"name": f"margins-{turbulence}-{seed}", "backend": backend, "duration_s": duration_s,
                           "seed": seed, "trim": {"airspeed_mps": airspeed_mps, "altitude_m": 100.0},
                           "environment": {"turbulence": turbulence, "sensor_noise": True},
                           "diagnosis": {"method": "hypothesis", "correction": False}})


def unit_signatures(diag, settle_s=10.0):
    """``E[j]`` (7, 6): the hypothesis residuals, per rad of a step fault on actuator ``j``, after ``settle_s``."""
    lm, gen = diag.lm, copy.deepcopy(diag.gen)
    h = diag.dt
    n, m = lm.A.shape[0], lm.B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = lm.A * h, lm.B * h
    E = scipy.linalg.expm(M)
    Phi, Gam = E[:n, :n], E[:n, n:]
    out = np.zeros((6, 7, 6))
    for j in SURFACES:
        gen.reset()
        bank = HypothesisBank.from_generator(gen, diag.parity)
        x, du = np.zeros(n), np.zeros(m)
        du[j] = 1e-3  # small: the linear range; scaled to 1 rad below
        for _ in range(int(round(settle_s / h))):
            _, r = gen.step(lm.x0 + x, lm.u0)
            eps = bank.step(r)
            x = Phi @ x + Gam @ du
        out[j] = eps / 1e-3
    out[..., 0] = 0.0  # the throttle channel (see the module docstring)
    return out


def learned_weights(backend, airspeed_mps, turbulence, seeds, config=None):
    """The logic's inverse covariances ``W`` (7, 6, 6) at the end of fault-free flights, averaged; detect_chi2,
    the first flight's diagnosis and the number of alarms.  ``config`` replaces the aircraft's fdi.toml."""
    scs = [_scenario(backend, airspeed_mps, turbulence, s) for s in seeds]
    if backend == "builtin":
        results = fly_batch(scs, diagnosis_config=config)
    else:
        results = [fly(sc, backend, write_log=False, diagnosis_config=config) for sc in scs]
    W = np.mean([r.diagnosis.logic._W[0] for r in results], axis=0)
    alarms = sum(r.summary["false_alarms"] for r in results)
    return W, results[0].diagnosis.logic.detect_chi2, results[0].diagnosis, alarms


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--airspeed", type=float, default=25.0, help="trim airspeed, m/s (default 25)")
    p.add_argument("--flights", type=int, default=2, help="fault-free flights per level (default 2)")
    p.add_argument("--backends", default="builtin,jsbsim")
    p.add_argument("--levels", default=",".join(LEVELS), help="turbulence levels (default none,light,moderate)")
    p.add_argument("--surface-bandwidth", type=float, default=None,
                   help="override the surfaces' observer bandwidth, rad/s (a design study; the floors and "
                        "detect_chi2 stay those calibrated for fdi.toml's design)")
    p.add_argument("--free-pole", type=float, default=None, help="override the observers' free pole, rad/s (< 0)")
    a = p.parse_args(argv)
    config = None
    if a.surface_bandwidth is not None or a.free_pole is not None:
        import dataclasses

        from uav_fdi.aircraft.params import load_aircraft
        from uav_fdi.diagnosis.config import load_fdi_defaults

        base = load_fdi_defaults(load_aircraft("aerosonde").folder)
        bw = base.bandwidths_rad_s if a.surface_bandwidth is None else \
            (base.bandwidths_rad_s[0],) + (a.surface_bandwidth,) * 5
        config = dataclasses.replace(base, bandwidths_rad_s=tuple(bw),
                                     free_pole_rad_s=base.free_pole_rad_s if a.free_pole is None else a.free_pole)
        print(f"design: surface bandwidth {bw[1]:g} rad/s, free pole {config.free_pole_rad_s:g} rad/s")
    levels = tuple(a.levels.split(","))
    short = {1: "ail_r", 2: "ail_l", 3: "elev_r", 4: "elev_l", 5: "rudder"}
    for backend in a.backends.split(","):
        rows = []
        for level in levels:
            W, detect, diag, alarms = learned_weights(backend, a.airspeed, level, range(401, 401 + a.flights), config)
            margin = diag.config.hypothesis.margin
            E = unit_signatures(diag)
            line = {"level": level, "alarms": alarms}
            for j, k in PAIRS:
                for tj, tk in ((j, k), (k, j)):
                    e = E[tj, 1 + tk]
                    m = float(e @ W[1 + tk] @ e)
                    line[(tj, tk)] = math.degrees(math.sqrt(margin / m)) if m > 0 else math.inf
            for j in SURFACES:
                e = E[j, 0]
                J0 = float(e @ W[0] @ e)
                line[("det", j)] = math.degrees(math.sqrt(detect / J0)) if J0 > 0 else math.inf
            rows.append(line)
        print(f"\n{backend}, {a.airspeed:g} m/s: the smallest step fault (deg) that the isolation margin "
              f"({margin:g}) separates from the other hypothesis of the pair, and the smallest detectable one "
              f"(detect_chi2 {detect:.3g}); steady state, linear model, Sigma learned in {a.flights} fault-free "
              "60 s flights per level")
        print("| pair (true -> other) | " + " | ".join(levels) + " |")
        print("|" + "---|" * (len(levels) + 1))
        for j, k in PAIRS:
            for tj, tk in ((j, k), (k, j)):
                print(f"| {short[tj]} -> {short[tk]} | " + " | ".join(f"{r[(tj, tk)]:.2g}" for r in rows) + " |")
        for j in SURFACES:
            print(f"| detect {short[j]} | " + " | ".join(f"{r[('det', j)]:.2g}" for r in rows) + " |")
        print("| fault-free alarms in these flights | " + " | ".join(str(r["alarms"]) for r in rows) + " |")


if __name__ == "__main__":
    main()
