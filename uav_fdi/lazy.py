"""Modules loaded on first use: design-time libraries stay out of a flight's start-up.

``scipy.linalg`` and ``scipy.optimize`` take about a second to import (their
array-API set-up); a flight whose designs come from the design cache
(:mod:`uav_fdi.design_cache`) never calls them.  :func:`lazy_module` returns
the module object at once and runs its import at the first attribute access
(the standard library's :class:`importlib.util.LazyLoader`).

Example
-------
>>> sla = lazy_module("scipy.linalg")
>>> float(sla.expm([[0.0]])[0, 0])
1.0
"""

from __future__ import annotations

import importlib.util
import sys

__all__ = ["lazy_module"]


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
