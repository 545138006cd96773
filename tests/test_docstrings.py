"""Docstrings of the public API (python-control's ``docstrings_test.py`` in spirit).

Every name in a module's ``__all__`` that is a function or class defined there
has a docstring; where it has a numpydoc ``Parameters`` section (parsed with
numpydoc's own parser), the section names exactly the signature's parameters.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import warnings

import pytest
from numpydoc.docscrape import ClassDoc, FunctionDoc

import uav_fdi

MODULES = sorted(m.name for m in pkgutil.walk_packages(uav_fdi.__path__, "uav_fdi.")
                 if not m.name.endswith("__main__") and not m.name.split(".")[1].endswith("_data"))


def _public(mod):
    for name in getattr(mod, "__all__", ()):
        obj = getattr(mod, name, None)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == mod.__name__:
            yield name, obj


def _documented(obj) -> list:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpydoc warns about the "Example" (singular) heading used here
        doc = ClassDoc(obj) if inspect.isclass(obj) else FunctionDoc(obj)
    names = []
    for p in doc["Parameters"]:
        names += [n.strip().lstrip("*") for n in p.name.split(",")]
    return names


@pytest.mark.parametrize("name", MODULES)
def test_public_names_have_docstrings_that_match_their_signatures(name):
    mod = importlib.import_module(name)
    for attr, obj in _public(mod):
        doc = inspect.getdoc(obj)
        assert doc, f"{name}.{attr} has no docstring"
        if "Parameters\n----------" not in doc:
            continue
        sig = inspect.signature(obj)
        params = [p for p, v in sig.parameters.items() if p not in ("self", "cls")
                  and v.kind not in (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)]
        documented = _documented(obj)
        missing = [p for p in params if p not in documented]
        unknown = [p for p in documented if p not in sig.parameters]
        assert not missing and not unknown, (f"{name}.{attr}: parameters not documented {missing}, "
                                             f"documented but not in the signature {unknown}")


def test_the_check_sees_the_numpydoc_sections():
    from uav_fdi.observers.smo_design import design_smo

    assert {"A", "M", "C", "w_coordinates"} <= set(_documented(design_smo))
