"""The two back-ends agree: trims, A and B, named modes, and the nonlinear-vs-linear doublet."""

import math

import numpy as np
import pytest
import scipy.linalg

from uav_fdi.linear.linearize import trim_and_linearize
from uav_fdi.linear.modes import named_modes
from uav_fdi.linear.trim import make_backend

SPEEDS = [20.0, 25.0, 30.0]


@pytest.fixture(scope="module")
def pairs():
    return {v: {b: trim_and_linearize(b, v, 100.0) for b in ("builtin", "jsbsim")} for v in SPEEDS}


@pytest.mark.parametrize("v", SPEEDS)
def test_trims_agree(pairs, v):
    b, j = pairs[v]["builtin"].trim, pairs[v]["jsbsim"].trim
    assert j.max_residual < 1e-6 and b.max_residual < 1e-6
    assert abs(math.degrees(b.x[3] - j.x[3])) < 0.1  # alpha
    assert abs(b.u[0] - j.u[0]) < 0.02  # throttle, 2 % of full scale
    assert abs(math.degrees(b.u[3] - j.u[3])) < 0.2  # elevator
    assert abs(math.degrees(b.u[4] - j.u[4])) < 0.2


@pytest.mark.parametrize("v", SPEEDS)
def test_linear_models_agree(pairs, v):
    b, j = pairs[v]["builtin"], pairs[v]["jsbsim"]
    for M1, M2 in ((b.A, j.A), (b.B, j.B)):
        assert np.linalg.norm(M1 - M2) / np.linalg.norm(M1) < 0.05
    mb, mj = named_modes(b.A), named_modes(j.A)
    for name in ("short_period", "phugoid", "roll", "dutch_roll", "spiral"):
        eb = complex(*mb[name]["eigenvalues"][0])
        ej = complex(*mj[name]["eigenvalues"][0])
        assert abs(eb - ej) <= 0.05 * abs(eb), name


def test_jsbsim_turn_trim_agrees_with_builtin():
    b = trim_and_linearize("builtin", 25.0, 100.0, math.radians(20.0)).trim
    j = trim_and_linearize("jsbsim", 25.0, 100.0, math.radians(20.0)).trim
    np.testing.assert_allclose(j.x, b.x, atol=1e-3)
    np.testing.assert_allclose(j.u, b.u, atol=1e-3)
    assert j.psi_dot_rad_s == pytest.approx(b.psi_dot_rad_s, rel=1e-3)


def _doublet(t, t0=0.2, width=0.5, amp=math.radians(1.0)):
    return np.where((t >= t0) & (t < t0 + width), amp, np.where((t >= t0 + width) & (t < t0 + 2 * width), -amp, 0.0))


@pytest.mark.parametrize("backend", ["builtin", "jsbsim"])
def test_elevator_doublet_nonlinear_matches_linear(pairs, backend):
    """Both elevators +-1 deg doublet from trim at 25 m/s, 2 s, 100 Hz.

    The linear model is driven by the *true* actuator positions of the
    nonlinear run (A and B exclude actuator dynamics) and discretised exactly
    with a first-order hold on them.  Tolerance: 5 % of each state's peak
    deviation plus a floor (1e-4 rad, 1e-3 m/s, 1e-2 m).  What remains is the
    quadratic part of a 1-deg response plus, for JSBSim, its own integrator
    and actuator discretisation.
    """
    lm = pairs[25.0][backend]
    rate = 100.0
    p = make_backend(backend, rate_hz=rate)
    p.reset(lm.x0, lm.u0)
    n = int(2.0 * rate)
    t = np.arange(n + 1) / rate
    xs, us = [p.state()], [p.actuator_positions()]
    for k in range(n):
        cmd = lm.u0.copy()
        cmd[3:5] += _doublet(t[k + 1])
        p.set_commands(cmd)
        p.step()
        xs.append(p.state())
        us.append(p.actuator_positions())
    dx_nl = np.array(xs) - lm.x0
    du = np.array(us) - lm.u0
    h = 1.0 / rate
    M = np.zeros((21, 21))
    M[:9, :9], M[:9, 9:15] = lm.A * h, lm.B * h
    M[9:15, 15:21] = np.eye(6)
    E = scipy.linalg.expm(M)
    Phi, G1, G2 = E[:9, :9], E[:9, 9:15], E[:9, 15:21]
    dx = np.zeros((n + 1, 9))
    for k in range(n):
        dx[k + 1] = Phi @ dx[k] + (G1 - G2) @ du[k] + G2 @ du[k + 1]
    floor = np.array([1e-4, 1e-4, 1e-3, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-2])
    tol = 0.05 * np.abs(dx_nl).max(axis=0) + floor
    err = np.abs(dx - dx_nl).max(axis=0)
    assert np.all(err < tol), dict(zip(lm.state_names, np.round(err / tol, 3)))
    assert np.abs(dx_nl[:, 6]).max() > math.radians(1.0)  # the doublet really excites q
