"""The package's layers and the absence of import circles (``[tool.importlinter]`` in pyproject.toml).

The contracts are checked with import-linter on the package itself, and on a
sandbox copy of it with one deliberate upward import (a function-level one,
the kind that once hid a circle) and one deliberate circle: the check must
fail on both, naming the offending import.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import uav_fdi

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(uav_fdi.__file__).resolve().parent
_LINT = "import sys; from importlinter.cli import lint_imports; sys.exit(lint_imports(config_filename='pyproject.toml', no_cache=True, no_logo=True))"


def _lint(cwd: Path, pythonpath: Path):
    env = dict(os.environ, PYTHONPATH=str(pythonpath))
    return subprocess.run([sys.executable, "-c", _LINT], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


@pytest.fixture
def sandbox(tmp_path):
    """A copy of the package and of pyproject.toml's contracts, importable from ``tmp_path``."""
    shutil.copytree(PACKAGE, tmp_path / "uav_fdi", ignore=shutil.ignore_patterns("__pycache__", "*_data"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    return tmp_path


def test_layers_and_no_circles_in_the_package():
    p = _lint(ROOT, PACKAGE.parent)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "2 kept, 0 broken" in p.stdout


def test_an_upward_import_inside_a_function_breaks_the_layers(sandbox):
    f = sandbox / "uav_fdi" / "observers" / "functional" / "uidfo.py"
    f.write_text(f.read_text() + "\n\ndef _fly_from_below():\n    from uav_fdi.runtime.loop import fly\n\n    return fly\n")
    p = _lint(sandbox, sandbox)
    assert p.returncode == 1, p.stdout + p.stderr
    assert "BROKEN" in p.stdout and "uav_fdi.observers.functional.uidfo -> uav_fdi.runtime.loop" in p.stdout, p.stdout


def test_a_circle_between_sibling_modules_breaks_the_acyclic_contract(sandbox):
    f = sandbox / "uav_fdi" / "diagnosis" / "events.py"  # hypothesis.py imports events.py
    f.write_text(f.read_text() + "\n\ndef _circle():\n    from uav_fdi.diagnosis import hypothesis\n\n    return hypothesis\n")
    p = _lint(sandbox, sandbox)
    assert p.returncode == 1, p.stdout + p.stderr
    assert "No cycles are allowed in uav_fdi.diagnosis" in p.stdout, p.stdout
