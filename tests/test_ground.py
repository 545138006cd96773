"""A flight into the ground ends there: ``aborted: "ground"`` with its time, the figures up to it."""

from __future__ import annotations

import json

import numpy as np

from uav_fdi.campaign.summary import campaign_summary
from uav_fdi.runtime.closed_loop import departed, departure_message
from uav_fdi.runtime.loop import fly
from uav_fdi.runtime.scenario import parse_scenario

CRASH = {"name": "crash", "duration_s": 12.0, "seed": 1, "trim": {"airspeed_mps": 25.0, "altitude_m": 30.0},
         "environment": {"sensor_noise": True},
         "fault": [{"actuator": a, "type": "hardover", "t_s": 1.0, "side": "max"}
                   for a in ("elevator_right", "elevator_left")]}


def test_the_ground_ends_a_flight():
    res = fly(parse_scenario(CRASH), write_log=False)
    s = res.summary
    assert s["aborted"] == "ground"
    assert 2.0 < s["aborted_at_s"] < 4.0 and s["duration_s"] == s["aborted_at_s"]
    assert np.all(res.x_true[:, 8] <= 0.0)  # nothing recorded below the ground
    assert s["detected"] is not None and json.dumps(s)  # the FDI figures up to the crash, serialisable
    recs = {"k": {"key": "k", "index": 0, "arm_after_s": 0.0, "summary": s}}
    assert campaign_summary(recs)["groups"][0]["aborted_ground"] == 1


def test_departure_and_ground_are_told_apart():
    x = np.zeros(9)
    x[2] = 25.0
    assert not departed(x)
    x[8] = 0.5  # half a metre under the ground
    assert departed(x) and departure_message(3.0, x) == "ground"
    assert departed(np.vstack([x, x * 0 + [0, 0, 25, 0, 0, 0, 0, 0, -10]])).tolist() == [True, False]
    x[8], x[0] = -10.0, 2.0  # rolled past 90 deg
    assert departure_message(3.0, x).startswith("departure at t = 3.00 s")
