"""PUMA560 three-joint model: properties, and the cross-check against the Robotics Toolbox.

Reference: notes ``uidfo-and-robot-observers.md`` §4.7 and §5.2 item 6.  The Robotics Toolbox
for Python (``roboticstoolbox-python``, in the test extra) computes M, C and G by its own
recursive Newton-Euler from link data: its shipped ``Puma560`` (standard DH, the 8/95
consensus data) and, built here from the notes' table §4.7 (b), Corke's AKB link data
(modified DH, ``mdl_puma560akb``).  Joints 4-6 are locked at 0.
"""

import numpy as np
import pytest
import roboticstoolbox as rtb
from numpy.testing import assert_allclose
from roboticstoolbox import DHRobot, RevoluteMDH

from uav_fdi.robots.puma560 import (AKB_1986, CORKE_AKB_LINKS, Puma560, computed_torque, desired_trajectory, fault_profile,
                                    fault_profile_rate, fit_akb_constants, phi1)

PI = np.pi
# the shipped standard-DH Puma560's joint zero differs from AKB's: q_rtb = q_akb + (0, pi, pi)
STD_OFFSET = np.array([0.0, PI, PI])


def _akb_robot():
    return DHRobot([RevoluteMDH(d=d, a=a, alpha=al, m=m, r=r, I=I, Jm=Jm, G=G)
                    for d, a, al, m, r, I, Jm, G in CORKE_AKB_LINKS], name="puma560akb")


def _sample(robot, Q, QD, offset=np.zeros(3)):
    """M, C, G of the first three joints from the toolbox, joints 4-6 at 0."""
    z = np.zeros(3)
    M = np.array([robot.inertia(np.r_[q + offset, z])[:3, :3] for q in Q])
    G = np.array([robot.gravload(np.r_[q + offset, z])[:3] for q in Q])
    C = np.array([robot.coriolis(np.r_[q + offset, z], np.r_[qd, z])[:3, :3] for q, qd in zip(Q, QD)])
    return M, C, G


def _motor(robot):
    return [L.G ** 2 * L.Jm for L in robot.links[:3]]


def _rel(a, b):
    """Largest difference over the configurations, relative to the largest reference value, per entry."""
    return np.abs(a - b).max(axis=0) / np.abs(b).max(axis=0)


@pytest.fixture(scope="module")
def configs():
    rng = np.random.default_rng(560)
    return rng.uniform(-PI, PI, (30, 3)), rng.uniform(-PI, PI, (40, 3)), rng.uniform(-2.0, 2.0, (40, 3))


@pytest.fixture(scope="module")
def toolbox(configs):
    Qfit, Q, QD = configs
    out = {}
    for name, robot, off in (("standard", rtb.models.DH.Puma560(), STD_OFFSET), ("akb", _akb_robot(), np.zeros(3))):
        Mf, _, Gf = _sample(robot, Qfit, np.zeros_like(Qfit), off)
        consts, res = fit_akb_constants(Qfit, Mf, Gf, _motor(robot))
        out[name] = dict(constants=consts, residual=res, ref=_sample(robot, Q, QD, off))
    return out


# ---- fault profile (notes §5.2 item 1) --------------------------------------------------
def test_fault_profile_eq3():
    tf, rate = 10.0, np.array([0.5, 2.0, 10.0])
    assert_allclose(fault_profile(tf, tf, rate), 0.0, atol=0)
    assert_allclose(fault_profile(tf - 1e-9, tf, rate), 0.0, atol=0)
    assert_allclose(fault_profile(tf + 1.0 / rate, tf, rate), 1.0 - np.exp(-1.0), rtol=1e-14)
    assert_allclose(fault_profile(tf + 60.0, tf, rate), 1.0, atol=1e-12)
    assert_allclose(fault_profile(tf + 1e-6, tf, np.inf), 1.0, atol=0)            # abrupt: a step
    assert fault_profile(tf + 1e-3, tf, 1e6) > 0.999                               # the limit of large rates
    t = tf + 0.37
    h = 1e-6
    fd = (fault_profile(t + h, tf, rate) - fault_profile(t - h, tf, rate)) / (2 * h)
    assert_allclose(fault_profile_rate(t, tf, rate), fd, rtol=1e-7)


# ---- model properties -------------------------------------------------------------------
def test_mass_symmetric_positive_definite_over_random_configurations():
    Q = np.random.default_rng(1).uniform(-PI, PI, (500, 3))
    M = Puma560().mass(Q)
    assert_allclose(M, np.swapaxes(M, -1, -2), atol=0)
    assert np.linalg.eigvalsh(M).min() > 0.1


def test_analytic_mass_derivatives_equal_complex_step():
    Q = np.random.default_rng(2).uniform(-PI, PI, (50, 3))
    m = Puma560()
    assert_allclose(m.mass_derivatives(Q), m.mass_derivatives_complex_step(Q), atol=1e-14)


def test_mdot_minus_2c_skew_symmetric():
    rng = np.random.default_rng(3)
    m = Puma560()
    q, qd = rng.uniform(-PI, PI, (20, 3)), rng.uniform(-2, 2, (20, 3))
    h = 1e-6  # M' by central differences along q + t qd, independent of the analytic derivatives
    Mdot = (m.mass(q + h * qd) - m.mass(q - h * qd)) / (2 * h)
    S = Mdot - 2 * m.coriolis(q, qd)
    assert np.abs(S + np.swapaxes(S, -1, -2)).max() < 1e-8
    S = m.mass_rate(q, qd) - 2 * m.coriolis(q, qd)
    assert np.abs(S + np.swapaxes(S, -1, -2)).max() < 1e-13


def test_computed_torque_gives_the_commanded_acceleration():
    m = Puma560()
    rng = np.random.default_rng(4)
    q, qd = rng.uniform(-1, 1, (5, 3)), rng.uniform(-1, 1, (5, 3))
    q_d, qd_d, qdd_d = desired_trajectory(rng.uniform(0, 10, 5))
    tau = computed_torque(m, q, qd, q_d, qd_d, qdd_d, kp=100.0, kd=20.0)
    v = qdd_d + 20.0 * (qd_d - qd) + 100.0 * (q_d - q)
    assert_allclose(m.forward_dynamics(q, qd, tau), v, atol=1e-10)


def test_phi1_is_eq57():
    q, qd = np.array([0.3, -0.2, 0.5]), np.array([0.1, 0.4, -0.7])
    expect = [10 * 0.3 ** 3 + 0.5 * 0.4 + 10 * 0.5, 1.24 * -0.2 + 0.04 * 0.4 + 0.6 * np.sin(-0.7),
              0.6 * np.sin(0.3) + 5 * 0.5 + 3 * np.sin(0.5)]
    assert_allclose(phi1(q, qd), expect, rtol=1e-15)


# ---- cross-check against the Robotics Toolbox ---------------------------------------------
@pytest.mark.parametrize("name", ["standard", "akb"])
def test_akb_structure_reproduces_the_toolbox(toolbox, configs, name):
    """AKB formulas + Christoffel C with constants fitted from the toolbox's M and G match its RNE on fresh configurations.

    The fit uses one entry per constant (see ``fit_akb_constants``) at 30 configurations; the
    check is every entry of M, C (not fitted at all) and G at 40 other configurations.
    """
    t = toolbox[name]
    assert t["residual"] < 1e-10
    Mr, Cr, Gr = t["ref"]
    _, Q, QD = configs
    m = Puma560(t["constants"])
    # 2 % was asked; the structure is exact, so the agreement is at rounding level
    assert np.abs(m.mass(Q) - Mr).max() / np.abs(Mr).max() < 1e-12
    assert np.abs(m.gravity(Q) - Gr).max() / np.abs(Gr).max() < 1e-12
    assert np.abs(m.coriolis(Q, QD) - Cr).max() / np.abs(Cr).max() < 1e-12


def test_fitted_akb_data_constants_match_the_published_ones(toolbox):
    """Notes §5.2 item 6: Corke's AKB link data give g1..g4 and I4, I5, I7-I13 of AKB 1986 within 2 %."""
    f, k = toolbox["akb"]["constants"], AKB_1986
    pairs = {  # fitted (small constants absorbed) vs the published combination it stands for
        "g1": (f.g1, k.g1), "g2+g5": (f.g2, k.g2 + k.g5), "g3": (f.g3, k.g3), "g4": (f.g4, k.g4),
        "I4": (f.I4, k.I4), "I5+I16": (f.I5, k.I5 + k.I16), "I7+I21+2I15": (f.I7, k.I7 + k.I21 + 2 * k.I15),
        "I8-I18": (f.I8, k.I8 - k.I18), "I9": (f.I9, k.I9), "I10+2I22": (f.I10, k.I10 + 2 * k.I22),
        "I11": (f.I11, k.I11), "I12": (f.I12, k.I12), "I13": (f.I13, k.I13),
        "Im1": (f.Im1, k.Im1), "Im2": (f.Im2, k.Im2), "I2": (f.I2, k.I2),
    }
    for name, (got, want) in pairs.items():
        assert abs(got / want - 1) < 0.02, (name, got, want)
    # the documented disagreements (notes §4.7 (a)): I1 9 %, I3 16 %, I6 6 % (ours: I6 + 2 I15 vs 0.316)
    assert 0.07 < f.I1 / k.I1 - 1 < 0.11
    assert 0.14 < f.I3 / k.I3 - 1 < 0.18
    assert -0.08 < f.I6 / (k.I6 + 2 * k.I15) - 1 < -0.04


def test_published_akb_model_against_the_toolbox(toolbox, configs):
    """The paper's model (AKB 1986 constants) against the toolbox's RNE of Corke's AKB data.

    Within 2 % for G and for every M and C entry that does not carry I1, I3 or I6; those
    entries differ by what the constants' disagreement predicts.
    """
    Mr, Cr, Gr = toolbox["akb"]["ref"]
    _, Q, QD = configs
    m = Puma560()
    rM, rG = _rel(m.mass(Q), Mr), _rel(m.gravity(Q)[:, 1:], Gr[:, 1:])
    Cm = m.coriolis(Q, QD)
    rC = np.abs(Cm - Cr).max(axis=0) / np.abs(Cr).max()
    assert rG.max() < 0.02
    assert np.abs(m.gravity(Q)[:, 0]).max() == 0 and np.abs(Gr[:, 0]).max() < 1e-12
    for i, j in [(0, 1), (0, 2), (1, 1), (2, 2)]:
        assert rM[i, j] < 0.02, (i, j, rM[i, j])
    assert 0.04 < rM[0, 0] < 0.09          # M11: I1 and I3
    assert 0.02 < rM[1, 2] < 0.04          # M23: I6
    for i, j in [(0, 2), (1, 1), (1, 2), (2, 0), (2, 1)]:
        assert rC[i, j] < 0.02, (i, j, rC[i, j])
    assert 0.05 < rC[0, 0] < 0.12 and 0.05 < rC[0, 1] < 0.12   # C11, C12, C21 carry dM11/dq (I3)
