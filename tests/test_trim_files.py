"""The committed trim/ files are what `uav-fdi trim --out` writes today."""

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uav_fdi.cli import main
from uav_fdi.linear.linearize import load_linear_model, trim_file_name

TRIM = Path(__file__).resolve().parents[1] / "trim"


@pytest.mark.parametrize("backend", ["builtin", "jsbsim"])
@pytest.mark.parametrize("v", [20, 25, 30])
def test_committed_trim_files_exist_and_load(backend, v):
    lm = load_linear_model(TRIM / trim_file_name(backend, v, 100))
    assert lm.trim.backend == backend and lm.trim.airspeed_mps == v
    assert lm.A.shape == (9, 9) and lm.B.shape == (9, 6)
    assert lm.trim.max_residual < 1e-4


@pytest.mark.parametrize("backend", ["builtin", "jsbsim"])
def test_regenerated_trim_file_equals_committed(tmp_path, backend, capsys):
    out = tmp_path / "t.json"
    assert main(["trim", "--backend", backend, "--airspeed-mps", "25", "--altitude-m", "100", "--out", str(out)]) == 0
    capsys.readouterr()
    new, old = json.loads(out.read_text()), json.loads((TRIM / trim_file_name(backend, 25, 100)).read_text())
    assert new.keys() == old.keys()
    for key in ("x", "u", "A", "B"):
        assert_allclose(np.array(new[key]), np.array(old[key]), rtol=1e-7, atol=1e-9 * np.abs(old[key]).max())
    for key in ("aircraft", "backend", "state_names", "input_names", "flight_condition"):
        if key == "flight_condition":
            assert new[key]["airspeed_mps"] == old[key]["airspeed_mps"]
        else:
            assert new[key] == old[key]
