"""The one-aircraft float model (uav_fdi.dynamics.one_aircraft) against the vectorised numpy model."""

from __future__ import annotations

import numpy as np
import pytest

from uav_fdi.aircraft.params import load_aircraft
from uav_fdi.dynamics.aero import AeroModel
from uav_fdi.dynamics.builtin import BuiltinBackend, body_derivatives
from uav_fdi.dynamics.one_aircraft import OneAircraft
from uav_fdi.linear.trim import trim

AC = load_aircraft("aerosonde")


def _random_states(rng, n):
    s = np.zeros((n, 12))
    s[:, 0:3] = rng.uniform(-1.2, 1.2, (n, 3))  # phi, theta, psi
    s[:, 3] = rng.uniform(8.0, 40.0, n)
    s[:, 4:6] = rng.uniform(-8.0, 8.0, (n, 2))  # large sideslip and angles of attack: the stall blend too
    s[:, 6:9] = rng.uniform(-3.0, 3.0, (n, 3))
    s[:, 9:12] = rng.uniform(-500.0, 500.0, (n, 3))
    s[:, 11] = -rng.uniform(0.0, 3000.0, n)
    return s


def test_derivatives_and_forces_equal_the_vectorised_model():
    rng = np.random.default_rng(3)
    one, aero = OneAircraft(AC), AeroModel(AC)
    s = _random_states(rng, 2000)
    delta = np.clip(rng.uniform(-0.6, 1.0, (2000, 6)), AC.u_min, AC.u_max)
    wind = rng.normal(0.0, 3.0, (2000, 3))
    ref = body_derivatives(s, delta, AC, aero, wind)
    got = np.array([one.derivatives(s[i].tolist(), delta[i].tolist(), wind[i].tolist()) for i in range(2000)])
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
    V, alpha, beta = np.array([one.air_data(s[i].tolist(), wind[i].tolist()) for i in range(2000)]).T
    F, M = aero.forces_moments(V, alpha, beta, s[:, 6:9], delta, one.density(-s[:, 11]))
    fm = [one.forces_moments(V[i], alpha[i], beta[i], *s[i, 6:9], delta[i].tolist(), one.density(-s[i, 11]))
          for i in range(2000)]
    np.testing.assert_allclose(np.array([f for f, _ in fm]), F, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(np.array([m for _, m in fm]), M, rtol=1e-12, atol=1e-9)


def test_force_x_is_the_body_x_force_of_forces_moments():
    """The parity's shortcut computes exactly (bit for bit) the first entry of the whole force."""
    rng = np.random.default_rng(5)
    one = OneAircraft(AC)
    s = _random_states(rng, 2000)
    delta = np.clip(rng.uniform(-0.6, 1.0, (2000, 6)), AC.u_min, AC.u_max)
    for i in range(2000):
        V, alpha, beta = one.air_data(s[i].tolist(), [0.0, 0.0, 0.0])
        rho = one.density(-s[i, 11])
        d = delta[i].tolist()
        assert one.force_x(V, alpha, s[i, 7], d, rho) == one.forces_moments(V, alpha, beta, *s[i, 6:9], d, rho)[0][0]


def test_one_aircraft_backend_flies_what_the_batch_flies():
    """1000 steps of random commands and gusts: the float path (n = 1) and the numpy path stay together."""
    rng = np.random.default_rng(11)
    fast, ref = BuiltinBackend(n=1), BuiltinBackend(n=2)  # n = 2: the vectorised numpy path
    assert fast._one is not None and ref._one is None
    tp = trim(fast, 25.0, 100.0, 0.0)
    fast.reset(tp.x, tp.u)
    ref.reset(np.tile(tp.x, (2, 1)), np.tile(tp.u, (2, 1)))
    for _ in range(1000):
        u = tp.u + rng.normal(0.0, 0.03, 6)
        w = rng.normal(0.0, 1.0, 3)
        fast.set_commands(u), fast.set_wind_body(w)
        ref.set_commands(np.tile(u, (2, 1))), ref.set_wind_body(np.tile(w, (2, 1)))
        np.testing.assert_allclose(fast.state(), ref.state()[0], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(fast.specific_force(), ref.specific_force()[0], rtol=1e-10, atol=1e-10)
        np.testing.assert_array_equal(fast.actuator_positions(), ref.actuator_positions()[0])
        fast.step(), ref.step()
    assert fast.time_s == pytest.approx(ref.time_s)
