"""``uav-fdi demo``: the UAV paper's fault scenario, without and with the correction.

Flies ``scenarios/paper-elevator-lock.toml`` (level flight, airspeed change
at 20 s, right elevator locked at 0 deg at 40 s, 60 s; JSBSim by default)
twice: with the correction switched off (the paper's Fig. 5: observer 2,
fed the wrong right-elevator command, mis-estimates the left surfaces) and
on (Fig. 6).  Writes both flight logs and two six-panel figures (true and
estimated positions) into ``logs/demo/`` and prints the summary.  With
``ftc=True`` (``uav-fdi demo --ftc``) a third flight adds the reconfiguration
(``[ftc] reconfigure = true``, :mod:`uav_fdi.runtime.ftc`): its positions
figure and ``ftc_tracking.png``, airspeed, height and bank against their
references with the correction alone and with the reconfiguration.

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

__all__ = ["paper_scenario", "run_demo", "plot_positions", "plot_tracking", "positions_figure", "tracking_figure"]

SCENARIO = "paper-elevator-lock.toml"


def _scenario_path() -> Path:
    """The repository's scenarios/ file, or the copy installed with the package."""
    repo = Path(__file__).resolve().parents[2] / "scenarios" / SCENARIO
    return repo if repo.is_file() else Path(__file__).resolve().parents[1] / "scenarios_data" / SCENARIO


def paper_scenario(aircraft=None):
    """The paper's scenario (``scenarios/paper-elevator-lock.toml``).

    Parameters
    ----------
    aircraft : str or Path, optional
        Fly it on this aircraft (a folder name under ``aircraft/`` or a path) instead of the scenario's.
    """
    return load_scenario(_scenario_path(), aircraft=None if aircraft is None else str(aircraft))


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_positions(res, path: Path, title: str) -> Path:
    """Six panels: true and estimated position of each actuator (like the paper's Figs. 5-6), saved as a PNG.

    Parameters
    ----------
    res : FlightResult
        The flight (:func:`uav_fdi.runtime.loop.fly`).
    path : Path
        The PNG file to write.
    title : str
        The figure's title.

    Returns
    -------
    Path
        ``path``.
    """
    fig = positions_figure(res, title)
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def positions_figure(res, title: str):
    """The figure of :func:`plot_positions`, neither saved nor closed.

    Parameters
    ----------
    res : FlightResult
        The flight (:func:`uav_fdi.runtime.loop.fly`).
    title : str
        The figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        Six axes (left column observer 1's actuators, right column observer 2's), each with the true,
        estimated and commanded position.
    """
    plt = _pyplot()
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
    for k, pr in enumerate(res.summary.get("probes") or ()):  # active isolation's excitation
        end = pr["end_s"] if pr["end_s"] is not None else float(res.t[-1])
        for ax in axes.ravel():
            ax.axvspan(pr["start_s"], end, color="orange", alpha=0.25, lw=0,
                       label=f"probe: {pr['verdict']}" if k == 0 else None)
    axes[0, 0].legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_tracking(runs: dict, path: Path, title: str) -> Path:
    """Airspeed, height and bank of each flight of ``runs`` against its references, saved as a PNG.

    Parameters
    ----------
    runs : dict
        ``{label: FlightResult}``, at most three flights.
    path : Path
        The PNG file to write.
    title : str
        The figure's title.

    Returns
    -------
    Path
        ``path``.
    """
    fig = tracking_figure(runs, title)
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def tracking_figure(runs: dict, title: str):
    """The figure of :func:`plot_tracking`, neither saved nor closed.

    Parameters
    ----------
    runs : dict
        ``{label: FlightResult}``, at most three flights.
    title : str
        The figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        Three axes (airspeed, height, bank), each with a flown and a reference line per flight.
    """
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    rows = [(lambda x: x[:, 2], 0, "airspeed (m/s)"), (lambda x: -x[:, 8], 1, "height (m)"),
            (lambda x: np.degrees(x[:, 0]), 2, "bank (deg)")]
    for (label, res), color in zip(runs.items(), ("tab:red", "tab:blue", "tab:green")):
        for ax, (get, k, name) in zip(axes, rows):
            ref = res.reference_filtered[:, k] * (180.0 / math.pi if k == 2 else 1.0)
            ax.plot(res.t, get(res.x_true), color=color, lw=1.1, label=label)
            ax.plot(res.t, ref, color=color, lw=0.8, ls="--")
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
        t_r = res.summary.get("reconfigured_at_s")
        if t_r is not None:
            for ax in axes:
                ax.axvline(t_r, color=color, lw=0.6, ls=":")
    for f in next(iter(runs.values())).scenario.extensions.get("fault", ()):
        for ax in axes:
            ax.axvline(f.t_s, color="k", lw=0.6, ls=":")
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t (s)  (dashed: references; dotted: the fault and the reconfiguration)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def run_demo(backend: str | None = None, out_dir=None, stream=None, ftc: bool = False, aircraft=None,
             uncalibrated: bool = False) -> dict:
    """Fly the scenario without and with correction (and with the reconfiguration: ``ftc``); write logs and
    figures; return the summaries.

    Parameters
    ----------
    backend : str, optional
        ``"builtin"`` or ``"jsbsim"``; default the scenario's (JSBSim).
    out_dir : str or Path, optional
        Where the logs and figures go; default ``logs/demo``.
    stream : file, optional
        Where the summary is printed; default standard output.
    ftc : bool
        Also fly the reconfiguration (a third flight and ``ftc_tracking.png``).
    aircraft : str or Path, optional
        The aircraft (a folder name under ``aircraft/`` or a path, ``demo --aircraft``); default the
        scenario's (aerosonde).
    uncalibrated : bool
        Run the diagnosis of an aircraft without calibration on placeholders (``demo --uncalibrated``).
    """
    from uav_fdi.runtime.ftc import FtcSettings

    stream = stream or sys.stdout
    out = Path(out_dir) if out_dir else Path("logs") / "demo"
    base = paper_scenario(aircraft)  # the aircraft is checked before the output folder is made
    if uncalibrated:
        from uav_fdi.runtime.scenario import with_diagnosis

        base = with_diagnosis(base, uncalibrated=True)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    runs = [("without_correction", False, False), ("with_correction", True, False)]
    if ftc:
        runs.append(("with_reconfiguration", True, True))
    figures = {"without_correction": "fig5_without_correction.png", "with_correction": "fig6_with_correction.png",
               "with_reconfiguration": "fig7_with_reconfiguration.png"}
    for key, corr, reconf in runs:
        diag = dict(base.extensions.get("diagnosis", {}), correction=corr)
        ext = dict(base.extensions, diagnosis=diag)
        if ftc:  # all three report ftc_mode and post_fault_tracking
            ext["ftc"] = FtcSettings(reconfigure=reconf)
        suffix = {"without_correction": "uncorrected", "with_correction": "corrected",
                  "with_reconfiguration": "reconfigured"}[key]
        sc = dataclasses.replace(base, name=f"{base.name}-{suffix}", extensions=ext)
        res = fly(sc, backend=backend, log_dir=out)
        fig = plot_positions(res, out / figures[key], f"{sc.name} ({res.backend}): true vs estimated actuator positions")
        res.summary["figure"] = str(fig)
        results[key] = res
    if ftc:
        fig = plot_tracking({"correction only": results["with_correction"],
                             "with reconfiguration": results["with_reconfiguration"]}, out / "ftc_tracking.png",
                            f"{base.name} ({results['with_correction'].backend}): tracking after the fault")
        results["with_reconfiguration"].summary["tracking_figure"] = str(fig)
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
    p(f"  detected: t = {sec(s['detection_time_s'])} (delay {sec(s['detection_delay_s'])})\n")
    from uav_fdi.diagnosis.metrics import diagnosis_lines

    for line in diagnosis_lines(s):  # the calibration warning, the probes and the retracted alarms
        if not line.startswith("diagnosis: detected") and not line.startswith("diagnosis: nothing"):
            p(f"  {line.strip()}\n")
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
        tr = res.summary.get("post_fault_tracking")
        if tr is not None:
            p(f"    ftc mode {res.summary['ftc_mode']} (reconfigured at {sec(res.summary['reconfigured_at_s'])}); "
              f"from {sec(tr['from_s'])}: airspeed RMS {_num(tr['airspeed_rms_mps'])} m/s, height error max "
              f"{_num(tr['altitude_max_abs_m'])} m, bank error max {_num(tr['bank_max_abs_deg'])} deg\n")
    if "with_reconfiguration" in results:
        p(f"  tracking figure {results['with_reconfiguration'].summary['tracking_figure']}\n")


def _num(v):
    return "-" if v is None else f"{v:.2f}"
