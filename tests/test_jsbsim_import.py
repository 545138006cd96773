"""Stock JSBSim models: ``uav-fdi aircraft import-jsbsim`` and ``uav-fdi trim`` of an imported model.

Real JSBSim, the wheel's own c172x and c310, every output in ``tmp_path``.  Sign conventions (JSBSim's,
measured here on c172x at 50 m/s): a positive elevator position (trailing edge down) pitches the nose down
(dq/dt < 0); a positive aileron position U = (left - right) / 2 (left trailing edge down) rolls right
(dp/dt > 0); a positive rudder position (trailing edge left, c172x's Cn_dr < 0) yaws the nose left
(dr/dt < 0); throttle accelerates (dV/dt > 0).

The linear model's step response is compared with JSBSim's over 0.5 s from the trim, with the FCS in trim
mode (ideal actuators: the linear model's inputs are the positions; c172x's elevator actuator has a
0.05 rad hysteresis that would swallow a 0.5 deg step).  Measured errors (max over the run / peak of the
linear response): elevator 0.5 deg: alpha 1.2 %, theta 1.0 %, V 3.8 %, q 7.7 % (q's is JSBSim's one-step
delay of the control: 1.9e-3 rad/s = dq/dt x dt); aileron 0.5 deg: phi 1.4 %, p 5.3 %; rudder 0.5 deg:
beta 1.4 %, r 2.8 %.  The throttle is not compared: the engine and propeller speed are quasi-steady in the
linear model but a state of JSBSim's (a 0.05 throttle step reaches 6 % of the linear V change in 0.5 s).
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from uav_fdi.aircraft.jsbsim_import import (import_jsbsim_model, jsbsim_data_root, load_imported_aircraft)
from uav_fdi.cli.main import main
from uav_fdi.linear.modes import try_named_modes
from uav_fdi.linear.stock_jsbsim import StockJSBSim, trim_and_linearize_stock

ROOT = Path(__file__).resolve().parents[1]
V_TRIM = 50.0  # c172x trims at 35..65 m/s (FGTrim, 100 m); 50 m/s is a cruise speed, throttle 0.72
STATES = ("phi", "theta", "V", "alpha", "beta", "p", "q", "r", "Z")


@pytest.fixture(scope="module")
def c172x(tmp_path_factory):
    folder = tmp_path_factory.mktemp("stock") / "c172x"
    report = import_jsbsim_model("c172x", folder)
    return folder, report


@pytest.fixture(scope="module")
def linear(c172x):
    folder, _ = c172x
    model = StockJSBSim(folder)
    return model, trim_and_linearize_stock(model, V_TRIM, 100.0)


def _hashes(paths):
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}


def test_import_of_c172x_finds_its_four_actuators(c172x):
    folder, report = c172x
    doc = tomllib.loads((folder / "aircraft.toml").read_text())
    assert doc["name"] == "c172x" and "c172x.xml" in doc["description"]
    assert doc["jsbsim"]["model"] == "c172x" and doc["jsbsim"]["path"] == "jsbsim/aircraft/c172x/c172x.xml"
    acts = {a["name"]: a for a in doc["actuator"]}
    assert list(acts) == ["throttle", "aileron", "elevator", "rudder"]
    assert acts["throttle"]["kind"] == "engine" and acts["throttle"]["command"] == "fcs/throttle-cmd-norm"
    assert acts["throttle"]["positions"] == ["fcs/throttle-pos-norm"]
    assert (acts["throttle"]["min"], acts["throttle"]["max"]) == (0.0, 1.0)
    assert acts["aileron"]["command"] == "fcs/aileron-cmd-norm"
    assert acts["aileron"]["positions"] == ["fcs/left-aileron-pos-rad", "fcs/right-aileron-pos-rad"]  # ganged
    assert acts["aileron"]["position_signs"] == [1, -1]
    assert acts["elevator"]["positions"] == ["fcs/elevator-pos-rad"]
    assert acts["rudder"]["positions"] == ["fcs/rudder-pos-rad"]
    # c172x.xml: aileron range -20/+15 deg x 0.01745 clipped to -0.35/+0.26 rad, (left - right)/2 at +-1;
    # elevator -28/+23 deg x 0.01745 + 0.002 bias clipped to +-0.34 rad; rudder +-16 deg x 0.01745
    expect = {"aileron": (0.26 + 20 * 0.01745) / 2, "elevator": 0.34, "rudder": 16 * 0.01745}
    for name, lim in expect.items():
        assert acts[name]["kind"] == "surface" and "mirror" not in acts[name]
        assert acts[name]["min_deg"] == pytest.approx(-math.degrees(lim), abs=1e-6)
        assert acts[name]["max_deg"] == pytest.approx(math.degrees(lim), abs=1e-6)
    ac = load_imported_aircraft(folder)
    assert ac.actuator_names == ("throttle", "aileron", "elevator", "rudder")
    assert ac.actuators[2].max == pytest.approx(0.34)
    copied = set(report["copied"])
    assert {"jsbsim/aircraft/c172x/c172x.xml", "jsbsim/engine/eng_io320.xml", "jsbsim/engine/prop_75in2f.xml",
            "jsbsim/systems/Autopilot.xml", "jsbsim/systems/GNCUtilities.xml"} <= copied


def test_import_and_trim_leave_the_original_model_files_unchanged(tmp_path):
    wheel = jsbsim_data_root()
    originals = sorted((wheel / "aircraft" / "c172x").rglob("*")) + [
        wheel / "engine" / "eng_io320.xml", wheel / "engine" / "prop_75in2f.xml",
        wheel / "systems" / "Autopilot.xml", wheel / "systems" / "GNCUtilities.xml"]
    originals = [p for p in originals if p.is_file()]
    listing = sorted(p.name for p in (wheel / "aircraft" / "c172x").iterdir())
    before = _hashes(originals)
    assert main(["aircraft", "import-jsbsim", "c172x", "--out", str(tmp_path / "ac")]) == 0
    assert main(["trim", "--aircraft", str(tmp_path / "ac"), "--backend", "jsbsim", "--airspeed-mps", "50",
                 "--altitude-m", "100", "--json"]) == 0
    assert _hashes(originals) == before
    assert sorted(p.name for p in (wheel / "aircraft" / "c172x").iterdir()) == listing


def test_cli_import_json_then_trim_writes_a_trim_file_with_four_inputs(tmp_path, capsys):
    folder = tmp_path / "my-c172x"
    assert main(["aircraft", "import-jsbsim", "c172x", "--out", str(folder), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["model"] == "c172x" and r["engines"] == 1 and len(r["actuators"]) == 4
    out = tmp_path / "trim.json"
    assert main(["trim", "--aircraft", str(folder), "--backend", "jsbsim", "--airspeed-mps", "50",
                 "--altitude-m", "100", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "short_period" in text and "phugoid" in text
    d = json.loads(out.read_text())
    committed = json.loads((ROOT / "trim" / "jsbsim_25mps_100m.json").read_text())
    assert set(committed) - {"aircraft_folder"} <= set(d)  # the trim/*.json keys
    assert d["backend"] == "jsbsim" and d["aircraft"] == "c172x"
    assert d["input_names"] == ["throttle", "aileron", "elevator", "rudder"]
    assert d["input_units"] == ["1", "rad", "rad", "rad"]
    assert len(d["u"]) == 4 and np.array(d["B"]).shape == (9, 4) and np.array(d["A"]).shape == (9, 9)
    assert max(abs(v) for v in d["residual"].values()) < 1e-6
    assert Path(d["aircraft_folder"]) == folder.resolve()
    # the linear stage takes the four inputs: load it, and `check` what the four allow to isolate
    from uav_fdi.linear.linearize import load_linear_model

    lm = load_linear_model(out)
    assert lm.B.shape == (9, 4) and lm.input_names == ("throttle", "aileron", "elevator", "rudder")
    assert main(["check", "--trim", str(out), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["rank_CB"] == 4 and r["groups"] == [["throttle"], ["aileron"], ["elevator"], ["rudder"]]
    assert r["isolable"] and r["pairs"][1][2] == "passive"  # aileron | elevator


def test_trim_of_c172x_at_50_mps(linear):
    _, d = linear
    x, u = np.array(d["x"]), np.array(d["u"])
    assert x[2] == pytest.approx(V_TRIM) and x[8] == pytest.approx(-100.0)
    assert x[1] == pytest.approx(x[3], abs=1e-4)  # level: theta = alpha (wings nearly level)
    assert 0.6 < u[0] < 0.85  # measured 0.721
    assert 0.0 < math.degrees(u[2]) < 10.0  # elevator 4.93 deg
    assert abs(math.degrees(u[1])) < 3.0 and abs(math.degrees(u[3])) < 3.0  # propeller torque: -1.39, -0.04 deg
    assert d["trim_method"] == "fgtrim+newton"
    assert max(abs(v) for v in d["residual"].values()) < 1e-8


def test_b_columns_have_jsbsims_signs(linear):
    _, d = linear
    B = np.array(d["B"])
    j = {n: i for i, n in enumerate(d["input_names"])}
    s = {n: i for i, n in enumerate(STATES)}
    assert B[s["V"], j["throttle"]] > 1.0  # 4.27 m/s^2 per unit throttle (engine steady)
    assert B[s["q"], j["elevator"]] < -10.0  # -22.1 /s^2 per rad: trailing edge down, nose down
    assert B[s["p"], j["aileron"]] > 10.0  # 21.5: left down, right up, roll right
    assert B[s["r"], j["rudder"]] < -1.0  # -2.68: trailing edge left, nose left
    assert B[s["beta"], j["rudder"]] > 0.0
    # each surface mostly acts on its own axis
    assert abs(B[s["p"], j["elevator"]]) < 0.05 * abs(B[s["q"], j["elevator"]])
    assert abs(B[s["q"], j["aileron"]]) < 0.05 * abs(B[s["p"], j["aileron"]])


def test_eigenvalues_have_a_short_period_and_a_phugoid_and_are_stable(linear):
    _, d = linear
    A = np.array(d["A"])
    modes, unnamed = try_named_modes(A)
    assert not unnamed
    sp, ph = modes["short_period"], modes["phugoid"]
    assert 3.0 < sp["natural_frequency_rad_s"] < 12.0 and 0.4 < sp["damping"] < 0.95  # 6.40 rad/s, 0.70
    assert 0.1 < ph["natural_frequency_rad_s"] < 0.4 and 0.0 < ph["damping"] < 0.3  # 0.212 rad/s, 0.107
    assert 1.0 < modes["dutch_roll"]["natural_frequency_rad_s"] < 4.0  # 2.19 rad/s, damping 0.17
    assert np.max(np.linalg.eigvals(A).real) < 1e-6  # all stable (height mode -8e-4)


def _nonlinear_step(model, d, j, du, T):
    """JSBSim from the trim with actuator j's position stepped by du (FCS in trim mode): X(t) - X(t) unstepped."""
    x0 = np.array(d["x"])
    cmd0 = np.array([c["cmd"] for c in d["actuator_commands"]])
    slope = d["actuator_commands"][j]["u_per_cmd"]
    runs = []
    for step in (0.0, du):
        model.set_ic(x0, cmd0)
        c = cmd0.copy()
        c[j] += step / slope
        model.set_commands(c)
        model.fdm.set_trim_status(True)
        try:
            xs, us = [model.state()], [model.positions()]
            for _ in range(int(round(T / model.dt))):
                model.step()
                xs.append(model.state())
                us.append(model.positions())
        finally:
            model.fdm.set_trim_status(False)
        runs.append((np.array(xs), np.array(us)))
    (xb, _), (xs, us) = runs
    assert us[-1][j] - us[0][j] == pytest.approx(du, rel=1e-6)  # the position JSBSim produced
    return xs - xb


def _linear_step(A, B, j, du, T, dt):
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * dt)
    dU = np.zeros(m)
    dU[j] = du
    x, out = np.zeros(n), [np.zeros(n)]
    for _ in range(int(round(T / dt))):
        x = E[:n, :n] @ x + E[:n, n:] @ dU
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("actuator, limits", [
    ("elevator", {"alpha": 0.03, "theta": 0.03, "V": 0.06, "q": 0.10}),
    ("aileron", {"phi": 0.03, "p": 0.08, "beta": 0.05}),
    ("rudder", {"beta": 0.03, "r": 0.05, "phi": 0.05}),
])
def test_linear_model_predicts_jsbsims_small_step_response(linear, actuator, limits):
    model, d = linear
    A, B = np.array(d["A"]), np.array(d["B"])
    j = d["input_names"].index(actuator)
    du, T = math.radians(0.5), 0.5
    nl = _nonlinear_step(model, d, j, du, T)
    li = _linear_step(A, B, j, du, T, model.dt)
    for name, tol in limits.items():
        i = STATES.index(name)
        peak = np.max(np.abs(li[:, i]))
        err = np.max(np.abs(nl[:, i] - li[:, i])) / peak
        assert peak > 1e-4, (name, peak)
        assert err < tol, f"{actuator} -> {name}: {err:.3f} of the peak {peak:.3e}"


def test_import_of_c310_finds_two_throttles(tmp_path):
    r = import_jsbsim_model("c310", tmp_path / "c310")
    names = [a["name"] for a in r["actuators"]]
    assert names == ["throttle_1", "throttle_2", "aileron", "elevator", "rudder"]
    assert r["engines"] == 2
    assert [a["command"] for a in r["actuators"][:2]] == ["fcs/throttle-cmd-norm[0]", "fcs/throttle-cmd-norm[1]"]
    assert [a["positions"] for a in r["actuators"][:2]] == [["fcs/throttle-pos-norm[0]"], ["fcs/throttle-pos-norm[1]"]]
    el = r["actuators"][3]
    assert (el["min_deg"], el["max_deg"]) == pytest.approx((-14 * 0.01745 * 180 / math.pi, 4 * 0.01745 * 180 / math.pi))
    assert "jsbsim/engine/engIO470D.xml" in r["copied"] and "jsbsim/engine/propC10v.xml" in r["copied"]


def test_unknown_model_is_exit_2_naming_it(tmp_path, capsys):
    assert main(["aircraft", "import-jsbsim", "no-such-plane", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "no JSBSim model 'no-such-plane'" in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()


def test_model_without_a_flight_control_system_is_exit_2(tmp_path, capsys):
    assert main(["aircraft", "import-jsbsim", "ball", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "'ball'" in err and "no recognisable flight control system" in err


def test_import_into_a_non_empty_folder_is_exit_2(tmp_path, capsys):
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "f").write_text("x")
    assert main(["aircraft", "import-jsbsim", "c172x", "--out", str(tmp_path / "taken")]) == 2
    assert "--out" in capsys.readouterr().err


def test_builtin_backend_for_an_imported_aircraft_is_a_clean_error(c172x, capsys):
    folder, _ = c172x
    rc = main(["trim", "--aircraft", str(folder), "--backend", "builtin", "--airspeed-mps", "50",
               "--altitude-m", "100"])
    assert rc == 2
    assert capsys.readouterr().err.strip() == (
        "error: aircraft c172x has no built-in back-end (an imported JSBSim model): use --backend jsbsim")


def test_flying_or_calibrating_an_imported_aircraft_says_what_it_can_do(c172x, tmp_path, capsys):
    folder, _ = c172x
    sc = tmp_path / "s.toml"
    sc.write_text(f'name = "c"\naircraft = "{folder}"\nbackend = "jsbsim"\nduration_s = 5.0\n'
                  "[trim]\nairspeed_mps = 50.0\naltitude_m = 100.0\n")
    for argv in (["fly", str(sc), "--log-dir", str(tmp_path / "logs")],
                 ["calibrate", "--aircraft", str(folder), "--backends", "jsbsim"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "an imported JSBSim model" in err and "not yet flown, designed or calibrated" in err, err
    assert not (tmp_path / "logs").exists() and not (folder / "fdi.toml").exists()
