"""Built-in 6-DOF: trim, linearisation, appendix-C formulas, modes, batching."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uav_fdi.dynamics.builtin import BuiltinBackend
from uav_fdi.errors import TrimError, UserInputError
from uav_fdi.linear.appendix_c import appendix_c_matrices
from uav_fdi.linear.isolability import PAPER_GROUPS, isolability_report
from uav_fdi.linear.linearize import LinearModel, linearize
from uav_fdi.linear.modes import named_modes
from uav_fdi.linear.trim import trim

CONDITIONS = [(20.0, 0.0), (25.0, 0.0), (30.0, 0.0), (25.0, 30.0)]


@pytest.fixture(scope="module")
def plant():
    return BuiltinBackend("aerosonde")


@pytest.fixture(scope="module")
def models(plant):
    return {c: linearize(plant, trim(plant, c[0], 100.0, math.radians(c[1]))) for c in CONDITIONS}


@pytest.mark.parametrize("cond", CONDITIONS)
def test_trim_residuals_below_1e6(models, cond):
    tp = models[cond].trim
    assert tp.max_residual < 1e-6
    assert tp.x[4] == 0.0  # coordinated
    assert tp.u[3] == tp.u[4] and tp.u[1] == -tp.u[2]  # symmetric split surfaces
    if cond[1]:
        # g tan(phi) / V holds for zero lateral specific force; with beta = 0 the rudder's and
        # ailerons' side force leave a small lateral force, so allow 3 %
        assert tp.psi_dot_rad_s == pytest.approx(9.80665 * math.tan(math.radians(cond[1])) / cond[0], rel=3e-2)


def test_trim_below_stall_fails_clearly(plant):
    with pytest.raises(TrimError, match=r"airspeed_mps=8.*below the stall speed of about 11.\d m/s"):
        trim(plant, 8.0, 100.0)


@pytest.mark.parametrize("bad, match", [(-5.0, "airspeed_mps: must be positive"), (float("nan"), "finite")])
def test_bad_airspeed(plant, bad, match):
    with pytest.raises(UserInputError, match=match):
        trim(plant, bad, 100.0)


@pytest.mark.parametrize("cond", CONDITIONS)
def test_appendix_c_matches_finite_differences(plant, models, cond):
    lm = models[cond]
    A, B = appendix_c_matrices(plant.ac, lm.x0, lm.u0)
    for analytic, fd in ((A, lm.A), (B, lm.B)):
        big = np.abs(fd) > 1e-3 * np.abs(fd).max()
        rel = np.abs(analytic - fd)[big] / np.abs(fd)[big]
        assert rel.max() < 0.01
        # the small entries agree too, in absolute terms (only the neglected Z column differs)
        assert np.abs(analytic - fd)[~big].max() < 2e-3 * np.abs(fd).max()


def test_linear_model_json_roundtrip(tmp_path, models):
    lm = models[(25.0, 0.0)]
    p = lm.save(tmp_path / "lm.json")
    back = LinearModel.from_dict(__import__("json").loads(p.read_text()))
    assert_allclose(back.A, lm.A, rtol=0, atol=0)
    assert_allclose(back.B, lm.B, rtol=0, atol=0)
    ss = back.to_statespace()
    assert ss.nstates == 9 and ss.ninputs == 6
    assert_allclose(ss.A, lm.A)


@pytest.mark.parametrize("cond", CONDITIONS[:3])
def test_named_modes_are_physical(models, cond):
    m = named_modes(models[cond].A)
    assert m["short_period"]["natural_frequency_rad_s"] > 5 * m["phugoid"]["natural_frequency_rad_s"]
    assert 0.2 < m["short_period"]["damping"] < 1.0
    assert 0.0 < m["phugoid"]["damping"] < 0.3
    assert m["roll"]["eigenvalues"][0][0] < -5.0
    assert 0.05 < m["dutch_roll"]["damping"] < 0.5
    assert abs(m["spiral"]["eigenvalues"][0][0]) < 0.5


@pytest.mark.parametrize("cond", CONDITIONS[:3])
def test_left_and_right_actuators_are_separable(models, cond):
    rep = isolability_report(models[cond].A, models[cond].B)
    assert rep["rank_B"] == 6
    assert rep["min_column_angle_deg"] > 3.0, rep["column_angles_deg"]
    for g, spec in zip(rep["groups"], PAPER_GROUPS):
        assert g["inputs"] == list(spec) and g["rank_B"] == 3 and g["rank_CB"] == 3
        assert g["invariant_zeros"] == []  # C = I: no invariant zeros (reference notes §2.5)


def test_batch_equals_one_by_one(plant, models):
    rng = np.random.default_rng(7)
    N = 1000
    tp = models[(25.0, 0.0)].trim
    x0 = tp.x + rng.normal(scale=[0.05, 0.02, 1.0, 0.02, 0.02, 0.1, 0.1, 0.1, 2.0], size=(N, 9))
    cmds = tp.u + rng.normal(scale=[0.05, 0.02, 0.02, 0.02, 0.02, 0.02], size=(N, 6))
    batch = BuiltinBackend(plant.ac, n=N)
    batch.reset(x0, np.tile(tp.u, (N, 1)))
    batch.set_commands(cmds)
    batch.step(10)
    got = batch.full_state()
    for i in range(N):
        one = BuiltinBackend(plant.ac, n=1)
        one.reset(x0[i], tp.u)
        one.set_commands(cmds[i])
        one.step(10)
        assert np.abs(one.full_state() - got[i]).max() <= 1e-12 * max(1.0, np.abs(got[i]).max())


def test_actuators_lag_rate_and_position_limits(plant):
    p = BuiltinBackend(plant.ac, rate_hz=100.0)
    tp = trim(plant, 25.0, 100.0)
    p.reset(tp.x, tp.u)
    cmd = tp.u.copy()
    cmd[5] = math.radians(60.0)  # beyond the 25 deg limit
    p.set_commands(cmd)
    p.step(1)
    rate = plant.ac.rate_limits[5]
    assert p.actuator_positions()[5] == pytest.approx(tp.u[5] + rate / 100.0)  # rate limited first step
    p.step(200)
    assert p.actuator_positions()[5] == pytest.approx(plant.ac.u_max[5])
    # a small command follows the first-order lag exactly
    p.reset(tp.x, tp.u)
    cmd = tp.u.copy()
    cmd[3] += math.radians(0.5)
    p.set_commands(cmd)
    p.step(5)
    tau = plant.ac.time_constants_s[3]
    expected = tp.u[3] + math.radians(0.5) * (1 - math.exp(-0.05 / tau))
    assert p.actuator_positions()[3] == pytest.approx(expected, rel=1e-12)
