"""Bringing one's own aircraft: `--aircraft` on fly/demo/design/monitor, scenario paths read from the scenario's
folder, trim files that record their aircraft folder, and a trim whose modes cannot be named.

Every test works in a tmp_path sandbox; a user aircraft is a copy of aircraft/aerosonde (with its fdi.toml and
residual_noise.json, so it counts as calibrated).  The repository's aircraft/ folder is never written.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from hostile import ROOT, cli, copy_aircraft, error_line

from uav_fdi.errors import UserInputError
from uav_fdi.runtime.scenario import load_scenario, parse_scenario

SHORT = """name = "short"
backend = "builtin"
{aircraft}duration_s = {duration}
seed = 3
[trim]
airspeed_mps = 25.0
altitude_m = 100.0
[environment]
sensor_noise = true
[[fault]]
actuator = "elevator_right"
type = "stuck_at"
t_s = {fault_t}
value_deg = 0.0
"""


def _scenario(path, aircraft=None, duration=4.0, fault_t=2.0):
    path.parent.mkdir(parents=True, exist_ok=True)
    line = "" if aircraft is None else f"aircraft = {json.dumps(str(aircraft))}\n"
    path.write_text(SHORT.format(aircraft=line, duration=duration, fault_t=fault_t))
    return path


def _renamed(dest, name="myplane", mass_kg=None):
    """A copy of aerosonde whose aircraft.toml names it ``name`` (no folder of that name under aircraft/)."""
    ac = copy_aircraft(dest)
    text = (ac / "aircraft.toml").read_text()
    text = re.sub(r'(?m)^name = ".*"$', f'name = "{name}"', text, count=1)
    if mass_kg is not None:
        text = re.sub(r"(?m)^mass_kg = .*$", f"mass_kg = {mass_kg}", text, count=1)
    (ac / "aircraft.toml").write_text(text)
    assert not (ROOT / "aircraft" / name).exists()
    return ac


def _ok(argv, cwd=None):
    rc, out, err = cli(argv, cwd=cwd)
    assert rc == 0, (argv, err)
    assert "Traceback" not in err
    return out


def _rejected(argv, pattern, cwd=None):
    rc, _, err = cli(argv, cwd=cwd)
    assert rc == 2, (argv, rc, err)
    line = error_line(err)  # exactly one error line, no traceback
    assert re.search(pattern, line), line
    return line


# ------------------------------------------------------------------ scenario paths


def test_relative_aircraft_is_read_from_the_scenario_folder_not_the_cwd(tmp_path):
    plane = _renamed(tmp_path / "planes" / "myplane")
    scen = _scenario(tmp_path / "scen" / "s.toml", aircraft="../planes/myplane")
    cwd = tmp_path / "elsewhere" / "deep"
    cwd.mkdir(parents=True)
    assert not (cwd / "../planes/myplane").exists()  # from the cwd the path leads nowhere
    s = json.loads(_ok(["fly", scen, "--log-dir", tmp_path / "logs", "--json"], cwd=cwd))
    assert s["aircraft"] == str(plane.resolve())
    assert s["aborted"] is None
    assert load_scenario(scen).aircraft == str(plane.resolve())


def test_bare_name_under_aircraft_stays_a_name(tmp_path):
    (tmp_path / "aerosonde").mkdir()  # a folder of that name beside the scenario does not win over aircraft/
    sc = load_scenario(_scenario(tmp_path / "s.toml", aircraft="aerosonde"))
    assert sc.aircraft == "aerosonde"
    assert load_scenario(_scenario(tmp_path / "t.toml")).aircraft == "aerosonde"  # the default


def test_missing_aircraft_path_names_the_key_and_the_file(tmp_path):
    scen = _scenario(tmp_path / "scen" / "s.toml", aircraft="../planes/nothere")
    with pytest.raises(UserInputError, match=r"scenario .*s\.toml: aircraft: no aircraft folder '\.\./planes/nothere'"
                                             r".*relative paths are read from .*scen"):
        load_scenario(scen)
    _rejected(["fly", scen, "--log-dir", tmp_path / "logs"], r"^error: scenario .*s\.toml: aircraft: ")
    assert not (tmp_path / "logs").exists()
    with pytest.raises(UserInputError, match=r"scenario <dict>: aircraft: no aircraft folder 'no-such-plane'"):
        parse_scenario({"name": "x", "duration_s": 1.0, "aircraft": "no-such-plane",
                        "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}})


def test_aircraft_path_in_a_dict_scenario_is_read_from_the_cwd(tmp_path, monkeypatch):
    plane = copy_aircraft(tmp_path / "p")
    monkeypatch.chdir(tmp_path)
    sc = parse_scenario({"name": "x", "duration_s": 1.0, "aircraft": "p",
                         "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}})
    assert sc.aircraft == str(plane.resolve())


# ------------------------------------------------------------------ fly --aircraft


def test_fly_aircraft_overrides_the_scenario(tmp_path):
    plane = _renamed(tmp_path / "planes" / "heavy", mass_kg=13.0)
    scen = _scenario(tmp_path / "scen" / "s.toml", aircraft="aerosonde")
    work = tmp_path / "work"
    work.mkdir()
    # the copy's fdi.toml was measured on the lighter airframe: flown only with --uncalibrated, and said so
    s = json.loads(_ok(["fly", scen, "--aircraft", "../planes/heavy", "--log-dir", "logs", "--json",
                        "--uncalibrated"], cwd=work))
    assert s["aircraft"] == str(plane.resolve()) and s["calibrated"] is False  # from the cwd, like trim --aircraft
    base = json.loads(_ok(["fly", scen, "--log-dir", "logs", "--json"], cwd=work))
    assert base["aircraft"] == "aerosonde"
    # the heavier aircraft flies differently: its logged trajectory is not the aerosonde's
    heavy_log, base_log = np.load(work / s["log"]), np.load(work / base["log"])
    assert not np.allclose(heavy_log["u_pos"], base_log["u_pos"])


def test_fly_aircraft_errors(tmp_path):
    scen = _scenario(tmp_path / "s.toml")
    line = _rejected(["fly", scen, "--aircraft", "no-such-plane", "--log-dir", tmp_path / "logs"],
                     r"^error: --aircraft: no aircraft folder 'no-such-plane'")
    assert "aircraft.toml" in line  # says what a folder needs
    _rejected(["fly", scen, "--aircraft", "", "--log-dir", tmp_path / "logs"], r"^error: --aircraft: empty")
    assert not (tmp_path / "logs").exists()


# ------------------------------------------------------------------ demo --aircraft


def test_demo_aircraft(tmp_path, monkeypatch):
    from uav_fdi.studies import demo

    short = _scenario(tmp_path / "paper.toml", duration=5.0, fault_t=3.0)
    monkeypatch.setattr(demo, "_scenario_path", lambda: short)
    plane = _renamed(tmp_path / "planes" / "myplane")
    out = tmp_path / "out"
    _ok(["demo", "--backend", "builtin", "--aircraft", plane, "--out-dir", out])
    summaries = [json.loads(p.read_text()) for p in sorted(out.glob("*.json"))]
    assert len(summaries) == 2
    assert {s["aircraft"] for s in summaries} == {str(plane.resolve())}
    assert (out / "fig5_without_correction.png").is_file()
    _rejected(["demo", "--backend", "builtin", "--aircraft", tmp_path / "nothere", "--out-dir", tmp_path / "o2"],
              r"^error: --aircraft: no aircraft folder")
    assert not (tmp_path / "o2").exists()


# ------------------------------------------------------------------ trim files, monitor --aircraft


@pytest.fixture(scope="module")
def own(tmp_path_factory):
    """An aircraft outside aircraft/ (named myplane), its trim file, and a telemetry .tlog flown on it."""
    root = tmp_path_factory.mktemp("own")
    plane = _renamed(root / "planes" / "myplane")
    _ok(["trim", "--aircraft", plane, "--airspeed-mps", "25", "--altitude-m", "100", "--out", root / "trim.json"])
    scen = _scenario(root / "s.toml", aircraft=plane)
    s = json.loads(_ok(["fly", scen, "--log-dir", root / "logs", "--telemetry", "none", "--json"]))
    tlog = s["telemetry_tlog"]
    return {"root": root, "plane": plane.resolve(), "trim": root / "trim.json", "tlog": tlog}


def test_trim_file_records_an_out_of_tree_folder_only(own, tmp_path):
    d = json.loads(own["trim"].read_text())
    assert d["aircraft"] == "myplane" and d["aircraft_folder"] == str(own["plane"])
    _ok(["trim", "--airspeed-mps", "25", "--altitude-m", "100", "--out", tmp_path / "t.json"])
    assert "aircraft_folder" not in json.loads((tmp_path / "t.json").read_text())  # committed files stay portable


def test_monitor_finds_an_out_of_tree_aircraft_by_its_trim_file(own):
    res = json.loads(_ok(["monitor", "--telemetry", own["tlog"], "--trim", own["trim"], "--json"]))
    assert res["aircraft"] == str(own["plane"])
    assert res["frames_processed"] == 400
    res2 = json.loads(_ok(["monitor", "--telemetry", own["tlog"], "--trim", own["trim"], "--aircraft", own["plane"],
                           "--json"]))
    assert res2["frames_processed"] == res["frames_processed"]
    assert res2["detected"] == res["detected"]


def test_monitor_old_trim_file_keeps_its_aircraft_by_name(own):
    res = json.loads(_ok(["monitor", "--telemetry", own["tlog"], "--json"]))  # the committed aerosonde trim
    assert res["aircraft"] == str((ROOT / "aircraft" / "aerosonde").resolve())


def test_monitor_trim_of_another_aircraft_is_an_error(own, tmp_path):
    # the default trim file is the aerosonde's, the aircraft is myplane
    _rejected(["monitor", "--telemetry", own["tlog"], "--aircraft", own["plane"]],
              r"^error: --aircraft: .* is aircraft 'myplane', but the trim file .*builtin_25mps_100m\.json was made "
              r"for aircraft 'aerosonde'; .*uav-fdi trim --aircraft .*--trim FILE")
    _rejected(["monitor", "--telemetry", own["tlog"], "--trim", own["trim"], "--aircraft", "aerosonde"],
              r"^error: --aircraft: aerosonde is aircraft 'aerosonde', but the trim file .* was made for aircraft "
              r"'myplane'")
    # same name, another folder: a copy of aerosonde against the committed aerosonde trim
    twin = copy_aircraft(tmp_path / "twin")
    _rejected(["monitor", "--telemetry", own["tlog"], "--aircraft", twin],
              r"^error: --aircraft: .*twin is the folder .*, but the trim file .* was made for the aircraft folder "
              r".*aircraft/aerosonde \(same name 'aerosonde'\)")


def test_monitor_trim_file_whose_folder_is_gone(own, tmp_path):
    d = json.loads(own["trim"].read_text())
    d["aircraft_folder"] = str(tmp_path / "moved-away")
    moved = tmp_path / "trim.json"
    moved.write_text(json.dumps(d))
    _rejected(["monitor", "--telemetry", own["tlog"], "--trim", moved],
              r"^error: --trim: .* was made for the aircraft folder .*moved-away.*does not exist.*--aircraft")
    # the folder given explicitly: the name is checked, and the monitor runs
    res = json.loads(_ok(["monitor", "--telemetry", own["tlog"], "--trim", moved, "--aircraft", own["plane"],
                          "--json"]))
    assert res["aircraft"] == str(own["plane"])


def test_telemetry_monitor_refuses_an_aircraft_of_another_name(own):
    from uav_fdi.linear.linearize import load_linear_model
    from uav_fdi.mavlink.monitor import TelemetryMonitor

    lm = load_linear_model(own["trim"])
    with pytest.raises(UserInputError, match=r"aircraft: aerosonde is aircraft 'aerosonde', but the design model was "
                                             r"made for 'myplane'"):
        TelemetryMonitor(lm, rate_hz=100.0, aircraft="aerosonde")
    assert TelemetryMonitor(lm, rate_hz=100.0, aircraft=own["plane"]).ac.folder == own["plane"]


# ------------------------------------------------------------------ design --aircraft


def test_design_backend_aircraft_designs_on_that_aircraft(own, tmp_path):
    heavy = _renamed(tmp_path / "heavy", name="heavy", mass_kg=13.0)
    trim = tmp_path / "heavy.json"
    _ok(["trim", "--aircraft", heavy, "--airspeed-mps", "25", "--altitude-m", "100", "--out", trim])
    on_the_fly = json.loads(_ok(["design", "--backend", "builtin", "--airspeed-mps", "25", "--aircraft", heavy,
                                 "--json"]))
    from_file = json.loads(_ok(["design", "--trim", trim, "--aircraft", heavy, "--json"]))
    default = json.loads(_ok(["design", "--backend", "builtin", "--airspeed-mps", "25", "--json"]))
    assert on_the_fly == from_file
    assert on_the_fly != default


def test_design_aircraft_errors(own, tmp_path):
    _rejected(["design", "--trim", own["trim"], "--aircraft", "aerosonde"],
              r"^error: --aircraft: aerosonde is aircraft 'aerosonde', but the trim file .* was made for aircraft "
              r"'myplane'")
    _rejected(["design", "--backend", "builtin", "--airspeed-mps", "25", "--aircraft", tmp_path / "nothere"],
              r"^error: --aircraft: no aircraft folder")
    system = tmp_path / "s.json"
    system.write_text(json.dumps({"A": [[-1.0]], "B": [[1.0]], "G": [[1.0]]}))
    _rejected(["design", "--system", system, "--aircraft", "aerosonde"],
              r"^error: --aircraft: only applies with --backend B .* or --trim FILE")
    _rejected(["design", "--method", "smo-robust", "--system", system, "--aircraft", "aerosonde"],
              r"^error: --aircraft: not used by --method smo-robust")


# ------------------------------------------------------------------ mode naming is a report


def _block_A(lat_block):
    """A 9x9 A: an oscillatory phugoid (V, theta) and short period (alpha, q), the given lateral block on
    (phi, beta, p, r), and the height integrator."""
    A = np.zeros((9, 9))
    lon = [(2, 1, -0.05, 0.5), (3, 6, -4.0, 10.0)]  # (i, j, real, imag): a complex pair on states i, j
    for i, j, re_, im in lon:
        A[i, i] = A[j, j] = re_
        A[i, j], A[j, i] = im, -im
    idx = [0, 4, 5, 7]
    A[np.ix_(idx, idx)] = lat_block
    A[8, 1], A[8, 3] = -25.0, 25.0  # Z_dot = V (alpha - theta): the height integrator
    return A


def test_try_named_modes_says_what_it_cannot_name():
    from uav_fdi.linear.modes import named_modes, try_named_modes

    A = _block_A(np.diag([-20.0, -6.5, 0.3, 4.2]))  # a directionally unstable airframe: no Dutch roll pair
    modes, unnamed = try_named_modes(A)
    assert {"phugoid", "short_period", "height"} <= set(modes)
    assert not {"dutch_roll", "roll", "spiral"} & set(modes)
    assert unnamed == ["could not name the lateral modes (eigenvalues [-20, -6.5, 0.3, 4.2])"]
    assert modes["phugoid"]["natural_frequency_rad_s"] == pytest.approx(np.hypot(0.05, 0.5))
    with pytest.raises(UserInputError, match=r"A: cannot identify the lateral modes \(eigenvalues \[-20, "):
        named_modes(A)
    with pytest.raises(UserInputError, match=r"A: expected 9x9"):
        try_named_modes(np.eye(3))


def test_fast_airframe_phugoid_is_named(tmp_path):
    """The phugoid of a fast airframe is mostly height in its eigenvector: still longitudinal, not `height`."""
    from uav_fdi.linear.linearize import trim_and_linearize
    from uav_fdi.linear.modes import named_modes

    fast = copy_aircraft(tmp_path / "fast")
    text = (fast / "aircraft.toml").read_text()
    text = re.sub(r"(?m)^max_thrust_N = .*$", "max_thrust_N = 200.0", text)
    text = re.sub(r"(?m)^CD_p = \S+", "CD_p = 0.02", text)
    (fast / "aircraft.toml").write_text(text)
    m = named_modes(trim_and_linearize("builtin", 50.0, 100.0, aircraft=str(fast)).A)
    assert m["phugoid"]["natural_frequency_rad_s"] < 0.5 < 5.0 < m["short_period"]["natural_frequency_rad_s"]
    assert m["height"]["natural_frequency_rad_s"] < 1e-6


def test_trim_that_cannot_name_its_modes_still_writes_the_file(tmp_path):
    odd = copy_aircraft(tmp_path / "odd")
    text = (odd / "aircraft.toml").read_text()
    (odd / "aircraft.toml").write_text(re.sub(r"(?m)^Cn_beta = \S+", "Cn_beta = -0.073", text))
    out = tmp_path / "odd.json"
    text = _ok(["trim", "--aircraft", odd, "--airspeed-mps", "25", "--altitude-m", "100", "--out", out])
    assert re.search(r"(?m)^modes: could not name the lateral modes \(eigenvalues \[.*\]\)$", text)
    assert f"wrote {out}" in text
    d = json.loads(out.read_text())
    assert len(d["A"]) == 9 and d["aircraft_folder"] == str(odd.resolve())
    payload = json.loads(_ok(["trim", "--aircraft", odd, "--airspeed-mps", "25", "--altitude-m", "100", "--json"]))
    assert payload["modes_unnamed"] and "lateral" in payload["modes_unnamed"][0]
    assert {"phugoid", "short_period"} <= set(payload["modes"]) and "dutch_roll" not in payload["modes"]
    # and the aerosonde's own report has nothing it could not name
    assert json.loads(_ok(["trim", "--airspeed-mps", "25", "--altitude-m", "100", "--json"]))["modes_unnamed"] == []


def test_a_path_into_the_aircraft_root_is_its_name(tmp_path, monkeypatch):
    from uav_fdi.aircraft.params import resolve_aircraft

    root = tmp_path / "root"
    copy_aircraft(root / "mine")
    monkeypatch.setenv("UAV_FDI_AIRCRAFT_PATH", str(root))
    monkeypatch.chdir(tmp_path)
    assert resolve_aircraft("mine") == "mine"
    assert resolve_aircraft(root / "mine") == "mine"  # the same aircraft: the committed trim files still apply
    assert resolve_aircraft("root/mine", base=tmp_path) == "mine"
    with pytest.raises(UserInputError, match=r"^--aircraft: no aircraft folder 'aerosonde': neither a folder under "):
        resolve_aircraft("aerosonde")  # not under this root, and no such folder here
