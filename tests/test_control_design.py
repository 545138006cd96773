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
from models import committed_trim_params


@pytest.fixture(scope="module", params=committed_trim_params())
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
    # gains on the noisy measurements (baro height, alpha vane) stay moderate: at 25 m/s the elevator
    # per metre of Z is 0.125 rad/m (0.36 in the earlier design, 10 deg RMS from 0.5 m baro noise unfiltered);
    # at 20 m/s (lower dynamic pressure) 0.30 (was 0.88)
    assert 0 < lon.K[1, 4] < (0.15 if lon.airspeed_mps >= 25 else 0.35)
    assert abs(lon.K[1, 1]) < (3.5 if lon.airspeed_mps >= 25 else 4.5) and abs(lon.K[0, 4]) < 0.02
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


def test_measurement_filter_exact_and_unbiased():
    from scipy.linalg import expm

    from uav_fdi.control.measurement_filter import (FILTER_STATE_INDEX, FilterModel, MeasurementFilter,
                                                    alpha_from_climb, climb_rate, kinematics)

    lm = load_linear_model(TRIM_DIR / trim_file_name("builtin", 25, 100))
    x0, u0 = np.asarray(lm.trim.x, float), np.asarray(lm.trim.u, float)
    fm = FilterModel(lm.A, lm.B, x0, u0)
    zi = list(FILTER_STATE_INDEX)
    # linear part of the filter is the model restricted to z, minus the injection; stable
    assert np.allclose(fm.F + fm.L, lm.A[np.ix_(zi, zi)])
    assert np.all(np.linalg.eigvals(fm.F).real < 0)
    # model derivative: zero at the trim, equal to the linear model for small offsets
    assert np.allclose(fm.derivative(x0, u0), 0.0, atol=1e-9)
    d = 1e-5 * np.array([1, 1, 100, 1, 1, 1, 1, 1, 100])
    assert np.allclose(fm.derivative(x0 + d, u0), lm.A[zi] @ d, rtol=1e-3, atol=1e-9)
    f = MeasurementFilter(0.01)
    f.reset(x0)
    f.step(x0, u0, fm)  # builds the discretisation
    M = expm(np.block([[fm.F, np.eye(5)], [np.zeros((5, 10))]]) * 0.01)
    assert np.allclose(f._Phi, M[:5, :5], atol=1e-14) and np.allclose(f._Gam, M[:5, 5:], atol=1e-14)
    # at the trim with exact measurements the filter stays at the trim
    f.reset(x0)
    for _ in range(200):
        f.step(x0, u0, fm)
    assert np.allclose(f.estimate(x0), x0, atol=1e-9)
    # a constant measurement offset is followed without bias (height: exactly, third order)
    y = x0.copy()
    y[8] -= 2.0
    y[0] += 0.01
    for _ in range(6000):
        f.step(y, u0, fm)
    assert f.estimate(y)[8] == pytest.approx(y[8], abs=1e-3)
    # kinematics: climb-rate inversion, Euler rates
    x = x0.copy()
    x[[0, 1, 3, 4]] = [0.3, 0.1, 0.05, 0.02]
    assert alpha_from_climb(climb_rate(x)[0], x) == pytest.approx(0.05, abs=1e-12)
    assert kinematics(x)[1] == pytest.approx(x[6] * np.cos(0.3) - x[7] * np.sin(0.3))


def test_filter_attenuates_sensor_noise():
    """Steady white noise at the sensor sigmas: the fed-back estimate is 10-30 times quieter."""
    from uav_fdi.control.measurement_filter import MeasurementFilter
    from uav_fdi.runtime.sensors import NOISE_SIGMA

    ap = Autopilot.from_trim_files("builtin")
    fm = ap.filter_model(25.0)
    p = ap.points[1]
    f = MeasurementFilter(0.01)
    f.reset(p.x0)
    rng = np.random.default_rng(0)
    est = []
    for _ in range(3000):
        y = p.x0 + NOISE_SIGMA * rng.standard_normal(9)
        est.append(f.estimate(y))
        f.step(y, p.u0, fm)
    err = np.array(est[500:]) - p.x0
    ratio = err.std(axis=0) / NOISE_SIGMA
    assert np.all(ratio[[0, 1, 2, 3, 8]] < 0.2) and ratio[4] < 0.3, ratio
