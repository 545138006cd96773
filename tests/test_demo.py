"""`uav-fdi demo`: the paper's scenario isolates the right elevator and the correction works."""

import math

import numpy as np

from uav_fdi.studies.demo import run_demo


def test_demo_isolates_and_corrects(tmp_path):
    out = run_demo(out_dir=tmp_path, stream=open(tmp_path / "summary.txt", "w"))
    a, b = out["without_correction"], out["with_correction"]
    for s in (a, b):
        assert s["isolated"] == "elevator_right"
        assert s["false_alarms"] == 0
        assert s["detection_delay_s"] < 1.0
    assert (tmp_path / "fig5_without_correction.png").stat().st_size > 10_000
    assert (tmp_path / "fig6_with_correction.png").stat().st_size > 10_000
    assert b["corrected_at_s"] is not None and a["corrected_at_s"] is None
    # observer 2's left-elevator estimate: visibly wrong without, close with correction
    assert a["estimation_rmse_deg"]["elevator_left"] > 5.0
    assert b["estimation_rmse_deg"]["elevator_left"] < 0.5 * a["estimation_rmse_deg"]["elevator_left"]
    assert math.isfinite(b["estimation_rmse_deg"]["elevator_right"])
    assert np.isclose(b["faults"][0]["value_deg"], 0.0)
