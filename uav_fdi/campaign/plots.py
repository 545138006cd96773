"""Campaign figures (matplotlib, Agg): confusion matrices and detection-delay distributions.

Example
-------
>>> import tempfile, pathlib
>>> from uav_fdi.campaign.summary import campaign_summary
>>> p = plot_confusion(campaign_summary({}), pathlib.Path(tempfile.mkdtemp()) / "c.png")
>>> p.stat().st_size > 0
True
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uav_fdi.campaign.summary import label_order, flight_outcome
from uav_fdi.runtime.faults import FAULT_TYPES

__all__ = ["plot_confusion", "plot_delays", "confusion_figure", "delays_figure"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=100)
    _pyplot().close(fig)
    return path


def plot_confusion(summary: dict, path) -> Path:
    """One panel per fault type and one for all: rows true actuator, columns outcome; colour = row fraction.

    Parameters
    ----------
    summary : dict
        A campaign summary (:func:`~uav_fdi.campaign.summary.campaign_summary`).
    path : str or Path
        The PNG file to write.

    Returns
    -------
    Path
        ``path``.
    """
    return _save(confusion_figure(summary), path)


def confusion_figure(summary: dict):
    """The figure of :func:`plot_confusion`, neither saved nor closed.

    Parameters
    ----------
    summary : dict
        A campaign summary (:func:`~uav_fdi.campaign.summary.campaign_summary`).

    Returns
    -------
    matplotlib.figure.Figure
        One confusion-matrix image per panel ("all fault types", then one per fault type), the unused
        grid cells switched off.
    """
    plt = _pyplot()
    c = summary["confusion"]
    panels = [("all fault types", c["all"]), *c["by_fault_type"].items()]
    ncol = min(3, len(panels))
    nrow = -(-len(panels) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 0.45 * max(len(c["rows"]), 2) * nrow + 1.8 * nrow),
                             squeeze=False)
    cols = [k.replace("_", "\n").replace(" ", "\n") for k in c["columns"]]
    for ax, (title, m) in zip(axes.flat, panels):
        if not c["rows"]:
            ax.text(0.5, 0.5, "no faulted flights", ha="center", va="center", transform=ax.transAxes)
            ax.axis("off")
            continue
        m = np.asarray(m, float).reshape(len(c["rows"]), len(c["columns"]))
        frac = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
        ax.imshow(frac, cmap="Blues", vmin=0, vmax=1, aspect="auto")
        for (i, j), v in np.ndenumerate(m):
            if v:
                ax.text(j, i, f"{int(v)}", ha="center", va="center", fontsize=8,
                        color="white" if frac[i, j] > 0.6 else "black")
        ax.set_xticks(range(len(cols)), cols, fontsize=7)
        ax.set_yticks(range(len(c["rows"])), c["rows"], fontsize=8)
        ax.set_title(title, fontsize=10)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    fig.suptitle(f"campaign {summary['campaign']}: isolated actuator (columns) per true actuator (rows)", fontsize=10)
    fig.tight_layout()
    return fig


def plot_delays(records, path) -> Path:
    """Detection delays of the detected faulted flights: one panel per fault type, a box per actuator.

    Parameters
    ----------
    records : dict or iterable of dict
        The campaign's result records (:func:`~uav_fdi.campaign.results.read_results`), by key or as a list.
    path : str or Path
        The PNG file to write.

    Returns
    -------
    Path
        ``path``.
    """
    return _save(delays_figure(records), path)


def delays_figure(records):
    """The figure of :func:`plot_delays`, neither saved nor closed.

    Parameters
    ----------
    records : dict or iterable of dict
        The campaign's result records (:func:`~uav_fdi.campaign.results.read_results`), by key or as a list.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per fault type (titled by it), a box and the points of each actuator's delays.
    """
    from uav_fdi.aircraft.params import ACTUATOR_NAMES

    plt = _pyplot()
    recs = records.values() if isinstance(records, dict) else records
    data: dict[str, dict[str, list]] = {}
    for r in sorted(recs, key=lambda r: (r.get("index", 0), r["key"])):
        s = r.get("summary")
        if not s or not s.get("faults") or flight_outcome(s) in (None, "not detected"):
            continue
        if s.get("detection_delay_s") is None:
            continue
        t = "+".join(f["type"] for f in s["faults"])
        a = "+".join(f["actuator"] for f in s["faults"])
        data.setdefault(t, {}).setdefault(a, []).append(s["detection_delay_s"])
    types = sorted(data, key=lambda t: label_order(t, FAULT_TYPES)) or ["(no detected faults)"]
    fig, axes = plt.subplots(1, len(types), figsize=(3.6 * len(types) + 1, 3.6), squeeze=False, sharey=True)
    for ax, t in zip(axes.flat, types):
        groups = data.get(t, {})
        names = sorted(groups, key=lambda a: ACTUATOR_NAMES.index(a) if a in ACTUATOR_NAMES else 99)
        if names:
            ax.boxplot([groups[a] for a in names], whis=(5, 95), showfliers=True)
            for k, a in enumerate(names, 1):
                ax.plot(np.full(len(groups[a]), k), groups[a], ".", color="0.3", ms=3)
            ax.set_xticks(range(1, len(names) + 1), [a.replace("_", "\n") for a in names], fontsize=7)
        ax.axhline(0.0, color="0.7", lw=0.8)
        ax.set_title(t, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes.flat[0].set_ylabel("detection delay (s)")
    fig.suptitle("detection delay after the 2 deg / 10 % departure (whiskers 5-95 %)", fontsize=10)
    fig.tight_layout()
    return fig
