"""Aerodynamic and thrust model shared by the built-in 6-DOF and the XML generator.

Beard & McLain's small-UAV model, 2nd edition, with the stall blend of the
lift curve and a per-surface control model (:mod:`uav_fdi.aircraft.surfaces`):

* ``CL(alpha) = (1 - sigma) (CL0 + CL_alpha alpha) + sigma 2 sign(alpha) sin^2(alpha) cos(alpha)``
* ``CD(alpha) = CD_p + (CL0 + CL_alpha alpha)^2 / (pi e AR)``
* lift and drag act in stability axes; side force and moments in body axes,
  about the CG; rate terms use ``c / (2 V)`` and ``b / (2 V)``;
* thrust ``T = max_thrust_N * throttle`` along body x through the CG.

Every function takes arrays with a leading batch axis.

Example
-------
>>> import numpy as np
>>> from uav_fdi.aircraft.params import load_aircraft
>>> model = AeroModel(load_aircraft("aerosonde"))
>>> f, m = model.forces_moments(np.array([25.0]), np.array([0.05]), np.zeros(1),
...                             np.zeros((1, 3)), np.zeros((1, 6)), np.array([1.2]))
>>> f.shape, m.shape
((1, 3), (1, 3))
"""

from __future__ import annotations

import numpy as np

from uav_fdi.aircraft.params import AircraftParams
from uav_fdi.aircraft.surfaces import control_derivatives

__all__ = ["AeroModel", "lift_coefficient", "drag_coefficient", "stall_blend"]


def stall_blend(alpha, M, alpha0):
    """Beard & McLain's sigmoid sigma(alpha): 0 in the linear range, 1 past stall.

    Parameters
    ----------
    alpha : float or ndarray
        Angle of attack, rad.
    M : float
        Steepness of the transition.
    alpha0 : float
        Stall angle of attack, rad.
    """
    a = np.asarray(alpha, dtype=float)
    # exp(-M(a - a0)) and exp(M(a + a0)) overflow only for |a| far beyond stall
    e1 = np.exp(np.clip(-M * (a - alpha0), -700, 700))
    e2 = np.exp(np.clip(M * (a + alpha0), -700, 700))
    return (1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2))


def lift_coefficient(alpha, aero: dict):
    """Static lift coefficient CL(alpha) with the stall blend.

    Parameters
    ----------
    alpha : float or ndarray
        Angle of attack, rad.
    aero : dict
        The aircraft's aerodynamic coefficients (``AircraftParams.aero``).
    """
    a = np.asarray(alpha, dtype=float)
    s = stall_blend(a, aero["stall_blend_M"], aero["stall_alpha0_rad"])
    linear = aero["CL0"] + aero["CL_alpha"] * a
    flat_plate = 2.0 * np.sign(a) * np.sin(a) ** 2 * np.cos(a)
    return (1.0 - s) * linear + s * flat_plate


def drag_coefficient(alpha, aero: dict, oswald: float, aspect_ratio: float):
    """Static drag coefficient CD(alpha): parasitic plus induced.

    Parameters
    ----------
    alpha : float or ndarray
        Angle of attack, rad.
    aero : dict
        The aircraft's aerodynamic coefficients (``AircraftParams.aero``).
    oswald : float
        Oswald span efficiency.
    aspect_ratio : float
        Wing aspect ratio.
    """
    a = np.asarray(alpha, dtype=float)
    return aero["CD_p"] + (aero["CL0"] + aero["CL_alpha"] * a) ** 2 / (np.pi * oswald * aspect_ratio)


class AeroModel:
    """Forces and moments of one aircraft, vectorised over a batch.

    Parameters
    ----------
    ac : AircraftParams
        The aircraft.
    """

    def __init__(self, ac: AircraftParams):
        self.ac = ac
        self.aero = ac.aero
        self.controls = control_derivatives(ac)
        self.inertia_inv = np.linalg.inv(ac.inertia_kgm2)
        self._ctrl = np.stack([self.controls[k] for k in ("CL", "CD", "CY", "Cl", "Cm", "Cn")])  # (6, 6)

    def coefficients(self, V, alpha, beta, pqr, delta):
        """Dimensionless (CL, CD, CY, Cl, Cm, Cn), each of shape (N,)."""
        a, ac = self.aero, self.ac
        p, q, r = pqr[..., 0], pqr[..., 1], pqr[..., 2]
        qn = ac.mean_chord_m * q / (2.0 * V)
        pn = ac.wing_span_m * p / (2.0 * V)
        rn = ac.wing_span_m * r / (2.0 * V)
        d = delta @ self._ctrl.T  # (N, 6): control increments of each coefficient
        CL = lift_coefficient(alpha, a) + a["CL_q"] * qn + d[..., 0]
        CD = drag_coefficient(alpha, a, ac.oswald_efficiency, ac.aspect_ratio) + a["CD_q"] * qn + d[..., 1]
        CY = a["CY0"] + a["CY_beta"] * beta + a["CY_p"] * pn + a["CY_r"] * rn + d[..., 2]
        Cl = a["Cl0"] + a["Cl_beta"] * beta + a["Cl_p"] * pn + a["Cl_r"] * rn + d[..., 3]
        Cm = a["Cm0"] + a["Cm_alpha"] * alpha + a["Cm_q"] * qn + d[..., 4]
        Cn = a["Cn0"] + a["Cn_beta"] * beta + a["Cn_p"] * pn + a["Cn_r"] * rn + d[..., 5]
        return CL, CD, CY, Cl, Cm, Cn

    def forces_moments(self, V, alpha, beta, pqr, delta, rho):
        """Body-axis force (N) and moment (N m) about the CG, thrust included.

        Parameters
        ----------
        V, alpha, beta, rho : array (N,)
            Airspeed (m/s), angle of attack and sideslip (rad), density (kg/m^3).
        pqr : array (N, 3)
            Body rates (rad/s).
        delta : array (N, 6)
            Actuator positions: throttle (0..1) and the five surfaces (rad).
        """
        ac = self.ac
        CL, CD, CY, Cl, Cm, Cn = self.coefficients(V, alpha, beta, pqr, delta)
        qS = 0.5 * rho * V**2 * ac.wing_area_m2
        ca, sa = np.cos(alpha), np.sin(alpha)
        fx = qS * (-CD * ca + CL * sa) + ac.max_thrust_N * delta[..., 0]
        fy = qS * CY
        fz = qS * (-CD * sa - CL * ca)
        force = np.stack([fx, fy, fz], axis=-1)
        moment = np.stack(
            [qS * ac.wing_span_m * Cl, qS * ac.mean_chord_m * Cm, qS * ac.wing_span_m * Cn], axis=-1
        )
        return force, moment
