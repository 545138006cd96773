"""Observers, in three families: the UIDFO, sliding mode observers, and the robot paper's observers.

* the UIDFO in the special coordinate basis -- :mod:`.scb`, :mod:`.uidfo`, :mod:`.tuning`,
  :mod:`.discrete`, :mod:`.two_observer` (re-exported below);
* sliding mode observers -- :mod:`.smo_canonical` (canonical form), :mod:`.lmi` (the LMI regions and
  the re-checked solve), :mod:`.smo_design` (:func:`~uav_fdi.observers.smo_design.design_smo` and the
  robust reconstruction), :mod:`.smo_observer` (the discrete observer), :mod:`.smo_sensor`
  (sensor-fault reconstruction), :mod:`.smo_examples` (the book's examples); imported from their
  modules, so that the UIDFO's names do not load cvxpy;
* super-twisting and the robot paper's observers -- :mod:`.super_twisting`, :mod:`.robot_observers`
  (re-exported below);
* :mod:`.system_file` -- the ``--system`` JSON files of ``uav-fdi design``.

Public names re-exported from the submodules (imported on first use):

* :mod:`.scb` -- :func:`special_coordinate_basis`, :class:`SCB`,
  :func:`invariant_zeros_ab08nd`
* :mod:`.uidfo` -- :func:`design_uidfo`, :class:`UIDFODesign`
* :mod:`.tuning` -- :func:`closed_form_tuning`, :func:`fmincon_tuning`,
  :class:`TuningResult`
* :mod:`.discrete` -- :class:`DiscreteUIDFO`, :func:`run_discrete_uidfo`
* :mod:`.two_observer` -- :func:`design_two_observers`,
  :class:`TwoObserverDesign`, :class:`DiscreteTwoObserver`
* :mod:`.robot_observers` -- the robot fault-diagnosis paper's :class:`DetectionObserver`,
  :class:`NNObserver`, :class:`SuperTwistingObserver`, :class:`NSOSMObserver`
* :mod:`.super_twisting` -- :class:`DiscreteSuperTwisting` (implicit discretisation,
  the UAV's SOSM estimator), :func:`implicit_super_twisting`, :func:`levant_gains`

Example
-------
>>> from uav_fdi.observers import aerosonde_like_linear_model, design_two_observers
>>> A, B = aerosonde_like_linear_model()
>>> two = design_two_observers(A, B, bandwidth_rad_s=1000.0)
>>> [round(float(h), 4) for h in two.observers[0].H0.diagonal()]
[0.9999, 0.9999, 0.9999]
"""

import importlib

#: Where each public name lives; imported on first use (PEP 562), so that importing one submodule, e.g.
#: ``uav_fdi.observers.discrete`` in a flight, does not load the design tools (scipy.signal, cvxpy).
_SOURCES = {
    "SCB": "scb",
    "invariant_zeros_ab08nd": "scb",
    "match_eigenvalues": "scb",
    "observability_staircase": "scb",
    "special_coordinate_basis": "scb",
    "TuningResult": "tuning",
    "closed_form_tuning": "tuning",
    "desired_eigenvalues": "tuning",
    "fmincon_tuning": "tuning",
    "tuning_cost": "tuning",
    "DEFAULT_FREE_POLE": "uidfo",
    "UIDFODesign": "uidfo",
    "design_uidfo": "uidfo",
    "free_pole_gain": "uidfo",
    "DiscreteUIDFO": "discrete",
    "discrete_uidfo_statespace": "discrete",
    "hold_matrices": "discrete",
    "run_discrete_uidfo": "discrete",
    "DetectionObserver": "robot_observers",
    "NNObserver": "robot_observers",
    "NSOSMObserver": "robot_observers",
    "SuperTwistingObserver": "robot_observers",
    "DiscreteSuperTwisting": "super_twisting",
    "implicit_super_twisting": "super_twisting",
    "levant_gains": "super_twisting",
    "DEFAULT_GROUPS": "two_observer",
    "INPUT_NAMES": "two_observer",
    "STATE_NAMES": "two_observer",
    "DiscreteTwoObserver": "two_observer",
    "TwoObserverDesign": "two_observer",
    "aerosonde_like_linear_model": "two_observer",
    "design_two_observers": "two_observer",
    "resolve_inputs": "two_observer",
    "sensor_matrix": "two_observer",
}

__all__ = [
    "SCB", "special_coordinate_basis", "invariant_zeros_ab08nd", "match_eigenvalues",
    "observability_staircase",
    "TuningResult", "closed_form_tuning", "fmincon_tuning", "tuning_cost", "desired_eigenvalues",
    "UIDFODesign", "design_uidfo", "DEFAULT_FREE_POLE", "free_pole_gain",
    "DiscreteUIDFO", "run_discrete_uidfo", "discrete_uidfo_statespace", "hold_matrices",
    "TwoObserverDesign", "DiscreteTwoObserver", "design_two_observers", "sensor_matrix",
    "resolve_inputs", "aerosonde_like_linear_model", "STATE_NAMES", "INPUT_NAMES",
    "DEFAULT_GROUPS",
    "DetectionObserver", "NNObserver", "SuperTwistingObserver", "NSOSMObserver",
]


def __getattr__(name):
    if name in _SOURCES:
        value = getattr(importlib.import_module(f"uav_fdi.observers.{_SOURCES[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'uav_fdi.observers' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_SOURCES))
