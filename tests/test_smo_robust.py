"""Robust (chapter 6) and sensor-fault (chapter 5/6) sliding mode observers.

Defining identities of each synthesis routine, the LMIs re-derived here in
numpy, a simulated sensor-fault reconstruction (exact discretisation), and
the reproduction of the thesis' VTOL numbers of §6.6 at the tolerances of
``shared/reference/sliding-mode-observers.md`` §3 (T9-T11).
"""

import numpy as np
import pytest
import scipy.signal as ss

from uav_fdi.errors import DesignError
from uav_fdi.linear.isolability import invariant_zeros
from uav_fdi.observers.sliding_mode import design_smo, design_smo_robust
from uav_fdi.observers.sliding_mode.examples import (
    VT_A, VT_B, VT_C, VT_F, VT_GAMMA, VT_GAMMA_A, VT_GAMMA_B, VT_GN_A, VT_GN_B,
    VT_M, VT_P0_A, VT_P0_B, VT_Q, VT_WSC, VT_WSC_A, VT_WSC_B, vtol_sensor_fault_flight)
from uav_fdi.observers.sliding_mode.observer import run_smo
from uav_fdi.observers.sliding_mode.sensor import (augment_filtered_once, augment_secondary, augment_single,
                                          design_sensor_smo_robust, filter_signals,
                                          sensor_invariant_zeros, sliding_coordinates)

A3 = np.array([[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.5, 0.0, -3.0]])
C3 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
M3 = np.array([[0.0], [0.0], [1.0]])


def sorted_eigs(z):
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((np.round(z.imag, 6), np.round(z.real, 6)))]


@pytest.fixture(scope="module")
def primary3():
    return design_smo(A3, M3, C3)


@pytest.fixture(scope="module")
def vtol_661():
    return design_smo_robust(VT_A, VT_M, VT_C, VT_Q, B=VT_B)


@pytest.fixture(scope="module")
def vtol_662(vtol_661):
    aug = augment_secondary(vtol_661, VT_F, 2.0, 15.0, Q=VT_Q)
    return aug, design_smo_robust(aug.A, aug.M, aug.C, aug.Q)


@pytest.fixture(scope="module")
def vtol_663():
    return design_sensor_smo_robust(VT_A, VT_C, VT_F, VT_Q, B=VT_B, A_f3=20.0)


# --- augmentations: structure and invariant zeros (Props 5.1, 5.2) --------------------------

def test_single_augmentation_structure_and_zeros():
    """(5.47)/(5.53): the blocks, C_b M_b = A_f3 F, Q_b = [Q; 0]; the invariant zeros of
    (A_b, M_b, C_b) are eig(A) for F = I and the (5.54) subset otherwise."""
    Af = np.diag([4.0, 6.0])
    aug = augment_single(A3, C3, np.eye(2), Af, B=[[1.0], [0.0], [0.0]], Q=[[0.0], [1.0], [0.0]])
    np.testing.assert_array_equal(aug.A, np.block([[A3, np.zeros((3, 2))], [Af @ C3, -Af]]))
    np.testing.assert_array_equal(aug.C @ aug.M, Af)
    np.testing.assert_array_equal(aug.C, np.hstack([np.zeros((2, 3)), np.eye(2)]))
    np.testing.assert_array_equal(aug.Q[:, 0], [0, 1, 0, 0, 0])
    np.testing.assert_array_equal(aug.B[:, 0], [1, 0, 0, 0, 0])
    np.testing.assert_allclose(sorted_eigs(invariant_zeros(aug.A, aug.M, aug.C)),
                               sorted_eigs(np.linalg.eigvals(A3)), atol=1e-8)
    # a mode seen only through the faulty sensor is a zero: A = diag(-1, -2, -3),
    # y1 = x1 (faulty), y2 = x2 + x3  ->  the zero -1
    A = np.diag([-1.0, -2.0, -3.0])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    F = np.array([[1.0], [0.0]])
    aug = augment_single(A, C, F, 10.0)
    np.testing.assert_allclose(invariant_zeros(aug.A, aug.M, aug.C), [-1.0], atol=1e-9)
    np.testing.assert_allclose(sensor_invariant_zeros(A, C, F), [-1.0], atol=1e-12)
    # output uncertainty R enters the filter as A_f3 R (chapter 7)
    aug = augment_single(A, C, F, 10.0, R=[[0.0], [1.0]])
    np.testing.assert_array_equal(aug.Q[:, 0], [0, 0, 0, 0, 10.0])


def test_sliding_coordinates(primary3):
    """(3.72)-(3.74): C T^-1 = [0 I], T G_n = [0; P0^-1], the (1,1) block is A11 + L° A211."""
    d = primary3
    sc = sliding_coordinates(d)
    np.testing.assert_allclose(sc.T @ sc.T_inv, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(C3 @ sc.T_inv, [[0, 1, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(sc.T @ d.G_n, np.vstack([np.zeros((1, 2)), np.linalg.inv(d.P0)]),
                               atol=1e-9 * np.abs(d.G_n).max())
    np.testing.assert_allclose(sc.A11, d.A11s, atol=1e-10)


def test_secondary_augmentation_zeros_and_sliding_derivation(primary3):
    """(5.40)-(5.41): C_a M_a = A_f2 A_f1 F; the invariant zeros are eig(A) for F = I
    (Prop. 5.1).  And the fictitious system is the filtered primary sliding motion: the ideal
    sliding equations (5.27)-(5.28), driven by f_o = [sin t, 0.5 cos 2t] (an exosystem, so
    f_o' is exact), with P0^-1 nu_eq filtered by A_f1 then A_f2 (5.34), (5.38), give the z_2
    of (A_a, M_a, C_a) from [e_1(0); w(0) = 0; 0], to 1e-9 (both sides by expm)."""
    import scipy.linalg as sla

    d = primary3
    aug = augment_secondary(d, np.eye(2), 2.0, 15.0)
    np.testing.assert_allclose(aug.C @ aug.M, 30.0 * np.eye(2), atol=1e-12)
    np.testing.assert_allclose(sorted_eigs(invariant_zeros(aug.A, aug.M, aug.C)),
                               sorted_eigs(np.linalg.eigvals(A3)), atol=1e-7)
    sc = sliding_coordinates(d)
    # exosystem v = [sin t, cos t, sin 2t, cos 2t]; f = Hf v, f' = Hd v
    S = np.zeros((4, 4))
    S[0, 1], S[1, 0], S[2, 3], S[3, 2] = 1.0, -1.0, 2.0, -2.0
    Hf = np.array([[1.0, 0, 0, 0], [0, 0, 0, 0.5]])
    Hd = Hf @ S
    Af1, Af2 = 2.0 * np.eye(2), 15.0 * np.eye(2)
    k = 1
    Z = np.zeros
    # chain state [e_1; v; z1; z2]
    Ach = np.block([
        [sc.A11, sc.A12 @ Hf, Z((k, 2)), Z((k, 2))],
        [Z((4, k)), S, Z((4, 2)), Z((4, 2))],
        [-Af1 @ sc.A21, Af1 @ (Hd - sc.A22 @ Hf), -Af1, Z((2, 2))],
        [Z((2, k)), Z((2, 4)), Af2, -Af2]])
    v0 = np.array([0.0, 1.0, 0.0, 1.0])
    c0 = np.r_[0.3, v0, Af1 @ Hf @ v0, 0.0, 0.0]            # w(0) = z1(0) - A_f1 f(0) = 0
    # fictitious system [x_a; v]
    Afic = np.block([[aug.A, aug.M @ Hf], [Z((4, aug.A.shape[0])), S]])
    a0 = np.r_[0.3, 0.0, 0.0, 0.0, 0.0, v0]
    for t in (0.5, 1.7, 4.0):
        z2 = (sla.expm(Ach * t) @ c0)[-2:]
        za = aug.C @ (sla.expm(Afic * t) @ a0)[:5]
        np.testing.assert_allclose(z2, za, atol=1e-9 * max(1.0, np.abs(za).max()))


def test_filtered_once_augmentation(primary3):
    """§5.5: C_c M_c = -A_f4 A22 F and the invariant zeros are eig(A11 - A12 A22^-1 A21) (5.60)."""
    d = primary3
    sc = sliding_coordinates(d)
    aug = augment_filtered_once(d, np.eye(2), 5.0)
    np.testing.assert_allclose(aug.C @ aug.M, -5.0 * sc.A22, atol=1e-12)
    sec = sc.A11 - sc.A12 @ np.linalg.solve(sc.A22, sc.A21)
    np.testing.assert_allclose(sorted_eigs(invariant_zeros(aug.A, aug.M, aug.C)),
                               sorted_eigs(np.linalg.eigvals(sec)), atol=1e-8)


def test_filter_signals_is_exact():
    """The filter z' = -A_f z + A_f s, s linear between samples: scipy's lsim (linear
    interpolation) to 1e-10."""
    t = np.arange(200) * 0.01
    S = np.column_stack([np.sin(3 * t), np.sign(np.sin(t * 5))])
    Af = np.array([[10.0, 1.0], [0.0, 4.0]])
    Z = filter_signals(S, Af, 0.01, z0=[0.2, -0.1])
    ref = ss.lsim(ss.StateSpace(-Af, Af, np.eye(2), np.zeros((2, 2))), S, t, X0=[0.2, -0.1])[1]
    np.testing.assert_allclose(Z, ref, atol=1e-10)


def test_augmentation_bad_input(primary3):
    with pytest.raises(DesignError, match="must be stable"):
        augment_single(A3, C3, np.eye(2), -1.0)
    with pytest.raises(DesignError, match="full column rank"):
        augment_single(A3, C3, [[1.0, 2.0], [1.0, 2.0]], 5.0)
    with pytest.raises(DesignError, match="F must have p = 2 rows"):
        augment_secondary(primary3, np.eye(3), 1.0, 2.0)
    # an unstable mode seen only by the faulty sensor: no observer (Prop. 5.2)
    with pytest.raises(DesignError, match=r"unstable: 1\+0j"):
        design_sensor_smo_robust(np.diag([1.0, -2.0, -3.0]), [[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]],
                                 [[1.0], [0.0]], [[0.0], [1.0], [0.0]])


# --- chapter 6 LMIs re-derived in numpy ------------------------------------------------------

def _ch6_lmis(d, Q, gamma0=1.0, D1=None):
    """(6.41) and (6.46), built here from the design's P_c, W_sc and gamma (E_2 = 0)."""
    cf = d.canonical
    n, p, q = cf.n, cf.p, cf.q
    k = n - p
    Qc = cf.T0 @ Q
    Q1, Q2 = Qc[:k], Qc[k:]
    P = d.P_c
    P11, P12 = P[:k, :k], P[:k, k:]
    A, Cc = cf.A_c, cf.C_c
    D1 = np.eye(p) if D1 is None else D1
    kk, g, W = Q.shape[1], d.objective, d.W_sc
    E = np.hstack([-W @ cf.A21, np.zeros((q, p))])
    H = np.hstack([np.zeros((q, p)), W @ Q2])
    Bd = np.hstack([np.zeros((n, p)), Qc])
    L646 = np.block([[P @ A + A.T @ P - gamma0 * Cc.T @ np.linalg.inv(D1 @ D1.T) @ Cc, -P @ Bd, E.T],
                     [-(P @ Bd).T, -gamma0 * np.eye(p + kk), H.T],
                     [E, H, -gamma0 * np.eye(q)]])
    S = P11 @ cf.A11 + P12 @ cf.A21
    R = P11 @ Q1 + P12 @ Q2
    L641 = np.block([[S + S.T, -R, -(W @ cf.A21).T], [-R.T, -g * np.eye(kk), (W @ Q2).T],
                     [-W @ cf.A21, W @ Q2, -g * np.eye(q)]])
    return np.linalg.eigvalsh(L646).max(), np.linalg.eigvalsh(L641).max()


def _hinf(d, Q, w=np.logspace(-3, 5, 400)):
    """sup_w ||G(jw)|| of (6.35): G(s) = W_sc A21 (sI - A11s)^-1 (Q1 + L Q2) + W_sc Q2."""
    cf = d.canonical
    k = cf.n - cf.p
    Qc = cf.T0 @ Q
    Bq = Qc[:k] + d.L @ Qc[k:]
    Cg, Dg = d.W_sc @ cf.A21, d.W_sc @ Qc[k:]
    return max(np.linalg.norm(Cg @ np.linalg.solve(1j * wi * np.eye(k) - d.A11s, Bq) + Dg, 2)
               for wi in w)


@pytest.mark.parametrize("case", ["6.6.1", "6.6.2", "6.6.3"])
def test_ch6_lmis_rechecked_and_l2_gain(case, vtol_661, vtol_662, vtol_663):
    """The LMIs rebuilt independently are negative definite and agree with the design's own
    re-check; P(A - G_l C) + (.)^T < 0; G_l = gamma0 P^-1 C^T (D1 D1^T)^-1 (6.47); W_sc [0; M0]
    = I; and the reconstruction error's L2 gain (6.35), by a frequency sweep, is <= gamma."""
    if case == "6.6.1":
        d, Q = vtol_661, VT_Q
    else:
        aug, d = vtol_662 if case == "6.6.2" else vtol_663
        Q = aug.Q
    e646, e641 = _ch6_lmis(d, Q)
    assert e646 < 0 and e641 < 0
    assert e646 == pytest.approx(d.lmi_max_eig["(6.46)"], rel=1e-6, abs=1e-12)
    assert e641 == pytest.approx(d.lmi_max_eig["(6.41)"], rel=1e-6, abs=1e-12)
    c = d.checks()
    assert c["min_eig_P"] > 0 and c["max_eig_lyapunov"] < 0 and c["max_re_A0"] < 0
    np.testing.assert_allclose(d.G_l, np.linalg.solve(d.P, d.C.T), rtol=1e-6,
                               atol=1e-8 * np.abs(d.G_l).max())
    np.testing.assert_allclose(d.reconstruction @ d.C @ d.M, np.eye(d.M.shape[1]), atol=1e-8)
    assert np.all(d.sliding_poles.real < 0)
    assert _hinf(d, Q) <= d.objective * (1 + 1e-6) + 1e-9


def test_ch6_d1_and_gamma0_enter_the_gain():
    """(6.47) with D1 != I and gamma0 != 1: G_l = gamma0 P^-1 C^T (D1 D1^T)^-1."""
    D1 = np.diag([1.0, 2.0, 0.5])
    d = design_smo_robust(VT_A, VT_M, VT_C, VT_Q, D1=D1, gamma0=3.0)
    np.testing.assert_allclose(d.G_l, 3.0 * np.linalg.solve(d.P, d.C.T) @ np.linalg.inv(D1 @ D1.T),
                               rtol=1e-6, atol=1e-8 * np.abs(d.G_l).max())
    e646, e641 = _ch6_lmis(d, VT_Q, gamma0=3.0, D1=D1)
    assert e646 < 0 and e641 < 0


def test_ch6_bad_input():
    with pytest.raises(DesignError, match="infeasible.*increase gamma0"):
        design_smo_robust(VT_A, VT_M, VT_C, 2.0 * VT_M)          # matched, ||W_sc Q_2|| = 2 > gamma0
    with pytest.raises(DesignError, match="gamma0 must be a positive number"):
        design_smo_robust(VT_A, VT_M, VT_C, VT_Q, gamma0=0.0)
    with pytest.raises(DesignError, match="D1 must be a 3x3"):
        design_smo_robust(VT_A, VT_M, VT_C, VT_Q, D1=np.eye(2))
    with pytest.raises(DesignError, match="D1 must be nonsingular"):
        design_smo_robust(VT_A, VT_M, VT_C, VT_Q, D1=np.diag([1.0, 1.0, 0.0]))
    with pytest.raises(DesignError, match="Q must be an 4 x k"):
        design_smo_robust(VT_A, VT_M, VT_C, np.ones((3, 1)))


# --- simulated sensor fault reconstruction ---------------------------------------------------

def test_sensor_fault_reconstruction_simulated(vtol_663):
    """§6.6.3 / Fig 6.4 with OUR single-observer design: the uncertain VTOL plant (A + dA,
    B + dB) of (6.65) simulated exactly (1 kHz, inputs linear between samples), a fault on
    sensor 3 (pitch angle), the outputs filtered in software (z' = -20 z + 20 y, exact), the
    augmented observer run with rho = 100, delta = 1e-5 (the thesis' values).

    Stated error: |f_hat - f| < 2 % of the fault peak (0.5) throughout, with the uncertainty
    acting (a ramp, a hold, a jump to a sine)."""
    aug, d = vtol_663
    h = 1e-3
    t, f, U, Y = vtol_sensor_fault_flight(4.0, 1.0, 2.5, h)
    Z = filter_signals(Y, 20.0, h)
    run = run_smo(d, Z, U, rate_hz=1 / h, rho=100.0, delta=1e-5, x0=np.r_[np.zeros(4), Z[0]])
    f_mid = 0.5 * (f[1:] + f[:-1])                # u is held in the observer: interval mean
    err = np.abs(run.f_hat[1:, 0] - f_mid)
    assert err.max() < 0.02 * 0.5
    assert np.abs(run.e_y).max() < 1e-4                     # sliding on z


# --- reproduction of the thesis' VTOL §6.6 (notes §2.4, §3 T9-T11) ---------------------------

def test_vtol_printed_sensor_designs_identities():
    """T10 for §6.6.2/§6.6.3: rows 5-7 of the printed G_n are P_0^-1 (atol 5e-3 or rtol 1e-3
    of the largest entry, notes §3), and M_0^-1 = -1/||C_a M_a|| = -1/30, -1/||C_b M_b|| = -1/20."""
    for Gn, P0 in ((VT_GN_A, VT_P0_A), (VT_GN_B, VT_P0_B)):
        assert np.abs(np.linalg.inv(Gn[4:]) - P0).max() <= max(5e-3, 1e-3 * np.abs(P0).max())
    assert VT_WSC_A[2] == pytest.approx(-1 / 30, abs=1e-3)
    assert VT_WSC_B[2] == pytest.approx(-1 / 20, abs=1e-3)


def test_vtol_662_secondary(vtol_662):
    """§6.6.2 (A_f1 = 2 I, A_f2 = 15 I, D_1 = I, gamma_0 = 1).  Reproduced: M_0^-1 = -1/30
    (1e-3 abs).  gamma only as a bound (T11): ours 2.3e-4 < printed 3.5312e-4, both <= 1e-3;
    W_1 and the gains are solver-path dependent (docs/smo-robust.md)."""
    aug, d = vtol_662
    assert d.W_sc[0, 2] == pytest.approx(VT_WSC_A[2], abs=1e-3)
    assert d.objective <= 1e-3 and VT_GAMMA_A <= 1e-3
    np.testing.assert_allclose(aug.C @ aug.M, 30.0 * VT_F, atol=1e-12)


def test_vtol_663_single(vtol_663):
    """§6.6.3 (A_f3 = 20 I, D_1 = I, gamma_0 = 1).  Reproduced: M_0^-1 = -1/20 (1e-3 abs);
    gamma <= 1e-3 (T11; ours 6.2e-4 against the printed 4.6735e-4: not a precise target)."""
    aug, d = vtol_663
    assert d.W_sc[0, 2] == pytest.approx(VT_WSC_B[2], abs=1e-3)
    assert d.objective <= 1e-3 and VT_GAMMA_B <= 1e-3
    assert aug.A.shape == (7, 7) and d.canonical.invariant_zeros.size == 0


def test_vtol_661_gamma_tends_to_zero(vtol_661):
    """§6.6.1: the printed gamma = 8.1968e-4 is where mincx stopped: the infimum is 0.
    A loose Clarabel tolerance stops at a gamma of the printed order; the default reaches
    ~1e-8 with much larger gains and a much faster sliding pole; W_sc is the same in both
    (the well-defined part, T9)."""
    loose = design_smo_robust(VT_A, VT_M, VT_C, VT_Q, B=VT_B,
                              solver_opts={"tol_gap_abs": 1e-4, "tol_gap_rel": 1e-4, "tol_feas": 1e-4})
    tight = vtol_661
    assert tight.objective < 1e-6 < loose.objective
    assert tight.objective < VT_GAMMA
    assert np.abs(tight.G_n).max() > 10 * np.abs(loose.G_n).max()
    assert tight.sliding_poles.real.min() < 10 * loose.sliding_poles.real.min()
    np.testing.assert_allclose(loose.W_sc, tight.W_sc, atol=1e-3)
    np.testing.assert_allclose(np.sort(tight.W_sc[0, :2]), np.sort(VT_WSC[:2]), atol=1e-3)
