"""The sliding mode observer bank on the UAV: linear reconstruction and nonlinear stuck faults.

Results beside the UIDFO's: docs/smo-vs-uidfo.md (``python benchmarks/smo_comparison.py``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import test_isolation_table as T
from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.diagnosis.logic import consistent_columns, scaled_table
from uav_fdi.diagnosis.smo_residuals import SMOResidualGenerator, _discrete_plant, dc_signatures_smo
from uav_fdi.errors import ArgumentError
from uav_fdi.linear.linearize import load_linear_model

ONSET = T.ONSET


@pytest.fixture(scope="module")
def lm():
    return load_linear_model("trim/builtin_25mps_100m.json")


@pytest.fixture(scope="module")
def gen(lm):
    return SMOResidualGenerator(lm, rate_hz=100.0)


def test_interface_and_signatures(gen, lm):
    u_hat, r = gen.step(lm.x0, lm.u0)
    assert u_hat.shape == r.shape == (6,) and np.abs(r).max() < 1e-12
    assert [list(g) for g in gen.groups] == [[0, 1, 3], [2, 4, 5]]
    G = dc_signatures_smo(gen)
    # own-group reconstruction close to 1 (boundary layer at 1000 rad/s), same-group cross terms ~0
    assert np.all(np.abs(np.diag(G) - 1.0) < 0.05)
    for grp in gen.groups:
        for i in grp:
            for j in grp:
                if i != j:
                    assert abs(G[i, j]) < 0.02
    gen.reset()
    with pytest.raises(ArgumentError, match="one flight at a time"):
        gen.reset(n=2)
    with pytest.raises(ArgumentError, match="one flight at a time"):
        gen.correct(3, [0, 1])


@pytest.mark.parametrize("j", range(6))
def test_linear_stuck_reconstruction(gen, lm, j):
    """Stuck actuator (constant deviation from the expected position) on the linear model, no noise.

    Tolerance: 5 % of the deviation (DC error of the layer <= 2.2 %, G diagonal),
    from 1.0 s after onset for the surfaces and 1.5 s for the throttle (sliding:
    the layer is reached in about one step; the 5 rad/s / 3 rad/s low-pass on
    u_hat then settles to 0.7 % / 1.1 %).
    """
    Phi, Gam = _discrete_plant(lm, gen.h)
    amp = -0.1 if j == 0 else math.radians(3.0)
    gen.reset()
    x = np.zeros(9)
    est = []
    for k in range(350):
        du = np.zeros(6)
        if k >= 100:
            du[j] = amp
        u_hat, _ = gen.step(lm.x0 + x, lm.u0 + (du if k < 100 else 0.0))
        est.append(u_hat - lm.u0)
        x = Phi @ x + Gam @ du
    est = np.array(est)
    settle = 250 if j == 0 else 200
    err = np.abs(est[settle:, j] - amp)
    assert err.max() < 0.05 * abs(amp), (j, err.max() / abs(amp))
    assert np.abs(est[:100]).max() < 1e-9  # healthy: nothing reconstructed
    gen.reset()


# ------------------------------------------------------------------ nonlinear flights, both back-ends
# The isolation-table scenarios (tests/test_isolation_table.py::isolation_case, stuck_at: 8 deg, throttle 0 %;
# seed 5, 17 s, sensor noise) with the SMO estimator, in calm air and light turbulence, flown once per module
# in two processes.  docs/smo-vs-uidfo.md has every fault type beside the UIDFO's.

TURBULENCE = ("none", "light")


def _spec(backend, actuator, turbulence):
    faults, cmds = T.isolation_case(actuator, "stuck_at")
    return (("smo", backend, actuator, turbulence), backend,
            T.scenario_dict(f"smo-{actuator}", faults, cmds, turbulence=turbulence, diagnosis={"estimator": "smo"}))


@pytest.fixture(scope="module")
def flown():
    return T.flights([_spec(b, a, tu) for b in T.BACKENDS for a in ACTUATOR_NAMES for tu in TURBULENCE])


def _params():
    skip = [pytest.mark.skip(reason="JSBSim back-end not available")]
    return [pytest.param(b, a, tu, id=f"{b}-{a}-{tu}", marks=[] if b in T.BACKENDS else skip)
            for b in ("builtin", "jsbsim") for a in ACTUATOR_NAMES for tu in TURBULENCE]


@pytest.mark.parametrize("backend,actuator,turbulence", _params())
def test_nonlinear_stuck_at(flown, backend, actuator, turbulence):
    r = flown[("smo", backend, actuator, turbulence)]
    s = r["summary"]
    f = T.figures(r)
    assert s["false_alarms"] == 0, s["false_alarm_flags"]
    assert s["aborted"] is None
    # the flight's decisions are the SMO logic's own (replayed on the recorded residuals)
    assert r["replay"][0] == s["isolated"] and r["replay"][2] == s["detection_time_s"]
    assert f["departure_time_s"] is not None and f["departure_time_s"] >= ONSET
    assert s["isolated"] == actuator, f"isolated {s['isolated']!r}: " + T.why_not_isolated(r, actuator)
    # the isolation table's requirements: a surface detected within 1 s of departing, the throttle isolated within 1 s
    assert (f["isolation_delay_s"] if actuator == "throttle" else f["detection_delay_s"]) < 1.0, f
    k, j = r["k_iso"], ACTUATOR_NAMES.index(actuator)
    mu = r["mu"][k].astype(int)
    assert mu[j] == 1 and [s["signature"][a] for a in ACTUATOR_NAMES] == mu.tolist()
    assert j in consistent_columns(scaled_table(r["G"], r["residual"][k], r["sigma"][k]), mu)


# ------------------------------------------------------------------ SMO thresholds


def _committed(estimator):
    """(calibration record, fdi.toml floors attribute, kappa attribute, config function) of ``estimator``."""
    if estimator == "smo":
        from uav_fdi.diagnosis.smo_residuals import SMO_CALIBRATION, smo_config

        return SMO_CALIBRATION, "smo_sigma", "smo_kappa", smo_config
    from uav_fdi.diagnosis.sosm_residuals import SOSM_CALIBRATION, sosm_config

    return SOSM_CALIBRATION, "sosm_sigma", "sosm_kappa", sosm_config


@pytest.mark.parametrize("estimator", ["smo", "sosm"])
def test_committed_calibration_is_consistent(estimator):
    """fdi.toml's [smo] / [sosm] floors and kappa follow from the committed peaks by calibrate_smo's formulas."""
    from uav_fdi.diagnosis.config import load_fdi_defaults
    from uav_fdi.studies.calibrate import KAPPA_MIN

    C, sigma_attr, kappa_attr, smo_config = _committed(estimator)

    def pairs(v):  # right/left aileron and elevator take the larger value of their pair
        v = np.array(v, dtype=float)
        v[[1, 2]], v[[3, 4]] = v[[1, 2]].max(), v[[3, 4]].max()
        return v

    assert C["symmetric_pairs"]
    peak = np.array([C["peak"][a] for a in ACTUATOR_NAMES])
    per = np.array([[C["peak_by_backend"][b][a] for a in ACTUATOR_NAMES] for b in C["backends"]])
    np.testing.assert_allclose(peak, pairs(per.max(axis=0)))
    toml = load_fdi_defaults("aerosonde")
    floors = np.array(getattr(toml, sigma_attr)) * T._USER
    np.testing.assert_allclose(floors, C["margin"] * peak, atol=1.5e-3)
    need = np.array([C["kappa_needed"][a] for a in ACTUATOR_NAMES])
    np.testing.assert_allclose(need, pairs(need))
    kappa = np.array(getattr(toml, kappa_attr))
    np.testing.assert_allclose(kappa, np.maximum(C["kappa_margin"] * need, KAPPA_MIN), atol=1.5e-3)
    assert floors[1] == floors[2] and floors[3] == floors[4] and kappa[1] == kappa[2] and kappa[3] == kappa[4]
    for channel in ("uidfo", "accelerometer"):
        base = dataclasses.replace(toml, throttle_channel=channel)
        cfg = smo_config(base)
        want_sigma, want_kappa = floors.copy(), kappa.copy()
        if channel == "accelerometer":  # the parity equation's throttle residual keeps fdi.toml's values
            want_sigma[0], want_kappa[0] = base.sigma[0] * 100.0, base.kappa[0]
        np.testing.assert_allclose(cfg.thresholds * T._USER, want_sigma, rtol=1e-12)
        np.testing.assert_allclose(cfg.kappa, want_kappa)
        assert (cfg.persist_s, cfg.arm_after_s, cfg.rms_window_s) == (base.persist_s, base.arm_after_s,
                                                                       base.rms_window_s)


@pytest.mark.parametrize("estimator", ["smo", "sosm"])
def test_calibration_reproduces_committed_peaks(estimator):
    """A 15 s calm-air calibration flight (seed 11, 25 m/s, built-in) is the start of one of the committed
    60 s flights, so its persistence-filtered peaks cannot exceed the committed built-in peaks."""
    from uav_fdi.studies.calibrate import calibrate_smo

    SMO_CALIBRATION = _committed(estimator)[0]
    cal = calibrate_smo(backends=("builtin",), airspeeds=(25.0,), seeds=(11,), turbulence=(), duration_s=15.0,
                        estimator=estimator)
    assert cal["estimator"] == estimator
    assert len(cal["flights"]) == 1 and cal["flights"][0]["turbulence"] == "none"
    flight = np.array([cal["flights"][0]["peak"][a] for a in ACTUATOR_NAMES])
    committed = np.array([SMO_CALIBRATION["peak_by_backend"]["builtin"][a] for a in ACTUATOR_NAMES])
    assert np.all(flight > 0) and np.all(flight <= committed + 1e-3), (flight, committed)
    peak = np.array([cal["peak"][a] for a in ACTUATOR_NAMES])
    assert peak[1] == peak[2] == max(flight[1], flight[2]) and peak[3] == peak[4] == max(flight[3], flight[4])
    np.testing.assert_allclose([cal["threshold"][a] for a in ACTUATOR_NAMES], 1.25 * peak, atol=1.5e-3)
    assert all(v == 4.0 for v in cal["kappa"].values())  # no turbulence flights: KAPPA_MIN
