"""One figure per evaluated ALFA flight: states, intended commands, estimates, residuals, onset, alarms.

Example
-------
>>> from uav_fdi.alfa.figures import flight_figure  # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uav_fdi.alfa.evaluate import n_channel_stats, stat_names
from uav_fdi.alfa.reader import ACTUATORS

__all__ = ["flight_figure", "draw_flight"]


def flight_figure(result, path) -> Path:
    """Write the figure of one :class:`~uav_fdi.alfa.evaluate.FlightResult` (with series) to ``path`` (PNG).

    Parameters
    ----------
    result : FlightResult
        A flight evaluated with its series (``keep_series``).
    path : str or Path
        The PNG to write.
    """
    import matplotlib.pyplot as plt

    fig = draw_flight(result)
    path = Path(path)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def draw_flight(result):
    """The figure of one flight (five panels: attitude and airspeed, body rates, the predicted commands, the
    UIDFO estimates, each statistic over its threshold; red the onset, magenta the alarms).

    Parameters
    ----------
    result : FlightResult
        A flight evaluated with its series.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = result.series
    t = s["t_s"]
    fig, ax = plt.subplots(5, 1, figsize=(11, 13), sharex=True)
    deg = 180 / np.pi
    ax[0].plot(t, s["x"][:, 1] * deg, label="roll")
    ax[0].plot(t, s["ref"][:, 0] * deg, "--", label="roll cmd")
    ax[0].plot(t, s["x"][:, 2] * deg, label="pitch")
    ax[0].plot(t, s["ref"][:, 1] * deg, "--", label="pitch cmd")
    ax[0].set_ylabel("deg")
    ax0b = ax[0].twinx()
    ax0b.plot(t, s["x"][:, 0], "k", lw=0.8, label="airspeed")
    ax0b.set_ylabel("airspeed m/s")
    ax[0].legend(loc="upper left", ncol=4, fontsize=8)
    ax[1].plot(t, s["x"][:, 3:6] * deg)
    ax[1].legend(["p", "q", "r"], fontsize=8, ncol=3)
    ax[1].set_ylabel("body rates deg/s")
    for j, name in enumerate(ACTUATORS):
        if name != "aileron_right":
            ax[2].plot(t, s["u_hat"][:, j], label=name.replace("aileron_left", "aileron (both)"))
    ax[2].set_ylabel("intended command\n(predicted, normalised)")
    ax[2].legend(fontsize=8, ncol=4)
    if s.get("uidfo") is not None:
        for j, name in enumerate(["aileron sum", "elevator", "rudder"]):
            ax[3].plot(t, s["uidfo"][:, j], lw=0.8, label=f"UIDFO {name}")
        ax[3].set_ylabel("UIDFO estimates\n(not used to decide)")
        ax[3].legend(fontsize=8, ncol=3)
        ax[3].set_ylim(-1.5, 1.5)
    ratio = s["W"] / s["thresholds"]
    for j, name in enumerate(stat_names()):
        ax[4].plot(t, ratio[:, j], lw=0.9, label=name, ls="-" if j < n_channel_stats() else "--")
    ax[4].axhline(1.0, color="k", lw=0.8)
    ax[4].set_ylim(0.0, 4.0)  # alarm above 1; larger values clipped
    ax[4].set_ylabel("statistic / threshold\n(solid: channels,\ndashed: GLRs)")
    ax[4].legend(fontsize=7, ncol=5)
    ax[4].set_xlabel("time from record start, s")
    for a in ax:
        if result.onset_s is not None:
            a.axvline(result.onset_s, color="r", lw=1.2)
        for ta in result.alarm_times_s:
            a.axvline(ta, color="m", lw=0.8, ls=":")
    title = f"{result.flight}\ntruth: {result.failure or 'no failure'}"
    if result.detected:
        title += f"; detected after {result.detection_delay_s:.2f} s, isolated: {result.isolated}"
    elif result.failure:
        title += "; not detected"
    title += f"; false alarms: {result.false_alarms} (red: onset, magenta: alarms)"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
