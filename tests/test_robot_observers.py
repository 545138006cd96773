"""Detection, NN, super-twisting SOSM and NSOSM observers on small synthetic systems.

Targets: notes ``uidfo-and-robot-observers.md`` §5.2 items 2-5.  The closed-loop PUMA560
targets (NSOSM = SOSM bit for bit on phi1, NSOSM below NN on phi2) are in
``tests/test_reproduce_cli.py``.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from uav_fdi.observers.robot.fault_observers import (DetectionObserver, NNObserver, NSOSMObserver,
                                               SuperTwistingObserver, detection_threshold, sosm_gain_condition,
                                               sosm_lyapunov, sosm_max_rate)


def _plant(x, f, w, dt):
    """x' = f + w, explicit Euler (the loop's own plant step)."""
    return x + dt * (f + w)


# ---- detection (§5.2 item 2) -------------------------------------------------------------
def test_threshold_formula():
    t = np.array([0.0, 0.1, 1.0, 100.0])
    assert_allclose(detection_threshold(t, [2.0, 1.0, 0.5], 10.0),
                    np.array([2.0, 1.0, 0.5]) * (1 - np.exp(-10 * t))[:, None] / 10, rtol=1e-15)
    assert_allclose(detection_threshold(100.0, 2.0, 10.0), 0.2, rtol=1e-15)
    d = DetectionObserver(np.zeros(3), lam=[10.0, 5.0, 20.0], eta_bar=[1.0, 2.0, 3.0], dt=1e-3)
    assert_allclose(d.threshold(0.3), np.array([1, 2, 3]) * (1 - np.exp(-np.array([10, 5, 20]) * 0.3))
                    / np.array([10, 5, 20]), rtol=1e-15)


def test_no_false_alarm_under_the_bound_and_the_bound_is_tight():
    dt, n_steps, eta_bar = 1e-4, 22000, np.array([0.5, 1.0, 2.0])
    rng = np.random.default_rng(7)
    w, ph = rng.uniform(0.5, 5.0, 3), rng.uniform(0, 2 * np.pi, 3)
    # three systems: bounded eta; eta constant just under the bound; the same, then a fault.  (At the
    # bound itself the sampled residual exceeds the continuous x_bar by the factor
    # lambda dt / (1 - exp(-lambda dt)) ~ 1 + lambda dt / 2 = 1.0005: the theorem is continuous-time.)
    x = np.zeros((3, 3))
    det = DetectionObserver(x, lam=10.0, eta_bar=eta_bar, dt=dt)
    worst = np.zeros(3)
    for k in range(n_steps):
        t = k * dt
        f = np.array([np.sin(3 * t), 2 * np.cos(t), t])
        eta = np.stack([0.999 * eta_bar * np.sin(w * t + ph), 0.998 * eta_bar, 0.998 * eta_bar])
        eta[2] += 3.0 * eta_bar * (t >= 2.0)               # fault at 2 s in system 3
        det.update(x, f[None])
        worst = np.maximum(worst, np.abs(det.residual[1]) / np.maximum(det.threshold(), 1e-300))
        x = _plant(x, f[None], eta, dt)
    assert not det.detected[0] and not det.detected[1]
    # the bound is reached: with eta = eta_bar the residual runs along x_bar (discretisation only)
    assert 0.997 < worst.max() < 1.0
    assert det.detected[2] and 2.0 <= det.detection_time[2] < 2.01


# ---- NN observer (§5.2 item 3) -----------------------------------------------------------
def test_zero_output_weights_give_zero_estimate_and_the_detection_observer():
    dt = 1e-3
    x = np.array([0.1, -0.2, 0.3])
    nn = NNObserver(x, lam=10.0, dt=dt, n_inputs=9, seed=3)
    det = DetectionObserver(x, lam=10.0, eta_bar=1.0, dt=dt)
    for k in range(2000):
        t = k * dt
        f = np.array([np.sin(t), np.cos(2 * t), 0.5])
        xbar = np.r_[x, x, f]
        N = nn.update(x, f, xbar)
        det.update(x, f)
        assert not N.any()
        x = _plant(x, f, np.array([0.3, -0.1, 0.2]), dt)
    assert_array_equal(nn.xhat, det.xhat)                       # (11) with N = 0 is (8)
    assert not nn.net.W.any()
    nn.enable()
    assert not nn.estimate(np.ones(9)).any()                     # W(0) = 0: N = 0 at switch-on


def test_nn_sign_convention_and_bounded_learning():
    """Scalar example: x' = d with d = 2 unknown; (19) must drive N toward d (x_tilde = x - x_hat)."""
    dt, d = 2e-3, 2.0
    x = np.zeros(1)
    nn = NNObserver(x, lam=10.0, dt=dt, n_inputs=1, n_hidden=5, seed=1)
    nn.enable()
    errs = []
    for k in range(20000):
        N = nn.update(x, np.zeros(1), np.ones(1))
        errs.append(abs(d - N[0]))
        x = _plant(x, np.zeros(1), d, dt)
    assert errs[0] == d
    assert errs[-1] < 0.1 * d                                     # learnt, with the right sign
    assert np.all(np.diff(errs[:2500]) <= 1e-12)                  # monotone approach at first
    assert np.isfinite(nn.net.W).all() and np.abs(nn.net.W).max() < 10


# ---- super-twisting SOSM (§5.2 item 4) ---------------------------------------------------
def test_gain_condition_and_admissible_rate():
    assert_allclose(sosm_max_rate(4.0, 4.0), 4 * (np.sqrt(3) - 1), rtol=1e-14)
    for k1, k2, delta in [(4, 4, 2.9), (4, 4, 2.95), (2, 3, 1.0), (2, 1, 1.0), (10, 5, 4.5)]:
        _, c, _ = sosm_lyapunov(k1, k2, delta)
        assert sosm_gain_condition(k1, k2, delta) == (c > 0), (k1, k2, delta, c)


@pytest.mark.parametrize("e0,amp", [(1.0, 1.5), (-0.5, 2.5), (2.0, 0.0)])
def test_sosm_converges_in_finite_time_within_the_lyapunov_bound(e0, amp):
    k1 = k2 = 4.0
    dt, w_rate = 1e-4, 1.0
    delta = amp * w_rate                                          # |d/dt (amp sin t)| <= amp
    assert sosm_gain_condition(k1, k2, delta)
    _, _, T = sosm_lyapunov(k1, k2, max(delta, 1e-9))
    w = lambda t: amp * np.sin(w_rate * t) + 0.7                 # noqa: E731 - the unknown input
    x = np.zeros(1)
    st = SuperTwistingObserver(x - e0, k1, k2, dt)               # x_tilde(0) = e0, xi(0) = w(0)
    bound = T(e0, w(0.0))           # 2 L(0)^{1/2} / c: hundreds of seconds, the bound is conservative
    t_conv, k, t = None, 0, 0.0
    while t_conv is None or t < t_conv + 1.0:   # run to one second past convergence
        t = k * dt
        st.update(x, np.zeros(1))
        if t_conv is None and abs(st.residual[0]) < 1e-4:
            t_conv = t
        x = _plant(x, np.zeros(1), w(t), dt)
        k += 1
        assert t < 10.0, "no convergence within 10 s"
    assert t_conv <= bound, (t_conv, bound)
    assert np.all(np.abs(st.residual) < 1e-4)  # and it stays (second-order sliding, |x_tilde| ~ dt^2)
    # equivalent injection k2 int sign(x_tilde) -> eta + gamma phi
    assert abs(st.estimate()[0] - w(t)) < 0.01


# ---- NSOSM (§5.2 item 5) -----------------------------------------------------------------
def _run_pair(w, latch, steps=6000, dt=1e-3):
    x = np.zeros((2, 3))                                          # batch of two systems
    st = SuperTwistingObserver(x, 4.0, 4.0, dt)
    ns = NSOSMObserver(x, 4.0, 4.0, dt, lam=10.0, n_inputs=3, omega=0.1, seed=5, latch=latch)
    ns.enable()
    est_st, est_ns, truth = [], [], []
    for k in range(steps):
        t = k * dt
        est_st.append(st.update(x, np.zeros_like(x)))
        est_ns.append(ns.update(x, np.zeros_like(x), np.ones_like(x)))   # network input: a constant
        wt = w(t, x)
        truth.append(wt)
        x = _plant(x, np.zeros_like(x), wt, dt)
    return np.array(est_st), np.array(est_ns), np.array(truth), ns


@pytest.mark.parametrize("latch", [False, True])
def test_nsosm_is_sosm_bit_for_bit_while_sliding_is_never_broken(latch):
    w = lambda t, x: np.array([[0.5, 1.0, -1.0], [2.0, 0.0, 0.3]]) * np.sin(t)  # noqa: E731, |rate| <= 2
    est_st, est_ns, _, ns = _run_pair(w, latch)
    assert not ns.ever_switched.any()
    assert_array_equal(est_st, est_ns)


def test_nsosm_switches_and_beats_sosm_when_the_bound_is_exceeded():
    # member 0 within the bound, member 1 a step of 20 in joint 1 at 0.5 s (rate unbounded);
    # the latched switch (the reproduction's reading of eq. 51)
    w = lambda t, x: np.array([[0.5 * np.sin(t), 0, 0], [20.0 * (t >= 0.5) + 0.5 * np.sin(t), 0, 0]])  # noqa: E731
    est_st, est_ns, truth, ns = _run_pair(w, True)
    assert ns.ever_switched.tolist() == [False, True]
    assert_array_equal(est_st[:, 0], est_ns[:, 0])
    e_st = np.sqrt(np.mean((est_st[:, 1, 0] - truth[:, 1, 0]) ** 2))
    e_ns = np.sqrt(np.mean((est_ns[:, 1, 0] - truth[:, 1, 0]) ** 2))
    assert e_ns < e_st


def test_batch_axis_equals_single_runs():
    dt = 1e-3
    xs = np.array([[0.1, 0.2, 0.3], [-0.3, 0.0, 0.5]])
    one = [SuperTwistingObserver(xs[i], 4.0, 4.0, dt) for i in range(2)]
    both = SuperTwistingObserver(xs, 4.0, 4.0, dt)
    nn1 = [NNObserver(xs[i], 10.0, dt, n_inputs=3, seed=2) for i in range(2)]
    nnb = NNObserver(xs, 10.0, dt, n_inputs=3, seed=2)
    for o in nn1:
        o.enable()
    nnb.enable()
    x = xs.copy()
    for k in range(500):
        f = np.sin(k * dt) * np.ones_like(x)
        b = both.update(x, f)
        nb = nnb.update(x, f, x)
        for i in range(2):
            assert_array_equal(one[i].update(x[i], f[i]), b[i])
            assert_allclose(nn1[i].update(x[i], f[i], x[i]), nb[i], rtol=1e-12, atol=1e-15)
        x = _plant(x, f, np.array([[1.0, 0, 0], [0, 2.0, 0]]), dt)
