"""``uav-fdi reproduce`` and the closed-loop PUMA560 targets of the robot paper.

Targets (notes ``uidfo-and-robot-observers.md`` §5.2): no false alarm under the bound on the
robot; NSOSM equal to SOSM bit for bit when sliding is never broken (phi1); NSOSM error below
the NN's on phi2.  The closed loop runs here shortened (fault at 1 s, 6 s, dt = 1e-3 s) so the
test stays in seconds; ``uav-fdi reproduce puma560-nsosm`` runs the paper's 1e-4 s, 20 s.
"""

import json

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from uav_fdi.cli import main
from uav_fdi.reproduce.puma560_nsosm import OBSERVERS, Settings, metrics, simulate
from uav_fdi.reproduce.registry import REGISTRY, Reproduction, register

SHORT = Settings(dt_s=1e-3, t_end_s=6.0, t_fault_s=1.0, converged_after_s=3.0, record_every=1)


@pytest.fixture(scope="module")
def run():
    return simulate([None, "phi1", "phi2"], SHORT)


def test_no_false_alarm_under_the_bound(run):
    m = metrics(run, 0)
    assert np.all(np.array(m["max_abs_eta_rad_s2"]) <= np.array(SHORT.eta_bar))     # assumption (4) holds
    assert m["detection_time_s"] is None
    assert np.all(np.abs(run.residual[:, 0]) <= run.threshold)


def test_faults_are_detected_after_they_occur(run):
    for case in (1, 2):
        t = run.detection_time_s[case]
        assert SHORT.t_fault_s <= t < SHORT.t_fault_s + 1.5


def test_nsosm_equals_sosm_bit_for_bit_on_phi1(run):
    assert max(metrics(run, 1)["max_rate_rad_s3"]) < 2.93   # phi1 stays within the SOSM's admissible rate here
    assert not run.nsosm_switched[1]
    assert_array_equal(run.estimate["nsosm"][:, 1], run.estimate["sosm"][:, 1])
    assert not np.array_equal(run.estimate["nn"][:, 1], run.estimate["sosm"][:, 1])


def test_nsosm_beats_nn_on_phi2(run):
    m = metrics(run, 2)
    assert run.nsosm_switched[2]
    assert max(m["max_rate_rad_s3"]) > 2.93                 # phi2 exceeds the bound
    for j in m["joints"]:
        assert j["rms_error"]["nsosm"] < j["rms_error"]["nn"], j


def test_registry_lists_every_reproduction(capsys):
    assert {"uav-paper-figures", "tan-thesis-smo", "puma560-nsosm"} <= set(REGISTRY)
    assert main(["reproduce", "--list"]) == 0
    out = capsys.readouterr().out
    for name, rep in REGISTRY.items():
        assert name in out and rep.how in out
    assert "uav-fdi demo" in out
    with pytest.raises(ValueError, match="already registered"):
        register(Reproduction("puma560-nsosm", "again", "nothing"))


def test_non_runnable_entry_says_how(capsys):
    assert main(["reproduce", "uav-paper-figures"]) == 0
    assert "uav-fdi demo" in capsys.readouterr().out


@pytest.mark.parametrize("argv,field", [
    (["--dt-s", "0"], "--dt-s"), (["--dt-s", "0.5"], "--dt-s"), (["--t-end-s", "12"], "--t-end-s"),
    (["--fault", "phi3"], "--fault")])
def test_bad_input_is_one_line_exit_2(capsys, tmp_path, argv, field):
    assert main(["reproduce", "puma560-nsosm", "--out-dir", str(tmp_path)] + argv) == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err
    assert [ln for ln in err.splitlines() if ln.startswith("error:")]


def test_out_dir_that_is_a_file_is_refused(capsys, tmp_path):
    f = tmp_path / "file"
    f.write_text("keep")
    assert main(["reproduce", "puma560-nsosm", "--out-dir", str(f)]) == 2
    assert "--out-dir" in capsys.readouterr().err and f.read_text() == "keep"


def test_json_contract_and_figures(capsys, tmp_path):
    assert main(["reproduce", "puma560-nsosm", "--fault", "phi2", "--json", "--dt-s", "0.005", "--t-end-s", "15.5",
                 "--out-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    d = json.loads(out)
    assert d["fault"] == "phi2" and d["detection_time_s"] >= 10.0
    assert [j["joint"] for j in d["joints"]] == [1, 2, 3]
    for j in d["joints"]:
        assert set(j["rms_error"]) == set(OBSERVERS) == set(j["peak_error"])
        assert all(np.isfinite(v) and v >= 0 for v in j["rms_error"].values())
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        f"phi2-{k}.png" for k in ("joints", "estimates", "errors", "detection"))
