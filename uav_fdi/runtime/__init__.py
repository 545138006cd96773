"""Closed-loop runtime: plant, sensors, controllers, fault injection and the diagnosis.

The modules: ``scenario`` (scenario files), ``sensors`` (sensors and the accelerometer), ``faults`` and
``fault_values`` (actuator faults), ``sensor_faults``, ``closed_loop`` (the one flight step, ``run_loop``),
``loop`` (``fly``: one flight, its results and logs), ``batch`` (``fly_batch``), ``hooks`` (per-step
observers) and ``ftc`` (the fault-tolerance supervisor).  The public names are in :mod:`uav_fdi`.

Importing the package registers the scenario tables of the later layers:
``[[fault]]`` (:mod:`uav_fdi.runtime.faults`), ``[diagnosis]``
(:mod:`uav_fdi.diagnosis.config`) and ``[ftc]`` (:mod:`uav_fdi.runtime.ftc`).
"""

__all__ = []

from uav_fdi.diagnosis.config import parse_diagnosis_table
from uav_fdi.runtime.faults import parse_faults
from uav_fdi.runtime.ftc import parse_ftc_table
from uav_fdi.runtime.scenario import register_table

register_table("fault", parse_faults, array=True)
register_table("diagnosis", parse_diagnosis_table)
register_table("ftc", parse_ftc_table)
