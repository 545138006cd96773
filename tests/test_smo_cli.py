"""``uav-fdi design --method smo``: real cvxpy + Clarabel designs through the command line."""

import argparse
import io
import json
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uav_fdi.cli import main
from uav_fdi.diagnosis.smo_residuals import SMOResidualGenerator
from uav_fdi.errors import UserInputError
from uav_fdi.linear.linearize import load_linear_model
from uav_fdi.cli.design import register, run
from uav_fdi.cli.system_file import SYSTEM_FORMAT, parse_region
from uav_fdi.observers.sliding_mode import Disc, Sector, Strip, design_smo
from uav_fdi.observers.sliding_mode.examples import AC_A, AC_B, AC_C, THESIS, V_49, W_491

TRIM = "trim/builtin_25mps_100m.json"


def parse(argv):
    parser = argparse.ArgumentParser(prog="uav-fdi")
    register(parser.add_subparsers(dest="command"))
    return parser.parse_args(["design", "--method", "smo", *argv])


def run_json(argv):
    buf = io.StringIO()
    assert run(parse([*argv, "--json"]), stdout=buf) == 0
    return json.loads(buf.getvalue())


def arr(x):
    return np.array(x, dtype=float)


def eigs(pairs):
    return np.array([complex(re, im) for re, im in pairs])


def sorted_eigs(z):
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((np.round(z.imag, 6), np.round(z.real, 6)))]


def write(tmp_path, name, data):
    path = tmp_path / name
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


@pytest.fixture()
def aircraft_file(tmp_path):
    """The thesis' seventh-order aircraft (§4.9.1) as a user's system JSON (M given, W, V given)."""
    return write(tmp_path, "aircraft.json", {"A": AC_A.tolist(), "C": AC_C.tolist(), "M": AC_B.tolist(),
                                             "W": W_491.tolist(), "V": V_49.tolist()})


@pytest.fixture()
def small_file(tmp_path):
    A = [[-1.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, -1.0]]
    return write(tmp_path, "small.json", {"A": A, "B": [[-1.0, 0.5], [0.0, 1.0], [0.0, 0.0]],
                                          "C": [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], "input_names": ["d", "u"]})


def test_system_json_round_trip_reproduces_library_design(aircraft_file):
    out = run_json(["--system", str(aircraft_file)])
    assert out["method"] == "smo" and len(out["observers"]) == 1
    o = out["observers"][0]
    lib = design_smo(AC_A, AC_B, AC_C, W=W_491, V=V_49)
    # the CLI's gains are the library's design
    for key in ("G_l", "G_n", "P", "P0", "Lo", "A11s"):
        assert_allclose(arr(o[key]), getattr(lib, key), rtol=1e-9, atol=1e-9 * np.abs(getattr(lib, key)).max())
    assert o["objective_trace_X"] == pytest.approx(lib.objective, rel=1e-9)
    # ... and it reproduces the thesis' printed §4.9.1 poles (notes §3 tolerance)
    _, _, lam_err, lam_sl, rtol, _ = THESIS["4.9.1"]
    assert_allclose(sorted_eigs(eigs(o["error_poles"])), sorted_eigs(lam_err), rtol=rtol, atol=2e-4)
    assert_allclose(sorted_eigs(eigs(o["sliding_poles"])), sorted_eigs(lam_sl), rtol=1e-3, atol=2e-4)
    # reported eigenvalues are those of the reported matrices
    A, C, Gl, Gn, P = arr(AC_A), arr(AC_C), arr(o["G_l"]), arr(o["G_n"]), arr(o["P"])
    assert_allclose(sorted_eigs(np.linalg.eigvals(A - Gl @ C)), sorted_eigs(eigs(o["error_poles"])), atol=1e-9)
    assert_allclose(sorted_eigs(np.linalg.eigvals(arr(o["A11s"]))), sorted_eigs(eigs(o["sliding_poles"])),
                    atol=1e-9)
    # canonical form identities from the JSON matrices
    cf = o["canonical"]
    T0, T0i = arr(cf["T0"]), arr(cf["T0_inv"])
    assert (cf["n"], cf["p"], cf["q"], cf["r"]) == (7, 4, 2, 1)
    assert_allclose(T0 @ T0i, np.eye(7), atol=1e-10)
    assert_allclose(arr(cf["A_c"]), T0 @ A @ T0i, atol=1e-9)
    assert_allclose(arr(cf["M_c"]), T0 @ AC_B, atol=1e-9)
    assert np.abs(arr(cf["M_c"])[:5]).max() == 0.0
    assert_allclose(arr(cf["C_c"]), np.hstack([np.zeros((4, 3)), arr(cf["T"])]), atol=1e-12)
    assert_allclose(C @ T0i, arr(cf["C_c"]), atol=1e-10)
    assert_allclose(eigs(cf["invariant_zeros"]).real, [-2.0722], atol=1e-4)
    # the LMI record: solver status and time, every LMI negative definite when re-checked
    assert o["status"] == "optimal" and o["solve_time_s"] > 0 and o["solver_time_s"] > 0
    assert set(o["lmi_max_eig"]) == {"P>0", "(4.39)", "(4.40)"}
    assert max(o["lmi_max_eig"].values()) < 0 and o["strictness_margin"] == pytest.approx(1e-7)
    assert np.linalg.eigvalsh(P).min() > 0
    assert np.linalg.eigvalsh(P @ (A - Gl @ C) + (A - Gl @ C).T @ P).max() < 0
    assert_allclose(P @ Gn, C.T, atol=1e-6)
    assert o["checks"]["max_eig_lyapunov"] < 0 and o["checks"]["P_Gn_minus_CT"] < 1e-6
    assert_allclose(arr(o["W"]), W_491) and o["reconstructed_inputs"] == ["d0", "d1"]
    assert o["rho_bound_alpha1"] == pytest.approx(np.linalg.norm(lib.P0 @ AC_C @ AC_B, 2), rel=1e-9)


def test_trim_two_groups_are_the_flight_estimator():
    out = run_json(["--trim", TRIM])
    gen = SMOResidualGenerator(load_linear_model(TRIM))
    obs = out["observers"]
    assert [o["reconstructed_inputs"] for o in obs] == [
        ["throttle", "aileron_right", "elevator_right", "gust_alpha", "gust_beta"],
        ["aileron_left", "elevator_left", "rudder", "gust_V", "gust_alpha", "gust_beta"]]
    assert obs[0]["known_inputs"] == ["aileron_left", "elevator_left", "rudder"]
    for o, d, rho in zip(obs, gen.designs, gen.rho):
        for key in ("G_l", "G_n", "P0", "M"):
            assert_allclose(arr(o[key]), getattr(d, key), rtol=1e-9, atol=1e-9 * np.abs(getattr(d, key)).max())
        assert o["canonical"]["p"] == 9 and o["sliding_poles"] == []      # C = I: no sliding motion left
        assert 1.5 * o["rho_bound_alpha1"] == pytest.approx(rho, rel=1e-12)
        assert max(e[0] for e in o["error_poles"]) < 0
    only = run_json(["--trim", TRIM, "--actuators-only"])
    assert [o["canonical"]["q"] for o in only["observers"]] == [3, 3]
    assert only["observers"][1]["reconstructed_inputs"] == ["aileron_left", "elevator_left", "rudder"]


def test_backend_on_the_fly_through_main(capsys):
    assert main(["design", "--method", "smo", "--backend", "builtin", "--airspeed-mps", "25",
                 "--actuators-only", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    lm = load_linear_model(TRIM)
    A = arr(out["observers"][0]["A"])
    # the on-the-fly trim is the committed trim file's (both from the built-in back-end at 25 m/s, 100 m)
    assert_allclose(A, lm.A, rtol=1e-3, atol=1e-3 * np.abs(lm.A).max())
    assert all(o["status"] == "optimal" for o in out["observers"])


def test_unknown_inputs_regions_and_text_output(small_file):
    buf = io.StringIO()
    assert run(parse(["--system", str(small_file), "--unknown-inputs", "d", "--smo-W", "0.5",
                      "--smo-V", "0.1"]), stdout=buf) == 0
    text = buf.getvalue()
    assert "sliding mode observer 1: reconstructs d; known: u" in text
    assert "status optimal" in text and "G_l =" in text and "sliding poles: [" in text
    o = run_json(["--system", str(small_file), "--G-columns", "0", "--modified",
                  "--sliding-region", "strip:-inf,-2", "--error-region", "strip:-30,-1.5",
                  "--error-region", "sector:45"])["observers"][0]
    assert o["method"] == "ch4-modified" and o["reconstructed_inputs"] == ["d"]
    assert o["regions"] == {"sliding": [{"type": "strip", "lower": None, "upper": -2.0}],
                            "error": [{"type": "strip", "lower": -30.0, "upper": -1.5},
                                      {"type": "sector", "half_angle_deg": 45.0}]}
    sl, er = eigs(o["sliding_poles"]), eigs(o["error_poles"])
    assert np.all(sl.real < -2.0 + 1e-6)
    assert np.all((er.real < -1.5 + 1e-6) & (er.real > -30.0 - 1e-6))
    assert np.all(np.abs(er.imag) <= -er.real + 1e-6)                       # 45 deg sector
    assert max(o["lmi_max_eig"].values()) < 0
    # the scalar weights are W = 0.5 I and V = 0.1 I
    d = run_json(["--system", str(small_file), "--unknown-inputs", "d", "--smo-W", "0.5",
                  "--smo-V", "0.1"])["observers"][0]
    assert_allclose(arr(d["W"]), 0.5 * np.eye(3))
    assert_allclose(arr(d["V"]), 0.1 * np.eye(2))


def test_parse_region():
    assert parse_region("x", "strip:-inf,-2") == Strip(-np.inf, -2.0)
    assert parse_region("x", "disc:-3,1.5") == Disc(-3.0, 1.5)
    assert parse_region("x", "Sector:30") == Sector(30.0)
    for bad, msg in (("box:1,2", "expected strip"), ("strip:-1", "expected strip"), ("disc:-1,0", "positive radius"),
                     ("strip:-1,-2", "LO < HI"), ("sector:95", r"\(0, 90\)"), ("disc:a,b", "expected strip")):
        with pytest.raises(UserInputError, match=msg):
            parse_region("--sliding-region", bad)


def _cli_error(capsys, argv, match):
    """The main CLI: exit 2, exactly one line ``error: ...`` matching, no traceback, nothing on stdout."""
    assert main(["design", "--method", "smo", *argv]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), cap.err
    assert "Traceback" not in cap.err and cap.out == ""
    assert re.search(match, lines[0]), lines[0]


def test_bad_input_one_line_errors(capsys, tmp_path, small_file, aircraft_file):
    # existence conditions
    _cli_error(capsys, ["--system", str(write(tmp_path, "rank.json", {
        "A": AC_A.tolist(), "C": AC_C[2:].tolist(), "M": AC_B.tolist()}))], r"rank\(CM\) = 0 < q = 2")
    _cli_error(capsys, ["--system", str(write(tmp_path, "zero.json", {
        "A": [[0.0, 1.0], [-2.0, -3.0]], "C": [[-1.0, 1.0]], "M": [[0.0], [1.0]]}))],
        r"unstable invariant zeros of \(A, M, C\): 1")
    # infeasible LMI: the invariant zero -2.0722 always belongs to the sliding motion
    _cli_error(capsys, ["--system", str(aircraft_file), "--sliding-region", "disc:-100,1"], "infeasible")
    # malformed files and wrong shapes
    _cli_error(capsys, ["--system", str(write(tmp_path, "bad.json", "{not json"))], "is not valid JSON")
    _cli_error(capsys, ["--system", str(write(tmp_path, "list.json", "[1, 2]"))], "must hold one JSON object")
    _cli_error(capsys, ["--system", str(write(tmp_path, "rows.json", {
        "A": AC_A.tolist(), "C": AC_C.tolist(), "M": AC_B[:5].tolist()}))], r"'M' must have 7 rows")
    _cli_error(capsys, ["--system", str(write(tmp_path, "w.json", {
        "A": AC_A.tolist(), "C": AC_C.tolist(), "M": AC_B.tolist(), "W": np.eye(4).tolist()}))],
        r"'W' must be a 7x7 matrix, got shape \(4, 4\)")
    _cli_error(capsys, ["--system", str(write(tmp_path, "v.json", {
        "A": AC_A.tolist(), "C": AC_C.tolist(), "M": AC_B.tolist(), "V": (-np.eye(4)).tolist()}))],
        r"'V' must be positive definite")
    _cli_error(capsys, ["--system", str(write(tmp_path, "both.json", {
        "A": AC_A.tolist(), "C": AC_C.tolist(), "M": AC_B.tolist(), "G": AC_B.tolist()}))], "both 'G' and 'M'")
    _cli_error(capsys, ["--system", str(write(tmp_path, "cols.json", {
        "A": AC_A.tolist(), "C": AC_C[:, :5].tolist(), "M": AC_B.tolist()}))], "C must have 7 columns")
    _cli_error(capsys, ["--system", str(small_file)], r"JSON has no 'G' \(or 'M'\)")
    # options
    _cli_error(capsys, ["--system", str(aircraft_file), "--smo-W", "0.1"], "already gives 'W'")
    _cli_error(capsys, ["--system", str(small_file), "--unknown-inputs", "d", "--smo-V", "-1"],
               "--smo-V: must be a positive number")
    _cli_error(capsys, ["--system", str(small_file), "--unknown-inputs", "d", "--error-region", "strip:-9,-1"],
               "add --modified")
    _cli_error(capsys, ["--system", str(small_file), "--unknown-inputs", "d", "--sliding-region", "round"],
               "--sliding-region: expected strip:LO,HI")
    _cli_error(capsys, ["--trim", TRIM, "--bandwidth-rad-s", "10", "--bode", "x.png"],
               "--bandwidth-rad-s, --bode: UIDFO option")
    assert main(["design", "--trim", TRIM, "--modified"]) == 2             # and the reverse
    assert "sliding mode observer option" in capsys.readouterr().err


def test_help_documents_the_system_format(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["design", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "--method {uidfo,smo,smo-robust}" in out and "--sliding-region SPEC" in out
    for line in SYSTEM_FORMAT.splitlines()[:4]:
        assert line.strip() in out
    assert '"W_coordinates"' in out and '"G" (or "M")' in out
    # the help's example system is a valid SMO design problem
    example = json.loads(SYSTEM_FORMAT.split("Example:", 1)[1])
    d = design_smo(example["A"], example["M"], example["C"], example["B"])
    assert d.status == "optimal" and max(d.lmi_max_eig.values()) < 0


def _design_in_child(_):
    gen = SMOResidualGenerator(load_linear_model(TRIM))
    return [d.status for d in gen.designs]


def test_design_after_fork():
    """A process forked after an SMO design can design again (Clarabel's thread pool, see sliding_mode/lmi.py)."""
    import multiprocessing

    SMOResidualGenerator(load_linear_model(TRIM))          # a 9-state design in this process first
    with multiprocessing.get_context("fork").Pool(1) as pool:
        assert pool.apply_async(_design_in_child, (0,)).get(timeout=60) == ["optimal", "optimal"]
