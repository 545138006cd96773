"""The residual covariance ellipses of docs/diagnosis.md: fault-free against faulted window means.

Run as ``python benchmarks/residual_ellipses.py [--backend jsbsim] [--out docs/figures/residual-ellipses.png]``
(about a minute on JSBSim).

Flies one fault-free flight and one flight per fault below (25 m/s, light
turbulence, sensor noise, the fault at 10 s, correction off, the hypothesis
method), replays the flight's own hypothesis logic on its residuals and
plots, for three pairs of residual channels, the window means ``ebar_0``
(the healthy hypothesis' statistic) before and after the onset, with the 99 %
ellipse of the 2x2 block of the logic's covariance ``Sigma_0`` at the onset
(``F_0 + S_0``: the calm-air floors plus the turbulence learned on line).
A fault moves the cloud out of the ellipse along its signature; the
mirrored pairs move along the direction the gusts fill.
"""

import argparse
import copy
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from uav_fdi.aircraft.params import ACTUATOR_NAMES  # noqa: E402
from uav_fdi.runtime.loop import fly  # noqa: E402
from uav_fdi.runtime.scenario import parse_scenario  # noqa: E402

__all__ = ["main", "window_means"]

ONSET_S = 10.0
FAULTS = (("aileron_left", 4.0), ("elevator_right", 4.0), ("elevator_left", 4.0), ("rudder", 4.0))
PAIRS = (("aileron_right", "aileron_left"), ("elevator_right", "elevator_left"), ("aileron_left", "elevator_right"))
CHI2_2DOF_99 = 9.2103


def _scenario(backend, fault=None, seed=3):
    d = {"name": "ellipses", "backend": backend, "duration_s": 15.0, "seed": seed,
         "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
         "environment": {"turbulence": "light", "sensor_noise": True},
         "diagnosis": {"method": "hypothesis", "correction": False}}
    if fault is not None:
        d["fault"] = [{"actuator": fault[0], "type": "stuck_at", "t_s": ONSET_S, "value_deg": fault[1]}]
    return parse_scenario(d)


def window_means(res):
    """(t, ebar_0 (K, 6), Sigma_0 at the onset (6, 6)) of a flight, from a fresh copy of its logic."""
    diag = res.diagnosis
    logic = copy.deepcopy(diag.logic)
    logic.reset()
    r, y, ue = res.residual, res.x_meas, res.u_expected
    shift = diag.parity.hypothesis_shift(y, ue, ue + r) if diag.parity is not None else np.zeros_like(r)
    ebar = np.zeros_like(r)
    sigma0 = None
    for k, t in enumerate(res.t):
        logic.step(t, r[k], shift[k])
        ebar[k] = logic._ebar[0, 0]
        if sigma0 is None and t >= ONSET_S - logic.dt / 2:
            sigma0 = np.linalg.inv(logic._W[0, 0])
    return res.t, ebar, sigma0


def _ellipse(S, n=200):
    w, V = np.linalg.eigh(S)
    a = np.linspace(0, 2 * np.pi, n)
    return (V @ (np.sqrt(np.maximum(w, 0) * CHI2_2DOF_99)[:, None] * np.vstack([np.cos(a), np.sin(a)]))).T


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--backend", choices=("builtin", "jsbsim"), default="jsbsim")
    p.add_argument("--out", default="docs/figures/residual-ellipses.png")
    a = p.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [("fault-free", window_means(fly(_scenario(a.backend), a.backend, write_log=False)))]
    for f in FAULTS:
        runs.append((f"{f[0]} stuck +{f[1]:g} deg", window_means(fly(_scenario(a.backend, f), a.backend,
                                                                      write_log=False))))
    deg = np.degrees
    fig, axes = plt.subplots(1, len(PAIRS), figsize=(4.2 * len(PAIRS), 4.2))
    colours = ("0.5", "tab:red", "tab:blue", "tab:orange", "tab:green")
    for ax, (ni, nj) in zip(axes, PAIRS):
        i, j = ACTUATOR_NAMES.index(ni), ACTUATOR_NAMES.index(nj)
        S0 = runs[0][1][2]
        for (label, (t, e, S)), c in zip(runs, colours):
            keep = t >= 8.0 if label == "fault-free" else t >= ONSET_S + 1.0
            ax.plot(deg(e[keep, i]), deg(e[keep, j]), ".", ms=1.5, color=c, label=label)
        E = deg(_ellipse(S0[np.ix_([i, j], [i, j])]))
        ax.plot(E[:, 0], E[:, 1], "k-", lw=1.2, label="99 % ellipse of Sigma_0")
        ax.set_xlabel(f"{ni} window mean (deg)")
        ax.set_ylabel(f"{nj} window mean (deg)")
        ax.axhline(0, color="0.85", lw=0.5)
        ax.axvline(0, color="0.85", lw=0.5)
        ax.set_aspect("equal", adjustable="datalim")
    axes[0].legend(fontsize=7, loc="best", markerscale=6)
    fig.suptitle(f"{a.backend}: residual window means (0.25 s), light turbulence, 25 m/s; faults at {ONSET_S:g} s "
                 "(points from onset + 1 s)", fontsize=9)
    fig.tight_layout()
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")
    for label, (t, e, S) in runs:
        keep = t >= ONSET_S + 1.0
        print(f"{label:<28} mean ebar_0 after onset+1 s (deg): {np.round(deg(e[keep].mean(0)), 2)}")
    print("sqrt diag Sigma_0 at onset (deg):", np.round(deg(np.sqrt(np.diag(runs[0][1][2]))), 2))


if __name__ == "__main__":
    main()
