"""Campaign specs, flight identity, the results file, summaries, and a ~200-flight campaign."""

from __future__ import annotations

import copy
import csv
import json
import math
import os
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import numpy.testing as npt
import pytest

from uav_fdi.campaign.plots import confusion_figure, delays_figure
from uav_fdi.campaign.results import ResultsFile, read_results
from uav_fdi.campaign import runner
from uav_fdi.campaign.runner import plan_tasks, run_campaign
from uav_fdi.campaign.spec import flight_key, load_campaign, parse_campaign
from uav_fdi.campaign.summary import OUTCOMES, campaign_summary, flight_outcome
from uav_fdi.cli import main
from uav_fdi.errors import UserInputError
from uav_fdi.runtime.batch import batch_groups
from uav_fdi.runtime.closed_loop import RECORD_BYTES_PER_STEP
from uav_fdi.runtime.loop import fly
from uav_fdi.runtime.scenario import parse_scenario

ROOT = Path(__file__).resolve().parents[1]
BASE = {"duration_s": 10.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
        "environment": {"turbulence": "light", "sensor_noise": True}}


def _spec(sweep=None, fault_free=None, campaign=None, base=BASE, **top):
    d = {"base": copy.deepcopy(base)}
    if sweep is not None:
        d["sweep"] = sweep
    if fault_free is not None:
        d["fault_free"] = fault_free
    if campaign is not None:
        d["campaign"] = campaign
    d.update(top)
    return d


FAULTS = {"actuator": ["elevator_right", "rudder"], "fault_type": ["hardover", "stuck_at"], "value_deg": [5.0],
          "onset_s": [8.5]}


# ------------------------------------------------------------------ spec


def test_axes_multiply_each_fault_type_only_by_its_own_parameters():
    sweep = {"airspeed_mps": [22.0, 25.0], "seed": {"start": 3, "count": 2},
             "actuator": ["throttle", "rudder"],
             "fault_type": ["stuck_at", "float", "loss_of_effectiveness", "hardover"],
             "value_deg": [2.0, 5.0], "value_pct": [50.0], "effectiveness": [0.0, 0.5], "side": ["max", "min"],
             "onset_s": [8.5]}
    spec = parse_campaign(_spec(sweep, fault_free={"seed": [7]}), source="t.toml")
    # throttle: stuck_at x 1 value_pct + float + 2 effectiveness + 2 sides = 6; rudder: 2 value_deg + 1 + 2 + 2 = 7
    faulted = [f for f in spec.flights if not f.fault_free]
    free = [f for f in spec.flights if f.fault_free]
    assert len(faulted) == (6 + 7) * 2 * 2
    assert len(free) == 2 and {f.doc["seed"] for f in free} == {7}
    assert {f.doc["trim"]["airspeed_mps"] for f in free} == {22.0, 25.0}
    assert len({f.key for f in spec.flights}) == len({f.name for f in spec.flights}) == len(spec.flights)
    assert [f.index for f in spec.flights] == list(range(len(spec.flights)))
    for f in faulted:
        (fault,) = f.doc["fault"]
        assert fault["actuator"] == f.axes["actuator"] and fault["type"] == f.axes["fault_type"]
        assert fault["t_s"] == 8.5 and f.doc["seed"] == f.axes["seed"] in (3, 4)
        assert f.doc["trim"]["airspeed_mps"] == f.axes["airspeed_mps"]
        params = set(fault) - {"actuator", "type", "t_s"}
        expected = {("throttle", "stuck_at"): {"value_pct"}, ("rudder", "stuck_at"): {"value_deg"},
                    ("throttle", "loss_of_effectiveness"): {"effectiveness"},
                    ("rudder", "loss_of_effectiveness"): {"effectiveness"}}.get((fault["actuator"], fault["type"]))
        assert params == (expected if expected is not None else ({"side"} if fault["type"] == "hardover" else set()))
        sc = parse_scenario(f.doc)  # every generated flight is a valid scenario
        assert sc.extensions["fault"][0].actuator == fault["actuator"]
    for f in free:
        assert "fault" not in f.doc and parse_scenario(f.doc).extensions.get("fault", ()) == ()


def test_base_file_scenario_files_and_seed_range(tmp_path):
    (tmp_path / "base.toml").write_text((ROOT / "scenarios" / "turbulence.toml").read_text())
    (tmp_path / "one.toml").write_text(
        'name = "one"\nduration_s = 10.0\nseed = 5\n[trim]\nairspeed_mps = 25.0\naltitude_m = 100.0\n'
        '[[fault]]\nactuator = "rudder"\ntype = "float"\nt_s = 9.0\n')
    (tmp_path / "c.toml").write_text(
        '[campaign]\nname = "mixed"\nscenarios = ["one.toml"]\n'
        '[base]\nfile = "base.toml"\nduration_s = 10.0\n[base.environment]\nturbulence = "light"\n'
        '[sweep]\nseed = { start = 10, count = 3 }\n')
    spec = load_campaign(tmp_path / "c.toml")
    assert [f.name for f in spec.flights] == ["mixed-s10", "mixed-s11", "mixed-s12", "one"]
    gen = spec.flights[0].doc
    # the base file's keys, overridden by [base] (turbulence.toml: moderate, 60 s, noise on)
    assert gen["environment"] == {"turbulence": "light", "sensor_noise": True}
    assert (gen["duration_s"], gen["seed"]) == (10.0, 10)
    one = spec.flights[-1]
    assert one.source == str(tmp_path / "one.toml") and not one.fault_free and one.axes == {"scenario": "one.toml"}


def test_flight_key_and_spec_id_are_what_is_flown_not_how():
    d = {"name": "a", "duration_s": 10, "seed": 1, "trim": {"altitude_m": 100, "airspeed_mps": 25.0}}
    same = {"trim": {"airspeed_mps": 25, "altitude_m": 100.0}, "seed": 1, "duration_s": 10.0, "name": "a"}
    assert flight_key(d) == flight_key(same)  # key order and 25 vs 25.0 do not matter
    assert len(flight_key(d)) == 16
    for path, v in ((("seed",), 2), (("trim", "airspeed_mps"), 25.5), (("name",), "b")):
        other = copy.deepcopy(d)
        t = other
        for k in path[:-1]:
            t = t[k]
        t[path[-1]] = v
        assert flight_key(other) != flight_key(d)
    s1 = parse_campaign(_spec({"seed": [1, 2], "airspeed_mps": [22.0, 25.0]}, campaign={"chunk_size": 3}))
    s2 = parse_campaign(_spec({"airspeed_mps": [22, 25], "seed": [1, 2]}, campaign={"timeseries": False}))
    s3 = parse_campaign(_spec({"seed": [1, 2, 3], "airspeed_mps": [22.0, 25.0]}))
    assert s1.spec_id == s2.spec_id != s3.spec_id
    assert [f.key for f in s1.flights] == [f.key for f in s2.flights]


def test_tasks_chunk_builtin_flights_and_send_jsbsim_alone():
    spec = parse_campaign(_spec({"backend": ["builtin", "jsbsim"], "seed": [1, 2, 3]}))
    tasks = plan_tasks(spec.flights, 2)
    assert sorted(f.key for t in tasks for f in t) == sorted(f.key for f in spec.flights)
    assert [[f.backend for f in t] for t in tasks] == [["builtin", "builtin"], ["builtin"], ["jsbsim"], ["jsbsim"],
                                                       ["jsbsim"]]


def test_tasks_keep_flights_that_batch_together_side_by_side():
    # correction is free per flight within a group; the airspeed and the threshold scale are not
    spec = parse_campaign(_spec({"airspeed_mps": [23.0, 27.0], "threshold_scale": [1.0, 1.2],
                                 "correction": [True, False], "seed": [1, 2]}))
    assert batch_groups([parse_scenario(f.doc) for f in spec.flights[:4]]) != [[0, 1, 2, 3]]  # spec order mixes
    tasks = plan_tasks(spec.flights, 4)
    assert sorted(f.key for t in tasks for f in t) == sorted(f.key for f in spec.flights)
    assert len(tasks) == 4
    for t in tasks:  # each chunk is one vectorised group of fly_batch
        assert batch_groups([parse_scenario(f.doc) for f in t]) == [[0, 1, 2, 3]]
        assert [f.index for f in t] == sorted(f.index for f in t)
    assert [t[0].index for t in tasks] == sorted(t[0].index for t in tasks)


def _sizes(spec, **kw):
    return [len(t) for t in plan_tasks(spec.flights, **kw)]


def test_automatic_chunks_are_one_per_worker_within_the_memory_cap(monkeypatch):
    seeds = parse_campaign(_spec({"seed": {"start": 1, "count": 1000}}))
    assert _sizes(seeds, workers=2) == [500, 500]  # two batches, not ten of 100
    assert _sizes(seeds, workers=3) == [334, 334, 332]
    assert _sizes(seeds, workers=1) == [771, 229]  # 512 MiB hold 771 flights of 10 s
    assert _sizes(seeds, chunk_size=300) == [300, 300, 300, 100]
    steps = 1000  # 10 s at 100 Hz: the cap below holds 2.5 flights
    monkeypatch.setattr(runner, "MAX_AUTO_TASK_BYTES", int(2.5 * steps * RECORD_BYTES_PER_STEP))
    few = parse_campaign(_spec({"seed": [1, 2, 3, 4, 5]}))
    assert _sizes(few, workers=1) == [2, 2, 1]
    for t in plan_tasks(few.flights, workers=1):
        assert len(t) * steps * RECORD_BYTES_PER_STEP <= runner.MAX_AUTO_TASK_BYTES


def test_record_bytes_per_step_is_what_a_flight_records():
    r = fly(parse_scenario({"name": "x", "duration_s": 0.5, "backend": "builtin",
                            "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}), write_log=False)
    per_step = [v for k, v in vars(r).items() if isinstance(v, np.ndarray) and v.ndim == 2]
    assert sum(v.nbytes for v in per_step) == RECORD_BYTES_PER_STEP * len(r.t)


def test_automatic_chunks_keep_lengths_together_and_are_capped_by_the_longest(monkeypatch):
    spec = parse_campaign(_spec({"seed": [1, 2, 3], "duration_s": [8.5, 9.0, 17.0], "backend": ["builtin", "jsbsim"]}))
    tasks = plan_tasks(spec.flights, workers=1)
    lengths = [sorted({f.doc["duration_s"] for f in t}) for t in tasks if t[0].backend == "builtin"]
    assert lengths == [[8.5, 9.0], [17.0]]  # 17 s is more than MAX_PADDING x 8.5 s: its own chunk
    assert sum(len(t) for t in tasks) == len(spec.flights)
    steps = 1700  # with room for two 17 s flights (four of the shortest would fit)
    monkeypatch.setattr(runner, "MAX_AUTO_TASK_BYTES", 2 * steps * RECORD_BYTES_PER_STEP + 1)
    long_ones = [len(t) for t in plan_tasks(spec.flights, workers=1) if t[0].doc["duration_s"] == 17.0
                 and t[0].backend == "builtin"]
    assert long_ones == [2, 1]


def test_pool_workers_get_one_blas_thread_and_the_parent_keeps_its_environment():
    code = textwrap.dedent("""
        import os
        from uav_fdi.campaign.runner import _Pool
        pool = _Pool(1)
        try:
            print(pool.ex.submit(os.getenv, "OPENBLAS_NUM_THREADS").result(), os.environ.get("OPENBLAS_NUM_THREADS"))
        finally:
            pool.close(kill=False)
    """)
    blas = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    env = {k: v for k, v in os.environ.items() if k not in blas}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1", "None"]


BAD = [
    ("unknown-axis", _spec({"airspeed": [25.0]}), r"sweep\.airspeed: unknown axis \(did you mean 'airspeed_mps'\?\)"),
    ("unknown-table", {**_spec({"seed": [1]}), "sweeps": {}}, r"sweeps: unknown table \(did you mean 'sweep'\?\)"),
    ("unknown-campaign-key", _spec({"seed": [1]}, campaign={"chunksize": 2}),
     r"campaign\.chunksize: unknown key \(did you mean 'chunk_size'\?\)"),
    ("empty-axis", _spec({"seed": []}), r"sweep\.seed: empty list: a sweep axis needs at least one value"),
    ("empty-sweep", _spec({}), r"sweep: empty: give at least one axis"),
    ("not-a-list", _spec({"seed": 3}),
     r"sweep\.seed: must be a list of values, got int 3; write e\.g\. `seed = \[3\]`"),
    ("repeated-value", _spec({"seed": [1, 2, 1]}), r"sweep\.seed\[2\]: 1 is listed twice"),
    ("bad-type", _spec({"airspeed_mps": [25.0, "fast"]}), r"sweep\.airspeed_mps\[1\]: must be a finite number"),
    ("bad-choice", _spec({"turbulence": ["light", "moderat"]}),
     r"sweep\.turbulence\[1\]: unknown value 'moderat' \(did you mean 'moderate'\?\)"),
    ("bad-seed-range", _spec({"seed": {"start": 1, "count": 0}}), r"sweep\.seed\.count: must be a positive integer"),
    ("no-base", {"sweep": {"seed": [1]}}, r"base: missing"),
    ("nothing", {"campaign": {"name": "x"}}, r"campaign: nothing to fly"),
    ("fault-without-onset", _spec({"actuator": ["rudder"], "fault_type": ["float"]}),
     r"sweep\.onset_s: missing: a fault sweep needs actuator, fault_type and onset_s"),
    ("value-missing", _spec({"actuator": ["rudder"], "fault_type": ["stuck_at"], "onset_s": [9.0]}),
     r"sweep\.value_deg: missing: fault_type 'stuck_at' on rudder needs it"),
    ("value-unused", _spec({"actuator": ["rudder"], "fault_type": ["float"], "onset_s": [9.0],
                            "effectiveness": [0.5]}),
     r"sweep\.effectiveness: no combination .* uses it.*loss_of_effectiveness"),
    ("onset-before-arming", _spec({"actuator": ["rudder"], "fault_type": ["float"], "onset_s": [5.0]}),
     r"sweep\.onset_s: onset 5 s is not after the diagnosis arms \(arm_after_s = 8 s in .*fdi\.toml\)"),
    ("onset-after-end", _spec({"actuator": ["rudder"], "fault_type": ["float"], "onset_s": [9.0, 30.0]}),
     r"flight \[actuator=rudder, fault_type=float, onset_s=30\.0\]: fault\[0\]\.t_s: onset 30 s is not before the "
     r"end of the flight"),
    ("bad-combination", _spec({"airspeed_mps": [25.0, -3.0]}),
     r"flight \[airspeed_mps=-3\.0\]: trim\.airspeed_mps: must be positive"),
    ("short-fault-free", _spec({"seed": [1]}, base={**BASE, "duration_s": 6.0}),
     r"duration_s: a fault-free flight of 6 s ends before the diagnosis arms"),
    ("fault-free-everywhere", _spec({"seed": [1]}, fault_free={}), r"fault_free: every flight is fault-free already"),
    ("fault-free-unknown-axis", _spec(FAULTS, fault_free={"seeds": [1]}),
     r"fault_free\.seeds: unknown axis \(did you mean 'seed'\?\)"),
    ("chunk-size", _spec({"seed": [1]}, campaign={"chunk_size": 0}),
     r"campaign\.chunk_size: must be a positive integer"),
    ("base-and-fault-sweep",
     _spec(FAULTS, base={**BASE, "fault": [{"actuator": "rudder", "type": "float", "t_s": 9.0}]}),
     r"base\.fault: the base scenario has \[\[fault\]\] sections and \[sweep\] sweeps faults"),
    ("missing-base-file", _spec({"seed": [1]}, base={"file": "nowhere.toml"}),
     r"base scenario nowhere\.toml: file not found"),
]


@pytest.mark.parametrize("doc,pattern", [pytest.param(d, p, id=i) for i, d, p in BAD])
def test_bad_spec_names_field_and_fix(doc, pattern):
    with pytest.raises(UserInputError, match=pattern):
        parse_campaign(doc, source="c.toml")


def test_duplicate_flight_is_refused(tmp_path):
    (tmp_path / "s.toml").write_text('name = "s"\nduration_s = 10.0\n[trim]\nairspeed_mps = 25.0\naltitude_m = 100.0\n')
    with pytest.raises(UserInputError, match=r"campaign\.scenarios: .*s\.toml is the same flight as"):
        parse_campaign({"campaign": {"scenarios": ["s.toml", "s.toml"]}}, source="c.toml", base_dir=tmp_path)


# ----------------------------------------------------------- results file


def test_results_file_is_append_only_and_survives_torn_lines(tmp_path):
    spec = parse_campaign(_spec({"seed": [1, 2, 3]}))
    other = parse_campaign(_spec({"seed": [1, 2]}))
    path = tmp_path / "out" / "results.jsonl"
    rf = ResultsFile(path)
    assert rf.open(spec, resume=False) == {}
    with pytest.raises(UserInputError, match=r"another campaign is writing"):
        ResultsFile(path).open(spec, resume=True)  # locked while the first one writes
    k1, k2, k3 = (f.key for f in spec.flights)
    rf.append({"kind": "flight", "key": k1, "summary": {"x": 1.0}})
    rf.append({"kind": "flight", "key": k2, "summary": {"x": np.float64(0.1) + 0.2}})  # numpy scalars serialise
    rf.close()
    good = path.read_bytes()
    assert good.count(b"\n") == 3 and json.loads(good.splitlines()[0])["spec_id"] == spec.spec_id

    for s, resume, msg in ((spec, False, r"already holds 2 finished flights .*pass --resume"),
                           (other, True, r"written by a different campaign spec .*3 flights.*this spec has 2 flights")):
        with pytest.raises(UserInputError, match=msg):
            ResultsFile(path).open(s, resume=resume)
        assert path.read_bytes() == good  # refused: nothing changed

    torn = b'{"kind":"flight","key":"' + k3.encode() + b'","summ'
    with open(path, "ab") as fh:
        fh.write(torn)
    rf = ResultsFile(path)
    done = rf.open(spec, resume=True)
    assert list(done) == [k1, k2] and done[k2]["summary"]["x"] == 0.1 + 0.2
    assert any(f"incomplete last line ({len(torn)} bytes" in n for n in rf.notes)
    assert path.read_bytes() == good  # the torn tail is cut off, the complete lines are untouched
    rf.append({"kind": "flight", "key": k3, "summary": {}})
    rf.append({"kind": "flight", "key": k1, "summary": {"x": 2.0}})  # a repeat is reported and ignored on reading
    rf.close()
    header, records, notes = read_results(path)
    assert list(records) == [k1, k2, k3] and records[k1]["summary"]["x"] == 1.0
    assert any("repeats flight" in n for n in notes)

    path.write_bytes(good + b"not json\n")
    with pytest.raises(UserInputError, match=r"line 4 is not a campaign record"):
        ResultsFile(path).open(spec, resume=True)


# ------------------------------------------------------------ summaries


def _rec(key, i, actuator, ftype, outcome, delay=0.1, alarms=0, rmse=0.5, duration=12.0, onset=10.0):
    faults = [] if actuator is None else [{"actuator": actuator, "type": ftype, "t_s": onset}]
    s = {"faults": faults, "detected": outcome != "not detected", "duration_s": duration, "aborted": None,
         "isolated": None if outcome in ("not detected", "not isolated") else outcome, "false_alarms": alarms,
         "detection_delay_s": None if outcome == "not detected" else delay, "wall_time_s": 1.0,
         "estimation_rmse_deg": {a: rmse for a in OUTCOMES[:6]},
         "false_alarm_flags": [{"t_s": 9.0, "actuator": "rudder"}] * alarms}
    return {"key": key, "index": i, "arm_after_s": 8.0, "summary": s}


def test_summary_statistics_are_the_defining_formulas():
    recs = [_rec("a", 0, "rudder", "float", "rudder", delay=0.1, rmse=0.3),
            _rec("b", 1, "rudder", "float", "rudder", delay=0.3, rmse=0.4),
            _rec("c", 2, "rudder", "float", "aileron_left", delay=0.2),
            _rec("d", 3, "rudder", "float", "not isolated", delay=-0.05),
            _rec("e", 4, "rudder", "float", "not detected"),
            _rec("f", 5, "throttle", "hardover", "throttle", delay=0.5, rmse=4.0, alarms=1),
            _rec("g", 6, None, None, "not detected", duration=68.0, alarms=0),
            _rec("h", 7, None, None, "not isolated", duration=20.0, alarms=3),
            {"key": "i", "index": 8, "error": "TrimError: too slow"}]
    s = campaign_summary({r["key"]: r for r in recs}, name="t", n_flights=10)
    thr, rud = s["groups"]
    assert (rud["actuator"], rud["fault_type"], rud["flights"]) == ("rudder", "float", 5)
    assert (rud["detected"], rud["isolated_correct"], rud["isolated_wrong"], rud["not_isolated"],
            rud["not_detected"]) == (4, 2, 1, 1, 1)
    assert rud["isolation_accuracy"] == 2 / 5 and rud["detection_rate"] == 4 / 5
    d = np.array([0.1, 0.3, 0.2, -0.05])
    npt.assert_allclose([rud["detection_delay_s"][k] for k in ("median", "p95", "max")],
                        [np.median(d), np.percentile(d, 95), d.max()], rtol=1e-12)
    npt.assert_allclose(rud["estimation_rmse"]["pooled"], math.sqrt((0.3 ** 2 + 0.4 ** 2 + 3 * 0.5 ** 2) / 5))
    assert rud["estimation_rmse"]["unit"] == "deg" and thr["estimation_rmse"]["unit"] == "%"
    npt.assert_allclose(thr["false_alarms_per_hour_before_onset"], 1 / (2.0 / 3600))
    c = s["confusion"]
    assert c["rows"] == ["throttle", "rudder"] and c["columns"] == list(OUTCOMES)
    m = np.array(c["all"])
    assert m.sum() == s["faulted_flights"] == 6
    npt.assert_array_equal(m[1], [0, 0, 1, 0, 0, 2, 1, 1])
    npt.assert_array_equal(np.array(c["by_fault_type"]["float"]) + np.array(c["by_fault_type"]["hardover"]), m)
    ff = s["fault_free"]
    assert (ff["flights"], ff["false_alarms"], ff["flights_with_alarm"], ff["false_isolations"]) == (2, 3, 1, 0)
    npt.assert_allclose(ff["monitored_hours"], (60.0 + 12.0) / 3600)
    npt.assert_allclose(ff["false_alarms_per_hour"], 3 / ((60.0 + 12.0) / 3600))
    assert s["failed"] == 1 and s["failures"][0]["error"] == "TrimError: too slow"
    assert s["all_faults"]["isolated_correct"] == 3 and s["all_faults"]["flights"] == 6
    # order of the records does not matter
    assert campaign_summary(list(reversed(recs)), name="t", n_flights=10) == s
    assert flight_outcome({"faults": []}) is None  # no diagnosis in that flight


# ------------------------------------------------------- real flights


def png_pixels(path) -> tuple[int, int]:
    """Width and height of a PNG file (its IHDR chunk); fails if the file is not a PNG."""
    head = Path(path).read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR", f"{path} is not a PNG"
    return struct.unpack(">II", head[16:24])


def _check_campaign_figures(out, s, records):
    """The two PNGs are the figures drawn from this summary and these records, with their panels and labels."""
    fig = confusion_figure(s)
    panels = [ax for ax in fig.axes if ax.images]
    assert [ax.get_title() for ax in panels] == ["all fault types", "hardover"]
    for ax in panels:
        assert [t.get_text() for t in ax.get_yticklabels()] == s["confusion"]["rows"] == ["elevator_right", "rudder"]
        assert ax.images[0].get_array().shape == (2, len(s["confusion"]["columns"]))
        assert sum(int(t.get_text()) for t in ax.texts) == 4  # the four faulted flights, counted in the cells
    assert fig.texts[0].get_text().startswith("campaign api: isolated actuator")
    assert png_pixels(out / "confusion.png") == tuple(round(v * 100) for v in fig.get_size_inches())
    fig = delays_figure(records)
    (ax,) = fig.axes
    assert ax.get_title() == "hardover" and ax.get_ylabel() == "detection delay (s)"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["elevator\nright", "rudder"]
    points = [ln for ln in ax.lines if ln.get_marker() == "."]
    delays = sorted(r["summary"]["detection_delay_s"] for r in records.values() if r["summary"]["faults"])
    assert sorted(float(y) for ln in points for y in ln.get_ydata()) == pytest.approx(delays)
    assert png_pixels(out / "delays.png") == tuple(round(v * 100) for v in fig.get_size_inches())


def test_campaign_flies_records_logs_and_summarises(tmp_path):
    sweep = {"backend": ["builtin", "jsbsim"], "actuator": ["elevator_right", "rudder"], "fault_type": ["hardover"],
             "onset_s": [8.5]}
    spec = parse_campaign(_spec(sweep, fault_free={}, campaign={"name": "api"}))
    assert [f.backend for f in spec.flights] == ["builtin"] * 2 + ["jsbsim"] * 2 + ["builtin", "jsbsim"]
    run = run_campaign(spec, tmp_path / "c", workers=1, chunk_size=2)
    header, records, notes = read_results(tmp_path / "c" / "results.jsonl")
    assert notes == [] and header["spec_id"] == spec.spec_id and header["n_flights"] == 6
    assert sorted(records) == sorted(f.key for f in spec.flights) and run.flown == 6 and run.resumed_from == 0
    assert all(records[f.key]["summary"]["backend"] == f.backend for f in spec.flights)
    s = run.summary
    assert s == json.loads((tmp_path / "c" / "summary.json").read_text())
    assert s == campaign_summary(records, name="api", spec_id=spec.spec_id, n_flights=6)
    assert (s["faulted_flights"], s["fault_free_flights"], s["failed"]) == (4, 2, 0)
    assert np.array(s["confusion"]["all"]).sum() == 4
    rows = list(csv.DictReader(open(tmp_path / "c" / "summary.csv")))
    assert [(r["actuator"], r["fault_type"], r["flights"]) for r in rows] == [
        ("elevator_right", "hardover", "2"), ("rudder", "hardover", "2"), ("all", "all", "4"),
        ("none", "fault-free", "2")]
    _check_campaign_figures(tmp_path / "c", s, records)
    # each flight's log: time series with units, the scenario document, its summary, the package version
    f0 = spec.flights[0]
    r0 = records[f0.key]
    assert r0["axes"] == f0.axes and r0["name"] == f0.name and r0["arm_after_s"] == 8.0
    with np.load(r0["summary"]["log"]) as z:
        assert json.loads(str(z["scenario"])) == f0.doc
        assert "V (m/s)" in json.loads(str(z["columns"]))["x_true"] and str(z["package_version"])
        assert z["t"].shape == (1000,)
    assert json.loads(Path(r0["summary"]["summary_file"]).read_text())["scenario"] == f0.name
    # a campaign flight is the same flight as one flown alone, on either back-end
    for f in (f0, spec.flights[2]):
        rec, alone = records[f.key]["summary"], fly(parse_scenario(f.doc), write_log=False).summary
        assert alone["backend"] == f.backend
        for k in ("detected", "detection_time_s", "isolated", "isolation_time_s", "false_alarms", "signature"):
            assert rec[k] == alone[k], k
        npt.assert_allclose([rec["estimation_rmse_deg"][a] for a in OUTCOMES[:6]],
                            [alone["estimation_rmse_deg"][a] for a in OUTCOMES[:6]], rtol=1e-9)

    # all done: a resume flies nothing and gives the same summary
    again = run_campaign(spec, tmp_path / "c", resume=True, figures=False)
    assert again.flown == 0 and again.summary == s


@pytest.mark.campaign200
def test_200_flight_campaign(tmp_path, capsys):
    spec_path = ROOT / "scenarios" / "campaigns" / "surfaces-200.toml"
    spec = load_campaign(spec_path)
    assert len(spec.flights) == 200
    rc = main(["campaign", str(spec_path), "--workers", "2", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0, out
    header, records, notes = read_results(tmp_path / "results.jsonl")
    assert notes == [] and sorted(records) == sorted(f.key for f in spec.flights)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert (s["finished"], s["faulted_flights"], s["fault_free_flights"], s["failed"]) == (200, 192, 8, 0)
    assert len(s["groups"]) == 24 and all(g["flights"] == 8 for g in s["groups"])
    m = np.array(s["confusion"]["all"])
    npt.assert_array_equal(m.sum(axis=1), [32] * 6)
    for g in s["groups"]:
        d = g["detection_delay_s"]
        assert g["detected"] + g["not_detected"] == 8
        assert d["n"] == 0 or d["median"] <= d["p95"] <= d["max"]
        assert f"{g['actuator']:<15} {g['fault_type']:<22} {8:>4}" in out  # the printed table
    assert "fault-free: 8 flights" in out and "confusion, all fault types" in out
    print(json.dumps({k: s[k] for k in ("all_faults", "fault_free")}, indent=1))
