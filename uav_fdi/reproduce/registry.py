"""The registry of reproductions: name -> one-line description and how to run it.

A reproduction registers a :class:`Reproduction`.  Those with ``runs_in_cli`` are run by
``uav-fdi reproduce NAME ...`` (their options and runner are in :mod:`uav_fdi.cli.reproduce`);
the others are run by the command in ``how`` (an existing sub-command, a test file or a
benchmark), which ``uav-fdi reproduce NAME`` prints.

Example
-------
>>> sorted(REGISTRY)[:2]
['puma560-nsosm', 'tan-thesis-smo']
>>> REGISTRY["uav-paper-figures"].how
'uav-fdi demo [--backend builtin|jsbsim] [--out-dir DIR]'
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Reproduction", "REGISTRY", "register"]


@dataclass(frozen=True)
class Reproduction:
    """One reproduction of published results.

    Parameters
    ----------
    name : str
        Registry key and ``uav-fdi reproduce`` sub-command.
    description : str
        One line: the source and what is reproduced.
    how : str
        The command that runs it.
    docs : str
        The document with the reproduction table.
    runs_in_cli : bool
        ``uav-fdi reproduce NAME`` runs it itself (with the options and runner of
        :mod:`uav_fdi.cli.reproduce`).
    """

    name: str
    description: str
    how: str
    docs: str = ""
    runs_in_cli: bool = False


REGISTRY: dict[str, Reproduction] = {}


def register(rep: Reproduction) -> Reproduction:
    """Add ``rep`` to the registry (a name may be registered once).

    Parameters
    ----------
    rep : Reproduction
        The reproduction.
    """
    if rep.name in REGISTRY:
        raise ValueError(f"reproduction {rep.name!r} is already registered")
    REGISTRY[rep.name] = rep
    return rep


register(Reproduction(
    name="uav-paper-figures",
    description="Bateman, Noura & Ouladsine UAV paper: right elevator locked at 0 deg at t = 40 s, detection, "
                "isolation and estimation without and with correction (Figs. 5-6)",
    how="uav-fdi demo [--backend builtin|jsbsim] [--out-dir DIR]",
    docs="docs/diagnosis.md"))

register(Reproduction(
    name="tan-thesis-smo",
    description="C. P. Tan's thesis: sliding-mode observer LMI designs of the 7th-order aircraft (sections "
                "4.9.1-4.9.6) and the VTOL reconstruction (6.6.1), against the printed tables",
    how="python -m pytest -q tests/test_smo.py tests/test_smo_runtime.py; python benchmarks/bench_smo.py",
    docs="docs/smo-reproduction.md"))


register(Reproduction(
    name="puma560-nsosm",
    description="Robot fault-diagnosis paper (NSOSM, Int. J. Precis. Eng. Manuf. 2013): PUMA560 fault phi1/phi2 "
                "reconstruction by NN, SOSM and NSOSM observers (Figs. 3-9)",
    how="uav-fdi reproduce puma560-nsosm [--fault phi1|phi2] [--json] [--out-dir DIR]",
    docs="docs/robot-observers.md",
    runs_in_cli=True))
