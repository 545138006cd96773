"""pyproject's explicit package list covers every sub-package of the source tree."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        ".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "uav_fdi").rglob("__init__.py")
    }
    assert found | {"uav_fdi.aircraft_data", "uav_fdi.scenarios_data", "uav_fdi.trim_data"} == listed


def test_aircraft_data_is_shipped():
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    files = globs["uav_fdi.aircraft_data"]
    base = ROOT / "aircraft"
    shipped = {p for g in files for p in base.glob(g)}
    needed = {p for p in base.rglob("*") if p.is_file()}
    assert needed <= shipped, sorted(map(str, needed - shipped))
