"""The super-twisting (SOSM) estimator: the implicit step, the observer, the UAV residual bank.

Results beside the UIDFO's and the SMO's: docs/estimators.md (``python benchmarks/estimator_comparison.py``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import test_isolation_table as T
from uav_fdi.diagnosis.config import load_fdi_defaults
from uav_fdi.diagnosis.smo_residuals import _discrete_plant, dc_signatures_smo
from uav_fdi.diagnosis.sosm_residuals import SOSMResidualGenerator, dc_signatures_sosm, sosm_config
from uav_fdi.errors import UserInputError
from uav_fdi.linear.linearize import load_linear_model
from uav_fdi.observers.sliding_mode.super_twisting import DiscreteSuperTwisting, implicit_super_twisting, levant_gains


@pytest.fixture(scope="module")
def lm():
    return load_linear_model("trim/builtin_25mps_100m.json")


# ------------------------------------------------------------------ the implicit step


def test_implicit_step_solves_its_equation():
    """e + h k1 |e|^1/2 sign(e) + h^2 k2 sigma = p, with sigma = sign(e) off zero and |sigma| <= 1 at zero."""
    rng = np.random.default_rng(0)
    h, k1, k2 = 0.01, rng.uniform(0.5, 30.0, 4000), rng.uniform(0.5, 500.0, 4000)
    p = rng.normal(scale=10.0 ** rng.uniform(-7, 0, 4000))
    e, sigma = implicit_super_twisting(p, k1, k2, h)
    lhs = e + h * k1 * np.sqrt(np.abs(e)) * np.sign(e) + h * h * k2 * sigma
    np.testing.assert_allclose(lhs, p, rtol=1e-12, atol=1e-18)
    assert np.all(np.abs(sigma) <= 1.0)
    off = e != 0.0
    assert np.array_equal(sigma[off], np.sign(e[off]))
    assert np.all(np.abs(p[~off]) <= h * h * k2[~off])
    assert off.any() and (~off).any()


def test_levant_gains_and_bad_bound():
    assert levant_gains(100.0) == (15.0, 110.00000000000001)
    with pytest.raises(ValueError, match="derivative bound L must be positive"):
        levant_gains(np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="full column rank"):
        DiscreteSuperTwisting(np.zeros((3, 1)), 1.0, 0.01)


def test_observer_reconstructs_exactly_and_does_not_chatter():
    """A varying unknown input within the derivative bound: exact (to rounding) once sliding, which the
    implicit step reaches in finite time; the explicit Euler step of the same gains chatters."""
    h = 0.01
    M = np.array([[1.0, 0.0], [0.5, 1.0], [0.0, 2.0]])
    L = np.abs(M) @ np.array([1.0, 1.0]) + 0.1
    st = DiscreteSuperTwisting(M, L, h)
    x = np.zeros(3)
    st.reset(x0=x)
    errs, xs, t_slide = [], [], None
    for k in range(1, 1001):
        t0, t1 = (k - 1) * h, k * h
        # x' = M d with d = [sin t, 0.3 + 0.5 cos t]: exact increment of x over the step
        inc = M @ np.array([np.cos(t0) - np.cos(t1), 0.3 * h + 0.5 * (np.sin(t1) - np.sin(t0))])
        x = x + inc
        d_hat = st.step(x, np.zeros(3))
        d_mean = inc / h  # the step's mean of M d, which discrete sliding reconstructs
        err = np.abs(d_hat - np.linalg.pinv(M) @ d_mean).max()
        errs.append(err)
        if t_slide is None and np.all(st.e == 0.0):
            t_slide = t1
    errs = np.array(errs)
    assert t_slide is not None and t_slide < 1.0, t_slide
    assert errs[int(1.5 / h):].max() < 1e-9
    # the explicit step of the same gains: bounded but chattering, far above the implicit error
    k1, k2 = levant_gains(L)
    xh, z, x, worst = np.zeros(3), np.zeros(3), np.zeros(3), 0.0
    for k in range(1, 1001):
        t0, t1 = (k - 1) * h, k * h
        inc = M @ np.array([np.cos(t0) - np.cos(t1), 0.3 * h + 0.5 * (np.sin(t1) - np.sin(t0))])
        e = x - xh
        s = np.sign(e)
        xh = xh + h * (k1 * np.sqrt(np.abs(e)) * s + z)
        z = z + h * k2 * s
        x = x + inc
        if k * h > 1.5:
            worst = max(worst, np.abs(np.linalg.pinv(M) @ (z - inc / h)).max())
    assert worst > 1e3 * errs[int(1.5 / h):].max() and worst > 1e-3


# ------------------------------------------------------------------ the UAV bank


def test_interface_and_signatures(lm):
    gen = SOSMResidualGenerator(lm)
    u_hat, r = gen.step(lm.x0, lm.u0)
    assert u_hat.shape == r.shape == (6,) and np.abs(r).max() < 1e-12
    assert [list(g) for g in gen.groups] == [[0, 1, 3], [2, 4, 5]]
    G = dc_signatures_sosm(gen)
    for grp in gen.groups:  # exact decoupling within a group: the actuator is a column of M
        np.testing.assert_allclose(G[np.ix_(grp, grp)], np.eye(3), atol=1e-12)
    # the simulated steady residuals (exact discrete linear plant) reach the analytic signature: only the
    # residual low-pass is left after 8 s (e^-24 at 3 rad/s)
    np.testing.assert_allclose(dc_signatures_smo(gen, duration_s=8.0, amplitude=1e-2), G, rtol=0, atol=1e-9)


@pytest.mark.parametrize("j", range(6))
def test_linear_fault_reconstruction(lm, j):
    """A fault on actuator ``j`` (a ramp to a stuck value, within the servo rate) on the exact discrete linear
    plant, no noise: once sliding, the estimate is the truth through the prefilter and the residual low-pass,
    to rounding."""
    gen = SOSMResidualGenerator(lm)
    Phi, Gam = _discrete_plant(lm, gen.h)
    amp = -0.1 if j == 0 else math.radians(4.0)
    x = np.zeros(9)
    du_prev = np.zeros(6)
    est, truth = [], []
    a, b = gen._lp_a[j], gen._pre_a
    pre = lp = 0.0
    for k in range(400):
        _, r = gen.step(lm.x0 + x, lm.u0)  # expected: the trim; true: du_prev over the interval just ended
        est.append(gen.u_hat[j] - lm.u0[j])
        pre = b * pre + (1 - b) * du_prev[j]  # the prefilter, then the residual low-pass
        lp = a * lp + (1 - a) * pre
        truth.append(lp)
        du = np.zeros(6)
        du[j] = amp * min(1.0, max(0.0, (k - 100) / 10.0))
        x = Phi @ x + Gam @ du
        du_prev = du
    est, truth = np.array(est), np.array(truth)
    assert np.abs(est[:100]).max() < 1e-12  # healthy: nothing reconstructed
    err = np.abs(est - truth) / abs(amp)
    assert err[110:].max() < 0.05  # within 5 % while the ramp runs and the sliding is re-established
    assert err[200:].max() < 1e-9, err[200:].max()  # 1 s after the onset: exact


def test_batch_equals_single_flights(lm):
    """Three flights in one batch, against three one-flight banks, over 2000 random steps with a correction."""
    rng = np.random.default_rng(3)
    n, steps = 3, 2000
    batch = SOSMResidualGenerator(lm)
    batch.reset(n=n)
    singles = [SOSMResidualGenerator(lm) for _ in range(n)]
    y = lm.x0 + rng.normal(scale=1e-3, size=(steps, n, 9)).cumsum(axis=0) * 0.1
    u = lm.u0 + rng.normal(scale=1e-2, size=(steps, n, 6))
    for k in range(steps):
        if k == 1000:
            batch.correct(3, [1])
            singles[1].correct(3)
        ub, rb = batch.step(y[k], u[k])
        for i, g in enumerate(singles):
            us, rs = g.step(y[k, i], u[k, i])
            np.testing.assert_allclose(ub[i], us, rtol=0, atol=1e-12)
            np.testing.assert_allclose(rb[i], rs, rtol=0, atol=1e-12)
    one = batch.flight(2)
    np.testing.assert_allclose(one.step(y[-1, 2], u[-1, 2])[1], singles[2].step(y[-1, 2], u[-1, 2])[1], atol=1e-12)


def test_measurement_noise_is_the_flights_default():
    from uav_fdi.diagnosis.sosm_residuals import DEFAULT_MEASUREMENT_SIGMA
    from uav_fdi.runtime.sensors import NOISE_SIGMA

    np.testing.assert_allclose(DEFAULT_MEASUREMENT_SIGMA, NOISE_SIGMA, rtol=1e-15)


def test_rounding_is_not_amplified(lm):
    """A 1e-13 perturbation of a noisy measured flight moves the estimates by no more than 1e-11: the gain floor
    keeps the prefiltered noise inside the discrete sliding set (below it the relay amplified rounding to 1e-4)."""
    rng = np.random.default_rng(7)
    from uav_fdi.diagnosis.sosm_residuals import DEFAULT_MEASUREMENT_SIGMA

    y = lm.x0 + rng.normal(size=(1500, 9)) * np.asarray(DEFAULT_MEASUREMENT_SIGMA)
    u = lm.u0 + np.zeros((1500, 6))
    outs = []
    for pert in (0.0, 1e-13):
        g = SOSMResidualGenerator(lm)
        dy = pert * rng.standard_normal(y.shape)
        outs.append(np.array([g.step(y[k] + dy[k], u[k])[0].copy() for k in range(len(y))]))
    assert np.abs(outs[0] - outs[1]).max() < 1e-11


def test_missing_thresholds_name_the_table():
    cfg = dataclasses.replace(load_fdi_defaults("aerosonde"), sosm_sigma=None)
    with pytest.raises(UserInputError, match=r"no \[sosm\] thresholds"):
        sosm_config(cfg)


# ------------------------------------------------------------------ nonlinear flights


@pytest.mark.parametrize("backend", T.BACKENDS)
def test_nonlinear_stuck_faults_isolated(backend):
    """The isolation-table stuck_at cases of a mirrored pair, with the committed [sosm] thresholds: isolated to
    the right surface within 1 s of departure, no false alarm, estimate within 0.5 deg on the built-in back-end.

    On JSBSim the rotational gusts are not among the decoupled directions, and every estimator's error is
    larger there (docs/estimators.md: about 1.4 deg RMS on the aileron cells for UIDFO, SMO and SOSM alike), so
    the bound is 2 deg."""
    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import parse_scenario

    for actuator in ("aileron_left", "elevator_right"):
        faults, cmds = T.isolation_case(actuator, "stuck_at")
        sc = parse_scenario(T.scenario_dict(f"sosm-{actuator}", faults, cmds, diagnosis={"estimator": "sosm"}))
        s = fly(sc, backend, write_log=False).summary
        assert s["isolated"] == actuator, (backend, actuator, s["isolated"])
        assert s["isolation_time_s"] - s["departure_time_s"] < 1.0
        assert s["false_alarms"] == 0
        assert s["estimation_rmse_deg"][actuator] < (0.5 if backend == "builtin" else 2.0), s["estimation_rmse_deg"]


def test_campaign_batch_equals_single_flights():
    """``estimator = "sosm"`` is flown batched (one vectorised group) and gives what ``fly`` gives."""
    from uav_fdi.runtime.batch import batch_groups, fly_batch
    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import parse_scenario

    faults = [{"actuator": "aileron_right", "type": "stuck_at", "t_s": 9.0, "value_deg": 6.0}]
    scs = [parse_scenario(T.scenario_dict(f"b{k}", faults if k else (), duration=11.0, seed=k,
                                          diagnosis={"estimator": "sosm"})) for k in range(2)]
    assert batch_groups(scs) == [[0, 1]]
    for rb, sc in zip(fly_batch(scs), scs):
        rs = fly(sc, "builtin", write_log=False)
        np.testing.assert_allclose(rb.u_hat, rs.u_hat, rtol=0, atol=1e-9)
        np.testing.assert_allclose(rb.residual, rs.residual, rtol=0, atol=1e-9)
        assert rb.summary["isolated"] == rs.summary["isolated"]
    assert rs.summary["isolated"] == "aileron_right"
