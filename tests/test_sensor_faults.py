"""Sensor faults on the UAV: the scenario contract, the injector and the sensor monitor."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from uav_fdi.aircraft.params import load_aircraft
from uav_fdi.diagnosis.sensor_monitor import SensorMonitor, SensorMonitorSettings
from uav_fdi.errors import UserInputError
from uav_fdi.runtime.scenario import parse_scenario
from uav_fdi.runtime.sensor_faults import SensorFaultInjector, parse_sensor_fault

D = math.pi / 180


def _doc(faults, duration=20.0, **extra):
    d = {"name": "s", "duration_s": duration, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}, "fault": faults}
    d.update(extra)
    return d


def _s(**kw):
    f = {"sensor": "V", "type": "bias", "t_s": 5.0, "value_mps": 3.0}
    f.update(kw)
    return {k: v for k, v in f.items() if v is not None}


BAD = [
    ("unknown-sensor", [_s(sensor="gps")], r"fault\[0\]\.sensor: unknown sensor 'gps'; choose one of phi, theta, V"),
    ("unknown-type", [_s(type="jammed")], r"fault\[0\]\.type: unknown sensor fault type 'jammed'; choose one of bias"),
    ("wrong-unit", [_s(value_mps=None, value_deg=3.0)], r"fault\[0\]\.value_deg: not the unit of sensor 'V'; give "
                                                        r"value_mps instead"),
    ("missing-value", [_s(value_mps=None)], r"fault\[0\]\.value_mps: missing; a bias fault on V needs value_mps"),
    ("stuck-with-value", [_s(type="stuck")], r"fault\[0\]\.value_mps: not used by a stuck fault"),
    ("zero-noise", [_s(type="noise", value_mps=0.0)], r"fault\[0\]\.value_mps: 0 is out of range for a noise fault"),
    ("drift-no-rate", [_s(type="drift")], r"fault\[0\]\.rate_per_s: missing; a drift fault needs rate_per_s > 0"),
    ("rate-on-bias", [_s(rate_per_s=1.0)], r"fault\[0\]\.rate_per_s: only for drift faults; remove it"),
    ("huge-bias", [_s(value_mps=500.0)], r"fault\[0\]\.value_mps: 500 is out of range for a bias fault"),
    ("both-kinds", [_s(actuator="rudder")], r"fault\[0\]: names both an actuator and a sensor"),
    ("two-on-one-sensor", [_s(), _s(t_s=6.0)], r"two faults on sensor V; give at most one fault per sensor"),
    ("onset-beyond-end", [_s(t_s=30.0)], r"fault\.t_s: sensor V: onset 30 s is not before the end"),
    ("unknown-key", [_s(side="max")], r"fault\[0\]\.side: unknown key"),
    ("string-onset", [_s(t_s="5")], r"fault\[0\]\.t_s: expected a finite number"),
]


@pytest.mark.parametrize("case, faults, pattern", BAD, ids=[b[0] for b in BAD])
def test_bad_sensor_fault_names_the_key(case, faults, pattern):
    with pytest.raises(UserInputError, match=pattern):
        parse_scenario(_doc(faults), source="t")


def test_cli_bad_sensor_fault_exit_2(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('name = "s"\nduration_s = 20.0\n[trim]\nairspeed_mps = 25.0\naltitude_m = 100.0\n'
                 '[[fault]]\nsensor = "alpha"\ntype = "bias"\nt_s = 5.0\nvalue_mps = 3.0\n')
    p = subprocess.run([sys.executable, "-m", "uav_fdi.cli", "fly", str(f), "--json", "--log-dir", str(tmp_path)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stdout == "" and "Traceback" not in p.stderr, p.stderr
    assert "value_mps: not the unit of sensor 'alpha'; give value_deg instead" in p.stderr


def test_sensor_faults_filed_apart_from_actuator_faults():
    sc = parse_scenario(_doc([_s(), {"actuator": "rudder", "type": "stuck", "t_s": 4.0},
                              _s(sensor="Z", type="drift", value_mps=None, value_m=10.0, rate_per_s=0.1)]), source="t")
    assert [f.actuator for f in sc.extensions["fault"]] == ["rudder"]
    v, z = sc.extensions["sensor_fault"]
    assert (v.name, v.value, v.to_dict()) == ("sensor:V", 3.0, _s())
    assert z.value == -10.0 and z.to_dict()["value_m"] == 10.0  # Z is down: a height error of +10 m


def test_injector_profiles():
    faults = [parse_sensor_fault(t, "f") for t in (
        _s(sensor="q", value_mps=None, value_deg_s=2.0, t_s=1.0),
        _s(sensor="alpha", type="stuck", value_mps=None, t_s=1.0),
        _s(sensor="Z", type="drift", value_mps=None, value_m=10.0, rate_per_s=0.5, t_s=1.0),
        _s(sensor="accel_x", value_mps=None, value_mps2=0.2, t_s=1.0),
        _s(type="noise", value_mps=1.0, t_s=1.0))]
    inj = SensorFaultInjector(faults, seed=7)
    y0, f0 = np.arange(9.0), np.array([1.0, 2.0, 3.0])
    y, f = inj.apply(0.5, y0, f0)
    np.testing.assert_array_equal(y, y0)
    np.testing.assert_array_equal(f, f0)
    y, f = inj.apply(3.0, y0, f0)
    assert y[6] == pytest.approx(6.0 + 2 * D, abs=1e-15)
    assert y[3] == 3.0                                       # held at the reading of the onset sample
    assert y[8] == pytest.approx(8.0 - 10.0 * (1 - math.exp(-1.0)), abs=1e-12)
    assert f[0] == pytest.approx(1.2) and f[1:].tolist() == [2.0, 3.0]
    y2, _ = inj.apply(3.01, y0 + 1.0, f0)
    assert y2[3] == 3.0 and y2[6] == pytest.approx(7.0 + 2 * D)
    noise = [inj.apply(4.0, y0, f0)[0][2] - 2.0 for _ in range(4000)]
    assert np.std(noise) == pytest.approx(1.0, rel=0.05)
    inj2 = SensorFaultInjector(faults, seed=7)
    inj2.apply(3.0, y0, f0), inj2.apply(3.01, y0 + 1.0, f0)
    assert inj2.apply(4.0, y0, f0)[0][2] - 2.0 == noise[0]  # seeded


# -- the monitor on a trimmed aircraft: measurements held at trim, the specific force from the model --------------
@pytest.fixture(scope="module")
def trimmed():
    from uav_fdi.dynamics.builtin import BuiltinBackend
    from uav_fdi.linear.trim import trim

    plant = BuiltinBackend()
    tp = trim(plant, 25.0, 100.0, 0.0)
    plant.reset(tp.x, tp.u)
    return plant, tp


def _hold(plant, tp, corrupt, n=400, u_true=None, u_hat=None, noise=False):
    """Step a monitor for n samples on the trim state, the specific force of the aircraft at ``u_true``."""
    u_true = tp.u if u_true is None else u_true
    plant.reset(tp.x, u_true)
    f = np.asarray(plant.specific_force(), float)
    plant.reset(tp.x, tp.u)
    mon = SensorMonitor(load_aircraft(), 0.01, noise=noise, settings=SensorMonitorSettings(arm_after_s=0.0))
    mon.reset(tp.x)
    rng = np.random.default_rng(1)
    for k in range(n):
        y = tp.x + rng.normal(0, 1e-4, 9) if noise else tp.x.copy()
        fk = f + rng.normal(0, 1e-3, 3) if noise else f
        mon.step(k * 0.01, corrupt(y, k), fk, tp.u, tp.u if u_hat is None else u_hat)
    return mon


@pytest.mark.parametrize("index, name, value", [(5, "p", 2 * D), (6, "q", -2 * D), (2, "V", 3.0),
                                                (3, "alpha", 3 * D), (4, "beta", 5 * D)])
def test_monitor_isolates_a_biased_sensor_and_estimates_it(trimmed, index, name, value):
    def corrupt(y, k):
        y[index] += value
        return y
    mon = _hold(*trimmed, corrupt, n=500)
    assert mon.isolated == f"sensor:{name}"
    tol = 0.05 * abs(value) if index in (5, 6) else 0.25 * abs(value)
    assert mon.estimate == pytest.approx(value, abs=tol)
    fixed = mon.corrected(corrupt(trimmed[1].x.copy(), 0))[0]
    assert abs(fixed[index] - trimmed[1].x[index]) <= tol


@pytest.mark.parametrize("index, name, value", [(0, "phi", 3 * D), (1, "theta", -2.5 * D)])
def test_an_attitude_step_is_the_attitude_sensor_not_a_gyro(trimmed, index, name, value):
    """A step in phi or theta moves the kinematic filter's integral as a gyro bias does at first; the dead
    reckoning tells them apart (measured minus gyro-integrated attitude: a constant, not a ramp)."""
    def corrupt(y, k):
        if k >= 100:
            y[index] += value
        return y
    mon = _hold(*trimmed, corrupt, n=400)
    assert mon.isolated == f"sensor:{name}"
    assert mon.estimate == pytest.approx(value, abs=0.1 * abs(value))
    fixed = mon.corrected(corrupt(trimmed[1].x.copy(), 200))[0]
    assert abs(fixed[index] - trimmed[1].x[index]) <= 0.1 * abs(value)


def test_a_gyro_bias_after_a_quiet_start_is_still_the_gyro(trimmed):
    def corrupt(y, k):
        if k >= 100:
            y[5] += 2 * D
        return y
    mon = _hold(*trimmed, corrupt, n=500)
    assert mon.isolated == "sensor:p" and mon.estimate == pytest.approx(2 * D, abs=0.1 * D)


def test_an_accelerometer_bias_is_isolated_and_removed_from_f_x(trimmed):
    """The thrust-axis filter: the accelerometer against the pitot's airspeed rate (slow: about 20 s)."""
    plant, tp = trimmed
    plant.reset(tp.x, tp.u)
    f = np.asarray(plant.specific_force(), float)
    mon = SensorMonitor(load_aircraft(), 0.01, noise=False, settings=SensorMonitorSettings(arm_after_s=0.0))
    mon.reset(tp.x)
    bias = np.array([1.0, 0.0, 0.0])
    for k in range(4000):
        mon.step(k * 0.01, tp.x, f + (bias if k >= 100 else 0.0), tp.u, tp.u)
        if mon.isolated:
            break
    assert mon.isolated == "sensor:accel_x" and 5.0 < mon.isolation_time_s < 30.0
    assert mon.estimate == pytest.approx(1.0, abs=0.5)
    assert mon.corrected_f_x(f[0] + 1.0) == pytest.approx(f[0] + 1.0 - mon.estimate)
    assert mon.corrected(tp.x)[0] == pytest.approx(tp.x)  # the states are untouched


def test_a_baro_drift_is_seen_against_the_gps_and_the_height_follows_the_gps(trimmed):
    """The barometer drifts 0.5 m/s from 1 s: the low-passed baro-GPS difference crosses 10 m about 20 s later
    (a drift the climb-rate test does not see); without a GPS height nothing is isolated."""
    plant, tp = trimmed
    plant.reset(tp.x, tp.u)
    f = np.asarray(plant.specific_force(), float)

    def run(gps):
        mon = SensorMonitor(load_aircraft(), 0.01, noise=False, settings=SensorMonitorSettings(arm_after_s=0.0))
        mon.reset(tp.x)
        for k in range(4000):
            y = tp.x.copy()
            y[8] -= 0.5 * max(0.0, k * 0.01 - 1.0)  # the height reads high
            mon.step(k * 0.01, y, f, tp.u, tp.u, h_gps=-tp.x[8] if gps else None)
        return mon, y
    mon, y = run(True)
    assert mon.isolated == "sensor:Z" and 15.0 < mon.isolation_time_s < 35.0
    assert -mon.estimate == pytest.approx(0.5 * 39.0, abs=1.0)  # reading minus reconstruction in Z: 19.5 m high
    assert mon.corrected(y)[0][8] == pytest.approx(tp.x[8], abs=0.5)
    assert run(False)[0].isolated is None


def test_gps_height_sensor():
    from uav_fdi.runtime.sensors import GPS_HEIGHT_WANDER_M, GpsAltimeter

    x = np.zeros(9)
    x[8] = -100.0
    assert GpsAltimeter(noise=False).measure(x, 0.0) == 100.0
    g = GpsAltimeter(noise=True, dt=0.01, seed=4)
    h = np.array([g.measure(x, k * 0.01) for k in range(60000)])  # 10 minutes
    assert np.count_nonzero(np.diff(h)) <= 3001  # 5 Hz, held between samples
    assert 0.5 * GPS_HEIGHT_WANDER_M < np.std(h) < 2.0 * GPS_HEIGHT_WANDER_M
    batch = GpsAltimeter(noise=[True, False], dt=0.01, seed=[np.random.default_rng(7), np.random.default_rng(8)])
    one = GpsAltimeter(noise=True, dt=0.01, seed=np.random.default_rng(7))
    X = np.tile(x, (2, 1))
    for k in range(1000):
        hb = batch.measure(X, k * 0.01)
        assert hb[0] == one.measure(x, k * 0.01) and hb[1] == 100.0


def test_monitor_flags_a_frozen_channel_only_with_noise(trimmed):
    def frozen_alpha(y, k):
        y[3] = 0.07
        return y
    noisy = _hold(*trimmed, frozen_alpha, n=200, noise=True)
    assert noisy.isolated == "sensor:alpha" and noisy.isolation_time_s < 0.6
    assert _hold(*trimmed, lambda y, k: y, n=200, noise=False).detection_time_s is None


@pytest.mark.parametrize("surface, deg", [(1, 10.0), (3, -8.0), (5, 6.0)])
def test_an_actuator_fault_is_explained_by_its_own_hypothesis(trimmed, surface, deg):
    """A surface away from its expected position moves the forces; with its estimate in u_hat no sensor alarm."""
    plant, tp = trimmed
    u_true = tp.u.copy()
    u_true[surface] += deg * D
    u_hat = tp.u.copy()
    u_hat[surface] = u_true[surface]
    other = 1 + (surface % 5)  # the other observer's estimate of a healthy surface may be off: ignored
    u_hat[other] -= deg * D
    mon = _hold(plant, tp, lambda y, k: y, u_true=u_true, u_hat=u_hat)
    assert mon.detection_time_s is None
    assert max(mon.statistics["lift"], mon.statistics["side"]) < 0.05
    blind = _hold(plant, tp, lambda y, k: y, u_true=u_true, u_hat=tp.u)  # without the estimate it is a force misfit
    assert max(blind.statistics["lift"], blind.statistics["side"]) > 0.1


def test_batch_monitor_equals_one_flight_monitors(trimmed):
    plant, tp = trimmed
    rng = np.random.default_rng(3)
    n, N = 600, 3
    Y = tp.x + rng.normal(0, 0.002, (n, N, 9))
    Y[300:, 1, 6] += 2 * D                     # flight 1: a q bias at 3 s
    F = np.asarray(plant.specific_force(), float) + rng.normal(0, 0.02, (n, N, 3))
    U = np.broadcast_to(tp.u, (n, N, 6))
    s = SensorMonitorSettings(arm_after_s=1.0)
    batch = SensorMonitor(load_aircraft(), 0.01, settings=s)
    batch.reset(tp.x, n=N)
    ones = [SensorMonitor(load_aircraft(), 0.01, settings=s) for _ in range(N)]
    for m in ones:
        m.reset(tp.x)
    for k in range(n):
        yb = batch.step(k * 0.01, Y[k], F[k], U[k], U[k])
        for i, m in enumerate(ones):
            np.testing.assert_allclose(m.step(k * 0.01, Y[k, i], F[k, i], U[k, i], U[k, i]), yb[i], rtol=0, atol=1e-12)
    for i, m in enumerate(ones):
        assert batch.flight(i).report() == m.report()
    assert ones[1].isolated == "sensor:q" and ones[0].isolated is None and ones[2].isolated is None


# -- in the loop, both back-ends ------------------------------------------------------------------------------------
def _fly(backend, fault, monitor=True, duration=12.0, **diagnosis):
    from uav_fdi.runtime.loop import fly

    doc = {"name": "sf", "backend": backend, "duration_s": duration, "seed": 3,
           "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
           "environment": {"sensor_noise": True, "turbulence": "light"},
           "diagnosis": {"sensor_monitor": monitor, **diagnosis}, "fault": [dict(t_s=9.0, **fault)]}
    return fly(parse_scenario(doc, source="t"), write_log=False)


@pytest.mark.parametrize("backend", ["builtin", "jsbsim"])
def test_pitot_bias_is_a_sensor_fault_and_the_loop_flies_on_the_reconstruction(backend):
    res = _fly(backend, {"sensor": "V", "type": "bias", "value_mps": 3.0})
    s = res.summary
    assert s["isolated"] == "sensor:V" and s["isolation_time_s"] - 9.0 < 2.0, s["sensor_diagnosis"]
    assert s["actuator_isolated"] is None  # the actuator logic was held back
    assert s["sensor_diagnosis"]["fault_estimate"]["value"] == pytest.approx(3.0, abs=1.0)
    assert s["sensor_diagnosis"]["reconstruction_rms"] < 1.0
    m = res.t > s["isolation_time_s"] + 0.5
    np.testing.assert_allclose(res.x_meas[m, 2] - res.x_used[m, 2], 3.0, atol=1.5)
    assert s["sensor_faults"] == [{"sensor": "V", "type": "bias", "t_s": 9.0, "value_mps": 3.0}]
    if backend == "builtin":  # what the monitor prevents with the per-channel thresholds (docs/sensors.md)
        off = _fly(backend, {"sensor": "V", "type": "bias", "value_mps": 3.0}, monitor=False,
                   method="thresholds").summary
        assert off["isolated"] == "throttle" and "sensor_diagnosis" not in off
        # the hypothesis tests (the default) without the monitor: no actuator named for an air-data fault
        hyp = _fly(backend, {"sensor": "V", "type": "bias", "value_mps": 3.0}, monitor=False).summary
        assert hyp["isolated"] is None


@pytest.mark.parametrize("backend, fault, name", [
    ("builtin", {"sensor": "q", "type": "bias", "value_deg_s": 2.0}, "sensor:q"),
    ("jsbsim", {"sensor": "alpha", "type": "stuck"}, "sensor:alpha"),
])
def test_gyro_and_vane_faults_are_isolated_as_sensors(backend, fault, name):
    s = _fly(backend, fault).summary
    assert s["isolated"] == name and s["isolation_time_s"] - 9.0 < 2.0
    assert s["actuator_isolated"] is None


def test_a_frozen_roll_gyro_is_reconstructed_by_the_model_aided_observer():
    """Without the observer the loop flew on the kinematic filter's late bias estimate: 100 deg/s RMS error and a
    roll oscillation; with it the reconstruction follows the true rate."""
    res = _fly("builtin", {"sensor": "p", "type": "stuck"}, duration=13.0)
    s = res.summary
    assert s["isolated"] == "sensor:p" and s["aborted"] is None
    assert s["sensor_diagnosis"]["reconstruction_rms"] < 2.0  # deg/s
    m = res.t > s["isolation_time_s"] + 1.0
    assert np.degrees(np.abs(res.x_true[m, 5]).max()) < 20.0  # no roll oscillation


@pytest.mark.parametrize("backend, fault", [
    ("jsbsim", {"actuator": "aileron_left", "type": "hardover"}),
])
def test_actuator_faults_stay_actuator_faults_with_the_monitor(backend, fault):
    """(Every surface and the throttle, both back-ends: benchmarks/sensor_faults.py.)"""
    on, off = _fly(backend, fault).summary, _fly(backend, fault, monitor=False).summary
    assert on["isolated"] == off["isolated"] == fault["actuator"]
    assert on["sensor_diagnosis"]["detected_at_s"] is None
    assert on["isolation_time_s"] == pytest.approx(off["isolation_time_s"], abs=0.3)


def test_fdi_toml_keeps_the_sensor_table(tmp_path):
    from uav_fdi.diagnosis.config import load_fdi_defaults, write_fdi_toml

    cfg = load_fdi_defaults("aerosonde")
    assert cfg.sensors is not None and cfg.sensor_monitor  # on: the aircraft is calibrated for it ([sensors])
    back = tmp_path / "aerosonde"
    back.mkdir()
    path = write_fdi_toml(cfg, back / "fdi.toml")
    import tomllib

    from uav_fdi.diagnosis.config import _sensor_settings

    again = _sensor_settings(tomllib.loads(path.read_text()), path, cfg.arm_after_s)
    for (k, a), b in zip(cfg.sensors.to_dict().items(), again.to_dict().values()):
        np.testing.assert_allclose(a, b, rtol=1e-5, err_msg=k)


def test_sensor_monitor_needs_its_table():
    import dataclasses

    from uav_fdi.diagnosis.config import load_fdi_defaults
    from uav_fdi.runtime.loop import fly

    cfg = dataclasses.replace(load_fdi_defaults("aerosonde"), sensors=None)
    sc = parse_scenario({"name": "s", "duration_s": 0.5, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                         "diagnosis": {"sensor_monitor": True}}, source="t")
    with pytest.raises(UserInputError, match=r"sensor_monitor = true needs the \[sensors\] table of fdi.toml"):
        fly(sc, write_log=False, diagnosis_config=cfg)


def test_batched_flights_with_the_monitor_equal_single_flights():
    from uav_fdi.runtime.batch import fly_batch
    from uav_fdi.runtime.loop import fly

    def sc(name, seed, faults=()):
        d = {"name": name, "duration_s": 10.0, "seed": seed, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
             "environment": {"sensor_noise": True, "turbulence": "light"}, "diagnosis": {"sensor_monitor": True}}
        if faults:
            d["fault"] = list(faults)
        return parse_scenario(d, source="t")
    scs = [sc("b", 2, [{"actuator": "rudder", "type": "bias", "t_s": 8.5, "value_deg": 4.0}]),
           sc("c", 3, [{"sensor": "q", "type": "bias", "t_s": 8.5, "value_deg_s": 3.0}])]
    batch = fly_batch(scs)
    for got, s in zip(batch, scs):
        ref = fly(s, write_log=False)
        np.testing.assert_allclose(got.x_used, ref.x_used, rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.u_hat, ref.u_hat, rtol=0, atol=1e-9)
        for k in ("isolated", "isolation_time_s", "sensor_diagnosis", "actuator_isolated"):
            assert got.summary[k] == ref.summary[k], k
    assert batch[0].summary["isolated"] == "rudder" and batch[1].summary["isolated"] == "sensor:q"
