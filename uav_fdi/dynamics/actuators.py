"""Servo model of the six actuators: first-order lag, rate limit, position limits.

One step of ``dt`` moves each position towards its (position-limited) command
by the exact first-order-lag fraction ``1 - exp(-dt / tau)``, limited to
``rate_limit * dt``.  The built-in back-end flies this model; the diagnosis
uses the same model to predict where a healthy actuator should be.

Example
-------
>>> import numpy as np
>>> from uav_fdi.aircraft.params import load_aircraft
>>> servo = ServoModel(load_aircraft(), dt=0.01)
>>> servo.reset(np.zeros(6))
>>> pos = servo.step(np.array([0.0, 0.0, 0.0, 0.01, 0.0, 0.0]))
>>> round(float(pos[3]), 6)   # 0.01 rad * (1 - exp(-0.01 / 0.05))
0.001813
"""

from __future__ import annotations

import numpy as np

from uav_fdi.aircraft.params import AircraftParams
from uav_fdi.batching import clip

__all__ = ["ServoModel"]


class ServoModel:
    """Exact-lag, rate- and position-limited servos; arrays of shape (..., 6).

    Parameters
    ----------
    ac : AircraftParams
        The aircraft (its actuator limits and lags).
    dt : float
        Step, s.
    """

    def __init__(self, ac: AircraftParams, dt: float):
        self.dt = float(dt)
        self.u_min, self.u_max = ac.u_min, ac.u_max
        self.lag = np.exp(-self.dt / ac.time_constants_s)
        self.max_step = ac.rate_limits * self.dt
        self._gain, self._neg_step = 1.0 - self.lag, -self.max_step
        self.position = None

    def reset(self, position) -> None:
        self.position = np.clip(np.array(position, dtype=float), self.u_min, self.u_max)

    def next_position(self, position, command) -> np.ndarray:
        """Position one step after ``position`` under ``command`` (pure function)."""
        target = clip(command, self.u_min, self.u_max)
        change = clip((target - position) * self._gain, self._neg_step, self.max_step)
        return clip(position + change, self.u_min, self.u_max)

    def step(self, command) -> np.ndarray:
        self.position = self.next_position(self.position, command)
        return self.position
