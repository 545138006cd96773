"""Special coordinate basis: structure, rebuild, zeros against SLICOT ab08nd."""

import numpy as np

from models import hidden_system
import pytest
from numpy.testing import assert_allclose

from uav_fdi.errors import DesignError, UserInputError
from uav_fdi.observers import (aerosonde_like_linear_model, invariant_zeros_ab08nd,
                               observability_staircase, sensor_matrix,
                               special_coordinate_basis, STATE_NAMES)


def hidden_scb_system(rng, zeros_minus=(-2.0, -3.0), zeros_zero=(), zeros_plus=(0.7,),
                      n_b=2, p_b=1, q=3, observable_plus=False):
    """A system built in SCB form with known zeros, hidden by random transformations."""
    return hidden_system(rng, zeros_minus, zeros_zero, zeros_plus, n_b, p_b, q, observable_plus)


def rel(a, b):
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300)


@pytest.mark.parametrize("seed", range(20))
def test_blocks_rebuild_system_and_zeros_match_ab08nd(seed):
    rng = np.random.default_rng(seed)
    zm = tuple(-rng.uniform(0.5, 5.0, size=rng.integers(0, 3)))
    zp = tuple(rng.uniform(0.2, 3.0, size=rng.integers(0, 2)))
    z0 = (0.0,) if seed % 4 == 0 else ()
    n_b = int(rng.integers(1, 4))
    p_b = int(rng.integers(1, n_b + 1))
    q = int(rng.integers(1, 4))
    A, G, C = hidden_scb_system(rng, zm, z0, zp, n_b=n_b, p_b=p_b, q=q)
    scb = special_coordinate_basis(A, G, C)
    assert scb.dims == {"a_minus": len(zm), "a_zero": len(z0), "a_plus": len(zp),
                        "b": n_b, "c": 0, "d": q}
    A2, G2, C2 = scb.rebuild()
    assert rel(A2, A) < 1e-10
    assert rel(G2, G) < 1e-10
    assert rel(C2, C) < 1e-10
    assert scb.structure_residual < 1e-10
    # zeros: the constructed ones, and ab08nd's, to 1e-8
    assert scb.invariant_zeros.size == scb.zeros_ab08nd.size == len(zm + z0 + zp)
    assert_allclose(scb.invariant_zeros, scb.zeros_ab08nd, atol=1e-8)
    assert_allclose(np.sort(scb.invariant_zeros.real), np.sort(zm + z0 + zp), atol=1e-8)
    # block semantics: stable / imaginary axis / unstable
    s = scb.slices
    assert np.all(np.linalg.eigvals(scb.blocks["A_aa_minus"]).real < 0) if len(zm) else True
    assert np.all(np.linalg.eigvals(scb.blocks["A_aa_plus"]).real > 0) if len(zp) else True
    assert np.linalg.norm(scb.blocks["E_da_plus"]) < 1e-9 * np.linalg.norm(A)
    # Gamma2 orthogonal, G_bar = [0; I], C_bar = [[0, I], [C_b, 0]]
    assert_allclose(scb.Gamma2.T @ scb.Gamma2, np.eye(C.shape[0]), atol=1e-12)
    assert_allclose(scb.G_bar[s["d"]], np.eye(q), atol=1e-10)
    assert np.abs(scb.G_bar[: n_b + len(zm + z0 + zp)]).max(initial=0) < 1e-10
    # Kronecker structure: left invertible (no right indices), left indices sum to n_b
    ab = scb.conditioning["ab08nd"]
    assert ab["kronr"] == []
    assert sum(ab["kronl"]) == n_b


def test_observable_unstable_zero_appears_in_E_da_plus():
    rng = np.random.default_rng(7)
    A, G, C = hidden_scb_system(rng, (-1.0,), (), (0.5,), observable_plus=True)
    scb = special_coordinate_basis(A, G, C)
    assert scb.dims["a_plus"] == 1
    assert np.linalg.norm(scb.blocks["E_da_plus"]) > 1e-3
    A2, _, _ = scb.rebuild()
    assert rel(A2, A) < 1e-10


def test_chen_patton_system_has_no_zeros():
    A = np.array([[-1.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, -1.0]])
    E = np.array([[-1.0], [0.0], [0.0]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    scb = special_coordinate_basis(A, E, C)
    assert scb.dims == {"a_minus": 0, "a_zero": 0, "a_plus": 0, "b": 2, "c": 0, "d": 1}
    assert scb.invariant_zeros.size == 0
    assert invariant_zeros_ab08nd(A, E, C)["zeros"].size == 0


def test_aircraft_full_state_is_trivial_and_reduced_sets_are_not():
    A, B = aerosonde_like_linear_model()
    G = B[:, [0, 1, 3]]
    scb = special_coordinate_basis(A, G, np.eye(9))
    assert scb.dims == {"a_minus": 0, "a_zero": 0, "a_plus": 0, "b": 6, "c": 0, "d": 3}
    assert scb.conditioning["cond_Gamma1"] < 1e3
    # without beta: C_b is 5 x 6, not square
    C = sensor_matrix([s for s in STATE_NAMES if s != "beta"])
    scb = special_coordinate_basis(A, G, C)
    assert scb.blocks["C_b"].shape == (5, 6)
    assert rel(scb.rebuild()[0], A) < 1e-10
    # without V: a stable invariant zero appears (x_a^- block)
    C = sensor_matrix([s for s in STATE_NAMES if s != "V"])
    scb = special_coordinate_basis(A, G, C)
    assert scb.dims["a_minus"] == 1 and scb.dims["b"] == 5
    assert_allclose(scb.invariant_zeros, scb.zeros_ab08nd, atol=1e-8)
    # without Z: the altitude integrator is an imaginary-axis zero (x_a^0)
    C = sensor_matrix([s for s in STATE_NAMES if s != "Z"])
    scb = special_coordinate_basis(A, G, C)
    assert scb.dims["a_zero"] == 1
    assert abs(scb.invariant_zeros[0]) < 1e-8


def test_staircase_separates_unobservable_part():
    A = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]])
    C = np.array([[1.0, 1.0, 0.0]])
    Z, n_o = observability_staircase(A, C, 1e-12)
    assert n_o == 2
    Az = Z.T @ A @ Z
    assert np.abs(Az[1:, :1]).max() < 1e-12
    assert np.abs((C @ Z)[:, :1]).max() < 1e-12
    assert_allclose(Az[0, 0], 3.0)


def test_rank_condition_i_violation_is_rejected():
    # unknown input acts on an unmeasured state only: CG = 0
    A = np.array([[0.0, 1.0], [-1.0, -1.0]])
    G = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    with pytest.raises(DesignError, match=r"condition \(i\) rank\(CG\) = rank\(G\) fails"):
        special_coordinate_basis(A, G, C)


def test_rank_deficient_G_and_C_are_rejected():
    A = -np.eye(3)
    with pytest.raises(DesignError, match="G must have full column rank"):
        special_coordinate_basis(A, np.ones((3, 2)), np.eye(3))
    with pytest.raises(DesignError, match="C must have full row rank"):
        special_coordinate_basis(A, np.eye(3)[:, :1], np.ones((2, 3)))
    with pytest.raises(UserInputError, match="G must have 3 rows"):
        special_coordinate_basis(A, np.ones((2, 1)), np.eye(3))
    with pytest.raises(UserInputError, match="NaN or infinite"):
        special_coordinate_basis(A * np.nan, np.eye(3)[:, :1], np.eye(3))
