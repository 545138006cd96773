"""UIDFO design: defining identities, existence checks, tuning, H(s), simulation."""

import time

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from models import committed_model, hidden_system

from uav_fdi.errors import DesignError, UserInputError
from uav_fdi.observers import (DEFAULT_FREE_POLE, STATE_NAMES, aerosonde_like_linear_model,
                               closed_form_tuning, design_two_observers, design_uidfo,
                               fmincon_tuning, sensor_matrix, tuning_cost)

OBS1 = [0, 1, 3]          # throttle, aileron_right, elevator_right
OBS2 = [2, 4, 5]


def assert_identities(d, A):
    """The UIDFO's defining conditions (5a)-(5e), each to 1e-9 of its matrices' norm."""
    F, T, L, N, W, P, Q, C, G = d.F, d.T, d.L, d.N, d.W, d.P, d.Q, d.C, d.G
    assert np.linalg.norm(F @ T - T @ A + L @ C, 2) <= 1e-9 * np.linalg.norm(A, 2)
    assert np.linalg.norm(N @ T - W @ C, 2) <= 1e-9 * np.linalg.norm(N, 2)
    assert np.max(np.linalg.eigvals(F).real) < 0
    assert np.min(np.linalg.eigvalsh(P)) > 0
    assert np.min(np.linalg.eigvalsh(Q)) > 0
    assert_allclose(P @ F + F.T @ P, -Q, atol=1e-9 * np.linalg.norm(Q, 2))
    assert np.linalg.norm(N - (T @ G).T @ P, 2) <= 1e-9 * np.linalg.norm(N, 2)
    assert np.linalg.matrix_rank(T @ G) == G.shape[1]


def test_identities_on_200_random_systems():
    rng = np.random.default_rng(2024)
    t0 = time.perf_counter()
    kinds = {"stable": 0, "unstable_unobs": 0, "axis_unobs": 0}
    for k in range(200):
        zm = tuple(-rng.uniform(0.3, 8.0, size=rng.integers(0, 3)))
        zp = tuple(rng.uniform(0.1, 4.0, size=rng.integers(0, 3)))
        z0 = (0.0,) if k % 5 == 0 else ()
        n_b = int(rng.integers(1, 4))
        p_b = int(rng.integers(1, n_b + 1))
        q = int(rng.integers(1, 4))
        A, G, C = hidden_system(rng, zm, z0, zp, n_b, p_b, q)
        assert not np.allclose(C, np.eye(*C.shape))
        lam = rng.uniform(5.0, 2000.0, size=q)
        d = design_uidfo(A, G, C, bandwidth_rad_s=lam)
        assert_identities(d, A)
        assert d.order == A.shape[0] - len(zp) - len(z0)
        # error spectrum = stable zeros U free poles U desired eigenvalues (notes 5.1, 4)
        expect = np.concatenate([np.array(zm, dtype=complex), d.free_poles, -lam])
        got = np.sort_complex(d.error_eigenvalues)
        assert_allclose(got, np.sort_complex(expect), rtol=1e-6, atol=1e-6)
        assert_allclose(d.H0, np.diag(1 - d.tuning.info["f"] / -lam), atol=1e-8)
        kinds["stable"] += bool(zm)
        kinds["unstable_unobs"] += bool(zp)
        kinds["axis_unobs"] += bool(z0)
    assert min(kinds.values()) >= 30
    assert time.perf_counter() - t0 < 15.0


def test_condition_ii_observable_unstable_zero_is_rejected():
    rng = np.random.default_rng(5)
    A, G, C = hidden_system(rng, (-1.0,), (), (0.8,), 2, 1, 2, observable_plus=True)
    with pytest.raises(DesignError, match=r"condition \(ii\) fails: invariant zero\(s\) \[\(0\.8"):
        design_uidfo(A, G, C)


def test_condition_ii_observable_imaginary_axis_zero_is_rejected():
    rng = np.random.default_rng(6)
    A, G, C = hidden_system(rng, (), (0.0,), (), 2, 2, 1, observable_plus=True)
    with pytest.raises(DesignError, match=r"condition \(ii\) fails.*imaginary axis"):
        design_uidfo(A, G, C)


def test_condition_i_is_rejected():
    A = np.array([[0.0, 1.0], [-1.0, -1.0]])
    with pytest.raises(DesignError, match=r"condition \(i\) rank\(CG\) = rank\(G\) fails"):
        design_uidfo(A, np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]))


def test_aircraft_closed_form_at_lambda_1000_beats_the_paper():
    A, B = aerosonde_like_linear_model()
    for est, known in ((OBS1, OBS2), (OBS2, OBS1)):
        d = design_uidfo(A, B[:, est], np.eye(9), B[:, known], bandwidth_rad_s=1000.0)
        assert_identities(d, A)
        lam = d.tuning.eigenvalues
        assert np.max(np.abs(lam - (-1000.0)) / 1000.0) < 1e-6
        assert np.linalg.norm(d.H0 - np.eye(3)) < 1e-3
        # paper: H(0) diagonal 0.9670, 0.9944, 0.9885 and moduli 1037, 1037, 1045
        assert np.all(np.abs(np.diag(d.H0) - 1) < np.abs(np.array([0.9670, 0.9944, 0.9885]) - 1))
        assert d.J < 1.683e-3
        # H(s) of the built observer = Gamma3/P_d closed form = diag((f - l)/(s - l))
        f = d.tuning.info["f"]
        for s in (0.0, 3j, 1000j, 50.0 + 20j, 1e5j):
            assert_allclose(d.H(s), d.H_closed_form(s), atol=1e-10)
            assert_allclose(d.H(s), np.eye(3) * (f + 1000.0) / (s + 1000.0), atol=1e-10)
        assert d.scb.dims == {"a_minus": 0, "a_zero": 0, "a_plus": 0, "b": 6, "c": 0, "d": 3}


def test_statespace_matches_H_and_known_input_is_rejected():
    A, B = aerosonde_like_linear_model()
    d = design_uidfo(A, B[:, OBS1], np.eye(9), B[:, OBS2], bandwidth_rad_s=200.0)
    sys_o = d.statespace()
    assert isinstance(sys_o, control.StateSpace)
    # through the plant: u_known -> d_hat must vanish; d -> d_hat equals H
    plant = control.ss(A, np.hstack([B[:, OBS1], B[:, OBS2]]), np.eye(9), 0)
    for s in (0.5j, 7.0 + 2j, 300j):
        Gp = plant(s)
        Gy = np.vstack([Gp, np.hstack([np.zeros((3, 3)), np.eye(3)])])
        total = sys_o(s) @ Gy
        assert_allclose(total[:, :3], d.H(s), atol=1e-9)
        assert np.abs(total[:, 3:]).max() < 1e-9
    assert_allclose(d.error_statespace()(2j), d.H(2j), atol=1e-10)


def test_per_channel_bandwidths_and_free_poles():
    A, B = aerosonde_like_linear_model()
    d = design_uidfo(A, B[:, OBS1], np.eye(9), B[:, OBS2], bandwidth_rad_s=[1.0, 30.0, 30.0])
    assert_allclose(np.sort(d.tuning.eigenvalues.real), [-30.0, -30.0, -1.0], rtol=1e-9)
    H = d.H(2j)
    assert np.abs(H - np.diag(np.diag(H))).max() < 1e-10
    f = d.tuning.info["f"]
    assert_allclose(np.diag(H), (f - np.array([-1.0, -30, -30])) / (2j + np.array([1.0, 30, 30])),
                    rtol=1e-9)
    assert_allclose(d.free_poles.real, DEFAULT_FREE_POLE)
    # free poles change the error spectrum and the leak of a wrong known input, not H(s)
    d2 = design_uidfo(A, B[:, OBS1], np.eye(9), B[:, OBS2], bandwidth_rad_s=[1.0, 30.0, 30.0],
                      free_poles=[-1.0, -2.0, -3.0, -4.0, -20.0, -50.0])
    assert_allclose(np.sort(d2.error_eigenvalues.real),
                    [-50, -30, -30, -20, -4, -3, -2, -1, -1], rtol=1e-8)
    assert_allclose(d2.H(2j), H, atol=1e-10)
    # DC gain from an error delta in the fed known input to d_hat: C_o (-A_o)^-1 T B_k
    gains = []
    for des in (d, d2):
        Ao, _, Bu, Co, _ = des.closed_loop()
        gains.append(Co @ np.linalg.solve(-Ao, Bu))
    assert np.abs(gains[0] - gains[1]).max() > 1e-2


def test_fmincon_style_tuning_reports_J_and_eigenvalue_errors():
    A, B = aerosonde_like_linear_model()
    d_cf = design_uidfo(A, B[:, OBS1], np.eye(9), B[:, OBS2], bandwidth_rad_s=1000.0)
    d_fm = design_uidfo(A, B[:, OBS1], np.eye(9), B[:, OBS2], bandwidth_rad_s=1000.0,
                        tuning="fmincon")
    t = d_fm.tuning
    assert t.method == "fmincon"
    # the constraints of the paper (Lyapunov form) hold at the solution
    assert np.all(np.diag(t.F_d) < 0)
    assert np.min(np.linalg.eigvalsh(t.P_d)) > 0
    assert np.min(np.linalg.eigvalsh(-(t.P_d @ t.F_d + t.F_d @ t.P_d))) > 0
    # reported J, eigenvalue errors and H(0) are consistent with cost (10)
    J, lam, H0 = tuning_cost(t.F_d, t.P_d, d_fm.scb.Gamma3, t.desired)
    assert_allclose(J, t.J, rtol=1e-9)
    assert_allclose(t.eigenvalue_errors, np.abs(lam - t.desired), rtol=1e-9, atol=1e-12)
    assert_allclose(d_fm.H0, H0, atol=1e-9)
    assert_allclose(d_fm.J, t.J, rtol=1e-6)
    assert_identities(d_fm, A)
    assert d_cf.J < t.J
    assert np.isfinite(t.J)


def test_closed_form_tuning_validation():
    with pytest.raises(UserInputError, match="one value or one per estimated input"):
        closed_form_tuning(np.eye(3), [10.0, 20.0])
    with pytest.raises(UserInputError, match="must be positive"):
        closed_form_tuning(np.eye(2), -5.0)
    with pytest.raises(DesignError, match="f must be negative"):
        closed_form_tuning(np.eye(2), 5.0, f=0.5)
    with pytest.raises(DesignError, match="below f"):
        closed_form_tuning(np.eye(2), 5.0, f=-10.0)
    with pytest.raises(UserInputError, match="method must be"):
        fmincon_tuning(np.eye(1), 5.0, method="nelder")
    A, B = aerosonde_like_linear_model()
    with pytest.raises(DesignError, match="step 3: an eigenvalue of F_d"):
        design_uidfo(A, B[:, OBS1], np.eye(9), bandwidth_rad_s=1000.0, f=-5.0)
    with pytest.raises(UserInputError, match="free_poles must have negative real parts"):
        design_uidfo(A, B[:, OBS1], np.eye(9), free_poles=1.0)
    with pytest.raises(UserInputError, match="tuning must be"):
        design_uidfo(A, B[:, OBS1], np.eye(9), tuning="magic")


def _joint_simulation(A, B, d, est, known, U, t):
    """Plant + continuous observer, exact for piecewise-linear inputs (control.forced_response)."""
    Ao, By, Bu, Co, Dy = d.closed_loop()
    n, r = A.shape[0], Ao.shape[0]
    Cm = d.C
    Aj = np.block([[A, np.zeros((n, r))], [By @ Cm, Ao]])
    Bj = np.vstack([B, Bu @ np.eye(B.shape[1])[known]])
    Cj = np.hstack([Dy @ Cm, Co])
    res = control.forced_response(control.ss(Aj, Bj, Cj, 0), T=t, U=U.T)
    return res.outputs.T


def aircraft_test_inputs(t):
    """Steps, sines and ramps within a few degrees / percent (rad, throttle fraction)."""
    d2 = np.deg2rad(2.0)
    U = np.zeros((t.size, 6))
    U[:, 0] = 0.05 * (t >= 0) - 0.03 * (t >= 1.2)        # throttle steps
    U[:, 1] = d2 * np.sin(3.0 * t)                         # aileron_right sine
    U[:, 2] = d2 * np.sin(2.0 * t + 0.3)                   # aileron_left sine
    U[:, 3] = np.deg2rad(1.5) * np.minimum(t, 1.5)         # elevator_right ramp (then hold)
    U[:, 4] = np.deg2rad(1.0) * (np.cos(1.5 * t) - 1.0)    # elevator_left
    U[:, 5] = d2 * np.sin(4.0 * t) * (t < 1.0) + d2 * (t >= 1.0)   # rudder sine then step
    return U


@pytest.mark.parametrize("model", ["ours", "noise-study"])
@pytest.mark.parametrize("sensors", ["all", "no_beta", "no_V"])
def test_continuous_simulation_estimates_within_one_percent(sensors, model):
    A, B = committed_model() if model == "ours" else aerosonde_like_linear_model()
    drop = {"all": None, "no_beta": "beta", "no_V": "V"}[sensors]
    C = sensor_matrix([s for s in STATE_NAMES if s != drop])
    lam = 1000.0
    two = design_two_observers(A, B, C, bandwidth_rad_s=lam)
    t = np.arange(0.0, 2.0 + 1e-12, 1e-4)
    U = aircraft_test_inputs(t)
    # no input may jump at an evaluated time: ignore 10/|lambda| after each step
    after = t >= 10.0 / lam
    for tj in (1.0, 1.2):
        after &= ~((t >= tj) & (t < tj + 10.0 / lam))
    for k, d in enumerate(two.observers):
        assert_identities(d, A)
        est, known = two.groups[k], two.groups[1 - k]
        Dh = _joint_simulation(A, B, d, est, known, U, t)
        err = np.abs(Dh - U[:, est])[after].max(axis=0)
        scale = np.abs(U[:, est]).max(axis=0)
        assert np.all(err <= 0.01 * scale), (sensors, k, err / scale)


def test_chen_patton_uio_example_reproduced():
    # Chen & Patton (1999) UIO example, as checked in the reference notes (peers section 2)
    A = np.array([[-1.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, -1.0]])
    E = np.array([[-1.0], [0.0], [0.0]])
    Bu = E.copy()
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    CE = C @ E
    assert np.linalg.matrix_rank(CE) == np.linalg.matrix_rank(E) == 1
    H = E @ np.linalg.pinv(CE)
    assert_allclose(H, [[1, 0], [0, 0], [0, 0]], atol=1e-15)
    T = np.eye(3) - H @ C
    assert_allclose(T, np.diag([0.0, 1.0, 1.0]), atol=1e-15)
    A1 = T @ A
    assert_allclose(A1, [[0, 0, 0], [-1, 0, 0], [0, -1, -1]], atol=1e-15)
    assert np.linalg.matrix_rank(control.obsv(A1, C)) == 3
    K1 = control.place(A1.T, C.T, [-2.0, -10.0, -5.0]).T
    F = A1 - K1 @ C
    assert_allclose(np.sort(np.linalg.eigvals(F).real), [-10, -5, -2], atol=1e-9)
    assert_allclose(T @ E, 0, atol=1e-15)
    K = K1 + F @ H
    # full-order UIO: z' = F z + T B u + K y, x_hat = z + H y; simulate with d(t) unknown
    ts = np.arange(0.0, 8.0 + 1e-12, 1e-3)
    u = np.sin(ts)
    dist = 0.5 * np.sign(np.sin(0.9 * ts)) + 0.3 * ts
    Aj = np.block([[A, np.zeros((3, 3))], [K @ C, F]])
    Bj = np.block([[Bu, E], [T @ Bu, np.zeros((3, 1))]])
    res = control.forced_response(control.ss(Aj, Bj, np.eye(6), 0), T=ts,
                                  U=np.vstack([u, dist]), X0=[1.0, -1.0, 0.5, 0, 0, 0])
    x, z = res.states[:3].T, res.states[3:].T
    x_hat = z + (H @ C @ x.T).T
    assert np.abs(x_hat - x)[ts > 5.0].max() < 1e-3
    # the package's SCB agrees (no invariant zeros) and a UIDFO on (A, E, C) estimates d
    d = design_uidfo(A, E, C, Bu, bandwidth_rad_s=200.0)
    assert d.scb.invariant_zeros.size == 0
    assert_identities(d, A)
    dh = _joint_simulation(A, np.hstack([E, Bu]), d, [0], [1], np.vstack([dist, u]).T, ts)
    jumps = np.zeros_like(ts, dtype=bool)
    for k in np.flatnonzero(np.diff(np.sign(np.sin(0.9 * ts))) != 0):
        jumps[k:k + 60] = True
    ok = (ts > 0.05) & ~jumps
    assert np.abs(dh[:, 0] - dist)[ok].max() < 0.01 * np.abs(dist).max()


def test_reduced_sensor_sets_give_nontrivial_scb():
    A, B = aerosonde_like_linear_model()
    for drop, check in (("beta", lambda s: s.blocks["C_b"].shape == (5, 6)),
                        ("V", lambda s: s.dims["a_minus"] == 1),
                        ("Z", lambda s: s.dims["a_zero"] == 1)):
        C = sensor_matrix([s for s in STATE_NAMES if s != drop])
        two = design_two_observers(A, B, C, bandwidth_rad_s=100.0)
        for d in two.observers:
            assert_identities(d, A)
            assert np.linalg.norm(d.H0 - np.eye(3)) < 1e-3
        assert check(two.observers[0].scb)


PAPER_DH_TERM = 1.683e-3  # sum |Delta H_ij(0)|^2 of the paper's printed H(0) (notes §1.5)


@pytest.mark.parametrize("backend", ["builtin", "jsbsim"])
def test_aircraft_tuning_beats_the_paper(backend):
    """On our aircraft at 25 m/s, lambda = -1000, observer 1 of the paper's grouping.

    The paper's fmincon result: moduli 1037, 1037, 1045 and H(0) diagonal 0.9670,
    0.9944, 0.9885 (J >= 1.7e-3 + 4763 if real).  Closed form: exact, ||H(0)-I|| < 1e-3.
    The fmincon-style path (congruent parametrisation): eigenvalues within 0.1 % and a
    cost (10) below the paper's Delta-H term alone.  The paper's own parametrisation
    is reported as what it is (worse), not asserted to converge.
    """
    A, B = committed_model(backend)
    cf = design_uidfo(A, B[:, OBS1], np.eye(9), B[:, OBS2], bandwidth_rad_s=1000.0)
    assert_allclose(cf.tuning.eigenvalues, -1000.0, rtol=1e-6)
    assert np.linalg.norm(cf.H0 - np.eye(3)) < 1e-3
    assert_identities(cf, A)
    fm = design_uidfo(A, B[:, OBS1], np.eye(9), B[:, OBS2], bandwidth_rad_s=1000.0, tuning="fmincon")
    assert fm.tuning.info["parametrization"] == "congruent"
    assert np.max(fm.tuning.eigenvalue_errors) < 1.0
    assert fm.tuning.J < PAPER_DH_TERM
    assert np.all(np.diag(fm.H0) > 0.967)  # every diagonal entry at least the paper's worst
    assert cf.J < fm.tuning.J
    assert_identities(fm, A)
