"""Docstrings of the public API (python-control's ``docstrings_test.py`` in spirit).

Every public callable -- every name in a module's ``__all__`` that is a function
or class defined there -- has a docstring, and if it takes parameters, a numpydoc
``Parameters`` section (parsed with numpydoc's own parser) that names exactly the
signature's parameters (a class: its constructor's; a dataclass may list its
fields under ``Attributes`` instead).  ``*args`` and ``**kwargs`` may be left out.

The callables that do not comply yet are listed, one ``module.name`` a line, in
``tests/data/docstring_allowlist.txt``; the list may only shrink: a listed name
that complies (or no longer exists) fails the suite until it is struck off.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import warnings
from pathlib import Path

import pytest
from numpydoc.docscrape import ClassDoc, FunctionDoc

import uav_fdi

MODULES = sorted(m.name for m in pkgutil.walk_packages(uav_fdi.__path__, "uav_fdi.")
                 if not m.name.endswith("__main__") and not m.name.split(".")[1].endswith("_data"))


ALLOWLIST_FILE = Path(__file__).resolve().parent / "data" / "docstring_allowlist.txt"


def _allowlist() -> set[str]:
    lines = (ln.strip() for ln in ALLOWLIST_FILE.read_text().splitlines())
    return {ln for ln in lines if ln and not ln.startswith("#")}


ALLOWED = _allowlist()


def _public(mod):
    for name in getattr(mod, "__all__", ()):
        obj = getattr(mod, name, None)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == mod.__name__:
            yield name, obj


def _documented(obj, section: str = "Parameters") -> list:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpydoc warns about the "Example" (singular) heading used here
        # only the sections written in the docstring: numpydoc would fill an empty Attributes with the properties
        doc = ClassDoc(obj, config={"show_class_members": False}) if inspect.isclass(obj) else FunctionDoc(obj)
    names = []
    for p in doc[section]:
        names += [n.strip().lstrip("*") for n in p.name.split(",")]
    return names


def _problems(obj) -> str:
    """What is wrong with one public callable's docstring; empty if nothing."""
    if not inspect.getdoc(obj):
        return "no docstring"
    try:
        sig = inspect.signature(obj)
    except ValueError:  # an exception class with the built-in constructor: no parameters of its own
        return ""
    params = [p for p, v in sig.parameters.items() if p not in ("self", "cls")
              and v.kind not in (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)]
    documented = _documented(obj)
    fields = _documented(obj, "Attributes") if dataclasses.is_dataclass(obj) else []
    missing = [p for p in params if p not in documented and p not in fields]
    unknown = [p for p in documented if p not in sig.parameters]
    if params and not documented and not fields:
        return f"no Parameters section for {params}"
    if missing or unknown:
        return f"parameters not documented {missing}, documented but not in the signature {unknown}"
    return ""


@pytest.mark.parametrize("name", MODULES)
def test_public_names_have_docstrings_that_match_their_signatures(name):
    mod = importlib.import_module(name)
    bad = {f"{name}.{attr}": _problems(obj) for attr, obj in _public(mod)}
    bad = {k: v for k, v in bad.items() if v and k not in ALLOWED}
    assert not bad, "\n".join(f"{k}: {v}" for k, v in bad.items())


def test_the_allow_list_only_shrinks():
    public = {f"{name}.{attr}": obj for name in MODULES for attr, obj in _public(importlib.import_module(name))}
    gone = sorted(ALLOWED - set(public))
    fixed = sorted(k for k in ALLOWED & set(public) if not _problems(public[k]))
    assert not gone and not fixed, (f"strike these off {ALLOWLIST_FILE.name}: no longer public {gone}, "
                                    f"documented now {fixed}")


@pytest.mark.parametrize("obj, problem", [
    (lambda x, y=1: None, "no docstring"),
    (dataclasses.make_dataclass("Point", ["x", "y"], namespace={"__doc__": "A point."}),
     r"no Parameters section for ['x', 'y']"),
    (dataclasses.make_dataclass("Point", ["x", "y"], namespace={
        "__doc__": "A point.\n\nAttributes\n----------\nx, y : float\n    Coordinates.\n"}), ""),
])
def test_the_check_finds_what_is_missing(obj, problem):
    assert _problems(obj) == problem


def test_the_check_finds_a_wrong_name():
    def f(a, b, *args, **kwargs):
        """Sum.

        Parameters
        ----------
        a : float
            One.
        c : float
            Not a parameter.
        """

    assert _problems(f) == "parameters not documented ['b'], documented but not in the signature ['c']"

    def g(a, *args):
        """Sum.

        Parameters
        ----------
        a : float
            One.
        """

    assert _problems(g) == ""


def test_the_check_sees_the_numpydoc_sections():
    from uav_fdi.observers.sliding_mode.design import design_smo

    assert {"A", "M", "C", "w_coordinates"} <= set(_documented(design_smo))
