"""Reproductions of published results the package carries (issue 17).

* :mod:`.registry` -- name -> description and how to run it (``uav-fdi reproduce --list``);
* :mod:`.puma560_nsosm` -- the robot fault-diagnosis paper's PUMA560 simulation.
"""
