"""Observers, in three families, one sub-package each.

* :mod:`.functional` -- the unknown input decoupled functional observers (UIDFO) of the UAV
  paper, in the special coordinate basis: :mod:`~.functional.scb` (the basis, invariant zeros),
  :mod:`~.functional.uidfo` (the design), :mod:`~.functional.tuning` (its free parameters),
  :mod:`~.functional.discrete` (the discrete observer a flight runs), :mod:`~.functional.two_observer`
  (the two-observer bank);
* :mod:`.sliding_mode` -- sliding mode observers after C. P. Tan's thesis:
  :mod:`~.sliding_mode.canonical` (canonical form), :mod:`~.sliding_mode.lmi` (pole regions, the
  re-checked LMI solve), :mod:`~.sliding_mode.design` (the chapter 4 design :func:`design_smo`),
  :mod:`~.sliding_mode.robust_reconstruction` (the chapter 6 robust fault reconstruction),
  :mod:`~.sliding_mode.observer` (the discrete observer), :mod:`~.sliding_mode.sensor` (sensor-fault
  reconstruction), :mod:`~.sliding_mode.examples` (the thesis' examples), and
  :mod:`~.sliding_mode.super_twisting` (the implicit super-twisting observer of the UAV's SOSM
  estimator);
* :mod:`.robot` -- the detection, neural-network, super-twisting and NSOSM observers of the robot
  fault-diagnosis paper (PUMA560), in :mod:`~.robot.fault_observers`.

Public names re-exported here (imported on first use, so that importing one module, e.g. the
discrete UIDFO in a flight, does not load the design tools; the sliding mode design names are
imported from :mod:`.sliding_mode`, so that the UIDFO's names do not load cvxpy):

* from :mod:`.functional` -- :func:`special_coordinate_basis`, :class:`SCB`,
  :func:`invariant_zeros_ab08nd`, :func:`design_uidfo`, :class:`UIDFODesign`,
  :func:`closed_form_tuning`, :func:`fmincon_tuning`, :class:`TuningResult`,
  :class:`DiscreteUIDFO`, :func:`run_discrete_uidfo`, :func:`design_two_observers`,
  :class:`TwoObserverDesign`, :class:`DiscreteTwoObserver`, ...
* from :mod:`.robot` -- :class:`DetectionObserver`, :class:`NNObserver`,
  :class:`SuperTwistingObserver`, :class:`NSOSMObserver`
* from :mod:`.sliding_mode` -- :class:`DiscreteSuperTwisting` (implicit discretisation,
  the UAV's SOSM estimator), :func:`implicit_super_twisting`, :func:`levant_gains`

Example
-------
>>> from uav_fdi.observers import aerosonde_like_linear_model, design_two_observers
>>> A, B = aerosonde_like_linear_model()
>>> two = design_two_observers(A, B, bandwidth_rad_s=1000.0)
>>> [round(float(h), 4) for h in two.observers[0].H0.diagonal()]
[0.9999, 0.9999, 0.9999]
"""

from uav_fdi.lazy import lazy_names as _lazy_names

#: Where each public name lives; imported on first use (PEP 562), so that importing one submodule, e.g.
#: ``uav_fdi.observers.functional.discrete`` in a flight, does not load the design tools (scipy.signal, cvxpy).
_SOURCES = {
    "SCB": "uav_fdi.observers.functional.scb",
    "invariant_zeros_ab08nd": "uav_fdi.observers.functional.scb",
    "match_eigenvalues": "uav_fdi.observers.functional.scb",
    "observability_staircase": "uav_fdi.observers.functional.scb",
    "special_coordinate_basis": "uav_fdi.observers.functional.scb",
    "TuningResult": "uav_fdi.observers.functional.tuning",
    "closed_form_tuning": "uav_fdi.observers.functional.tuning",
    "desired_eigenvalues": "uav_fdi.observers.functional.tuning",
    "fmincon_tuning": "uav_fdi.observers.functional.tuning",
    "tuning_cost": "uav_fdi.observers.functional.tuning",
    "DEFAULT_FREE_POLE": "uav_fdi.observers.functional.uidfo",
    "UIDFODesign": "uav_fdi.observers.functional.uidfo",
    "design_uidfo": "uav_fdi.observers.functional.uidfo",
    "free_pole_gain": "uav_fdi.observers.functional.uidfo",
    "DiscreteUIDFO": "uav_fdi.observers.functional.discrete",
    "discrete_uidfo_statespace": "uav_fdi.observers.functional.discrete",
    "hold_matrices": "uav_fdi.observers.functional.discrete",
    "run_discrete_uidfo": "uav_fdi.observers.functional.discrete",
    "DetectionObserver": "uav_fdi.observers.robot.fault_observers",
    "NNObserver": "uav_fdi.observers.robot.fault_observers",
    "NSOSMObserver": "uav_fdi.observers.robot.fault_observers",
    "SuperTwistingObserver": "uav_fdi.observers.robot.fault_observers",
    "DiscreteSuperTwisting": "uav_fdi.observers.sliding_mode.super_twisting",
    "implicit_super_twisting": "uav_fdi.observers.sliding_mode.super_twisting",
    "levant_gains": "uav_fdi.observers.sliding_mode.super_twisting",
    "DEFAULT_GROUPS": "uav_fdi.observers.functional.two_observer",
    "INPUT_NAMES": "uav_fdi.observers.functional.two_observer",
    "STATE_NAMES": "uav_fdi.observers.functional.two_observer",
    "DiscreteTwoObserver": "uav_fdi.observers.functional.two_observer",
    "TwoObserverDesign": "uav_fdi.observers.functional.two_observer",
    "aerosonde_like_linear_model": "uav_fdi.observers.functional.two_observer",
    "design_two_observers": "uav_fdi.observers.functional.two_observer",
    "resolve_inputs": "uav_fdi.observers.functional.two_observer",
    "sensor_matrix": "uav_fdi.observers.functional.two_observer",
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


__getattr__, __dir__ = _lazy_names(__name__, _SOURCES, globals())
