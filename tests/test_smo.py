"""Sliding mode observer design after C. P. Tan's thesis.

Reproduction targets and tolerances are those of
``shared/reference/sliding-mode-observers.md`` §2-§3 (T3-T10).  Thesis
numbers are quoted as printed; "computed" values in the notes are regression
targets only.
"""

import numpy as np
import pytest

from uav_fdi.errors import DesignError
from uav_fdi.observers.sliding_mode.canonical import CanonicalForm, canonical_form
from uav_fdi.observers.sliding_mode import (Disc, Sector, Strip, design_smo, design_smo_robust,
                                          in_region)
from uav_fdi.observers.sliding_mode.examples import (
    AC_A, AC_B, AC_C, AC_Ac, AC_Mc, AC_Cc, W_491, V_49, LO_491, P0_491, A11S_491, GL_491, GN_491,
    THESIS, VT_A, VT_B, VT_C, VT_M, VT_Q, VT_GN, VT_P0, VT_WSC, VT_GAMMA)

def sort_eigs(e):
    e = np.asarray(e, dtype=complex)
    return e[np.lexsort((np.round(e.imag, 6), np.round(e.real, 6)))]


def assert_eigs(ours, printed, rtol):
    a, b = sort_eigs(ours), sort_eigs(printed)
    assert a.shape == b.shape
    np.testing.assert_allclose(a, b, rtol=rtol, atol=2e-4)


def assert_matrix(ours, printed, rtol=1e-3, atol=5e-3):
    """Notes §3 T4: atol 5e-3 or rtol 1e-3 of the largest entry."""
    tol = max(atol, rtol * np.abs(printed).max())
    assert np.abs(np.asarray(ours) - printed).max() <= tol


@pytest.fixture(scope="module")
def printed_cf():
    return CanonicalForm.from_canonical(AC_Ac, AC_Mc, AC_Cc)


@pytest.fixture(scope="module")
def designs(printed_cf):
    out = {}
    for name, (W, kw, *_rest) in THESIS.items():
        out[name, "printed"] = design_smo(AC_Ac, AC_Mc, AC_Cc, W=W, V=V_49, canonical=printed_cf, **kw)
        out[name, "fresh"] = design_smo(AC_A, AC_B, AC_C, W=W, V=V_49, **kw)
    return out


# --- T3: canonical form ---------------------------------------------------------------------

def test_aircraft_canonical_form_invariants():
    """T3: invariant zero -2.0722, eig(A_c) = eig(A), C_c = [0 T], M_c = [0; M0]."""
    cf = canonical_form(AC_A, AC_B, AC_C)
    assert (cf.n, cf.p, cf.q, cf.r) == (7, 4, 2, 1)
    np.testing.assert_allclose(cf.invariant_zeros.real, [-2.0722], atol=1e-4)
    np.testing.assert_allclose(cf.zeros_ab08nd.real, [-2.0722], atol=1e-4)
    np.testing.assert_allclose(sort_eigs(np.linalg.eigvals(cf.A_c)),
                               sort_eigs(np.linalg.eigvals(AC_A)), atol=1e-8)
    np.testing.assert_allclose(cf.T.T @ cf.T, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(cf.C_c, np.hstack([np.zeros((4, 3)), cf.T]), atol=1e-12)
    np.testing.assert_allclose(cf.T0 @ cf.T0_inv, np.eye(7), atol=1e-10)
    np.testing.assert_allclose(cf.C_c @ cf.T0, AC_C, atol=1e-10)
    assert np.abs(cf.M_c[:5]).max() == 0.0
    assert abs(np.linalg.det(cf.M0)) > 1.0
    np.testing.assert_allclose(cf.A211[:, :cf.r], 0.0)          # A211 = [0 A21o]
    # same canonical form as printed up to signed permutations inside the blocks
    np.testing.assert_allclose(np.sort(np.abs(cf.T).ravel()), np.sort(np.abs(AC_Cc[:, 3:]).ravel()),
                               atol=1e-4)
    np.testing.assert_allclose(np.sort(np.abs(cf.M0).ravel()), np.sort(np.abs(AC_Mc[5:]).ravel()),
                               atol=1e-4)
    np.testing.assert_allclose(np.sort(np.abs(cf.A_c).ravel()), np.sort(np.abs(AC_Ac).ravel()),
                               atol=1e-4)


def test_printed_canonical_form_is_recognised(printed_cf):
    assert printed_cf.r == 1
    np.testing.assert_allclose(printed_cf.invariant_zeros.real, [-2.0722])


# --- T4-T8: chapter 4 designs ---------------------------------------------------------------

def test_491_matrices_from_printed_canonical_form(designs):
    """T4: L^o, P_0, A11 + L^o A211, G_l, G_n of §4.9.1 (canonical coordinates)."""
    d = designs["4.9.1", "printed"]
    assert d.status == "optimal"
    assert_matrix(d.Lo, LO_491)
    assert_matrix(d.P0, P0_491)
    assert_matrix(d.A11s, A11S_491)
    assert_matrix(d.G_l_c, GL_491)
    assert_matrix(d.G_n_c, GN_491)
    # G_l = G_n V^{-1} = 5 G_n; only to ~1e-4 here because the printed T is orthogonal
    # only to its 4 printed decimals (T^T T - I ~ 2e-5)
    np.testing.assert_allclose(d.G_n_c, d.G_l_c / 5.0, atol=5e-4)


def test_491_P0_is_basis_free(designs):
    """T4: P_0 lives in output coordinates: the fresh canonical form gives it too."""
    assert_matrix(designs["4.9.1", "fresh"].P0, P0_491)


@pytest.mark.parametrize("name", list(THESIS))
@pytest.mark.parametrize("source", ["printed", "fresh"])
def test_eigenvalues_reproduce_thesis(designs, name, source):
    """T4-T7: lambda(A - G_l C) and the sliding poles of §4.9.1, §4.9.3-§4.9.6.

    The thesis' "-70.6303" in §4.9.6 is an OCR/print error for -70.3606
    (§4.9.1's list is right); we test against the list.
    """
    W, kw, lam_err, lam_sl, rtol, _ = THESIS[name]
    d = designs[name, source]
    assert_eigs(d.error_poles, lam_err, rtol)
    assert_eigs(d.sliding_poles, lam_sl, 1e-3)


@pytest.mark.parametrize("name", list(THESIS))
def test_trace_regression(designs, name):
    """T8: optimal trace(X) (computed in the notes, not printed in the thesis)."""
    assert designs[name, "printed"].objective == pytest.approx(THESIS[name][5], rel=1e-3)


def test_region_designs_satisfy_regions(designs):
    """T6/T7: sliding poles in the disc and half plane; A - G_l C in strip and sector."""
    for src in ("printed", "fresh"):
        d5 = designs["4.9.5", src]
        assert in_region(d5.sliding_poles, Disc(-2.0, 1.0)) and in_region(d5.sliding_poles,
                                                                           Strip(upper=-2.0 + 1e-6))
        d6 = designs["4.9.6", src]
        assert in_region(d6.error_poles, Strip(-30.0, -2.0)) and in_region(d6.error_poles,
                                                                           Sector(45.0))
        np.testing.assert_allclose(sort_eigs(d6.sliding_poles)[:2], [-2.1582 - 0.0749j,
                                                                     -2.1582 + 0.0749j], atol=1e-3)


def test_weights_move_sliding_poles_as_the_thesis_says(designs):
    """§4.9.3/§4.9.4: W11 x 10 speeds the sliding poles up, W22 x 10 slows them down."""
    base = designs["4.9.1", "fresh"].sliding_poles.real
    assert designs["4.9.3", "fresh"].sliding_poles.real.max() < base.max() - 0.4
    assert designs["4.9.4", "fresh"].sliding_poles.real.max() > base.max() + 0.3


@pytest.mark.parametrize("name", list(THESIS))
def test_lmis_hold_numerically_on_examples(designs, name):
    """Every LMI matrix, rebuilt in numpy from the solution, is negative definite."""
    for src in ("printed", "fresh"):
        d = designs[name, src]
        assert max(d.lmi_max_eig.values()) < 0
        assert d.lyapunov_max_eig < 0
        A0 = d.A - d.G_l @ d.C
        assert np.linalg.eigvalsh(d.P).min() > 0
        assert np.linalg.eigvalsh(d.P @ A0 + A0.T @ d.P).max() < 0
        tol = 1e-6 if src == "fresh" else 5e-3      # printed T orthogonal to 4 d.p. only
        np.testing.assert_allclose(d.P @ d.G_n, d.C.T, atol=tol)       # (4.17)
        np.testing.assert_allclose(d.C @ d.G_n, np.linalg.inv(d.P0), atol=tol)
        assert d.solve_time > 0


# --- random feasible systems ----------------------------------------------------------------

def _random_feasible(rng):
    """Gaussian (A, M, C), A shifted so that max Re eig(A) is in [-1, 0.5] (mildly
    unstable plants included), invariant zeros with Re < -0.05.  Unshifted Gaussian A
    with W = V = I gives about 1 in 15 problems so badly scaled (P ~ 1e-4 I) that
    Clarabel's solution fails the numerical re-check; design_smo then raises."""
    while True:
        n = int(rng.integers(3, 7))
        p = int(rng.integers(1, n))
        q = int(rng.integers(1, p + 1))
        R = rng.normal(size=(n, n))
        A = R - (np.linalg.eigvals(R).real.max() - rng.uniform(-1.0, 0.5)) * np.eye(n)
        M = rng.normal(size=(n, q))
        C = rng.normal(size=(p, n))
        try:
            return A, M, C, canonical_form(A, M, C, zero_margin=0.05)
        except DesignError:
            continue              # square with unstable zeros: redraw


def test_lmi_solution_verified_on_random_systems():
    """>= 50 seeded random feasible systems: the LMIs, the Lyapunov inequality and
    P G_n = C^T hold when rechecked numerically; sliding and error poles stable."""
    rng = np.random.default_rng(8)
    n_ok = 0
    for i in range(60):
        A, M, C, cf = _random_feasible(rng)
        kw = {}
        if i % 5 == 4:
            kw = {"modified": True}
        elif i % 5 == 3:
            kw = {"sliding_regions": [Strip(upper=-0.05)]}
        d = design_smo(A, M, C, W=np.eye(A.shape[0]), V=np.eye(C.shape[0]), canonical=cf, **kw)
        assert max(d.lmi_max_eig.values()) < 0
        A0 = A - d.G_l @ C
        assert np.linalg.eigvalsh(d.P).min() > 0
        assert np.linalg.eigvalsh(d.P @ A0 + A0.T @ d.P).max() < 0
        np.testing.assert_allclose(d.P @ d.G_n, C.T, atol=1e-6 * max(1, np.abs(d.P).max()))
        assert np.all(d.error_poles.real < 0)
        assert np.all(d.sliding_poles.real < 0)
        if cf.r:
            # the invariant zeros are always part of the sliding motion
            z = cf.invariant_zeros
            assert all(np.min(np.abs(d.sliding_poles - zi)) < 1e-6 * max(1, abs(zi)) for zi in z)
        n_ok += 1
    assert n_ok >= 50


# --- rejection of infeasible requests -------------------------------------------------------

def test_rank_CM_deficient_rejected():
    C_bad = AC_C[2:]                 # bank angle and washout only: CM = 0
    with pytest.raises(DesignError, match=r"rank\(CM\) = 0 < q = 2"):
        canonical_form(AC_A, AC_B, C_bad)
    with pytest.raises(DesignError, match=r"rank\(CM\)"):
        design_smo(AC_A, AC_B, C_bad)


def test_p_less_than_q_rejected():
    with pytest.raises(DesignError, match=r"rank\(CM\) = 1 < q = 2"):
        design_smo(AC_A, AC_B, AC_C[:1])


def test_unstable_invariant_zero_rejected():
    # (s - 1) / ((s + 1)(s + 2)): invariant zero at +1
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    with pytest.raises(DesignError, match=r"unstable invariant zeros of \(A, M, C\): 1"):
        design_smo(A, [[0.0], [1.0]], [[-1.0, 1.0]])


def test_infeasible_region_reported():
    """The invariant zero -2.0722 is always a sliding pole: a disc far away is infeasible."""
    with pytest.raises(DesignError, match="infeasible"):
        design_smo(AC_A, AC_B, AC_C, W=W_491, V=V_49, sliding_regions=[Disc(-100.0, 1.0)])


def test_bad_weights_rejected():
    with pytest.raises(DesignError, match="positive definite"):
        design_smo(AC_A, AC_B, AC_C, W=-np.eye(7))
    with pytest.raises(DesignError, match="modified=True"):
        design_smo(AC_A, AC_B, AC_C, error_regions=[Strip(upper=-1.0)])


def test_w_in_original_coordinates():
    """A scalar W is the same in both coordinate systems only if T0 is orthogonal; the
    option maps it by T0 W T0^T and gives a valid design."""
    d = design_smo(AC_A, AC_B, AC_C, W=0.08 * np.eye(7), V=V_49, w_coordinates="original")
    assert max(d.lmi_max_eig.values()) < 0 and np.all(d.error_poles.real < 0)


def test_vtol_printed_identities():
    """T10: C G_n = P_0^{-1} (so P_0 C G_n = I up to the printed rounding), G_l = G_n,
    and M_0^{-1} = -1/||CM||."""
    np.testing.assert_allclose(VT_P0 @ (VT_C @ VT_GN), np.eye(3), atol=2.5e-3)
    assert VT_WSC[2] == pytest.approx(-1.0 / np.linalg.norm(VT_C @ VT_M), abs=1e-4)


@pytest.fixture(scope="module")
def vtol_design():
    return design_smo_robust(VT_A, VT_M, VT_C, VT_Q, B=VT_B)


def test_vtol_robust_design(vtol_design):
    """T9: W_sc and gamma of §6.6.1.

    Does NOT reproduce: the printed gamma = 8.1968e-4.  The infimum of gamma is
    0 (approached by pushing the sliding pole to -infinity); Clarabel stops at
    gamma ~ 1e-8 with gains ~ 4e5, the thesis' mincx stopped earlier.  So only
    gamma <= 1e-3 < printed is tested, and W_sc, which is pinned down by
    W_sc Q_2 = 0 and M_0^{-1} (its W_1 entries come out in the other order,
    a choice of basis of the p - q outputs).  G_l, G_n, P_0 are solver-path
    dependent and are not compared.
    """
    d = vtol_design
    assert d.objective <= 1e-3 and d.objective < VT_GAMMA
    np.testing.assert_allclose(np.sort(d.W_sc[0, :2]), np.sort(VT_WSC[:2]), atol=1e-3)
    assert d.W_sc[0, 2] == pytest.approx(VT_WSC[2], abs=1e-3)
    np.testing.assert_allclose(d.reconstruction @ (VT_C @ VT_M), [[1.0]], atol=1e-9)
    np.testing.assert_allclose(d.reconstruction, [[2.2614, 0.0, -0.5952]], atol=1e-3)
    assert max(d.lmi_max_eig.values()) < 0 and d.lyapunov_max_eig < 0
    np.testing.assert_allclose(d.G_l, d.G_n, rtol=1e-6, atol=1e-6 * np.abs(d.G_n).max())


def test_robust_design_needs_p_greater_than_q():
    with pytest.raises(DesignError, match="n > p > q"):
        design_smo_robust(np.diag([-1.0, -2.0]), [[1.0], [0.0]], [[1.0, 0.0]], [[0.0], [1.0]])
