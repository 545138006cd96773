"""uav-fdi alfa on the shipped excerpt: detection, isolation, no logged outputs, bad input, model files.

Everything here runs on the excerpt shipped in tests/data/alfa-excerpt (four flights). The shipped
model (aircraft/carbonz-t28/model.json) was identified from the full logs of the 31 ALFA flights of
the project's data folder, these three included, and its thresholds from their fault-free data (the 10
fault-free flights and the failure flights before their onsets);
the leave-one-out figures are in docs/alfa.md (benchmarks/alfa_eval.py, given that folder).
"""

import json
import shutil

import numpy as np
import pytest

from uav_fdi.aircraft.params import load_aircraft
from uav_fdi.alfa.command import identify_commands
from uav_fdi.alfa.identify import identify_response, least_squares, loo_least_squares, model_path
from uav_fdi.alfa.evaluate import FALSE_ALARM_P, THRUST_STAT, calibrate, extreme_value_threshold, stat_names
from uav_fdi.alfa.model import build, detector_from_file
from uav_fdi.alfa.reader import excerpt_dir, find_flights, read_flight
from uav_fdi.cli import main
from uav_fdi.errors import UserInputError

RUDDER = "carbonZ_2018-09-11-15-06-34_1_rudder_right_failure"
BOTH = "carbonZ_2018-09-11-17-27-13_2_both_ailerons_failure"
CLEAN = "carbonZ_2018-09-11-14-16-55_no_failure"
ENGINE = "carbonZ_2018-07-18-16-22-01_engine_failure_with_emr_traj"


def _run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def stripped(tmp_path_factory):
    """The excerpt without any logged output (rc-out, vfr_hud)."""
    root = tmp_path_factory.mktemp("alfa") / "excerpt"
    shutil.copytree(excerpt_dir(), root)
    for p in list(root.rglob("*rc-out.csv.gz")) + list(root.rglob("*vfr_hud.csv.gz")):
        p.unlink()
    assert not list(root.rglob("*rc-out*")) and not list(root.rglob("*vfr_hud*"))
    return root


@pytest.fixture(scope="module")
def payload(stripped):
    from uav_fdi.cli.alfa import run

    _, payload = run(stripped, figures=False)
    return {f["flight"]: f for f in payload["flights"]}, payload["summary"]


def test_rudder_detected_and_isolated_without_outputs(payload):
    flights, _ = payload
    f = flights[RUDDER]
    assert f["failure"] == "rudder_right" and f["detected"]
    assert 0.0 <= f["detection_delay_s"] <= 1.5 and f["false_alarms"] == 0
    assert f["isolated"] == "rudder" and f["candidates"][0] == "rudder"


def test_engine_cut_detected_and_isolated_without_outputs(payload):
    """The motor cut off: detected by the thrust-loss CUSUM (energy deficit) and named the throttle, with the
    logged throttle output (vfr_hud, rc-out) removed."""
    flights, _ = payload
    f = flights[ENGINE]
    assert f["failure"] == "engine" and f["detected"]
    assert 0.0 <= f["detection_delay_s"] <= 5.0
    assert f["detecting_channel"] == THRUST_STAT
    assert f["isolated"] == "throttle" and f["candidates"] == ["throttle"]


def test_both_ailerons_never_a_wrong_side(payload):
    """Both ailerons stuck: detected; the side is not guessed (the pair named, or both ailerons as candidates)."""
    flights, _ = payload
    f = flights[BOTH]
    assert f["detected"] and f["false_alarms"] == 0
    assert f["isolated"] in (None, "aileron_left+aileron_right")
    if f["isolated"] is None:  # not named: both sides are the candidates
        assert {"aileron_left", "aileron_right"} <= set(f["candidates"])
    else:  # named as the pair, and no single side among the candidates
        assert f["candidates"] == ["aileron_left+aileron_right"]


def test_fault_free_flight_and_schema(payload):
    flights, summary = payload
    f = flights[CLEAN]
    assert f["failure"] is None and f["false_alarms"] == 0 and not f["detected"] and f["isolated"] is None
    keys = {"flight", "failure", "onset_s", "detected", "detection_time_s", "detection_delay_s", "isolated",
            "candidates", "false_alarms"}
    assert all(keys <= set(v) for v in flights.values())
    assert summary["per_type"]["rudder"]["isolation_accuracy"] == 1.0
    # the summary counts what the flights report: detections, false alarms, delays
    fail = [v for v in flights.values() if v["failure"] is not None]
    assert summary["per_type"]["all failures"]["detected"] == sum(v["detected"] for v in fail) == 3
    assert summary["per_type"]["all"]["false_alarms"] == sum(v["false_alarms"] for v in flights.values())
    delays = [v["detection_delay_s"] for v in fail if v["detected"]]
    assert summary["per_type"]["all failures"]["delay_max_s"] == pytest.approx(max(delays), abs=1e-3)


def test_cli_json_and_figures(stripped, tmp_path, capsys):
    code, out, err = _run(["alfa", str(stripped / CLEAN), "--json", "--out", str(tmp_path / "o")], capsys)
    assert code == 0, err
    doc = json.loads(out)
    assert set(doc) == {"flights", "summary"} and doc["flights"][0]["flight"] == CLEAN
    assert (tmp_path / "o" / f"{CLEAN}.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "o" / "alfa.json").read_text()) == doc


def test_flight_figure_draws_the_flight(stripped):
    """The figure by its content: five panels and the airspeed axis, the statistics over their thresholds as drawn,
    the onset and every alarm marked, the verdict in the title."""
    from uav_fdi.alfa.evaluate import evaluate_flight
    from uav_fdi.alfa.figures import draw_flight

    (path,) = [f for f in find_flights(stripped) if f.name == RUDDER]
    res = evaluate_flight(read_flight(path, outputs=False), detector_from_file())
    fig = draw_flight(res)
    axes = fig.axes
    assert len(axes) == 6  # five panels and the airspeed's twin axis
    assert [a.get_ylabel() for a in axes[:3]] == ["deg", "body rates deg/s", "intended command\n(predicted, normalised)"]
    assert axes[4].get_xlabel() == "time from record start, s"
    t = res.series["t_s"]
    stats = [ln for ln in axes[4].lines if len(ln.get_xdata()) == len(t)]
    assert [ln.get_label() for ln in stats] == list(stat_names())
    np.testing.assert_allclose(stats[0].get_ydata(), res.series["W"][:, 0] / res.series["thresholds"][0])
    marks = [ln for ln in axes[4].lines if len(ln.get_xdata()) == 2 and ln.get_xdata()[0] == ln.get_xdata()[1]]
    xs = sorted(float(ln.get_xdata()[0]) for ln in marks if ln.get_color() in ("r", "m"))
    assert xs == pytest.approx(sorted([res.onset_s, *res.alarm_times_s]))
    title = fig.texts[0].get_text()
    assert title.startswith(RUDDER) and "truth: rudder_right" in title and f"isolated: {res.isolated}" in title


def _one_line_error(code, err, *words):
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: alfa: ") and "Traceback" not in err
    for w in words:
        assert w in lines[0]


def test_bad_input(tmp_path, capsys):
    code, _, err = _run(["alfa", str(tmp_path / "missing")], capsys)
    _one_line_error(code, err, "is not a folder")
    code, _, err = _run(["alfa", str(tmp_path)], capsys)
    _one_line_error(code, err, "no ALFA sequence")
    dst = tmp_path / CLEAN
    shutil.copytree(excerpt_dir() / CLEAN, dst)
    (dst / f"{CLEAN}-mavros-nav_info-roll.csv.gz").unlink()
    code, _, err = _run(["alfa", str(tmp_path)], capsys)
    _one_line_error(code, err, f"{CLEAN}-mavros-nav_info-roll.csv", "missing")
    shutil.copy(excerpt_dir() / CLEAN / f"{CLEAN}-mavros-nav_info-roll.csv.gz", dst)
    bad = dst / f"{CLEAN}-mavros-global_position-rel_alt.csv.gz"
    bad.unlink()
    (dst / f"{CLEAN}-mavros-global_position-rel_alt.csv").write_text("%time,field.data\n1536675000000000000,1.0\nxx,2\n")
    code, _, err = _run(["alfa", str(tmp_path), "--json"], capsys)
    _one_line_error(code, err, "rel_alt.csv line 3", "corrupt")
    out_file = tmp_path / "file"
    out_file.write_text("keep")
    code, _, err = _run(["alfa", str(excerpt_dir() / CLEAN), "--out", str(out_file)], capsys)
    assert code == 2 and out_file.read_text() == "keep"


def test_model_file_and_aircraft_listing(tmp_path):
    assert model_path().is_file()
    det = detector_from_file()
    assert det.thresholds.shape == (len(stat_names()),) and np.all(det.thresholds > 0) and len(det.flights) == 10
    assert load_aircraft("aerosonde").name  # the existing aircraft still loads
    with pytest.raises(UserInputError, match="aircraft.toml does not exist"):
        load_aircraft("carbonz-t28")  # a model folder, not a simulated aircraft: a clear error
    bad = tmp_path / "m.json"
    bad.write_text("{")
    with pytest.raises(UserInputError, match="not valid JSON"):
        detector_from_file(bad)


def test_extreme_value_threshold_is_the_gumbel_quantile():
    """Fitted to many Gumbel maxima the threshold is the true quantile; an unseen flight passes the threshold
    fitted to ten others in about p of the cases."""
    rng = np.random.default_rng(3)
    mu, beta = np.array([2.0, 5.0]), np.array([0.3, 1.0])
    peaks = rng.gumbel(mu, beta, size=(20000, 2))
    truth = mu - beta * np.log(-np.log(1.0 - FALSE_ALARM_P))
    np.testing.assert_allclose(extreme_value_threshold(peaks), truth, rtol=0.02)
    few = peaks[:10]
    assert np.all(extreme_value_threshold(few, p=0.001) > extreme_value_threshold(few))  # rarer: higher
    # an unseen flight passes the threshold of the other flights in about p of the cases
    passed = [extreme_value_threshold(peaks[k:k + 10])[0] < peaks[k + 10, 0] for k in range(0, 19000, 11)]
    assert np.mean(passed) < 4 * FALSE_ALARM_P


def test_thresholds_need_three_fault_free_flights():
    recs = [read_flight(f) for f in find_flights(excerpt_dir())]  # one fault-free flight in the excerpt
    with pytest.raises(UserInputError, match="at least 3 fault-free flights, got 1"):
        build(recs)
    with pytest.raises(UserInputError, match="at least 3 fault-free flights"):
        calibrate(None, None, [r for r in recs if r.failure is None])
    clean = [r for r in recs if r.failure is None] * 3
    with pytest.raises(ValueError, match="has no failure onset"):  # pre-onset segments come from failure flights
        calibrate(None, None, clean, clean[:1])


def test_identification_on_excerpt():
    recs = [read_flight(f) for f in find_flights(excerpt_dir())]
    cmd = identify_commands(recs)
    assert set(cmd.sigma) == {"throttle", "aileron", "elevator", "rudder"}
    # held-out (leave one of the four flights out) error of the roll and yaw laws, normalised PWM
    assert 0 < cmd.sigma["aileron"] < 0.05 and 0 < cmd.sigma["rudder"] < 0.05
    assert np.isfinite(cmd.sigma["throttle"])  # 4 flights are too few for the throttle law (5.2 here)
    resp = identify_response(recs)
    assert resp.K.shape == (8, 5) and np.all(resp.sigma > 0)
    # the logged rudder hard-over separates the rudder column from the aileron one: yaw rate per rudder > 0
    assert resp.K[2, 4] > 0


def test_loo_least_squares_matches_lstsq():
    rng = np.random.default_rng(0)
    Z = rng.normal(size=(60, 3))
    Y = Z @ np.array([[1.0], [-2.0], [0.5]]) + 0.01 * rng.normal(size=(60, 1))
    theta, res = loo_least_squares([(Z[:20], Y[:20]), (Z[20:], Y[20:])])
    np.testing.assert_allclose(theta, least_squares(Z, Y)[0], atol=1e-9)
    th2 = np.linalg.lstsq(Z[:20], Y[:20], rcond=None)[0]
    np.testing.assert_allclose(res[1], Y[20:] - Z[20:] @ th2, atol=1e-9)

