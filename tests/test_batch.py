"""Batched built-in flights (``fly_batch``) against one-by-one ``fly``: same arrays to 1e-9, same diagnosis."""

import dataclasses
import math

import numpy as np
import pytest

from uav_fdi.batching import NormalStreams
from uav_fdi.diagnosis.config import load_fdi_defaults
from uav_fdi.dynamics.turbulence import DrydenTurbulence
from uav_fdi.errors import ArgumentError, UserInputError
from uav_fdi.runtime.batch import batch_groups, fly_batch
from uav_fdi.runtime.loop import FlightResult, fly
from uav_fdi.runtime.scenario import parse_scenario
from uav_fdi.runtime.sensors import Sensors

LOGIC = ("detection_time_s", "first_flag", "isolated", "isolation_time_s", "flag_times")


def _sc(name, seed, duration=12.0, faults=(), commands=(), turbulence="light", noise=True, diagnosis=None,
        backend="builtin", airspeed=25.0, rate_hz=100.0, sensors=None):
    d = {"name": name, "backend": backend, "duration_s": duration, "seed": seed, "rate_hz": rate_hz,
         "trim": {"airspeed_mps": airspeed, "altitude_m": 100.0},
         "environment": {"turbulence": turbulence, "sensor_noise": noise}}
    for key, v in (("fault", list(faults)), ("command", list(commands)), ("diagnosis", diagnosis),
                   ("sensors", sensors)):
        if v:
            d[key] = v
    return parse_scenario(d)


def _hardover(actuator, side="max", t_s=9.0):
    return {"actuator": actuator, "type": "hardover", "t_s": t_s, "side": side}


# one group: seeds, durations, turbulence, noise, biases, commands, faults and correction differ per flight.
# Airspeed commands come late: while the prefiltered airspeed moves, the measurement filter's model (and its
# matrix exponential) changes every step, the slow part of a flight.
MIXED = [
    _sc("elev-lock", 1, 12.5, [{"actuator": "elevator_right", "type": "stuck_at", "t_s": 9.5, "value_deg": 0.0}],
        [{"t_s": 10.0, "airspeed_mps": 27.0}]),
    _sc("ail-hardover-no-correction", 2, 12.0, [_hardover("aileron_left", "min")], [{"t_s": 2.0, "bank_deg": 15.0}],
        turbulence="moderate", diagnosis={"correction": False}),
    _sc("throttle-float", 3, 13.0, [{"actuator": "throttle", "type": "float", "t_s": 9.5}],
        [{"t_s": 10.5, "airspeed_mps": 23.0}], sensors={"bias": {"Z_m": 0.5, "p_deg_s": 0.1, "accel_x_mps2": 0.05}}),
    _sc("rudder-bias", 4, 12.0, [{"actuator": "rudder", "type": "bias", "t_s": 9.3, "value_deg": 3.0}],
        [{"t_s": 1.0, "altitude_m": 105.0}], turbulence="none"),
    _sc("fault-free", 5, 12.0),
    _sc("departs", 6, 12.0, [_hardover("aileron_right", "max"), _hardover("aileron_left", "min")]),
    _sc("elev-drift-quiet", 7, 11.0, [{"actuator": "elevator_left", "type": "drift", "t_s": 9.0, "value_deg": 4.0,
                                       "rate_per_s": 2.0}], noise=False),
    _sc("ail-loe-stuck-rudder", 8, 12.0, [{"actuator": "aileron_right", "type": "loss_of_effectiveness", "t_s": 9.0,
                                           "effectiveness": 0.0},
                                          {"actuator": "rudder", "type": "stuck", "t_s": 9.2}]),
]


@pytest.fixture(scope="module")
def cfg():
    return load_fdi_defaults("aerosonde")


@pytest.fixture(scope="module")
def mixed(cfg):
    """The mixed batch and its one-by-one flights (the accelerometer throttle channel of fdi.toml; the paper's
    UIDFO throttle channel is flown batched and alone by a golden flight, tests/test_golden_flights.py)."""
    assert cfg.throttle_channel == "accelerometer"
    return fly_batch(MIXED, "builtin", diagnosis_config=cfg), \
        [fly(sc, "builtin", write_log=False, diagnosis_config=cfg) for sc in MIXED]


def _same_summary(a, b, where="summary"):
    if isinstance(a, dict):
        assert set(a) == set(b), where
        for k in a:
            if k != "wall_time_s":
                _same_summary(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            _same_summary(x, y, f"{where}[{k}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9, err_msg=where)
    else:
        assert a == b, (where, a, b)


def _same_flight(got, ref):
    arrays = [f.name for f in dataclasses.fields(FlightResult) if isinstance(getattr(ref, f.name), np.ndarray)]
    assert len(arrays) >= 14  # t and every recorded array
    for k in arrays:
        a, b = getattr(got, k), getattr(ref, k)
        assert isinstance(a, np.ndarray) and a.shape == b.shape, k
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9, err_msg=f"{ref.scenario.name}: {k}")
    np.testing.assert_array_equal(got.mu, ref.mu)
    _same_summary(ref.summary, got.summary)
    if ref.diagnosis is None:
        assert got.diagnosis is None
        return
    for k in LOGIC:
        assert getattr(got.diagnosis.logic, k) == getattr(ref.diagnosis.logic, k), (ref.scenario.name, k)
    sa, sb = got.diagnosis.logic.signature, ref.diagnosis.logic.signature
    assert (sa is None and sb is None) or sa.tolist() == sb.tolist()
    assert got.diagnosis.corrected_at_s == ref.diagnosis.corrected_at_s
    assert got.diagnosis.config == ref.diagnosis.config


def test_mixed_batch_is_one_group(cfg):
    assert batch_groups(MIXED, diagnosis_config=cfg) == [list(range(len(MIXED)))]


def test_mixed_batch_equals_one_by_one(mixed):
    batch, single = mixed
    assert [r.scenario.name for r in batch] == [s.name for s in MIXED]
    for got, ref in zip(batch, single):
        _same_flight(got, ref)
    # what the batch exercised: a departure, isolations with and without the correction, a quiet flight
    dep = batch[5]
    assert dep.summary["aborted"].startswith("departure") and len(dep.t) < 1200
    assert batch[0].diagnosis.corrected_at_s is not None
    assert batch[1].diagnosis.logic.isolated is not None and batch[1].diagnosis.corrected_at_s is None
    assert batch[4].summary["false_alarms"] == 0 and batch[4].summary["aborted"] is None
    assert len(batch[6].t) == 1100


def test_batch_results_are_independent_flights(mixed):
    """Per-flight objects: autopilot and diagnosis are each flight's own, arrays do not overlap."""
    batch, single = mixed
    np.testing.assert_allclose(batch[2].autopilot.target, single[2].autopilot.target, rtol=0, atol=0)
    np.testing.assert_allclose(batch[2].autopilot.xi_lon, single[2].autopilot.xi_lon, rtol=0, atol=1e-9)
    assert batch[0].diagnosis.logic is not batch[1].diagnosis.logic
    for got, ref in zip(batch, single):  # each flight's final state, as when it ended alone
        np.testing.assert_allclose(got.autopilot.filter.z, ref.autopilot.filter.z, rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.diagnosis.gen.u_hat, ref.diagnosis.gen.u_hat, rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.diagnosis.logic.sigma, ref.diagnosis.logic.sigma, rtol=0, atol=1e-9)
        assert (got.diagnosis.parity is None) == (ref.diagnosis.parity is None)
        if ref.diagnosis.parity is not None:
            np.testing.assert_allclose(got.diagnosis.parity.offset, ref.diagnosis.parity.offset, rtol=0, atol=1e-12)
            assert got.diagnosis.parity.corrected.tolist() == ref.diagnosis.parity.corrected.tolist()
        np.testing.assert_array_equal(got.diagnosis.gen.corrected, ref.diagnosis.gen.corrected)
    assert not any(np.shares_memory(a.x_true, b.x_true) for a in batch for b in batch if a is not b)


def test_jsbsim_and_unbatchable_scenarios_fall_back(cfg):
    short = [_sc("js", 3, 2.0, backend="jsbsim", turbulence="none"),
             _sc("b1", 4, 2.0), _sc("b2", 5, 2.5, [_hardover("rudder", t_s=1.0)]),
             _sc("smo", 6, 2.0, diagnosis={"estimator": "smo"})]
    assert batch_groups(short, backend=None, diagnosis_config=cfg) == [[0], [1, 2], [3]]
    pytest.importorskip("jsbsim")
    got = fly_batch(short[:3], backend=None, diagnosis_config=cfg)
    ref = [fly(sc, sc.backend, write_log=False, diagnosis_config=cfg) for sc in short[:3]]
    assert got[0].backend == "jsbsim"
    for a, b in zip(got, ref):
        _same_flight(a, b)
    np.testing.assert_array_equal(got[0].x_true, ref[0].x_true)  # the fallback is fly() itself


def test_incompatible_scenarios_are_grouped_apart(cfg):
    scs = [_sc("a", 1, 2.0, turbulence="none"),
           _sc("other-trim", 2, 2.0, airspeed=28.0),
           _sc("other-rate", 3, 2.0, rate_hz=50.0),
           _sc("paper-table", 4, 2.0, diagnosis={"table": "paper"}),
           _sc("no-diagnosis", 5, 2.0, diagnosis={"enabled": False}),
           _sc("slow-sensors", 6, 2.0, sensors={"rate_hz": 25.0}),
           _sc("b", 7, 1.5, turbulence="severe", noise=False, diagnosis={"correction": False})]
    assert batch_groups(scs, diagnosis_config=cfg) == [[0, 6], [1], [2], [3], [4], [5]]
    got = fly_batch(scs, diagnosis_config=cfg)
    for sc, r in zip(scs, got):
        _same_flight(r, fly(sc, "builtin", write_log=False, diagnosis_config=cfg))
    assert got[4].diagnosis is None and np.all(np.isnan(got[4].u_hat))


def test_bad_backend_is_a_user_error():
    with pytest.raises(UserInputError, match="backend: unknown back-end 'x'"):
        fly_batch([_sc("a", 1, 1.0)], backend="x")


def test_normal_streams_equal_step_by_step_draws():
    """Blocks of draws, any subsets and sizes: each stream is its generator's own sequence."""
    rng = np.random.default_rng(0)
    for block in (1, 5, 64):
        streams = NormalStreams([np.random.default_rng([s, 2]) for s in range(4)], block=block)
        refs = [np.random.default_rng([s, 2]) for s in range(4)]
        for _ in range(200):
            k = int(rng.integers(1, 12))
            rows = None if rng.random() < 0.5 else np.flatnonzero(rng.random(4) < 0.6)
            got = streams.take(k, rows)
            rows = range(4) if rows is None else rows
            np.testing.assert_array_equal(got, np.array([refs[i].standard_normal(k) for i in rows]).reshape(-1, k))


@pytest.mark.parametrize("level", ["light", "moderate", "severe"])
def test_one_gust_history_float_step_equals_the_batch_code(level):
    """n = 1 steps on floats with one draw per step: the numbers and the gusts of the per-channel array code."""
    one = DrydenTurbulence(level, 22.0, 150.0, 0.01, n=1, seed=np.random.default_rng(4))
    ref = DrydenTurbulence(level, 22.0, 150.0, 0.01, n=1, seed=np.random.default_rng(4))
    for _ in range(5000):
        for i, (Ad, Sq, _, _) in enumerate(ref._filters):  # the batch code of DrydenTurbulence.step
            ref._x[i] = ref._x[i] @ Ad.T + ref._normal(Sq.shape[1]) @ Sq.T
        np.testing.assert_array_equal(one.step(), ref.value())
    assert one.rng.standard_normal() == ref.rng.standard_normal()  # both streams at the same place


def test_batched_gusts_and_sensors_equal_one_flight_each():
    seeds = [3, 11, 12]
    g = DrydenTurbulence("moderate", 25.0, 100.0, 0.01, n=3, seed=[np.random.default_rng([s, 1]) for s in seeds],
                         block=7)
    ones = [DrydenTurbulence("moderate", 25.0, 100.0, 0.01, n=1, seed=np.random.default_rng([s, 1])) for s in seeds]
    for _ in range(50):
        np.testing.assert_allclose(g.step(), np.vstack([o.step() for o in ones]), rtol=0, atol=1e-12)
    noise, bias = [True, False, True], np.array([[0.1] * 9, [0.0] * 9, [-0.2] * 9])
    s = Sensors(noise=noise, rate_hz=25.0, dt=0.01, seed=[np.random.default_rng([k, 2]) for k in seeds], bias=bias,
                block=5)
    ones = [Sensors(noise=nz, rate_hz=25.0, dt=0.01, seed=np.random.default_rng([k, 2]), bias=b)
            for nz, k, b in zip(noise, seeds, bias)]
    x = np.tile(np.arange(9.0), (3, 1))
    for k in range(40):
        xk = x + 0.01 * k
        np.testing.assert_array_equal(s.measure(xk, k * 0.01), np.vstack([o.measure(xk[i], k * 0.01)
                                                                          for i, o in enumerate(ones)]))
    with pytest.raises(ArgumentError, match="seed: 2 generators for a batch of n = 3"):
        DrydenTurbulence("light", 25.0, 100.0, 0.01, n=3, seed=[1, 2])
    assert math.isfinite(float(s.measure(x, 1.0)[0, 0]))

