"""Fault entries of scenario files, the fault injector, and the isolation logic on small tables."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from uav_fdi.diagnosis.incidence import DONT_CARE
from uav_fdi.diagnosis.logic import IsolationLogic, consistent_columns, scaled_table
from uav_fdi.errors import UserInputError
from uav_fdi.runtime.faults import FaultInjector, parse_faults
from uav_fdi.runtime.scenario import parse_scenario


def _doc(faults=None, diagnosis=None, duration=20.0):
    d = {"name": "bad", "duration_s": duration, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}
    if faults is not None:
        d["fault"] = faults
    if diagnosis is not None:
        d["diagnosis"] = diagnosis
    return d


def _f(**kw):
    f = {"actuator": "elevator_right", "type": "stuck_at", "t_s": 5.0, "value_deg": 0.0}
    f.update(kw)
    return {k: v for k, v in f.items() if v is not None}


# (id, scenario dict, regex the message must match: the key and the fix)
BAD = [
    ("unknown-actuator", _doc([_f(actuator="flap")]),
     r"fault\[0\]\.actuator: unknown actuator 'flap'; choose one of throttle, aileron_right"),
    ("unknown-type", _doc([_f(type="jammed")]),
     r"fault\[0\]\.type: unknown fault type 'jammed'; choose one of stuck, stuck_at"),
    ("onset-beyond-end", _doc([_f(t_s=30.0)]),
     r"fault\[0\]\.t_s: onset 30(\.0)? s is not before the end of the flight .*choose an earlier onset"),
    ("onset-negative", _doc([_f(t_s=-1.0)]), r"fault\[0\]\.t_s: onset must be >= 0"),
    ("missing-actuator", _doc([_f(actuator=None)]), r"fault\[0\]\.actuator: missing; every fault needs actuator"),
    ("missing-t_s", _doc([_f(t_s=None)]), r"fault\[0\]\.t_s: missing"),
    ("missing-value_deg", _doc([_f(value_deg=None)]), r"fault\[0\]\.value_deg: missing; a stuck_at fault needs value_deg"),
    ("missing-effectiveness", _doc([_f(type="loss_of_effectiveness", value_deg=None)]),
     r"fault\[0\]\.effectiveness: missing; give the remaining effectiveness 0\.\.1"),
    ("missing-rate", _doc([_f(type="drift", value_deg=2.0)]), r"fault\[0\]\.rate_per_s: missing"),
    ("string-t_s", _doc([_f(t_s="5")]), r"fault\[0\]\.t_s: expected a finite number, got '5'"),
    ("bool-value", _doc([_f(value_deg=True)]), r"fault\[0\]\.value_deg: expected a finite number, got True"),
    ("string-effectiveness", _doc([_f(type="loss_of_effectiveness", value_deg=None, effectiveness="half")]),
     r"fault\[0\]\.effectiveness: expected a finite number"),
    ("effectiveness-range", _doc([_f(type="loss_of_effectiveness", value_deg=None, effectiveness=1.5)]),
     r"fault\[0\]\.effectiveness: must be in \[0, 1\)"),
    ("bad-side", _doc([_f(type="hardover", value_deg=None, side="up")]), r"fault\[0\]\.side: must be \"max\" or \"min\""),
    ("value_deg-on-throttle", _doc([_f(actuator="throttle", value_deg=10.0)]),
     r"fault\[0\]\.value_deg: not for the throttle; give value_pct instead"),
    ("value_pct-on-surface", _doc([_f(value_deg=None, value_pct=10.0)]),
     r"fault\[0\]\.value_pct: not for the elevator_right; give value_deg instead"),
    ("value-unused", _doc([_f(type="float")]), r"fault\[0\]\.value_deg: not used by a float fault; remove it"),
    ("unknown-key", _doc([_f(onset=3.0)]), r"fault\[0\]\.onset: unknown key.*allowed in a \[\[fault\]\] table: actuator"),
    ("two-faults-one-actuator", _doc([_f(), _f(type="float", value_deg=None, t_s=8.0)]),
     r"two faults on elevator_right; give at most one fault per actuator"),
    ("fault-not-array", _doc({"actuator": "rudder"}), r"fault: must be an array of tables: write \[\[fault\]\]"),
    ("diagnosis-unknown-key", _doc(diagnosis={"corection": True}),
     r"diagnosis\.corection: unknown key \(did you mean 'correction'\?\)"),
    ("diagnosis-bad-table", _doc(diagnosis={"table": "table1"}), r"diagnosis\.table: 'table1' is not one of derived, paper"),
    ("diagnosis-bad-bool", _doc(diagnosis={"correction": "yes"}), r"diagnosis\.correction: expected true or false"),
    ("diagnosis-bad-scale", _doc(diagnosis={"threshold_scale": 0}),
     r"diagnosis\.threshold_scale: expected a positive number"),
]


@pytest.mark.parametrize("doc,pattern", [pytest.param(d, p, id=i) for i, d, p in BAD])
def test_bad_entry_names_key_and_fix(doc, pattern):
    with pytest.raises(UserInputError, match=pattern):
        sc = parse_scenario(doc)
        # the onset against duration_s is checked when the flight starts (parse_scenario does not pass
        # duration_s to parse_faults): before any plant is built, so nothing is flown
        from uav_fdi.runtime.loop import fly

        fly(sc, write_log=False)


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return repr(v)


def _to_toml(doc):
    lines = []
    for k, v in doc.items():
        if not isinstance(v, (dict, list)):
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in doc.items():
        if isinstance(v, dict) and k != "fault":
            lines.append(f"[{k}]")
            lines += [f"{a} = {_toml_value(b)}" for a, b in v.items()]
        elif k == "fault" and isinstance(v, dict):
            lines.append(f"fault = {_toml_value(v)}")
        elif isinstance(v, list):
            for t in v:
                lines.append(f"[[{k}]]")
                lines += [f"{a} = {_toml_value(b)}" for a, b in t.items()]
    return "\n".join(lines) + "\n"


CLI_CASES = ["unknown-actuator", "unknown-type", "onset-beyond-end", "missing-t_s", "string-t_s",
             "value_deg-on-throttle", "two-faults-one-actuator", "diagnosis-unknown-key"]


@pytest.mark.parametrize("case", CLI_CASES)
def test_cli_bad_fault_exit_2(tmp_path, case):
    _, doc, pattern = next(b for b in BAD if b[0] == case)
    f = tmp_path / "bad.toml"
    f.write_text(_to_toml(doc))
    p = subprocess.run([sys.executable, "-m", "uav_fdi.cli", "fly", str(f), "--json", "--log-dir", str(tmp_path)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stderr.startswith("error:"), p.stderr
    assert "Traceback" not in p.stderr
    assert p.stdout == ""
    import re

    assert re.search(pattern, p.stderr), p.stderr
    assert not list(tmp_path.glob("*.npz"))  # nothing flown, nothing logged


def test_valid_faults_round_trip():
    faults = parse_faults([
        {"actuator": "throttle", "type": "bias", "t_s": 1.0, "value_pct": -10.0},
        {"actuator": "rudder", "type": "drift", "t_s": 0.5, "value_deg": 8.0, "rate_per_s": 0.5},
        {"actuator": "aileron_left", "type": "hardover", "t_s": 2.0},
        {"actuator": "elevator_left", "type": "loss_of_effectiveness", "t_s": 3.0, "effectiveness": 0.0},
    ])
    # file order is kept, so that error messages and reports index faults as the user wrote them
    assert [f.actuator for f in faults] == ["throttle", "rudder", "aileron_left", "elevator_left"]
    d = {f.actuator: f.to_dict() for f in faults}
    assert d["throttle"]["value_pct"] == pytest.approx(-10.0)
    assert d["rudder"]["value_deg"] == pytest.approx(8.0) and d["rudder"]["rate_per_s"] == 0.5
    assert d["aileron_left"]["side"] == "max"
    assert d["elevator_left"]["effectiveness"] == 0.0


# ------------------------------------------------------------------ FaultInjector

U_MIN = np.array([0.0] + [-0.4] * 5)
U_MAX = np.array([1.0] + [0.4] * 5)
CMD = np.array([0.5, 0.1, -0.1, -0.12, -0.12, 0.02])
POS = np.array([0.45, 0.08, -0.08, -0.11, -0.11, 0.03])


def _inject(fault, t, cmd=CMD, pos=POS, inj=None):
    inj = inj or FaultInjector(parse_faults([fault]), U_MIN, U_MAX)
    return inj.apply(t, cmd, pos), inj


@pytest.mark.parametrize("fault,index,expected", [
    ({"actuator": "elevator_right", "type": "stuck_at", "t_s": 1.0, "value_deg": 8.0}, 3, math.radians(8.0)),
    ({"actuator": "throttle", "type": "stuck_at", "t_s": 1.0, "value_pct": 0.0}, 0, 0.0),
    ({"actuator": "aileron_left", "type": "float", "t_s": 1.0}, 2, 0.0),
    ({"actuator": "throttle", "type": "float", "t_s": 1.0}, 0, 0.0),
    ({"actuator": "rudder", "type": "hardover", "t_s": 1.0, "side": "max"}, 5, 0.4),
    ({"actuator": "rudder", "type": "hardover", "t_s": 1.0, "side": "min"}, 5, -0.4),
    ({"actuator": "throttle", "type": "hardover", "t_s": 1.0}, 0, 1.0),
    ({"actuator": "aileron_right", "type": "loss_of_effectiveness", "t_s": 1.0, "effectiveness": 0.5}, 1, 0.05),
    ({"actuator": "aileron_right", "type": "bias", "t_s": 1.0, "value_deg": 2.0}, 1, 0.1 + math.radians(2.0)),
    ({"actuator": "throttle", "type": "bias", "t_s": 1.0, "value_pct": -10.0}, 0, 0.4),
])
def test_injector_transforms_only_its_actuator_after_onset(fault, index, expected):
    before, inj = _inject(fault, 0.99)
    np.testing.assert_array_equal(before, CMD)
    after, _ = _inject(fault, 1.0, inj=inj)
    assert after[index] == pytest.approx(expected)
    others = np.arange(6) != index
    np.testing.assert_array_equal(after[others], CMD[others])


def test_injector_drift_profile():
    f = {"actuator": "elevator_left", "type": "drift", "t_s": 2.0, "value_deg": 8.0, "rate_per_s": 0.5}
    inj = FaultInjector(parse_faults([f]), U_MIN, U_MAX)
    for t in (2.0, 3.0, 6.0, 40.0):
        u = inj.apply(t, CMD, POS)
        assert u[4] - CMD[4] == pytest.approx(math.radians(8.0) * (1 - math.exp(-0.5 * (t - 2.0))))
    assert inj.apply(1.9, CMD, POS)[4] == CMD[4]


def test_injector_stuck_holds_the_onset_position():
    inj = FaultInjector(parse_faults([{"actuator": "aileron_right", "type": "stuck", "t_s": 1.0}]), U_MIN, U_MAX)
    assert inj.apply(0.5, CMD, POS)[1] == CMD[1]
    assert inj.apply(1.0, CMD, POS)[1] == POS[1]  # the true position at onset, not the command
    moved_pos = POS + 0.2
    for t in (1.01, 2.0, 5.0):
        assert inj.apply(t, CMD + 0.3, moved_pos)[1] == POS[1]
    inj.reset()
    assert inj.apply(3.0, CMD, moved_pos)[1] == moved_pos[1]  # after reset: latched anew


def test_injector_several_faults():
    faults = parse_faults([{"actuator": "rudder", "type": "float", "t_s": 1.0},
                           {"actuator": "throttle", "type": "stuck_at", "t_s": 2.0, "value_pct": 30.0}])
    inj = FaultInjector(faults, U_MIN, U_MAX)
    u = inj.apply(1.5, CMD, POS)
    assert u[5] == 0.0 and u[0] == CMD[0]
    u = inj.apply(2.5, CMD, POS)
    assert u[5] == 0.0 and u[0] == pytest.approx(0.3)


def test_one_flight_injector_equals_the_batch_code_for_every_type():
    """The one-flight path (floats, fault by fault) gives exactly the batch's rows, every fault type at once."""
    faults = parse_faults([
        {"actuator": "throttle", "type": "loss_of_effectiveness", "t_s": 0.3, "effectiveness": 0.4},
        {"actuator": "aileron_right", "type": "stuck", "t_s": 0.5},
        {"actuator": "aileron_left", "type": "drift", "t_s": 0.7, "value_deg": -6.0, "rate_per_s": 0.8},
        {"actuator": "elevator_right", "type": "bias", "t_s": 0.9, "value_deg": 3.0},
        {"actuator": "elevator_left", "type": "hardover", "t_s": 1.1, "side": "min"},
        {"actuator": "rudder", "type": "stuck_at", "t_s": 1.3, "value_deg": 4.0}])
    floated = parse_faults([{"actuator": "rudder", "type": "float", "t_s": 0.2}])
    rng = np.random.default_rng(8)
    for fl in (faults, floated):
        one, batch = FaultInjector(fl, U_MIN, U_MAX), FaultInjector([fl, ()], U_MIN, U_MAX)
        for k in range(300):
            t = 0.01 * k
            cmd, pos = CMD + rng.normal(0.0, 0.1, 6), POS + rng.normal(0.0, 0.1, 6)
            got = one.apply(t, cmd, pos)
            ref = batch.apply(t, np.stack([cmd, cmd]), np.stack([pos, pos]))
            np.testing.assert_array_equal(got, ref[0])
            np.testing.assert_array_equal(ref[1], cmd)
        assert not np.array_equal(got, cmd)


def test_injector_default_limits_are_the_aircraft_s():
    from uav_fdi.aircraft.params import load_aircraft

    ac = load_aircraft()
    inj = FaultInjector(parse_faults([{"actuator": "elevator_left", "type": "hardover", "t_s": 0.0,
                                       "side": "min"}]))
    assert inj.apply(0.0, CMD, POS)[4] == ac.u_min[4]


# ------------------------------------------------------------------ logic on small tables

X = DONT_CARE
NAMES3 = ("a", "b", "c")
TABLE3 = np.array([[1, 0, 1],
                   [0, 1, 1],
                   [X, 1, 0]])


def _logic(table=TABLE3, sigma=(1.0, 1.0, 1.0), **kw):
    kw.setdefault("persist_s", 0.05)
    kw.setdefault("isolate_hold_s", 0.1)
    return IsolationLogic(table, sigma, dt=0.01, names=NAMES3[:len(sigma)], **kw)


def _run(logic, rows, t0=0.0):
    for k, r in enumerate(rows):
        logic.step(t0 + 0.01 * k, np.asarray(r, float))
    return logic


def test_consistent_columns_ignores_dont_care():
    assert consistent_columns(TABLE3, [1, 0, 0]) == [0]
    assert consistent_columns(TABLE3, [1, 0, 1]) == [0]  # mu_c is "x" for a
    assert consistent_columns(TABLE3, [0, 1, 1]) == [1]
    assert consistent_columns(TABLE3, [1, 1, 0]) == [2]
    assert consistent_columns(TABLE3, [1, 1, 1]) == []
    assert consistent_columns(np.full((2, 2), X), [0, 1]) == [0, 1]


def test_scaled_table_levels():
    G = np.array([[1.0, 0.0], [0.3, 1.0]])
    sigma = np.array([1.0, 1.0])
    # a fault of size 10 on actuator 0: leak 3 > 2 sigma -> 1
    t = scaled_table(G, r=np.array([10.0, 3.0]), sigma=sigma)
    assert t[:, 0].tolist() == [1, 1]
    # size 4: leak 1.2 sits between sigma/2 and 2 sigma -> don't care
    t = scaled_table(G, r=np.array([4.0, 1.2]), sigma=sigma)
    assert t[:, 0].tolist() == [1, X]
    # size 1: leak 0.3 < sigma/2 -> 0, and the own entry 1.0 is "x" (neither > 2 nor < 0.5)
    t = scaled_table(G, r=np.array([1.0, 0.3]), sigma=sigma)
    assert t[:, 0].tolist() == [X, 0]
    assert t[0, 1] == 0  # G[0, 1] = 0: never set, whatever the size


def test_single_sample_spike_raises_no_flag():
    logic = _run(_logic(), [[0, 0, 0]] * 10 + [[5.0, 0, 0]] + [[0, 0, 0]] * 20)
    assert not logic.detected and logic.flag_times == [] and logic.isolated is None
    # a run of samples shorter than persist_s (5 samples) also does not
    logic = _run(_logic(), [[0, 0, 0]] * 10 + [[5.0, 0, 0]] * 4 + [[0, 0, 0]] * 20)
    assert not logic.detected


def test_persistent_deviation_detects_then_isolates_and_latches():
    rows = [[0, 0, 0]] * 10 + [[0, 3.0, 3.0]] * 30 + [[0, 0, 0]] * 30 + [[3.0, 0, 0]] * 30
    logic = _run(_logic(), rows)
    assert logic.detected and logic.first_flag in ("b", "c")
    assert logic.detection_time_s == pytest.approx(0.14)  # 5th sample over threshold
    assert logic.isolated == "b"
    assert logic.isolation_time_s == pytest.approx(0.14 + 0.09)  # held for 10 samples
    assert logic.signature.tolist() == [0, 1, 1]
    # latched: a later, different pattern does not change the isolation
    assert logic.isolated == "b" and logic.isolation_time_s == pytest.approx(0.23)


def test_ambiguous_pattern_detected_not_isolated():
    table = np.array([[1, 1], [1, 1]])  # two identical columns: never separable
    logic = IsolationLogic(table, [1.0, 1.0], dt=0.01, persist_s=0.03, isolate_hold_s=0.05, names=("a", "b"))
    _run(logic, [[3.0, 3.0]] * 50)
    assert logic.detected and logic.isolated is None


def test_dont_care_entries_do_not_block_isolation():
    # column a has mu_c = x: a fault on a that also raises c is still isolated as a
    logic = _run(_logic(), [[3.0, 0, 3.0]] * 30)
    assert logic.isolated == "a" and logic.signature.tolist() == [1, 0, 1]
    logic = _run(_logic(), [[3.0, 0, 0]] * 30)
    assert logic.isolated == "a"


def test_inconsistent_pattern_not_isolated():
    logic = _run(_logic(), [[3.0, 3.0, 3.0]] * 30)  # no column has all three
    assert logic.detected and logic.isolated is None


def test_arm_after_suppresses_early_flags():
    logic = _run(_logic(arm_after_s=0.5), [[3.0, 0, 0]] * 40 + [[0, 0, 0]] * 20)
    assert not logic.detected
    logic = _run(_logic(arm_after_s=0.5), [[3.0, 0, 0]] * 100)
    assert logic.detected and logic.detection_time_s >= 0.5


def test_adaptive_threshold_follows_noise_level():
    rng = np.random.default_rng(0)
    logic = IsolationLogic(np.eye(1, dtype=int), [0.1], dt=0.01, persist_s=0.05, isolate_hold_s=0.1,
                           names=("a",), kappa=5.0, rms_window_s=1.0, arm_after_s=3.0, rms_delay_s=0.5)
    for k in range(600):  # 6 s of noise of RMS 0.5: sigma ~ 2.5, no flag
        logic.step(0.01 * k, rng.normal(0, 0.5, 1))
    assert not logic.detected
    assert 2.0 < float(logic.sigma[0]) < 3.0


def test_kappa_is_read_only_and_setting_it_switches_the_adaptive_thresholds():
    logic = _logic()
    assert not logic._adaptive
    with pytest.raises(ValueError, match="read-only"):
        logic.kappa[0] = 5.0  # an in-place write could not switch the cached flag: refused
    logic.kappa = (0.0, 6.0, 0.0)
    assert logic._adaptive and logic.kappa.tolist() == [0.0, 6.0, 0.0]
    logic.reset()
    # a steady 0.5 on b: 6 x its running RMS (3.0) lifts b's threshold above its 1.0 floor; a's stays
    _run(logic, [[0.0, 0.5, 0.0]] * 400)
    assert logic.sigma[1] > 1.0 and logic.sigma[0] == 1.0
