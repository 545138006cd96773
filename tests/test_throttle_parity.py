"""The accelerometer parity equation for the throttle: identities and gust independence."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uav_fdi.diagnosis.throttle_parity import ThrottleParity
from uav_fdi.dynamics.builtin import BuiltinBackend
from uav_fdi.dynamics.turbulence import DrydenTurbulence
from uav_fdi.linear.trim import trim


@pytest.fixture(scope="module")
def trim_point():
    return trim(BuiltinBackend(), 25.0, 100.0, 0.0)


@pytest.fixture
def trimmed(trim_point):
    """A fresh plant (still air) and the trim point."""
    return BuiltinBackend(), trim_point


def test_trim_estimate_is_trim_throttle(trimmed):
    plant, tp = trimmed
    plant.reset(tp.x, tp.u)
    par = ThrottleParity(plant.ac, plant.dt)
    assert_allclose(par.estimate(tp.x, plant.specific_force()[0], tp.u), tp.u[0], atol=1e-12)


def test_estimate_equals_true_throttle_in_gusts_and_manoeuvres(trimmed):
    """Open loop, moderate Dryden gusts, random throttle and surface inputs: the unfiltered
    estimate from the true air data and positions is the true throttle position (gusts cancel)."""
    plant, tp = trimmed
    plant.reset(tp.x, tp.u)
    gust = DrydenTurbulence("moderate", 25.0, 100.0, plant.dt, n=1, seed=3)
    rng = np.random.default_rng(4)
    par = ThrottleParity(plant.ac, plant.dt)
    err = []
    for k in range(800):
        if k % 50 == 0:
            u = tp.u + np.concatenate([[0.15], np.full(5, np.radians(3.0))]) * rng.uniform(-1, 1, 6)
            plant.set_commands(u)
        plant.set_wind_body(gust.step())
        pos = plant.actuator_positions()
        err.append(par.estimate(plant.state(), plant.specific_force()[0], pos) - pos[0])
        plant.step(1)
    assert plant.state()[2] > 15.0  # still flying
    assert_allclose(err, 0.0, atol=1e-10)


def test_signature_row_is_the_estimate_shift_per_surface_deviation(trimmed):
    plant, tp = trimmed
    par = ThrottleParity(plant.ac, plant.dt)
    row = par.signature_row(tp.x, tp.u)
    assert row[0] == 1.0
    delta = np.radians(2.0)
    for j in range(1, 6):
        true = tp.u.copy()
        true[j] += delta
        plant.reset(tp.x, true)
        shift = par.estimate(tp.x, plant.specific_force()[0], tp.u) - tp.u[0]
        assert_allclose(shift, row[j] * delta, rtol=2e-2, atol=1e-7)
    # deflected surfaces add drag: a surface deviation reads as less throttle, the rudder's drag is not modelled
    assert np.all(row[1:5] < 0) and row[5] == 0.0 and np.all(np.abs(row[1:]) < 0.1)


def test_offset_learned_while_unarmed(trimmed):
    plant, tp = trimmed
    plant.reset(tp.x, tp.u)
    bias = 0.1  # m/s^2 accelerometer bias
    par = ThrottleParity(plant.ac, plant.dt, lowpass_rad_s=3.0, learn_until_s=5.0)
    par.reset(tp.u)
    f = plant.specific_force()[0] + bias
    out = [par.step(k * plant.dt, tp.x, f, tp.u) for k in range(1000)]
    expected_offset = plant.ac.mass_kg * bias / plant.ac.max_thrust_N
    assert abs(out[-1][1]) < 0.02 * expected_offset  # removed after the learning window
    assert_allclose(out[-1][0], tp.u[0], atol=0.02 * expected_offset)
    raw = ThrottleParity(plant.ac, plant.dt)
    raw.reset(tp.u)
    r_raw = [raw.step(k * plant.dt, tp.x, f, tp.u)[1] for k in range(1000)]
    assert_allclose(r_raw[-1], expected_offset, rtol=1e-6)  # without learning the bias stays


def test_correction_uses_the_estimate_of_the_isolated_surface(trimmed):
    plant, tp = trimmed
    stuck = tp.u.copy()
    stuck[3] += np.radians(8.0)  # elevator_right deflected, the expected position says trim
    plant.reset(tp.x, stuck)
    f = plant.specific_force()[0]
    par = ThrottleParity(plant.ac, plant.dt, lowpass_rad_s=50.0)
    par.reset(tp.u)
    for k in range(200):
        r_uncorrected = par.step(k * plant.dt, tp.x, f, tp.u)[1]
    assert abs(r_uncorrected) > 1e-3
    par.correct(3)
    for k in range(200):
        r = par.step(k * plant.dt, tp.x, f, tp.u, u_hat=stuck)[1]
    assert abs(r) < 1e-9


def test_jsbsim_specific_force_matches_the_model_in_turbulence():
    """JSBSim's own forces (light Milspec turbulence, a bank and an airspeed change) give the
    throttle from the parity equation within 0.5 % (its forces lag its state by one step)."""
    pytest.importorskip("jsbsim")
    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import parse_scenario

    class Record:
        def on_start(self, flight):
            self.plant, self.par, self.err = flight.plant, ThrottleParity(flight.plant.ac, flight.dt), []

        def on_step(self, s):
            f = self.plant.specific_force()
            self.err.append(self.par.estimate(s.x_true, f[0], s.u_pos) - s.u_pos[0])

    rec = Record()
    sc = parse_scenario({"name": "par", "duration_s": 8.0, "seed": 3, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                         "environment": {"turbulence": "light"}, "diagnosis": {"enabled": False},
                         "command": [{"t_s": 1.0, "airspeed_mps": 28.0, "bank_deg": 20.0}]})
    fly(sc, "jsbsim", write_log=False, hooks=[rec])
    err = np.abs(rec.err[1:])  # the first step's forces are from before the reset
    assert err.max() < 0.005, err.max()


def _flight(**extra):
    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import parse_scenario

    d = {"name": "acc", "duration_s": 14.0, "seed": 2, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
         "environment": {"turbulence": "light", "sensor_noise": True}}
    d.update(extra)
    return fly(parse_scenario(d), "builtin", write_log=False)


def test_accelerometer_bias_is_learned_before_arming():
    """A 0.1 m/s^2 accelerometer bias is a 3.4 % throttle offset; learned while unarmed, it raises no alarm."""
    res, ref = _flight(sensors={"bias": {"accel_x_mps2": 0.1}}), _flight()
    diag = res.diagnosis
    assert diag.config.throttle_channel == "accelerometer"  # the committed default
    ac = diag.parity.ac
    # the same flight without the bias learns a small offset of its own (-0.3 %: alpha-vane noise through
    # the lift's alpha^2 term); the bias adds exactly m b / T_max
    assert abs(ref.diagnosis.parity.offset) < 0.005
    assert_allclose(diag.parity.offset - ref.diagnosis.parity.offset, ac.mass_kg * 0.1 / ac.max_thrust_N, rtol=1e-6)
    assert res.summary["false_alarms"] == 0 and not res.summary["detected"]
    # the recorded accelerometer: bias plus white noise of the stated sigma about the true specific force
    dev = res.accel_meas[:, 0] - ref.accel_meas[:, 0]
    assert_allclose(dev.mean(), 0.1, atol=0.005)


def test_accelerometer_noise_bias_and_hold():
    from uav_fdi.runtime.sensors import ACCEL_SIGMA_MPS2, Accelerometer

    f = np.array([0.5, 0.0, -9.8])
    acc = Accelerometer(noise=True, rate_hz=50.0, dt=0.01, seed=1, bias=[0.02, 0.0, 0.0])
    y = np.array([acc.measure(f, k * 0.01) for k in range(20000)])
    assert np.all(y[0::2] == y[1::2])  # 50 Hz samples held over two 100 Hz steps
    assert_allclose(y.mean(axis=0), f + [0.02, 0, 0], atol=4 * ACCEL_SIGMA_MPS2 / np.sqrt(10000))
    assert_allclose(y[0::2].std(axis=0), ACCEL_SIGMA_MPS2, rtol=0.03)


def test_diagnosis_needs_the_specific_force():
    from uav_fdi.aircraft.params import load_aircraft
    from uav_fdi.diagnosis.monitor import Diagnosis
    from uav_fdi.linear.linearize import trim_and_linearize

    lm = trim_and_linearize("builtin", 25.0, 100.0)
    diag = Diagnosis(lm, load_aircraft())
    diag.reset(lm.u0)
    with pytest.raises(ValueError, match="needs f_x, the measured body-x specific force"):
        diag.step(0.0, lm.x0, None)


def test_throttle_channel_switch_is_validated():
    from uav_fdi.errors import UserInputError
    from uav_fdi.runtime.scenario import parse_scenario

    d = {"name": "x", "duration_s": 10.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}
    with pytest.raises(UserInputError, match=r"diagnosis\.throttle_channel: 'imu' is not one of accelerometer, uidfo"):
        parse_scenario(dict(d, diagnosis={"throttle_channel": "imu"}))
    with pytest.raises(UserInputError, match=r"sensors\.bias\.accel_q_mps2: unknown key"):
        parse_scenario(dict(d, sensors={"bias": {"accel_q_mps2": 0.1}}))
    sc = parse_scenario(dict(d, diagnosis={"throttle_channel": "uidfo"}))
    assert sc.extensions["diagnosis"] == {"throttle_channel": "uidfo"}
