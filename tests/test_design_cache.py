"""The design cache (uav_fdi.design_cache): served copies, the invalidation rule, the disk folder's safety."""

from __future__ import annotations

import os
import shutil
import warnings

import numpy as np
import pytest

from uav_fdi import design_cache as dc
from uav_fdi.aircraft.params import aircraft_root
from uav_fdi.dynamics.builtin import BuiltinBackend
from uav_fdi.runtime.loop import fly, trim_plant
from uav_fdi.runtime.scenario import parse_scenario


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    """An empty cache (memory and a private disk folder of this test)."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("UAV_FDI_CACHE_DIR", str(folder))
    dc.clear()
    yield folder
    dc.clear()


def _builds(counter):
    def build():
        counter.append(1)
        return {"value": np.arange(3.0), "n": len(counter)}
    return build


def test_second_call_is_served_from_memory_then_from_disk(cache):
    calls = []
    a = dc.cached("unit", {"x": 1.5}, _builds(calls))
    b = dc.cached("unit", {"x": 1.5}, _builds(calls))
    assert len(calls) == 1 and dc.stats["memory"] == 1 and dc.stats["written"] == 1
    assert a["n"] == b["n"] == 1 and np.array_equal(a["value"], b["value"])
    assert a is not b and a["value"] is not b["value"]  # copies: a caller may change its own
    a["value"][0] = 99.0
    assert dc.cached("unit", {"x": 1.5}, _builds(calls))["value"][0] == 0.0
    dc.clear()  # a new process: memory empty, disk kept
    c = dc.cached("unit", {"x": 1.5}, _builds(calls))
    assert len(calls) == 1 and dc.stats["disk"] == 1 and c["n"] == 1


def test_params_files_and_code_are_in_the_key(cache, tmp_path, monkeypatch):
    calls = []
    f = tmp_path / "data.txt"
    f.write_text("one")
    dc.cached("unit", {"x": 1}, _builds(calls), files=[f])
    dc.cached("unit", {"x": 2}, _builds(calls), files=[f])
    assert len(calls) == 2
    f.write_text("two")  # the same parameters, another file content
    dc.cached("unit", {"x": 1}, _builds(calls), files=[f])
    assert len(calls) == 3
    monkeypatch.setattr(dc, "_CODE_DIGEST", "another version of the package")
    dc.cached("unit", {"x": 1}, _builds(calls), files=[f])
    assert len(calls) == 4
    assert dc.stats["memory"] == 0 and dc.stats["disk"] == 0


def test_a_torn_or_foreign_entry_is_rebuilt_and_replaced(cache):
    calls = []
    dc.cached("unit", {"x": 3}, _builds(calls))
    (entry,) = cache.glob("unit-*.pickle")
    entry.write_bytes(entry.read_bytes()[:20])  # torn
    dc.clear()
    assert dc.cached("unit", {"x": 3}, _builds(calls))["n"] == 2 and dc.stats["written"] == 1
    dc.clear()
    assert dc.cached("unit", {"x": 3}, _builds(calls))["n"] == 2 and dc.stats["disk"] == 1


@pytest.mark.skipif(not hasattr(os, "getuid"), reason="POSIX permissions")
def test_a_folder_others_can_write_is_not_used(cache):
    cache.mkdir(parents=True)
    cache.chmod(0o777)
    calls = []
    with pytest.warns(RuntimeWarning, match="not private to this user"):
        dc.cached("unit", {"x": 4}, _builds(calls))
    assert list(cache.iterdir()) == [] and dc.stats["written"] == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # said once per process
        dc.cached("unit", {"x": 5}, _builds(calls))


def test_disabled_disk_keeps_memory(tmp_path, monkeypatch):
    monkeypatch.setenv("UAV_FDI_CACHE_DIR", "none")
    dc.clear()
    calls = []
    dc.cached("unit", {"x": 6}, _builds(calls))
    dc.cached("unit", {"x": 6}, _builds(calls))
    assert len(calls) == 1 and dc.stats["written"] == 0 and dc.cache_dir() is None
    dc.clear()


def test_an_edited_aircraft_file_gives_a_new_trim(cache, tmp_path):
    folder = tmp_path / "aerosonde-copy"
    shutil.copytree(aircraft_root() / "aerosonde", folder)
    plant = BuiltinBackend(str(folder))
    x1, u1 = trim_plant(plant, 25.0, 100.0)
    x2, u2 = trim_plant(plant, 25.0, 100.0)
    assert dc.stats["built"] == 1 and np.array_equal(x1, x2) and np.array_equal(u1, u2)
    toml = folder / "aircraft.toml"
    toml.write_text(toml.read_text() + "\n# edited\n")
    trim_plant(plant, 25.0, 100.0)
    assert dc.stats["built"] == 2


@pytest.mark.parametrize("backend", ["builtin", "jsbsim"])
def test_a_cached_start_flies_what_a_fresh_one_flies(cache, backend, monkeypatch):
    sc = parse_scenario({"name": "cache", "duration_s": 0.5, "seed": 9, "backend": backend,
                         "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                         "environment": {"turbulence": "light", "sensor_noise": True},
                         "fault": [{"actuator": "rudder", "type": "stuck_at", "t_s": 0.2, "value_deg": 3.0}]})
    first = fly(sc, write_log=False)
    built = dc.stats["built"]
    assert built == 3  # trim, autopilot, diagnosis
    dc.clear()
    second = fly(sc, write_log=False)  # all three from disk
    assert dc.stats == {"memory": 0, "disk": 3, "built": 0, "written": 0}
    third = fly(sc, write_log=False)  # and from memory
    assert dc.stats["memory"] == 3 and dc.stats["built"] == 0
    monkeypatch.setenv("UAV_FDI_CACHE_DIR", "none")
    dc.clear()
    fresh = fly(sc, write_log=False)
    for other in (second, third, first):
        for k in ("x_true", "u_bar", "u_hat", "residual", "mu"):
            np.testing.assert_array_equal(getattr(other, k), getattr(fresh, k), err_msg=k)


def test_a_warm_start_loads_no_design_library(tmp_path):
    """With the designs cached, a flight imports neither python-control nor scipy's design modules."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from uav_fdi.runtime.scenario import parse_scenario\n"
        "from uav_fdi.runtime.loop import fly\n"
        "sc = parse_scenario({'name': 'w', 'duration_s': 0.05, 'backend': 'jsbsim',\n"
        "                     'trim': {'airspeed_mps': 25.0, 'altitude_m': 100.0}})\n"
        "fly(sc, write_log=False)\n"
        "heavy = [m for m in ('control', 'scipy.signal', 'scipy.optimize', 'cvxpy') if m in sys.modules\n"
        "         and type(sys.modules[m]).__name__ != '_LazyModule']\n"
        "print(','.join(heavy) or 'none')\n")
    env = dict(os.environ, UAV_FDI_CACHE_DIR=str(tmp_path / "cache"))
    runs = [subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
            for _ in range(2)]
    assert all(r.returncode == 0 for r in runs), runs[-1].stderr[-2000:]
    assert "scipy.optimize" in runs[0].stdout  # cold: the trim and the designs ran
    assert runs[1].stdout.strip() == "none"


def test_edited_parameters_in_memory_give_a_new_trim(cache):
    import dataclasses

    from uav_fdi.aircraft.params import load_aircraft

    ac = load_aircraft("aerosonde")
    x1, _ = trim_plant(BuiltinBackend(ac), 25.0, 100.0)
    heavier = dataclasses.replace(ac, mass_kg=ac.mass_kg * 1.05)  # same files, other parameters
    x2, _ = trim_plant(BuiltinBackend(heavier), 25.0, 100.0)
    assert dc.stats["built"] == 2 and x2[1] != x1[1]  # another pitch attitude


def test_the_diagnosis_design_does_not_depend_on_the_plants_history(cache, monkeypatch):
    """A trim from the cache leaves the plant untrimmed: the observers must come out the same."""
    from uav_fdi.runtime.loop import _trim_plant, build_diagnosis, build_plant

    sc = parse_scenario({"name": "h", "duration_s": 1.0, "backend": "jsbsim", "seed": 1,
                         "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}})
    trimmed, _ = build_plant(sc, "jsbsim")
    x0, u0 = _trim_plant(trimmed, 25.0, 100.0)  # this plant has just run JSBSim's trim
    a = build_diagnosis(sc, trimmed, x0, u0)
    monkeypatch.setenv("UAV_FDI_CACHE_DIR", "none")  # b designed anew, not read back
    dc.clear()
    fresh, _ = build_plant(sc, "jsbsim")  # this one has run nothing
    b = build_diagnosis(sc, fresh, x0, u0)
    assert dc.stats["built"] == 1
    for oa, ob in zip(a.gen.observers, b.gen.observers):
        np.testing.assert_array_equal(oa._M, ob._M)
    np.testing.assert_array_equal(a.config.thresholds, b.config.thresholds)
