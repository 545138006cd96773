"""A second fault after a reconfiguration: the logics' re-arm, the diagnosis' hold and redesign, the status stream.

The flight (a stuck elevator half reconfigured, then a rudder fault) is in tests/test_ftc.py.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from uav_fdi.aircraft.params import load_aircraft
from uav_fdi.diagnosis.config import load_fdi_defaults
from uav_fdi.diagnosis.hypothesis import HypothesisBank, HypothesisLogic
from uav_fdi.diagnosis.logic import IsolationLogic
from uav_fdi.diagnosis.monitor import Diagnosis
from uav_fdi.dynamics.actuators import ServoModel
from uav_fdi.linear.fault_trim import trim_fixed
from uav_fdi.linear.linearize import linearize, trim_and_linearize
from uav_fdi.linear.trim import make_backend
from uav_fdi.mavlink.status import MASK_ISOLATED_SHIFT, StatusStream, fault_mask

D = np.pi / 180
DT = 0.01


def _threshold_logic(**kw):
    return IsolationLogic(np.eye(2, dtype=int), sigma=[1.0, 1.0], dt=DT, persist_s=0.03, isolate_hold_s=0.05,
                          names=("a", "b"), **kw)


def _run(logic, k0, k1, r):
    for k in range(k0, k1):
        logic.step(k * DT, np.asarray(r, float))


# ------------------------------------------------------------------ the logics' re-arm

def test_rearm_files_the_first_fault_and_isolates_a_second():
    logic = _threshold_logic()
    _run(logic, 0, 20, [0.0, 2.0])
    assert logic.isolated == "b"
    logic.rearm()
    assert logic.isolated is None and logic.detection_time_s is None and not logic.detected
    assert logic.past_events == [{"detection_time_s": 0.02, "first_flag": "b", "isolated": "b",
                                  "isolation_time_s": 0.06, "signature": [0, 1]}]
    assert logic.mu.tolist() == [0, 0]
    _run(logic, 20, 40, [0.0, 0.0])  # the held actuator back within its threshold: nothing
    assert logic.detection_time_s is None
    _run(logic, 40, 60, [2.0, 0.0])
    assert logic.isolated == "a" and logic.detection_time_s == pytest.approx(0.42)
    assert [e["isolated"] for e in logic.past_events] == ["b"]
    assert logic.flag_times == [(0.02, "b"), (0.42, "a")]  # the alarm history grows over the flight


def test_rearm_one_flight_of_a_batch_leaves_the_others():
    logic = _threshold_logic()
    logic.reset(n=3)
    _run(logic, 0, 20, [[0.0, 2.0]] * 3)
    logic.rearm([1])
    assert [logic.flight(i).isolated for i in range(3)] == ["b", None, "b"]
    assert [len(logic.flight(i).past_events) for i in range(3)] == [0, 1, 0]
    assert logic.isolated_index.tolist() == [1, -1, 1]


def test_rearm_keeps_and_freeze_holds_the_noise_statistics():
    """The running thresholds survive a re-arm; frozen, they learn nothing from the switch-over."""
    logic = _threshold_logic(kappa=3.0, rms_window_s=1.0, rms_delay_s=0.1)
    rng = np.random.default_rng(0)
    for k in range(300):
        logic.step(k * DT, 0.5 * rng.standard_normal(2))
    sigma = logic.sigma.copy()
    assert sigma.min() > 1.0  # the RMS (about 0.5 x 3) above the floor
    logic.freeze_statistics(until_s=6.0)
    logic.rearm()
    assert np.array_equal(logic.sigma, sigma)
    for k in range(300, 400):  # a switch-over transient while frozen
        logic.step(k * DT, [5.0, 5.0] if k < 310 else [0.0, 0.0])
    assert np.array_equal(logic.sigma, sigma)
    for k in range(600, 900):  # unfrozen: it learns the calm again
        logic.step(k * DT, 0.05 * rng.standard_normal(2))
    assert logic.sigma.max() < sigma.min()


def test_hypothesis_logic_rearms():
    G = np.eye(6) + 0.1 * (np.ones((6, 6)) - np.eye(6))
    bank = HypothesisBank.from_static(G)
    floors = np.broadcast_to(np.eye(6) * (0.1 * D) ** 2, (7, 6, 6)).copy()
    logic = HypothesisLogic(bank, floors, DT, isolate_hold_s=0.1)
    for k in range(100):
        logic.step(k * DT, 3 * D * G[:, 4])
    assert logic.isolated == "elevator_left"
    logic.rearm()
    assert logic.isolated is None and logic.past_events[0]["isolated"] == "elevator_left"
    assert np.all(logic.bank._s == 0.0)
    for k in range(100, 150):
        logic.step(k * DT, np.zeros(6))
    assert logic.detection_time_s is None
    for k in range(150, 250):
        logic.step(k * DT, 3 * D * G[:, 5])
    assert logic.isolated == "rudder"


# ------------------------------------------------------------------ the diagnosis' hold and redesign

@pytest.fixture(scope="module")
def fault_lm():
    """The built-in model about its trim at 27.5 m/s with elevator_left held at +8 deg."""
    b = make_backend("builtin")
    return linearize(b, trim_fixed(b, 27.5, 100.0, {4: 8 * D}))


def _linear_flight(diag, lm, t0, n, bias=None, held=None, held_from_s=0.0):
    """``n`` steps of the linear model about its trim, healthy commands excited; the true positions are the
    nominal servo's, the held actuator at ``held`` (from ``held_from_s``) whatever it is commanded; returns the
    residual history."""
    ac = load_aircraft()
    servo = ServoModel(ac, DT)
    servo.reset(lm.u0)
    M = np.zeros((15, 15))
    M[:9, :9], M[:9, 9:] = lm.A * DT, lm.B * DT
    E = scipy.linalg.expm(M)
    Phi, Gam = E[:9, :9], E[:9, 9:]
    x = np.zeros(9)
    u_bar, res = lm.u0.copy(), []
    for k in range(n):
        t = t0 + k * DT
        _, r, _ = diag.step(t, lm.x0 + x, u_bar)
        res.append(np.array(r))
        u_bar = lm.u0 + np.concatenate([[0.0], 0.5 * D * np.sin(0.7 * t + np.arange(5))])
        pos = servo.step(u_bar).copy()
        if held is not None and t >= held_from_s:
            pos[held[0]] = held[1]
        if bias is not None and t >= bias[0]:
            pos[bias[1]] += bias[2]
        x = Phi @ x + Gam @ (pos - lm.u0)
    return np.array(res)


@pytest.mark.parametrize("method", ["hypothesis", "thresholds"])
def test_hold_redesigns_about_the_fault_trim(fault_lm, method):
    """Redesigned about the trim with the held half, the diagnosis sees nothing in healthy flight although
    the held half is commanded elsewhere, arms after arm_after_s, and then isolates a second fault."""
    lm25 = trim_and_linearize("builtin", 25.0, 100.0)
    cfg = dataclasses.replace(load_fdi_defaults("aerosonde"), throttle_channel="uidfo", sensor_monitor=False,
                              method="thresholds", method_after_reconfiguration=method)
    diag = Diagnosis(lm25, load_aircraft(), 100.0, cfg)
    diag.reset()
    assert diag.redesignable and diag.logic.method == "thresholds"
    held = float(fault_lm.u0[4])
    diag.hold(4, held, 12.0, lm=fault_lm)
    assert diag.logic.method == method
    assert diag.lm is fault_lm and diag.gen.lm is fault_lm and diag.redesigned_at_s == 12.0
    assert diag.held == ("elevator_left",)
    assert diag.rearmed_at_s == [[12.0 + cfg.arm_after_s]] and diag.logic.arm_after_s == 12.0 + cfg.arm_after_s
    onset = 12.0 + cfg.arm_after_s + 4.0
    # commanded to its trim position, the held half sits at +8 deg: the hold makes that the expectation
    res = _linear_flight(diag, fault_lm, 12.0, int(round((onset - 12.0) / DT)), held=(4, held))
    settled = res[int(3.0 / DT):]
    assert np.abs(settled).max() < 0.05 * D
    assert diag.logic.detection_time_s is None
    _linear_flight(diag, fault_lm, onset, 300, held=(4, held), bias=(onset, 5, 3 * D))
    assert diag.logic.isolated == "rudder"
    assert onset <= diag.logic.isolation_time_s <= onset + 1.0


def test_hold_without_a_model_rearms_the_same_design():
    lm25 = trim_and_linearize("builtin", 25.0, 100.0)
    cfg = dataclasses.replace(load_fdi_defaults("aerosonde"), throttle_channel="uidfo", sensor_monitor=False)
    diag = Diagnosis(lm25, load_aircraft(), 100.0, cfg)
    diag.reset()
    gen = diag.gen
    res = _linear_flight(diag, lm25, 0.0, 1200, held=(2, lm25.u0[2] + 6 * D), held_from_s=9.0)
    assert diag.logic.isolated == "aileron_left"
    diag.hold(2, lm25.u0[2] + 6 * D, 12.0)
    assert diag.gen is gen and diag.rearmed_at_s == [[15.0]]
    _linear_flight(diag, lm25, 12.0, 600, held=(2, lm25.u0[2] + 6 * D))
    assert diag.logic.isolated is None and diag.logic.past_events[0]["isolated"] == "aileron_left"
    assert np.abs(res).max() > 1 * D


# ------------------------------------------------------------------ MAVLink

def test_status_keeps_the_held_bit_and_announces_the_second_isolation():
    assert fault_mask(None, ("elevator_left", "rudder"), True) >> MASK_ISOLATED_SHIFT & 0x3F == 0b110000
    s = StatusStream()
    z = np.zeros(6)
    for k in range(200):
        t = k * 0.01
        iso = "elevator_left" if t < 0.5 else (None if t < 1.5 else "rudder")
        s.update(t, z, z, np.zeros(6, int), 0.1 if iso == "elevator_left" else (1.4 if iso else None), iso,
                 0.2 if t < 0.5 else 1.5, held=() if t < 0.5 else ("elevator_left",))
    texts = [txt for _, _, txt in s.events if "isolated" in txt]
    assert texts == ["FDI elevator_left fault isolated t=0.20s", "FDI rudder fault isolated t=1.50s"]


def test_method_after_reconfiguration_is_validated():
    from uav_fdi.diagnosis.config import parse_diagnosis_table
    from uav_fdi.errors import UserInputError

    assert load_fdi_defaults("aerosonde").method_after_reconfiguration == "hypothesis"
    assert parse_diagnosis_table({"method_after_reconfiguration": "thresholds"}) == {
        "method_after_reconfiguration": "thresholds"}
    with pytest.raises(UserInputError,
                       match=r"\[diagnosis\]\.method_after_reconfiguration: .guess. is not one of hypothesis, thresholds"):
        parse_diagnosis_table({"method_after_reconfiguration": "guess"})
