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
    return _blend(a, np.array([-alpha0, alpha0]), np.array([-M, M]))


def _blend(a, shift, scale):
    # exp(-M(a - a0)) and exp(M(a + a0)), each on the angles' own contiguous array (a trailing axis of two would
    # be fast for one flight and slow for a thousand); they overflow only for |a| far beyond stall (only the upper
    # bound matters: below -700 the exponential is 0 or subnormal, and 1 + it is 1 all the same)
    e1 = a + shift[0]
    e1 *= scale[0]
    np.exp(np.minimum(e1, 700.0, out=e1), out=e1)
    e2 = a + shift[1]
    e2 *= scale[1]
    np.exp(np.minimum(e2, 700.0, out=e2), out=e2)
    p1 = 1.0 + e1
    return (p1 + e2) / (p1 * (1.0 + e2))


def _static(a, sa, ca, CL0, CL_alpha, CD_p, inv_induced, shift, scale, out):
    """The static lift and drag curves at angles ``a`` with their sines and cosines, into ``out`` (..., 2, ...)."""
    s = _blend(a, shift, scale)
    lin = CL0 + CL_alpha * a
    flat = sa * np.abs(sa)   # 2 sign(a) sin^2(a) cos(a): the flat plate past stall
    flat *= 2.0
    flat *= ca
    flat -= lin
    flat *= s
    np.add(lin, flat, out=out[:, 0])  # (1 - s) linear + s flat plate
    np.multiply(lin, lin, out=out[:, 1])
    out[:, 1] *= inv_induced
    out[:, 1] += CD_p
    return out


def lift_coefficient(alpha, aero: dict):
    """Static lift coefficient CL(alpha) with the stall blend.

    Parameters
    ----------
    alpha : float or ndarray
        Angle of attack, rad.
    aero : dict
        The aircraft's aerodynamic coefficients (``AircraftParams.aero``).
    """
    a = np.atleast_1d(np.asarray(alpha, dtype=float)).reshape(1, -1)
    M, a0 = aero["stall_blend_M"], aero["stall_alpha0_rad"]
    out = _static(a, np.sin(a), np.cos(a), aero["CL0"], aero["CL_alpha"], 0.0, 0.0, np.array([-a0, a0]),
                  np.array([-M, M]), np.empty((1, 2, a.shape[1])))[0, 0]
    return out.reshape(np.shape(alpha)) if np.ndim(alpha) else float(out[0])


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
    """Forces and moments of one aircraft, vectorised over a batch (and over several points a flight).

    The six coefficients are the static lift and drag curves (:meth:`static`: the stall blend, the induced
    drag) plus a part linear in ``phi = (1, alpha, beta, pn, qn, rn, delta_1..6)``, one matrix product with
    ``W`` (12, 6) assembled from the aircraft's derivatives and its per-surface control model.  The built-in
    back-end's batches and the sensor monitor use it; :class:`~uav_fdi.dynamics.one_aircraft.OneAircraft` is
    the same model on floats for one flight (pinned to this one by ``tests/test_one_aircraft.py``).

    Parameters
    ----------
    ac : AircraftParams
        The aircraft.
    """

    def __init__(self, ac: AircraftParams):
        self.ac = ac
        a = self.aero = ac.aero
        self.controls = control_derivatives(ac)
        self.inertia_inv = np.linalg.inv(ac.inertia_kgm2)
        self._ctrl = np.stack([self.controls[k] for k in ("CL", "CD", "CY", "Cl", "Cm", "Cn")])  # (6, 6)
        W = np.zeros((12, 6))
        W[0, 2:] = a["CY0"], a["Cl0"], a["Cm0"], a["Cn0"]
        W[1, 4] = a["Cm_alpha"]
        W[2, 2:] = a["CY_beta"], a["Cl_beta"], 0.0, a["Cn_beta"]
        W[3, 2:] = a["CY_p"], a["Cl_p"], 0.0, a["Cn_p"]
        W[4, [0, 1, 4]] = a["CL_q"], a["CD_q"], a["Cm_q"]
        W[5, 2:] = a["CY_r"], a["Cl_r"], 0.0, a["Cn_r"]
        W[6:] = self._ctrl.T
        #: (12, 6): the coefficients' part linear in the features ``phi``
        self.W = W
        self.bcb = np.array([ac.wing_span_m, ac.mean_chord_m, ac.wing_span_m])
        self.half_S = 0.5 * ac.wing_area_m2
        self.T_max = float(ac.max_thrust_N)
        self.lq_dq = np.array([a["CL_q"], a["CD_q"]])
        self._curves = (a["CL0"], a["CL_alpha"], a["CD_p"], 1.0 / (np.pi * ac.oswald_efficiency * ac.aspect_ratio),
                        np.array([-a["stall_alpha0_rad"], a["stall_alpha0_rad"]]),
                        np.array([-a["stall_blend_M"], a["stall_blend_M"]]))

    def static(self, alpha, sin_alpha, cos_alpha, out):
        """The static (CL, CD) at angles ``alpha`` (N, k) with their sines and cosines, into ``out`` (N, 2, k).

        Parameters
        ----------
        alpha, sin_alpha, cos_alpha : ndarray (N, k)
            Angles of attack (rad), their sines and cosines.
        out : ndarray (N, 2, k)
            Where CL and CD go.
        """
        return _static(alpha, sin_alpha, cos_alpha, *self._curves, out)

    def features(self, Y, delta, out):
        """``phi`` (N, 12) of measurements ``Y`` (N, 9: phi, theta, V, alpha, beta, p, q, r, Z) and positions
        ``delta`` (N, 6), into ``out`` (its column 0 holds 1).

        Parameters
        ----------
        Y : ndarray (N, 9)
            The states (or their measurements).
        delta : ndarray (N, 6)
            Actuator positions.
        out : ndarray (N, 12)
            Where the features go; column 0 must hold 1.
        """
        out[:, 1:3] = Y[:, 3:5]
        np.divide(Y[:, 5:8] * self.bcb, (2.0 * Y[:, 2])[:, None], out=out[:, 3:6])
        out[:, 6:] = delta
        return out

    def _coefficients(self, V, alpha, beta, pqr, delta):
        """(6, N) coefficients, sin and cos of alpha: the features laid out one row each (contiguous for any N)."""
        V, alpha, beta = (np.asarray(v, float).reshape(-1) for v in (V, alpha, beta))
        N = V.shape[0]
        phi = np.empty((12, N))
        phi[0] = 1.0
        phi[1], phi[2] = alpha, beta
        np.multiply(np.asarray(pqr, float).reshape(N, 3).T, (self.bcb[:, None] / (2.0 * V)), out=phi[3:6])
        phi[6:] = np.asarray(delta, float).reshape(N, 6).T
        C = self.W.T @ phi
        sa, ca = np.sin(alpha), np.cos(alpha)
        st = self.static(alpha[None], sa[None], ca[None], np.empty((1, 2, N)))[0]
        C[:2] += st
        return C, sa, ca

    def coefficients(self, V, alpha, beta, pqr, delta):
        """Dimensionless (CL, CD, CY, Cl, Cm, Cn), each of shape (N,).

        Parameters
        ----------
        V, alpha, beta : array (N,)
            Airspeed (m/s), angle of attack and sideslip (rad).
        pqr : array (N, 3)
            Body rates (rad/s).
        delta : array (N, 6)
            Actuator positions: throttle (0..1) and the five surfaces (rad).
        """
        C, _, _ = self._coefficients(V, alpha, beta, pqr, delta)
        return tuple(C)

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
        C, sa, ca = self._coefficients(V, alpha, beta, pqr, delta)
        V = np.asarray(V, float).reshape(-1)
        qS = np.asarray(rho, float).reshape(-1) * V * V * self.half_S
        CL, CD = C[0], C[1]
        force = np.stack([qS * (CL * sa - CD * ca) + self.T_max * np.asarray(delta, float).reshape(-1, 6)[:, 0],
                          qS * C[2], -qS * (CD * sa + CL * ca)], axis=-1)
        moment = ((self.bcb[:, None] * qS) * C[3:]).T
        return force, moment

    def forces_moments_at(self, Y, delta, rho):
        """:meth:`forces_moments` at states (or measurements) ``Y`` (N, 9: phi, theta, V, alpha, beta, p, q, r,
        Z), positions ``delta`` (N, 6) and density ``rho`` (N,).

        Parameters
        ----------
        Y : ndarray (N, 9)
            The states.
        delta : ndarray (N, 6)
            Actuator positions.
        rho : ndarray (N,)
            Air density, kg/m^3.
        """
        return self.forces_moments(Y[:, 2], Y[:, 3], Y[:, 4], Y[:, 5:8], delta, rho)
