"""`uav-fdi demo`: the paper's scenario isolates the right elevator and the correction works."""

import math

import numpy as np

from uav_fdi.studies import demo
from uav_fdi.studies.demo import run_demo


def test_demo_isolates_and_corrects(tmp_path, monkeypatch):
    drawn = []  # the figures run_demo draws, kept to check their content

    def spy(res, title):
        fig = real(res, title)
        drawn.append((res, title, fig))
        return fig

    real = demo.positions_figure
    monkeypatch.setattr(demo, "positions_figure", spy)
    out = run_demo(out_dir=tmp_path, stream=open(tmp_path / "summary.txt", "w"))
    a, b = out["without_correction"], out["with_correction"]
    for s in (a, b):
        assert s["isolated"] == "elevator_right"
        assert s["false_alarms"] == 0
        assert s["detection_delay_s"] < 1.0
    _check_position_figures(tmp_path, drawn)
    # the default diagnosis asks the aircraft: the probe of the elevator halves and its verdict are printed
    assert a["probe"] is not None and a["probe"]["surfaces"] == ["elevator_right", "elevator_left"]
    text = (tmp_path / "summary.txt").read_text()
    assert f"verdict {a['probe']['verdict']} at t = {a['probe']['end_s']:.2f} s" in text
    assert b["corrected_at_s"] is not None and a["corrected_at_s"] is None
    # observer 2's left-elevator estimate: visibly wrong without, close with correction
    assert a["estimation_rmse_deg"]["elevator_left"] > 5.0
    assert b["estimation_rmse_deg"]["elevator_left"] < 0.5 * a["estimation_rmse_deg"]["elevator_left"]
    assert math.isfinite(b["estimation_rmse_deg"]["elevator_right"])
    assert np.isclose(b["faults"][0]["value_deg"], 0.0)


def _check_position_figures(folder, drawn):
    """Figs. 5 and 6: six panels, each the true, estimated and commanded position of one actuator."""
    assert [title.split(":")[0] for _, title, _ in drawn] == ["paper-elevator-lock-uncorrected (jsbsim)",
                                                              "paper-elevator-lock-corrected (jsbsim)"]
    for (res, title, fig), png in zip(drawn, ("fig5_without_correction.png", "fig6_with_correction.png")):
        assert fig.texts[0].get_text() == title
        assert len(fig.axes) == 6
        # row by row; the paper's layout: left column observer 1 (throttle, elevator_right, aileron_right)
        assert [ax.get_ylabel() for ax in fig.axes] == ["throttle (%)", "elevator_left (deg)", "elevator_right (deg)",
                                                        "aileron_left (deg)", "aileron_right (deg)", "rudder (deg)"]
        for ax in fig.axes:
            curves = [ln for ln in ax.lines if len(ln.get_xdata()) == len(res.t)]
            assert len(curves) == 3
        ax = fig.axes[2]  # the right elevator: the estimate is the recorded one, in degrees
        est = [ln for ln in ax.lines if ln.get_linestyle() == "--"][0]
        np.testing.assert_allclose(est.get_ydata(), np.degrees(res.u_hat[:, 3]))
        # and the active-isolation probes as shaded spans, labelled with their verdicts
        probes = res.summary["probes"]
        assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == \
            ["true", "estimated", "commanded"] + [f"probe: {p['verdict']}" for p in probes[:1]]
        spans = [p for p in fig.axes[0].patches]
        assert len(spans) == len(probes)
        assert all(ax.get_xlabel() == "t (s)" for ax in (fig.axes[4], fig.axes[5]))
        head = (folder / png).read_bytes()[:8]
        assert head == b"\x89PNG\r\n\x1a\n"
