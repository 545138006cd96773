"""The sensor monitor's one implementation: one flight is the batch of one, and the assembled parts are their parts.

* a batch of flights with different sensor faults (a gyro bias, a pitot bias, a frozen vane, a frozen gyro,
  an attitude step, a barometer drift against the GPS, none) equals the same flights each on its own monitor,
  row for row, over 2500 steps: the returned measurements, every statistic, the alarm, the inhibit mask, the
  corrected body-x force, and at the end each flight's report (isolation, its time, candidates, estimate);
* the stacked complementary filters (kinematic phi and theta, thrust axis, climb rate) and the baro-GPS
  low-pass equal each filter written from its defining equations and stepped on floats;
* the aerodynamic model the monitor evaluates (``AeroModel``, its linear part one matrix product) equals
  the model written term by term from its equations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_fdi.aircraft.params import load_aircraft
from uav_fdi.diagnosis.sensor_monitor import SensorMonitor, SensorMonitorSettings
from uav_fdi.dynamics.aero import AeroModel
from uav_fdi.dynamics.atmosphere import isa_density
from uav_fdi.dynamics.interface import flight_path_sine

D = math.pi / 180.0
DT = 0.01


@pytest.fixture(scope="module")
def trimmed():
    from uav_fdi.dynamics.builtin import BuiltinBackend
    from uav_fdi.linear.trim import trim

    plant = BuiltinBackend()
    tp = trim(plant, 25.0, 100.0, 0.0)
    plant.reset(tp.x, tp.u)
    return tp, np.asarray(plant.specific_force(), float)


#: (name, fault applied to the measurement y (9,) at step k, the isolation expected); faults from step 500 (5 s).
FAULTS = [
    ("none", lambda y, k: y, None),
    ("q bias +2 deg/s", lambda y, k: _add(y, 6, 2 * D, k), "sensor:q"),
    ("pitot bias +3 m/s", lambda y, k: _add(y, 2, 3.0, k), "sensor:V"),
    ("alpha vane frozen", lambda y, k: _hold(y, 3, 0.07, k), "sensor:alpha"),
    ("p gyro frozen", lambda y, k: _hold(y, 5, 0.0, k), "sensor:p"),
    ("theta step -2.5 deg", lambda y, k: _add(y, 1, -2.5 * D, k), "sensor:theta"),
    ("baro drift 1 m/s", lambda y, k: _add(y, 8, -1.0 * max(0.0, (k - 500) * DT), k), None),
]


def _add(y, j, v, k):
    if k >= 500:
        y[j] += v
    return y


def _hold(y, j, v, k):
    if k >= 500:
        y[j] = v
    return y


def _inputs(trimmed, n_steps):
    """Measurements, specific force, u_exp, u_hat and GPS height per step and flight: trim plus noise, a slow
    bank and pitch manoeuvre, each flight's fault."""
    tp, f0 = trimmed
    rng = np.random.default_rng(11)
    N = len(FAULTS)
    t = np.arange(n_steps) * DT
    Y = np.broadcast_to(tp.x, (n_steps, N, 9)).copy()
    Y[:, :, 0] += 5 * D * np.sin(0.3 * t)[:, None]  # a slow roll and pitch, with the gyros that make them
    Y[:, :, 5] += 5 * D * 0.3 * np.cos(0.3 * t)[:, None]
    Y[:, :, 1] += 1 * D * np.sin(0.2 * t)[:, None]
    Y[:, :, 6] += 1 * D * 0.2 * np.cos(0.2 * t)[:, None]
    Y += rng.normal(0.0, 1.0, Y.shape) * np.array([0.2 * D, 0.2 * D, 0.2, 0.5 * D, 0.5 * D, 0.13 * D, 0.13 * D,
                                                      0.13 * D, 0.5])
    for i, (_, fault, _) in enumerate(FAULTS):
        for k in range(n_steps):
            Y[k, i] = fault(Y[k, i], k)
    F = f0 + rng.normal(0.0, 0.05, (n_steps, N, 3))
    U = np.broadcast_to(tp.u, (n_steps, N, 6)).copy()
    UH = U + rng.normal(0.0, 1e-3, U.shape)
    HG = -tp.x[8] + rng.normal(0.0, 0.3, (n_steps, N))
    return t, Y, F, U, UH, HG


def _same_report(a, b, name):
    """Two reports equal (the fault estimate to 1e-12 of its size)."""
    a, b = dict(a), dict(b)
    ea, eb = a.pop("fault_estimate"), b.pop("fault_estimate")
    assert a == b, name
    assert (ea is None) == (eb is None), name
    if ea is not None:
        assert ea["unit"] == eb["unit"] and ea["value"] == pytest.approx(eb["value"], rel=1e-12, abs=1e-12), name


def test_batch_equals_single_flights_row_for_row(trimmed):
    n_steps = 2500
    t, Y, F, U, UH, HG = _inputs(trimmed, n_steps)
    N = len(FAULTS)
    s = SensorMonitorSettings(arm_after_s=1.0)
    ac = load_aircraft()
    batch = SensorMonitor(ac, DT, settings=s)
    batch.reset(trimmed[0].x, n=N)
    ones = [SensorMonitor(ac, DT, settings=s) for _ in range(N)]
    for m in ones:
        m.reset(trimmed[0].x)
    for k in range(n_steps):
        yb = batch.step(t[k], Y[k], F[k], U[k], UH[k], h_gps=HG[k])
        inh = batch.inhibit_mask(t[k])
        fx = batch.corrected_f_x(F[k, :, 0])
        for i, m in enumerate(ones):
            y1 = m.step(t[k], Y[k, i], F[k, i], U[k, i], UH[k, i], h_gps=HG[k, i])
            assert y1.shape == (9,)
            assert np.max(np.abs(y1 - yb[i])) <= 1e-12 and np.max(np.abs(m._stats[0] - batch._stats[i])) <= 1e-12
            assert m.alarm == batch.alarm[i] and m.inhibit_mask(t[k])[0] == inh[i]
            assert m.corrected_f_x(F[k, i, 0]) == pytest.approx(fx[i], abs=1e-12)
    for i, (name, _, expected) in enumerate(FAULTS):
        _same_report(ones[i].report(), batch.report(i), name)
        _same_report(ones[i].report(), batch.flight(i).report(), name)
        if expected is not None:  # the faults the post-isolation paths run on are isolated
            assert ones[i].isolated == expected, name
    assert ones[0].detection_time_s is None  # the fault-free flight raises no alarm


def test_stacked_filters_equal_their_parts_stepped_one_by_one(trimmed):
    """Kinematic PI (phi, theta), climb-rate and thrust-axis complementary filters and the baro-GPS low-pass, each
    from its own equations on floats, against the monitor's stacked filter (never armed: nothing isolated)."""
    t, Y, F, U, UH, HG = _inputs(trimmed, 2000)
    s = SensorMonitorSettings(arm_after_s=math.inf)
    mon = SensorMonitor(load_aircraft(), DT, settings=s)
    x0 = trimmed[0].x
    mon.reset(x0)
    wk, wc, wt = s.kinematic_rad_s, s.climb_rad_s, s.thrust_rad_s
    att, k_att = [float(x0[0]), float(x0[1])], [0.0, 0.0]
    h, hk, vp, vk, bg = -float(x0[8]), 0.0, float(x0[2]), 0.0, 0.0
    a_g = math.exp(-DT / s.baro_gps_lowpass_s)
    worst = 0.0
    for k in range(len(t)):
        y, f = [float(v) for v in Y[k, 2]], [float(v) for v in F[k, 2]]  # flight 2: the pitot bias, from 5 s
        mon.step(t[k], Y[k, 2], F[k, 2], U[k, 2], UH[k, 2], h_gps=HG[k, 2])
        phi, th, V, al, be, p, q, r, Z = y
        e = [(phi - att[0] + math.pi) % (2 * math.pi) - math.pi, th - att[1]]
        rate = [p + math.tan(th) * (q * math.sin(phi) + r * math.cos(phi)), q * math.cos(phi) - r * math.sin(phi)]
        for j in range(2):
            k_att[j] += DT * wk * wk * e[j]
            att[j] += DT * (rate[j] + k_att[j] + 2 * wk * e[j])
        sg = flight_path_sine(phi, th, al, be)
        e = -Z - h
        hk += DT * wc * wc * e
        h += DT * (V * sg + hk + 2 * wc * e)
        fw = f[0] * math.cos(al) * math.cos(be) + f[1] * math.sin(be) + f[2] * math.sin(al) * math.cos(be)
        e = V - vp
        vk += DT * wt * wt * e
        vp += DT * (fw - 9.80665 * sg + vk + 2 * wt * e)
        bg = a_g * bg + (1 - a_g) * (-Z - float(HG[k, 2]))
        got = np.array([*mon._att[0], *mon._k[0], mon._h[0], mon._hk[0], mon._vp[0], mon._vk[0], mon._bg[0]])
        ref = np.array([*att, *k_att, h, hk, vp, vk, bg])
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
        worst = max(worst, float(np.max(np.abs(got - ref))))
    assert mon._stats[0, 0] == pytest.approx(math.hypot(*k_att) / s.gyro_bias_threshold_rad_s, abs=1e-12)
    assert mon._stats[0, 3] == pytest.approx(abs(hk) / s.climb_threshold_mps, abs=1e-12)
    assert mon._stats[0, 4] == pytest.approx(abs(vk) / s.thrust_threshold_mps2, abs=1e-12)


def _forces_term_by_term(ac, V, al, be, pqr, u, rho):
    """Beard & McLain's model as uav_fdi.dynamics.aero's docstring writes it, one term at a time."""
    a = ac.aero
    M, a0 = a["stall_blend_M"], a["stall_alpha0_rad"]
    e1, e2 = np.exp(-M * (al - a0)), np.exp(M * (al + a0))
    sig = (1 + e1 + e2) / ((1 + e1) * (1 + e2))
    CL = (1 - sig) * (a["CL0"] + a["CL_alpha"] * al) + sig * 2 * np.sign(al) * np.sin(al) ** 2 * np.cos(al)
    CD = a["CD_p"] + (a["CL0"] + a["CL_alpha"] * al) ** 2 / (np.pi * ac.oswald_efficiency * ac.aspect_ratio)
    p, q, r = pqr.T
    b, c = ac.wing_span_m, ac.mean_chord_m
    pn, qn, rn = b * p / (2 * V), c * q / (2 * V), b * r / (2 * V)
    ctl = AeroModel(ac).controls
    d = {k: u @ ctl[k] for k in ("CL", "CD", "CY", "Cl", "Cm", "Cn")}
    CL = CL + a["CL_q"] * qn + d["CL"]
    CD = CD + a["CD_q"] * qn + d["CD"]
    CY = a["CY0"] + a["CY_beta"] * be + a["CY_p"] * pn + a["CY_r"] * rn + d["CY"]
    Cl = a["Cl0"] + a["Cl_beta"] * be + a["Cl_p"] * pn + a["Cl_r"] * rn + d["Cl"]
    Cm = a["Cm0"] + a["Cm_alpha"] * al + a["Cm_q"] * qn + d["Cm"]
    Cn = a["Cn0"] + a["Cn_beta"] * be + a["Cn_p"] * pn + a["Cn_r"] * rn + d["Cn"]
    qS = 0.5 * rho * V ** 2 * ac.wing_area_m2
    f = np.stack([qS * (-CD * np.cos(al) + CL * np.sin(al)) + ac.max_thrust_N * u[:, 0], qS * CY,
                  qS * (-CD * np.sin(al) - CL * np.cos(al))], axis=1)
    m = np.stack([qS * b * Cl, qS * c * Cm, qS * b * Cn], axis=1)
    return f, m


def test_aero_model_equals_its_equations_term_by_term():
    ac = load_aircraft()
    model = AeroModel(ac)
    rng = np.random.default_rng(5)
    N = 500
    Y = np.zeros((N, 9))
    Y[:, 2] = rng.uniform(12.0, 40.0, N)
    Y[:, 3] = rng.uniform(-0.6, 0.6, N)  # past the stall on both sides: the stall blend and the flat plate
    Y[:, 4] = rng.uniform(-0.3, 0.3, N)
    Y[:, 5:8] = rng.normal(0.0, 0.5, (N, 3))
    Y[:, 8] = -rng.uniform(0.0, 3000.0, N)
    u = rng.uniform(-0.4, 0.4, (N, 6))
    u[:, 0] = rng.uniform(0.0, 1.0, N)
    rho = isa_density(-Y[:, 8])
    f_ref, m_ref = _forces_term_by_term(ac, Y[:, 2], Y[:, 3], Y[:, 4], Y[:, 5:8], u, rho)
    for f, m in (model.forces_moments_at(Y, u, rho), model.forces_moments(Y[:, 2], Y[:, 3], Y[:, 4], Y[:, 5:8], u,
                                                                          rho)):
        np.testing.assert_allclose(f, f_ref, rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(m, m_ref, rtol=1e-12, atol=1e-10)
    assert np.abs(f_ref).max() > 100.0  # forces of the size the parity compares
