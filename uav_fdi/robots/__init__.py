"""Robot manipulator models for the robot fault-diagnosis paper.

* :mod:`.puma560` -- the PUMA560's first three joints (AKB explicit model), friction,
  computed-torque control, the fault profile and the faults phi1, phi2.
"""

from uav_fdi.robots.puma560 import (AKB_1986, CORKE_FRICTION, FAULTS, KD, KP, AKBConstants, Friction,
                                    Puma560, computed_torque, desired_trajectory, fault_profile,
                                    fault_profile_rate, phi1, phi2)

__all__ = ["AKBConstants", "AKB_1986", "Puma560", "Friction", "CORKE_FRICTION", "fault_profile",
           "fault_profile_rate", "phi1", "phi2", "FAULTS", "desired_trajectory", "computed_torque",
           "KP", "KD"]
