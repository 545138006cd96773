"""Fault diagnosis: residual generators, signature tables, isolation logics, the sensor monitor, settings.

The package exports nothing itself; its modules do (each has an ``__all__``), and
``uav_fdi.DiagnosisConfig``, ``uav_fdi.load_fdi_defaults`` and ``uav_fdi.Diagnosis`` are the
short way to the settings and to the per-flight diagnosis:

* residuals -- :mod:`.residuals` (the two UIDFOs), :mod:`.smo_residuals` (sliding mode observers),
  :mod:`.sosm_residuals` (super-twisting observers), :mod:`.throttle_parity` (the throttle from the
  accelerometer);
* signatures and logics -- :mod:`.incidence` (signature tables), :mod:`.logic` (per-channel thresholds),
  :mod:`.hypothesis` with :mod:`.noise_model` (single-fault hypothesis tests), :mod:`.active` (active
  isolation of an ambiguity), :mod:`.events` (what every logic reports);
* :mod:`.sensor_monitor` -- sensor faults told from actuator faults;
* :mod:`.monitor` -- :class:`~uav_fdi.diagnosis.monitor.Diagnosis`, what the flight loop steps;
  :mod:`.metrics`, the figures of merit of a diagnosed flight;
* :mod:`.config` -- the settings: defaults, ``fdi.toml`` and a scenario's ``[diagnosis]`` table.

The calibration that writes ``fdi.toml`` flies aircraft, so it lives in :mod:`uav_fdi.studies.calibrate`.
"""

__all__: list[str] = []
