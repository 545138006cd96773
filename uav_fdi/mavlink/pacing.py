"""Wall-clock pacing of a flight, so a ground station watches it live.

Example
-------
>>> import time
>>> from uav_fdi.runtime.scenario import parse_scenario
>>> from uav_fdi.runtime.loop import fly
>>> p = RealtimePacer(speed=5.0)
>>> w0 = time.perf_counter()
>>> _ = fly(parse_scenario({"name": "doc", "duration_s": 1.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}),
...         write_log=False, hooks=[p])
>>> time.perf_counter() - w0 >= 0.99 / 5.0
True
"""

from __future__ import annotations

import math
import time

__all__ = ["RealtimePacer"]


class RealtimePacer:
    """Flight hook sleeping until wall time ``start + t / speed`` at each step.

    Put it first in the hook list so the other hooks send at the paced time.
    Steps reached later than one period behind schedule (the simulation is
    slower than real time) are counted in ``late_steps``.

    Parameters
    ----------
    speed : float
        Simulated seconds per wall-clock second.
    """

    def __init__(self, speed: float = 1.0):
        if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed must be a positive number, got {speed!r}")
        self.speed = float(speed)
        self.late_steps = 0
        self.max_lag_s = 0.0

    def on_start(self, flight) -> None:
        self._dt = flight.dt
        self._wall0 = time.perf_counter()

    def on_step(self, s) -> None:
        delay = self._wall0 + s.t / self.speed - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        elif -delay > self._dt / self.speed:
            self.late_steps += 1
            self.max_lag_s = max(self.max_lag_s, -delay)

    def on_finish(self, res) -> None:
        res.summary["realtime"] = {"speed": self.speed, "late_steps": self.late_steps,
                                   "max_lag_s": round(self.max_lag_s, 4)}
