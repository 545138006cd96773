"""`uav-fdi campaign`: process pool, interruption (SIGINT, SIGTERM, SIGKILL) and --resume, write failures, Dask
LocalCluster, bad input."""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy.testing as npt
import pytest

from uav_fdi.campaign.spec import load_campaign
from uav_fdi.cli import main

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
SPEC = """
[campaign]
name = "cli"
[base]
duration_s = 10.0
[base.trim]
airspeed_mps = 25.0
altitude_m = 100.0
[base.environment]
turbulence = "light"
sensor_noise = true
[sweep]
seed = [1, 2]
actuator = ["aileron_left", "elevator_right", "rudder"]
fault_type = ["hardover"]
onset_s = [8.5]
[fault_free]
seed = [3, 4]
"""
N = 8
_VOLATILE = ("wall_time_s", "log", "summary_file")


def _strip(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k != "timing"}


def assert_same(a, b, where="summary"):
    """Equal structure and discrete values; floats to 1e-9 (batched built-in flights equal one-by-one flights to
    that tolerance, so a different chunking may move the last digits, never an outcome)."""
    if isinstance(a, dict) and isinstance(b, dict):
        assert sorted(a) == sorted(b), where
        for k in a:
            assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        npt.assert_allclose(a, b, rtol=1e-9, atol=1e-12, err_msg=where)
    else:
        assert a == b, (where, a, b)


def _lines(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_bytes().splitlines()] if path.exists() else []


def _flights(path: Path) -> dict:
    """Per-flight summaries without wall times and log paths; asserts every flight is there exactly once."""
    recs = [r for r in _lines(path) if r["kind"] == "flight"]
    counts = Counter(r["key"] for r in recs)
    assert set(counts.values()) == {1}, counts
    return {r["key"]: {k: v for k, v in r["summary"].items() if k not in _VOLATILE} for r in recs}


def _run(*args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["campaign", *map(str, args)])
    return rc, out.getvalue(), err.getvalue()


def _start(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "uav_fdi.cli", "campaign", *map(str, args)], cwd=ROOT, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _wait_for_flights(path: Path, n: int, proc, timeout=180.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if sum(r["kind"] == "flight" for r in _lines(path)) >= n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError(f"fewer than {n} flights after {timeout} s")


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("spec") / "cli.toml"
    p.write_text(SPEC)
    return p


@pytest.fixture(scope="module")
def reference(spec_file, tmp_path_factory):
    """An uninterrupted run on the process pool (2 workers, automatic chunks)."""
    out = tmp_path_factory.mktemp("reference")
    rc, stdout, stderr = _run(spec_file, "--out", out, "--workers", 2, "--no-timeseries")
    assert rc == 0, stderr
    return {"out": out, "stdout": stdout, "summary": _strip(json.loads((out / "summary.json").read_text())),
            "flights": _flights(out / "results.jsonl")}


def test_pool_run_prints_summary_and_records_every_flight(reference, spec_file):
    spec = load_campaign(spec_file)
    assert set(reference["flights"]) == {f.key for f in spec.flights} and len(spec.flights) == N
    s = reference["summary"]
    assert (s["finished"], s["faulted_flights"], s["fault_free_flights"], s["failed"]) == (N, 6, 2, 0)
    out = reference["stdout"]
    assert "confusion, all fault types" in out and "fault-free: 2 flights" in out
    assert re.search(r"this run: 8 flights in [\d.]+ s \([\d.]+ flights/min, 2 workers", out)
    assert not list(reference["out"].glob("flights/*.npz"))  # --no-timeseries


def test_sigint_then_resume_gives_the_uninterrupted_result(reference, spec_file, tmp_path):
    results = tmp_path / "results.jsonl"
    p = _start(spec_file, "--out", tmp_path, "--workers", 2, "--chunk-size", 1, "--no-timeseries")
    _wait_for_flights(results, 2, p)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert re.search(rf"interrupted: \d of {N} flights are saved in .*results\.jsonl; run the same command with "
                     r"--resume", err)
    assert re.search(rf"\d/{N} \[\d\d:\d\d<[\d:?]+, +[\d.?]+(s/flight|flight/s)\]", err)  # done/total, ETA, rate
    assert "Traceback" not in err
    done = len(_flights(results))
    assert 2 <= done < N  # stopped part-way, and what finished was recorded
    rc, out, err = _run(spec_file, "--out", tmp_path, "--workers", 2, "--chunk-size", 3, "--resume",
                        "--no-timeseries")
    assert rc == 0, err
    assert f"{done} already done" in out
    assert_same(_flights(results), reference["flights"], "flights")
    assert_same(_strip(json.loads((tmp_path / "summary.json").read_text())), reference["summary"])


def test_sigkill_torn_line_then_resume_gives_the_uninterrupted_result(reference, spec_file, tmp_path):
    results = tmp_path / "results.jsonl"
    p = _start(spec_file, "--out", tmp_path, "--workers", 2, "--chunk-size", 1, start_new_session=True)
    _wait_for_flights(results, 2, p)
    os.killpg(p.pid, signal.SIGKILL)  # the campaign, its fork server and its workers
    p.communicate(timeout=30)
    assert p.returncode == -signal.SIGKILL
    before = _flights(results)
    assert len(before) < N
    pending = next(k for k in reference["flights"] if k not in before)
    with open(results, "ab") as fh:  # what a write cut short by a crash leaves
        fh.write(b'{"kind":"flight","key":"' + pending.encode() + b'","index":3,"summary":{"scen')
    rc, out, err = _run(spec_file, "--out", tmp_path, "--workers", 2, "--resume")
    assert rc == 0, err
    assert re.search(r"results\.jsonl: ignored an incomplete last line \(\d+ bytes", err)
    assert_same(_flights(results), reference["flights"], "flights")
    assert_same(_strip(json.loads((tmp_path / "summary.json").read_text())), reference["summary"])
    # every flight's results line names its log (those flown before the kill too); a log cut short by the
    # kill belongs to no line
    names = {f.key: f.name for f in load_campaign(spec_file).flights}
    for r in _lines(results)[1:]:
        s = r["summary"]
        assert Path(s["log"]).parent == tmp_path / "flights" and Path(s["log"]).stat().st_size > 10_000
        assert json.loads(Path(s["summary_file"]).read_text())["scenario"] == names[r["key"]]


def test_dask_local_cluster_equals_process_pool(reference, spec_file, tmp_path):
    rc, out, err = _run(spec_file, "--out", tmp_path, "--scheduler", "local", "--workers", 2, "--chunk-size", 3,
                        "--no-timeseries")
    assert rc == 0, err
    assert_same(_flights(tmp_path / "results.jsonl"), reference["flights"], "flights")
    assert_same(_strip(json.loads((tmp_path / "summary.json").read_text())), reference["summary"])


BAD_SPECS = [
    ("unknown-axis", SPEC.replace("seed = [1, 2]", "seeds = [1, 2]"),
     r"sweep\.seeds: unknown axis \(did you mean 'seed'\?\)"),
    ("empty-axis", SPEC.replace("seed = [1, 2]", "seed = []"), r"sweep\.seed: empty list"),
    ("empty-sweep", "[base]\nduration_s = 10.0\n[base.trim]\nairspeed_mps = 25.0\naltitude_m = 100.0\n[sweep]\n",
     r"sweep: empty: give at least one axis"),
    ("bad-toml", SPEC.replace("[sweep]", "[sweep"), r"campaign .*: not valid TOML"),
    ("changed-spec", SPEC.replace("seed = [1, 2]", "seed = [1, 2, 5]"),
     r"--out: .*results\.jsonl was written by a different campaign spec \('cli', 8 flights"),
]


@pytest.fixture()
def finished(reference, tmp_path):
    """A campaign folder holding the reference results (copied)."""
    out = tmp_path / "done"
    out.mkdir()
    shutil.copy(reference["out"] / "results.jsonl", out / "results.jsonl")
    return out, (out / "results.jsonl").read_bytes()


@pytest.mark.parametrize("text,pattern", [pytest.param(t, p, id=i) for i, t, p in BAD_SPECS])
def test_bad_spec_exit_2_and_results_kept(text, pattern, finished, tmp_path):
    out, before = finished
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    rc, stdout, err = _run(bad, "--out", out, "--resume", "--workers", 1)
    assert rc == 2
    assert re.fullmatch(r"error: [^\n]+\n", err) and re.search(pattern, err), err
    assert (out / "results.jsonl").read_bytes() == before


def test_bad_output_folder_and_options_exit_2(spec_file, finished, tmp_path):
    out, before = finished
    afile = tmp_path / "a-file"
    afile.write_text("x")
    for args, pattern in (
            (["--out", afile], r"--out: .*a-file is a file, not a folder"),
            (["--out", afile / "sub"], r"--out: .*a-file/sub lies under .*a-file, which is a file, not a folder"),
            (["--out", out], r"--out: .*results\.jsonl already holds 8 finished flights of campaign 'cli'; pass "
                             r"--resume"),
            (["--out", out, "--workers", "0"], r"--workers: expected a positive integer, got '0'"),
            (["--out", out, "--chunk-size", "x"], r"--chunk-size: expected a positive integer")):
        rc, stdout, err = _run(spec_file, *args)
        assert rc == 2 and re.search(pattern, err), (args, err)
        assert (out / "results.jsonl").read_bytes() == before


def test_cli_subprocess_error_is_one_line_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(SPEC.replace("onset_s = [8.5]", "onset_s = [5.0]"))
    p = subprocess.run([sys.executable, "-m", "uav_fdi.cli", "campaign", str(bad), "--out", str(tmp_path / "o")],
                       cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert re.fullmatch(r"error: campaign .*bad\.toml: sweep\.onset_s: onset 5 s is not after the diagnosis arms "
                        r"\(arm_after_s = 8 s in .*fdi\.toml\), so the fault could not be detected; give onsets later "
                        r"than 8 s\n", p.stderr), p.stderr
    assert not (tmp_path / "o").exists()  # validated before anything is written


# ---- write failures and SIGTERM ------------------------------------------------------------------------------------
def _file_size_limit(nbytes):
    def set_limit():  # in the child: what a full disk does to every write, without filling one
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, resource.RLIM_INFINITY))
    return set_limit


@pytest.mark.parametrize("limit, timeseries", [(10_000, False), (200 * 1024, True), (25_000, False)],
                         ids=["results-row", "flight-log", "summary-files"])
def test_write_failure_exit_2_then_resume_completes_in_place(reference, spec_file, tmp_path, limit, timeseries):
    """Under a file-size limit the run stops with exit 2 and one line; what finished is intact, and --resume after
    the limit is lifted completes the run in the same folder to the uninterrupted summary, every flight once."""
    ts = [] if timeseries else ["--no-timeseries"]
    env = {**ENV, "UAV_FDI_CACHE_DIR": "none"}  # the design cache's own writes would warn under the limit
    p = subprocess.run([sys.executable, "-m", "uav_fdi.cli", "campaign", str(spec_file), "--out", str(tmp_path),
                        "--workers", "2", "--chunk-size", "1", *ts], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=300, preexec_fn=_file_size_limit(limit))
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1, p.stderr
    assert re.search(r"\d of 8 flights are saved in .*results\.jsonl: free space, raise the file-size limit or fix the "
                     r"permissions, then run the same command with --resume", errors[0]), errors[0]
    results = tmp_path / "results.jsonl"
    kept = results.read_bytes().splitlines(keepends=True)
    kept = kept if not kept or kept[-1].endswith(b"\n") else kept[:-1]  # a torn last row is no flight's
    before = Counter(r["key"] for r in map(json.loads, kept) if r["kind"] == "flight")
    assert set(before.values()) <= {1} and set(before) <= set(reference["flights"])
    rc, out, err = _run(spec_file, "--out", tmp_path, "--workers", 2, "--resume", *ts)
    assert rc == 0, err
    assert results.read_bytes().startswith(b"".join(kept))  # everything finished stayed as it was
    assert_same(_flights(results), reference["flights"], "flights")
    assert_same(_strip(json.loads((tmp_path / "summary.json").read_text())), reference["summary"])


def test_sigterm_is_an_interruption_then_resume_gives_the_uninterrupted_result(reference, spec_file, tmp_path):
    results = tmp_path / "results.jsonl"
    p = _start(spec_file, "--out", tmp_path, "--workers", 2, "--chunk-size", 1, "--no-timeseries",
               start_new_session=True)
    _wait_for_flights(results, 2, p)
    os.killpg(p.pid, signal.SIGTERM)  # the campaign, its fork server and its workers, as a service manager does
    _, err = p.communicate(timeout=60)
    assert p.returncode == 128 + signal.SIGTERM, err
    assert re.search(rf"interrupted: \d of {N} flights are saved in .*results\.jsonl; run the same command with "
                     r"--resume", err), err
    assert "Traceback" not in err and "a task failed" not in err
    done = len(_flights(results))
    assert 2 <= done < N
    rc, out, err = _run(spec_file, "--out", tmp_path, "--workers", 2, "--resume", "--no-timeseries")
    assert rc == 0, err
    assert f"{done} already done" in out
    assert_same(_flights(results), reference["flights"], "flights")
    assert_same(_strip(json.loads((tmp_path / "summary.json").read_text())), reference["summary"])
