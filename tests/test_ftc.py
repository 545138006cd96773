"""Fault-tolerant control: the fault trim, the reconfigured law, the bumpless switch, the supervisor, [ftc]."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from uav_fdi.control.autopilot import Autopilot
from uav_fdi.control.reconfigure import allocation_matrix, design_reconfigured, level_airspeed_for_throttle
from uav_fdi.diagnosis.config import load_fdi_defaults
from uav_fdi.dynamics.builtin import BuiltinBackend
from uav_fdi.errors import DesignError, TrimError, UserInputError
from uav_fdi.linear.fault_trim import AUTHORITY_MARGIN, trim_fixed
from uav_fdi.linear.linearize import linearize
from uav_fdi.linear.trim import trim
from uav_fdi.runtime.batch import batch_groups
from uav_fdi.runtime.ftc import FaultTolerance, FtcSettings, parse_ftc_table
from uav_fdi.runtime.loop import fly
from uav_fdi.runtime.scenario import parse_scenario

D = math.pi / 180
DT = 0.01
V0, H0 = 25.0, 100.0


@pytest.fixture(scope="module")
def backend():
    return BuiltinBackend("aerosonde")


@pytest.fixture(scope="module")
def travel(backend):
    return np.asarray(backend.ac.u_max, float) - np.asarray(backend.ac.u_min, float)


@pytest.fixture(scope="module")
def healthy(backend):
    return trim(backend, V0, H0)


@pytest.fixture(scope="module")
def fault_trim(backend):
    """trim_fixed at 25 m/s, 100 m with one actuator held, each made once per module."""
    made = {}

    def get(index, value):
        key = (index, float(value))
        if key not in made:
            made[key] = trim_fixed(backend, V0, H0, {index: float(value)})
        return made[key]

    return get


@pytest.fixture(scope="module")
def ap_template():
    return Autopilot.from_trim_files("builtin")


@pytest.fixture
def ap(ap_template):
    """A fresh one-flight autopilot at rest at 25 m/s, 100 m."""
    a = copy.deepcopy(ap_template)
    a.reset(V0, H0)
    return a


# ------------------------------------------------------------------ fault trim

HELD = [(1, 8 * D), (4, -8 * D), (5, 8 * D), (0, 0.25)]


@pytest.mark.parametrize("index, value", HELD, ids=["aileron_right+8", "elevator_left-8", "rudder+8", "throttle25"])
def test_trim_fixed_holds_one_actuator(backend, fault_trim, index, value):
    """Trimmed to 1e-6, the held actuator exactly there, the others inside the margin, no turn."""
    tp = fault_trim(index, value)
    assert tp.method == "fixed" and tp.max_residual < 1e-6
    assert tp.u[index] == value
    lo, hi = np.asarray(backend.ac.u_min), np.asarray(backend.ac.u_max)
    free = np.arange(6) != index
    assert np.all(np.abs(tp.u - (hi + lo) / 2)[free] <= AUTHORITY_MARGIN * (hi - lo)[free] / 2 + 1e-9)
    assert_array_equal(tp.x[[5, 6, 7]], 0.0)
    assert tp.x[2] == V0 and tp.x[8] == -H0
    assert np.max(np.abs(backend.body_accelerations(tp.x, tp.u))) < 1e-6
    assert abs(backend.derivatives(tp.x, tp.u)[8]) < 1e-6  # level


def test_trim_fixed_infeasible_names_the_actuator(backend):
    with pytest.raises(TrimError, match=r"no level trim at 25 m/s with elevator_right at \+24\.6 deg"):
        trim_fixed(backend, V0, H0, {3: 24.6 * D})


# ------------------------------------------------------------------ allocation

@pytest.fixture(scope="module")
def lm_aileron(backend, fault_trim):
    return linearize(backend, fault_trim(1, 8 * D))


def test_allocation_without_aileron_right(lm_aileron, travel):
    """M P = I on roll, pitch, yaw; the failed row zero; the throttle passes."""
    B = np.asarray(lm_aileron.B)
    P = allocation_matrix(B, 1, travel)
    assert_allclose(B[[5, 6, 7]] @ P[:, [1, 3, 5]], np.eye(3), atol=1e-9)
    assert_array_equal(P[1], 0.0)
    assert P[0, 0] == 1.0 and not P[0, 1:].any() and not P[1:, 0].any()


def test_allocation_without_rudder_drops_yaw(lm_aileron, travel):
    B = np.asarray(lm_aileron.B)
    P = allocation_matrix(B, 5, travel)
    assert_array_equal(P[:, 5], 0.0)
    assert_array_equal(P[5], 0.0)
    assert_allclose(B[[5, 6]] @ P[:, [1, 3]], np.eye(2), atol=1e-9)
    assert P[0, 0] == 1.0


# ------------------------------------------------------------------ reconfigured design

@pytest.mark.parametrize("index, value", HELD[:2], ids=["aileron_right+8", "elevator_left-8"])
def test_design_reconfigured_assigns_and_stabilises(backend, fault_trim, travel, index, value):
    """Failed rows zero; achieved = assigned; the 12-state loop on the physical B is stable."""
    lm = linearize(backend, fault_trim(index, value))
    law = design_reconfigured(lm, index, travel=travel)
    assert law.failed == (index,) and law.positions == (value,) and law.tracks.all()
    assert_array_equal(law.K[index], 0.0)
    assert_array_equal(law.Ki[index], 0.0)
    rows = law.table()
    assert len(rows) == 12
    for r in rows:
        assert abs(r["assigned"] - r["achieved"]) < 1e-6, r
    for d in (law.lon, law.lat):  # the loop matrices themselves, not only the result's claim
        ev = np.linalg.eigvals(d.closed_loop_matrix)
        assert ev.size == d.result.eigenvalues.size
        for lam in d.result.eigenvalues:
            assert np.min(np.abs(ev - lam)) < 1e-6
    A, B = np.asarray(lm.A), np.asarray(lm.B)
    C = np.zeros((3, 9))
    C[0, 2] = C[1, 8] = C[2, 0] = 1.0
    Acl = np.block([[A - B @ law.K, -B @ law.Ki], [-C, np.zeros((3, 3))]])
    assert np.linalg.eigvals(Acl).real.max() < -0.1


@pytest.mark.parametrize("failed, tracked, pattern", [
    (1, ("Z", "phi"), r"a held surface tracks \('V', 'Z', 'phi'\)"),
    (1, ("V", "Z"), r"tracked outputs \('V', 'Z'\) not supported"),
    (6, ("V", "Z", "phi"), r"failed actuators 6 must be distinct indices in 0\.\.5"),
    ((2, 2), ("V", "Z", "phi"), r"failed actuators \(2, 2\) must be distinct"),
    ((0, 2), ("Z", "phi"), r"two held actuators must both be surfaces"),
    ((3, 4), ("V", "Z", "phi"), r"elevator_right, elevator_left held the surfaces left have \d+ % of the pitch"),
])
def test_design_reconfigured_rejects(lm_aileron, failed, tracked, pattern):
    with pytest.raises(DesignError, match=pattern):
        design_reconfigured(lm_aileron, failed, tracked=tracked)


def test_level_airspeed_for_throttle(backend, healthy):
    """The healthy trim's throttle gives back its airspeed; no thrust flies level nowhere."""
    grid = (22.0, 24.0, 26.0, 28.0)
    v = level_airspeed_for_throttle(backend, H0, float(healthy.u[0]), V0, grid)
    assert v is not None and abs(v - V0) <= 0.3
    assert level_airspeed_for_throttle(backend, H0, 0.0, V0, grid) is None


# ------------------------------------------------------------------ bumpless switch

def _offset_state(healthy):
    y = np.array(healthy.x, float)
    y[2] += 0.5
    y[1] += 1 * D
    y[0] += 2 * D  # a roll error: the aileron command is not zero
    return y


def test_reconfigure_is_bumpless_and_blend_decays(backend, ap, healthy, travel):
    y = _offset_state(healthy)
    for _ in range(50):
        ap.update(y)
    u_prev = ap.u_bar.copy()
    assert abs(u_prev[1]) > 1e-3
    law = design_reconfigured(linearize(backend, trim_fixed(backend, V0, H0, {1: float(u_prev[1])})), 1,
                              travel=travel)
    assert law.positions[0] == u_prev[1]
    ap.reconfigure(law, blend_s=1.0)
    u1 = ap.update(y)
    healthy_ix = np.arange(6) != 1
    assert_allclose(u1[healthy_ix], u_prev[healthy_ix], rtol=0, atol=1e-9)
    assert u1[1] == law.positions[0]
    b1 = ap._blend.copy()
    assert np.abs(b1).max() > 1e-6 and b1[1] == 0.0  # something left to blend, never on the held actuator
    n = 500
    for _ in range(n):
        u = ap.update(y)
    assert_allclose(ap._blend, b1 * math.exp(-DT / 1.0) ** n, rtol=1e-9, atol=1e-15)
    assert np.abs(ap._blend).max() < 1e-2 * np.abs(b1).max()
    assert u[1] == law.positions[0]


def test_a_held_actuator_keeps_its_last_command(backend, ap, healthy, travel):
    """The law holds the failed actuator's command where it was (a biased surface then stays at its estimate),
    not at the estimated position; a second law keeps that frozen command and freezes the newly held one."""
    y = _offset_state(healthy)
    for _ in range(50):
        ap.update(y)
    last = ap.u_bar.copy()
    estimate = float(last[1]) + 5 * D  # a +5 deg bias: the surface sits 5 deg from its command
    law = design_reconfigured(linearize(backend, trim_fixed(backend, V0, H0, {1: estimate})), 1, travel=travel)
    ap.reconfigure(law)
    ref = copy.deepcopy(ap)
    ref._frozen = {1: estimate}  # the same law commanding the estimate: the same filter input
    for _ in range(20):
        u = ap.update(y)
        assert u[1] == last[1] and ref.update(y)[1] == estimate
    # the measurement filter's model takes the held aileron where it is, not where it is commanded
    assert_array_equal(ap.filter.z, ref.filter.z)
    last5 = float(u[5])
    both = {1: estimate, 5: last5 + 2 * D}
    law2 = design_reconfigured(linearize(backend, trim_fixed(backend, V0, H0, both)), (1, 5), travel=travel)
    ap.reconfigure(law2)
    for _ in range(20):
        u = ap.update(y)
        assert u[1] == last[1] and u[5] == last5


def test_reconfigure_locks_the_airspeed(backend, ap, fault_trim, travel):
    law = design_reconfigured(linearize(backend, fault_trim(1, 8 * D)), 1, travel=travel)
    ap.reconfigure(law)
    ap.set_reference(airspeed_mps=30.0, altitude_m=110.0)
    assert ap.target[0] == law.airspeed_mps
    assert ap.target[1] == 110.0  # the height is tracked: not locked


# ------------------------------------------------------------------ the supervisor

class _Logic:
    """Stand-in for the diagnosis' actuator logic: the event tuple the supervisor reads."""

    method = "thresholds"

    def __init__(self, events):
        self.events = events

    def events_of(self, i):
        assert i == 0
        return self.events


class _Diagnosis:
    """Stand-in for the diagnosis: its events, and the hold / re-arm the supervisor asks of it."""

    def __init__(self, events):
        self.logic = _Logic(events)
        self.holds = []
        self.rearmed_at_s = [[]]

    def hold(self, actuator, value, t, lm=None):
        self.holds.append((actuator, value, t, lm))
        self.rearmed_at_s[0].append(t + 3.0)


def _run(ftc, diag, ap, y, k0, k1, u_hat=None, check=None):
    """Steps k0..k1-1 (t = k / 100) in the loop's order: supervisor, then autopilot."""
    for k in range(k0, k1):
        t = k / 100
        ftc.step(t, diag, None if u_hat is None else u_hat(t), ap)
        if check is not None:
            check(t)
        ap.update(y)


def test_supervisor_ambiguity_then_isolation(backend, ap, healthy):
    """Conservative after a held ambiguity, never reconfigured on it; reconfigured on the window's mean."""
    y = np.array(healthy.x, float)
    ap.set_reference(bank_rad=5 * D)
    ftc = FaultTolerance(FtcSettings(reconfigure=True, ambiguity_hold_s=1.0), backend, H0, DT)
    diag = _Diagnosis((10.0, None, None, ("aileron_right", "aileron_left")))

    def nominal(t):
        assert ftc.mode == "nominal" and ap.law is None, t

    _run(ftc, diag, ap, y, 1000, 1100, check=nominal)
    ftc.step(11.0, diag, None, ap)
    assert ftc.mode == "conservative" and ftc.conservative_at_s == 11.0 and ap.law is None
    assert ap.target[2] == 0.0
    ap.set_reference(bank_rad=20 * D, altitude_m=150.0)
    assert ap.target[2] == pytest.approx(10 * D, abs=1e-12)
    assert ap.target[1] == pytest.approx(H0 + 5.0, abs=1e-9)  # the height band: 5 m about the height held
    ap.update(y)

    def still_conservative(t):
        assert ftc.mode == "conservative" and ap.law is None, t

    _run(ftc, diag, ap, y, 1101, 1200, check=still_conservative)
    diag.logic.events = (10.0, "aileron_left", 12.0, ("aileron_left",))

    def u_hat(t):  # 3 deg until 12.3 s (outside the last 0.5 s), then 7 and 9 deg alternately: mean 8 deg
        u = np.array(healthy.u, float)
        u[2] = 3 * D if t < 12.3 else (7 * D if round(t * 100) % 2 else 9 * D)
        return u

    _run(ftc, diag, ap, y, 1200, 1300, u_hat=u_hat, check=still_conservative)
    ftc.step(13.0, diag, u_hat(13.0), ap)
    assert ftc.mode == "reconfigured" and ftc.reconfigured_at_s == 13.0
    assert ap.law is not None and ap.law.failed == (2,)
    rep = ftc.report()
    assert rep["ftc_mode"] == "reconfigured"
    assert rep["reconfiguration"]["failed_position"] == pytest.approx(8 * D, abs=1e-9)
    assert ap.law.positions[0] == rep["reconfiguration"]["failed_position"]
    assert [e["mode"] for e in rep["ftc_events"]] == ["conservative", "reconfigured"]
    # the diagnosis holds the same estimate as a known input (no model given here: it keeps its design)
    assert diag.holds == [(2, pytest.approx(8 * D, abs=1e-9), 13.0, None)]
    # until it has re-armed, its latched first isolation is not a second fault
    _run(ftc, diag, ap, y, 1301, 1600)
    assert ftc.mode == "reconfigured" and ftc.second_fault is None
    diag.logic.events = (None, None, None, ())
    _run(ftc, diag, ap, y, 1600, 1700)
    assert ftc.mode == "reconfigured"
    diag.logic.events = (17.0, "aileron_left", 17.4, ("aileron_left",))  # the held half moves again
    ftc.step(17.4, diag, None, ap)
    rep = ftc.report()
    assert rep["ftc_mode"] == "conservative" and rep["second_fault"]["isolated"] == "aileron_left"
    assert ap.law is not None and ap.law.failed == (2,)  # the one-held law flies on, within the limits
    assert ap.target[2] == 0.0  # wings level
    assert "aileron_left isolated again (the held actuator moved)" in rep["ftc_events"][-1]["reason"]
    assert len(diag.holds) == 1


@pytest.mark.parametrize("events", [
    (None, None, None, ()),
    (10.0, "sensor:V", 10.5, ("sensor:V",)),
    (10.0, None, None, ("rudder",)),
], ids=["nothing", "sensor-isolation", "one-candidate"])
def test_supervisor_stays_nominal(backend, ap, healthy, events):
    """No actuator isolated and no ambiguity: nothing changes, however long."""
    y = np.array(healthy.x, float)
    ap.set_reference(bank_rad=5 * D)
    ftc = FaultTolerance(FtcSettings(reconfigure=True), backend, H0, DT)
    _run(ftc, _Diagnosis(events), ap, y, 1000, 1300, u_hat=lambda t: np.array(healthy.u, float))
    assert ftc.mode == "nominal" and ap.law is None and ftc.events == []
    assert ap.target[2] == 5 * D
    assert ftc.report() == {"ftc_mode": "nominal", "reconfigured_at_s": None, "conservative_at_s": None,
                            "ftc_events": [], "ftc_limited": None, "second_fault": None}


# ------------------------------------------------------------------ [ftc]

SCENARIO = {"name": "t", "duration_s": 1.0, "trim": {"airspeed_mps": V0, "altitude_m": H0}}


@pytest.mark.parametrize("table, pattern", [
    ({"reconfigure": "yes"}, r"ftc\.reconfigure: expected true or false"),
    ({"reconfigure": True, "reconfigur": True}, r"ftc\.reconfigur: unknown key"),
    ({"conservative_bank_deg": 90}, r"ftc\.conservative_bank_deg: 90 is out of range"),
    ({"blend_s": -1}, r"ftc\.blend_s: -1 is out of range"),
], ids=["not-bool", "unknown-key", "bank-range", "negative-blend"])
def test_parse_ftc_table_errors(table, pattern):
    with pytest.raises(UserInputError, match=pattern):
        parse_ftc_table(table)


def test_parse_ftc_table_defaults_and_units():
    assert parse_ftc_table({}) == FtcSettings() and FtcSettings().reconfigure is False
    st = parse_ftc_table({"reconfigure": True, "conservative_bank_deg": 15, "blend_s": 0.5})
    assert st.reconfigure is True and st.blend_s == 0.5
    assert st.conservative_bank_rad == pytest.approx(15 * D, abs=1e-15)


def test_scenario_ftc_error_names_the_field():
    with pytest.raises(UserInputError, match=r"scenario t: ftc\.reconfigure: expected true or false"):
        parse_scenario({**SCENARIO, "ftc": {"reconfigure": "yes"}}, source="t")


# ------------------------------------------------------------------ one flight

def test_flight_stuck_elevator_reconfigured_then_a_second_fault():
    """Isolated, reconfigured one settle time later on the estimate, the height held within 3 m; the diagnosis,
    redesigned about the fault trim, then isolates a rudder bias, and the aircraft is reconfigured on four."""
    doc = {"name": "t", "backend": "builtin", "duration_s": 32.0, "seed": 3,
           "trim": {"airspeed_mps": V0, "altitude_m": H0},
           "environment": {"sensor_noise": True, "turbulence": "light"},
           "fault": [{"actuator": "elevator_left", "type": "stuck_at", "t_s": 10.0, "value_deg": 8.0},
                     {"actuator": "rudder", "type": "bias", "t_s": 28.0, "value_deg": 5.0}],
           "ftc": {"reconfigure": True}}
    s = fly(parse_scenario(doc, source="t"), write_log=False).summary
    assert s["isolated"] == "elevator_left" and s["candidates"] == ["elevator_left"] and s["aborted"] is None
    assert 1.0 - 1e-9 <= s["reconfigured_at_s"] - s["isolation_time_s"] <= 1.0 + DT + 1e-9
    rec = s["ftc_events"][0]
    assert rec["mode"] == "reconfigured" and abs(rec["estimated_position"] - 8 * D) <= 1 * D
    arm_s = load_fdi_defaults("aerosonde").arm_after_s
    assert rec["diagnosis"] == "redesigned" and rec["diagnosis_armed_at_s"] == pytest.approx(s["reconfigured_at_s"] + arm_s)
    assert s["post_fault_tracking"]["altitude_max_abs_m"] <= 3.0
    ev = s["diagnosis_events"]
    assert [e["isolated"] for e in ev] == ["elevator_left", "rudder"]  # nothing between the two
    assert 28.0 <= ev[1]["detection_time_s"] and ev[1]["isolation_time_s"] <= 29.5
    second = s["second_fault"]
    assert second["isolated"] == "rudder"
    assert 1.0 - 1e-9 <= second["reconfigured_at_s"] - ev[1]["isolation_time_s"] <= 1.0 + DT + 1e-9
    plan = s["reconfiguration"]  # the last: both held at their estimates
    assert s["ftc_mode"] == "reconfigured" and s["ftc_events"][-1]["held"] == ["elevator_left", "rudder"]
    assert plan["held_positions"]["elevator_left"] == rec["estimated_position"]
    assert plan["held_positions"]["rudder"] == s["ftc_events"][-1]["estimated_position"] == plan["failed_position"]


def test_batch_flies_ftc_scenarios_alone():
    scs = [parse_scenario({**SCENARIO, "name": n, **extra}, source="t") for n, extra in
           (("a", {}), ("b", {"ftc": {"reconfigure": True}}), ("c", {}), ("d", {"ftc": {}}))]
    assert batch_groups(scs, "builtin") == [[0, 2], [1], [3]]


def test_authority_margin_of_a_trim():
    """1 with every healthy surface centred, 0 at a limit; the held actuator does not count."""
    from uav_fdi.control.reconfigure import ReconfigurationPlan

    lo, hi = np.array([0.0] + [-0.4] * 5), np.array([1.0] + [0.4] * 5)
    u = np.array([0.3, 0.4, 0.0, 0.0, 0.0, 0.0])
    assert ReconfigurationPlan.margin_of(u, 1, lo, hi) == pytest.approx(1.0)
    u[3] = -0.3
    assert ReconfigurationPlan.margin_of(u, 1, lo, hi) == pytest.approx(0.25)
    assert ReconfigurationPlan.margin_of(u, 3, lo, hi) == pytest.approx(0.0)  # now aileron_right counts


def test_status_stream_reports_the_ftc_mode():
    """The mode in fdi_mask bits 18-19 and a CRITICAL STATUSTEXT when it changes (once per change)."""
    from uav_fdi.mavlink.link import mavlink2
    from uav_fdi.mavlink.status import MASK_FTC_SHIFT, StatusStream, fault_mask

    assert fault_mask(None, None, False, ftc_mode="glide") >> MASK_FTC_SHIFT == 3
    assert fault_mask(None, "elevator_left", True, ftc_mode="reconfigured") >> MASK_FTC_SHIFT & 3 == 1
    s = StatusStream()
    z = np.zeros(6)
    for k in range(300):
        t = k * 0.01
        mode = "nominal" if t < 1.0 else "reconfigured"
        s.update(t, z, z, np.zeros(6, int), 0.5, "elevator_left", 0.6, ftc_mode=mode)
    texts = [(sev, txt) for _, sev, txt in s.events if txt.startswith("FTC")]
    assert texts == [(mavlink2.MAV_SEVERITY_CRITICAL, "FTC reconfigured t=1.00s elev_l")]
