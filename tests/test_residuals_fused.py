"""The residual generator's one-product step against its per-observer code.

The fused product must compute what the two observers and the two H filters compute one by one, over
thousands of steps, for one flight and for a batch, with and without a correction (an estimate fed to the
other observer), and a flight taken out of a batch after fused steps must go on as that flight of the batch.
"""

from __future__ import annotations

import numpy as np
import pytest

from uav_fdi.control.autopilot import TRIM_DIR
from uav_fdi.diagnosis.residuals import ResidualGenerator
from uav_fdi.linear.linearize import load_linear_model


@pytest.fixture(scope="module")
def lm():
    return load_linear_model(TRIM_DIR / "jsbsim_25mps_100m.json")


def _pair(lm, n=None):
    fused, ref = ResidualGenerator(lm), ResidualGenerator(lm)
    ref.fused = False
    for g in (fused, ref):
        g.reset(n)
    return fused, ref


def _inputs(lm, rng, shape=()):
    return (lm.x0 + rng.normal(0.0, 0.02, shape + (9,)) * [1, 1, 20, 1, 1, 5, 5, 5, 50],
            lm.u0 + rng.normal(0.0, 0.03, shape + (6,)))


def test_fused_step_equals_the_observers_one_by_one(lm):
    fused, ref = _pair(lm)
    rng = np.random.default_rng(4)
    calls = {"fused": 0}
    real = fused._fused_step
    fused._fused_step = lambda *a: calls.__setitem__("fused", calls["fused"] + 1) or real(*a)
    for k in range(6000):
        if k == 2000:  # elevator_left's estimate is fed to the other observer
            fused.correct(4), ref.correct(4)
        if k == 3000:  # correction off again (as Diagnosis.hold does)
            fused.corrected[:] = False
            ref.corrected[:] = False
        y, u = _inputs(lm, rng)
        (ua, ra), (ub, rb) = fused.step(y, u), ref.step(y, u)
        np.testing.assert_allclose(ua, ub, rtol=1e-12, atol=1e-12, err_msg=f"u_hat at {k}")
        np.testing.assert_allclose(ra, rb, rtol=1e-12, atol=1e-12, err_msg=f"r at {k}")
    assert calls["fused"] == 6000 - 1  # every step but the first
    for oa, ob in zip(fused.observers, ref.observers):
        np.testing.assert_allclose(oa.z, ob.z, rtol=1e-12, atol=1e-12)
    fused._sync_observers()
    for oa, ob in zip(fused.observers, ref.observers):
        np.testing.assert_array_equal(oa._u_prev, ob._u_prev)


def test_fused_batch_and_a_flight_taken_out_of_it(lm):
    fused, ref = _pair(lm, n=4)
    rng = np.random.default_rng(9)
    for k in range(1500):
        if k == 500:
            fused.correct(1, flights=[2]), ref.correct(1, flights=[2])  # one flight corrects
        y, u = _inputs(lm, rng, (4,))
        (ua, ra), (ub, rb) = fused.step(y, u), ref.step(y, u)
        np.testing.assert_allclose(ra, rb, rtol=1e-12, atol=1e-12, err_msg=f"r at {k}")
    fused, ref = _pair(lm, n=3)
    for k in range(300):
        y, u = _inputs(lm, rng, (3,))
        fused.step(y, u), ref.step(y, u)
    one = fused.flight(1)  # after fused steps: the observers' own previous inputs are brought up to date
    one.fused = False
    for k in range(300):
        y, u = _inputs(lm, rng, (3,))
        _, rb = ref.step(y, u)
        _, r1 = one.step(y[1], u[1])
        np.testing.assert_allclose(r1, rb[1], rtol=1e-12, atol=1e-12, err_msg=f"r at {k}")


def test_fused_matrix_is_zero_at_the_trim(lm):
    g = ResidualGenerator(lm)
    for _ in range(50):
        u_hat, r = g.step(lm.x0, lm.u0)
    np.testing.assert_allclose(r, 0.0, atol=1e-12)
    np.testing.assert_allclose(u_hat, lm.u0, atol=1e-12)
    rows, cols = g._fused.shape
    z = sum(o.Phi.shape[0] for o in g.observers)
    x = sum(f.Phi.shape[0] for f in g.h_filters)
    assert (rows, cols) == (12 + z + x, z + x + 2 * 9 + 3 * 6)
