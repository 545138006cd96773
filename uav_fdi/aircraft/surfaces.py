"""Per-surface control derivatives derived from the published set and geometry.

The published Aerosonde set gives combined derivatives for an antisymmetric
aileron ``delta_a`` and a symmetric elevator ``delta_e``.  With six independent
actuators every surface half needs its own derivatives, including the
*symmetric* terms (lift, drag, pitching moment) that make a left surface
distinguishable from a right one.  Each surface deflection ``delta_i`` is
trailing-edge-down positive; ``s_i`` is -1 for a right half and +1 for a left
half (a lift increment on the right wing rolls the aircraft left).

Ailerons (spanwise centroid ``y_a``, lift centre ``x_a`` aft of the CG):

* ``CL_i = Cl_delta_a * b / (2 y_a)`` -- the lift that, at arm ``y_a``,
  reproduces the published rolling moment;
* ``Cl_i = s_i * CL_i * y_a / b = s_i * Cl_delta_a / 2``;
* ``Cm_i = -CL_i * x_a / c`` -- the lift increment acts aft of the CG;
* ``CD_i = -Cn_delta_a * b / (2 y_a)`` -- the drag increment whose
  differential yaw reproduces the published (adverse) ``Cn_delta_a``;
* ``Cn_i = -s_i * CD_i * y_a / b = s_i * Cn_delta_a / 2``;
* ``CY_i = s_i * CY_delta_a / 2``.

Elevator halves (spanwise centroid ``y_e`` of each tail half):

* ``CL_i = CL_delta_e / 2``, ``CD_i = CD_delta_e / 2``, ``Cm_i = Cm_delta_e / 2``;
* ``Cl_i = s_i * CL_i * y_e / b`` (rolling moment of the tail-half lift);
* ``Cn_i = -s_i * CD_i * y_e / b`` (yaw of the tail-half drag).

The rudder keeps its published ``CY``, ``Cl``, ``Cn``.  With
``delta_a = (delta_left - delta_right) / 2`` and ``delta_e`` on both halves
the per-surface model reproduces every published combined derivative
(checked in ``tests/test_aircraft.py``).

Example
-------
>>> from uav_fdi.aircraft.params import load_aircraft
>>> table = control_derivatives(load_aircraft("aerosonde"))
>>> [round(float(v), 4) for v in table["Cl"][1:3]]
[-0.085, 0.085]
"""

from __future__ import annotations

import numpy as np

from uav_fdi.aircraft.params import ACTUATOR_NAMES, AircraftParams

__all__ = ["COEFFICIENTS", "control_derivatives"]

#: Coefficient names of the control-derivative table, in this order.
COEFFICIENTS = ("CL", "CD", "CY", "Cl", "Cm", "Cn")


def control_derivatives(ac: AircraftParams) -> dict[str, np.ndarray]:
    """Per-actuator control derivatives (per rad; throttle entries are 0).

    Parameters
    ----------
    ac : AircraftParams
        The aircraft (:func:`~uav_fdi.aircraft.params.load_aircraft`).

    Returns
    -------
    dict
        ``{coefficient: array of 6}`` over :data:`ACTUATOR_NAMES`, for the
        coefficients in :data:`COEFFICIENTS` (lift and drag in stability
        axes, the rest in body axes).
    """
    pc = ac.published_controls
    b, c = ac.wing_span_m, ac.mean_chord_m
    y_a, y_e = ac.aileron_y_centroid_m, ac.elevator_y_centroid_m
    x_a = ac.wing_ac_aft_of_cg_m + ac.aileron_lift_centre_aft_of_ac_m
    t = {k: np.zeros(len(ACTUATOR_NAMES)) for k in COEFFICIENTS}
    idx = {n: i for i, n in enumerate(ACTUATOR_NAMES)}

    cl_ail = pc["Cl_delta_a"] * b / (2.0 * y_a)
    cd_ail = -pc["Cn_delta_a"] * b / (2.0 * y_a)
    for name, s in (("aileron_right", -1.0), ("aileron_left", 1.0)):
        i = idx[name]
        t["CL"][i] = cl_ail
        t["CD"][i] = cd_ail
        t["CY"][i] = s * pc["CY_delta_a"] / 2.0
        t["Cl"][i] = s * cl_ail * y_a / b
        t["Cm"][i] = -cl_ail * x_a / c
        t["Cn"][i] = -s * cd_ail * y_a / b

    for name, s in (("elevator_right", -1.0), ("elevator_left", 1.0)):
        i = idx[name]
        t["CL"][i] = pc["CL_delta_e"] / 2.0
        t["CD"][i] = pc["CD_delta_e"] / 2.0
        t["Cm"][i] = pc["Cm_delta_e"] / 2.0
        t["Cl"][i] = s * t["CL"][i] * y_e / b
        t["Cn"][i] = -s * t["CD"][i] * y_e / b

    i = idx["rudder"]
    t["CY"][i] = pc["CY_delta_r"]
    t["Cl"][i] = pc["Cl_delta_r"]
    t["Cn"][i] = pc["Cn_delta_r"]
    return t
