"""The ALFA reader on the shipped excerpt: units, axes, alignment, ground truth, bad input."""

import gzip
import math
import shutil

import numpy as np
import pytest

from uav_fdi.alfa.reader import (ACTUATORS, excerpt_dir, find_flights, pwm_to_unit, read_flight,
                                 read_topic)
from uav_fdi.errors import UserInputError

ENGINE = "carbonZ_2018-09-11-15-06-34_1_rudder_right_failure"  # the flight most tests read
LEFT = "carbonZ_2018-09-11-17-27-13_2_both_ailerons_failure"
CLEAN = "carbonZ_2018-09-11-14-16-55_no_failure"


@pytest.fixture(scope="module")
def engine():
    return read_flight(excerpt_dir() / ENGINE)


def test_excerpt_is_small_and_attributed():
    files = list(excerpt_dir().rglob("*"))
    assert sum(p.stat().st_size for p in files if p.is_file()) < 3e6
    text = (excerpt_dir() / "README.md").read_text()
    assert "10.1177/0278364920966642" in text and "CC BY 4.0" in text
    assert [p.name for p in find_flights(excerpt_dir())] == sorted([ENGINE, LEFT, CLEAN])


def test_grid_and_alignment(engine):
    dt = np.diff(engine.t_s)
    np.testing.assert_allclose(dt, 0.1, atol=1e-9)
    assert engine.t_s[0] == 0.0
    # the onset is the first failure_status message, measured from the earliest %time of the folder
    t, _ = read_topic(excerpt_dir() / ENGINE / f"{ENGINE}-failure_status-rudder.csv.gz", ["field.data"])
    assert engine.onset_s == pytest.approx((t[0] - engine.start_ns) / 1e9, abs=1e-9)
    assert engine.onset_s == pytest.approx(55.534, abs=0.05)  # flights.csv: 55.534 (the reader finds 55.515)
    # causal hold: the grid value at the first IMU sample time equals that sample
    ti, vi = read_topic(excerpt_dir() / ENGINE / f"{ENGINE}-mavros-imu-data_raw.csv.gz",
                        ["field.angular_velocity.x"])
    k = int(np.ceil((ti[5] - engine.start_ns) / 1e8))
    assert engine.t_s[k] * 1e9 + engine.start_ns >= ti[5]
    later = ti[ti <= engine.start_ns + engine.t_s[k] * 1e9]
    assert engine.omega_radps[k, 0] == pytest.approx(vi[len(later) - 1, 0])


def test_units_and_axes(engine):
    fly = engine.t_s < engine.onset_s
    fly &= np.isfinite(engine.accel_mps2[:, 2]) & (np.linalg.norm(engine.vel_ned_mps[:, :2], axis=1) > 10)
    # FRD specific force: about -g on z in flight
    assert -11.5 < np.median(engine.accel_mps2[fly, 2]) < -9.0
    # radians: bank within +-60 deg, roll rate p is the time derivative of roll (FRD sign)
    phi = engine.euler_rad[:, 0]
    assert np.nanmax(np.abs(phi[fly])) < math.radians(60)
    dphi = np.gradient(phi, engine.t_s)
    ok = fly & np.isfinite(dphi) & np.isfinite(engine.omega_radps[:, 0])
    assert np.corrcoef(dphi[ok], engine.omega_radps[ok, 0])[0, 1] > 0.5
    # heading rate = (q sin(roll) + r cos(roll)) / cos(pitch) with FRD q, r
    dpsi = np.gradient(np.unwrap(np.nan_to_num(engine.euler_rad[:, 2])), engine.t_s)
    th = engine.euler_rad[:, 1]
    p, q, r = engine.omega_radps.T
    kin = (q * np.sin(phi) + r * np.cos(phi)) / np.cos(th)
    ok = fly & np.isfinite(dpsi) & np.isfinite(kin)
    assert np.corrcoef(dpsi[ok], kin[ok])[0, 1] > 0.4  # nav_info lags the IMU by ~0.2 s
    flipped = (-q * np.sin(phi) - r * np.cos(phi)) / np.cos(th)  # FLU rates taken as FRD
    assert np.corrcoef(dpsi[ok], flipped[ok])[0, 1] < 0
    # NED: the heading agrees with the ground track (small wind), height above home positive
    track = np.arctan2(engine.vel_ned_mps[:, 1], engine.vel_ned_mps[:, 0])
    diff = np.angle(np.exp(1j * (track - engine.euler_rad[:, 2])))
    assert np.median(np.abs(diff[fly])) < math.radians(25)
    assert np.median(engine.height_m[fly]) > 10
    # airspeed not measured in September: from ground velocity minus wind, a T-28 cruise speed
    assert not engine.airspeed_valid
    assert 12 < np.median(engine.airspeed_mps[fly]) < 25


def test_ground_truth_and_outputs(engine):
    assert engine.failure == "rudder_right" and engine.failed == ("rudder",)
    u = engine.commands()
    assert u.shape == (len(engine.t_s), len(ACTUATORS))
    after = engine.t_s > engine.onset_s + 0.5
    assert np.all(u[after, ACTUATORS.index("rudder")] == pytest.approx(1.0))  # 1900 us: hard right
    before = (engine.t_s < engine.onset_s - 1.0) & np.isfinite(u[:, 4])
    assert np.max(np.abs(u[before, 4])) < 0.5
    both = read_flight(excerpt_dir() / LEFT)
    assert both.failure == "aileron_left+aileron_right" and both.failed == ("aileron_left", "aileron_right")
    after = both.t_s > both.onset_s + 0.5
    assert np.all(both.pwm_us[after, 4] == 1500) and np.all(both.pwm_us[after, 5] == 1500)  # stuck at 0
    mixed = (both.t_s < both.onset_s - 1.0) & np.isfinite(both.pwm_us[:, 4])
    assert np.mean(both.pwm_us[mixed, 4] == both.pwm_us[mixed, 5]) > 0.99  # the mixer: equal outputs
    clean = read_flight(excerpt_dir() / CLEAN)
    assert clean.failure is None and clean.onset_s is None and clean.failed == ()
    assert float(pwm_to_unit(1700.0, "throttle")) == pytest.approx(1.0)


def test_without_outputs(tmp_path):
    dst = tmp_path / ENGINE
    shutil.copytree(excerpt_dir() / ENGINE, dst)
    for topic in ("mavros-rc-out", "mavros-vfr_hud"):
        (dst / f"{ENGINE}-{topic}.csv.gz").unlink()
    rec = read_flight(dst, outputs=False)
    assert rec.pwm_us is None and rec.throttle_out is None
    full = read_flight(excerpt_dir() / ENGINE)
    assert rec.start_ns == full.start_ns and rec.onset_s == full.onset_s
    np.testing.assert_array_equal(rec.omega_radps, full.omega_radps)
    np.testing.assert_array_equal(rec.euler_cmd_rad, full.euler_cmd_rad)
    with pytest.raises(UserInputError, match="mavros-rc-out.csv"):
        read_flight(dst, outputs=True)


def test_bad_input(tmp_path):
    with pytest.raises(UserInputError, match="is not a folder"):
        find_flights(tmp_path / "nope")
    with pytest.raises(UserInputError, match="no ALFA sequence"):
        find_flights(tmp_path)
    dst = tmp_path / CLEAN
    shutil.copytree(excerpt_dir() / CLEAN, dst)
    (dst / f"{CLEAN}-mavros-nav_info-pitch.csv.gz").unlink()
    with pytest.raises(UserInputError, match="mavros-nav_info-pitch.csv.*missing"):
        read_flight(dst)
    shutil.copy(excerpt_dir() / CLEAN / f"{CLEAN}-mavros-nav_info-pitch.csv.gz", dst)
    f = dst / f"{CLEAN}-mavros-imu-data_raw.csv.gz"
    lines = gzip.open(f, "rt").read().splitlines()
    lines[10] = lines[10].replace(",", ",abc", 1)
    with gzip.open(f, "wt") as fh:
        fh.write("\n".join(lines) + "\n")
    with pytest.raises(UserInputError, match=r"imu-data_raw.csv.gz line 11: non-numeric"):
        read_flight(dst)
    f.write_bytes(b"not gzip at all")
    with pytest.raises(UserInputError, match="cannot read"):
        read_flight(dst)
