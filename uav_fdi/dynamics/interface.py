"""The interface every dynamics back-end offers, and the state conventions.

State vector X (the paper's nine states, SI, radians)::

    X = [phi, theta, V, alpha, beta, p, q, r, Z]

``Z`` is the down position (``Z = -altitude``), as in the paper's appendix C.
The full state adds heading ``psi`` and the north/east position.  The input
vector U holds the six actuator positions in the order of
:data:`uav_fdi.aircraft.params.ACTUATOR_NAMES` (throttle 0..1, surfaces in rad,
trailing edge down positive; rudder trailing edge left positive).

Example
-------
>>> STATE_NAMES[2], STATE_UNITS[2]
('V', 'm/s')
"""

from __future__ import annotations

import math

from typing import Protocol

import numpy as np

from uav_fdi.aircraft.params import ACTUATOR_NAMES

__all__ = [
    "flight_path_sine",
    "SENSOR_NAMES",
    "SENSOR_USER_UNITS",
    "STATE_NAMES",
    "STATE_UNITS",
    "STATE_DESCRIPTIONS",
    "INPUT_NAMES",
    "INPUT_UNITS",
    "FULL_STATE_NAMES",
    "Backend",
    "ix",
]

STATE_NAMES = ("phi", "theta", "V", "alpha", "beta", "p", "q", "r", "Z")
#: The measured channels a sensor fault can name: the nine states and the accelerometer's x axis.
SENSOR_NAMES = (*STATE_NAMES, "accel_x")
#: Each sensor's user unit: name -> (user units per SI unit, unit, the fault value key).  Z is given as a
#: height (Z = -h), hence -1.
SENSOR_USER_UNITS = {
    "phi": (180.0 / math.pi, "deg", "value_deg"), "theta": (180.0 / math.pi, "deg", "value_deg"),
    "V": (1.0, "m/s", "value_mps"), "alpha": (180.0 / math.pi, "deg", "value_deg"),
    "beta": (180.0 / math.pi, "deg", "value_deg"), "p": (180.0 / math.pi, "deg/s", "value_deg_s"),
    "q": (180.0 / math.pi, "deg/s", "value_deg_s"), "r": (180.0 / math.pi, "deg/s", "value_deg_s"),
    "Z": (-1.0, "m (height)", "value_m"), "accel_x": (1.0, "m/s^2", "value_mps2"),
}
STATE_UNITS = ("rad", "rad", "m/s", "rad", "rad", "rad/s", "rad/s", "rad/s", "m")
STATE_DESCRIPTIONS = (
    "bank angle",
    "pitch angle",
    "true airspeed",
    "angle of attack",
    "sideslip angle",
    "roll rate",
    "pitch rate",
    "yaw rate",
    "down position (-altitude)",
)
INPUT_NAMES = ACTUATOR_NAMES
INPUT_UNITS = ("1", "rad", "rad", "rad", "rad", "rad")
#: Full state: X followed by heading and north/east position.
FULL_STATE_NAMES = STATE_NAMES + ("psi", "north", "east")

#: Index of each state name in X.
ix = {n: i for i, n in enumerate(STATE_NAMES)}


class Backend(Protocol):
    """What the runtime loop, the trimmer and the lineariser need of a plant.

    Back-ends: :class:`uav_fdi.dynamics.builtin.BuiltinBackend` and
    :class:`uav_fdi.dynamics.jsbsim_backend.JSBSimBackend`.
    """

    name: str
    dt: float

    def reset(self, x: np.ndarray, u: np.ndarray, psi: float = 0.0) -> None:
        """Set the nine-state X, heading, and actuator positions (= commands)."""

    def set_commands(self, u: np.ndarray) -> None:
        """Set the six actuator commands (throttle 0..1, surfaces rad)."""

    def step(self, n: int = 1) -> None:
        """Advance ``n`` fixed steps of ``dt``."""

    def state(self) -> np.ndarray:
        """The nine-state vector X."""

    def full_state(self) -> np.ndarray:
        """X followed by psi, north, east."""

    def actuator_positions(self) -> np.ndarray:
        """True actuator positions (after lag, rate and position limits)."""

    def specific_force(self) -> np.ndarray:
        """Body-axis specific force (m/s^2): aerodynamic and propulsive force over mass, what an
        accelerometer at the centre of gravity measures."""

    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """dX/dt at state X with actuator positions u (actuators bypassed)."""


def flight_path_sine(phi, theta, alpha, beta):
    """Sine of the flight-path angle in still air: the climb rate over the airspeed.

    ``cos a cos b sin th - sin b sin ph cos th - sin a cos b cos ph cos th``
    (the down component of the air velocity, rotated from body axes).  Floats
    take :mod:`math` (numpy costs a microsecond a call on a scalar), arrays numpy.

    >>> flight_path_sine(0.0, 0.1, 0.1, 0.0)
    0.0

    Parameters
    ----------
    phi, theta, alpha, beta : float or ndarray
        Bank, pitch, angle of attack and sideslip, rad.
    """
    m = math if isinstance(alpha, float) else np
    ca, sa, cb, sb = m.cos(alpha), m.sin(alpha), m.cos(beta), m.sin(beta)
    cth = m.cos(theta)
    return ca * cb * m.sin(theta) - sb * m.sin(phi) * cth - sa * cb * m.cos(phi) * cth
