"""Studies that fly aircraft: calibration of the diagnosis and the demonstration flight.

They sit above the flight loop (:mod:`uav_fdi.runtime`), next to
:mod:`uav_fdi.campaign`: each one flies many scenarios and reduces what the
diagnosis saw to settings (``fdi.toml``, ``residual_noise.json``) or a report.

The package exports nothing itself; its modules do (each has an ``__all__``):

* :mod:`.calibrate` -- ``uav-fdi calibrate``: the observer design choice, the thresholds of every
  estimator and the hypothesis logic's noise model, from fault-free flights;
* :mod:`.demo` -- ``uav-fdi demo``: the UAV paper's fault scenario, without and with the correction,
  and its figures.
"""

__all__: list[str] = []
