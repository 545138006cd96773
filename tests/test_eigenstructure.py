"""Tests for uav_fdi.control.eigenstructure."""

import warnings

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.signal import place_poles

from uav_fdi.control.eigenstructure import (
    allowable_subspace,
    assign_eigenstructure,
    augment_with_integrators,
    eigenvector_angle_deg,
    split_augmented_gain,
    uncontrollable_eigenvalues,
)
from uav_fdi.errors import DesignError

# ------------------------------------------------------------------ helpers


def random_case(rng, specify=0.5):
    """Random controllable (A, B) with mixed real / complex-pair eigenvalues.

    Single-input cases are kept to n <= 4 and all real parts are distinct and
    0.5 apart, and single-input B is redrawn while cond(ctrb) > 1e3: with
    m = 1 the eigenvectors are unique, and random 5..9 state (or nearly
    uncontrollable) single-input problems are often so ill conditioned that
    no method (scipy place_poles included) reaches 1e-8.
    """
    m = int(rng.integers(1, 5))
    n = int(rng.integers(3, 5 if m == 1 else 10))
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    while m == 1 and np.linalg.cond(np.hstack(
            [np.linalg.matrix_power(A, k) @ B for k in range(n)])) > 1e3:
        B = rng.standard_normal((n, m))  # redraw nearly uncontrollable single inputs
    npair = int(rng.integers(0, n // 2 + 1))
    nreal = n - 2 * npair
    re = -0.5 * np.sort(rng.choice(np.arange(1, 16), size=npair + nreal, replace=False))
    lam = [complex(x) for x in re[:nreal]]
    for s in re[nreal:]:
        w = rng.uniform(0.5, 4.0)
        lam += [s + 1j * w, s - 1j * w]
    lam = np.array(lam, dtype=complex)
    rng.shuffle(lam)
    vecs, masks = [], []
    for lv in lam:
        if lv.imag < 0 or rng.random() >= specify:
            vecs.append(None)
            masks.append(None)
            continue
        v = rng.standard_normal(n) + (1j * rng.standard_normal(n) if lv.imag else 0)
        mk = rng.random(n) < 0.6
        mk[rng.choice(n, 2, replace=False)] = True
        vecs.append(v)
        masks.append(mk)
    return A, B, lam, vecs, masks


def rel_eig_error(res):
    return np.max(np.abs(res.closed_loop_eigenvalues - res.eigenvalues)
                  / np.abs(res.eigenvalues))


def check_in_subspaces(A, B, res, tol=1e-8):
    n = A.shape[0]
    for i, lam in enumerate(res.eigenvalues):
        v = res.eigenvectors[:, i]
        Nv, Nw = res.allowable_v[i], res.allowable_w[i]
        # the returned basis is a basis of the allowable subspace
        assert np.allclose((A - lam * np.eye(n)) @ Nv, B @ Nw, atol=1e-9)
        assert np.allclose(Nv.conj().T @ Nv, np.eye(Nv.shape[1]), atol=1e-9)
        # the achieved vector lies in it ...
        vn = v / np.linalg.norm(v)
        assert np.linalg.norm(vn - Nv @ (Nv.conj().T @ vn)) < tol
        # ... and [A - lam I, -B][v; K v] = 0
        r = np.hstack([A - lam * np.eye(n), -B]) @ np.concatenate([vn, res.K @ vn])
        assert np.linalg.norm(r) < tol * max(1.0, np.linalg.norm(res.K))


def lateral_uav():
    """Plausible small-UAV lateral model at 25 m/s, states [phi, beta, p, r].

    Inputs [aileron_right, aileron_left, rudder] (rad).  The two ailerons act
    antisymmetrically, so B has rank 2, as in any pure lateral linearisation.
    """
    g, V = 9.81, 25.0
    A = np.array([
        [0.0, 0.0, 1.0, 0.0],
        [g / V, -0.55, 0.0, -0.985],
        [0.0, -18.0, -11.5, 2.4],
        [0.0, 9.5, -0.7, -1.3],
    ])
    B = np.array([
        [0.0, 0.0, 0.0],
        [-0.002, 0.002, 0.08],
        [28.0, -28.0, 1.8],
        [-1.1, 1.1, -9.0],
    ])
    return A, B


# ------------------------------------------------------------ eigenvalues


def test_random_systems_eigenvalues_and_subspaces():
    """>= 100 seeded random systems, n 3..9, m 1..4, mixed real/complex."""
    rng = np.random.default_rng(0)
    ncomplex = 0
    sizes = set()
    for _ in range(150):
        A, B, lam, vecs, masks = random_case(rng)
        res = assign_eigenstructure(A, B, lam, vecs, masks)
        assert rel_eig_error(res) < 1e-8
        assert np.allclose(res.eigenvalues, lam)
        assert np.isrealobj(res.K)
        check_in_subspaces(A, B, res)
        ncomplex += int(np.any(lam.imag != 0))
        sizes.add((A.shape[0], B.shape[1]))
    assert ncomplex > 50
    assert {n for n, _ in sizes} == set(range(3, 10))
    assert {m for _, m in sizes} == {1, 2, 3, 4}


def test_aircraft_lateral_eigenstructure():
    """Roll / spiral decoupled from sideslip, Dutch roll decoupled from roll."""
    A, B = lateral_uav()
    x = np.nan
    lam = [-8.0, -0.6, -2.0 + 2.0j, -2.0 - 2.0j]
    vecs = [
        [1.0, 0.0, x, x],            # roll: no sideslip
        [1.0, 0.0, x, x],            # spiral: no sideslip
        [0.0, 1.0, 0.0, x],          # Dutch roll: no bank, no roll rate
        None,
    ]
    res = assign_eigenstructure(A, B, lam, vecs)
    assert rel_eig_error(res) < 1e-8
    check_in_subspaces(A, B, res)
    # rank-2 B: subspaces are 2-D; the gain uses the ailerons antisymmetrically
    assert all(Nv.shape[1] == 2 for Nv in res.allowable_v)
    assert np.allclose(res.K[0], -res.K[1], atol=1e-10)
    # two masked entries per mode fit in the 2-D subspaces: exact decoupling
    assert np.all(res.angles_deg < 1e-6)
    assert np.allclose(res.eigenvectors[[0, 2], 2], 0.0, atol=1e-12)  # no phi, p in DR
    assert np.allclose(res.eigenvectors[1, :2], 0.0, atol=1e-12)  # no beta in roll/spiral
    # over-specified roll vector (r = 0 too): not achievable, best fit reported
    over = assign_eigenstructure(A, B, lam, [[1.0, 0.0, -8.0, 0.0], None, None, None])
    assert 1e-3 < over.angles_deg[0] < 90.0
    assert rel_eig_error(over) < 1e-8
    assert "cond(V)" in res.summary()


def test_aircraft_lateral_full_rank_and_pi():
    """Asymmetric ailerons (full rank B) and a PI loop on bank angle."""
    A, B = lateral_uav()
    B = B.copy()
    B[3, 0] = -1.6  # extra adverse yaw of the right aileron
    lam = [-8.0, -0.6, -2.0 + 2.0j, -2.0 - 2.0j]
    res = assign_eigenstructure(A, B, lam)
    assert rel_eig_error(res) < 1e-8
    Aa, Ba = augment_with_integrators(A, B, [1.0, 0.0, 0.0, 0.0])
    lam_a = lam + [-1.5]
    res_a = assign_eigenstructure(Aa, Ba, lam_a, [None, None, [0, 1, 0, np.nan, np.nan],
                                                  None, None])
    assert rel_eig_error(res_a) < 1e-8
    Kx, Ki = split_augmented_gain(res_a.K, 4)
    assert Kx.shape == (3, 4) and Ki.shape == (3, 1)
    Acl = np.block([[A - B @ Kx, -B @ Ki], [-np.array([[1.0, 0, 0, 0]]), np.zeros((1, 1))]])
    assert np.allclose(np.sort_complex(np.linalg.eigvals(Acl)),
                       np.sort_complex(np.array(lam_a)), rtol=1e-8)
    # zero steady-state bank error: the DC gain from r to phi is one
    Br = np.vstack([np.zeros((4, 1)), [[1.0]]])
    dc = -np.array([[1.0, 0, 0, 0, 0]]) @ np.linalg.solve(Acl, Br)
    assert dc[0, 0] == pytest.approx(1.0, rel=1e-9)


# ------------------------------------------------------------ eigenvectors


@pytest.mark.parametrize("seed", range(30))
def test_achievable_desired_vectors_are_reproduced(seed):
    rng = np.random.default_rng(1000 + seed)
    A, B, lam, _, _ = random_case(rng)
    n = A.shape[0]
    vecs, masks = [], []
    for i, lv in enumerate(lam):
        Nv, _ = allowable_subspace(A, B, lv)
        if lv.imag < 0:
            vecs.append(None)
            masks.append(None)
            continue
        z = rng.standard_normal(Nv.shape[1])
        if lv.imag:
            z = z + 1j * rng.standard_normal(Nv.shape[1])
        v = Nv @ z
        vecs.append(v.real if lv.imag == 0 else v)
        mk = np.ones(n, bool) if i % 2 else (rng.random(n) < 0.7)
        mk[rng.choice(n, 2, replace=False)] = True
        masks.append(mk)
    res = assign_eigenstructure(A, B, lam, vecs, masks)
    assert rel_eig_error(res) < 1e-8
    assert np.all(res.angles_deg < 1e-6)
    full = [i for i, mk in enumerate(masks) if mk is not None and mk.all()]
    assert np.all(res.angles_full_deg[full] < 1e-6)


@pytest.mark.parametrize("seed", range(6))
def test_masked_least_squares_is_optimal(seed):
    """Compare with scipy.optimize over the real subspace coordinates."""
    rng = np.random.default_rng(2000 + seed)
    n, m = 6, 2
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    lam = np.array([-1.0, -2.0 + 1.5j, -2.0 - 1.5j, -3.0, -4.0, -5.0])
    vecs = [rng.standard_normal(n), rng.standard_normal(n) + 1j * rng.standard_normal(n),
            None, rng.standard_normal(n), None, None]
    masks = [rng.random(n) < 0.7 for _ in range(n)]
    for mk in masks:
        mk[:3] = True  # >= 3 masked entries: overdetermined, unique optimum
    masks[2] = masks[4] = masks[5] = None
    res = assign_eigenstructure(A, B, lam, vecs, masks)

    for i in (0, 1, 3):
        d, mk = np.asarray(vecs[i], complex), masks[i]
        Nv = res.allowable_v[i]
        d_ = Nv.shape[1]

        def cost(x):
            z = x[:d_] + 1j * x[d_:]
            return np.sum(np.abs((Nv @ z - d)[mk]) ** 2)

        best = min(
            (minimize(cost, rng.standard_normal(2 * d_), method="BFGS",
                      options={"gtol": 1e-12}) for _ in range(3)),
            key=lambda r: r.fun,
        )
        ours = np.sum(np.abs((res.eigenvectors[:, i] - d)[mk]) ** 2)
        assert ours <= best.fun + 1e-9
        assert ours == pytest.approx(best.fun, rel=1e-6, abs=1e-10)
        # and no other achievable vector on the masked entries does better
        for _ in range(20):
            z = rng.standard_normal(d_) + 1j * rng.standard_normal(d_)
            assert ours <= cost(np.concatenate([z.real, z.imag]))


def test_free_vectors_are_well_conditioned():
    # with B = I every vector is achievable: free vectors come out orthogonal
    rng = np.random.default_rng(5)
    A = rng.standard_normal((5, 5))
    res = assign_eigenstructure(A, np.eye(5), [-1, -2, -3, -4, -5])
    assert res.condition_number == pytest.approx(1.0, abs=1e-8)
    # comparable to scipy's robust pole placement (which maximises |det X|)
    ratios = []
    for _ in range(60):
        A, B, lam, _, _ = random_case(rng, specify=0.0)
        if B.shape[1] == 1:
            continue
        res = assign_eigenstructure(A, B, lam)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            X = place_poles(A, B, lam).X
        ratios.append(res.condition_number / np.linalg.cond(X / np.linalg.norm(X, axis=0)))
    assert np.median(ratios) < 2.0


def test_repeated_eigenvalue_up_to_m_is_non_defective():
    rng = np.random.default_rng(7)
    A = rng.standard_normal((5, 5))
    B = rng.standard_normal((5, 2))
    lam = [-2.0, -2.0, -1 + 1j, -1 - 1j, -3.0]
    res = assign_eigenstructure(A, B, lam)
    Acl = A - B @ res.K
    assert np.linalg.matrix_rank(Acl + 2 * np.eye(5), tol=1e-7) == 3  # two eigenvectors
    assert np.allclose(np.sort_complex(np.linalg.eigvals(Acl)), np.sort_complex(lam),
                       rtol=1e-6)  # a double eigenvalue is only ~sqrt(eps) sensitive


def test_listed_uncontrollable_mode_is_kept():
    A = np.array([[-1.0, 1.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, -3.0]])
    B = np.array([[0.0], [1.0], [0.0]])
    assert np.allclose(uncontrollable_eigenvalues(A, B), [-3.0])
    res = assign_eigenstructure(A, B, [-2.0, -3.0, -4.0])
    assert rel_eig_error(res) < 1e-10


def test_angle_helper():
    assert eigenvector_angle_deg([1, 0], [0, 2]) == pytest.approx(90.0)
    assert eigenvector_angle_deg([1j, 1j], [-1, -1]) == pytest.approx(0.0, abs=1e-12)
    assert eigenvector_angle_deg([1, 5], [1, -3], mask=[True, False]) == 0.0
    assert np.isnan(eigenvector_angle_deg([0, 1], [1, 0], mask=[True, False]))



# ------------------------------------------------------ published examples

KNV_A = np.array([[1.380, -0.2077, 6.715, -5.676],
                  [-0.5814, -4.290, 0.0, 0.6750],
                  [1.067, 4.273, -6.654, 5.893],
                  [0.0480, 4.273, 1.343, -2.104]])
KNV_B = np.array([[0.0, 5.679], [1.136, 1.136], [0.0, 0.0], [-3.146, 0.0]])
KNV_P = np.array([-0.2, -0.5, -5.0566, -8.6659])


def test_knv_example_1():
    """Kautsky, Nichols & Van Dooren (1985), "Robust pole assignment in linear
    state feedback", Int. J. Control 41(5), section 4, example 1 (the chemical
    reactor; matrices as in scipy.signal.place_poles' docstring and tests).

    With two inputs and every eigenvector fully specified K is unique, so
    feeding in the eigenvectors of scipy's KNV0 solution must give scipy's
    gain, whose value scipy's docstring prints:
    [[0.20071427, -0.96665799, 0.24066128, -0.10279785],
     [0.50587268, 0.57779091, 0.51795763, -0.41991442]].
    """
    published = np.array([[0.20071427, -0.96665799, 0.24066128, -0.10279785],
                          [0.50587268, 0.57779091, 0.51795763, -0.41991442]])
    fsf = place_poles(KNV_A, KNV_B, KNV_P, method="KNV0")
    res = assign_eigenstructure(KNV_A, KNV_B, fsf.requested_poles, fsf.X.real)
    assert np.allclose(res.K, fsf.gain_matrix, rtol=1e-8, atol=1e-8 * np.abs(res.K).max())
    assert np.allclose(res.K, published, atol=1e-8)
    assert np.all(res.angles_deg < 1e-6)
    assert rel_eig_error(res) < 1e-8
    # free eigenvectors: same eigenvalues, well conditioned
    free = assign_eigenstructure(KNV_A, KNV_B, KNV_P)
    assert rel_eig_error(free) < 1e-8
    assert free.condition_number < 10.0


@pytest.mark.parametrize("case", ["car", "six_by_five"])
def test_place_poles_complex_examples(case):
    """Complex-pole examples from scipy's test_place_poles (Jaulin,
    "Automatique pour la robotique", iSTE, pp. 184-185, linearised car; and
    scipy's 6x6 / 5-input Monte-Carlo case).  With the YT eigenvectors fully
    specified K must equal place_poles' gain."""
    if case == "car":
        A = np.array([[0, 7, 0, 0], [0, 0, 0, 7 / 3.0], [0, 0, 0, 0], [0, 0, 0, 0]], float)
        B = np.array([[0, 0], [0, 0], [1, 0], [0, 1]], float)
        P = np.array([-3, -1, -2 - 1j, -2 + 1j])
    else:
        A = np.array([-2148, -2902, -2267, -598, -1722, -1829, -165, -283, -2546,
                      -167, -754, -2285, -543, -1700, -584, -2978, -925, -1300,
                      -1583, -984, -386, -2650, -764, -897, -517, -1598, 2, -1709,
                      -291, -338, -153, -1804, -1106, -1168, -867, -2297],
                     float).reshape(6, 6)
        B = np.array([-108, -374, -524, -1285, -1232, -161, -1204, -672, -637,
                      -15, -483, -23, -931, -780, -1245, -1129, -1290, -1502,
                      -952, -1374, -62, -964, -930, -939, -792, -756, -1437,
                      -491, -1543, -686], float).reshape(6, 5)
        P = np.array([-25 - 29j, -25 + 29j, 31 - 42j, 31 + 42j, 33 - 41j, 33 + 41j])
    with np.errstate(divide="ignore", invalid="ignore"):
        fsf = place_poles(A, B, P)
    res = assign_eigenstructure(A, B, fsf.requested_poles, fsf.X)
    assert np.allclose(res.K, fsf.gain_matrix, rtol=0, atol=1e-8 * np.abs(res.K).max())
    assert rel_eig_error(res) < 1e-8
    assert np.all(res.angles_deg < 1e-6)


# ------------------------------------------------------------- errors


def test_error_sizes():
    A, B = lateral_uav()
    lam = [-8.0, -0.6, -2 + 2j, -2 - 2j]
    with pytest.raises(DesignError, match="A must be a square"):
        assign_eigenstructure(A[:, :3], B, lam)
    with pytest.raises(DesignError, match="B must have n = 4 rows"):
        assign_eigenstructure(A, B[:3], lam)
    with pytest.raises(DesignError, match="n = 4 values"):
        assign_eigenstructure(A, B, lam[:3])
    with pytest.raises(DesignError, match="desired eigenvector #0 must have n = 4"):
        assign_eigenstructure(A, B, lam, [[1, 0, 0], None, None, None])
    with pytest.raises(DesignError, match="one entry per eigenvalue"):
        assign_eigenstructure(A, B, lam, [None, None])
    with pytest.raises(DesignError, match="mask #1 must have n = 4"):
        assign_eigenstructure(A, B, lam, [None, [1, 0, 0, 0], None, None],
                              [None, [True, True], None, None])
    with pytest.raises(DesignError, match="masks as a 2-D array"):
        assign_eigenstructure(A, B, lam, np.eye(4), np.ones((4, 3), bool))
    with pytest.raises(DesignError, match="nan/inf on masked entries"):
        assign_eigenstructure(A, B, lam, [[1, np.nan, 0, 0], None, None, None],
                              [np.ones(4, bool), None, None, None])
    with pytest.raises(DesignError, match="zero on all masked entries"):
        assign_eigenstructure(A, B, lam, [[0, 0, np.nan, np.nan], None, None, None])
    with pytest.raises(DesignError, match="without desired_eigenvectors"):
        assign_eigenstructure(A, B, lam, None, [None] * 4)


def test_error_missing_conjugate():
    A, B = lateral_uav()
    with pytest.raises(DesignError, match=r"no complex-conjugate partner.*add"):
        assign_eigenstructure(A, B, [-8.0, -0.6, -2 + 2j, -2 - 3j])


def test_error_uncontrollable_mode():
    A = np.array([[-1.0, 1.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, -3.0]])
    B = np.array([[0.0], [1.0], [0.0]])
    with pytest.raises(DesignError, match=r"uncontrollable eigenvalue -3.*PBH.*include it"):
        assign_eigenstructure(A, B, [-2.0, -4.0, -5.0])
    # augmented system whose tracked output has a zero at s = 0
    with pytest.raises(DesignError, match="transmission zero at s = 0"):
        augment_with_integrators(np.diag([-1.0, -2.0]), [[1.0], [1.0]], [1.0, -2.0])
    Aa, Ba = augment_with_integrators(np.diag([-1.0, -2.0]), [[1.0], [1.0]], [1.0, -2.0],
                                      check=False)
    with pytest.raises(DesignError, match="uncontrollable eigenvalue"):
        assign_eigenstructure(Aa, Ba, [-1.0, -2.5, -3.0])


def test_error_repeated_beyond_inputs():
    A, B = lateral_uav()  # rank B = 2
    with pytest.raises(DesignError, match=r"requested 3 times.*rank B = 2.*separate"):
        assign_eigenstructure(A, B, [-2.0, -2.0, -2.0, -5.0])
    rng = np.random.default_rng(3)
    with pytest.raises(DesignError, match=r"requested 2 times.*m = 1"):
        assign_eigenstructure(rng.standard_normal((3, 3)), rng.standard_normal((3, 1)),
                              [-1.0, -1.0, -2.0])


def test_error_singular_V_names_vectors():
    rng = np.random.default_rng(4)
    A = rng.standard_normal((4, 4))
    B = rng.standard_normal((4, 2))
    d = rng.standard_normal(4)
    with pytest.raises(DesignError, match=r"linearly dependent.*#0.*#1"):
        assign_eigenstructure(A, B, [-2.0, -2.0, -3.0, -4.0], [d, d, None, None])
    with pytest.raises(DesignError, match="not complex conjugates"):
        assign_eigenstructure(A, B, [-1 + 1j, -1 - 1j, -3.0, -4.0],
                              [d + 1j * d[::-1], d, None, None])


def test_augmentation_shapes_and_errors():
    A, B = lateral_uav()
    Aa, Ba = augment_with_integrators(A, B, np.eye(4)[:2])
    assert Aa.shape == (6, 6) and Ba.shape == (6, 3)
    assert np.array_equal(Aa[4:, :4], -np.eye(4)[:2]) and not Ba[4:].any()
    with pytest.raises(DesignError, match="at most m outputs"):
        augment_with_integrators(A, B[:, :1], np.eye(4)[:2])
    with pytest.raises(DesignError, match="C_track must be p x n"):
        augment_with_integrators(A, B, np.ones((1, 3)))
    with pytest.raises(DesignError, match="cannot be split"):
        split_augmented_gain(np.ones((3, 4)), 4)
