"""``uav-fdi check`` and :func:`actuator_structure`: the derived structural incidence of any actuator set.

The example sets are built from the committed linear model of the paper's aircraft: its six actuators; a stock
light aircraft's four (ganged ailerons, one elevator); a flying wing (two elevons and a throttle); twins (two
throttles, on the wings or on the centreline).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hostile import ROOT, assert_rejected, cli
from uav_fdi.aircraft.params import load_aircraft
from uav_fdi.linear.isolability import actuator_structure, gust_directions
from uav_fdi.linear.linearize import load_linear_model

LM = load_linear_model(ROOT / "trim" / "builtin_25mps_100m.json")
T, AR, AL, ER, EL, R = (LM.B[:, j] for j in range(6))
SPAN = load_aircraft("aerosonde").wing_span_m
GUSTS = gust_directions(LM.A, 25.0, 100.0, "light", span_m=SPAN)


def _thrust_yaw(arm_m):
    """A throttle half's column with its yaw moment: the engine ``arm_m`` off the plane of symmetry."""
    ac = load_aircraft("aerosonde")
    col = T / 2.0
    col = col.copy()
    col[7] = -arm_m * ac.max_thrust_N / 2.0 / ac.inertia_kgm2[2, 2]  # right engine: nose left
    return col


SETS = {
    "paper six": (np.column_stack([T, AR, AL, ER, EL, R]),
                  ("throttle", "aileron_right", "aileron_left", "elevator_right", "elevator_left", "rudder"),
                  {"aileron_right": "aileron_left", "aileron_left": "aileron_right",
                   "elevator_right": "elevator_left", "elevator_left": "elevator_right"}),
    "stock four": (np.column_stack([T, AL - AR, ER + EL, R]), ("throttle", "aileron", "elevator", "rudder"), {}),
    "flying wing": (np.column_stack([T, AR + ER, AL + EL]), ("throttle", "elevon_right", "elevon_left"),
                    {"elevon_right": "elevon_left", "elevon_left": "elevon_right"}),
    "twin on the wings": (np.column_stack([_thrust_yaw(0.6), _thrust_yaw(-0.6), AL - AR, ER + EL, R]),
                          ("throttle_right", "throttle_left", "aileron", "elevator", "rudder"), {}),
    "twin on the centreline": (np.column_stack([T / 2, T / 2, AL - AR, ER + EL, R]),
                               ("throttle_1", "throttle_2", "aileron", "elevator", "rudder"), {}),
}


def _pair(r, a, b):
    return r["pairs"][r["names"].index(a)][r["names"].index(b)]


@pytest.mark.parametrize("name", list(SETS))
def test_structure_of_each_example_set(name):
    B, names, mirrors = SETS[name]
    r = actuator_structure(LM.A, B, names=names, mirrors=mirrors, gusts=GUSTS)
    m = len(names)
    assert np.allclose(r["whitened_angle_deg"], np.transpose(r["whitened_angle_deg"]))
    assert all(r["pairs"][i][i] == "-" for i in range(m))
    assert sorted(n for g in r["groups"] for n in g) == sorted(names)  # the groups partition the set
    if name == "twin on the centreline":  # the same column twice: one actuator for isolation
        assert r["rank_CB"] == m - 1 and r["groups"][0] == ["throttle_1", "throttle_2"]
        assert _pair(r, "throttle_1", "throttle_2") == "none" and r["reconstructible"] == [False, False, True, True,
                                                                                            True]
    else:
        assert r["rank_CB"] == m and all(r["reconstructible"]) and all(len(g) == 1 for g in r["groups"])
    if name == "paper six":  # the elevator halves differ by a roll leak the roll gust hides: active only
        assert _pair(r, "elevator_right", "elevator_left") == "active"
        assert r["whitened_angle_deg"][3][4] < 6.0 < 20.0 < r["whitened_angle_deg"][1][2]
        assert _pair(r, "aileron_right", "aileron_left") == "passive"
    if name == "twin on the wings":  # differential thrust yaws: separable, but close in gusts
        assert _pair(r, "throttle_right", "throttle_left") in ("weak", "passive")
        assert 0.0 < r["whitened_angle_deg"][0][1] < r["whitened_angle_deg"][2][3]
    if name == "flying wing":  # each elevon rolls and pitches: far apart even in gusts
        assert all(c == "passive" for i, row in enumerate(r["pairs"]) for j, c in enumerate(row) if i != j)
    if name == "stock four":  # ganged ailerons and the rudder both roll and yaw: close once whitened, not mirrored
        assert _pair(r, "aileron", "elevator") == "passive" and _pair(r, "aileron", "rudder") == "weak"


def test_whitening_is_what_makes_the_elevator_halves_close():
    B, names, mirrors = SETS["paper six"]
    raw = actuator_structure(LM.A, B, names=names, mirrors=mirrors)
    white = actuator_structure(LM.A, B, names=names, mirrors=mirrors, gusts=GUSTS)
    # unwhitened, the ailerons' columns are closer than the elevators' (6.5 vs 24 deg); in gusts the other way
    assert raw["angle_deg"][1][2] < raw["angle_deg"][3][4]
    assert white["whitened_angle_deg"][3][4] < white["whitened_angle_deg"][1][2]
    assert not raw["whitened"] and raw["whitened_angle_deg"] == raw["angle_deg"]


def test_an_unmeasured_direction_makes_actuators_indeterminate():
    """Without p and r measured, rudder and ailerons act on what is left through beta alone."""
    B, names, _ = SETS["stock four"]
    C = np.eye(9)[[1, 2, 3, 6, 8]]  # theta, V, alpha, q, Z
    r = actuator_structure(LM.A, B, C=C, names=names)
    assert r["rank_CB"] < 4 and not all(r["reconstructible"])


def test_check_cli_on_the_committed_trim():
    rc, out, err = cli(["check", "--trim", ROOT / "trim" / "builtin_25mps_100m.json"])
    assert rc == 0, err
    assert "rank C B = 6 of 6" in out and "A 4.9" in out and "every actuator can be isolated" in out
    rc, out, _ = cli(["check", "--trim", ROOT / "trim" / "builtin_25mps_100m.json", "--json"])
    r = json.loads(out)
    assert r["mirrors"]["elevator_left"] == "elevator_right" and r["isolable"] is True
    assert len(r["paper_observers"]) == 2 and all(g["rank_CB"] == 3 for g in r["paper_observers"])


def test_check_cli_on_a_system_with_an_unseparable_pair(tmp_path):
    B, names, _ = SETS["twin on the centreline"]
    sys_file = tmp_path / "twin.json"
    sys_file.write_text(json.dumps({"A": LM.A.tolist(), "B": B.tolist(), "input_names": list(names)}))
    rc, out, err = cli(["check", "--system", sys_file, "--airspeed-mps", "25"])
    assert rc == 1, err
    assert "one signature: {throttle_1, throttle_2}" in out and "not every pair can be isolated" in out


def test_check_cli_errors(tmp_path):
    assert_rejected(["check"], r"give exactly one model source")
    assert_rejected(["check", "--backend", "builtin"], r"--backend needs --airspeed-mps")
    assert_rejected(["check", "--trim", ROOT / "trim" / "builtin_25mps_100m.json", "--mirror", "rudder:flap"],
                    r"--mirror: rudder:flap must name two actuators")
    assert_rejected(["check", "--trim", tmp_path / "none.json"], r"does not exist")
