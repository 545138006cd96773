"""The isolation logic's one-flight step against its batch code (a batch of one), step by step.

Random residual bursts raise, hold and drop the logic states; with adaptive thresholds, frozen statistics,
an inhibition, a re-arm and the least-squares tie-break of the derived table, every state and every event of
the one-flight logic must equal the batch's exactly.
"""

from __future__ import annotations

import numpy as np
import pytest

from uav_fdi.diagnosis.logic import IsolationLogic

TABLE = np.array([[1, 0, 0, 2, 1, 0], [1, 1, 0, 0, 2, 0], [0, 1, 1, 0, 0, 2],
                  [0, 0, 1, 1, 0, 0], [2, 0, 0, 1, 1, 1], [0, 2, 0, 0, 1, 1]])
G = np.array([[1.0, 0.1, 0.0, 0.3, 0.6, 0.0], [0.5, 1.0, 0.0, 0.0, 0.2, 0.0], [0.0, 0.4, 1.0, 0.0, 0.0, 0.3],
              [0.0, 0.0, 0.7, 1.0, 0.0, 0.0], [0.2, 0.0, 0.0, 0.8, 1.0, 0.5], [0.0, 0.3, 0.0, 0.0, 0.6, 1.0]])
STATE = ("_sigma", "_ms", "_w", "_mu", "_above", "_below", "_cand", "_cand_count", "_isolated_index",
         "_detected", "_cands_mask", "_r_avg", "_avg_w")
EVENTS = ("detection_time_s", "first_flag", "isolated", "isolation_time_s", "flag_times", "past_events", "misfit")


@pytest.mark.parametrize("kw", [dict(kappa=4.0, arm_after_s=3.0, G=G), dict(kappa=0.0), dict(kappa=[0, 3, 0, 3, 0, 3])],
                         ids=["adaptive-derived", "fixed", "mixed"])
def test_one_flight_step_equals_a_batch_of_one(kw):
    logics = []
    for n in (None, 1):
        lg = IsolationLogic(TABLE, sigma=[0.1] * 6, dt=0.01, persist_s=0.03, isolate_hold_s=0.1, rms_window_s=2.0,
                            rms_delay_s=0.5, **kw)
        lg.reset(n)
        logics.append(lg)
    one, batch = logics
    assert one._single and not batch._single
    rng = np.random.default_rng(21)
    rises = 0
    for k in range(4000):
        t = k * 0.01
        r = rng.normal(0.0, 0.05, 6)
        if k % 700 > 600:  # a burst on one or two channels
            r[[k // 700 % 6, (k // 700 + 2) % 6]] += rng.normal(0.5, 0.2, 2)
        if k == 1500:
            for lg in logics:
                lg.freeze_statistics(t + 1.0)
                lg.inhibit(True)
        if k == 1800:
            for lg in logics:
                lg.inhibit(False)
        if k in (1000, 2500, 3300):
            for lg in logics:
                lg.rearm()
        mu_one, mu_batch = one.step(t, r), batch.step(t, r[None])
        np.testing.assert_array_equal(mu_one, mu_batch[0])
        for name in STATE:
            np.testing.assert_array_equal(getattr(one, name), getattr(batch, name), err_msg=f"{name} at {k}")
        rises += int(mu_one.sum())
    for name in EVENTS:
        assert getattr(one, name) == getattr(batch, name)[0], name
    assert rises > 100 and len(one.flag_times) > 5 and one.past_events  # the states rose and events were filed
    if "G" in kw:  # the derived table isolated, through the least-squares tie-break
        assert one.isolated is not None and one.misfit
