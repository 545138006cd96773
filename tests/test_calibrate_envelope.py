"""``uav-fdi calibrate`` for any aircraft: the envelope search, resumable flights, progress, every estimator.

Short flights on the built-in back-end only; every aircraft that is changed is a copy in ``tmp_path``.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from hostile import cli, copy_aircraft, error_line, snapshot
from uav_fdi.diagnosis.config import load_fdi_defaults
from uav_fdi.errors import TrimError, UserInputError
from uav_fdi.linear.trim import make_backend, trim
from uav_fdi.studies.calibrate import (SURFACE_MARGIN, THROTTLE_MARGIN, CalibrationInterrupted, calibrate,
                                       choose_design, default_work_dir, flight_envelope, write_fdi_file)

SHORT = dict(backends=("builtin",), turbulence=("light",), duration_s=12.0)


def _edit_aircraft(folder: Path, **values) -> Path:
    """Set ``key = value`` lines of ``aircraft.toml`` (each key must occur once)."""
    f = folder / "aircraft.toml"
    text = f.read_text()
    for key, value in values.items():
        text, n = re.subn(rf"(?m)^{key}\s*=\s*[-+0-9.eE]+", f"{key} = {value}", text)
        assert n == 1, key
    f.write_text(text)
    return folder


def _within_margins(plant, v, h, bank_rad) -> bool:
    tp = trim(plant, v, h, bank_rad)
    lo, hi = plant.ac.u_min, plant.ac.u_max
    return tp.u[0] <= THROTTLE_MARGIN * hi[0] and all(SURFACE_MARGIN * lo[i] <= tp.u[i] <= SURFACE_MARGIN * hi[i]
                                                       for i in range(1, 6))


def test_the_search_picks_todays_envelope_for_the_shipped_aircraft():
    env = flight_envelope("aerosonde", ("builtin",))
    assert env == {"airspeeds_mps": [20.0, 25.0, 30.0], "turbulence_airspeed_mps": 25.0, "altitude_m": 100.0,
                   "airspeeds": "searched", "lowest_usable_airspeed_mps": 20.0}
    plant = make_backend("builtin", "aerosonde")
    # 20 m/s is the lowest speed on the 0.5 m/s grid with the margins, also in the manoeuvres' 20 deg bank
    assert _within_margins(plant, 20.0, 100.0, math.radians(20.0))
    assert not _within_margins(plant, 19.5, 100.0, math.radians(20.0))
    given = flight_envelope("aerosonde", ("builtin",), airspeeds=(20.0, 25.0, 30.0), altitude_m=100.0)
    assert given["airspeeds_mps"] == [20.0, 25.0, 30.0] and given["turbulence_airspeed_mps"] == 25.0


def test_a_heavier_aircraft_that_cannot_fly_25_mps_is_calibrated_where_it_trims(tmp_path):
    ac = _edit_aircraft(copy_aircraft(tmp_path / "heavy"), mass_kg=30.0)
    plant = make_backend("builtin", str(ac))
    with pytest.raises(TrimError):  # today's fixed turbulence flights at 25 m/s cannot be flown
        trim(plant, 25.0, 100.0)
    env = flight_envelope(str(ac), ("builtin",))
    speeds = env["airspeeds_mps"]
    assert len(speeds) == 3 and speeds == sorted(speeds) and speeds[0] > 25.0 and speeds[-1] - speeds[0] >= 5.0
    assert env["turbulence_airspeed_mps"] == speeds[1] and env["altitude_m"] == 100.0
    for v in speeds:  # each flown speed, and the manoeuvres' 2 m/s faster one, trims within the margins
        for u in (v, v + 2.0):
            assert _within_margins(plant, u, 100.0, 0.0) and _within_margins(plant, u, 100.0, math.radians(20.0))
    # every flight of a (short) calibration flies the envelope
    design = choose_design(str(ac), surface_bandwidths=(5.0,), free_poles=(-1.0,),
                           airspeed_mps=env["turbulence_airspeed_mps"])
    cfg = calibrate(str(ac), seeds=(11,), estimators=("uidfo",), design=design, **SHORT)
    flights = cfg.notes["flights"]
    assert sorted(f["airspeed_mps"] for f in flights if f["turbulence"] == "none") == speeds
    assert [f["airspeed_mps"] for f in flights if f["turbulence"] != "none"] == [speeds[1]]
    assert {f["altitude_m"] for f in flights} == {100.0}
    assert cfg.notes["envelope"]["airspeeds"] == "searched"
    assert cfg.noise_model["builtin"].airspeeds_mps == tuple(speeds)


def test_an_aircraft_that_trims_nowhere_is_a_clear_error(tmp_path):
    ac = _edit_aircraft(copy_aircraft(tmp_path / "weak"), max_thrust_N=2.0)
    tried = r"aircraft 'weak': no airspeed .* tried at 100 m: 12\.\.98 m/s every 2 m/s; lowest: builtin, throttle"
    with pytest.raises(UserInputError, match=tried):
        flight_envelope(str(ac), ("builtin",), altitude_m=100.0)
    with pytest.raises(UserInputError, match=r"--airspeeds-mps: aircraft 'weak' does not trim at 25 m/s"):
        flight_envelope(str(ac), ("builtin",), airspeeds=(25.0,))


def test_an_interrupted_calibration_resumes_with_the_flights_it_kept(tmp_path):
    design = choose_design(surface_bandwidths=(5.0,), free_poles=(-1.0,))
    kw = dict(SHORT, airspeeds=(25.0,), altitude_m=100.0, seeds=(11,), estimators=("uidfo", "sosm"), design=design)
    whole = calibrate(**kw)  # 4 flights: UIDFO calm and light turbulence, then SOSM's
    assert whole.notes["flights_flown"] == 4
    work = tmp_path / "work"
    seen = []

    def stop_after_3(rec):
        seen.append(rec)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(CalibrationInterrupted, match=f"3 of 4 calibration flights are kept in {work}"):
        calibrate(work_dir=work, progress=stop_after_3, **kw)
    assert len(list((work / "flights").glob("*.json"))) == 3
    assert not list(work.rglob("*.tmp"))
    # a changed setting does not reuse them
    changed = []

    def first_only(rec):
        changed.append(rec)
        raise RuntimeError("stop")

    with pytest.raises(RuntimeError):
        calibrate(work_dir=work, progress=first_only, **{**kw, "seeds": (12,)})
    assert changed[0]["reused"] is False
    again = []
    cfg = calibrate(work_dir=work, progress=again.append, **kw)
    assert [r["reused"] for r in again] == [True, True, True, False]
    assert cfg.notes["flights_flown"] == 1 and cfg.notes["flights_reused"] == 3
    assert cfg.sigma == whole.sigma and cfg.kappa == whole.kappa
    assert cfg.sosm_sigma == whole.sosm_sigma and cfg.sosm_kappa == whole.sosm_kappa
    np.testing.assert_array_equal(cfg.noise_model["builtin"].floors, whole.noise_model["builtin"].floors)
    assert cfg.noise_model["builtin"].detect_chi2 == whole.noise_model["builtin"].detect_chi2
    # the final files: written at the end, the envelope noted, the work folder gone
    ac = copy_aircraft(tmp_path / "ac")
    write_fdi_file(cfg, ac / "fdi.toml", work_dir=work)
    assert not work.exists()
    cal = tomllib.loads((ac / "fdi.toml").read_text())["calibration"]
    assert cal["envelope"] == {"altitude_m": 100, "turbulence_airspeed_mps": 25, "airspeeds": "given"}
    assert cal["estimators"] == ["uidfo", "sosm"] and "flights" not in cal
    back = load_fdi_defaults(str(ac))
    np.testing.assert_allclose(back.sosm_sigma, cfg.sosm_sigma, rtol=1e-5)
    np.testing.assert_allclose(back.sigma, cfg.sigma, rtol=1e-5)


def test_the_cli_shows_progress_keeps_json_on_stdout_and_removes_its_work_folder(tmp_path):
    out = tmp_path / "fdi.toml"
    rc, stdout, stderr = cli(["calibrate", "--backends", "builtin", "--airspeeds-mps", "25", "--seeds", "11",
                              "--duration-s", "15", "--estimators", "uidfo", "--out", out, "--json"])
    assert rc == 0, stderr
    report = json.loads(stdout)  # one JSON object
    assert report["written"] == str(out) and report["calibration"]["flights_flown"] == 3
    assert re.search(r"calibrate: 100%.* 3/3 ", stderr), stderr  # count and time of the bar
    assert not default_work_dir("aerosonde", out).exists()
    assert tomllib.loads(out.read_text())["calibration"]["envelope"]["turbulence_airspeed_mps"] == 25
    assert "smo" not in report["calibration"] and "sosm" not in report["calibration"]


@pytest.mark.parametrize("value", ["-5", "20000", "nan", "10"])
def test_a_bad_altitude_is_refused_before_any_flight(tmp_path, value):
    before = snapshot(tmp_path)
    rc, _, err = cli(["calibrate", "--backends", "builtin", "--altitude-m", value, "--out", tmp_path / "fdi.toml"])
    assert rc == 2
    assert re.search(r"^error: --altitude-m: .*(50\.\.9990 m|allowed: \[50, 9990\] m)", error_line(err)), err
    assert snapshot(tmp_path) == before


def test_the_default_work_folder_is_outside_the_aircraft_folder(tmp_path):
    ac = copy_aircraft(tmp_path / "ac")
    assert default_work_dir(str(ac), ac / "fdi.toml") == tmp_path / ".calibration-ac"
    assert default_work_dir(str(ac), tmp_path / "o" / "fdi.toml") == tmp_path / "o" / ".calibration-ac"
