"""Property-based fuzzing of the settings files and the output options, drawn from the declared schema.

Surfaces:

* every key of ``fdi.toml`` and ``residual_noise.json`` (walked from :mod:`uav_fdi.settings_schema`), at the
  loader (:func:`~uav_fdi.diagnosis.config.load_fdi_defaults`, :func:`~uav_fdi.diagnosis.config.load_noise_model`):
  values in range, at the edges, out of range (0, negative, 1e-300, 1e300, NaN, inf), of the wrong type (strings,
  booleans, lists, tables, huge strings), missing and unknown keys.  Each example asserts the schema's verdict: a
  value in range loads and reaches the configuration (read back through ``fdi_document``: no silently ignored
  value), any other value gives one :class:`~uav_fdi.errors.UserInputError` line naming the file and the key;
  never another exception;
* the output options of every command that writes (``fly --log-dir``, ``demo --out-dir``, ``trim --out``,
  ``campaign --out``, ``calibrate --out``, ``monitor --tlog``, ``alfa --out``, ``reproduce --out-dir``,
  ``design --bode``): names beyond the file system's limit, paths beyond the system's, NUL characters, paths under
  a file, a folder for a file and a file for a folder: exit code 2, one ``error:`` line, nothing created; names
  within the limit are accepted by :func:`~uav_fdi.validation.output_path`;
* ``reproduce puma560-nsosm --dt-s / --t-end-s``: the step count bound;
* a few ``uav-fdi`` subprocesses on bad settings files: exit code 2, one line, no traceback.

Profiles: the fast one (seeded, a few hundred examples, some seconds) runs in the suite; ``UAV_FDI_FUZZ=long``
draws twenty times as many random examples.  Each test prints its case count (``pytest -s``).
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import typing
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from hostile import ROOT, SCENARIO, cli, copy_aircraft, dumps_toml, error_line, snapshot
from uav_fdi import settings_schema as schema
from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.diagnosis.config import fdi_document, load_fdi_defaults, load_noise_model
from uav_fdi.dynamics.interface import SENSOR_USER_UNITS
from uav_fdi.errors import UserInputError
from uav_fdi.reproduce.puma560_nsosm import MAX_STEPS, step_count
from uav_fdi.runtime.scenario import BACKENDS
from uav_fdi.validation import MAX_AIRSPEED_MPS, name_max, output_path

LONG = os.environ.get("UAV_FDI_FUZZ", "fast") == "long"
COUNTS: Counter = Counter()


def fuzz(n):
    """Fast: ``n`` seeded examples; long (``UAV_FDI_FUZZ=long``): ``20 n`` random ones."""
    return settings(max_examples=20 * n if LONG else n, deadline=None, derandomize=not LONG, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])


def _report(name, minimum):
    print(f"\nfuzz surface {name}: {COUNTS[name]} cases ({'long' if LONG else 'fast'} profile)")
    assert COUNTS[name] >= minimum, (name, COUNTS[name])


# ---- the schema, walked ----------------------------------------------------------------------------------------------
def _model_of(annotation):
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for a in typing.get_args(annotation):
        m = _model_of(a)
        if m is not None:
            return m
    return None


def _leaves(model, prefix=()):
    """(key path, FieldInfo) of every value of a settings model (free tables and back-end maps left out)."""
    for key, info in model.model_fields.items():
        if info.annotation is dict or typing.get_origin(info.annotation) is dict:
            continue
        sub = _model_of(info.annotation)
        if sub is not None:
            yield from _leaves(sub, prefix + (key,))
        else:
            yield prefix + (key,), info


def _range(info):
    e = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
    return e.get("range")


FDI_DOC = tomllib.loads((ROOT / "aircraft" / "aerosonde" / "fdi.toml").read_text())
NOISE_DOC = json.loads((ROOT / "aircraft" / "aerosonde" / "residual_noise.json").read_text())
FDI_LEAVES = dict(_leaves(schema.FdiToml))
NOISE_LEAVES = dict(_leaves(schema.NoiseBackend))  # per back-end (and the top-level strings and lists)
HUGE = "x" * 100_000


def test_schema_names_agree_with_the_package():
    assert schema.ACTUATORS == tuple(ACTUATOR_NAMES)
    assert tuple(schema.SENSORS) == tuple(SENSOR_USER_UNITS)
    assert all(schema.SENSORS[n] == u[1].split(" ")[0] for n, u in SENSOR_USER_UNITS.items())
    assert schema.BACKEND_NAMES == tuple(BACKENDS)
    assert schema.MAX_AIRSPEED_MPS == MAX_AIRSPEED_MPS


def test_docs_settings_md_is_generated_from_the_schema():
    page = (ROOT / "docs" / "settings.md").read_text()
    assert page == schema.settings_markdown(), "rerun `python -m uav_fdi.settings_schema`"
    for path in FDI_LEAVES:  # every table and key is on the page
        assert f"`{path[-1]}`" in page or f"`{path[-2]}`" in page, path


def test_committed_settings_load_to_the_same_values():
    """The committed files pass the schema unchanged: every value read back is the file's (golden flights)."""
    cfg = load_fdi_defaults("aerosonde")
    doc = fdi_document(cfg)
    for path in FDI_LEAVES:
        want = _get(FDI_DOC, path)
        if want is not None and path[0] != "calibration":
            assert _same(_get(doc, path), want), path
    models = load_noise_model(ROOT / "aircraft" / "aerosonde" / "residual_noise.json")
    for be, m in NOISE_DOC["backends"].items():
        assert models[be].airspeeds_mps == tuple(m["airspeeds_mps"]) and models[be].detect_chi2 == m["detect_chi2"]
        assert np.array_equal(models[be].floors, np.asarray(m["floors"]))


def _get(doc, path):
    for k in path:
        if not isinstance(doc, dict) or k not in doc:
            return None
        doc = doc[k]
    return doc


def _set(doc, path, value):
    d = doc
    for k in path[:-1]:
        d = d.setdefault(k, {})
    if value is _DELETE:
        d.pop(path[-1], None)
    else:
        d[path[-1]] = value


def _same(got, want) -> bool:
    if isinstance(want, (int, float)) and not isinstance(want, bool) and isinstance(got, (int, float)):
        return math.isclose(got, want, rel_tol=2e-5, abs_tol=1e-12 * max(1.0, abs(want)))
    return got == want


_DELETE = object()


# ---- hostile and friendly values from a declared range ---------------------------------------------------------------
#: Text the test files can hold (the test TOML writer escapes like JSON, so no surrogates, nothing beyond the
#: basic plane, no DEL); control characters and newlines included.
TEXT = st.text(alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x7f", max_codepoint=0xFFFF),
               max_size=12)
SPECIAL = [0, 0.0, -0.0, -1, -1.0, 1e-300, -1e-300, 1e300, -1e300, math.nan, math.inf, -math.inf, 10 ** 400,
           -(10 ** 400), 2 ** 63, 5e-324]
WRONG = [True, False, "", "1", "0.5", "nan", "inf", "off ", HUGE, [1.0], [], {"x": 1}, {}]


def number_values(rng):
    """Values for a number key with Range ``rng``: in range, at and beyond the edges, specials, wrong types."""
    lo, hi = rng.lo, rng.hi
    edges = [lo, hi, np.nextafter(lo, -math.inf), np.nextafter(hi, math.inf), lo - 1e-6 * max(1, abs(lo)),
             hi + 1e-6 * max(1, abs(hi)), (lo + hi) / 2, -hi, 2 * hi, lo / 2 if lo > 0 else lo - 1]
    inside = st.floats(min_value=lo, max_value=hi, exclude_min=rng.lo_open, exclude_max=rng.hi_open,
                       allow_nan=False)
    ints = st.integers(math.floor(lo) - 2, math.ceil(min(hi, 1e6)) + 2)
    extra = [rng.off, "off"] if rng.off is not None else ["off"]
    return st.one_of(inside, ints, st.sampled_from([float(e) for e in edges] + SPECIAL + WRONG + extra),
                     st.floats(), TEXT)


def number_accepted(rng, v) -> bool:
    if isinstance(v, bool):
        return False
    if rng.off is not None and (v == rng.off) and (isinstance(rng.off, str) == isinstance(v, str)):
        return True
    if not isinstance(v, (int, float)):
        return False
    try:
        f = float(v)
    except OverflowError:
        return False
    return math.isfinite(f) and f in rng


def leaf_values(info):
    rng = _range(info)
    if rng is not None:
        return number_values(rng), lambda v: number_accepted(rng, v)
    if info.annotation is bool:
        return st.one_of(st.booleans(), st.sampled_from([0, 1, "true", "yes", 1.0, [], {}])), \
            lambda v: isinstance(v, bool)
    if typing.get_origin(info.annotation) is Literal_:
        options = typing.get_args(info.annotation)
        return st.one_of(st.sampled_from(options), TEXT, st.sampled_from(
            [o.upper() for o in options] + [o + " " for o in options] + [1, True, 0.5, [], {}, HUGE])), \
            lambda v: isinstance(v, str) and v in options
    raise AssertionError(f"no strategy for {info}")


Literal_ = typing.Literal


# ---- surface 1: fdi.toml keys, at the loader -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def work():
    d = Path(tempfile.mkdtemp(prefix="uav-fdi-fuzz-settings-"))
    copy_aircraft(d / "ac")
    (d / "s.toml").write_text(dumps_toml(SCENARIO))
    (d / "c.toml").write_text(dumps_toml({"base": {"duration_s": 10.0, "aircraft": str(d / "ac"),
                                                   "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}},
                                          "sweep": {"seed": [1]}}))
    (d / "sys.json").write_text(json.dumps({"A": [[-1, 1, 0], [-1, 0, 0], [0, -1, -1]], "B": [[0], [1], [0]],
                                            "C": [[1, 0, 0], [0, 0, 1]], "G": [[-1], [0], [0]]}))
    yield d
    shutil.rmtree(d, ignore_errors=True)


def _load_fdi(ac, doc):
    (ac / "fdi.toml").write_text(dumps_toml(doc))
    return load_fdi_defaults(ac)


def _expect_refused(load, ac, file_name, key):
    """One UserInputError line naming the file and the key; returns the message."""
    pattern = re.escape(str(ac / file_name)) + r": .*" + re.escape(key)
    with pytest.raises(UserInputError, match=pattern) as info:
        load()
    msg = str(info.value)
    assert "\n" not in msg and len(msg) < 1200, msg
    return msg


def test_fuzz_fdi_toml_keys(work):
    ac = work / "ac"
    good = (ac / "fdi.toml").read_text()
    leaves = sorted(FDI_LEAVES)
    seen = set()

    @fuzz(400)
    @given(st.data())
    def run(data):
        path = data.draw(st.sampled_from(leaves), label="key")
        info = FDI_LEAVES[path]
        values, accepted = leaf_values(info)
        value = data.draw(values, label="value")
        doc = copy.deepcopy(FDI_DOC)
        _set(doc, path, value)
        COUNTS["fdi.toml keys"] += 1
        seen.add(path)
        key = ".".join(path)
        if accepted(value):
            cfg = _load_fdi(ac, doc)
            got = _get(fdi_document(cfg), path)
            want = "off" if value == "off" else value
            assert _same(got, want), (key, value, got)  # the value reached the configuration
        else:
            _expect_refused(lambda: _load_fdi(ac, doc), ac, "fdi.toml", key)

    def edges(path):
        """Every key at and just beyond its edges, NaN, a huge number and a string (whatever the draw covered)."""
        info = FDI_LEAVES[path]
        rng = _range(info)
        if rng is None:
            return [("x" * 3), 1, HUGE]
        return [rng.lo, rng.hi, float(np.nextafter(rng.lo, -math.inf)), float(np.nextafter(rng.hi, math.inf)),
                math.nan, 1e300 if rng.hi < 1e300 else -1e300, 1e-300, "1"]

    try:
        run()
        for path in leaves:
            _, accepted = leaf_values(FDI_LEAVES[path])
            for value in edges(path):
                doc = copy.deepcopy(FDI_DOC)
                _set(doc, path, value)
                COUNTS["fdi.toml keys"] += 1
                seen.add(path)
                if accepted(value):
                    assert _same(_get(fdi_document(_load_fdi(ac, doc)), path), value), (path, value)
                else:
                    _expect_refused(lambda: _load_fdi(ac, doc), ac, "fdi.toml", ".".join(path))
    finally:
        (ac / "fdi.toml").write_text(good)
    _report("fdi.toml keys", 100)
    print(f"  over {len(seen)} of the schema's {len(leaves)} fdi.toml keys")
    assert seen == set(leaves)


def test_fuzz_fdi_toml_structure(work):
    """Missing and unknown keys, tables of the wrong kind, the one-number kappa, the file as a folder."""
    ac = work / "ac"
    good = (ac / "fdi.toml").read_text()
    tables = sorted({p[:-1] for p in FDI_LEAVES if len(p) > 1})
    optional = {("hypothesis",), ("smo",), ("sosm",), ("sensors",), ("calibration",), ("observers", "throttle_channel"),
                ("logic", "method"), ("logic", "method_after_reconfiguration")} | {("hypothesis", k) for k in
                                                                                     schema.Hypothesis.model_fields}

    @fuzz(120)
    @given(st.data())
    def run(data):
        kind = data.draw(st.sampled_from(["missing", "unknown", "not a table", "kappa number"]), label="kind")
        doc = copy.deepcopy(FDI_DOC)
        COUNTS["fdi.toml structure"] += 1
        if kind == "missing":
            path = data.draw(st.sampled_from(sorted(set(FDI_LEAVES) | set(tables))), label="key")
            _set(doc, path, _DELETE)
            if path in optional:
                _load_fdi(ac, doc)
            else:
                _expect_refused(lambda: _load_fdi(ac, doc), ac, "fdi.toml", ".".join(path))
        elif kind == "unknown":
            table = data.draw(st.sampled_from([()] + tables), label="table")
            name = data.draw(TEXT.filter(bool), label="name")
            here = _get(doc, table) if table else doc
            if name in here or (not table and name == "calibration"):
                return
            here[name] = data.draw(st.sampled_from([1, "x", 0.5, True]), label="value")
            _expect_refused(lambda: _load_fdi(ac, doc), ac, "fdi.toml", "unknown key")
        elif kind == "not a table":
            table = data.draw(st.sampled_from([t for t in tables if t[-1] != "kappa"]), label="table")
            _set(doc, table, data.draw(st.sampled_from([1, "x", [1, 2], True, 0.5]), label="value"))
            _expect_refused(lambda: _load_fdi(ac, doc), ac, "fdi.toml", ".".join(table))
        else:
            table = data.draw(st.sampled_from([("logic",), ("smo",), ("sosm",)]), label="table")
            rng = FDI_LEAVES[table + ("kappa", "throttle")].json_schema_extra["range"]
            v = data.draw(number_values(rng), label="value")
            _set(doc, table + ("kappa",), v)
            if number_accepted(rng, v):  # one number: the same kappa for all six
                cfg = _load_fdi(ac, doc)
                assert all(_same(k, float(v)) for k in _get(fdi_document(cfg), table + ("kappa",)).values())
            else:
                _expect_refused(lambda: _load_fdi(ac, doc), ac, "fdi.toml", ".".join(table + ("kappa",)))

    try:
        run()
        (ac / "fdi.toml").write_text(good)
        for name in ("fdi.toml", "residual_noise.json"):  # a folder where a settings file belongs
            keep = ac / f"{name}.keep"
            (ac / name).rename(keep)
            (ac / name).mkdir()
            try:
                with pytest.raises(UserInputError, match=re.escape(str(ac / name)) + r": exists but is not a "
                                                                                     r"regular file"):
                    load_fdi_defaults(ac)
                COUNTS["fdi.toml structure"] += 1
            finally:
                (ac / name).rmdir()
                keep.rename(ac / name)
    finally:
        (ac / "fdi.toml").write_text(good)
    _report("fdi.toml structure", 60)


# ---- surface 2: residual_noise.json, at the loader --------------------------------------------------------------------
def _floor_ok(F) -> bool:
    F = np.asarray(F, float)
    if F.shape[1:] != (7, 6, 6) or not np.all(np.isfinite(F)) or np.max(np.abs(F - np.swapaxes(F, -1, -2))) > \
            1e-9 * max(np.max(np.abs(F)), 1e-300):
        return False
    w = np.linalg.eigvalsh(0.5 * (F + np.swapaxes(F, -1, -2)))
    return bool(w.min() >= 1e-12 and w.max() <= 1.0 and np.max(w[..., -1] / w[..., 0]) <= 1e10)


def test_fuzz_residual_noise_json(work):
    ac = work / "ac"
    path = ac / "residual_noise.json"
    good = path.read_text()
    base_floors = np.asarray(NOISE_DOC["backends"]["builtin"]["floors"])
    chi2 = NOISE_LEAVES[("detect_chi2",)].json_schema_extra["range"]
    speed = NOISE_LEAVES[("airspeeds_mps",)].json_schema_extra["item_range"]

    def load(doc):
        path.write_text(json.dumps(doc))
        return load_noise_model(path)

    @fuzz(250)
    @given(st.data())
    def run(data):
        kind = data.draw(st.sampled_from(["detect_chi2", "airspeed", "floors scale", "floor entry", "floors shape",
                                          "backend name", "hypotheses", "top level", "text"]), label="kind")
        be = data.draw(st.sampled_from(sorted(NOISE_DOC["backends"])), label="backend")
        doc = copy.deepcopy(NOISE_DOC)
        b = doc["backends"][be]
        COUNTS["residual_noise.json keys"] += 1
        key, ok = f"backends.{be}", None
        if kind == "detect_chi2":
            v = data.draw(number_values(chi2), label="value")
            b["detect_chi2"], key, ok = v, f"backends.{be}.detect_chi2", number_accepted(chi2, v)
        elif kind == "airspeed":
            i = data.draw(st.integers(0, len(b["airspeeds_mps"]) - 1), label="index")
            v = data.draw(number_values(speed), label="value")
            b["airspeeds_mps"][i] = v
            key = f"backends.{be}.airspeeds_mps"
            ok = number_accepted(speed, v) and all(x < y for x, y in zip(b["airspeeds_mps"], b["airspeeds_mps"][1:]))
        elif kind == "floors scale":
            s = data.draw(st.sampled_from([0.0, -1.0, 1e-300, 1e-9, 1e-6, 0.5, 2.0, 1e3, 1e5, 1e300, math.nan,
                                           math.inf]) | st.floats(1e-8, 1e5), label="scale")
            with np.errstate(all="ignore"):
                b["floors"] = (base_floors * s).tolist()
            key, ok = f"backends.{be}.floors", _floor_ok(base_floors * s) if math.isfinite(s) else False
        elif kind == "floor entry":
            idx = tuple(data.draw(st.integers(0, n - 1), label="i") for n in base_floors.shape[:2]) + (
                data.draw(st.integers(0, 5), label="row"),)
            col = data.draw(st.integers(0, 5), label="col")
            v = data.draw(st.one_of(st.sampled_from(SPECIAL + WRONG), st.floats(-1e-3, 1e-3)), label="value")
            b["floors"][idx[0]][idx[1]][idx[2]][col] = v
            if idx[2] != col:
                b["floors"][idx[0]][idx[1]][col][idx[2]] = v
            key = f"backends.{be}.floors"
            numeric = isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) < 1e308
            ok = numeric and _floor_ok(b["floors"]) if numeric else False
        elif kind == "floors shape":
            f = b["floors"]
            cut = data.draw(st.sampled_from(["airspeed", "hypothesis", "row", "entry", "nest", "flat", "huge"]),
                            label="cut")
            if cut == "airspeed":
                f.pop()
            elif cut == "hypothesis":
                f[0].pop()
            elif cut == "row":
                f[0][0].pop()
            elif cut == "entry":
                f[0][0][0].pop()
            elif cut == "nest":
                f[0][0][0][0] = [f[0][0][0][0]]
            elif cut == "flat":
                b["floors"] = np.ravel(f).tolist()
            else:
                b["floors"] = [f[0]] * 1000
            key, ok = f"backends.{be}.floors", False
        elif kind == "backend name":
            name = data.draw(st.text(max_size=10) | st.sampled_from(["builtin", "jsbsim", "JSBSim", "builtin "]),
                             label="name")
            doc["backends"] = {name: b}
            key, ok = "backends", name in schema.BACKEND_NAMES
        elif kind == "hypotheses":
            h = list(doc["hypotheses"])
            v = data.draw(st.permutations(h) | st.just(h[:-1]) | st.just(h + ["x"]) | st.just("healthy"),
                          label="value")
            doc["hypotheses"], key, ok = v, "hypotheses", v == h
        elif kind == "top level":
            v = data.draw(st.sampled_from([[], "x", 1, None, {"backends": {}}, {"backends": []}, {}]), label="doc")
            path.write_text(json.dumps(v))
            _expect_refused(lambda: load_noise_model(path), ac, "residual_noise.json", "")
            return
        else:  # not JSON, or JSON no parser should accept
            text = data.draw(st.sampled_from(["", "{", "[" * 100_000, '{"backends": ' + "1" * 5000 + "}",
                                              good[: len(good) // 2]]) | TEXT, label="text")
            path.write_text(text)
            with pytest.raises(UserInputError, match=re.escape(str(path))):
                load_noise_model(path)
            return
        if ok:
            models = load(doc)
            if kind == "detect_chi2":
                assert models[be].detect_chi2 == float(v)
        else:
            _expect_refused(lambda: load(doc), ac, "residual_noise.json", key)

    try:
        run()
    finally:
        path.write_text(good)
    _report("residual_noise.json keys", 80)


# ---- surface 3: output options of every command that writes ----------------------------------------------------------
#: (command line before the option, option, kind): "file" or "folder"
OUTPUTS = {
    "fly --log-dir": (["fly", "{work}/s.toml"], "--log-dir", "folder"),
    "demo --out-dir": (["demo"], "--out-dir", "folder"),
    "trim --out": (["trim", "--backend", "builtin", "--airspeed-mps", "25", "--altitude-m", "100"], "--out", "file"),
    "campaign --out": (["campaign", "{work}/c.toml", "--workers", "1"], "--out", "folder"),
    "calibrate --out": (["calibrate"], "--out", "file"),
    "monitor --tlog": (["monitor", "--telemetry", "{work}/t.tlog"], "--tlog", "file"),
    "alfa --out": (["alfa", str(ROOT / "tests" / "data" / "alfa-excerpt")], "--out", "folder"),
    "reproduce --out-dir": (["reproduce", "puma560-nsosm"], "--out-dir", "folder"),
    "design --bode": (["design", "--system", "{work}/sys.json"], "--bode", "file"),
}


@pytest.fixture(scope="module")
def tlog(work):
    from uav_fdi.mavlink.telemetry import TelemetryStream
    from uav_fdi.mavlink.tlog import TlogWriter
    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import parse_scenario

    fly(parse_scenario({**SCENARIO, "duration_s": 0.5}), write_log=False,
        hooks=[TelemetryStream(tlog=TlogWriter(work / "t.tlog", epoch_s=1.7e9))])
    return work / "t.tlog"


def hostile_paths(d: Path, kind: str):
    """Output paths every command must refuse before it starts."""
    limit = name_max(d)
    long_name = st.integers(limit + 1, 5000).map(lambda n: "n" * n)
    multibyte = st.integers(limit // 2 + 1, limit).map(lambda n: "\u00e9" * n)  # <= limit characters, > limit bytes
    deep = st.integers(4097 // 200 + 1, 40).map(lambda k: "/".join(["d" * 200] * k))
    nul = st.text(alphabet="ab/", max_size=4).map(lambda s: s + "\x00x")
    under_file = st.text(alphabet="abc", min_size=1, max_size=5).map(lambda s: f"{d}/a-file/{s}")
    wrong_kind = st.just(str(d / ("a-folder" if kind == "file" else "a-file")))
    where = st.sampled_from([str(d) + "/", "", "sub/"])
    name = st.one_of(long_name, multibyte, deep, nul)
    return st.one_of(st.builds(lambda w, n: w + n, where, name), under_file, wrong_kind)


def test_fuzz_output_options(work, tlog):
    d = work / "out"
    d.mkdir()
    (d / "a-file").write_text("the user's own file")
    (d / "a-folder").mkdir()
    names = sorted(OUTPUTS)
    seen = set()

    @fuzz(120)
    @given(st.data())
    def run(data):
        which = data.draw(st.sampled_from(names), label="option")
        before, opt, kind = OUTPUTS[which]
        value = data.draw(hostile_paths(d, kind), label="path")
        argv = [a.format(work=work) for a in before] + [opt, value]
        snap = snapshot(work)
        COUNTS["output options"] += 1
        seen.add(which)
        rc, out, err = cli(argv, cwd=d)
        assert rc == 2, (argv[:4], rc, err[-800:])
        line = error_line(err)
        assert line.startswith(f"error: {opt}: "), line
        assert snapshot(work) == snap, which  # nothing created, nothing of the user's changed

    run()
    _report("output options", 60)
    assert seen == set(names)


def test_fuzz_output_names_within_the_limit_are_accepted(tmp_path):
    limit = name_max(tmp_path)

    @fuzz(80)
    @given(n=st.integers(1, limit), kind=st.sampled_from(["file", "folder"]), char=st.sampled_from("a\u00e9_"),
           depth=st.integers(1, 3))
    def run(n, kind, char, depth):
        width = len(char.encode())
        name = char * max(1, n // width)
        root = Path(tempfile.mkdtemp(dir=tmp_path))
        p = root.joinpath(*[name] * depth)
        if kind == "file":
            p.parent.mkdir(parents=True, exist_ok=True)
        COUNTS["output names accepted"] += 1
        got = output_path(p, "--out", folder=kind == "folder", overwrite=True)
        assert got == p
        if kind == "folder":
            assert p.is_dir()

    run()
    _report("output names accepted", 40)


def test_an_output_name_at_the_limit_is_written(tmp_path):
    """A 255-byte name is accepted end to end (``trim --out``), a 256-byte one refused before the trim."""
    limit = name_max(tmp_path)
    ok = tmp_path / ("t" * (limit - 5) + ".json")
    rc, _, err = cli(["trim", "--backend", "builtin", "--airspeed-mps", "25", "--altitude-m", "100", "--out", ok])
    assert rc == 0, err
    assert ok.is_file()
    with pytest.raises(UserInputError, match=rf"--out: the name '.*' is {limit + 1} bytes, more than the {limit}"):
        output_path(tmp_path / ("t" * (limit - 4) + ".json"), "--out")


# ---- surface 4: reproduce puma560-nsosm step bound --------------------------------------------------------------------
def test_fuzz_reproduce_step_bound(work):
    values = st.one_of(st.floats(), st.sampled_from([1e-300, 1e300, 0.0, -1.0, 1e-4, 1e-2, 20.0, 100.0, 100.0001]),
                       st.floats(1e-6, 1e-2), st.floats(15.0, 200.0))

    @fuzz(150)
    @given(dt=values, t_end=values)
    def run(dt, t_end):
        COUNTS["reproduce steps"] += 1
        ok = all(math.isfinite(v) and v > 0 for v in (dt, t_end)) and t_end / dt <= MAX_STEPS
        if ok:
            assert step_count(dt, t_end) == int(round(t_end / dt)) <= MAX_STEPS
        else:
            with pytest.raises(UserInputError, match=r"^--(dt-s|t-end-s)"):
                step_count(dt, t_end)

    run()

    @fuzz(40)
    @given(dt=values, t_end=values)
    def cli_refused(dt, t_end):
        accepted = (math.isfinite(dt) and 0 < dt <= 1e-2 and math.isfinite(t_end) and t_end > 15.0
                    and t_end / dt <= MAX_STEPS)
        if accepted:  # flown only by the suite's reproduction test
            return
        COUNTS["reproduce steps"] += 1
        rc, _, err = cli(["reproduce", "puma560-nsosm", f"--dt-s={dt!r}", f"--t-end-s={t_end!r}",
                          "--out-dir", work / "rp"], cwd=work)
        assert rc == 2, (dt, t_end, err)
        assert re.match(r"error: --(dt-s|t-end-s)", error_line(err))

    cli_refused()
    assert not (work / "rp").exists()
    _report("reproduce steps", 100)


# ---- surface 5: the command line on bad settings files (subprocesses) -------------------------------------------------
_BAD_FILES = [
    ("fdi.toml", "logic.rms_window_s", lambda doc: _set(doc, ("logic", "rms_window_s"), 0.0)),
    ("fdi.toml", "hypothesis.beta", lambda doc: _set(doc, ("hypothesis", "beta"), 1e300)),
    ("fdi.toml", "sensors.noise_rms.phi", lambda doc: _set(doc, ("sensors", "noise_rms", "phi"), 0.0)),
    ("residual_noise.json", "backends.builtin.floors", None),
]


@pytest.mark.parametrize("name, key, change", _BAD_FILES, ids=[k for _, k, _ in _BAD_FILES])
def test_cli_refuses_bad_settings_in_one_line(work, tmp_path, name, key, change):
    ac = copy_aircraft(tmp_path / "ac")
    if name == "fdi.toml":
        doc = copy.deepcopy(FDI_DOC)
        change(doc)
        (ac / name).write_text(dumps_toml(doc))
    else:
        doc = copy.deepcopy(NOISE_DOC)
        doc["backends"]["builtin"]["floors"] = (np.asarray(doc["backends"]["builtin"]["floors"]) * 1e-300).tolist()
        (ac / name).write_text(json.dumps(doc))
    (tmp_path / "c.toml").write_text(dumps_toml({"base": {"duration_s": 10.0, "aircraft": str(ac),
                                                          "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}},
                                                 "sweep": {"seed": [1]}}))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "UAV_FDI_CACHE_DIR": "none"}
    p = subprocess.run([sys.executable, "-m", "uav_fdi.cli", "campaign", tmp_path / "c.toml", "--out", tmp_path / "o"],
                       capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    COUNTS["cli settings"] += 1
    assert p.returncode == 2, p.stderr
    line = error_line(p.stderr)
    assert re.search(re.escape(str(ac / name)) + r": " + re.escape(key) + r": ", line), line
    assert not (tmp_path / "o").exists()
