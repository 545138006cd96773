"""Sliding mode observer runtime and fault reconstruction.

Thesis matrices come from tests/test_smo.py.
"""

import types

import numpy as np
import pytest

from uav_fdi.observers.sliding_mode.examples import (AC_A, AC_B, AC_C, V_49, VT_A, VT_B, VT_C, VT_GN, VT_M, VT_P0,
                      W_491)
from uav_fdi.errors import ArgumentError, DesignError, UserInputError
from uav_fdi.observers.functional.discrete import hold_matrices
from uav_fdi.observers.sliding_mode.design import design_smo
from uav_fdi.observers.sliding_mode.observer import (DiscreteSMO, ImplicitInjection, implicit_injection,
                                            run_smo, smo_estimator)

X0_492 = np.array([-0.1, 0, 0, 0.0843, 0.1, 0, 0])       # §4.9.2 initial perturbation


@pytest.fixture(scope="module")
def aircraft():
    return design_smo(AC_A, AC_B, AC_C, W=W_491, V=V_49)


def simulate_plant(A, B, C, U, x0, h):
    """Exact simulation of x' = A x + B u with u linear between samples (rows of U)."""
    Phi, G0, G1 = hold_matrices(A, B, h)
    X = np.zeros((U.shape[0], A.shape[0]))
    X[0] = x0
    for k in range(1, U.shape[0]):
        X[k] = Phi @ X[k - 1] + G0 @ U[k - 1] + G1 @ (U[k] - U[k - 1])
    return X, X @ C.T


def test_implicit_injection_solves_backward_euler_equation():
    rng = np.random.default_rng(1)
    for _ in range(200):
        p = 3
        L = rng.normal(size=(p, p))
        P0 = L @ L.T + 0.1 * np.eye(p)
        K = 1e-3 * (np.eye(p) + 0.2 * rng.normal(size=(p, p)))
        e_pred = rng.normal(size=p) * 10.0 ** rng.uniform(-8, 0)
        rho, delta = rng.uniform(0.1, 10), 10.0 ** rng.uniform(-6, -2)
        nu = ImplicitInjection(K, P0, rho, delta)(e_pred)
        e = e_pred + K @ np.linalg.solve(P0, nu)               # end-of-step error
        np.testing.assert_allclose(nu, -rho * P0 @ e / (np.linalg.norm(P0 @ e) + delta),
                                   rtol=1e-8, atol=1e-12 * rho)
        assert np.linalg.norm(nu) <= rho * (1 + 1e-12)
        # the scalar closed form solves the equation with K = kappa I exactly
        kap = 1e-3
        nu_s = implicit_injection(e_pred, P0, rho, delta, kap)
        e_s = e_pred + kap * np.linalg.solve(P0, nu_s)
        np.testing.assert_allclose(nu_s, -rho * P0 @ e_s / (np.linalg.norm(P0 @ e_s) + delta),
                                   rtol=1e-8, atol=1e-12 * rho)


def test_step_equals_array_function(aircraft):
    """DiscreteSMO.step and run_smo agree over 5000 steps (fault, inputs, noise)."""
    h, K = 1e-3, 5000
    t = np.arange(K) * h
    rng = np.random.default_rng(3)
    F = np.column_stack([0.02 * np.sin(2 * t), 0.01 * (t > 2.0)])
    X, Y = simulate_plant(AC_A, AC_B, AC_C, F, X0_492, h)
    Y = Y + 1e-5 * rng.normal(size=Y.shape)
    rho = aircraft.rho_bound(0.03, 0.5)
    run = run_smo(aircraft, Y, rate_hz=1 / h, rho=rho, delta=1e-4, x0=np.zeros(7))
    obs = DiscreteSMO(aircraft, 1 / h, rho=rho, delta=1e-4, x0=np.zeros(7))
    F_step = np.array([obs.step(y) for y in Y])
    np.testing.assert_allclose(F_step, run.f_hat, rtol=0, atol=1e-12)
    np.testing.assert_allclose(obs.x, run.x_hat[-1], rtol=0, atol=1e-12)
    # and with the low-pass filter of (3.27)
    run_f = run_smo(aircraft, Y, rate_hz=1 / h, rho=rho, delta=1e-4, x0=np.zeros(7),
                    filter_tau=0.02)
    obs_f = DiscreteSMO(aircraft, 1 / h, rho=rho, delta=1e-4, x0=np.zeros(7), filter_tau=0.02)
    np.testing.assert_allclose([obs_f.step(y) for y in Y], run_f.f_hat, rtol=0, atol=1e-12)


@pytest.mark.parametrize("rate_hz, t_tol", [(1000.0, 0.003), (100.0, 0.011)])
def test_sliding_time_492(aircraft, rate_hz, t_tol):
    """§4.9.2 (rho = 0.5, delta = 1e-5, u = 0, xhat(0) = 0).

    Does NOT reproduce the thesis' "sliding after about 1.4 s" (read off a
    figure).  Our reference, Heun with dt = 2e-6 on the continuous observer
    (run once, 12 s, not in the test suite), gives ||e_y|| < 1e-4 from
    1.6545 s and max |e| = 0.18700; the notes' own check also found about
    1.66 s.  The discrete scheme matches the reference at 1 kHz and at
    100 Hz, where an explicit method would need dt ~ 2e-6.
    """
    h = 1.0 / rate_hz
    K = int(round(4.0 / h)) + 1
    X, Y = simulate_plant(AC_A, AC_B, AC_C, np.zeros((K, 2)), X0_492, h)
    run = run_smo(aircraft, Y, rate_hz=rate_hz, rho=0.5, delta=1e-5, x0=np.zeros(7))
    ney = np.linalg.norm(run.e_y, axis=1)
    t_slide = (np.nonzero(ney >= 1e-4)[0][-1] + 1) * h
    assert t_slide == pytest.approx(1.6545, abs=t_tol)
    assert np.abs(run.x_hat - X).max() == pytest.approx(0.18700, abs=1e-3)
    assert np.abs(run.x_hat[-1] - X[-1]).max() < 3e-3


def test_reconstruction_follows_actuator_fault(aircraft):
    """Linear simulation, aircraft, M = B: faults on both actuators (a sine on the
    rudder from 1 s, a 0.02 rad step then ramp on the aileron from 3 s), observer
    started with the §4.9.2 error.  After the sliding time and once the sliding
    motion (slowest pole -0.527) has decayed (t >= 8 s) the reconstruction
    follows the fault within 2 % of its peak, and sliding (||e_y|| < 1e-4) is
    kept through the faults from 2 s on."""
    h, T = 1e-3, 14.0
    t = np.arange(int(T / h) + 1) * h
    f1 = 0.05 * np.sin(1.5 * t) * (t >= 1.0)
    f2 = (0.02 + 0.01 * (t - 3.0)) * (t >= 3.0)
    F = np.column_stack([f1, f2])
    X, Y = simulate_plant(AC_A, AC_B, AC_C, F, X0_492, h)
    rho = aircraft.rho_bound(0.2, 1.0)
    run = run_smo(aircraft, Y, rate_hz=1 / h, rho=rho, delta=1e-5, x0=np.zeros(7))
    # the held injection of interval k estimates the fault at its midpoint
    f_mid = 0.5 * (F[1:] + F[:-1])
    err = np.abs(run.f_hat[1:] - f_mid)
    late = t[1:] >= 8.0
    peak = np.abs(F).max(axis=0)
    assert np.all(err[late].max(axis=0) <= 0.02 * peak)
    ney = np.linalg.norm(run.e_y, axis=1)
    assert ney[t >= 2.0].max() < 1e-4                       # sliding maintained with faults


def test_reconstruction_exact_from_matched_start(aircraft):
    """With no initial error the sliding motion is hardly excited (matched fault): at
    100 Hz the reconstruction follows from the first samples within 2 % of the
    peak, and within 0.1 % except in the 0.1 s after the fault onsets (kinks inside a
    sample interval excite the sliding motion slightly)."""
    h = 1e-2                                                 # 100 Hz, as on the UAV
    t = np.arange(1001) * h
    F = np.column_stack([0.05 * np.sin(1.5 * t) * (t >= 1.0), 0.03 * (t >= 3.0)])
    X, Y = simulate_plant(AC_A, AC_B, AC_C, F, np.zeros(7), h)
    run = run_smo(aircraft, Y, rate_hz=100.0, rho=aircraft.rho_bound(0.2, 1.0), delta=1e-5,
                  x0=np.zeros(7))
    f_mid = 0.5 * (F[1:] + F[:-1])
    err = np.abs(run.f_hat[1:] - f_mid)
    assert err.max() <= 0.02 * 0.05
    tt = t[1:]
    near_event = ((tt > 0.995) & (tt < 1.1)) | ((tt > 2.995) & (tt < 3.1))
    assert err[~near_event].max() <= 1e-3 * 0.05


def test_estimator_interface(aircraft):
    """Item-6 interface: construct from (A, B_known, G_unknown, C, rate_hz); step(y, u_known)."""
    A, C = AC_A, AC_C
    B_known, G_unknown = AC_B[:, :1], AC_B[:, 1:]
    est = smo_estimator(A, B_known, G_unknown, C, 100.0, rho=50.0, delta=1e-5, W=W_491, V=V_49)
    h = 0.01
    t = np.arange(600) * h
    U = np.column_stack([0.05 * np.sin(t), 0.02 * (t >= 2.0)])      # [known rudder, unknown]
    X, Y = simulate_plant(A, AC_B, C, U, np.zeros(7), h)
    out = np.array([est.step(Y[k], U[k, :1]) for k in range(len(t))])
    assert out.shape == (600, 1)
    assert np.abs(out[t >= 3.0, 0] - 0.02).max() < 5e-3
    with pytest.raises(ArgumentError, match="y must have 4"):
        est.step(np.zeros(3), np.zeros(1))
    with pytest.raises(ArgumentError, match="u_known must have 1"):
        est.step(np.zeros(4), np.zeros(2))


def test_low_rate_scalar_scheme_rejected(aircraft):
    with pytest.raises(DesignError, match="too low"):
        DiscreteSMO(aircraft, 20.0, rho=1.0, scheme="scalar")
    DiscreteSMO(aircraft, 20.0, rho=1.0)                     # the exact scheme is fine


def test_bad_parameters(aircraft):
    for kw in ({"rho": -1.0}, {"rho": 1.0, "delta": -1.0}, {"rho": 1.0, "scheme": "rk4"}):
        with pytest.raises(UserInputError):
            DiscreteSMO(aircraft, 100.0, **kw)


def test_vtol_reconstruction_with_printed_gains():
    """§6.6.1 / Fig 6.2 with the PRINTED gains (G_l = G_n, P_0, rho = 100,
    delta = 1e-5) on the uncertain plant (A + dA, B + dB) of (6.65).

    The fault shape and input of Fig 6.2 are not given: we use a 0.5 s-rise
    pulse-and-sine fault on actuator 1 and a small input on both actuators.
    The reconstruction uses the well-defined output-coordinate map
    W_sc T^T = [2.2614, 0, -0.5952] (our design; the printed T is not in
    the thesis).  Faithful reconstruction with rejection of the uncertainty:
    error < 2 % of the fault peak after 1 s.
    """
    design = types.SimpleNamespace(A=VT_A, B=VT_B, C=VT_C, G_l=VT_GN, G_n=VT_GN, P0=VT_P0,
                                   reconstruction=np.array([[2.2614, 0.0, -0.5952]]))
    dA = np.zeros((4, 4))
    dA[2, 1], dA[2, 3] = 0.5, 2.0
    dB = np.zeros((4, 2))
    dB[1, 0] = 2.0
    h = 1e-3
    t = np.arange(int(10 / h) + 1) * h
    f = 0.5 * np.clip((t - 2.0) / 0.5, 0, 1) * (t < 6.0) + 0.3 * np.sin(2 * t) * (t >= 6.0)
    U = np.column_stack([0.2 * np.sin(0.7 * t), 0.1 * np.cos(1.3 * t)])
    Bp = np.hstack([VT_B + dB, VT_M])
    X, Y = simulate_plant(VT_A + dA, Bp, VT_C, np.column_stack([U, f]), np.zeros(4), h)
    run = run_smo(design, Y, U, rate_hz=1 / h, rho=100.0, delta=1e-5, x0=np.zeros(4))
    # u is interpolated in the plant but held in the observer: pass the interval mean
    f_mid = 0.5 * (f[1:] + f[:-1])
    err = np.abs(run.f_hat[1:, 0] - f_mid)
    assert err[t[1:] >= 1.0].max() < 0.02 * 0.5
