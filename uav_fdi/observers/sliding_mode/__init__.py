"""Sliding mode observers: the Edwards-Spurgeon observer by LMIs (C. P. Tan's thesis) and super-twisting.

An observer whose output-error injection is discontinuous: once the output
error slides, the equivalent injection reconstructs the actuator (or, after
filtering, sensor) faults.

Modules
-------
canonical
    The canonical form of ``(A, M, C)`` and the existence conditions (:func:`canonical_form`,
    :class:`CanonicalForm`, :func:`check_smo_conditions`).
lmi
    The pole regions (:class:`Disc`, :class:`Strip`, :class:`Sector`, :func:`region_lmis`,
    :func:`in_region`) and the solve whose LMIs are re-checked in numpy.
design
    The chapter 4 design (:func:`design_smo`): a structure-constrained Kalman filter, optionally
    modified and with pole regions; its result :class:`SMODesign`.
robust_reconstruction
    The chapter 6 design (:func:`design_smo_robust`): robust actuator fault reconstruction, the L2
    gain from an uncertainty to the reconstruction error minimised.
observer
    The discrete observer with an implicit injection (:class:`DiscreteSMO`, :func:`run_smo`,
    :func:`smo_estimator`).
sensor
    Sensor-fault reconstruction by filtering (:func:`augment_single`, :func:`augment_secondary`,
    :func:`augment_filtered_once`, :func:`design_sensor_smo_robust`).
super_twisting
    The implicit super-twisting (second-order sliding mode) observer the UAV's SOSM estimator
    flies (:class:`DiscreteSuperTwisting`, :func:`implicit_super_twisting`, :func:`levant_gains`).
examples
    The thesis' published examples, as printed (imported from the module, not re-exported).

Every name is imported from its module on first use: importing the discrete observer does not
load cvxpy.

Example
-------
>>> import numpy as np
>>> from uav_fdi.observers.sliding_mode import DiscreteSMO, design_smo
>>> A = np.array([[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, -3.0]])
>>> d = design_smo(A, [[0.0], [0.0], [1.0]], [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
>>> DiscreteSMO(d, rate_hz=1000.0, rho=5.0, delta=1e-4).step(np.zeros(2)).shape
(1,)
"""

from uav_fdi.lazy import lazy_names as _lazy_names

#: Where each public name lives (a module of this package); imported on first use (PEP 562).
_SOURCES = {
    "CanonicalForm": "canonical",
    "canonical_form": "canonical",
    "check_smo_conditions": "canonical",
    "Disc": "lmi",
    "Strip": "lmi",
    "Sector": "lmi",
    "region_lmis": "lmi",
    "in_region": "lmi",
    "SMODesign": "design",
    "design_smo": "design",
    "design_smo_robust": "robust_reconstruction",
    "DiscreteSMO": "observer",
    "SMORun": "observer",
    "run_smo": "observer",
    "smo_estimator": "observer",
    "continuous_smo_rhs": "observer",
    "implicit_injection": "observer",
    "ImplicitInjection": "observer",
    "AugmentedSystem": "sensor",
    "SlidingCoordinates": "sensor",
    "augment_single": "sensor",
    "augment_secondary": "sensor",
    "augment_filtered_once": "sensor",
    "sliding_coordinates": "sensor",
    "filter_matrix": "sensor",
    "filter_signals": "sensor",
    "sensor_invariant_zeros": "sensor",
    "design_sensor_smo_robust": "sensor",
    "DiscreteSuperTwisting": "super_twisting",
    "implicit_super_twisting": "super_twisting",
    "levant_gains": "super_twisting",
}

__all__ = list(_SOURCES)


__getattr__, __dir__ = _lazy_names(__name__, {n: f"{__name__}.{m}" for n, m in _SOURCES.items()}, globals())
