"""The package's public face: ``from uav_fdi import fly, ...``, loaded on first use."""

from __future__ import annotations

import importlib
import inspect
import json
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

import uav_fdi

ROOT = Path(__file__).resolve().parents[1]

#: What the README and the package docstring promise a library user, at the least.
PROMISED = {"Scenario", "load_scenario", "parse_scenario", "fly", "fly_batch", "run_campaign", "load_campaign",
            "DiagnosisConfig", "load_fdi_defaults", "trim", "linearize", "trim_and_linearize", "design_uidfo",
            "Diagnosis", "load_aircraft", "FlightResult"}


def test_the_promised_names_are_public():
    assert PROMISED <= set(uav_fdi.__all__)
    assert len(uav_fdi.__all__) == len(set(uav_fdi.__all__))
    assert set(uav_fdi.__all__) <= set(dir(uav_fdi))


@pytest.mark.parametrize("name", [n for n in uav_fdi.__all__ if n != "__version__"])
def test_every_public_name_is_the_object_of_its_home_module(name):
    obj = getattr(uav_fdi, name)
    assert inspect.isfunction(obj) or inspect.isclass(obj)
    home = importlib.import_module(obj.__module__)
    assert getattr(home, name) is obj
    assert name in getattr(home, "__all__", ()), f"{obj.__module__}.__all__ does not list {name}"
    assert obj.__module__ == uav_fdi._SOURCES[name]


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="module 'uav_fdi' has no attribute 'fly_to_the_moon'"):
        uav_fdi.fly_to_the_moon  # noqa: B018
    with pytest.raises(ImportError, match="cannot import name 'fly_to_the_moon'"):
        from uav_fdi import fly_to_the_moon  # noqa: F401


def _modules_after(code: str) -> set:
    out = subprocess.run([sys.executable, "-c", code + "\nimport json, sys; print(json.dumps(sorted(sys.modules)))"],
                         capture_output=True, text=True, cwd=ROOT, check=True).stdout
    return set(json.loads(out.splitlines()[-1]))


HEAVY = ("jsbsim", "cvxpy", "control", "scipy.signal")


def test_import_uav_fdi_loads_no_design_or_simulation_library():
    loaded = _modules_after("import uav_fdi")
    assert not [m for m in HEAVY if m in loaded]
    assert not [m for m in loaded if m.startswith("uav_fdi.")]  # nothing but the package itself


def test_a_name_loads_its_module_on_first_use():
    loaded = _modules_after("import uav_fdi\nuav_fdi.load_aircraft")
    assert "uav_fdi.aircraft.params" in loaded
    assert "uav_fdi.runtime.loop" not in loaded


PACKAGES = sorted(m.name for m in pkgutil.iter_modules(uav_fdi.__path__, "uav_fdi.") if m.ispkg)
#: Packages whose ``__init__`` has no ``__all__`` yet; the set may only shrink.
WITHOUT_ALL: set = set()


def test_the_packages_are_found():
    assert {"uav_fdi.runtime", "uav_fdi.observers", "uav_fdi.cli"} <= set(PACKAGES)


@pytest.mark.parametrize("name", PACKAGES)
def test_every_package_declares_its_public_names(name):
    mod = importlib.import_module(name)
    if name in WITHOUT_ALL:
        assert not hasattr(mod, "__all__"), f"{name} has an __all__ now: strike it off WITHOUT_ALL"
        return
    assert isinstance(mod.__all__, list) and len(set(mod.__all__)) == len(mod.__all__)
    missing = [n for n in mod.__all__ if not hasattr(mod, n)]
    assert not missing, f"{name}.__all__ names what it does not have: {missing}"
    if not mod.__all__:  # then the docstring says where the package's things are: every module named
        unnamed = [m.name for m in pkgutil.iter_modules(mod.__path__)
                   if not m.name.startswith("_") and not re.search(rf"\b{m.name}\b", mod.__doc__ or "")]
        assert not unnamed, f"{name} exports nothing and its docstring does not name {unnamed}"
