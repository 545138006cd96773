"""Aircraft data: parameter files, per-surface derivatives, JSBSim XML generation.

The package exports nothing itself; its modules do (each has an ``__all__``):

* :mod:`.params` -- :func:`~uav_fdi.aircraft.params.load_aircraft` (also ``uav_fdi.load_aircraft``),
  :class:`~uav_fdi.aircraft.params.AircraftParams`, the actuator names and limits;
* :mod:`.surfaces` -- the per-surface control derivatives;
* :mod:`.jsbsim_xml` -- the JSBSim model written from ``aircraft.toml``, and its currency check;
* :mod:`.jsbsim_import` -- a stock JSBSim model imported as an aircraft folder (``aircraft.toml`` with
  ``[jsbsim]`` and one ``[[actuator]]`` per actuator found in its FCS; ``uav-fdi aircraft import-jsbsim``).
"""

__all__: list[str] = []
