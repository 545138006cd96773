"""Reproductions of published results the package carries.

The package exports nothing itself; its modules do (each has an ``__all__``):

* :mod:`.registry` -- name -> description and how to run it (``uav-fdi reproduce --list``);
* :mod:`.puma560_nsosm` -- the robot fault-diagnosis paper's PUMA560 simulation;
* :mod:`.puma560_plots` -- its figures, like the paper's Figs. 3-9.
"""

__all__: list[str] = []
