"""The `design` subcommand, called through a small argparse parser."""

import argparse
import io
import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uav_fdi.errors import DesignError, UserInputError
from uav_fdi.observers import INPUT_NAMES, STATE_NAMES, aerosonde_like_linear_model
from uav_fdi.cli.design import register, run


def parse(argv):
    parser = argparse.ArgumentParser(prog="uav-fdi")
    register(parser.add_subparsers(dest="command"))
    return parser.parse_args(["design", *argv])


def run_json(argv):
    buf = io.StringIO()
    assert run(parse([*argv, "--json"]), stdout=buf) == 0
    return json.loads(buf.getvalue())


@pytest.fixture()
def trim_file(tmp_path):
    A, B = aerosonde_like_linear_model()
    data = {"aircraft": "test-aerosonde-like", "backend": "linear-test",
            "state_names": list(STATE_NAMES), "input_names": list(INPUT_NAMES),
            "x": [0.0, 0.05, 25.0, 0.05, 0.0, 0.0, 0.0, 0.0, -100.0],
            "u": [0.49, 0.0, 0.0, -0.12, -0.12, 0.0],
            "A": A.tolist(), "B": B.tolist(),
            "units": {"x": ["rad", "rad", "m/s", "rad", "rad", "rad/s", "rad/s", "rad/s", "m"]}}
    path = tmp_path / "builtin_25mps_100m.json"
    path.write_text(json.dumps(data))
    return path


@pytest.fixture()
def system_file(tmp_path):
    A = np.array([[-1.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, -1.0]])
    data = {"A": A.tolist(), "B": [[-1.0, 0.5], [0.0, 1.0], [0.0, 0.0]],
            "C": [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], "input_names": ["d", "u"]}
    path = tmp_path / "sys.json"
    path.write_text(json.dumps(data))
    return path


def test_trim_file_two_observers_json(trim_file):
    out = run_json(["--trim", str(trim_file), "--bandwidth-rad-s", "1000"])
    obs = out["observers"]
    assert [o["estimated_inputs"] for o in obs] == [
        ["throttle", "aileron_right", "elevator_right"], ["aileron_left", "elevator_left", "rudder"]]
    assert obs[0]["known_inputs"] == ["aileron_left", "elevator_left", "rudder"]
    for o in obs:
        assert o["scb_block_sizes"] == {"a_minus": 0, "a_zero": 0, "a_plus": 0, "b": 6, "c": 0,
                                        "d": 3}
        H0 = np.array(o["H0"])
        assert np.linalg.norm(H0 - np.eye(3)) < 1e-3
        assert_allclose([e[0] for e in o["eigenvalues_eq7"]], [-1000.0] * 3, rtol=1e-6)
        F, T, L, N, W = (np.array(o[k]) for k in ("F", "T", "L", "N", "W"))
        A = np.array(json.loads(trim_file.read_text())["A"])
        assert np.linalg.norm(F @ T - T @ A + L) <= 1e-9 * np.linalg.norm(A)   # C = I
        assert np.linalg.norm(N @ T - W) <= 1e-9 * np.linalg.norm(N)
        assert o["identity_residuals"]["rank_TG"] == 3
        assert len(o["G"]) == 9 and len(o["B_known"][0]) == 3
        assert o["J"] < 1e-5


def test_trim_file_reduced_sensors_per_channel_bandwidths_and_free_poles(trim_file):
    measured = ",".join(s for s in STATE_NAMES if s != "V")
    out = run_json(["--trim", str(trim_file), "--measured-states", measured,
                    "--bandwidth-rad-s", "1,30,30", "--free-poles", "-4"])
    o1 = out["observers"][0]
    assert o1["scb_block_sizes"]["a_minus"] == 1
    assert len(out["C"]) == 8
    assert_allclose(sorted(e[0] for e in o1["eigenvalues_eq7"]), [-30.0, -30.0, -1.0], rtol=1e-9)
    assert max(e[0] for e in o1["free_poles"]) == pytest.approx(-4.0)


def test_system_file_with_unknown_input_names_and_text_output(system_file):
    buf = io.StringIO()
    assert run(parse(["--system", str(system_file), "--unknown-inputs", "d",
                      "--bandwidth-rad-s", "50"]), stdout=buf) == 0
    text = buf.getvalue()
    assert "observer 1: estimates d; known: u" in text
    assert "'b': 2" in text
    out = run_json(["--system", str(system_file), "--G-columns", "0", "--bandwidth-rad-s", "50"])
    assert out["observers"][0]["estimated_inputs"] == ["d"]
    assert out["observers"][0]["invariant_zeros"] == []


def test_system_file_with_G_and_fmincon_tuning(tmp_path):
    A, B = aerosonde_like_linear_model()
    path = tmp_path / "own.json"
    path.write_text(json.dumps({"A": A.tolist(), "B": B[:, [2, 4, 5]].tolist(),
                                "G": B[:, [0, 1, 3]].tolist()}))
    out = run_json(["--system", str(path), "--tuning", "fmincon"])
    o = out["observers"][0]
    assert o["tuning"] == "fmincon"
    assert len(o["eigenvalue_errors"]) == 3 and np.isfinite(o["J"])
    assert o["identity_residuals"]["FT-TA+LC"] < 1e-9


def test_bode_plot_written(trim_file, tmp_path):
    png = tmp_path / "bode.png"
    buf = io.StringIO()
    assert run(parse(["--trim", str(trim_file), "--bode", str(png)]), stdout=buf) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_errors(tmp_path, trim_file, system_file):
    with pytest.raises(UserInputError, match="exactly one model source"):
        run(parse(["--bandwidth-rad-s", "10"]))
    with pytest.raises(UserInputError, match="--trim: file .* not found"):
        run(parse(["--trim", str(tmp_path / "missing.json")]))
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(UserInputError, match="is not valid JSON"):
        run(parse(["--system", str(bad), "--G-columns", "0"]))
    with pytest.raises(UserInputError, match="unknown input 'flap'"):
        run(parse(["--system", str(system_file), "--unknown-inputs", "flap"]))
    with pytest.raises(UserInputError, match="JSON has no 'G'"):
        run(parse(["--system", str(system_file)]))
    with pytest.raises(UserInputError, match="one value or one per estimated input"):
        run(parse(["--trim", str(trim_file), "--bandwidth-rad-s", "10,20"]))
    with pytest.raises(UserInputError, match="--free-poles: expected a number"):
        run(parse(["--trim", str(trim_file), "--free-poles", "fast"]))
    with pytest.raises(UserInputError, match="measured state 'gamma'"):
        run(parse(["--trim", str(trim_file), "--measured-states", "phi,gamma"]))
    with pytest.raises(UserInputError, match="--backend needs --airspeed-mps"):
        run(parse(["--backend", "builtin"]))
    # an infeasible design: the estimated input acts on no measured state
    unmeasured = tmp_path / "unmeasured.json"
    unmeasured.write_text(json.dumps({"A": [[0.0, 1.0], [-1.0, -1.0]], "B": [[0.0], [1.0]],
                                      "C": [[1.0, 0.0]]}))
    with pytest.raises(DesignError, match=r"condition \(i\) rank\(CG\) = rank\(G\) fails"):
        run(parse(["--system", str(unmeasured), "--G-columns", "0"]))
