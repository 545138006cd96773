"""Property-based fuzzing of every input surface: hostile values from each surface's own schema.

Surfaces: the numeric CLI options (found by walking the argparse parser, ranges from the modules'
bounds), scenario keys, campaign spec keys, aircraft file keys (every numeric leaf of the committed
``aircraft.toml``), ``fdi.toml`` keys (every leaf of its ``[observers]``, ``[logic]``, ``[table]``),
the ``--system`` JSON and telemetry bytes.  Only values that must fail validation are generated, so
no flight is flown; each example asserts exit code 2, exactly one ``error:`` line (no traceback, no
warning before it), that no file in the working folder was created, changed or removed, and that it
ended within :data:`HANG_S` seconds (no hang: an alarm fails the example).

Seeded (``derandomize``) and bounded in CI: ``UAV_FDI_FUZZ_EXAMPLES=N`` runs N random examples per
surface instead.  Each test prints its case count (``pytest -s``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import signal
import tempfile
import tomllib
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hostile import ROOT, SCENARIO, cli, copy_aircraft, dumps_toml, error_line, snapshot
from uav_fdi.aircraft.params import _LIMITS, _MAX_MAGNITUDE
from uav_fdi.campaign.spec import MAX_FLIGHTS
from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.cli import build_parser
from uav_fdi.diagnosis.config import ESTIMATORS, THROTTLE_CHANNELS
from uav_fdi.runtime.faults import FAULT_TYPES, MAX_DRIFT_RATE_PER_S
from uav_fdi.runtime.scenario import (BACKENDS, BIAS_LIMITS, MAX_BANK_DEG, MAX_RATE_HZ, MAX_STEPS, MIN_RATE_HZ,
                                      SCHEDULES, TURBULENCE_LEVELS)
from uav_fdi.validation import MAX_AIRSPEED_MPS, MAX_ALTITUDE_M, MAX_FLIGHT_NAME_LEN, MAX_NAME_LEN

_N = int(os.environ.get("UAV_FDI_FUZZ_EXAMPLES", "0"))


def fuzz(n):
    return settings(max_examples=_N or n, deadline=None, derandomize=not _N, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])


COUNTS: Counter = Counter()
INF = math.inf


# ---- hostile values from a schema ----------------------------------------------------------------------------------
def _outside(lo, hi, lo_open=False, hi_open=False):
    """Beyond a closed bound by more than 1e-8 relative (readers allow rounding), or on or beyond an open one."""
    def tol(e):
        return 1e-8 * max(1.0, abs(e))

    def bad(v):
        low = lo is not None and (v <= lo if lo_open else v < lo - tol(lo))
        high = hi is not None and (v >= hi if hi_open else v > hi + tol(hi))
        return low or high
    return bad


def hostile_numbers(lo=None, hi=None, lo_open=False, hi_open=False, integer=False):
    """Python numbers that a field with this range must refuse (out of range, non-finite, bool, huge)."""
    bad = _outside(lo, hi, lo_open, hi_open)
    edges = [v for v in (lo, hi) if v is not None and math.isfinite(v)]
    # just beyond the edges (1e-6 relative: the readers allow rounding of 1e-9, e.g. a rate equal to the loop rate)
    near = [e + d for e in edges for d in (-1e-6 * max(1, abs(e)), 1e-6 * max(1, abs(e)), -1.0, 1.0)]
    out = [st.sampled_from([math.nan, INF, -INF, True, False]),
           st.floats(allow_nan=False, allow_infinity=False).filter(bad),
           st.sampled_from([v for v in near + [1e300, -1e300, 1e-300, -1e-300, 0.0] if bad(v)] or [math.nan])]
    ints = st.integers(-2 ** 63, 2 ** 63 - 1).filter(bad)
    out.append(ints)
    if integer:
        out.append(st.floats(allow_nan=False, allow_infinity=False).filter(lambda v: v != int(v) if math.isfinite(v)
                                                                           else True))
    return st.one_of(out)


def hostile_types(kind="number", lists=True):
    """Values of the wrong type for a field (strings, lists, tables, booleans where a number is due)."""
    vals = [st.text(max_size=12), st.just({"x": 1})] + ([st.lists(st.integers(-3, 3), max_size=3)] if lists else [])
    if kind != "bool":
        vals.append(st.booleans())
    else:
        vals.append(st.integers(-5, 5))
    return st.one_of(vals)


def hostile_names(max_len, file_name=False):
    """Names a field must refuse; ``file_name``: the name is used as a file or folder name as it is."""
    bad_chars = st.text(alphabet="/\\\x00\n\t", min_size=1, max_size=3)
    fixed = ["", " ", "  \t", "../x", "a/b", "x" * (max_len + 1), "\x00"] + ([".", "..", ".hidden", "-x", "a b"]
                                                                          if file_name else [])
    return st.one_of(st.sampled_from(fixed),
                     st.builds(lambda a, b, c: a + b + c, st.text("abc", max_size=3), bad_chars,
                               st.text("abc", max_size=3)),
                     st.integers(), st.booleans())


def hostile_option_text(lo, hi, lo_open=False, hi_open=False, integer=False):
    """Command-line text a numeric option with this range must refuse."""
    # (not Unicode digits: Python reads "\u0663" as 3, a valid value, accepted on purpose)
    words = st.sampled_from(["nan", "inf", "-inf", "", "x", "1,,x", "0x1g", "1e309", "-1e309", " ", "--", "1e"])
    nums = hostile_numbers(lo, hi, lo_open, hi_open, integer).filter(lambda v: not isinstance(v, bool)).map(
        lambda v: repr(float(v)) if isinstance(v, float) else str(v))
    return st.one_of(words, nums)


#: Longest one example may take; beyond it the command hangs (a test failure, not a stuck suite).
HANG_S = 60


def _hang(signum, frame):
    raise TimeoutError(f"the command did not end within {HANG_S} s: a hang")


def _run_refused(argv, cwd, pattern=None):
    before = snapshot(cwd)
    old = signal.signal(signal.SIGALRM, _hang)
    signal.alarm(HANG_S)
    try:
        rc, out, err = cli(argv, cwd=cwd)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert rc == 2, (argv, rc, out[-500:], err[-2000:])
    line = error_line(err)
    if pattern is not None:
        assert re.search(pattern, line), (argv, line)
    assert snapshot(cwd) == before, argv
    return line


@pytest.fixture(scope="module")
def work():
    d = Path(tempfile.mkdtemp(prefix="uav-fdi-fuzz-"))
    (d / "s.toml").write_text(dumps_toml(SCENARIO))
    (d / "c.toml").write_text(dumps_toml({"base": {"duration_s": 10.0, "trim": {"airspeed_mps": 25.0,
                                                                                "altitude_m": 100.0}},
                                          "sweep": {"seed": [1]}}))
    (d / "sys.json").write_text(json.dumps({"A": [[-1, 1, 0], [-1, 0, 0], [0, -1, -1]], "B": [[0], [1], [0]],
                                            "C": [[1, 0, 0], [0, 0, 1]], "G": [[-1], [0], [0]]}))
    from uav_fdi.mavlink.telemetry import TelemetryStream
    from uav_fdi.mavlink.tlog import TlogWriter
    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import parse_scenario

    fly(parse_scenario({**SCENARIO, "duration_s": 0.5}), write_log=False,
        hooks=[TelemetryStream(tlog=TlogWriter(d / "t.tlog", epoch_s=1.7e9))])
    copy_aircraft(d / "ac")
    yield d
    shutil.rmtree(d, ignore_errors=True)


def _report(name, n0, minimum):
    n = COUNTS[name] - n0
    print(f"\nfuzz surface {name}: {n} cases")
    assert n >= minimum, (name, n)


# ---- surface 1: numeric CLI options --------------------------------------------------------------------------------
# (command, option) -> (lo, hi, lo_open, hi_open, integer, the rest of a valid command line)
OPTIONS = {
    ("trim", "--airspeed-mps"): (0, MAX_AIRSPEED_MPS, True, False, False, ["--altitude-m", "100"]),
    ("trim", "--altitude-m"): (0, MAX_ALTITUDE_M, False, False, False, ["--airspeed-mps", "25"]),
    ("trim", "--bank-deg"): (-70, 70, True, True, False, ["--airspeed-mps", "25", "--altitude-m", "100"]),
    ("fly", "--sysid"): (1, 255, False, False, True, ["{work}/s.toml", "--mavlink", "none"]),
    ("fly", "--status-rate-hz"): (0.01, 100, False, False, False, ["{work}/s.toml", "--mavlink", "none"]),
    ("fly", "--heartbeat-hz"): (0.01, 100, False, False, False, ["{work}/s.toml", "--mavlink", "none"]),
    ("fly", "--telemetry-rate-hz"): (0.01, 100, False, False, False, ["{work}/s.toml", "--telemetry", "none"]),
    ("fly", "--speed"): (0.01, 1000, False, False, False, ["{work}/s.toml", "--realtime"]),
    ("design", "--airspeed-mps"): (0, MAX_AIRSPEED_MPS, True, False, False, ["--backend", "builtin"]),
    ("design", "--altitude-m"): (0, MAX_ALTITUDE_M, False, False, False, ["--backend", "builtin",
                                                                         "--airspeed-mps", "25"]),
    ("design", "--bandwidth-rad-s"): (1e-3, 1e6, False, False, False, ["--system", "{work}/sys.json"]),
    ("design", "--free-poles"): (-1e6, -1e-3, False, False, False, ["--system", "{work}/sys.json"]),
    ("design", "--smo-W"): (0, 1e6, True, False, False, ["--method", "smo", "--system", "{work}/sys.json"]),
    ("design", "--smo-V"): (0, 1e6, True, False, False, ["--method", "smo", "--system", "{work}/sys.json"]),
    ("design", "--lmi-margin"): (0, 1e6, True, False, False, ["--method", "smo", "--system", "{work}/sys.json"]),
    ("check", "--airspeed-mps"): (0, MAX_AIRSPEED_MPS, True, False, False, ["--backend", "builtin"]),
    ("check", "--altitude-m"): (0, MAX_ALTITUDE_M, False, False, False, ["--backend", "builtin",
                                                                        "--airspeed-mps", "25"]),
    ("calibrate", "--altitude-m"): (50, 9990, False, False, False, ["--out", "{work}/fdi.toml"]),
    ("calibrate", "--duration-s"): (15, 3600, False, False, False, ["--out", "{work}/fdi.toml"]),
    ("calibrate", "--margin"): (1, 100, False, False, False, ["--out", "{work}/fdi.toml"]),
    ("calibrate", "--airspeeds-mps"): (0, MAX_AIRSPEED_MPS, True, False, False, ["--out", "{work}/fdi.toml"]),
    ("calibrate", "--seeds"): (0, 2 ** 32 - 1, False, False, True, ["--out", "{work}/fdi.toml"]),
    ("monitor", "--rate-hz"): (0.01, 1000, False, False, False, ["--telemetry", "{work}/t.tlog"]),
    ("monitor", "--hold-s"): (0, 60, True, False, False, ["--telemetry", "{work}/t.tlog"]),
    ("monitor", "--wait-s"): (0, 86400, True, False, False, ["--telemetry", "{work}/t.tlog"]),
    ("monitor", "--timeout-s"): (0, 86400, True, False, False, ["--telemetry", "{work}/t.tlog"]),
    ("monitor", "--sysid"): (1, 255, False, False, True, ["--telemetry", "{work}/t.tlog"]),
    ("campaign", "--workers"): (1, 1024, False, False, True, ["{work}/c.toml", "--out", "{work}/o"]),
    ("campaign", "--chunk-size"): (1, 100_000, False, False, True, ["{work}/c.toml", "--out", "{work}/o"]),
}
# numeric options given as text lists (type str) that the schema above covers as well
_TEXT_NUMERIC = {("design", "--bandwidth-rad-s"), ("design", "--free-poles"), ("calibrate", "--airspeeds-mps"),
                 ("calibrate", "--seeds")}


def _numeric_options():
    """Every (command, option) of the parser whose value is a number (by its argparse type)."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    found = set()
    for cmd, p in sub.choices.items():
        for a in p._actions:
            t = a.type
            numeric = t in (int, float) or getattr(t, "__qualname__", "").split(".")[0] in ("_positive",
                                                                                          "_positive_int")
            if numeric and a.option_strings:
                found.add((cmd, a.option_strings[0]))
    return found


def test_fuzz_schema_covers_every_numeric_option():
    missing = _numeric_options() - set(OPTIONS)
    assert not missing, f"add these options to OPTIONS with their range: {sorted(missing)}"
    assert _TEXT_NUMERIC <= set(OPTIONS)


def test_fuzz_cli_options(work):
    n0 = COUNTS["cli options"]
    keys = sorted(OPTIONS)

    @fuzz(60)
    @given(st.data())
    def run(data):
        cmd, opt = data.draw(st.sampled_from(keys), label="option")
        lo, hi, lo_open, hi_open, integer, rest = OPTIONS[(cmd, opt)]
        text = data.draw(hostile_option_text(lo, hi, lo_open, hi_open, integer), label="value")
        argv = [cmd, *[r.format(work=work) for r in rest], f"{opt}={text}"]
        COUNTS["cli options"] += 1
        _run_refused(argv, work)

    run()
    _report("cli options", n0, 30)


# ---- surface 2: scenario keys --------------------------------------------------------------------------------------
DUR = SCENARIO["duration_s"]
_FAULT = {"actuator": "rudder", "type": "stuck_at", "t_s": 1.0, "value_deg": 2.0}
_DRIFT = {"actuator": "rudder", "type": "drift", "t_s": 1.0, "value_deg": 2.0, "rate_per_s": 1.0}
_LOE = {"actuator": "rudder", "type": "loss_of_effectiveness", "t_s": 1.0, "effectiveness": 0.5}
_CMD = {"t_s": 1.0, "airspeed_mps": 26.0}
# path -> (lo, hi, lo_open, hi_open, integer, extra document); None: a string key with its choices
SCENARIO_KEYS = {
    ("duration_s",): (1.0 / 100, MAX_STEPS / 100, False, False, False, {}),
    ("rate_hz",): (max(MIN_RATE_HZ, 1 / DUR), MAX_RATE_HZ, False, False, False, {}),
    ("seed",): (0, 2 ** 63 - 1, False, False, True, {}),
    ("trim", "airspeed_mps"): (0, MAX_AIRSPEED_MPS, True, False, False, {}),
    ("trim", "altitude_m"): (0, MAX_ALTITUDE_M, False, False, False, {}),
    ("sensors", "rate_hz"): (1.0, 100.0, False, False, False, {}),
    **{("sensors", "bias", k): (-v, v, False, False, False, {}) for k, v in BIAS_LIMITS.items()},
    ("command", 0, "t_s"): (0, DUR, False, False, False, {"command": [_CMD]}),
    ("command", 0, "airspeed_mps"): (0, MAX_AIRSPEED_MPS, True, False, False, {"command": [_CMD]}),
    ("command", 0, "altitude_m"): (0, MAX_ALTITUDE_M, False, False, False, {"command": [_CMD]}),
    ("command", 0, "bank_deg"): (-MAX_BANK_DEG, MAX_BANK_DEG, False, False, False, {"command": [_CMD]}),
    ("fault", 0, "t_s"): (0, DUR, False, True, False, {"fault": [_FAULT]}),
    ("fault", 0, "value_deg"): (-25.0, 25.0, False, False, False, {"fault": [_FAULT]}),  # the rudder's limits
    ("fault", 0, "rate_per_s"): (0, MAX_DRIFT_RATE_PER_S, True, False, False, {"fault": [_DRIFT]}),
    ("fault", 0, "effectiveness"): (0, 1, False, True, False, {"fault": [_LOE]}),
    ("diagnosis", "threshold_scale"): (0, 1000, True, False, False, {}),
}
SCENARIO_CHOICES = {("backend",): BACKENDS, ("environment", "turbulence"): TURBULENCE_LEVELS,
                    ("controller", "schedule"): SCHEDULES, ("fault", 0, "actuator"): ACTUATOR_NAMES,
                    ("fault", 0, "type"): FAULT_TYPES, ("diagnosis", "estimator"): ESTIMATORS}
SCENARIO_BOOLS = {("environment", "sensor_noise"), ("diagnosis", "correction"), ("diagnosis", "enabled")}


def _set(doc, path, value):
    for k in path[:-1]:
        if isinstance(k, int):
            doc = doc[k]
        else:
            doc = doc.setdefault(k, {})
    doc[path[-1]] = value


def _scenario_values(path):
    if path in SCENARIO_KEYS:
        lo, hi, lo_open, hi_open, integer, extra = SCENARIO_KEYS[path]
        return st.one_of(hostile_numbers(lo, hi, lo_open, hi_open, integer), hostile_types()), extra
    if path in SCENARIO_CHOICES:
        extra = {"fault": [_FAULT]} if path[0] == "fault" else {}
        choices = SCENARIO_CHOICES[path]
        return st.one_of(st.text(max_size=10).filter(lambda s: s not in choices), st.integers(), st.booleans(),
                         st.lists(st.text(max_size=3), max_size=2)), extra
    return hostile_types("bool"), {}


def test_fuzz_scenario_keys(work):
    n0 = COUNTS["scenario keys"]
    paths = sorted(list(SCENARIO_KEYS) + list(SCENARIO_CHOICES) + sorted(SCENARIO_BOOLS) + [("name",)], key=str)

    @fuzz(60)
    @given(st.data())
    def run(data):
        path = data.draw(st.sampled_from(paths), label="key")
        if path == ("name",):
            value, extra = data.draw(hostile_names(MAX_FLIGHT_NAME_LEN), label="value"), {}
        else:
            values, extra = _scenario_values(path)
            value = data.draw(values, label="value")
        doc = json.loads(json.dumps({**SCENARIO, **extra}))
        _set(doc, path, value)
        d = Path(tempfile.mkdtemp(dir=work))
        (d / "s.toml").write_text(dumps_toml(doc))
        COUNTS["scenario keys"] += 1
        _run_refused(["fly", d / "s.toml", "--log-dir", d / "logs"], d)
        shutil.rmtree(d)

    run()
    _report("scenario keys", n0, 30)


# ---- surface 3: campaign spec keys ---------------------------------------------------------------------------------
_BASE = {"duration_s": 10.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}
_FSWEEP = {"actuator": ["rudder"], "fault_type": ["stuck_at"], "onset_s": [9.0], "value_deg": [2.0]}


def _campaign_cases():
    """(path, value strategy, document) of hostile campaign values: each key's own kind and range."""
    scalar = hostile_types(lists=False)  # an axis must be a list: any scalar is refused

    def num_list(lo, hi, lo_open=False, hi_open=False):
        return st.one_of(st.lists(hostile_numbers(lo, hi, lo_open, hi_open), min_size=1, max_size=3), scalar,
                         st.just([]))

    def names(valid):
        return st.lists(st.text(max_size=8).filter(lambda s: s not in valid), min_size=1, max_size=2)

    return [
        (("campaign", "name"), hostile_names(MAX_NAME_LEN, file_name=True), {}),
        (("campaign", "chunk_size"), st.one_of(st.integers(max_value=0), st.floats(), hostile_types()), {}),
        (("campaign", "timeseries"), hostile_types("bool"), {}),
        (("campaign", "scenarios"), st.one_of(st.lists(st.integers(), min_size=1), st.just(["missing.toml"]),
                                              st.text(max_size=5)), {}),
        (("sweep", "airspeed_mps"), num_list(0, MAX_AIRSPEED_MPS, True), {}),
        (("sweep", "altitude_m"), num_list(0, MAX_ALTITUDE_M), {}),
        (("sweep", "duration_s"), num_list(8.0, MAX_STEPS / 100, True), {}),  # fault-free flights outlast arming
        (("sweep", "threshold_scale"), num_list(0, 1000, True), {}),
        (("sweep", "seed"), st.one_of(st.lists(st.integers(max_value=-1), min_size=1, max_size=3),
                                      st.builds(lambda c: {"start": 1, "count": c},
                                                st.one_of(st.integers(max_value=0),
                                                          st.integers(MAX_FLIGHTS + 1, 2 ** 62), st.floats())),
                                      st.just([]), scalar), {}),
        (("sweep", "onset_s"), num_list(8.0, 10.0, True, True), _FSWEEP),  # after arming, before the end
        (("sweep", "value_deg"), num_list(-25.0, 25.0), _FSWEEP),
        (("sweep", "actuator"), names(ACTUATOR_NAMES), _FSWEEP),
        (("sweep", "turbulence"), names(TURBULENCE_LEVELS), {}),
        (("sweep", st.text("abcxyz_", min_size=1, max_size=8)), st.just([1.0]), {}),  # unknown axes (no such name)
    ]


def test_fuzz_campaign_keys(work):
    n0 = COUNTS["campaign keys"]
    cases = _campaign_cases()

    @fuzz(50)
    @given(st.data())
    def run(data):
        i = data.draw(st.integers(0, len(cases) - 1), label="case")
        path, values, extra = cases[i]
        path = tuple(data.draw(k, label="axis") if not isinstance(k, str) else k for k in path)
        value = data.draw(values, label="value")
        doc = {"campaign": {"name": "fz"}, "base": json.loads(json.dumps(_BASE)),
               "sweep": {"seed": [1], **json.loads(json.dumps(extra))}}
        _set(doc, path, value)
        d = Path(tempfile.mkdtemp(dir=work))
        (d / "c.toml").write_text(dumps_toml(doc))
        COUNTS["campaign keys"] += 1
        _run_refused(["campaign", d / "c.toml", "--out", d / "o", "--workers", "1"], d)
        shutil.rmtree(d)

    run()
    _report("campaign keys", n0, 25)


# ---- surface 4: aircraft file keys ---------------------------------------------------------------------------------
def _leaves(doc, prefix=()):
    for k, v in doc.items():
        if isinstance(v, dict):
            yield from _leaves(v, prefix + (k,))
        else:
            yield prefix + (k,), v


AIRCRAFT_DOC = tomllib.loads((ROOT / "aircraft" / "aerosonde" / "aircraft.toml").read_text())
AIRCRAFT_NUMBERS = sorted(p for p, v in _leaves(AIRCRAFT_DOC) if isinstance(v, (int, float)) and
                          not isinstance(v, bool))
#: Every aircraft number is refused beyond this magnitude (the largest of the module's bounds, times 10).
AIRCRAFT_BOUND = 10 * max(max(_LIMITS.values()), _MAX_MAGNITUDE)


def test_fuzz_aircraft_keys(work):
    n0 = COUNTS["aircraft keys"]
    ac = work / "ac"
    good = (ac / "aircraft.toml").read_text()

    @fuzz(50)
    @given(st.data())
    def run(data):
        path = data.draw(st.sampled_from(AIRCRAFT_NUMBERS + [("name",)]), label="key")
        if path == ("name",):
            value = data.draw(hostile_names(MAX_NAME_LEN, file_name=True), label="value")
        else:
            value = data.draw(st.one_of(hostile_numbers(-AIRCRAFT_BOUND, AIRCRAFT_BOUND), hostile_types()),
                              label="value")
        doc = json.loads(json.dumps(AIRCRAFT_DOC))
        _set(doc, path, value)
        (ac / "aircraft.toml").write_text(dumps_toml(doc))
        COUNTS["aircraft keys"] += 1
        try:
            _run_refused(["aircraft", "check", "--aircraft", ac], work)
        finally:
            (ac / "aircraft.toml").write_text(good)

    run()
    _report("aircraft keys", n0, 30)


# ---- surface 5: fdi.toml keys --------------------------------------------------------------------------------------
FDI_DOC = tomllib.loads((ROOT / "aircraft" / "aerosonde" / "fdi.toml").read_text())
FDI_LEAVES = sorted(p for p, v in _leaves({k: FDI_DOC[k] for k in ("observers", "logic", "table")}))


def _fdi_values(path, current):
    if isinstance(current, bool):
        return hostile_types("bool")
    if isinstance(current, str):  # observers.throttle_channel
        return st.one_of(st.text(max_size=10).filter(lambda s: s not in THROTTLE_CHANNELS), st.integers())
    # every number of fdi.toml is bounded by 1e6 in magnitude (and most much tighter)
    return st.one_of(hostile_numbers(-1e6, 1e6), hostile_types())


def test_fuzz_fdi_toml_keys(work):
    n0 = COUNTS["fdi.toml keys"]
    ac = work / "ac"
    good = (ac / "fdi.toml").read_text()
    cur = dict(_leaves(FDI_DOC))

    @fuzz(40)
    @given(st.data())
    def run(data):
        path = data.draw(st.sampled_from(FDI_LEAVES), label="key")
        value = data.draw(_fdi_values(path, cur[path]), label="value")
        doc = json.loads(json.dumps(FDI_DOC))
        _set(doc, path, value)
        (ac / "fdi.toml").write_text(dumps_toml(doc))
        d = Path(tempfile.mkdtemp(dir=work))
        (d / "c.toml").write_text(dumps_toml({"base": {**_BASE, "aircraft": str(ac)}, "sweep": {"seed": [1]}}))
        COUNTS["fdi.toml keys"] += 1
        try:
            _run_refused(["campaign", d / "c.toml", "--out", d / "o", "--workers", "1"], d, r"fdi\.toml")
        finally:
            (ac / "fdi.toml").write_text(good)
        shutil.rmtree(d)

    run()
    _report("fdi.toml keys", n0, 25)


# ---- surface 6: --system JSON --------------------------------------------------------------------------------------
SYSTEM = {"A": [[-1, 1, 0], [-1, 0, 0], [0, -1, -1]], "B": [[0], [1], [0]], "C": [[1, 0, 0], [0, 0, 1]],
          "G": [[-1], [0], [0]], "W": [[0.08, 0, 0], [0, 0.08, 0], [0, 0, 0.08]], "V": [[0.2, 0], [0, 0.2]]}


def _bad_matrix(m):
    """A matrix like ``m`` with one hostile entry, a ragged row, too many rows, or not a matrix."""
    def one_entry(args):
        i, j, v = args
        out = [list(r) for r in m]
        out[i % len(out)][j % len(out[0])] = v
        return out
    entry = st.one_of(st.sampled_from([math.nan, INF, -INF, True, None, "1", [1.0], {"a": 1}]),
                      st.floats(1e8, 1e308, exclude_min=True), st.floats(-1e308, -1e8, exclude_max=True))
    return st.one_of(st.tuples(st.integers(0, 9), st.integers(0, 9), entry).map(one_entry),
                     st.just([list(m[0]), list(m[0]) + [0.0]] + [list(r) for r in m[2:]]),
                     st.just([[0.0] * len(m[0])] * 101), st.just(m[0][0]), st.text(max_size=5), st.just({}))


def test_fuzz_system_json(work):
    n0 = COUNTS["--system JSON"]

    @fuzz(50)
    @given(st.data())
    def run(data):
        key = data.draw(st.sampled_from(["A", "B", "C", "G", "W", "V", "input_names", "state_names", "unknown"]),
                        label="key")
        doc = json.loads(json.dumps(SYSTEM))
        if key == "unknown":
            doc[data.draw(st.text(min_size=1, max_size=6).filter(lambda k: k not in SYSTEM and k not in (
                "M", "input_names", "state_names", "W_coordinates")), label="name")] = [[1.0]]
        elif key.endswith("_names"):
            doc[key] = data.draw(st.one_of(st.lists(st.integers(), min_size=1, max_size=4), st.text(max_size=4),
                                           st.just([f"x{i}" for i in range(101)])), label="value")
        else:
            doc[key] = data.draw(_bad_matrix(SYSTEM[key]), label="value")
        d = Path(tempfile.mkdtemp(dir=work))
        (d / "s.json").write_text(json.dumps(doc))
        COUNTS["--system JSON"] += 1
        _run_refused(["design", "--method", "smo" if key in ("W", "V") else "uidfo", "--system", d / "s.json"], d)
        shutil.rmtree(d)

    run()
    _report("--system JSON", n0, 30)


# ---- surface 7: telemetry ------------------------------------------------------------------------------------------
def test_fuzz_telemetry_bytes(work):
    n0 = COUNTS["telemetry"]
    head = (work / "t.tlog").read_bytes()[:200]

    @fuzz(25)
    @given(st.one_of(st.binary(max_size=2000), st.just(b""), st.builds(lambda n: head[:n], st.integers(0, 40))))
    def run(data):
        d = Path(tempfile.mkdtemp(dir=work))
        (d / "t.tlog").write_bytes(data)
        COUNTS["telemetry"] += 1
        _run_refused(["monitor", "--telemetry", d / "t.tlog", "--tlog", d / "status.tlog"], d,
                     r"--telemetry: no usable telemetry")
        shutil.rmtree(d)

    run()
    _report("telemetry", n0, 15)
