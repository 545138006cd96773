"""What the sensor monitor costs a flight: a 60 s flight on each back-end, and a built-in batch of 100,
with the monitor on and off, side by side in one run (docs/sensors.md).

Run: ``python benchmarks/sensor_monitor_cost.py`` (about 2 minutes on 2 cores).
"""

from __future__ import annotations

import time

from uav_fdi.runtime.batch import fly_batch
from uav_fdi.runtime.loop import fly
from uav_fdi.runtime.scenario import parse_scenario


def scenario(backend: str, monitor: bool, seed: int = 1):
    """A 60 s flight in light turbulence with sensor noise, the default diagnosis, the monitor on or off."""
    return parse_scenario({"name": "cost", "backend": backend, "duration_s": 60.0, "seed": seed,
                           "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                           "environment": {"sensor_noise": True, "turbulence": "light"},
                           "diagnosis": {"sensor_monitor": monitor}})


def main() -> None:
    for be in ("builtin", "jsbsim"):
        for monitor in (True, False):  # warm the design cache
            fly(scenario(be, monitor), write_log=False)
        best = {True: float("inf"), False: float("inf")}
        for _ in range(2):
            for monitor in (False, True):
                t0 = time.perf_counter()
                fly(scenario(be, monitor), write_log=False)
                best[monitor] = min(best[monitor], time.perf_counter() - t0)
        print(f"{be}: one 60 s flight, monitor off {best[False]:.2f} s, on {best[True]:.2f} s "
              f"(x {best[True] / best[False]:.2f})")
    for monitor in (False, True):
        t0 = time.perf_counter()
        fly_batch([scenario("builtin", monitor, seed=s) for s in range(100)], "builtin")
        dt = time.perf_counter() - t0
        print(f"builtin batch of 100 x 60 s, monitor {'on' if monitor else 'off'}: {dt:.1f} s, "
              f"{100 / (dt / 60.0):.0f} flight-minutes per wall-minute")


if __name__ == "__main__":
    main()
