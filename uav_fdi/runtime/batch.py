"""Many flights at once: ``fly_batch(scenarios)``.

Reference implementation (one flight after another with :func:`~uav_fdi.runtime.loop.fly`);
the vectorised built-in path replaces it and must give the same results.
"""

from __future__ import annotations

from uav_fdi.runtime.loop import fly

__all__ = ["fly_batch"]


def fly_batch(scenarios, backend: str = "builtin", diagnosis_config=None) -> list:
    """Fly ``scenarios`` (list of :class:`~uav_fdi.runtime.scenario.Scenario`); one FlightResult each, in order.

    No logs are written (use :func:`~uav_fdi.runtime.loop.write_flight_log`).
    """
    return [fly(sc, backend, write_log=False, diagnosis_config=diagnosis_config) for sc in scenarios]
