"""Longitudinal and lateral eigenstructure designs on the aircraft's linear models."""

import numpy as np
import pytest

from uav_fdi.control.autopilot import Autopilot, ReferenceFilter, rate_feedforward
from uav_fdi.control.lateral import coordinated_turn_offsets, design_lateral
from uav_fdi.control.longitudinal import design_longitudinal
from uav_fdi.dynamics.turbulence import DrydenTurbulence, dryden_parameters
from uav_fdi.errors import DesignError, UserInputError
from uav_fdi.linear.linearize import load_linear_model, trim_file_name
from uav_fdi.control.autopilot import TRIM_DIR


def _models():
    out = []
    for b in ("builtin", "jsbsim"):
        for v in (20, 25, 30):
            p = TRIM_DIR / trim_file_name(b, v, 100)
            if p.is_file():
                out.append(pytest.param(p, id=f"{b}-{v}"))
    return out


@pytest.fixture(scope="module", params=_models())
def designs(request):
    lm = load_linear_model(request.param)
    return lm, design_longitudinal(lm), design_lateral(lm)


def test_assigned_eigenvalues_to_1e8_relative(designs):
    _, lon, lat = designs
    for d in (lon, lat):
        cl = np.linalg.eigvals(d.closed_loop_matrix)
        for lam in d.eigenvalues:
            assert np.min(np.abs(cl - lam)) / abs(lam) < 1e-8


def test_decoupling_eigenvectors_and_split_surfaces(designs):
    _, lon, lat = designs
    # all masked entries are met exactly (two masked entries, two-dimensional subspaces), Dutch roll within 10 deg
    assert np.nanmax(lon.result.angles_deg) < 1e-6
    names = np.array(lat.mode_names)
    assert np.nanmax(lat.result.angles_deg[names != "dutch_roll"]) < 1e-6
    assert np.nanmax(lat.result.angles_deg[names == "dutch_roll"]) < 10.0
    # left/right halves: equal elevator rows, opposite aileron rows, bounded gains
    assert np.allclose(lon.K[1], lon.K[2], atol=1e-9 * np.abs(lon.K).max())
    assert np.allclose(lat.K[0], -lat.K[1], atol=1e-9 * np.abs(lat.K).max())
    assert np.abs(lon.K_aug).max() < 15 and np.abs(lat.K_aug).max() < 5
    assert lon.result.condition_number < 1e4 and lat.result.condition_number < 1e3


def test_closed_loop_step_decoupling_linear(designs):
    """Linear augmented loop: V reference barely moves Z and vice versa."""
    _, lon, _ = designs
    from scipy.linalg import expm

    Acl = lon.closed_loop_matrix
    n = Acl.shape[0]
    dt, steps = 0.05, 600
    Ad = expm(Acl * dt)
    for ref_i, out_i, other_i in ((5, 0, 4), (6, 4, 0)):  # xi_V <- V ref, xi_Z <- Z ref
        # integral injection: d xi/dt = r - y; step r = 1 enters as B_r
        Br = np.zeros(n)
        Br[ref_i] = 1.0
        M = expm(np.block([[Acl, Br[:, None]], [np.zeros((1, n + 1))]]) * dt)
        x = np.zeros(n)
        ys = []
        for _ in range(steps):
            x = M[:n, :n] @ x + M[:n, n]
            ys.append(x.copy())
        ys = np.array(ys)
        assert abs(ys[-1, out_i] - 1.0) < 1e-3
        assert np.abs(ys[:, other_i]).max() < 0.05 * (25.0 if other_i == 0 else 1.0)
    assert Ad.shape == (n, n)


def test_gains_match_between_backends():
    a = TRIM_DIR / trim_file_name("builtin", 25, 100)
    b = TRIM_DIR / trim_file_name("jsbsim", 25, 100)
    if not b.is_file():
        pytest.skip("no committed JSBSim trim file")
    la, lb = load_linear_model(a), load_linear_model(b)
    for f in (design_longitudinal, design_lateral):
        Ka, Kb = f(la).K_aug, f(lb).K_aug
        assert np.abs(Ka - Kb).max() < 0.05 * np.abs(Ka).max()


def test_bad_eigenvalue_requests():
    lm = load_linear_model(TRIM_DIR / trim_file_name("builtin", 25, 100))
    with pytest.raises(DesignError, match="unknown mode"):
        design_longitudinal(lm, {"phugoid": (-1.0, -2.0)})
    with pytest.raises(DesignError, match="give 2 short_period"):
        design_longitudinal(lm, {"airspeed": (-1.0,)})


def test_turn_feedforward_is_a_coordinated_equilibrium():
    lm = load_linear_model(TRIM_DIR / trim_file_name("builtin", 25, 100))
    dx, du = coordinated_turn_offsets(lm)
    assert np.allclose((lm.A @ dx + lm.B @ du)[[0, 4, 5, 7]], 0.0, atol=1e-9)
    assert dx[7] == pytest.approx(9.80665 / 25.0, rel=0.05)  # r = g phi / V
    F = rate_feedforward(lm)
    assert F.shape == (4, 2)


def test_schedule_interpolates_between_designs():
    ap = Autopilot.from_trim_files("builtin")
    g20, g25, g225 = ap.scheduled(20.0), ap.scheduled(25.0), ap.scheduled(22.5)
    assert np.allclose(g225["K_lon"], 0.5 * (g20["K_lon"] + g25["K_lon"]))
    assert np.allclose(ap.scheduled(10.0)["K_lon"], g20["K_lon"])  # clamped
    with pytest.raises(UserInputError):
        Autopilot([], np.zeros(6), np.ones(6), 0.01)


def test_prefilter_exact_step_response():
    f = ReferenceFilter([2.0], 0.01)
    f.reset([0.0])
    for _ in range(100):
        f.step([1.0])
    t, w = 1.0, 2.0
    assert f.value[0] == pytest.approx(1 - (1 + w * t) * np.exp(-w * t), abs=1e-12)


def test_dryden_statistics_and_levels():
    sig, L = dryden_parameters("moderate", 100.0)
    assert sig[2] == pytest.approx(0.1 * 30 * 0.514444)
    assert L[2] == pytest.approx(100.0)
    g = DrydenTurbulence("moderate", 25.0, 100.0, dt=0.05, n=400, seed=3)
    x = np.array([g.step() for _ in range(200)])  # (200, 400, 3)
    std = x.reshape(-1, 3).std(axis=0)
    assert np.allclose(std, sig, rtol=0.08)
    assert np.all(DrydenTurbulence("none", 25.0, 100.0, 0.01).step() == 0.0)
    with pytest.raises(UserInputError, match="turbulence: unknown level 'gale'"):
        DrydenTurbulence("gale", 25.0, 100.0, 0.01)
    a = DrydenTurbulence("light", 25.0, 100.0, 0.01, seed=5).step()
    b = DrydenTurbulence("light", 25.0, 100.0, 0.01, seed=5).step()
    assert np.array_equal(a, b)
