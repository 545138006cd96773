"""Observers: special coordinate basis and the UIDFO (issue 4).

Public API re-exported from the submodules:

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

Example
-------
>>> from uav_fdi.observers import aerosonde_like_linear_model, design_two_observers
>>> A, B = aerosonde_like_linear_model()
>>> two = design_two_observers(A, B, bandwidth_rad_s=1000.0)
>>> [round(float(h), 4) for h in two.observers[0].H0.diagonal()]
[0.9999, 0.9999, 0.9999]
"""

from uav_fdi.observers.scb import (SCB, invariant_zeros_ab08nd, match_eigenvalues,
                                   observability_staircase, special_coordinate_basis)
from uav_fdi.observers.tuning import (TuningResult, closed_form_tuning, desired_eigenvalues,
                                      fmincon_tuning, tuning_cost)
from uav_fdi.observers.uidfo import DEFAULT_FREE_POLE, UIDFODesign, design_uidfo, free_pole_gain
from uav_fdi.observers.discrete import (DiscreteUIDFO, discrete_uidfo_statespace, hold_matrices,
                                        run_discrete_uidfo)
from uav_fdi.observers.robot_observers import (DetectionObserver, NNObserver, NSOSMObserver,
                                               SuperTwistingObserver)
from uav_fdi.observers.two_observer import (DEFAULT_GROUPS, INPUT_NAMES, STATE_NAMES,
                                            DiscreteTwoObserver, TwoObserverDesign,
                                            aerosonde_like_linear_model, design_two_observers,
                                            resolve_inputs, sensor_matrix)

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
