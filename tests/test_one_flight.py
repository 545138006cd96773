"""The autopilot's float step for one flight (uav_fdi.control.one_flight) against its array code.

Both are fed the same measurements for thousands of steps, through reference steps (the prefilter and the
schedule's interpolation move), a turn (the turn offsets), and saturations (the anti-windup holds): every
output and every state agrees to rounding at every step.
"""

from __future__ import annotations

import numpy as np
import pytest

from uav_fdi.control.autopilot import Autopilot
from uav_fdi.control.measurement_filter import climb_rate, climb_terms, kinematic_terms, kinematics
from uav_fdi.runtime.sensors import NOISE_SIGMA


@pytest.fixture(scope="module")
def schedule():
    return Autopilot.from_trim_files("builtin")


def _pair(schedule):
    fast, ref = Autopilot(schedule.points, schedule.u_min, schedule.u_max, schedule.dt), \
        Autopilot(schedule.points, schedule.u_min, schedule.u_max, schedule.dt)
    ref.float_step = False
    for ap in (fast, ref):
        ap.reset(25.0, 100.0)
    return fast, ref


def _state(ap):
    return {"x_hat": ap.x_hat, "u": ap.u, "u_bar": ap.u_bar, "xi_lon": ap.xi_lon, "xi_lat": ap.xi_lat,
            "z": ap.filter.z, "hz": ap.filter.hz, "prefilter": ap.prefilter.state}


def test_float_step_equals_the_array_code_over_6000_steps(schedule):
    fast, ref = _pair(schedule)
    rng = np.random.default_rng(7)
    x = schedule.points[1].x0.copy()
    held = {"lon": 0, "lat": 0}
    for k in range(6000):
        if k == 500:
            for ap in (fast, ref):
                ap.set_reference(airspeed_mps=22.0, altitude_m=115.0, bank_rad=np.radians(20.0))
        if k == 3000:
            for ap in (fast, ref):
                ap.set_reference(airspeed_mps=28.5, altitude_m=90.0, bank_rad=np.radians(-10.0))
        # a wandering "aircraft" with sensor noise, and now and then far off (the commands saturate)
        x = x + rng.normal(0.0, 0.002, 9) * [1, 1, 20, 1, 1, 5, 5, 5, 100]
        y = x + NOISE_SIGMA * rng.standard_normal(9)
        if 4000 <= k < 4300:
            y[[2, 8]] += (8.0, 40.0)
        if 5000 <= k < 5200:
            y[0] += 1.0
        out_fast, out_ref = fast.update(y), ref.update(y)
        np.testing.assert_allclose(out_fast, out_ref, rtol=1e-12, atol=1e-12)
        for name, v in _state(fast).items():
            np.testing.assert_allclose(v, _state(ref)[name], rtol=1e-11, atol=1e-11, err_msg=f"{name} at step {k}")
        sat = ref.u_bar != ref.u
        held["lon"] += bool(sat[list(ref._lon_u)].any())
        held["lat"] += bool(sat[list(ref._lat_u)].any())
    assert held["lon"] > 50 and held["lat"] > 50, held  # both anti-windup holds were exercised
    assert out_fast is not fast.u_bar and isinstance(out_fast, np.ndarray)


def test_float_step_is_taken_only_where_it_applies(schedule, monkeypatch):
    import uav_fdi.control.autopilot as autopilot

    calls = []
    real = autopilot.filter_step
    monkeypatch.setattr(autopilot, "filter_step", lambda *a: calls.append(1) or real(*a))
    fast, ref = _pair(schedule)
    y = schedule.points[1].x0.copy()
    fast.update(y)
    ref.update(y)
    assert len(calls) == 1  # the reference autopilot took the array code
    fast.inertial_alpha = True
    fast.update(y)
    assert len(calls) == 1
    batch = Autopilot(schedule.points, schedule.u_min, schedule.u_max, schedule.dt)
    batch.reset(25.0, 100.0, n=3)
    batch.update(np.tile(y, (3, 1)))
    assert len(calls) == 1


def test_kinematic_terms_on_floats_equal_the_array_form():
    rng = np.random.default_rng(2)
    xs = rng.uniform(-0.6, 0.6, (500, 9))
    xs[:, 2] = rng.uniform(12.0, 35.0, 500)
    import math

    kin = kinematics(xs)
    hdot, grad = climb_rate(xs)
    for i in range(500):
        np.testing.assert_allclose(kinematic_terms(*xs[i, :8].tolist(), math), kin[i], rtol=1e-14, atol=1e-14)
        h, g = climb_terms(*xs[i, :5].tolist(), math)
        assert h == pytest.approx(hdot[i], rel=1e-14, abs=1e-14)
        np.testing.assert_allclose(g, grad[i], rtol=1e-14, atol=1e-14)


def test_float_step_with_another_height_filter_shares_no_stale_matrix(schedule):
    """The filter matrix is cached on the scheduled model; another height pole must get its own."""
    from uav_fdi.control.measurement_filter import MeasurementFilter

    first, _ = _pair(schedule)
    first.update(schedule.points[1].x0.copy())  # caches the default height filter's matrix on the shared model
    fast, ref = _pair(schedule)
    for ap in (fast, ref):
        ap.filter = MeasurementFilter(ap.dt, height_rad_s=1.0)
        ap.reset(25.0, 100.0)
    rng = np.random.default_rng(5)
    x = schedule.points[1].x0.copy()
    for k in range(500):
        y = x + NOISE_SIGMA * rng.standard_normal(9)
        y[8] -= 0.01 * k  # a climb: the height filter matters
        np.testing.assert_allclose(fast.update(y), ref.update(y), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(fast.filter.hz, ref.filter.hz, rtol=1e-11, atol=1e-11)
