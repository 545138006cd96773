"""Figures like the robot paper's Figs. 3-9 (matplotlib, Agg back-end).

Example
-------
>>> import tempfile, pathlib
>>> from uav_fdi.reproduce.puma560_nsosm import Settings, simulate
>>> r = simulate([None, "phi1"], Settings(t_end_s=0.02, t_fault_s=0.01, dt_s=1e-3, record_every=1))
>>> len(write_figures(r, pathlib.Path(tempfile.mkdtemp())))
4
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["write_figures"]

_STYLE = {"nn": ("NN", "tab:green", "-"), "sosm": ("SOSM", "tab:blue", "-"), "nsosm": ("NSOSM", "tab:red", "--")}


def write_figures(r, out_dir: Path) -> list[Path]:
    """Write the joint trajectories (Figs. 3/4/7), fault and estimates (5/8), errors (6/9) and detection residuals.

    ``r`` holds the fault-free case first and the faulty case second (as ``uav-fdi reproduce``
    runs it).

    Parameters
    ----------
    r : SimResult
        The simulation (:func:`~uav_fdi.reproduce.puma560_nsosm.simulate`).
    out_dir : Path
        The folder to write into.
    """
    out_dir = Path(out_dir)
    fault = r.faults[-1]
    t = r.time_s
    paths = []

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(t, r.q_d[:, -1, j], "k:", label="desired")
        ax.plot(t, r.q[:, 0, j], color="tab:gray", label="no fault")
        ax.plot(t, r.q[:, -1, j], color="tab:orange", label=f"fault {fault}")
        ax.set_ylabel(f"q{j + 1} (rad)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(f"Joint angles without and with fault {fault} (paper Figs. 3, {4 if fault == 'phi1' else 7})")
    paths.append(_save(fig, out_dir / f"{fault}-joints.png"))

    for kind, title in (("estimates", "Fault and observer outputs"), ("errors", "Estimation errors")):
        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for j, ax in enumerate(axes):
            if kind == "estimates":
                ax.plot(t, r.fault[:, -1, j], "k", lw=2, label=f"gamma {fault}")
            for name, (label, color, ls) in _STYLE.items():
                y = r.estimate[name][:, -1, j]
                ax.plot(t, y - r.fault[:, -1, j] if kind == "errors" else y, color=color, ls=ls, lw=1, label=label)
            ax.set_ylabel(f"joint {j + 1} (rad/s^2)")
        axes[0].legend(loc="upper left", fontsize=8, ncol=4)
        axes[-1].set_xlabel("t (s)")
        n = {"phi1": (5, 6), "phi2": (8, 9)}.get(fault, ("", ""))[0 if kind == "estimates" else 1]
        fig.suptitle(f"{title}, fault {fault} (paper Fig. {n})")
        paths.append(_save(fig, out_dir / f"{fault}-{kind}.png"))

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(t, abs(r.residual[:, 0, j]), color="tab:gray", label="|residual|, no fault")
        ax.plot(t, abs(r.residual[:, -1, j]), color="tab:orange", label=f"|residual|, {fault}")
        ax.plot(t, r.threshold[:, j], "k--", label="threshold x_bar")
        ax.set_ylabel(f"joint {j + 1} (rad/s)")
    axes[0].legend(loc="upper left", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Detection observer residuals and threshold (eq. 10)")
    paths.append(_save(fig, out_dir / f"{fault}-detection.png"))
    return paths


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
