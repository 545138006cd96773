"""No diagnosis from placeholders: an aircraft without its own ``fdi.toml`` is refused unless the user says
``uncalibrated``, and then every output says so; ``detected``, ``isolated`` and the delays agree."""

from __future__ import annotations

import dataclasses
import json

import pytest

from hostile import copy_aircraft
from uav_fdi.diagnosis.config import DiagnosisConfig, load_fdi_defaults, require_calibration
from uav_fdi.diagnosis.metrics import diagnosis_lines
from uav_fdi.errors import UserInputError
from uav_fdi.mavlink.status import UNCALIBRATED_TEXT, StatusStream
from uav_fdi.runtime.loop import fly
from uav_fdi.runtime.scenario import parse_scenario


@pytest.fixture(scope="module")
def bare_aircraft(tmp_path_factory):
    """A copy of the shipped aircraft without its calibration (fdi.toml, residual_noise.json)."""
    d = copy_aircraft(tmp_path_factory.mktemp("ac") / "newplane")
    (d / "fdi.toml").unlink()
    (d / "residual_noise.json").unlink()
    return d


def _scenario(aircraft, **diagnosis):
    doc = {"name": "u", "aircraft": str(aircraft), "duration_s": 4.0, "seed": 3,
           "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
           "fault": [{"actuator": "rudder", "type": "stuck", "t_s": 1.5}]}
    if diagnosis:
        doc["diagnosis"] = diagnosis
    return parse_scenario(doc)


def test_shipped_aircraft_is_calibrated():
    cfg = load_fdi_defaults("aerosonde")
    assert cfg.calibrated and require_calibration(cfg, "aerosonde") is cfg
    assert not DiagnosisConfig().calibrated


def test_uncalibrated_aircraft_is_refused(bare_aircraft):
    with pytest.raises(UserInputError, match=r"aircraft newplane is not calibrated: run uav-fdi calibrate "
                                             r"--aircraft .*newplane"):
        fly(_scenario(bare_aircraft), write_log=False)


def test_uncalibrated_aircraft_flies_without_diagnosis(bare_aircraft):
    s = fly(_scenario(bare_aircraft, enabled=False), write_log=False).summary
    assert "detected" not in s and "calibrated" not in s


def test_consent_runs_and_every_output_says_so(bare_aircraft):
    status = StatusStream()
    res = fly(_scenario(bare_aircraft, uncalibrated=True), write_log=False, hooks=(status,))
    s = res.summary
    assert s["calibrated"] is False and json.loads(json.dumps(s))["calibrated"] is False
    assert "UNCALIBRATED" in diagnosis_lines(s)[0] and "newplane" in diagnosis_lines(s)[0]
    texts = [e["text"] for e in s["mavlink_status"]["statustext"]]
    assert texts[0] == UNCALIBRATED_TEXT and len(UNCALIBRATED_TEXT) <= 50
    # the shipped aircraft says nothing of the kind
    sc = parse_scenario({"name": "c", "duration_s": 2.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}})
    calm = fly(sc, write_log=False, hooks=(StatusStream(),)).summary
    assert calm["calibrated"] is True and not any("UNCALIBRATED" in ln for ln in diagnosis_lines(calm))
    assert UNCALIBRATED_TEXT not in [e["text"] for e in calm["mavlink_status"]["statustext"]]


def test_uncalibrated_switch_is_validated():
    with pytest.raises(UserInputError, match=r"diagnosis\.uncalibrated: expected true or false"):
        parse_scenario({"name": "x", "duration_s": 2.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                        "diagnosis": {"uncalibrated": "yes"}})


def test_campaign_refuses_before_flying(bare_aircraft, tmp_path):
    from uav_fdi.campaign.spec import parse_campaign

    doc = {"campaign": {"name": "c"}, "base": {"aircraft": str(bare_aircraft), "duration_s": 3.0,
                                               "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}},
           "sweep": {"seed": [1, 2]}}
    with pytest.raises(UserInputError, match="is not calibrated"):
        parse_campaign(doc, "<test>", tmp_path)
    doc["base"]["diagnosis"] = {"uncalibrated": True}
    assert len(parse_campaign(doc, "<test>", tmp_path).flights) == 2


def test_detection_before_the_fault_is_a_detection_said_so():
    """A verdict whose alarm rose before the fault's onset: detected (no isolation without its detection), flagged
    ``detected_before_onset``, and counted as a false alarm (thresholds cut to a fifth, no kappa: it must rise)."""
    cfg = dataclasses.replace(load_fdi_defaults("aerosonde"), arm_after_s=1.0, kappa=(0.0,) * 6, threshold_scale=0.2,
                              method="thresholds", active_isolation=False)
    sc = parse_scenario({"name": "early", "duration_s": 6.0, "seed": 2,
                         "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                         "environment": {"sensor_noise": True, "turbulence": "light"},
                         "fault": [{"actuator": "rudder", "type": "stuck", "t_s": 5.0}]})
    s = fly(sc, write_log=False, diagnosis_config=cfg).summary
    assert s["detection_time_s"] is not None and s["detection_time_s"] < 5.0
    assert s["detected"] is True and s["detected_before_onset"] is True and s["false_alarms"] >= 1
    assert "before the fault began" in diagnosis_lines(s)[0]


def test_negative_delay_is_said_to_be_before_the_departure():
    lines = diagnosis_lines({"detected": True, "detection_time_s": 10.0, "detected_before_departure": True,
                             "isolated": None, "candidates": []})
    assert lines == ["diagnosis: detected at t = 10.00 s (before the departure), not isolated"]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_summaries_are_consistent(seed):
    sc = parse_scenario({"name": "k", "duration_s": 14.0, "seed": seed, "trim": {"airspeed_mps": 25.0,
                                                                                 "altitude_m": 100.0},
                         "environment": {"sensor_noise": True, "turbulence": "light"},
                         "fault": [{"actuator": "elevator_left", "type": "stuck_at", "value_deg": 4.0,
                                    "t_s": 10.0}]})
    s = fly(sc, write_log=False).summary
    # measured on these seeds: detected 0.25-0.28 s after the departure, the stuck half named 0.5-0.9 s after onset
    assert s["isolated"] == "elevator_left" and s["detected"] and not s["detected_before_onset"]
    assert 10.0 <= s["detection_time_s"] <= s["isolation_time_s"] <= 12.0
    assert s["detection_delay_s"] is not None and (s["detection_delay_s"] < 0) == s["detected_before_departure"]


def test_campaign_cli_uncalibrated(bare_aircraft, tmp_path):
    from hostile import assert_rejected, cli, dumps_toml

    spec = tmp_path / "c.toml"
    spec.write_text(dumps_toml({"campaign": {"name": "u"}, "base": {
        "aircraft": str(bare_aircraft), "duration_s": 2.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}},
        "sweep": {"seed": [1, 2]}}))
    assert_rejected(["campaign", spec, "--out", tmp_path / "a", "--workers", "1"], r"newplane is not calibrated")
    assert not (tmp_path / "a").exists()  # refused before anything is written
    rc, out, err = cli(["campaign", spec, "--out", tmp_path / "b", "--workers", "1", "--uncalibrated",
                        "--no-timeseries"])
    assert rc == 0, err
    assert "UNCALIBRATED: 2 flights" in out
    recs = [json.loads(x) for x in (tmp_path / "b" / "results.jsonl").read_text().splitlines()]
    assert [r["summary"]["calibrated"] for r in recs if r["kind"] == "flight"] == [False, False]


def _scenario_file(path, aircraft):
    from hostile import dumps_toml

    path.write_text(dumps_toml({"name": "u", "aircraft": str(aircraft), "duration_s": 3.0, "seed": 3,
                                "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                                "environment": {"sensor_noise": True}}))
    return path


def test_fly_monitor_cli_uncalibrated(bare_aircraft, tmp_path):
    """``fly`` and ``monitor``: exit 2 with the message, nothing written; ``--uncalibrated`` runs and says so in
    the text, the JSON and the MAVLink status .tlog."""
    from hostile import assert_rejected, cli

    sc = _scenario_file(tmp_path / "s.toml", bare_aircraft)
    assert_rejected(["fly", sc, "--log-dir", tmp_path / "no"], r"^error: aircraft newplane is not calibrated: run "
                                                              r"uav-fdi calibrate --aircraft ")
    assert not (tmp_path / "no").exists()
    rc, out, err = cli(["fly", sc, "--log-dir", tmp_path / "logs", "--uncalibrated"])
    assert rc == 0, err
    assert "diagnosis: UNCALIBRATED aircraft" in out
    rc, out, err = cli(["fly", sc, "--log-dir", tmp_path / "logs", "--uncalibrated", "--json", "--telemetry", "none",
                        "--mavlink", "none"])
    s = json.loads(out)
    assert rc == 0 and s["calibrated"] is False
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(s["tlog"])
    first = log.recv_match(type="STATUSTEXT")
    assert first.text == UNCALIBRATED_TEXT
    # the monitor of that aircraft's telemetry
    rc, _, err = cli(["trim", "--aircraft", bare_aircraft, "--airspeed-mps", "25", "--altitude-m", "100",
                      "--out", tmp_path / "trim.json"])
    assert rc == 0, err
    argv = ["monitor", "--telemetry", s["telemetry_tlog"], "--trim", tmp_path / "trim.json"]
    assert_rejected(argv, r"newplane is not calibrated")
    rc, out, err = cli(argv + ["--uncalibrated"])
    assert rc == 0, err
    assert out.startswith("monitor:") and "UNCALIBRATED aircraft aerosonde (" in out and "newplane" in out
    rc, out, err = cli(argv + ["--uncalibrated", "--json"])
    assert json.loads(out)["calibrated"] is False


def test_campaign_reads_relative_aircraft_paths_from_its_files(tmp_path):
    """A spec's relative ``aircraft`` is read from the spec's folder, a listed scenario's from its own."""
    from hostile import cli, copy_aircraft, dumps_toml

    copy_aircraft(tmp_path / "planes" / "p1")
    (tmp_path / "specs" / "scen").mkdir(parents=True)
    scen = {"name": "s", "aircraft": "../../planes/p1", "duration_s": 9.0,
            "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}
    (tmp_path / "specs" / "scen" / "s.toml").write_text(dumps_toml(scen))
    (tmp_path / "specs" / "a.toml").write_text(dumps_toml({"campaign": {"name": "a"}, "base": {
        **scen, "aircraft": "../planes/p1"}, "sweep": {"seed": [1]}}))
    (tmp_path / "specs" / "b.toml").write_text(dumps_toml({"campaign": {"name": "b", "scenarios": ["scen/s.toml"]}}))
    (tmp_path / "specs" / "c.toml").write_text(dumps_toml({"campaign": {"name": "c"}, "base": {"file": "scen/s.toml"},
                                                           "sweep": {"seed": [1]}}))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    for spec in ("a", "b", "c"):
        rc, out, err = cli(["campaign", tmp_path / "specs" / f"{spec}.toml", "--out", tmp_path / f"out-{spec}",
                            "--workers", "1", "--no-timeseries"], cwd=elsewhere)
        assert rc == 0, (spec, err)
        recs = [json.loads(x) for x in (tmp_path / f"out-{spec}" / "results.jsonl").read_text().splitlines()]
        assert [r["summary"]["aircraft"] for r in recs if r["kind"] == "flight"] == \
            [str((tmp_path / "planes" / "p1").resolve())]


def test_a_calibration_belongs_to_the_airframe_it_was_measured_on(tmp_path):
    """A copy of the shipped aircraft with its fdi.toml is calibrated while its physics are unchanged (a new
    name or declared mirrors do not count); with a changed mass it is refused, naming why."""
    import re

    from hostile import copy_aircraft

    d = copy_aircraft(tmp_path / "copy")
    text = (d / "aircraft.toml").read_text()
    (d / "aircraft.toml").write_text(text.replace('name = "aerosonde"', 'name = "copy"').replace(
        'kind = "surface"\n', ""))
    assert load_fdi_defaults(d).calibrated
    (d / "aircraft.toml").write_text(re.sub(r"(?m)^mass_kg = .*$", "mass_kg = 14.0", text))
    cfg = load_fdi_defaults(d)
    assert not cfg.calibrated and "was calibrated on other aircraft data" in cfg.calibration_problem
    with pytest.raises(UserInputError, match=r"aircraft copy is not calibrated \(.*fdi.toml was calibrated on other "
                                             r"aircraft data .*edited since, or copied from another aircraft\)"):
        fly(_scenario(d), write_log=False)
