"""Every docstring example of the package runs and prints what it shows (numpydoc ``Example`` sections).

One test per module, found by walking the installed package, so a new module's
examples are run without being listed here.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import uav_fdi

MODULES = sorted(m.name for m in pkgutil.walk_packages(uav_fdi.__path__, "uav_fdi.")
                 if not m.name.endswith("__main__") and not m.name.split(".")[1].endswith("_data"))


def test_every_package_module_is_found():
    assert {"uav_fdi.cli.main", "uav_fdi.diagnosis.hypothesis", "uav_fdi.studies.calibrate"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS, verbose=False)
    assert res.failed == 0, f"{res.failed} of {res.attempted} examples of {name} failed (output above)"
