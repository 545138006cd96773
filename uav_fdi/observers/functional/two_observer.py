"""Two-observer configuration of the UAV paper (eqs. 11-12).

The six inputs ``U = [throttle, aileron_right, aileron_left, elevator_right,
elevator_left, rudder]`` cannot all be estimated by one UIDFO (B is rank
deficient: split surfaces).  Two observers are used::

    observer 1: estimates u1 = [throttle, aileron_right, elevator_right] (G = B1)
                from y and the known u2 = [aileron_left, elevator_left, rudder] (B2)
    observer 2: the reverse

Grouping and sensor set are configurable.  The default sensor set is C = I
(all nine states ``[phi, theta, V, alpha, beta, p, q, r, Z]`` measured), for
which the SCB is trivial (n_a = 0, n_b = 6, n_d = 3); :func:`sensor_matrix`
builds reduced sets (e.g. without the beta vane) where it is not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uav_fdi import defaults
from uav_fdi.errors import UserInputError
from uav_fdi.observers.functional.discrete import DiscreteUIDFO
from uav_fdi.observers.functional.uidfo import design_uidfo

__all__ = [
    "STATE_NAMES",
    "INPUT_NAMES",
    "DEFAULT_GROUPS",
    "TwoObserverDesign",
    "DiscreteTwoObserver",
    "design_two_observers",
    "sensor_matrix",
    "resolve_inputs",
    "aerosonde_like_linear_model",
]

STATE_NAMES = ("phi", "theta", "V", "alpha", "beta", "p", "q", "r", "Z")
INPUT_NAMES = ("throttle", "aileron_right", "aileron_left", "elevator_right",
               "elevator_left", "rudder")
#: Paper grouping: observer 1 estimates group 0, observer 2 group 1.
DEFAULT_GROUPS = (("throttle", "aileron_right", "elevator_right"),
                  ("aileron_left", "elevator_left", "rudder"))


def aerosonde_like_linear_model():
    """A 9-state, 6-input linear model of an Aerosonde-class split-surface UAV.

    The matrices are the level-flight linearisation printed in the reference
    noise study (uidfo-noise-study.md, Q1; 4-digit values; SI units, rad,
    throttle as a fraction).  It is an aircraft-like example for tests,
    examples and benchmarks, not the package's aircraft model.

    Returns
    -------
    (A, B) : (ndarray, ndarray)
        9 x 9 and 9 x 6, states :data:`STATE_NAMES`, inputs :data:`INPUT_NAMES`.

    Example
    -------
    >>> A, B = aerosonde_like_linear_model()
    >>> A.shape, B.shape
    ((9, 9), (9, 6))
    """
    A = np.array([
        [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0497, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, -9.81, -0.075, 7.1388, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, -0.0312, -4.4841, 0.0, 0.0, 0.9761, 0.0, 0.0],
        [0.3919, 0.0, 0.0, 0.0, -0.7768, 0.0497, 0.0, -0.9988, 0.0],
        [0.0, 0.0, 0.0, 0.0, -96.6687, -22.6289, 0.0, 10.905, 0.0],
        [0.0, 0.0, 0.0, -99.9474, 0.0, 0.0, -5.2947, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 19.5769, -0.1151, 0.0, -1.2277, 0.0],
        [0.0, -25.0, 0.0, 25.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    B = np.array([
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.9067, -0.2972, -0.2972, -0.1338, -0.1338, 0.0],
        [-0.0038, -0.2378, -0.2378, -0.0515, -0.0515, 0.0],
        [0.0, -0.0297, 0.0297, 0.0, 0.0, 0.1506],
        [0.0, -65.4418, 65.4418, -5.2079, 5.2079, -1.7964],
        [0.0, -1.8239, -1.8239, -18.0562, -18.0562, 0.0],
        [0.0, -2.5059, 2.5059, -0.3565, 0.3565, -24.8813],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    return A, B


def sensor_matrix(measured=None, state_names=STATE_NAMES):
    """Selection matrix C of the measured states.

    Parameters
    ----------
    measured : sequence of str, optional
        Names of the measured states, default all (C = I).
    state_names : sequence of str
        Names of the model states.

    Returns
    -------
    ndarray
        ``len(measured) x len(state_names)`` selection matrix.

    Example
    -------
    >>> sensor_matrix([s for s in STATE_NAMES if s != "beta"]).shape
    (8, 9)
    """
    names = list(state_names)
    if measured is None:
        return np.eye(len(names))
    idx = []
    for m in measured:
        if m not in names:
            raise UserInputError(f"measured state {m!r} is not a model state; choose from {names}")
        idx.append(names.index(m))
    if len(set(idx)) != len(idx):
        raise UserInputError(f"measured states repeat a name: {list(measured)}")
    return np.eye(len(names))[idx]


def resolve_inputs(names_or_indices, input_names):
    """Column indices of inputs given by name or index.

    Parameters
    ----------
    names_or_indices : sequence of str or int
        The inputs, by name or column index.
    input_names : sequence of str
        The names of the columns.

    Example
    -------
    >>> resolve_inputs(["throttle", 3], INPUT_NAMES)
    [0, 3]
    """
    names = list(input_names)
    out = []
    for item in names_or_indices:
        if isinstance(item, (int, np.integer)):
            if not 0 <= int(item) < len(names):
                raise UserInputError(f"input index {item} out of range 0..{len(names) - 1}")
            out.append(int(item))
        elif item in names:
            out.append(names.index(item))
        else:
            raise UserInputError(f"unknown input {item!r}; choose from {names}")
    if len(set(out)) != len(out):
        raise UserInputError(f"an input is listed twice: {list(names_or_indices)}")
    return out


@dataclass
class TwoObserverDesign:
    """The two UIDFOs of eqs. (11)-(12).

    Attributes
    ----------
    observers : tuple of UIDFODesign
        Observer 1 and observer 2.
    groups : tuple of list of int
        Input columns estimated by each observer (the other group is known).
    input_names, state_names : tuple of str
    C : ndarray
        The sensor matrix used by both.

    Example
    -------
    >>> A, B = aerosonde_like_linear_model()
    >>> two = design_two_observers(A, B)
    >>> two.observers[0].estimated_names
    ['throttle', 'aileron_right', 'elevator_right']
    """

    observers: tuple
    groups: tuple
    input_names: tuple
    state_names: tuple
    C: np.ndarray

    def discrete(self, rate_hz=defaults.RATE_HZ, **kwargs):
        """A :class:`DiscreteTwoObserver` at ``rate_hz``."""
        return DiscreteTwoObserver(self, rate_hz=rate_hz, **kwargs)


def design_two_observers(A, B, C=None, *, groups=DEFAULT_GROUPS, input_names=INPUT_NAMES,
                         state_names=STATE_NAMES, bandwidth_rad_s=defaults.STANDALONE_UIDFO_BANDWIDTH_RAD_S,
                         per_observer_bandwidths=None, **design_kwargs):
    """Design the paper's two observers for x' = A x + B u, y = C x.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
        All inputs; each group's columns play G in one observer and
        B_known in the other.
    C : (p, n) array_like, optional
        Sensor matrix, default identity.
    groups : pair of sequences
        Input names (or indices) estimated by observer 1 and observer 2;
        together they must cover every input exactly once.
    input_names, state_names : sequence of str
    bandwidth_rad_s : float or sequence
        One value for all channels or one per channel of a group (both observers).
    per_observer_bandwidths : pair, optional
        ``(bw_observer1, bw_observer2)``, overriding ``bandwidth_rad_s``.
    **design_kwargs
        Passed to :func:`design_uidfo` (tuning, free_poles, f, gamma ...).

    Returns
    -------
    TwoObserverDesign

    Example
    -------
    >>> A, B = aerosonde_like_linear_model()
    >>> two = design_two_observers(A, B, bandwidth_rad_s=10.0)
    >>> two.observers[1].scb.dims["b"]
    6
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    if len(input_names) != m:
        raise UserInputError(f"input_names has {len(input_names)} names for {m} columns of B")
    C = np.eye(n) if C is None else np.asarray(C, dtype=float)
    if len(groups) != 2:
        raise UserInputError("groups must be a pair (observer 1 inputs, observer 2 inputs)")
    g = [resolve_inputs(grp, input_names) for grp in groups]
    if sorted(g[0] + g[1]) != list(range(m)):
        raise UserInputError(
            f"groups must split all {m} inputs into two disjoint sets; got {list(groups)}")
    bws = (bandwidth_rad_s, bandwidth_rad_s) if per_observer_bandwidths is None \
        else tuple(per_observer_bandwidths)
    if len(bws) != 2:
        raise UserInputError("per_observer_bandwidths must be a pair (observer 1, observer 2)")
    obs = []
    for k in range(2):
        est, known = g[k], g[1 - k]
        obs.append(design_uidfo(A, B[:, est], C, B[:, known], bandwidth_rad_s=bws[k],
                                estimated_names=[input_names[i] for i in est],
                                known_names=[input_names[i] for i in known], **design_kwargs))
    return TwoObserverDesign(observers=tuple(obs), groups=(g[0], g[1]),
                             input_names=tuple(input_names), state_names=tuple(state_names), C=C)


class DiscreteTwoObserver:
    """Both observers of eqs. (11)-(12) discretised at one rate.

    Each observer receives the measurement and the *commanded* inputs of the
    other group (or any replacement, e.g. an estimate after isolation).

    Parameters
    ----------
    design : TwoObserverDesign
    rate_hz : float
    **kwargs
        Passed to :class:`DiscreteUIDFO` (y_hold, u_hold).

    Example
    -------
    >>> A, B = aerosonde_like_linear_model()
    >>> bank = design_two_observers(A, B, bandwidth_rad_s=10.0).discrete(100.0)
    >>> bank.step(np.zeros(9), np.zeros(6)).shape
    (6,)
    """

    def __init__(self, design, rate_hz=defaults.RATE_HZ, **kwargs):
        self.design = design
        self.observers = tuple(DiscreteUIDFO(o, rate_hz=rate_hz, **kwargs)
                               for o in design.observers)

    def reset(self):
        """Forget the state of both observers."""
        for o in self.observers:
            o.reset()

    def step(self, y, u_commanded):
        """One sample: returns the 6-vector of estimates (input order).

        Parameters
        ----------
        y : (p,) array_like
            Measurement at this sample.
        u_commanded : (m,) array_like
            Commanded inputs held over the interval that just ended; each
            observer takes the other group's entries as known.
        """
        u = np.asarray(u_commanded, dtype=float)
        out = np.zeros(u.shape[0])
        g = self.design.groups
        for k in range(2):
            out[g[k]] = self.observers[k].step(y, u[g[1 - k]])
        return out
