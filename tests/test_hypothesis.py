"""Single-fault hypothesis tests: the bank's defining identity and the logic's decisions."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

from uav_fdi.aircraft.params import ACTUATOR_NAMES, load_aircraft
from uav_fdi.diagnosis.hypothesis import HypothesisBank, HypothesisLogic, chi2_exceedance_rate
from uav_fdi.linear.linearize import trim_and_linearize


@pytest.fixture(scope="module")
def lm():
    return trim_and_linearize("builtin", 25.0, 100.0)


@pytest.mark.parametrize("j", range(1, 6))
def test_true_hypothesis_explains_the_residuals(lm, j):
    """The defining identity: on the linear model, whatever the fault's time course on actuator j,
    eps_j = H_jj r + K_j r_j vanishes (to the plant's hold error), while every other hypothesis
    leaves most of the fault's signature unexplained."""
    from uav_fdi.diagnosis.residuals import ResidualGenerator

    h = 0.01
    gen = ResidualGenerator(lm, 100.0, bandwidths_rad_s=(3.0,) + (5.0,) * 5, free_pole_rad_s=-1.0,
                            residual_lowpass_rad_s=(0.0,) * 6)
    bank = HypothesisBank.from_generator(gen)
    n, m = 9, 6
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = lm.A * h, lm.B * h
    E = scipy.linalg.expm(M)
    Phi, Gam = E[:n, :n], E[:n, n:]
    x = np.zeros(n)
    eps, res = [], []
    for k in range(400):
        t = k * h
        ramp = 0.0 if t < 0.5 else (1.0 if t > 1.5 else 0.5 * (1 - np.cos(np.pi * (t - 0.5))))
        du = np.zeros(m)
        du[j] = np.radians(3.0) * ramp
        _, r = gen.step(lm.x0 + x, lm.u0)
        res.append(r.copy())
        eps.append(bank.step(r))
        x = Phi @ x + Gam @ du
    eps, res = np.array(eps), np.array(res)
    others = [i for i in range(6) if i != j]
    scale = np.abs(res).max()
    assert scale > np.radians(2.0)
    assert np.abs(eps[:, 1 + j, others]).max() < 0.02 * scale
    for k in range(6):
        if k != j:
            assert np.abs(np.delete(eps[:, 1 + k], k, axis=1)).max() > 0.05 * scale


def _reference_bank(bank, R, P):
    """The bank's recursion written out per hypothesis and channel (the paper's order), for (K, 6) inputs."""
    xs = {j: np.zeros((6, f[0].shape[0])) for j, f in enumerate(bank.h_filters) if f is not None}
    zs = {j: np.zeros(p[1].shape[0]) for j, p in enumerate(bank.k_paths) if p is not None}
    r_prev, p_lp, a = np.zeros(6), np.zeros(6), bank.parity_a
    out = np.zeros((len(R), 7, 6))
    for k, (r, ps) in enumerate(zip(R, P)):
        out[k, 0] = r
        for j in range(6):
            if j in xs:
                Phi, Gam, Oz, Ou = bank.h_filters[j]
                for i in range(6):
                    out[k, 1 + j, i] = Oz @ xs[j][i] + Ou * r[i]
                    xs[j][i] = Phi @ xs[j][i] + Gam * r[i]
            else:
                out[k, 1 + j] = r
            if j in zs:
                est, Phi, U0, U1, Oz, Ou0, Ou1 = bank.k_paths[j]
                out[k, 1 + j, est] += Oz @ zs[j] + Ou0 * r_prev[j] + Ou1 * r[j]
                zs[j] = Phi @ zs[j] + U0 * r_prev[j] + U1 * r[j]
        r_prev = r.copy()
        p_lp = a * p_lp + (1.0 - a) * ps
        out[k, 2:, 0] += p_lp[1:]
    return out


@pytest.mark.parametrize("parity", [False, True])
def test_fused_bank_equals_the_per_hypothesis_recursion(lm, parity):
    """The bank runs as one sparse discrete system; it equals the recursion written out per hypothesis
    over 3000 steps, for one flight and for a batch."""
    from uav_fdi.diagnosis.residuals import ResidualGenerator
    from uav_fdi.diagnosis.throttle_parity import ThrottleParity

    gen = ResidualGenerator(lm, 100.0, bandwidths_rad_s=(3.0,) + (5.0,) * 5, free_pole_rad_s=-1.0)
    par = ThrottleParity(load_aircraft("aerosonde"), 0.01, lowpass_rad_s=3.0) if parity else None
    bank = HypothesisBank.from_generator(gen, par)
    rng = np.random.default_rng(4)
    K, N = 3000, 3
    R = rng.standard_normal((K, N, 6)) * np.radians(1.0)
    P = rng.standard_normal((K, N, 6)) * 1e-3 if parity else np.zeros((K, N, 6))
    want = np.stack([_reference_bank(bank, R[:, i], P[:, i]) for i in range(N)], axis=1)
    bank.reset()
    one = np.array([bank.step(R[k, 0], P[k, 0] if parity else None) for k in range(K)])
    bank.reset(n=N)
    batch = np.array([bank.step(R[k], P[k] if parity else None) for k in range(K)])
    scale = np.abs(want).max()
    assert scale > np.radians(1.0)
    assert_allclose(one, want[:, 0], rtol=0, atol=1e-12 * scale)
    assert_allclose(batch, want, rtol=0, atol=1e-12 * scale)


def test_static_bank_isolates_and_reports_ambiguity():
    """Two hypotheses with the same signature stay candidates together; a distinct one is isolated."""
    G = np.eye(6)
    G[4, 3] = G[3, 4] = 1.0  # elevator halves: identical signatures
    floors = np.tile(np.eye(6) * 1e-4, (7, 1, 1))
    make = lambda: HypothesisLogic(HypothesisBank.from_static(G), floors, 0.01, window_s=0.05, detect_chi2=30.0,
                                   consistent_chi2=20.0, margin=10.0, isolate_hold_s=0.05)
    logic = make()
    for k in range(100):
        logic.step(k * 0.01, G[:, 3] * 0.1)
    assert logic.detected and logic.isolated is None
    assert sorted(logic.candidates) == ["elevator_left", "elevator_right"]
    logic = make()
    for k in range(100):
        logic.step(k * 0.01, G[:, 5] * 0.1)
    assert logic.isolated == "rudder" and logic.candidates == ["rudder"]


def test_batch_equals_one_by_one():
    rng = np.random.default_rng(1)
    G = np.eye(6) + 0.1 * rng.standard_normal((6, 6))
    floors = np.tile(np.eye(6) * 1e-6, (7, 1, 1))
    make = lambda: HypothesisLogic(HypothesisBank.from_static(G), floors, 0.01, window_s=0.1, detect_chi2=30.0,
                                   consistent_chi2=30.0, margin=10.0, isolate_hold_s=0.1, arm_after_s=0.5,
                                   rms_window_s=1.0, rms_delay_s=0.2)
    n, steps = 4, 400
    noise = 0.001 * rng.standard_normal((steps, n, 6))
    faults = np.zeros((steps, n, 6))
    for i in range(n):
        faults[200:, i, i + 1] = 0.05 * (i + 1)
    r = np.einsum("ij,kni->knj", G.T, faults) + noise
    batch = make()
    batch.reset(n=n)
    for k in range(steps):
        batch.step(k * 0.01, r[k])
    for i in range(n):
        one = make()
        for k in range(steps):
            one.step(k * 0.01, r[k, i])
        assert one.isolated == batch.isolated[i] == ACTUATOR_NAMES[i + 1]
        assert one.detection_time_s == batch.detection_time_s[i]
        assert_allclose(one.statistic, batch.statistic[i], rtol=1e-12)
        f = batch.flight(i)
        assert f.isolated == one.isolated and f.candidates == one.candidates


def test_exceedance_rate_matches_chi2():
    from scipy.stats import chi2

    assert chi2_exceedance_rate(30.0, 6, 0.25) == pytest.approx(chi2.sf(30.0, 6) / 0.5)


def _scenario(actuator, seed, method="hypothesis", **fault):
    from uav_fdi.runtime.scenario import parse_scenario

    value = {"value_pct": 25.0} if actuator == "throttle" else {"value_deg": 4.0}
    return parse_scenario({"name": f"h-{actuator}-{seed}", "duration_s": 12.0, "seed": seed,
                           "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                           "environment": {"turbulence": "light", "sensor_noise": True},
                           "fault": [{"actuator": actuator, "type": "stuck_at", "t_s": 9.0, **value, **fault}],
                           "diagnosis": {"method": method}})


def test_flights_isolate_and_batch_equals_fly():
    """Built-in, light turbulence, noise: stuck faults are isolated by the hypothesis tests (measured delays
    0.1-0.3 s after departure), with the candidates in the summary; fly_batch gives fly's results."""
    from uav_fdi.runtime.batch import fly_batch
    from uav_fdi.runtime.loop import fly

    scs = [_scenario(a, s) for a, s in (("elevator_left", 1), ("aileron_right", 2), ("throttle", 3))]
    batch = fly_batch(scs)
    for sc, rb in zip(scs, batch):
        r = fly(sc, write_log=False)
        truth = sc.extensions["fault"][0].actuator
        assert r.summary["method"] == "hypothesis"
        assert r.summary["isolated"] == truth and r.summary["candidates"] == [truth]
        assert r.summary["false_alarms"] == 0
        assert r.summary["isolation_time_s"] - r.summary["departure_time_s"] < 1.0
        assert rb.summary["isolated"] == truth and rb.summary["isolation_time_s"] == r.summary["isolation_time_s"]
        assert rb.summary["candidates"] == r.summary["candidates"]
        assert_allclose(rb.residual, r.residual, rtol=1e-9, atol=1e-12)


def test_noise_model_file_errors(tmp_path):
    from uav_fdi.diagnosis.config import load_noise_model
    from uav_fdi.errors import UserInputError

    p = tmp_path / "residual_noise.json"
    p.write_text("{")
    with pytest.raises(UserInputError, match="cannot read the residual noise model"):
        load_noise_model(p)
    p.write_text('{"backends": {"builtin": {"airspeeds_mps": [25], "detect_chi2": 50, "floors": [[[0]]]}}}')
    with pytest.raises(UserInputError, match=r"backends.builtin.floors: expected \(1, 7, 6, 6\)"):
        load_noise_model(p)
    F = np.tile(-np.eye(6), (1, 7, 1, 1)).tolist()
    p.write_text(json.dumps({"backends": {"builtin": {"airspeeds_mps": [25], "detect_chi2": 50, "floors": F}}}))
    with pytest.raises(UserInputError, match="symmetric positive definite"):
        load_noise_model(p)
    F = np.tile(np.eye(6), (1, 7, 1, 1)).tolist()
    p.write_text(json.dumps({"backends": {"builtin": {"airspeeds_mps": [25], "detect_chi2": -1, "floors": F}}}))
    with pytest.raises(UserInputError, match="detect_chi2: expected a positive finite number"):
        load_noise_model(p)


def test_committed_noise_model_loads_and_interpolates():
    from uav_fdi.diagnosis.config import load_noise_model, noise_model_file

    models = load_noise_model(noise_model_file("aerosonde"))
    assert set(models) == {"builtin", "jsbsim"}
    m = models["jsbsim"]
    assert_allclose(m.at(22.5), 0.5 * (m.floors[0] + m.floors[1]))
    assert_allclose(m.at(5.0), m.floors[0])
    assert np.all(np.linalg.eigvalsh(m.floors) > 0)


def test_scenario_method_switch_is_validated():
    from uav_fdi.diagnosis.config import parse_diagnosis_table
    from uav_fdi.errors import UserInputError

    assert parse_diagnosis_table({"method": "thresholds"}) == {"method": "thresholds"}
    with pytest.raises(UserInputError, match="'glr' is not one of hypothesis, thresholds"):
        parse_diagnosis_table({"method": "glr"})


def test_calibrate_writes_the_noise_model(tmp_path):
    """A small calibration (built-in, 25 m/s, one calm and one light-turbulence flight) fits floors and a
    detection threshold, and writes them beside fdi.toml in a file that loads back unchanged."""
    import tomllib

    from uav_fdi.studies.calibrate import calibrate, choose_design, write_fdi_file
    from uav_fdi.diagnosis.config import load_noise_model

    design = choose_design(surface_bandwidths=(5.0,), free_poles=(-1.0,))
    cfg = calibrate(backends=("builtin",), airspeeds=(25.0,), turbulence=("light",), seeds=(11,), duration_s=12.0,
                    design=design)
    model = cfg.noise_model["builtin"]
    notes = cfg.notes["noise_model"]["builtin"]
    assert notes["flights"] == 2 and notes["calm_flights"] == 1
    assert model.detect_chi2 == pytest.approx(1.25 * notes["max_statistic"], rel=1e-3)
    assert model.floors.shape == (1, 7, 6, 6) and np.all(np.linalg.eigvalsh(model.floors) > 0)
    path = write_fdi_file(cfg, tmp_path / "fdi.toml")
    doc = tomllib.loads(path.read_text())
    assert doc["logic"]["method"] == cfg.method and doc["hypothesis"]["margin"] == cfg.hypothesis.margin
    back = load_noise_model(tmp_path / "residual_noise.json")["builtin"]
    assert_allclose(back.floors, model.floors, rtol=1e-12)
    assert back.detect_chi2 == pytest.approx(model.detect_chi2)
