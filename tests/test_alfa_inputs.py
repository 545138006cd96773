"""Hostile ALFA inputs: corrupt time stamps, a corrupt gzip stream, and bad model files, each refused or cleaned
with a one-line error (exit 2 from the CLI) before anything is allocated from them."""

import gzip
import json
import shutil

import numpy as np
import pytest

from uav_fdi.alfa.evaluate import stat_names
from uav_fdi.alfa.identify import model_path
from uav_fdi.alfa.model import detector_from_file, plant_from_file
from uav_fdi.alfa.reader import excerpt_dir, read_flight
from uav_fdi.cli import main
from uav_fdi.errors import UserInputError

CLEAN = "carbonZ_2018-09-11-14-16-55_no_failure"
IMU = f"{CLEAN}-mavros-imu-data_raw.csv.gz"


@pytest.fixture()
def folder(tmp_path):
    dst = tmp_path / CLEAN
    shutil.copytree(excerpt_dir() / CLEAN, dst)
    return dst


def _set_times(path, rows, value):
    lines = gzip.open(path, "rt").read().splitlines()
    for k in rows:
        lines[k] = value + lines[k][lines[k].index(","):]
    with gzip.open(path, "wt") as fh:
        fh.write("\n".join(lines) + "\n")


def _one_line_error(capsys, argv, *words):
    code = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: alfa: ") and "Traceback" not in err, err
    for w in words:
        assert w in lines[0]


@pytest.mark.parametrize("value", ["0", "-1000000000000000000", "9000000000000000000", "100000000000000000000",
                                   "1600000000000000000"])
def test_a_bad_imu_time_stamp_is_dropped_and_counted(folder, value):
    ref = read_flight(excerpt_dir() / CLEAN, outputs=False)
    _set_times(folder / IMU, [40], value)
    rec = read_flight(folder, outputs=False)
    assert rec.dropped_rows == {IMU: 1}
    assert rec.start_ns == ref.start_ns and len(rec.t_s) == len(ref.t_s)  # the grid is the sequence's, not 50 years


def test_many_bad_time_stamps_refuse_the_file(folder):
    _set_times(folder / IMU, range(1, 60), "0")
    with pytest.raises(UserInputError, match=r"imu-data_raw.csv.gz: 59 of \d+ rows have a %time outside"):
        read_flight(folder, outputs=False)


def test_a_corrupt_deflate_stream_is_a_clean_error(folder, capsys):
    p = folder / IMU
    raw = bytearray(p.read_bytes())
    raw[200:260] = bytes(60)  # damage the compressed data, keep the gzip header
    p.write_bytes(bytes(raw))
    with pytest.raises(UserInputError, match=r"cannot read .*imu-data_raw.csv.gz: .*the file is corrupt"):
        read_flight(folder, outputs=False)
    _one_line_error(capsys, ["alfa", str(folder)], "imu-data_raw.csv.gz", "corrupt")


def _model(tmp_path, edit):
    d = json.loads(model_path().read_text())
    edit(d)
    p = tmp_path / "model.json"
    p.write_text(json.dumps(d))
    return p


N = len(stat_names())


@pytest.mark.parametrize("edit, match", [
    (lambda d: d.pop("plant_model"), r"model.json has no 'plant_model' section"),
    (lambda d: d["detector"]["thresholds"].__setitem__(2, float("nan")),
     r"model.json: detector.thresholds\[2\] = nan; expected a finite number > 0"),
    (lambda d: d["detector"]["thresholds"].pop(), rf"detector.thresholds = .*expected a list of {N} finite numbers > 0 "
                                                  rf"\(got {N - 1}\)"),
    (lambda d: d["detector"].__setitem__("sigma_z", "abc"), r"detector.sigma_z = 'abc'; expected a list of 8 finite"),
    (lambda d: d["detector"]["thresholds"].__setitem__(0, -1.0), r"detector.thresholds\[0\] = -1.0"),
    (lambda d: d["detector"].pop("envelope"), r"detector.envelope = None; expected an object with airspeed_min_mps"),
    (lambda d: d["detector"]["envelope"].__setitem__("hold_s", -5.0),
     r"detector.envelope.hold_s = -5.0; expected a finite number >= 0"),
])
def test_bad_model_files_are_refused(tmp_path, capsys, edit, match):
    p = _model(tmp_path, edit)
    with pytest.raises(UserInputError, match=match):
        detector_from_file(p)
    _one_line_error(capsys, ["alfa", str(excerpt_dir() / CLEAN), "--model", str(p)], str(p))


def test_model_file_without_plant_model(tmp_path):
    p = _model(tmp_path, lambda d: d.pop("plant_model"))
    with pytest.raises(UserInputError, match="no 'plant_model' section"):
        plant_from_file(p)
    assert np.all(detector_from_file().thresholds > 0)  # the shipped file passes the same checks
