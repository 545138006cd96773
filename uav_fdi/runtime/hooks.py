"""Per-step observers of a flight: what the runtime loop tells outputs (MAVLink, pacing) while it flies.

A hook is any object with some of these methods (missing ones are skipped):

``on_start(flight)``
    once, before the first step; ``flight`` is a :class:`FlightStart`.
``on_step(sample)``
    once per step, after the diagnosis and the autopilot ran; ``sample`` is a
    :class:`StepSample` (arrays are the loop's own: copy what you keep).
``on_finish(result)``
    once, with the :class:`~uav_fdi.runtime.loop.FlightResult` (summary filled,
    log not yet written), also when the flight aborted.

Hooks must not raise for transient trouble (an unreachable port); they count
and report it instead.  An exception from a hook ends the flight.

Example
-------
>>> from uav_fdi.runtime.scenario import parse_scenario
>>> from uav_fdi.runtime.loop import fly
>>> class Count:
...     n = 0
...     def on_step(self, sample):
...         self.n += 1
>>> c = Count()
>>> _ = fly(parse_scenario({"name": "doc", "duration_s": 0.5, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}),
...         write_log=False, hooks=[c])
>>> c.n
50
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FlightStart", "StepSample", "call_hooks"]


@dataclass
class FlightStart:
    """What a hook learns before the first step.

    Attributes
    ----------
    scenario : Scenario
        The flight's :class:`~uav_fdi.runtime.scenario.Scenario`.
    backend : str
        The flight back-end, ``"builtin"`` or ``"jsbsim"``.
    dt : float
        The loop's step, s (``1 / rate_hz``).
    n_steps : int
        How many steps the flight will take (if it does not abort).
    x0 : numpy.ndarray
        The trim state X (9,), SI: rad, m/s, rad/s, m (Z positive down).
    u0 : numpy.ndarray
        The trim input (6,): throttle as a fraction 0..1, surfaces in rad.
    diagnosis : Diagnosis or None
        The flight's diagnosis, or None when it flies without one.
    plant : object
        The back-end's plant being flown.
    """

    scenario: object
    backend: str
    dt: float
    n_steps: int
    x0: np.ndarray
    u0: np.ndarray
    diagnosis: object  # Diagnosis or None
    plant: object


@dataclass
class StepSample:
    """One step of a flight (SI units, radians; throttle 0..1).

    Attributes
    ----------
    k : int
        The step's index, from 0.
    t : float
        The time of the step, s.
    x_true : numpy.ndarray
        The true state X (9,): rad, m/s, rad/s, m (Z positive down).
    x_meas : numpy.ndarray
        The measured state (9,), same units, after sensor noise and faults.
    accel_meas : numpy.ndarray
        The measured body specific force (3,), m/s^2.
    u_bar : numpy.ndarray
        The saturated command the autopilot sent (6,): throttle 0..1,
        surfaces in rad.
    u_applied : numpy.ndarray
        What reaches the actuators after fault injection (6,), same units.
    u_pos : numpy.ndarray
        The true actuator positions at ``t`` (6,), same units.
    u_hat : numpy.ndarray or None
        The estimated actuator positions (6,); None without a diagnosis.
    residual : numpy.ndarray or None
        The diagnosis' residual at this step; None without a diagnosis.
    mu : numpy.ndarray or None
        The diagnosis' hypothesis weights at this step; None without one.
    detected_at_s : float or None
        When a fault was detected, s; None while none is.
    isolated : str or None
        The name of the isolated fault (an actuator, or ``sensor:<name>``);
        None while none is.
    isolated_at_s : float or None
        When it was isolated, s; None while none is.
    candidates : tuple of str
        The ambiguity set while detected and not isolated (see
        ``FaultEvents.candidates``); default empty.
    ftc_mode : str
        The fault-tolerance mode (:data:`uav_fdi.runtime.ftc.FTC_MODES`);
        default ``"nominal"``.
    held : tuple of str
        The actuators held at a known position after a reconfiguration
        (``Diagnosis.hold``); default empty.
    probes : tuple of dict
        Active isolation's probes so far (the running one has verdict None);
        default empty.
    """

    k: int
    t: float
    x_true: np.ndarray
    x_meas: np.ndarray
    accel_meas: np.ndarray   # measured body specific force (3,), m/s^2
    u_bar: np.ndarray        # saturated command sent by the autopilot
    u_applied: np.ndarray    # what reaches the actuators after fault injection
    u_pos: np.ndarray        # true actuator positions at t
    u_hat: np.ndarray | None     # estimated positions (None without diagnosis)
    residual: np.ndarray | None
    mu: np.ndarray | None
    detected_at_s: float | None
    isolated: str | None
    isolated_at_s: float | None
    candidates: tuple = ()   # the ambiguity set while detected and not isolated (see FaultEvents.candidates)
    ftc_mode: str = "nominal"    # the fault-tolerance mode (uav_fdi.runtime.ftc.FTC_MODES)
    held: tuple = ()         # actuators held at a known position after a reconfiguration (Diagnosis.hold)
    probes: tuple = ()       # active isolation's probes so far (dicts; the running one has verdict None)


def call_hooks(hooks, method: str, arg) -> None:
    """Call ``method(arg)`` on every hook that has it.

    Parameters
    ----------
    hooks : iterable
        The hook objects, in call order; those without ``method`` are skipped.
    method : str
        The method's name: ``"on_start"``, ``"on_step"`` or ``"on_finish"``.
    arg : object
        The one argument passed: a :class:`FlightStart`, a :class:`StepSample`
        or the ``FlightResult``.

    Example
    -------
    >>> class Hook:
    ...     def on_step(self, sample):
    ...         print("step", sample)
    >>> call_hooks([Hook(), object()], "on_step", 3)
    step 3
    """
    for h in hooks:
        fn = getattr(h, method, None)
        if fn is not None:
            fn(arg)
