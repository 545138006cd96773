"""MAVLink 2 outputs of a flight and an online monitor that diagnoses from telemetry alone.

=================  ==================================================================
``link``           the dialect, UDP output that never blocks, one encoder per component
``tlog``           ``.tlog`` files: writer, and a reader that survives corrupted bytes
``status``         :class:`~uav_fdi.mavlink.status.StatusStream`, the diagnosis status hook
``telemetry``      :class:`~uav_fdi.mavlink.telemetry.TelemetryStream`, what a simulated
                   autopilot publishes, and its decoding back into the measurement vector
``pacing``         :class:`~uav_fdi.mavlink.pacing.RealtimePacer`, wall-clock pacing
``flight``         :func:`~uav_fdi.mavlink.flight.fly_with_mavlink`: the hooks, and the
                   ``.tlog`` files placed beside the flight log
``monitor``        :class:`~uav_fdi.mavlink.monitor.TelemetryMonitor`, the diagnosis from telemetry
``sources``        the telemetry sources of the monitor: ``.tlog`` files and live UDP
``warning_log``    the monitor's warnings by kind, printed rate-limited
=================  ==================================================================

The package exports nothing itself; its modules do (each has an ``__all__``).  The
``uav-fdi monitor`` and ``uav-fdi fly --mavlink`` commands are in :mod:`uav_fdi.cli`.
The message set, names, rates, units and timestamps are in ``docs/mavlink.md``.
"""

__all__: list[str] = []
