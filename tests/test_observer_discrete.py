"""Discrete UIDFO: exact hold discretisation, class/function equivalence, accuracy."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from models import committed_model

from uav_fdi.errors import ArgumentError, UserInputError
from uav_fdi.observers import (DiscreteUIDFO, aerosonde_like_linear_model, design_two_observers,
                               design_uidfo, hold_matrices, run_discrete_uidfo)

OBS1, OBS2 = [0, 1, 3], [2, 4, 5]
D2 = np.deg2rad(2.0)


@pytest.fixture(scope="module", params=["ours", "noise-study"])
def aircraft(request):
    """Our committed trim (built-in, 25 m/s) and the noise study's printed model."""
    A, B = committed_model() if request.param == "ours" else aerosonde_like_linear_model()
    return A, B, design_two_observers(A, B, bandwidth_rad_s=1000.0)


def simulate_held(A, B, U, h):
    """Exact plant response to inputs held over each interval (digital commands)."""
    Phi, G0, _ = hold_matrices(A, B, h)
    X = np.zeros((U.shape[0], A.shape[0]))
    for k in range(1, U.shape[0]):
        X[k] = Phi @ X[k - 1] + G0 @ U[k - 1]
    return X


def test_hold_matrices_match_scalar_closed_form():
    a, b, h = -3.0, 2.0, 0.2
    Phi, G0, G1 = hold_matrices([[a]], [[b]], h)
    e = np.exp(a * h)
    assert_allclose(Phi[0, 0], e, rtol=1e-14)
    assert_allclose(G0[0, 0], (e - 1) / a * b, rtol=1e-13)
    assert_allclose(G1[0, 0], (e - 1 - a * h) / (a * a * h) * b, rtol=1e-12)


def test_class_step_equals_array_function_over_thousands_of_steps(aircraft):
    A, B, two = aircraft
    rng = np.random.default_rng(11)
    K = 3000
    Y = np.cumsum(rng.standard_normal((K, 9)), axis=0) * 1e-3
    U = rng.standard_normal((K, 3)) * 0.01
    for y_hold in ("foh", "zoh"):
        for u_hold in ("zoh", "foh"):
            for output in ("midpoint", "end"):
                d = two.observers[0]
                obs = DiscreteUIDFO(d, 100.0, y_hold=y_hold, u_hold=u_hold, output=output)
                seq = np.array([obs.step(Y[k], U[k]) for k in range(K)])
                arr = run_discrete_uidfo(d, Y, U, y_hold=y_hold, u_hold=u_hold, output=output)
                scale = np.abs(arr).max()
                assert np.abs(seq - arr).max() <= 1e-10 * scale, (y_hold, u_hold, output)
    obs.reset()
    assert obs.z is None


@pytest.mark.parametrize("rate_hz", [1.0, 10.0, 100.0, 1e4])
def test_stable_at_any_rate(aircraft, rate_hz):
    _, _, two = aircraft
    d = two.observers[1]
    obs = DiscreteUIDFO(d, rate_hz)
    lam = np.linalg.eigvals(obs.Phi)
    assert np.max(np.abs(lam)) < 1.0
    cont = d.error_eigenvalues
    assert_allclose(np.sort(np.abs(lam)), np.sort(np.abs(np.exp(cont / rate_hz))), atol=1e-12)


def doublet(t, t0, width, amp):
    return amp * (((t >= t0) & (t < t0 + width)).astype(float)
                  - ((t >= t0 + width) & (t < t0 + 2 * width)).astype(float))


def test_foh_within_one_degree_through_doublets_while_zoh_on_y_fails(aircraft):
    A, B, two = aircraft
    h = 0.01
    t = np.arange(0.0, 11.0, h)
    U = np.zeros((t.size, 6))
    for col, t0 in ((1, 0.5), (3, 2.0), (2, 3.5), (4, 5.0), (5, 6.5)):
        U[:, col] = doublet(t, t0, 0.5, D2)
    U[:, 3] += doublet(t, 8.0, 0.5, D2)        # both elevators together
    U[:, 4] += doublet(t, 8.0, 0.5, D2)
    U[:, 1] += doublet(t, 9.5, 0.5, D2)        # antisymmetric ailerons
    U[:, 2] -= doublet(t, 9.5, 0.5, D2)
    X = simulate_held(A, B, U, h)
    U_last = np.vstack([np.zeros(6), U[:-1]])   # input held over the interval ending at t_k
    worst = {}
    for y_hold in ("foh", "zoh"):
        errs = []
        for k, d in enumerate(two.observers):
            est, known = two.groups[k], two.groups[1 - k]
            Dh = run_discrete_uidfo(d, X, U_last[:, known], y_hold=y_hold)
            errs.append(np.abs(Dh - U_last[:, est])[1:].max(axis=0))
        worst[y_hold] = np.concatenate(errs)
    surfaces = [1, 2, 3, 4, 5]               # positions in [thr, ar, er, al, el, rud]
    assert np.rad2deg(worst["foh"][surfaces]).max() < 1.0
    assert worst["foh"][0] < 0.01            # throttle (fraction) within 1 %
    assert np.rad2deg(worst["zoh"][surfaces]).min() > 3.0
    # end-of-interval output with held y: the differentiator trap (tens of degrees)
    Dz = run_discrete_uidfo(two.observers[0], X, U_last[:, OBS2], y_hold="zoh", output="end")
    assert np.rad2deg(np.abs(Dz - U_last[:, OBS1])[:, 1:].max()) > 20.0


def smooth_inputs(t):
    U = np.zeros((t.size, 6))
    U[:, 0] = 0.05 + 0.02 * np.sin(1.0 * t)              # throttle (fraction)
    U[:, 1] = D2 * np.sin(3.0 * t)
    U[:, 2] = D2 * np.sin(2.0 * t + 0.3)
    U[:, 3] = np.deg2rad(1.5) * t                         # ramp
    U[:, 4] = np.deg2rad(1.0) * (np.cos(1.5 * t) - 1.0)
    U[:, 5] = D2 * np.sin(4.0 * t)
    return U


def test_discrete_estimates_within_one_percent_after_10_over_lambda(aircraft):
    A, B, two = aircraft
    lam, h = 1000.0, 0.01
    # (a) digital commands (held over each interval), steps included
    t = np.arange(0.0, 2.0, h)
    U = smooth_inputs(t)
    U[:, 0] += 0.03 * (t >= 0.5)
    U[:, 5] += D2 * (t >= 1.0)
    X = simulate_held(A, B, U, h)
    U_last = np.vstack([U[0], U[:-1]])
    for k, d in enumerate(two.observers):
        est, known = two.groups[k], two.groups[1 - k]
        Dh = run_discrete_uidfo(d, X, U_last[:, known])
        err = np.abs(Dh - U_last[:, est])[1:].max(axis=0)
        assert np.all(err <= 0.01 * np.abs(U[:, est]).max(axis=0)), err
    # (b) continuous inputs: plant at 1e-4 s (exact for piecewise-linear inputs), sampled
    #     at 100 Hz; the estimate at t_k refers to t_k - h/2 (midpoint output)
    tf = np.arange(0.0, 2.0 + 1e-12, 1e-4)
    Uf = smooth_inputs(tf)
    Phi, G0, G1 = hold_matrices(A, B, 1e-4)
    X = np.zeros((tf.size, 9))
    for k in range(1, tf.size):
        X[k] = Phi @ X[k - 1] + G0 @ Uf[k - 1] + G1 @ (Uf[k] - Uf[k - 1])
    idx = np.arange(0, tf.size, 100)
    tk = tf[idx]
    truth = smooth_inputs(tk - h / 2)
    after = tk - h / 2 >= 10.0 / lam
    for k, d in enumerate(two.observers):
        est, known = two.groups[k], two.groups[1 - k]
        Dh = run_discrete_uidfo(d, X[idx], Uf[idx][:, known], u_hold="foh")
        err = np.abs(Dh - truth[:, est])[after].max(axis=0)
        assert np.all(err <= 0.01 * np.abs(Uf[:, est]).max(axis=0)), err


def test_two_observer_bank_equals_separate_observers(aircraft):
    A, B, two = aircraft
    rng = np.random.default_rng(3)
    Y = rng.standard_normal((50, 9)) * 1e-2
    Uc = rng.standard_normal((50, 6)) * 1e-2
    bank = two.discrete(100.0)
    out = np.array([bank.step(Y[k], Uc[k]) for k in range(50)])
    for k, d in enumerate(two.observers):
        est, known = two.groups[k], two.groups[1 - k]
        assert_allclose(out[:, est], run_discrete_uidfo(d, Y, Uc[:, known]), atol=1e-12)


def test_discrete_input_validation():
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    d = design_uidfo(A, np.array([[0.0], [1.0]]), np.eye(2))
    with pytest.raises(UserInputError, match="rate_hz must be positive"):
        DiscreteUIDFO(d, 0.0)
    with pytest.raises(UserInputError, match="y_hold must be 'zoh' or 'foh'"):
        DiscreteUIDFO(d, 100.0, y_hold="cubic")
    with pytest.raises(UserInputError, match="output must be"):
        DiscreteUIDFO(d, 100.0, output="start")
    obs = DiscreteUIDFO(d, 100.0)
    with pytest.raises(ArgumentError, match=r"y must have shape \(2,\) or \(N, 2\), got \(3,\)"):
        obs.step(np.zeros(3))


@pytest.mark.parametrize("z0", [None, "given"])
def test_batched_step_equals_one_observer_per_flight_over_thousands_of_steps(aircraft, z0):
    """N flights through one observer with a leading axis = N observers stepped alone (filterpy-style)."""
    A, B, two_design = aircraft
    d = two_design.observers[0]
    zinit = None if z0 is None else np.linspace(-0.1, 0.1, d.T.shape[0])
    rng = np.random.default_rng(7)
    N, steps = 4, 3000
    Y = rng.normal(scale=0.05, size=(steps, N, d.C.shape[0]))
    U = rng.normal(scale=0.02, size=(steps, N, d.B_known.shape[1]))
    batch = DiscreteUIDFO(d, 100.0, z0=zinit)
    single = [DiscreteUIDFO(d, 100.0, z0=zinit) for _ in range(N)]
    for k in range(steps):
        got = batch.step(Y[k], U[k])
        want = np.array([single[i].step(Y[k, i], U[k, i]) for i in range(N)])
        assert_allclose(got, want, rtol=1e-10, atol=1e-12)
    # one flight of the batch carries on as a one-flight observer, like the one flown alone
    two = batch.flight(2)
    for k in range(50):
        assert_allclose(two.step(Y[k, 2], U[k, 2]), single[2].step(Y[k, 2], U[k, 2]), rtol=1e-10, atol=1e-12)
    assert batch.z.shape == (N, d.T.shape[0])
