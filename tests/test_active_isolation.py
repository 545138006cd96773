"""Active isolation (uav_fdi.diagnosis.active): the lock-in, the probe design, the sequential test's verdicts.

The verdicts are checked on flights whose truth is known: a probe started on the mirrored elevator pair while
one half is stuck must name that half, and on a healthy aircraft it must end "no fault" (the passive logic is
held back from isolating, so that the probe alone decides).  The defaults' campaigns (hundreds of flights,
docs/active-isolation.md) are run by ``python benchmarks/active_isolation.py``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from uav_fdi.aircraft.params import ACTUATOR_NAMES, load_aircraft
from uav_fdi.diagnosis.active import (ActiveIsolation, ActiveSettings, demodulation_matrix, design_probe,
                                      parse_active_table, probe_responses, segment_samples, waveform)
from uav_fdi.diagnosis.config import load_fdi_defaults, parse_diagnosis_table
from uav_fdi.diagnosis.monitor import Diagnosis
from uav_fdi.errors import UserInputError
from uav_fdi.linear.linearize import trim_and_linearize
from uav_fdi.runtime.batch import fly_batch
from uav_fdi.runtime.loop import fly
from uav_fdi.runtime.scenario import parse_scenario

ER, EL, AR, AL = (ACTUATOR_NAMES.index(n) for n in ("elevator_right", "elevator_left", "aileron_right",
                                                     "aileron_left"))


@pytest.fixture(scope="module")
def diagnosis():
    lm = trim_and_linearize("builtin", 25.0, 100.0)
    d = Diagnosis(lm, load_aircraft(), 100.0, load_fdi_defaults("aerosonde"))
    d.reset()
    return d


# -- the lock-in --------------------------------------------------------------------------------------

@pytest.mark.parametrize("n", [16, 31, 40])
def test_demodulation_is_exact_and_blind_to_a_parabola(n):
    k = np.arange(n)
    ph = 2 * np.pi * k / n
    P = demodulation_matrix(n)
    rng = np.random.default_rng(n)
    for _ in range(20):
        a, b, c0, c1, c2 = rng.normal(size=5)
        x = c0 + c1 * k + c2 * k ** 2 + a * np.sin(ph) + b * np.cos(ph)
        np.testing.assert_allclose(P @ x, [a, b], atol=1e-9)


def test_waveform_drives_no_drift():
    """The excitation's first integral (the rate it drives) has zero mean: a sine started from rest has a mean of
    one over w, and the attitude drifts while the probe lasts."""
    n = 31
    k = np.arange(10 * n)
    rate = np.cumsum(waveform(k, n))
    rate_sine = np.cumsum(np.sin(2 * np.pi * k / n))
    assert abs(rate.mean()) < 0.15 * abs(rate_sine.mean())  # 10 % here: the half sample of a discrete sum
    np.testing.assert_allclose(waveform(k, n), np.cos(2 * np.pi * k / n), atol=1e-12)


def test_segment_samples_rounds_the_period():
    assert segment_samples(20.0, 0.01) == 31
    assert segment_samples(2 * math.pi / 0.32, 0.01) == 32
    assert segment_samples(1000.0, 0.01) == 8  # never fewer than 8 samples a period


# -- the predicted responses and the design ------------------------------------------------------------

def test_gains_predict_the_residuals_of_a_sinusoidal_fault(diagnosis):
    """F[1]: the settled complex gain; a long sinusoidal fault through the exact discrete model matches it."""
    d, n = diagnosis, 31
    F = probe_responses(d.lm, d.gen, d.dt, n, 6, d.ac.time_constants_s, [ER])
    F12 = probe_responses(d.lm, d.gen, d.dt, n, 12, d.ac.time_constants_s, [ER])
    np.testing.assert_allclose(F12[1, ER], F[1, ER], rtol=1e-3, atol=1e-6)  # settled after six periods
    # the elevator pair's own residual channels carry the response; throttle and rudder hardly any
    g = np.abs(F[1, ER])
    assert g[ER] > 0.15 and g[EL] > 0.15 and g[0] < 1e-3 and g[5] < 0.01 * g[ER]


def test_probe_directions_split_the_mirrored_pairs(diagnosis):
    a = ActiveIsolation(diagnosis.lm, diagnosis.gen, diagnosis.ac, diagnosis.dt, ActiveSettings(),
                        range(1, 6), ACTUATOR_NAMES)
    el = a.plan((ER, EL))
    # the elevator halves: opposite commands (the sign of the pitch response names the stuck half)
    assert el.direction[ER] * el.direction[EL] < 0 and np.isclose(np.abs(el.direction).max(), 1.0)
    ai = a.plan((AR, AL))
    # the ailerons: the same command on both (a healthy one alone rolls the aircraft)
    assert ai.direction[AR] * ai.direction[AL] > 0
    for p in (el, ai):
        nz, th = p.ride_per_rad
        assert nz * p.max_amplitude_rad <= 0.05 + 1e-12 and math.degrees(th * p.max_amplitude_rad) <= 0.2 + 1e-12
        assert p.max_amplitude_rad <= math.radians(ActiveSettings().amplitude_deg) + 1e-12
    assert a.plan((0, ER)) is None  # the throttle is not excited
    assert a.partners == {AR: AL, AL: AR, ER: EL, EL: ER}


def test_probed_actuators_are_those_whose_servo_follows_the_excitation(diagnosis):
    """From the aircraft's data: the surfaces' 0.05 s servo lag passes the excitation, the engine's 0.1 s does not."""
    a = ActiveIsolation(diagnosis.lm, diagnosis.gen, diagnosis.ac, diagnosis.dt, ActiveSettings())
    assert a.probe_actuators == (AR, AL, ER, EL, ACTUATOR_NAMES.index("rudder"))
    assert a.names == tuple(diagnosis.lm.input_names)
    assert diagnosis.active.probe_actuators == a.probe_actuators  # what the Diagnosis builds


def test_mirrored_partners_come_from_the_aircraft_declaration(diagnosis, tmp_path):
    """The pre-alarm pairs are the aircraft file's declared mirrors (``[actuators.x] mirror``), not names."""
    from hostile import copy_aircraft

    assert diagnosis.active.partners == {AR: AL, AL: AR, ER: EL, EL: ER}
    ac = copy_aircraft(tmp_path / "plane")
    text = (ac / "aircraft.toml").read_text()
    # the elevator halves declared as no mirrors: only the ailerons pair up
    (ac / "aircraft.toml").write_text(text.replace('mirror = "elevator_left"\n', "").replace(
        'mirror = "elevator_right"\n', ""))
    assert load_aircraft(ac).mirrored_partners() == {AR: AL, AL: AR}
    # a file from before the key pairs x_right with x_left
    (ac / "aircraft.toml").write_text("\n".join(ln for ln in text.splitlines() if not ln.startswith("mirror")))
    assert load_aircraft(ac).mirrored_partners() == {AR: AL, AL: AR, ER: EL, EL: ER}
    # one-sided or unknown mirrors are errors that name the key
    (ac / "aircraft.toml").write_text(text.replace('mirror = "aileron_right"\n', 'mirror = "rudder"\n'))
    with pytest.raises(UserInputError, match=r"\[actuators.aileron_left\].mirror: aileron_right names "
                                             r"aileron_left as its mirror, so aileron_left must name aileron_right"):
        load_aircraft(ac)
    (ac / "aircraft.toml").write_text(text.replace('mirror = "aileron_right"\n', 'mirror = "flap"\n'))
    with pytest.raises(UserInputError, match=r"\[actuators.aileron_left\].mirror: 'flap' is not another"):
        load_aircraft(ac)


def test_design_returns_none_when_no_direction_splits_the_set(diagnosis):
    d = diagnosis
    F = np.zeros((6, 6), complex)
    assert design_probe((ER, EL), F, d.lm, 20.0, d.ac.time_constants_s, ActiveSettings(), 6) is None


def test_no_probe_on_a_saturated_surface(diagnosis):
    a = ActiveIsolation(diagnosis.lm, diagnosis.gen, diagnosis.ac, diagnosis.dt, ActiveSettings(),
                        range(1, 6), ACTUATOR_NAMES)
    a._w[0], a._cov[0] = 1.0, np.eye(12) * 1e-6
    plan = a.plan((ER, EL))
    u = np.array(diagnosis.lm.u0, float)
    assert a._amplitude(0, plan, u) is not None
    u[EL] = a.u_min[EL]  # the left half at its stop: no excitation
    assert a._amplitude(0, plan, u) is None
    u[EL] = a.u_max[EL] - math.radians(0.4)
    assert a._amplitude(0, plan, u) is None


def test_excitation_near_a_stop_is_clipped_symmetrically(diagnosis):
    """Within a degree of a stop the excitation is cut to that degree on both sides: no steady moment is added."""
    a = ActiveIsolation(diagnosis.lm, diagnosis.gen, diagnosis.ac, diagnosis.dt, ActiveSettings(),
                        range(1, 6), ACTUATOR_NAMES)
    u = np.array(diagnosis.lm.u0, float)
    u[ER] = a.u_max[ER] - math.radians(1.0)  # one degree below the right half's upper stop
    a._probing[0] = a.any_probing = True
    sent = []
    for k in range(a.n_seg):  # one excitation period of a 4 deg antisymmetric elevator probe
        a.offset[0] = 0.0
        a.offset[0, [ER, EL]] = math.radians(4.0) * np.sin(2 * np.pi * k / a.n_seg) * np.array([1.0, -1.0])
        sent.append(a.excite(u) - u)
    sent = np.degrees(np.array(sent))
    assert np.abs(sent[:, ER]).max() == pytest.approx(1.0)  # cut to the headroom, both ways
    assert abs(sent[:, ER].mean()) < 1e-9  # zero mean: no steady moment
    assert np.abs(sent[:, EL]).max() == pytest.approx(4.0, rel=0.02)  # the other half keeps its amplitude
    assert np.all(u + np.radians(sent) <= a.u_max + 1e-12) and np.all(u + np.radians(sent) >= a.u_min - 1e-12)
    u[ER] = a.u_max[ER]  # at the stop: that member is not excited at all
    assert a.excite(u)[ER] == a.u_max[ER]


def test_request_refuses_a_set_no_probe_splits(diagnosis):
    a = ActiveIsolation(diagnosis.lm, diagnosis.gen, diagnosis.ac, diagnosis.dt, ActiveSettings(),
                        range(1, 6), ACTUATOR_NAMES)
    with pytest.raises(ValueError, match=r"no probe splits \['throttle', 'rudder'\]"):
        a.request(["throttle", "rudder"])


class AskForProbe:
    """Asks for a probe of the elevator pair at ``t_s`` (the public request)."""

    def __init__(self, t_s=12.0):
        self.t_s = t_s

    def on_start(self, s):
        self.d, self.done = s.diagnosis, False

    def on_step(self, s):
        if not self.done and s.t >= self.t_s:
            self.d.active.request(["elevator_right", "elevator_left"])
            self.done = True


@pytest.mark.parametrize("stuck", ["elevator_right", "elevator_left", None])
def test_requested_probe_names_the_stuck_half_or_clears(stuck):
    doc = {"name": "ask", "duration_s": 16.0, "seed": 5, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
           "environment": {"turbulence": "light", "sensor_noise": True},
           "diagnosis": {"active": {"max_duration_s": 3.0}}}
    if stuck:
        doc["fault"] = [{"actuator": stuck, "type": "stuck", "t_s": 11.9}]  # the passive tests have no time
    res = fly(parse_scenario(doc), write_log=False, hooks=[AskForProbe()])
    asked = [p for p in res.summary["probes"] if p["trigger"] == "request"]
    assert len(asked) == 1
    p = asked[0]
    assert 12.0 <= p["start_s"] <= 12.0 + 0.32  # at the next segment end
    assert p["verdict"] == (stuck or "no fault")
    if stuck:  # the request's verdict is also the detection
        assert res.summary["detected"] and res.summary["isolated"] == stuck
        assert res.summary["detection_time_s"] == pytest.approx(p["end_s"])


# -- settings ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("key, value, match", [
    ("amplitude_deg", 0.0, r"\[diagnosis\.active\]\.amplitude_deg: 0 is out of range"),
    ("amplitude_deg", 40.0, r"amplitude_deg.*15"),
    ("frequency_rad_s", -1.0, r"frequency_rad_s"),
    ("frequency_rad_s", float("nan"), r"frequency_rad_s"),
    ("max_duration_s", 1e300, r"max_duration_s"),
    ("error_probability", 0.5, r"error_probability"),
    ("error_probability", "small", r"error_probability: expected a number"),
    ("amplitude", 3.0, r"amplitude"),
])
def test_bad_active_values_name_the_key(key, value, match):
    with pytest.raises(UserInputError, match=match):
        parse_diagnosis_table({"active": {key: value}})


def test_active_table_sets_the_fields():
    assert parse_active_table({"amplitude_deg": 3.0, "max_duration_s": 4.0}) == {"amplitude_deg": 3.0,
                                                                                 "max_duration_s": 4.0}
    with pytest.raises(UserInputError, match=r"active_isolation: expected true or false"):
        parse_diagnosis_table({"active_isolation": "yes"})


def test_scenario_switches_active_isolation_off():
    sc = parse_scenario({"name": "off", "duration_s": 1.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                         "diagnosis": {"active_isolation": False}})
    assert fly(sc, write_log=False).diagnosis.active is None


# -- verdicts on flights --------------------------------------------------------------------------------

class ForcedProbe:
    """Starts a probe of the elevator pair at ``t_s`` and keeps the passive logic from isolating (so the
    probe alone decides); ``amplitude_deg`` fixed."""

    def __init__(self, t_s=12.0, amplitude_deg=6.0):
        self.t_s, self.amp = t_s, math.radians(amplitude_deg)

    def on_start(self, s):
        self.d, self.done = s.diagnosis, False

    def on_step(self, s):
        a = self.d.active
        self.d.logic.inhibit(True)
        if not self.done and s.t >= self.t_s and a._k % a.n_seg == 0:
            a._start(0, a.plan((ER, EL)), self.amp, s.t)
            self.done = True


def _forced(fault=None, turbulence="none", seed=3, max_duration_s=3.0):
    doc = {"name": "forced", "duration_s": 18.0, "seed": seed, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
           "environment": {"turbulence": turbulence, "sensor_noise": True},
           "diagnosis": {"active": {"max_duration_s": max_duration_s}}}
    if fault:
        doc["fault"] = [{"actuator": fault, "type": "stuck", "t_s": 9.0}]
    res = fly(parse_scenario(doc), write_log=False, hooks=[ForcedProbe()])
    return res.diagnosis.active.probes_of(0)


@pytest.mark.parametrize("stuck", ["elevator_right", "elevator_left"])
def test_probe_names_the_stuck_half(stuck):
    probes = _forced(stuck)
    forced = [p for p in probes if p["start_s"] >= 12.0][0]
    assert forced["verdict"] == stuck
    assert forced["end_s"] - forced["start_s"] <= 1.6


def test_probe_clears_a_healthy_aircraft():
    probes = _forced(None, max_duration_s=6.0)
    assert [p["verdict"] for p in probes] == ["no fault"]
    p = probes[0]
    assert p["end_s"] - p["start_s"] <= 6.0 + 1e-9
    j0, *jh = p["statistics"]
    assert all(j - j0 > 2 * math.log(999) for j in jh)  # both halves follow: every fault hypothesis rejected


def test_no_fault_retracts_the_alarm():
    """An alarm whose probe finds every member following is withdrawn and recorded, and the logic re-arms."""
    from uav_fdi.diagnosis.metrics import flight_metrics

    lm = trim_and_linearize("builtin", 25.0, 100.0)
    d = Diagnosis(lm, load_aircraft(), 100.0, load_fdi_defaults("aerosonde"))
    d.reset()
    lg = d.logic
    lg._detected[0], lg._detection_time_s[0], lg._first_flag[0] = True, 10.0, "elevator_right"
    lg._alarm[0] = True
    lg._cands_mask[0, [ER, EL]] = True
    lg.retract(0, 11.5, relearn_after_s=2.0)
    assert not lg._alarm[0] and lg.detection_time_s is None and lg.candidates == []
    assert lg.past_events[-1]["retracted_at_s"] == 11.5 and lg._frozen_until[0] == 13.5
    t = np.arange(0, 12, 0.01)
    m = flight_metrics(t, np.zeros((t.size, 6)), np.zeros((t.size, 6)), np.zeros((t.size, 6)), lg, (), "derived")
    # a retracted alarm is no verdict: nothing detected, nothing isolated, the retraction and the event kept
    assert not m["detected"] and m["detection_time_s"] is None and m["isolated"] is None and m["candidates"] == []
    assert m["retracted_at_s"] == [11.5] and m["diagnosis_events"][0]["detection_time_s"] == 10.0


def test_default_diagnosis_names_the_stuck_elevator_half_on_jsbsim(tmp_path):
    """Moderate turbulence, 27.5 m/s (away from the committed trims): the passive tests alone report the pair."""
    from uav_fdi.cli.main import main

    scen = tmp_path / "s.toml"
    scen.write_text('name = "split"\nbackend = "jsbsim"\nduration_s = 14.0\nseed = 32\n[trim]\nairspeed_mps = 27.5\n'
                    'altitude_m = 100.0\n[environment]\nturbulence = "moderate"\nsensor_noise = true\n[[fault]]\n'
                    'actuator = "elevator_left"\ntype = "stuck_at"\nt_s = 10.0\nvalue_deg = 4.0\n')
    out = tmp_path / "out.json"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["fly", str(scen), "--json", "--log-dir", str(tmp_path / "logs")]) == 0
    s = json.loads(buf.getvalue())
    out.write_text(buf.getvalue())
    assert s["method"] == "hypothesis"
    assert s["isolated"] == "elevator_left" and s["isolation_time_s"] - s["departure_time_s"] <= 2.5
    p = s["probe"]
    assert p["surfaces"] == ["elevator_right", "elevator_left"] and p["verdict"] == "elevator_left"
    assert p["amplitude_deg"] <= 6.0 + 1e-9 and p["predicted_nz_g"] <= 0.05 + 1e-12 and p["predicted_theta_deg"] <= 0.2 + 1e-12
    assert s["candidates_time_s"] is not None and s["candidates"] == ["elevator_left"]


def test_batch_equals_one_flight_with_probes():
    """fly_batch steps the probes of N flights as fly steps each (arrays to 1e-10, the same verdicts)."""
    scs = []
    for seed, act in [(1, "elevator_left"), (3, "aileron_left"), (4, None)]:
        d = {"name": f"b{seed}", "duration_s": 14.0, "seed": seed, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
             "environment": {"turbulence": "moderate", "sensor_noise": True}}
        if act:
            d["fault"] = [{"actuator": act, "type": "stuck_at", "t_s": 10.0, "value_deg": 4.0}]
        scs.append(parse_scenario(d))
    batch = fly_batch(scs)
    probed = 0
    for sc, b in zip(scs, batch):
        a = fly(sc, write_log=False)
        np.testing.assert_allclose(b.x_true, a.x_true, atol=1e-10)
        np.testing.assert_allclose(b.u_bar, a.u_bar, atol=1e-10)
        assert [p["verdict"] for p in b.summary["probes"]] == [p["verdict"] for p in a.summary["probes"]]
        assert b.summary["isolated"] == a.summary["isolated"]
        probed += bool(a.summary["probes"])
    assert probed >= 1
