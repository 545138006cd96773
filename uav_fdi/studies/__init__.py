"""Studies that fly aircraft: calibration of the diagnosis and the demonstration flight.

They sit above the flight loop (:mod:`uav_fdi.runtime`), next to
:mod:`uav_fdi.campaign`: each one flies many scenarios and reduces what the
diagnosis saw to settings (``fdi.toml``, ``residual_noise.json``) or a report.
"""
