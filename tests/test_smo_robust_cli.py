"""``uav-fdi design --method smo-robust``: the chapter 6 design through the command line."""

import json
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uav_fdi.cli import main
from uav_fdi.cli.system_file import ROBUST_FORMAT
from uav_fdi.observers.sliding_mode.robust_reconstruction import design_smo_robust
from uav_fdi.observers.sliding_mode.examples import VT_A, VT_B, VT_C, VT_F, VT_M, VT_Q, VT_WSC
from uav_fdi.observers.sliding_mode.sensor import design_sensor_smo_robust


def arr(x):
    return np.array(x, dtype=float)


def write(tmp_path, name, data):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


VTOL = {"A": VT_A.tolist(), "B": VT_B.tolist(), "C": VT_C.tolist(), "M": VT_M.tolist(),
        "Q": VT_Q.tolist(), "gamma0": 1.0}


def run_json(capsys, path, *extra):
    assert main(["design", "--method", "smo-robust", "--system", str(path), "--json", *extra]) == 0
    cap = capsys.readouterr()
    return json.loads(cap.out)["observers"][0]


def test_actuator_json_is_the_library_design(capsys, tmp_path):
    """§6.6.1 from a JSON file: the reported gains are the library's, and the record has gamma,
    G_l, G_n, P0, the re-checked LMIs and the solver status."""
    o = run_json(capsys, write(tmp_path, "vtol.json", VTOL))
    lib = design_smo_robust(VT_A, VT_M, VT_C, VT_Q, B=VT_B)
    assert o["method"] == "ch6" and o["fault"] == "actuator" and o["status"] == "optimal"
    assert o["gamma"] == pytest.approx(lib.objective, rel=1e-6) and o["gamma"] < 1e-3
    for key in ("G_l", "G_n", "P0", "W_sc"):
        assert_allclose(arr(o[key]), getattr(lib, key), rtol=1e-6, atol=1e-6 * np.abs(getattr(lib, key)).max())
    assert set(o["lmi_max_eig"]) == {"P>0", "(6.46)", "(6.41)"} and max(o["lmi_max_eig"].values()) < 0
    assert o["checks"]["max_eig_lyapunov"] < 0 and o["solver_time_s"] > 0
    assert_allclose(np.sort(arr(o["W_sc"])[0, :2]), np.sort(VT_WSC[:2]), atol=1e-3)
    # the reported eigenvalues belong to the reported gains
    A0 = VT_A - arr(o["G_l"]) @ VT_C
    z = np.array([complex(*v) for v in o["error_poles"]])
    assert_allclose(np.sort_complex(np.linalg.eigvals(A0)), np.sort_complex(z), rtol=1e-6)


def test_sensor_json_and_text(capsys, tmp_path):
    """§6.6.3 (sensor 3, A_f = 20) from JSON ('N' is accepted for F); the text report."""
    data = {**VTOL, "N": VT_F.tolist(), "A_f": 20}
    del data["M"]
    path = write(tmp_path, "sensor.json", data)
    o = run_json(capsys, path)
    _, lib = design_sensor_smo_robust(VT_A, VT_C, VT_F, VT_Q, B=VT_B, A_f3=20.0)
    assert o["fault"] == "sensor" and o["augmented"]["method"] == "single"
    assert o["canonical"]["n"] == 7 and o["reconstructed"] == ["f_o0"]
    assert o["gamma"] == pytest.approx(lib.objective, rel=1e-6)
    assert arr(o["W_sc"])[0, 2] == pytest.approx(-0.05, abs=1e-3)
    assert_allclose(arr(o["augmented"]["A_f3"]), 20.0 * np.eye(3))
    assert main(["design", "--method", "smo-robust", "--system", str(path)]) == 0
    text = capsys.readouterr().out
    assert "robust sensor fault reconstruction" in text and "gamma = " in text and "W_sc =" in text


def _cli_error(capsys, argv, match):
    assert main(["design", "--method", "smo-robust", *argv]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), cap.err
    assert "Traceback" not in cap.err and cap.out == ""
    assert re.search(match, lines[0]), lines[0]


BAD = [
    ("unknown key", {**VTOL, "gama0": 1.0}, r"unknown key\(s\) 'gama0'.*allowed keys"),
    ("no Q", {k: v for k, v in VTOL.items() if k != "Q"}, "no key 'Q'"),
    ("no A", {k: v for k, v in VTOL.items() if k != "A"}, "no key 'A'"),
    ("M and F", {**VTOL, "F": VT_F.tolist()}, "exactly one fault distribution.*got both"),
    ("neither", {k: v for k, v in VTOL.items() if k != "M"}, "exactly one fault distribution.*neither"),
    ("A not square", {**VTOL, "A": VT_A[:3].tolist()}, r"'A' must be square, got shape \(3, 4\)"),
    ("Q rows", {**VTOL, "Q": VT_Q[:3].tolist()}, r"'Q' must have 4 rows, got shape \(3, 2\)"),
    ("M rows", {**VTOL, "M": [[1.0], [2.0]]}, r"'M' must have 4 rows"),
    ("C columns", {**VTOL, "C": VT_C[:, :3].tolist()}, "'C' must have 4 columns"),
    ("boolean", {**VTOL, "Q": [[0, 0], [0, True], [1, 0], [0, 0]]}, r"'Q' has a boolean entry \(true\)"),
    ("string", {**VTOL, "A": [["1", 0, 0, 0]] + VT_A[1:].tolist()}, "'A' has a non-numeric entry '1'"),
    ("NaN", '{"A": [[NaN, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "M": [[1], [0], [0], [0]], '
            '"Q": [[1], [0], [0], [0]]}', "'A' must be a finite 2-D matrix"),
    ("gamma0 zero", {**VTOL, "gamma0": 0}, "'gamma0' must be a positive number, got 0"),
    ("gamma0 bool", {**VTOL, "gamma0": True}, "'gamma0' must be a positive number, got True"),
    ("gamma0 string", {**VTOL, "gamma0": "1"}, "'gamma0' must be a positive number, got '1'"),
    ("D1 shape", {**VTOL, "D1": np.eye(2).tolist()}, r"'D1' must have 3 rows"),
    ("D1 singular", {**VTOL, "D1": np.diag([1.0, 0.0, 1.0]).tolist()}, "'D1' must be nonsingular"),
    ("rank CM", {**VTOL, "C": [[0, 0, 0, 1], [3.5446, -0.4422, 0, 0]]}, r"rank\(CM\) = 0 < q = 1"),
    ("p = q", {**VTOL, "C": [[0, 1, 0, 0]]}, "needs n > p > q"),
    ("unstable zero", {"A": [[0.0, 1.0, 0.0], [-2.0, -3.0, 0.0], [0.0, 0.0, -1.0]],
                       "C": [[-1.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "M": [[0.0], [1.0], [0.0]],
                       "Q": [[0.0], [0.0], [1.0]]}, r"unstable invariant zeros of \(A, M, C\): 1"),
    ("infeasible", {**VTOL, "Q": (2.0 * VT_M).tolist()}, "LMIs are infeasible.*increase gamma0"),
    ("A_f with M", {**VTOL, "A_f": 20}, "'A_f'.*only used with 'F'"),
    ("A_f negative", {**{k: v for k, v in VTOL.items() if k != "M"}, "F": VT_F.tolist(), "A_f": -2},
     "'A_f' must be a positive number or a 3x3 matrix, got -2"),
    ("F rank", {**{k: v for k, v in VTOL.items() if k != "M"}, "F": [[1, 1], [1, 1], [0, 0]]},
     "F .* must have full column rank"),
    ("h = p", {**{k: v for k, v in VTOL.items() if k != "M"}, "F": np.eye(3).tolist()}, "needs n > p > q"),
    ("sensor zero unstable", {"A": [[1.0, 0, 0], [0, -2.0, 0], [0, 0, -3.0]], "C": [[1, 0, 0], [0, 1, 1]],
                              "F": [[1], [0]], "Q": [[0], [1], [0]]}, r"unstable: 1\+0j.*Prop. 5.2"),
    ("names", {**VTOL, "input_names": ["a"]}, "'input_names' has 1 names for 2 inputs"),
    ("not an object", "[1, 2]", "must hold one JSON object"),
    ("bad JSON", "{not json", "is not valid JSON"),
]


@pytest.mark.parametrize("name,data,match", BAD, ids=[b[0] for b in BAD])
def test_bad_input_one_line_error_exit_2(capsys, tmp_path, name, data, match):
    _cli_error(capsys, ["--system", str(write(tmp_path, "bad.json", data))], match)


def test_bad_options(capsys, tmp_path):
    path = str(write(tmp_path, "vtol.json", VTOL))
    _cli_error(capsys, ["--system", path, "--smo-W", "0.1"], "--smo-W: not used by --method smo-robust")
    _cli_error(capsys, ["--trim", "trim/builtin_25mps_100m.json"], "--trim: not used by --method smo-robust")
    _cli_error(capsys, [], "needs --system FILE.json")
    _cli_error(capsys, ["--system", path, "--lmi-margin", "-1"], "--lmi-margin: must be a positive number")
    _cli_error(capsys, ["--system", str(tmp_path / "missing.json")], "not found")


def test_help_example_is_a_valid_design(capsys, tmp_path):
    with pytest.raises(SystemExit):
        main(["design", "--help"])
    out = capsys.readouterr().out
    assert "--method smo-robust --system FILE.json" in out and '"gamma0"' in out and '"A_f"' in out
    example = json.loads(ROBUST_FORMAT.split("Example:", 1)[1])
    o = run_json(capsys, write(tmp_path, "ex.json", example))
    assert o["status"] == "optimal" and max(o["lmi_max_eig"].values()) < 0
