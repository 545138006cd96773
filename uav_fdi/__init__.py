"""uav_fdi: actuator fault detection, isolation and estimation for fixed-wing UAVs.

Data flow (one module per concept)::

    aircraft/ (TOML)  -> uav_fdi.aircraft   (parameters, per-surface derivatives, JSBSim XML)
                      -> uav_fdi.dynamics   (built-in 6-DOF, JSBSim back-end)
                      -> uav_fdi.linear     (trim, linearisation, modes, isolability)
                      -> uav_fdi.control    (eigenstructure assignment)
                      -> uav_fdi.observers  (SCB, UIDFO)
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
