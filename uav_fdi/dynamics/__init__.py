"""Dynamics back-ends: the built-in 6-DOF and JSBSim, behind one interface.

The package exports nothing itself, so that importing one back-end does not load the other
(JSBSim); its modules do (each has an ``__all__``):

* :mod:`.interface` -- the interface every back-end offers, the state and sensor conventions;
* :mod:`.builtin` -- :class:`~uav_fdi.dynamics.builtin.BuiltinBackend`, the batched built-in 6-DOF,
  and :mod:`.one_aircraft`, the same model for one aircraft in plain floats;
* :mod:`.jsbsim_backend` -- :class:`~uav_fdi.dynamics.jsbsim_backend.JSBSimBackend`;
* :mod:`.aero`, :mod:`.atmosphere`, :mod:`.actuators`, :mod:`.turbulence` -- the aerodynamic and thrust
  model, the ISA, the servo model and Dryden turbulence.
"""

__all__: list[str] = []
