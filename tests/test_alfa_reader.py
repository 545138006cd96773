"""The ALFA reader on the shipped excerpt: units, axes, alignment, ground truth, bad input."""

import gzip
import math
import shutil

import numpy as np
import pytest

from uav_fdi.alfa.reader import (ACTUATORS, excerpt_dir, find_flights, pwm_to_unit, read_flight,
                                 read_topic)
from uav_fdi.errors import UserInputError

RUDDER = "carbonZ_2018-09-11-15-06-34_1_rudder_right_failure"  # the flight most tests read
BOTH = "carbonZ_2018-09-11-17-27-13_2_both_ailerons_failure"
CLEAN = "carbonZ_2018-09-11-14-16-55_no_failure"
CUT = "carbonZ_2018-07-18-16-22-01_engine_failure_with_emr_traj"


@pytest.fixture(scope="module")
def rudder():
    return read_flight(excerpt_dir() / RUDDER)


def test_excerpt_is_small_and_attributed():
    files = list(excerpt_dir().rglob("*"))
    assert sum(p.stat().st_size for p in files if p.is_file()) < 3e6
    text = (excerpt_dir() / "README.md").read_text()
    assert "10.1177/0278364920966642" in text and "CC BY 4.0" in text
    assert [p.name for p in find_flights(excerpt_dir())] == sorted([RUDDER, BOTH, CLEAN, CUT])


def test_grid_and_alignment(rudder):
    dt = np.diff(rudder.t_s)
    np.testing.assert_allclose(dt, 0.1, atol=1e-9)
    assert rudder.t_s[0] == 0.0
    # the onset is the first failure_status message, measured from the earliest %time of the folder
    t, _ = read_topic(excerpt_dir() / RUDDER / f"{RUDDER}-failure_status-rudder.csv.gz", ["field.data"])
    assert rudder.onset_s == pytest.approx((t[0] - rudder.start_ns) / 1e9, abs=1e-9)
    assert rudder.onset_s == pytest.approx(55.534, abs=0.05)  # flights.csv: 55.534 (the reader finds 55.515)
    # causal hold: the grid value at the first IMU sample time equals that sample
    ti, vi = read_topic(excerpt_dir() / RUDDER / f"{RUDDER}-mavros-imu-data_raw.csv.gz",
                        ["field.angular_velocity.x"])
    k = int(np.ceil((ti[5] - rudder.start_ns) / 1e8))
    assert rudder.t_s[k] * 1e9 + rudder.start_ns >= ti[5]
    later = ti[ti <= rudder.start_ns + rudder.t_s[k] * 1e9]
    assert rudder.omega_radps[k, 0] == pytest.approx(vi[len(later) - 1, 0])


def test_units_and_axes(rudder):
    fly = rudder.t_s < rudder.onset_s
    fly &= np.isfinite(rudder.accel_mps2[:, 2]) & (np.linalg.norm(rudder.vel_ned_mps[:, :2], axis=1) > 10)
    # FRD specific force: about -g on z in flight
    assert -11.5 < np.median(rudder.accel_mps2[fly, 2]) < -9.0
    # radians: bank within +-60 deg, roll rate p is the time derivative of roll (FRD sign)
    phi = rudder.euler_rad[:, 0]
    assert np.nanmax(np.abs(phi[fly])) < math.radians(60)
    dphi = np.gradient(phi, rudder.t_s)
    ok = fly & np.isfinite(dphi) & np.isfinite(rudder.omega_radps[:, 0])
    assert np.corrcoef(dphi[ok], rudder.omega_radps[ok, 0])[0, 1] > 0.5
    # heading rate = (q sin(roll) + r cos(roll)) / cos(pitch) with FRD q, r
    dpsi = np.gradient(np.unwrap(np.nan_to_num(rudder.euler_rad[:, 2])), rudder.t_s)
    th = rudder.euler_rad[:, 1]
    p, q, r = rudder.omega_radps.T
    kin = (q * np.sin(phi) + r * np.cos(phi)) / np.cos(th)
    ok = fly & np.isfinite(dpsi) & np.isfinite(kin)
    assert np.corrcoef(dpsi[ok], kin[ok])[0, 1] > 0.4  # nav_info lags the IMU by ~0.2 s
    flipped = (-q * np.sin(phi) - r * np.cos(phi)) / np.cos(th)  # FLU rates taken as FRD
    assert np.corrcoef(dpsi[ok], flipped[ok])[0, 1] < 0
    # NED: the heading agrees with the ground track (small wind), height above home positive
    track = np.arctan2(rudder.vel_ned_mps[:, 1], rudder.vel_ned_mps[:, 0])
    diff = np.angle(np.exp(1j * (track - rudder.euler_rad[:, 2])))
    assert np.median(np.abs(diff[fly])) < math.radians(25)
    assert np.median(rudder.height_m[fly]) > 10
    # airspeed not measured in September: from ground velocity minus wind, a T-28 cruise speed
    assert not rudder.airspeed_valid
    assert 12 < np.median(rudder.airspeed_mps[fly]) < 25


def test_ground_truth_and_outputs(rudder):
    assert rudder.failure == "rudder_right" and rudder.failed == ("rudder",)
    u = rudder.commands()
    assert u.shape == (len(rudder.t_s), len(ACTUATORS))
    after = rudder.t_s > rudder.onset_s + 0.5
    assert np.all(u[after, ACTUATORS.index("rudder")] == pytest.approx(1.0))  # 1900 us: hard right
    before = (rudder.t_s < rudder.onset_s - 1.0) & np.isfinite(u[:, 4])
    assert np.max(np.abs(u[before, 4])) < 0.5
    both = read_flight(excerpt_dir() / BOTH)
    assert both.failure == "aileron_left+aileron_right" and both.failed == ("aileron_left", "aileron_right")
    after = both.t_s > both.onset_s + 0.5
    assert np.all(both.pwm_us[after, 4] == 1500) and np.all(both.pwm_us[after, 5] == 1500)  # stuck at 0
    mixed = (both.t_s < both.onset_s - 1.0) & np.isfinite(both.pwm_us[:, 4])
    assert np.mean(both.pwm_us[mixed, 4] == both.pwm_us[mixed, 5]) > 0.99  # the mixer: equal outputs
    clean = read_flight(excerpt_dir() / CLEAN)
    assert clean.failure is None and clean.onset_s is None and clean.failed == ()
    cut = read_flight(excerpt_dir() / CUT)  # July: the pitot still reads the airspeed
    assert cut.failure == "engine" and cut.failed == ("throttle",) and cut.airspeed_valid
    assert cut.onset_s == pytest.approx(116.6, abs=0.1)
    thr = cut.commands()[:, ACTUATORS.index("throttle")]
    off, on = cut.t_s > cut.onset_s + 1.0, (cut.t_s < cut.onset_s - 1.0) & (cut.t_s > cut.onset_s - 30.0)
    assert np.nanmax(thr[off]) == pytest.approx(0.0) and np.nanmin(thr[on]) > 0.2  # the logged output shows the cut
    assert float(pwm_to_unit(1700.0, "throttle")) == pytest.approx(1.0)


def test_without_outputs(tmp_path):
    dst = tmp_path / RUDDER
    shutil.copytree(excerpt_dir() / RUDDER, dst)
    for topic in ("mavros-rc-out", "mavros-vfr_hud"):
        (dst / f"{RUDDER}-{topic}.csv.gz").unlink()
    rec = read_flight(dst, outputs=False)
    assert rec.pwm_us is None and rec.throttle_out is None
    full = read_flight(excerpt_dir() / RUDDER)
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
