"""Fault detection and estimation observers of the robot fault-diagnosis paper (PUMA560).

For a system ``x' = f(q, x, tau) + eta + gamma(t - T_f) phi(q, x, tau)`` with the
whole state measured, the nominal dynamics ``f`` known and the uncertainty
``eta`` bounded, the paper's observers detect and reconstruct the fault ``phi``.

Modules
-------
fault_observers
    :class:`DetectionObserver` (the adaptive threshold, :func:`detection_threshold`),
    :class:`NNObserver` (a three-layer network), :class:`SuperTwistingObserver` (second-order
    sliding mode; :func:`sosm_gain_condition`, :func:`sosm_max_rate`, :func:`sosm_lyapunov`) and
    :class:`NSOSMObserver` (the sliding mode and the network together).

The robot itself is :mod:`uav_fdi.robots.puma560`; the paper's figures are reproduced by
``uav-fdi reproduce``.

Example
-------
>>> import numpy as np
>>> from uav_fdi.observers.robot import SuperTwistingObserver
>>> obs = SuperTwistingObserver(np.zeros(1), k1=4.0, k2=4.0, dt=1e-3)
>>> obs.estimate().shape
(1,)
"""

from uav_fdi.observers.robot.fault_observers import (DetectionObserver, NNObserver, NSOSMObserver,
                                                      SuperTwistingObserver, detection_threshold, logistic,
                                                      sosm_gain_condition, sosm_lyapunov, sosm_max_rate)

__all__ = ["DetectionObserver", "NNObserver", "SuperTwistingObserver", "NSOSMObserver", "detection_threshold",
           "sosm_gain_condition", "sosm_max_rate", "sosm_lyapunov", "logistic"]
