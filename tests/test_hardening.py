"""Hardening: one named regression test per class of bad input found on main.

Every CLI case asserts exit code 2, exactly one ``error:`` line (no traceback, no warning before it)
and, where files are involved, that nothing was written or changed.  The fuzz harness over the same
surfaces is ``tests/test_fuzz_inputs.py``.

Unwritable and unreadable places: root may read and write everywhere, so those tests run the command
as the ordinary user ``nobody`` (``setpriv``, when the suite runs as root) in a folder that user can
enter; as an ordinary user they run as that user.  Places that no user can write (a path under a
regular file, a folder given for a file) are tested in-process.
"""

from __future__ import annotations

import dataclasses
import json
import re
import shlex
import shutil
import time
from pathlib import Path

import pytest

from hostile import (ROOT, SCENARIO, assert_rejected, can_run_as_other_user, cli, copy_aircraft, dumps_toml,
                     error_line, run_as_other_user, snapshot, world_dir)
from uav_fdi.errors import UserInputError

SYSTEM = {"A": [[-1, 1, 0], [-1, 0, 0], [0, -1, -1]], "B": [[0], [1], [0]], "C": [[1, 0, 0], [0, 0, 1]],
          "G": [[-1], [0], [0]]}
CAMPAIGN = {"campaign": {"name": "hc"}, "base": {"duration_s": 10.0,
                                                 "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}},
            "sweep": {"seed": [1]}}
needs_other_user = pytest.mark.skipif(not can_run_as_other_user(),
                                      reason="needs an ordinary user who can run this interpreter and import numpy "
                                             "(as root: setpriv, and site-packages readable by 'nobody')")


@pytest.fixture
def world():
    """A folder the ordinary user can enter (removed afterwards)."""
    d = world_dir()
    yield d
    shutil.rmtree(d, ignore_errors=True)


def _scenario(tmp_path, fname="s.toml", **over) -> Path:
    doc = json.loads(json.dumps(SCENARIO))
    for k, v in over.items():
        doc[k] = v
    p = tmp_path / fname
    p.write_text(dumps_toml(doc))
    return p


def _write(tmp_path, name, doc) -> Path:
    p = tmp_path / name
    p.write_text(dumps_toml(doc) if name.endswith(".toml") else json.dumps(doc))
    return p


# ---- path traversal ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["../../evil", "x/../../y", "..", ".hidden", "a" * 65, "", "sp ace"])
def test_path_traversal_aircraft_name_writes_nothing_outside(tmp_path, name):
    ac = copy_aircraft(tmp_path / "acs" / "a")
    text = (ac / "aircraft.toml").read_text()
    (ac / "aircraft.toml").write_text(re.sub(r'(?m)^name = ".*"$', f"name = {json.dumps(name)}", text, count=1))
    before = snapshot(tmp_path)
    assert_rejected(["aircraft", "generate", "--aircraft", ac], r"name")
    # trim --backend jsbsim loads the generated model by that name: refused at load as well
    assert_rejected(["trim", "--backend", "jsbsim", "--aircraft", ac, "--airspeed-mps", "25", "--altitude-m", "100"],
                    r"name")
    assert snapshot(tmp_path) == before


def test_path_traversal_generated_files_resolved_inside_the_jsbsim_folder(tmp_path):
    from uav_fdi.aircraft.jsbsim_xml import generate_jsbsim_model
    from uav_fdi.aircraft.params import load_aircraft

    ac = load_aircraft(copy_aircraft(tmp_path / "acs" / "a"))
    before = snapshot(tmp_path)
    # a name that slipped past the loader (built in code) is still kept inside the folder
    with pytest.raises(UserInputError, match="outside"):
        generate_jsbsim_model(dataclasses.replace(ac, name="../../../evil"))
    assert snapshot(tmp_path) == before


def test_path_traversal_aircraft_lookup_stays_in_the_aircraft_root(tmp_path, monkeypatch):
    from uav_fdi.aircraft.params import aircraft_dir

    root = tmp_path / "root"
    copy_aircraft(root / "aerosonde")
    copy_aircraft(tmp_path / "outside")
    monkeypatch.setenv("UAV_FDI_AIRCRAFT_PATH", str(root))
    (tmp_path / "cwd" / "deep").mkdir(parents=True)
    monkeypatch.chdir(tmp_path / "cwd" / "deep")  # "../outside" is no folder relative to here ...
    with pytest.raises(UserInputError, match="outside"):  # ... but is one beside the root: refused
        aircraft_dir("../outside")
    assert aircraft_dir("aerosonde") == (root / "aerosonde").resolve()


# ---- tracebacks: unreadable inputs, unwritable outputs ----------------------------------------------------------
@needs_other_user
def test_traceback_unreadable_scenario_file_as_ordinary_user(world):
    d = world
    s = _scenario(d)
    s.chmod(0o000)
    p = run_as_other_user(["fly", s, "--log-dir", d / "logs"], cwd=d)
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert re.search(r"scenario: cannot read .*s\.toml \(Permission denied\)", error_line(p.stderr))


@needs_other_user
def test_traceback_unwritable_log_folder_refused_before_the_flight(world):
    d = world
    s = _scenario(d)
    s.chmod(0o644)
    logs = d / "logs"
    logs.mkdir(mode=0o755)  # root's: the ordinary user cannot write into it
    t0 = time.perf_counter()
    p = run_as_other_user(["fly", s, "--log-dir", logs], cwd=d)
    assert p.returncode == 2, p.stderr
    assert re.search(r"--log-dir: cannot write into .*logs \(Permission denied\)", error_line(p.stderr))
    assert p.stdout == ""  # no flight report: nothing was flown
    assert list(logs.iterdir()) == []
    assert time.perf_counter() - t0 < 60


@needs_other_user
def test_traceback_unwritable_campaign_folder_refused(world):
    d = world
    spec = _write(d, "c.toml", CAMPAIGN)
    spec.chmod(0o644)
    p = run_as_other_user(["campaign", spec, "--out", d / "out", "--workers", "1"], cwd=d)
    assert p.returncode == 2, p.stderr
    assert re.search(r"--out: cannot write .*\(Permission denied\)", error_line(p.stderr))
    assert not (d / "out").exists()


def test_traceback_unreadable_input_that_is_a_folder(tmp_path):
    (tmp_path / "dir.toml").mkdir()
    assert_rejected(["fly", tmp_path / "dir.toml"], r"is a folder, not a scenario file")
    assert_rejected(["campaign", tmp_path / "dir.toml"], r"is a folder")
    assert_rejected(["design", "--system", tmp_path / "dir.toml"], r"is a folder")
    assert_rejected(["monitor", "--telemetry", tmp_path / "dir.toml"], r"--telemetry")
    tl = tmp_path / "t.tlog"
    tl.write_bytes(b"")
    assert_rejected(["monitor", "--telemetry", tl, "--trim", tmp_path / "dir.toml"], r"is a folder")


def test_traceback_binary_input_files(tmp_path):
    junk = bytes(range(256)) * 4
    for name in ("s.toml", "c.toml", "sys.json", "trim.json"):
        (tmp_path / name).write_bytes(junk)
    assert_rejected(["fly", tmp_path / "s.toml"], r"not a (UTF-8 )?text file")
    assert_rejected(["campaign", tmp_path / "c.toml"], r"not a (UTF-8 )?text file")
    assert_rejected(["design", "--system", tmp_path / "sys.json"], r"not a UTF-8 text file")
    tl = tmp_path / "t.tlog"
    tl.write_bytes(b"")
    assert_rejected(["monitor", "--telemetry", tl, "--trim", tmp_path / "trim.json"], r"not a UTF-8 text file")


# ---- tracebacks: an output path that is a folder or lies under a file -------------------------------------------
def test_traceback_output_path_is_a_folder_or_under_a_file(tmp_path):
    f = tmp_path / "a-file"
    f.write_text("keep")
    s = _scenario(tmp_path)
    tl = tmp_path / "t.tlog"
    tl.write_bytes(b"")
    before = snapshot(tmp_path)
    trim = ["trim", "--airspeed-mps", "25", "--altitude-m", "100", "--out"]
    assert_rejected([*trim, tmp_path], r"--out: .* is a folder; give a file name")
    assert_rejected([*trim, f / "x.json"], r"--out: .*x\.json lies under .*a-file, which is a file")
    assert_rejected(["fly", s, "--log-dir", f], r"--log-dir: .*a-file is a file, not a folder")
    assert_rejected(["fly", s, "--log-dir", f / "sub"], r"--log-dir: .*sub lies under .*a-file, which is a file")
    assert_rejected(["monitor", "--telemetry", tl, "--tlog", tmp_path], r"--tlog: .* is a folder")
    assert_rejected(["calibrate", "--out", tmp_path], r"--out: .* is a folder")
    assert_rejected(["calibrate", "--out", f / "fdi.toml"], r"--out: .* lies under .*a-file")
    assert_rejected(["demo", "--out-dir", f], r"--out-dir: .*a-file is a file")
    assert_rejected(["campaign", _write(tmp_path, "c.toml", CAMPAIGN), "--out", f], r"--out: .*a-file is a file")
    after = snapshot(tmp_path)
    after.pop("c.toml")
    assert after == before


# ---- tracebacks: extreme but finite numbers -----------------------------------------------------------------------
def test_traceback_extreme_airspeed(tmp_path):
    assert_rejected(["trim", "--airspeed-mps", "1e308", "--altitude-m", "100"],
                    r"airspeed_mps: 1e\+308 m/s is out of range; allowed: \(0, 100\] m/s")
    assert_rejected(["fly", _scenario(tmp_path, trim={"airspeed_mps": 1e308, "altitude_m": 100.0})],
                    r"trim\.airspeed_mps: 1e\+308 m/s is out of range")
    assert_rejected(["design", "--backend", "builtin", "--airspeed-mps", "1e308"], r"airspeed_mps: 1e\+308")


def test_traceback_extreme_span(tmp_path):
    ac = copy_aircraft(tmp_path / "a")
    text = (ac / "aircraft.toml").read_text()
    (ac / "aircraft.toml").write_text(re.sub(r"(?m)^wing_span_m = .*$", "wing_span_m = 1e300", text))
    assert_rejected(["trim", "--aircraft", ac, "--airspeed-mps", "25", "--altitude-m", "100"],
                    r"geometry\.wing_span_m: 1e\+300 is out of range; allowed: \(0, 100\]")


def test_traceback_extreme_matrix_entries(tmp_path):
    for value in (1e308, -1e308, 1e9):
        A = [row[:] for row in SYSTEM["A"]]
        A[1][2] = value
        assert_rejected(["design", "--system", _write(tmp_path, "s.json", {**SYSTEM, "A": A})],
                        r"--system: A\[1\]\[2\] = .* is out of range; allowed: \|entry\| <= 1e\+08")
    big = {**SYSTEM, "A": [[0.0] * 101 for _ in range(101)]}
    assert_rejected(["design", "--system", _write(tmp_path, "b.json", big)], r"at most 100 x 100")


@pytest.mark.parametrize("bw", ["1e300", "1e-300", "0", "-5", "inf", "nan"])
def test_traceback_extreme_bandwidth(tmp_path, bw):
    assert_rejected(["design", "--system", _write(tmp_path, "s.json", SYSTEM), "--bandwidth-rad-s", bw],
                    r"--bandwidth-rad-s: .* out of range; allowed: \[0\.001, 1e\+06\] rad/s")


# ---- tracebacks: a 300-character flight name, a rate of 0.01 Hz ---------------------------------------------------
def test_traceback_300_character_flight_name(tmp_path):
    before = snapshot(tmp_path)
    s = _scenario(tmp_path, name="a" * 300)
    assert_rejected(["fly", s, "--log-dir", tmp_path / "logs"], r"name: 300 characters, more than the 200 allowed")
    assert not (tmp_path / "logs").exists()
    del before


def test_traceback_long_flight_names_give_short_log_names(tmp_path):
    from uav_fdi.runtime.loop import MAX_STEM, fly, log_stem
    from uav_fdi.runtime.scenario import parse_scenario

    a, b = "x" * 199 + "a", "x" * 199 + "b"
    assert len(log_stem(a)) == MAX_STEM and log_stem(a) != log_stem(b)
    res = fly(parse_scenario({**SCENARIO, "name": a, "duration_s": 0.1}), log_dir=tmp_path)
    assert all(len(p.name) < 160 for p in tmp_path.iterdir()) and res.log_path.is_file()


def test_traceback_rate_of_0_01_hz(tmp_path):
    assert_rejected(["fly", _scenario(tmp_path, rate_hz=0.01)], r"rate_hz: 0\.01 Hz is out of range; allowed: "
                                                                 r"\[10, 1000\] Hz")
    assert_rejected(["fly", _scenario(tmp_path, duration_s=0.05, rate_hz=10.0)], r"less than one step")
    assert_rejected(["fly", _scenario(tmp_path), "--mavlink", "none", "--heartbeat-hz", "1e-300"],
                    r"--heartbeat-hz: 1e-300 Hz is below the 0\.01 Hz allowed")


# ---- tracebacks: sizes that allocate gigabytes ---------------------------------------------------------------------
def test_traceback_flight_steps_bounded_before_allocation(tmp_path):
    t0 = time.perf_counter()
    assert_rejected(["fly", _scenario(tmp_path, duration_s=1e6)],
                    r"duration_s: 1e\+06 s at 100 Hz is 1e\+08 steps, more than the 1,000,000 a flight may take; "
                    r"give duration_s <= 10000 s")
    assert_rejected(["fly", _scenario(tmp_path, duration_s=10000.01)], r"more than the 1,000,000")
    assert time.perf_counter() - t0 < 10


def test_traceback_seed_count_bounded_before_the_list(tmp_path):
    spec = {**CAMPAIGN, "sweep": {"seed": {"start": 1, "count": 10 ** 12}}}
    t0 = time.perf_counter()
    assert_rejected(["campaign", _write(tmp_path, "c.toml", spec), "--out", tmp_path / "o"],
                    r"sweep\.seed\.count: 1,000,000,000,000 seeds is more than the 1,000,000 flights")
    many = {**CAMPAIGN, "sweep": {"seed": {"start": 1, "count": 1000}, "airspeed_mps": [22.0 + i / 10 for i in range(
        1001)]}}
    assert_rejected(["campaign", _write(tmp_path, "m.toml", many), "--out", tmp_path / "o"],
                    r"sweep: 1,001,000 flights or more, above the 1,000,000")
    assert time.perf_counter() - t0 < 10
    assert not (tmp_path / "o").exists()


# ---- big campaigns ask first ---------------------------------------------------------------------------------------
def test_big_campaign_needs_yes_and_prints_estimate(tmp_path):
    from uav_fdi.cli.campaign import CONFIRM_ABOVE

    for count in (999_999, CONFIRM_ABOVE + 1):
        spec = _write(tmp_path, "big.toml", {**CAMPAIGN, "sweep": {"seed": {"start": 1, "count": count}}})
        t0 = time.perf_counter()
        line = assert_rejected(["campaign", spec, "--out", tmp_path / "o", "--workers", "2"])
        assert f"{count:,} flights, more than the 100,000 flown without confirmation" in line
        assert re.search(r"estimated wall time about \d+ (h \d+ )?min on 2 workers\); add --yes", line), line
        assert time.perf_counter() - t0 < 10  # asked before the flights are built
    assert not (tmp_path / "o").exists()


def test_big_campaign_with_yes_prints_the_estimate_and_goes_on():
    import io

    from uav_fdi.cli.campaign import CONFIRM_ABOVE, confirm_size
    from uav_fdi.campaign.spec import CampaignSize

    size = CampaignSize(n_flights=CONFIRM_ABOVE + 1, simulated_s={"builtin": 3.6e6})  # 1000 flight hours
    err = io.StringIO()
    confirm_size(size, yes=True, workers=2, stream=err)  # returns: the campaign goes on
    assert err.getvalue() == "campaign: 100,001 flights, estimated wall time about 2 h 30 min on 2 workers\n"
    with pytest.raises(UserInputError, match=r"100,001 flights, more than the 100,000 .*about 2 h 30 min on 2 "
                                             r"workers\); add --yes"):
        confirm_size(size, yes=False, workers=2)
    confirm_size(CampaignSize(CONFIRM_ABOVE, {"builtin": 1.0}), yes=False, workers=1)  # at the bound: no question


def test_big_campaign_estimate_from_the_measured_speeds():
    from uav_fdi.campaign.spec import SIMULATED_S_PER_WALL_S, parse_campaign

    sizes = []

    def confirm(size):
        sizes.append(size)

    spec = parse_campaign({**CAMPAIGN, "sweep": {"seed": [1, 2, 3], "backend": ["builtin", "jsbsim"]}},
                          confirm=confirm)
    (size,) = sizes
    assert size.n_flights == len(spec.flights) == 6
    assert size.simulated_s == {"builtin": 30.0, "jsbsim": 30.0}
    assert size.wall_s(2) == pytest.approx((30 / SIMULATED_S_PER_WALL_S["builtin"] +
                                            30 / SIMULATED_S_PER_WALL_S["jsbsim"]) / 2)


# ---- user files in a campaign folder -------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["summary.csv", "summary.json", "confusion.csv", "confusion.png", "delays.png"])
def test_campaign_out_keeps_existing_user_files(tmp_path, name):
    out = tmp_path / "out"
    out.mkdir()
    (out / name).write_text("the user's own file")
    before = snapshot(out)
    assert_rejected(["campaign", _write(tmp_path, "c.toml", CAMPAIGN), "--out", out, "--workers", "1"],
                    rf"--out: .*{re.escape(name)} exists and is not from a campaign run in this folder .*nothing is "
                    r"overwritten: give a new or empty --out folder")
    assert snapshot(out) == before


def test_accepted_resume_on_a_missing_folder(tmp_path):
    assert_rejected(["campaign", _write(tmp_path, "c.toml", CAMPAIGN), "--out", tmp_path / "nope", "--resume"],
                    r"--resume: .*nope holds no results\.jsonl, so there is nothing to resume")
    assert not (tmp_path / "nope").exists()


# ---- accepted although invalid -------------------------------------------------------------------------------------
@pytest.mark.parametrize("value, pattern", [(float("inf"), r"must be a finite number"),
                                            (1e300, r"1e\+300 is out of range; allowed: \(0, 1000\]")])
def test_accepted_threshold_scale_inf(tmp_path, value, pattern):
    assert_rejected(["fly", _scenario(tmp_path, diagnosis={"threshold_scale": value})],
                    r"diagnosis\.threshold_scale: " + pattern)


@pytest.mark.parametrize("key, value", [("arm_after_s", "nan"), ("arm_after_s", "inf"), ("arm_after_s", "-1"),
                                        ("rms_window_s", "1e300"), ("persist_s", "nan")])
def test_accepted_fdi_toml_nan(tmp_path, key, value):
    ac = copy_aircraft(tmp_path / "a")
    text = (ac / "fdi.toml").read_text()
    (ac / "fdi.toml").write_text(re.sub(rf"(?m)^{key} = .*$", f"{key} = {value}", text))
    spec = {**CAMPAIGN, "base": {**CAMPAIGN["base"], "aircraft": str(ac)}}
    assert_rejected(["campaign", _write(tmp_path, "c.toml", spec), "--out", tmp_path / "o"],
                    rf"fdi\.toml: logic\.{key}: ")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("fault, pattern", [
    ({"actuator": "rudder", "type": "stuck_at", "value_deg": 1e6}, r"value_deg: 1e\+06 deg is out of range; "
                                                                   r"allowed: \[-90, 90\] deg"),
    ({"actuator": "throttle", "type": "stuck_at", "value_pct": 500.0}, r"value_pct: 500 % is out of range; "
                                                                       r"allowed: \[0, 100\] %"),
    ({"actuator": "rudder", "type": "stuck_at", "value_deg": 30.0}, r"30 deg lies outside the rudder's limits "
                                                                    r"\[-25, 25\] deg .*beyond_limits = true"),
    ({"actuator": "rudder", "type": "drift", "value_deg": 1.0, "rate_per_s": 1e12}, r"rate_per_s: 1e\+12 is out of"),
    ({"actuator": "rudder", "type": "stuck_at", "value_deg": 1.0, "beyond_limits": "yes"}, r"beyond_limits: must be "
                                                                                           r"true or false"),
])
def test_accepted_fault_beyond_physical_range(tmp_path, fault, pattern):
    assert_rejected(["fly", _scenario(tmp_path, fault=[{**fault, "t_s": 1.0}])], pattern)


def test_accepted_fault_beyond_limits_only_when_asked():
    from uav_fdi.runtime.scenario import parse_scenario

    sc = parse_scenario({**SCENARIO, "fault": [{"actuator": "rudder", "type": "stuck_at", "t_s": 1.0,
                                                "value_deg": 40.0, "beyond_limits": True}]})
    (f,) = sc.extensions["fault"]
    assert f.beyond_limits and f.to_dict()["beyond_limits"] is True
    with pytest.raises(UserInputError, match=r"value_deg: 400 deg is out of range; allowed: \[-360, 360\]"):
        parse_scenario({**SCENARIO, "fault": [{"actuator": "rudder", "type": "stuck_at", "t_s": 1.0,
                                               "value_deg": 400.0, "beyond_limits": True}]})


@pytest.mark.parametrize("key, value", [("V_mps", 1e12), ("phi_deg", -1e12), ("accel_z_mps2", 1e3)])
def test_accepted_sensor_bias_1e12(tmp_path, key, value):
    assert_rejected(["fly", _scenario(tmp_path, sensors={"bias": {key: value}})],
                    rf"sensors\.bias\.{key}: .* is out of range; allowed: \[-")


def test_accepted_empty_name(tmp_path):
    assert_rejected(["fly", _scenario(tmp_path, name="")], r"name: must not be empty")
    assert_rejected(["fly", _scenario(tmp_path, name="   ")], r"name: must not be empty")
    spec = {**CAMPAIGN, "campaign": {"name": ""}}
    assert_rejected(["campaign", _write(tmp_path, "c.toml", spec), "--out", tmp_path / "o"], r"campaign\.name")
    spec = {**CAMPAIGN, "campaign": {"name": "../up"}}
    assert_rejected(["campaign", _write(tmp_path, "c.toml", spec)], r"campaign\.name: .../up. holds a path separator")


def test_accepted_unknown_system_keys_and_boolean_entries(tmp_path):
    assert_rejected(["design", "--system", _write(tmp_path, "s.json", {**SYSTEM, "Q": [[1]]})],
                    r"--system: unknown key\(s\) 'Q'; allowed: A, B, C, G, M")
    A = [row[:] for row in SYSTEM["A"]]
    A[0][0] = True
    assert_rejected(["design", "--system", _write(tmp_path, "s.json", {**SYSTEM, "A": A})],
                    r"--system: A\[0\]\[0\] must be a number, got bool True")
    assert_rejected(["design", "--system", _write(tmp_path, "s.json", {**SYSTEM, "state_names": [1, 2, 3]})],
                    r"'state_names' must be a list of at most 100 strings")


@pytest.mark.parametrize("args, pattern", [
    (["--speed", "3"], r"--speed: only applies with --realtime; add --realtime or remove --speed"),
    (["--status-rate-hz", "3"], r"--status-rate-hz: only applies with --mavlink"),
    (["--heartbeat-hz", "3"], r"--heartbeat-hz: only applies with --mavlink"),
    (["--telemetry-rate-hz", "3"], r"--telemetry-rate-hz: only applies with --telemetry"),
    (["--sysid", "3"], r"--sysid: only applies with --mavlink or --telemetry"),
    (["--realtime", "--speed", "1e-300"], r"--speed: 1e-300 is out of range; allowed: \[0\.01, 1000\] times real "
                                          r"time"),
])
def test_accepted_options_that_need_another(tmp_path, args, pattern):
    assert_rejected(["fly", _scenario(tmp_path), "--log-dir", tmp_path / "logs", *args], pattern)
    assert not (tmp_path / "logs").exists()


def test_accepted_live_options_on_a_replay(tmp_path):
    tl = tmp_path / "t.tlog"
    tl.write_bytes(b"")
    for opt in ("--wait-s", "--timeout-s"):
        assert_rejected(["monitor", "--telemetry", tl, opt, "5"], rf"{opt}: only applies to a live udpin:HOST:PORT "
                                                                 rf"stream, not to the \.tlog")


# ---- the monitor ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("data", [b"", bytes(range(256)) * 8, b"\xfe" * 100], ids=["empty", "random", "magic"])
def test_monitor_no_usable_telemetry_is_an_error(tmp_path, data):
    tl = tmp_path / "t.tlog"
    tl.write_bytes(data)
    for extra in ([], ["--json"]):
        rc, out, err = cli(["monitor", "--telemetry", tl, "--tlog", tmp_path / "status.tlog", *extra])
        assert rc == 2 and out == "", (rc, out)
        assert re.search(r"--telemetry: no usable telemetry in .*t\.tlog \(\d+ MAVLink messages, 0 used; .*\), so "
                         r"nothing was diagnosed", error_line(err))
        assert not (tmp_path / "status.tlog").exists()


# ---- misleading messages -------------------------------------------------------------------------------------------
def test_message_airspeed_too_high_says_lower():
    line = assert_rejected(["trim", "--airspeed-mps", "60", "--altitude-m", "100"])
    assert "choose a lower airspeed" in line and "above" not in line
    line = assert_rejected(["trim", "--airspeed-mps", "10", "--altitude-m", "100"])
    assert "choose an airspeed above 13.9 m/s" in line


def test_message_generate_hint_works_when_copied(tmp_path):
    ac = copy_aircraft(tmp_path / "a")
    xml = ac / "jsbsim" / "aircraft" / "aerosonde" / "aerosonde.xml"
    xml.unlink()
    line = assert_rejected(["trim", "--backend", "jsbsim", "--aircraft", ac, "--airspeed-mps", "25",
                            "--altitude-m", "100"])
    hint = re.search(r"`(uav-fdi aircraft generate [^`]*)`", line).group(1)
    assert "--aircraft" in hint
    rc, out, err = cli(shlex.split(hint)[1:])
    assert rc == 0, err
    assert xml.is_file()


def test_message_symmetric_matrix_shape(tmp_path):
    two = {**SYSTEM}
    line = assert_rejected(["design", "--method", "smo", "--system", _write(tmp_path, "w.json", {
        **two, "W": [[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]})])
    assert "'W' must be symmetric" in line and "shape" not in line
    line = assert_rejected(["design", "--method", "smo", "--system", _write(tmp_path, "w.json", {
        **two, "W": [[1.0, 0.0], [0.0, 1.0]]})])
    assert "'W' must be a 3x3 matrix, got shape (2, 2)" in line and "symmetric" not in line


def test_message_axes_plural(tmp_path):
    spec = {**CAMPAIGN, "sweep": {"seed": [1], "actuator": ["rudder"], "fault_type": ["float"], "onset_s": [9.0]},
            "fault_free": {"seeds": [1]}}
    line = assert_rejected(["campaign", _write(tmp_path, "c.toml", spec)], r"fault_free\.seeds: unknown axis")
    assert "axes allowed" in line and "axiss" not in line


def test_message_folder_is_not_file_not_found(tmp_path):
    line = assert_rejected(["fly", tmp_path])
    assert "is a folder" in line and "not found" not in line


def test_message_argparse_does_not_repeat_the_option():
    for argv, opt in ((["trim", "--airspeed-mps", "x", "--altitude-m", "100"], "--airspeed-mps"),
                      (["campaign", "spec.toml", "--workers", "0"], "--workers"),
                      (["campaign", "spec.toml", "--chunk-size", "x"], "--chunk-size")):
        line = assert_rejected(argv)
        assert line.count(opt) == 1, line


def test_message_double_dash_as_an_option_value(tmp_path):
    # argparse turned `--workers=--` into an empty list: the campaign ran with the default workers
    for argv in (["campaign", "spec.toml", "--workers=--"], ["trim", "--airspeed-mps=--", "--altitude-m", "100"],
                 ["calibrate", "--margin=--"]):
        assert_rejected(argv, r"expected a value, got '--'")


def test_message_no_warning_before_the_error(tmp_path):
    # numpy's overflow warnings of an extreme value used to come before the error line
    rc, _, err = cli(["trim", "--airspeed-mps", "9e307", "--altitude-m", "100"])
    assert rc == 2 and err.strip().splitlines() == [error_line(err)]


def test_validation_messages_name_field_value_range():
    from uav_fdi.validation import integer, number, safe_name

    with pytest.raises(UserInputError, match=r"^x: 5 is out of range; allowed: \[0, 1\] m$"):
        number(5, "x", lo=0, hi=1, unit="m")
    with pytest.raises(UserInputError, match=r"^x: must be a finite number in \(0, 1\], got nan$"):
        number(float("nan"), "x", lo=0, hi=1, lo_open=True)
    with pytest.raises(UserInputError, match=r"^x: expected a number, got bool True"):
        number(True, "x")
    with pytest.raises(UserInputError, match=r"^x: must be a finite number, got inf"):
        number(10 ** 400, "x")
    with pytest.raises(UserInputError, match=r"^n: expected an integer in \[1, 3\], got float 1\.5"):
        integer(1.5, "n", lo=1, hi=3)
    with pytest.raises(UserInputError, match=r"path separator"):
        safe_name("a/b", "name")
    with pytest.raises(UserInputError, match=r"the character\(s\) ' ' are not allowed.* e\.g\. 'a_b'"):
        safe_name("a b", "name")
    assert safe_name("surfaces-200_v1.2+x", "name") == "surfaces-200_v1.2+x"
    assert (ROOT / "uav_fdi" / "validation.py").is_file()
