"""Unknown input decoupled functional observers (UIDFO) in the special coordinate basis.

The observers of the UAV paper: each estimates a group of actuator positions
(unknown inputs) from the measured state, decoupled from the other inputs.

Modules
-------
scb
    The special coordinate basis of ``(A, G, C)`` (:func:`special_coordinate_basis`, :class:`SCB`),
    invariant zeros (:func:`invariant_zeros_ab08nd`), the observability staircase.
uidfo
    The UIDFO design (:func:`design_uidfo`, :class:`UIDFODesign`): the gains ``F T L N W P`` in
    the special coordinate basis, with the existence checks.
tuning
    The choice of the free parameters: closed form (:func:`closed_form_tuning`) or by
    optimisation (:func:`fmincon_tuning`).
discrete
    The exact discretisation the flight runs (:class:`DiscreteUIDFO`, :func:`run_discrete_uidfo`,
    :func:`hold_matrices`).
two_observer
    The two-observer bank of the paper, one per actuator group (:func:`design_two_observers`,
    :class:`DiscreteTwoObserver`), and the aircraft's state and input names.

Every name is imported from its module on first use, so importing one module (e.g. the
discrete observer in a flight) does not load the design tools.

Example
-------
>>> import numpy as np
>>> from uav_fdi.observers.functional import design_uidfo
>>> A = np.array([[-1.0, 1.0], [0.0, -2.0]])
>>> d = design_uidfo(A, np.array([[0.0], [1.0]]), np.eye(2), bandwidth_rad_s=10.0)
>>> d.F.shape[0] >= 1
True
"""

from uav_fdi.lazy import lazy_names as _lazy_names

#: Where each public name lives (a module of this package); imported on first use (PEP 562).
_SOURCES = {
    "SCB": "scb",
    "special_coordinate_basis": "scb",
    "invariant_zeros_ab08nd": "scb",
    "as_matrix": "scb",
    "match_eigenvalues": "scb",
    "observability_staircase": "scb",
    "UIDFODesign": "uidfo",
    "design_uidfo": "uidfo",
    "DEFAULT_FREE_POLE": "uidfo",
    "free_pole_gain": "uidfo",
    "TuningResult": "tuning",
    "closed_form_tuning": "tuning",
    "fmincon_tuning": "tuning",
    "tuning_cost": "tuning",
    "error_block_eigenvalues": "tuning",
    "H0_from_tuning": "tuning",
    "desired_eigenvalues": "tuning",
    "hold_matrices": "discrete",
    "DiscreteUIDFO": "discrete",
    "run_discrete_uidfo": "discrete",
    "discrete_uidfo_statespace": "discrete",
    "STATE_NAMES": "two_observer",
    "INPUT_NAMES": "two_observer",
    "DEFAULT_GROUPS": "two_observer",
    "TwoObserverDesign": "two_observer",
    "DiscreteTwoObserver": "two_observer",
    "design_two_observers": "two_observer",
    "sensor_matrix": "two_observer",
    "resolve_inputs": "two_observer",
    "aerosonde_like_linear_model": "two_observer",
}

__all__ = list(_SOURCES)


__getattr__, __dir__ = _lazy_names(__name__, {n: f"{__name__}.{m}" for n, m in _SOURCES.items()}, globals())
