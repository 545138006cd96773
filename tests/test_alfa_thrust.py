"""The ALFA wind convention, the thrust-loss channel and the label corrections, on the shipped excerpt.

The wind check uses the excerpt's July engine flight, the only one with a measured airspeed (pitot); the
thrust-loss channel runs the shipped model (aircraft/carbonz-t28/model.json) on the excerpt's engine-cut and
fault-free flights with their logged outputs dropped.
"""

import json
from dataclasses import replace

import numpy as np
import pytest

from uav_fdi.alfa.evaluate import (CUSUM_DRIFT_MPS2, SURFACE_OUTPUTS, THRUST_ARM_S, THRUST_HOLD_S, THRUST_STAT,
                                   WINDOWS_S, evaluate_flight, n_channel_stats, residuals, running_max, stat_names,
                                   thrust_cusum, thrust_deficit)
from uav_fdi.alfa.identify import fault_free_mask
from uav_fdi.alfa.model import detector_from_file
from uav_fdi.alfa.reader import (air_velocity, excerpt_dir, label_corrections, read_flight, wind_check)
from uav_fdi.alfa.signals import path_specific_force
from uav_fdi.errors import UserInputError

ENGINE = "carbonZ_2018-07-18-16-22-01_engine_failure_with_emr_traj"
CLEAN = "carbonZ_2018-09-11-14-16-55_no_failure"
MISLABELLED = "carbonZ_2018-09-11-15-05-11_2_no_failure"


@pytest.fixture(scope="module")
def engine():
    return read_flight(excerpt_dir() / ENGINE, outputs=False)


@pytest.fixture(scope="module")
def clean():
    return read_flight(excerpt_dir() / CLEAN, outputs=False)


@pytest.fixture(scope="module")
def det():
    return detector_from_file()


def test_air_velocity_is_ground_plus_wind():
    # the wind estimate points where the wind comes from: flying north at 15 m/s over the ground into a 3 m/s
    # wind from the north is 18 m/s through the air
    v = air_velocity(np.array([[15.0, 0.0, -1.0]]), np.array([[3.0, 0.0, 0.0]]))
    np.testing.assert_allclose(v, [[18.0, 0.0, -1.0]])
    np.testing.assert_allclose(air_velocity(np.ones((1, 3)), np.full((1, 3), np.nan)), np.ones((1, 3)))


def test_wind_sign_against_the_pitot(engine):
    """On the July flight the pitot agrees with |v_ground + wind| better than with no wind or with minus."""
    c = wind_check(engine)
    assert c["samples"] > 1000
    assert c["plus"] < c["none"] < c["minus"]
    assert c["plus"] < 0.8 * c["none"] and c["minus"] > 1.5 * c["none"]
    assert 0.6 <= c["k"] <= 1.2  # the fitted factor of the wind vector: about +1
    # the September/October records take the airspeed from ground + wind
    sep = read_flight(excerpt_dir() / CLEAN, outputs=False)
    assert not sep.airspeed_valid
    np.testing.assert_allclose(sep.airspeed_mps, np.linalg.norm(air_velocity(sep.vel_ned_mps, sep.wind_ned_mps), axis=1))
    with pytest.raises(UserInputError, match="no measured airspeed"):
        wind_check(sep)


def test_path_specific_force_is_thrust_minus_drag(engine):
    """Along the air path the specific force is about +0.3 m/s^2 in powered cruise and negative in the glide after
    the cut (it does not return to zero as the body-x specific force does)."""
    f = path_specific_force(engine)
    t = engine.t_s
    cruise = (t > engine.onset_s - 30) & (t < engine.onset_s - 1)
    glide = (t > engine.onset_s + 3) & (t < engine.onset_s + 12)
    assert np.nanmean(f[glide]) < np.nanmean(f[cruise]) - 0.8
    assert np.nanmean(f[glide]) < -0.5


def _thrust_ratio(res):
    W, thr = res.series["W"], res.series["thresholds"]
    return W[:, n_channel_stats() - 1] / thr[n_channel_stats() - 1]


def test_thrust_channel_detects_the_engine_cut(engine, det):
    res = evaluate_flight(engine, det)
    assert res.detected and res.channel == THRUST_STAT
    assert 0.0 <= res.detection_delay_s <= 5.0
    assert res.isolated == "throttle" and res.candidates == ["throttle"]
    k = int(np.searchsorted(res.series["t_s"], res.detection_time_s))
    over = res.series["W"][k] / res.series["thresholds"]
    surface = [stat_names().index(f"{o} ({w:g} s)") for w in WINDOWS_S for o in SURFACE_OUTPUTS]
    assert np.all(over[surface] <= 1.0)  # an energy deficit with quiet surface residuals
    ratio = _thrust_ratio(res)
    t = res.series["t_s"]
    assert np.all(ratio[t < THRUST_ARM_S] == 0.0)  # armed after the idle descent
    assert np.max(ratio[t < engine.onset_s - 0.5]) < 1.0  # silent before the cut
    # the cut came in a climb: the aircraft slowed below the envelope (armed: that excursion began in armed
    # flight), then the channel is held at 0 for the envelope's hold after the airspeed came back, and alarms again
    R = residuals(engine, det.cmd, det.resp)
    V = R["S"]["x"][:, 0]
    edge = det.envelope["airspeed_min_mps"] - det.envelope["airspeed_margin_mps"]
    after = t > engine.onset_s
    k_back = np.flatnonzero(after & (V >= edge) & np.concatenate([[False], V[:-1] < edge]))[0]
    held = (t >= t[k_back]) & (t < t[k_back] + det.envelope["hold_s"])
    assert np.any(after & (V < edge) & (t < t[k_back])) and np.all(ratio[held] == 0.0)
    assert np.max(ratio[t > t[k_back] + det.envelope["hold_s"]]) > 1.0


def test_thrust_prediction_holds_the_intended_throttle(engine, det):
    """After the cut the autopilot model predicts less throttle as the aircraft pitches down; the thrust channel
    predicts with the largest intended throttle of the last THRUST_HOLD_S, so its deficit is the larger one."""
    R = residuals(engine, det.cmd, det.resp)
    t = engine.t_s
    w = (t >= engine.onset_s) & (t < engine.onset_s + 3.0)
    held = thrust_deficit(R)
    plain = thrust_deficit({k: v for k, v in R.items() if k not in ("r_thrust", "base_thrust")})
    n = int(round(THRUST_HOLD_S * engine.rate_hz))
    assert np.nanmax(R["u_hat"][w, 0]) - np.nanmin(R["u_hat"][w, 0]) > 0.1  # the predicted throttle drops
    np.testing.assert_allclose(running_max(R["u_hat"][:, 0], n)[w].min(), np.nanmin(
        [R["u_hat"][k - n + 1:k + 1, 0].max() for k in np.flatnonzero(w)]))
    assert np.nanmean(held[w]) > np.nanmean(plain[w]) + 0.2


def test_thrust_channel_silent_on_the_fault_free_flight(clean, det):
    res = evaluate_flight(clean, det)
    assert not res.detected and res.false_alarms == 0
    assert np.max(_thrust_ratio(res)) < 0.5


def test_cusum_accumulates_the_deficit_beyond_the_drift():
    t = np.arange(0.0, 60.0, 0.1)
    r = np.zeros((len(t), 8))
    r[t >= 40.0, 6:8] = -1.5  # energy rate and along-path force 1.5 m/s^2 down from 40 s
    R = {"r": r, "base": np.zeros_like(r), "mask": np.ones(len(t), dtype=bool)}
    S = thrust_cusum(R, t, 10.0)
    assert np.all(S[t < 40.0] == 0.0)
    assert S[-1] == pytest.approx((1.5 - CUSUM_DRIFT_MPS2) * 20.0, rel=0.01)
    S_late = thrust_cusum(R, t, 10.0, arm_s=50.0)  # held at 0 until armed
    assert np.all(S_late[t < 50.0] == 0.0) and S_late[-1] == pytest.approx((1.5 - CUSUM_DRIFT_MPS2) * 10.0, rel=0.02)


def test_label_corrections(tmp_path, clean):
    corr = label_corrections()
    assert corr[MISLABELLED]["unlabelled_from_s"] == pytest.approx(52.0)
    assert "throttle" in corr[MISLABELLED]["reason"]
    # a record with a mislabelled tail: those samples are not fault-free samples, and an alarm there is no false alarm
    tail = replace(clean, unlabelled_from_s=25.0)
    assert not np.any(fault_free_mask(tail) & (tail.t_s >= 25.0))
    assert np.any(fault_free_mask(clean) & (clean.t_s >= 25.0))
    bad = tmp_path / "c.json"
    bad.write_text(json.dumps({"flights": {"x": {"unlabelled_from_s": -3}}}))
    with pytest.raises(UserInputError, match=r"label corrections file .*c.json: unlabelled_from_s = -3"):
        label_corrections(bad)
