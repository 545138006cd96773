"""``uav-fdi demo``: the UAV paper's fault scenario, without and with the correction.

Flies ``scenarios/paper-elevator-lock.toml`` (level flight, airspeed change
at 20 s, right elevator locked at 0 deg at 40 s, 60 s; JSBSim by default)
twice: with the correction switched off (the paper's Fig. 5: observer 2,
fed the wrong right-elevator command, mis-estimates the left surfaces) and
on (Fig. 6).  Writes both flight logs and two six-panel figures (true and
estimated positions) into ``logs/demo/`` and prints the summary.

Example
-------
>>> sc = paper_scenario()
>>> sc.extensions["fault"][0].actuator
'elevator_right'
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.runtime.loop import fly
from uav_fdi.runtime.scenario import load_scenario

__all__ = ["paper_scenario", "run_demo", "plot_positions"]

SCENARIO = "paper-elevator-lock.toml"


def _scenario_path() -> Path:
    """The repository's scenarios/ file, or the copy installed with the package."""
    repo = Path(__file__).resolve().parents[2] / "scenarios" / SCENARIO
    return repo if repo.is_file() else Path(__file__).resolve().parents[1] / "scenarios_data" / SCENARIO


def paper_scenario():
    """The paper's scenario (``scenarios/paper-elevator-lock.toml``)."""
    return load_scenario(_scenario_path())


def plot_positions(res, path: Path, title: str) -> Path:
    """Six panels: true and estimated position of each actuator (like the paper's Figs. 5-6)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    scale = [100.0] + [180.0 / math.pi] * 5
    unit = ["%"] + ["deg"] * 5
    order = [0, 3, 1, 4, 2, 5]  # paper layout: left column observer 1, right column observer 2
    for ax, i in zip(axes.T.ravel(), order):
        ax.plot(res.t, res.u_pos[:, i] * scale[i], "k", lw=1.2, label="true")
        ax.plot(res.t, res.u_hat[:, i] * scale[i], "r--", lw=1.0, label="estimated")
        ax.plot(res.t, res.u_bar[:, i] * scale[i], color="0.6", lw=0.8, label="commanded")
        ax.set_ylabel(f"{ACTUATOR_NAMES[i]} ({unit[i]})")
        ax.grid(alpha=0.3)
    for f in res.scenario.extensions.get("fault", ()):
        for ax in axes.ravel():
            ax.axvline(f.t_s, color="b", lw=0.6, ls=":")
    axes[0, 0].legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_demo(backend: str | None = None, out_dir=None, stream=None) -> dict:
    """Fly the scenario without and with correction; write logs and figures; return the summaries."""
    stream = stream or sys.stdout
    out = Path(out_dir) if out_dir else Path("logs") / "demo"
    out.mkdir(parents=True, exist_ok=True)
    base = paper_scenario()
    results = {}
    for corr in (False, True):
        diag = dict(base.extensions.get("diagnosis", {}), correction=corr)
        sc = dataclasses.replace(base, name=f"{base.name}-{'corrected' if corr else 'uncorrected'}",
                                 extensions=dict(base.extensions, diagnosis=diag))
        res = fly(sc, backend=backend, log_dir=out)
        fig = plot_positions(res, out / f"{'fig6_with' if corr else 'fig5_without'}_correction.png",
                             f"{sc.name} ({res.backend}): true vs estimated actuator positions")
        res.summary["figure"] = str(fig)
        results["with_correction" if corr else "without_correction"] = res
    _print_summary(results, stream)
    return {k: v.summary for k, v in results.items()}


def _rms_after(res, t0, idx):
    m = res.t >= t0
    scale = np.array([100.0] + [180.0 / math.pi] * 5)
    return {ACTUATOR_NAMES[i]: float(np.sqrt(np.mean(((res.u_hat[m, i] - res.u_pos[m, i]) * scale[i]) ** 2)))
            for i in idx}


def _print_summary(results, w):
    a = results["without_correction"]
    s = a.summary
    f = a.scenario.extensions["fault"][0]
    p = w.write
    p(f"{a.scenario.name.rsplit('-', 1)[0]} on {a.backend}: {f.actuator} {f.type} "
      f"{math.degrees(f.value):g} deg at t = {f.t_s:g} s, {s['duration_s']:g} s flight, "
      f"turbulence {s['turbulence']}, sensor noise {'on' if s['sensor_noise'] else 'off'}\n")

    def sec(v):
        return "never" if v is None else f"{v:.2f} s"

    p(f"  departure (>= 2 deg from the healthy position): t = {sec(s['departure_time_s'])}\n")
    p(f"  detected: t = {sec(s['detection_time_s'])} (delay {sec(s['detection_delay_s'])}, first flag "
      f"{s['first_flag']})\n")
    sig = " ".join(f"{name}={v}" for name, v in (s["signature"] or {}).items())
    p(f"  isolated: {s['isolated']} at t = {sec(s['isolation_time_s'])}, signature {sig or '-'}\n")
    p(f"  false alarms before onset: {s['false_alarms']}\n")
    t_iso = s["isolation_time_s"] or f.t_s
    other = [2, 4, 5] if f.actuator in ("throttle", "aileron_right", "elevator_right") else [0, 1, 3]
    for key, res in results.items():
        rms = _rms_after(res, t_iso + 1.0, other)
        p(f"  {key.replace('_', ' ')}: RMS estimation error of the other observer from isolation + 1 s: "
          + ", ".join(f"{k} {v:.2f} deg" for k, v in rms.items()) + "\n")
        p(f"    log {res.summary.get('log')}, figure {res.summary.get('figure')}\n")
