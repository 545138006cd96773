"""Modules loaded on first use: design-time libraries stay out of a flight's start-up.

``scipy.linalg`` and ``scipy.optimize`` take about a second to import (their
array-API set-up); a flight whose designs come from the design cache
(:mod:`uav_fdi.design_cache`) never calls them.  :func:`lazy_module` returns
the module object at once and runs its import at the first attribute access
(the standard library's :class:`importlib.util.LazyLoader`).  :func:`lazy_names`
gives a sub-package the same for its public names (PEP 562): ``import
uav_fdi.observers`` does not load cvxpy or scipy.signal until a name that needs
them is used.

Example
-------
>>> sla = lazy_module("scipy.linalg")
>>> float(sla.expm([[0.0]])[0, 0])
1.0
"""

from __future__ import annotations

import importlib
import importlib.util
import sys

__all__ = ["lazy_module", "lazy_names"]


def lazy_module(name: str):
    """The module ``name``: already imported, or registered to import at its first attribute access.

    Parameters
    ----------
    name : str
        Dotted module name, e.g. ``"scipy.linalg"``.
    """
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
    return module


def lazy_names(package: str, sources: dict, namespace: dict) -> tuple:
    """A package's module ``__getattr__`` and ``__dir__`` (PEP 562): each public name imports its module on first use.

    Parameters
    ----------
    package : str
        The package's dotted name (``__name__``), for the error message.
    sources : dict
        Public name -> dotted name of the module that defines it.
    namespace : dict
        The package's ``globals()``: a name, once loaded, is kept there.

    Examples
    --------
    >>> ns = {}
    >>> getattr_, dir_ = lazy_names("pkg", {"sqrt": "math"}, ns)
    >>> getattr_("sqrt")(4.0), "sqrt" in ns, dir_()
    (2.0, True, ['sqrt'])
    """
    def __getattr__(name):
        if name in sources:
            value = getattr(importlib.import_module(sources[name]), name)
            namespace[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(set(namespace) | set(sources))

    return __getattr__, __dir__
