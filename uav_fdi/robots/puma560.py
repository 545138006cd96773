"""The PUMA560's first three joints (joints 4-6 locked at 0) for the robot fault-diagnosis paper.

Model (reference notes ``uidfo-and-robot-observers.md`` section 4.7 (a)): the explicit
model of Armstrong, Khatib & Burdick 1986 (the paper's ref. [31]), ``M(q) q'' + C(q, q') q'
+ G(q) = tau`` in SI units, gravity along -z of the base, ``q2 = 0`` the AKB zero.  C is built
from the Christoffel symbols of M (so ``M' - 2 C`` is skew-symmetric); the derivatives of M
are taken by complex-step differentiation of the same formulas (exact to rounding).

Around it, the paper's simulation set-up (notes section 4.1 and 4.6):

* :func:`fault_profile` -- eq. (3), ``gamma_i(t - T_f) = 1 - exp(-phi_i (t - T_f))`` after T_f;
* :func:`phi1` -- the paper's fault (57); :func:`phi2` -- our stand-in for the lost (58),
  a fault whose rate exceeds the SOSM's admissible bound;
* :class:`Friction` -- viscous plus smoothed Coulomb friction, the modelling uncertainty eta;
* :func:`computed_torque` -- eq. (5);
* :func:`desired_trajectory` -- our stand-in for the lost Fig. 3 trajectory.

Every function takes an optional leading batch axis on ``q``, ``qd`` and ``tau``.

Example
-------
>>> import numpy as np
>>> model = Puma560()
>>> M = model.mass(np.zeros(3))
>>> bool(np.all(np.linalg.eigvalsh(M) > 0)), round(float(model.gravity(np.zeros(3))[1]), 3)  # g1 + g4
(True, -36.951)
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

__all__ = [
    "AKBConstants",
    "AKB_1986",
    "Puma560",
    "Friction",
    "CORKE_FRICTION",
    "fault_profile",
    "fault_profile_rate",
    "phi1",
    "phi2",
    "FAULTS",
    "desired_trajectory",
    "computed_torque",
    "KP",
    "KD",
    "basis_mass",
    "basis_gravity",
    "fit_akb_constants",
    "with_constants",
    "CORKE_AKB_LINKS",
]


@dataclass(frozen=True)
class AKBConstants:
    """The lumped inertial (kg m^2) and gravity (N m) constants of the AKB explicit model.

    ``Im1..Im3`` are the reflected motor inertias ``G^2 Jm`` added to ``M_ii``.

    Parameters
    ----------
    I1, I2, I3, I4, I5, I6, I7, I8, I9, I10, I11, I12, I13, I15, I16, I18, I21, I22 : float
        The lumped inertial constants, kg m^2 (AKB 1986).
    Im1, Im2, Im3 : float
        Reflected motor inertias ``G^2 Jm`` of joints 1-3, kg m^2.
    g1, g2, g3, g4, g5 : float
        The gravity constants, N m.
    """

    I1: float = 1.43
    I2: float = 1.75
    I3: float = 1.38
    I4: float = 0.69
    I5: float = 0.372
    I6: float = 0.333
    I7: float = 0.298
    I8: float = -0.134
    I9: float = 0.0238
    I10: float = -0.0213
    I11: float = -0.0142
    I12: float = -0.011
    I13: float = -0.00379
    I15: float = 0.00125
    I16: float = 0.00124
    I18: float = 0.000431
    I21: float = -0.0001
    I22: float = -0.000058
    Im1: float = 1.14
    Im2: float = 4.71
    Im3: float = 0.827
    g1: float = -37.2
    g2: float = -8.44
    g3: float = 1.02
    g4: float = 0.249
    g5: float = -0.0282

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: The constants as published by Armstrong, Khatib & Burdick 1986 (notes section 4.7 (a), [lit]).
AKB_1986 = AKBConstants()

#: Corke's ``mdl_puma560akb.m`` link data (modified DH, notes section 4.7 (b)), one row per link:
#: ``(d, a_{i-1}, alpha_{i-1}, m, r_com, (Ixx, Iyy, Izz) about the COM, Jm, gear ratio)``, SI units.
#: Used to cross-check the explicit model against an independent Newton-Euler computation.
CORKE_AKB_LINKS = (
    (0.0, 0.0, 0.0, 0.0, (0, 0, 0), (0, 0, 0.35), 291e-6, -62.6111),
    (0.2435, 0.0, -np.pi / 2, 17.4, (0.068, 0.006, -0.016), (0.13, 0.524, 0.539), 409e-6, 107.815),
    (-0.0934, 0.4318, 0.0, 4.8, (0, -0.070, 0.014), (0.066, 0.0125, 0.066), 299e-6, -53.7063),
    (0.4331, -0.0203, np.pi / 2, 0.82, (0, 0, -0.019), (1.8e-3, 1.8e-3, 1.3e-3), 35e-6, 76.0364),
    (0.0, 0.0, -np.pi / 2, 0.34, (0, 0, 0), (0.3e-3, 0.3e-3, 0.4e-3), 35e-6, 71.923),
    (0.0, 0.0, np.pi / 2, 0.09, (0, 0, 0.032), (0.15e-3, 0.15e-3, 0.04e-3), 35e-6, 76.686),
)


def _trig(q):
    q2, q3 = q[..., 1], q[..., 2]
    return np.sin(q2), np.cos(q2), np.sin(q2 + q3), np.cos(q2 + q3), np.sin(q3), np.cos(q3)


def basis_mass(q):
    """The independent functions of (q2, q3) the AKB ``M`` is a linear combination of.

    Returns a dict ``entry -> (names, values)`` with ``values`` of shape (..., k): the
    identifiable combinations of the AKB constants multiply these (used to fit the
    constants from another model, e.g. the Robotics Toolbox's Puma560).

    Parameters
    ----------
    q : ndarray (..., 3)
        Joint angles, rad.
    """
    s2, c2, s23, c23, s3, c3 = _trig(q)
    one = np.ones_like(s2)
    st = lambda *a: np.stack(a, axis=-1)  # noqa: E731
    return {
        (0, 0): (["1", "c2^2", "s23^2", "s23c23", "s2c2", "c2s23", "c2c23"],
                 st(one, c2 ** 2, s23 ** 2, s23 * c23, s2 * c2, c2 * s23, c2 * c23)),
        (0, 1): (["s2", "c23", "c2", "s23"], st(s2, c23, c2, s23)),
        (0, 2): (["c23", "s23"], st(c23, s23)),
        (1, 1): (["1", "s3", "c3"], st(one, s3, c3)),
        (1, 2): (["1", "s3", "c3"], st(one, s3, c3)),
        (2, 2): (["1"], st(one)),
    }


def basis_gravity(q):
    """The independent functions of (q2, q3) that ``G2`` and ``G3`` combine (``G1 = 0``).

    Parameters
    ----------
    q : ndarray (..., 3)
        Joint angles, rad.
    """
    s2, c2, s23, c23, _, _ = _trig(q)
    return {1: (["c2", "s23", "s2", "c23"], np.stack([c2, s23, s2, c23], axis=-1)),
            2: (["s23", "c23"], np.stack([s23, c23], axis=-1))}


@dataclass(frozen=True)
class Puma560:
    """The first three joints of the PUMA560 (AKB explicit model, notes section 4.7 (a)).

    Parameters
    ----------
    constants : AKBConstants
        Lumped constants; default the published AKB 1986 values.

    Example
    -------
    >>> import numpy as np
    >>> m = Puma560()
    >>> q, qd = np.array([0.1, -0.4, 0.3]), np.array([0.2, -0.1, 0.3])
    >>> S = m.mass_rate(q, qd) - 2 * m.coriolis(q, qd)
    >>> bool(np.allclose(S, -S.T, atol=1e-12))
    True
    """

    constants: AKBConstants = field(default_factory=AKBConstants)

    # ---- (a) M(q): AKB explicit formulas --------------------------------------------------
    def mass(self, q) -> np.ndarray:
        """Inertia matrix ``M(q)``, shape (..., 3, 3); works for complex ``q`` (complex step)."""
        k = self.constants
        s2, c2, s23, c23, s3, c3 = _trig(q)
        m11 = (k.Im1 + k.I1 + k.I3 * c2 ** 2 + k.I7 * s23 ** 2 + k.I10 * s23 * c23 + k.I11 * s2 * c2
               + k.I21 * s23 ** 2
               + 2 * (k.I5 * c2 * s23 + k.I12 * c2 * c23 + k.I15 * s23 ** 2 + k.I16 * c2 * s23
                      + k.I22 * s23 * c23))
        m12 = k.I4 * s2 + k.I8 * c23 + k.I9 * c2 + k.I13 * s23 - k.I18 * c23
        m13 = k.I8 * c23 + k.I13 * s23 - k.I18 * c23
        m22 = k.Im2 + k.I2 + k.I6 + 2 * (k.I5 * s3 + k.I12 * c3 + k.I15 + k.I16 * s3)
        m23 = k.I5 * s3 + k.I6 + k.I12 * c3 + k.I16 * s3 + 2 * k.I15
        M = np.empty(np.shape(s2) + (3, 3), dtype=np.result_type(s2, float))
        M[..., 0, 0] = m11
        M[..., 0, 1] = M[..., 1, 0] = m12
        M[..., 0, 2] = M[..., 2, 0] = m13
        M[..., 1, 1] = m22
        M[..., 1, 2] = M[..., 2, 1] = m23
        M[..., 2, 2] = k.Im3 + k.I6 + 2 * k.I15
        return M

    def gravity(self, q) -> np.ndarray:
        """Gravity torques ``G(q)``, shape (..., 3)."""
        k = self.constants
        s2, c2, s23, c23, _, _ = _trig(q)
        g2 = k.g1 * c2 + k.g2 * s23 + k.g3 * s2 + k.g4 * c23 + k.g5 * s23
        out = np.zeros(np.shape(s2) + (3,))
        out[..., 1] = g2
        out[..., 2] = k.g2 * s23 + k.g4 * c23 + k.g5 * s23
        return out

    def mass_derivatives(self, q) -> np.ndarray:
        """``dM/dq_i``, shape (..., 3, 3, 3) with ``i`` the first of the three (analytic; M does not depend on q1)."""
        q = np.asarray(q, dtype=float)
        k = self.constants
        s2, c2, s23, c23, s3, c3 = _trig(q)
        a7, b, e, g, h = k.I7 + k.I21 + 2 * k.I15, k.I10 + 2 * k.I22, 2 * (k.I5 + k.I16), 2 * k.I12, k.I8 - k.I18
        common = 2 * a7 * s23 * c23 + b * (c23 ** 2 - s23 ** 2)
        out = np.zeros(q.shape[:-1] + (3, 3, 3))
        d2, d3 = out[..., 1, :, :], out[..., 2, :, :]
        d2[..., 0, 0] = (-2 * k.I3 * c2 * s2 + common + k.I11 * (c2 ** 2 - s2 ** 2)
                         + e * (c2 * c23 - s2 * s23) - g * (s2 * c23 + c2 * s23))
        d3[..., 0, 0] = common + e * c2 * c23 - g * c2 * s23
        m13 = -h * s23 + k.I13 * c23
        d2[..., 0, 1] = d2[..., 1, 0] = k.I4 * c2 - k.I9 * s2 + m13
        d3[..., 0, 1] = d3[..., 1, 0] = m13
        d2[..., 0, 2] = d2[..., 2, 0] = d3[..., 0, 2] = d3[..., 2, 0] = m13
        d3[..., 1, 1] = e * c3 - g * s3
        d3[..., 1, 2] = d3[..., 2, 1] = (k.I5 + k.I16) * c3 - k.I12 * s3
        return out

    def mass_derivatives_complex_step(self, q, h=1e-30) -> np.ndarray:
        """``dM/dq_i`` by complex-step differentiation of :meth:`mass` (a check of the analytic form)."""
        q = np.asarray(q, dtype=float)
        out = np.zeros(q.shape[:-1] + (3, 3, 3))
        for i in range(3):
            qc = q.astype(complex)
            qc[..., i] += 1j * h
            out[..., i, :, :] = self.mass(qc).imag / h
        return out

    def mass_rate(self, q, qd) -> np.ndarray:
        """``M'(q) = sum_i dM/dq_i qd_i``, shape (..., 3, 3)."""
        return np.einsum("...ijk,...i->...jk", self.mass_derivatives(q), qd)

    def coriolis(self, q, qd) -> np.ndarray:
        """``C(q, qd)`` from the Christoffel symbols of M.

        ``C_kj = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) qd_i``.
        """
        dM = self.mass_derivatives(q)  # dM[..., i, k, j] = dM_kj / dq_i
        t2 = np.swapaxes(dM, -3, -1)  # [i, k, j] <- dM_ki/dq_j = dM[j, k, i]
        t3 = np.swapaxes(dM, -3, -2)  # [i, k, j] <- dM_ij/dq_k = dM[k, i, j]
        gamma = 0.5 * (dM + t2 - t3)
        return np.einsum("...ikj,...i->...kj", gamma, qd)

    def terms(self, q, qd):
        """``(M, C qd, G)`` at once (one trigonometric evaluation, for the simulation loop)."""
        return self.mass(q), np.einsum("...ij,...j->...i", self.coriolis(q, qd), qd), self.gravity(q)

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """``q'' = M^-1 (tau - C q' - G)``: the nominal ``f(q, x, tau)`` of eq. (7) with ``x = q'``."""
        M = self.mass(q)
        rhs = tau - np.einsum("...ij,...j->...i", self.coriolis(q, qd), qd) - self.gravity(q)
        return np.linalg.solve(M, rhs[..., None])[..., 0]


# ---- friction (the modelling uncertainty eta) ---------------------------------------------
@dataclass(frozen=True)
class Friction:
    """Viscous plus smoothed Coulomb friction at the links, ``F = B qd + Tc tanh(qd / v_s)`` (N m).

    Corke's motor-referenced PUMA560 friction, referred to the links (notes section 4.7 (c)):
    viscous 5.80, 9.50, 3.98 N m s/rad, Coulomb the mean of the +/- values.  ``scale``
    multiplies both (the paper's uncertainties (55)-(56) are lost; see docs/robot-observers.md).

    Parameters
    ----------
    viscous : tuple of float
        Viscous coefficients of joints 1-3, N m s/rad.
    coulomb : tuple of float
        Coulomb torques of joints 1-3, N m.
    smoothing_rad_s : float
        The joint rate ``v_s`` of the ``tanh`` smoothing, rad/s.
    scale : float
        Factor on both.
    """

    viscous: tuple = (5.80, 9.50, 3.98)
    coulomb: tuple = (25.95, 10.63, 6.37)
    smoothing_rad_s: float = 0.05
    scale: float = 1.0

    def torque(self, qd) -> np.ndarray:
        b, tc = np.asarray(self.viscous), np.asarray(self.coulomb)
        return self.scale * (b * qd + tc * np.tanh(qd / self.smoothing_rad_s))


#: Corke's friction, link-referenced, unscaled.
CORKE_FRICTION = Friction()


# ---- fault profile and faults (eqs. 2-3, 57) --------------------------------------------
def fault_profile(t, t_fault, rate) -> np.ndarray:
    """Eq. (3): ``gamma_i = 0`` for ``t < T_f``, ``1 - exp(-rate_i (t - T_f))`` after.

    ``rate = inf`` gives the abrupt (step) fault.  ``t`` may carry any shape broadcastable
    against ``rate``.

    Parameters
    ----------
    t : float or ndarray
        Time, s.
    t_fault : float
        The fault's onset ``T_f``, s.
    rate : float or ndarray
        The rate ``rate_i`` per joint, 1/s (``inf``: a step).

    Example
    -------
    >>> round(float(fault_profile(11.0, 10.0, 1.0)), 4)
    0.6321
    """
    t = np.asarray(t, dtype=float)
    rate = np.asarray(rate, dtype=float)
    dt = t - t_fault
    with np.errstate(invalid="ignore", over="ignore"):
        g = np.where(np.isinf(rate), 1.0, -np.expm1(-rate * np.maximum(dt, 0.0)))
    return np.where(dt >= 0.0, g, 0.0)


def fault_profile_rate(t, t_fault, rate) -> np.ndarray:
    """``d gamma_i / dt = rate_i exp(-rate_i (t - T_f))`` after ``T_f`` (finite rates only).

    Parameters
    ----------
    t : float or ndarray
        Time, s.
    t_fault : float
        The fault's onset ``T_f``, s.
    rate : float or ndarray
        The rate ``rate_i`` per joint, 1/s (finite).
    """
    t = np.asarray(t, dtype=float)
    dt = t - t_fault
    return np.where(dt >= 0.0, rate * np.exp(-rate * np.maximum(dt, 0.0)), 0.0)


def phi1(q, qd, tau=None) -> np.ndarray:
    """The paper's fault (57), rad/s^2 (OCR reading ``10 q1^3``, notes section 4.6).

    Parameters
    ----------
    q, qd : ndarray (..., 3)
        Joint angles (rad) and rates (rad/s).
    tau : ndarray (..., 3), optional
        Joint torques (unused; the fault signature's interface).
    """
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    return np.stack([10.0 * q1 ** 3 + 0.5 * qd[..., 1] + 10.0 * q3,
                     1.24 * q2 + 0.04 * qd[..., 1] + 0.6 * np.sin(qd[..., 2]),
                     0.6 * np.sin(q1) + 5.0 * q3 + 3.0 * np.sin(q3)], -1)


def phi2(q, qd, tau=None) -> np.ndarray:
    """Our stand-in for the lost fault (58): twice phi1, with an abrupt onset (see :data:`FAULTS`).

    Its rate along the trajectory exceeds the admissible ``delta < 2.93`` of ``k1 = k2 = 4``
    (notes section 4.4) at the onset (a step) and again wherever the arm moves fast, while it
    stays a smooth function of the network's inputs.

    Parameters
    ----------
    q, qd : ndarray (..., 3)
        Joint angles (rad) and rates (rad/s).
    tau : ndarray (..., 3), optional
        Joint torques (unused; the fault signature's interface).
    """
    return 2.0 * phi1(q, qd)


#: Fault name -> (function, fault rate phi_i of eq. (3), 1/s).
FAULTS = {"phi1": (phi1, 0.5), "phi2": (phi2, np.inf)}


# ---- trajectory and computed-torque control (eq. 5) -------------------------------------
#: Computed-torque gains (eq. 5), multiples of I as in the paper (its values are lost).
KP = 100.0
KD = 20.0

_TRAJ_AMP = np.array([0.4, 0.3, 0.4])
_TRAJ_W = np.array([0.5, 0.6, 0.4])
_TRAJ_OFF = np.array([0.0, -0.3, 0.2])


def desired_trajectory(t):
    """Our stand-in for the lost desired trajectory: ``q_d = off + a sin(w t)`` per joint.

    Returns ``(q_d, qd_d, qdd_d)``, each (..., 3) for ``t`` of shape (...).

    Parameters
    ----------
    t : float or ndarray
        Time, s.
    """
    t = np.asarray(t, dtype=float)[..., None]
    s, c = np.sin(_TRAJ_W * t), np.cos(_TRAJ_W * t)
    return _TRAJ_OFF + _TRAJ_AMP * s, _TRAJ_AMP * _TRAJ_W * c, -_TRAJ_AMP * _TRAJ_W ** 2 * s


def computed_torque(model: Puma560, q, qd, q_d, qd_d, qdd_d, kp=KP, kd=KD, M=None, Cqd=None, G=None) -> np.ndarray:
    """Eq. (5): ``tau = M(q) [qdd_d + Kd (qd_d - qd) + Kp (q_d - q)] + C(q, qd) qd + G(q)``.

    ``M``, ``Cqd`` (= C qd) and ``G`` may be passed when already computed at (q, qd).

    Parameters
    ----------
    model : Puma560
        The arm's model.
    q, qd : ndarray (..., 3)
        Joint angles and rates.
    q_d, qd_d, qdd_d : ndarray (..., 3)
        The desired angles, rates and accelerations.
    kp, kd : float
        Proportional and derivative gains (default :data:`KP`, :data:`KD`).
    M, Cqd, G : ndarray, optional
        ``M(q)``, ``C(q, qd) qd`` and ``G(q)`` when already computed.
    """
    M = model.mass(q) if M is None else M
    Cqd = np.einsum("...ij,...j->...i", model.coriolis(q, qd), qd) if Cqd is None else Cqd
    G = model.gravity(q) if G is None else G
    v = qdd_d + kd * (qd_d - qd) + kp * (q_d - q)
    return np.einsum("...ij,...j->...i", M, v) + Cqd + G


def with_constants(model: Puma560, **changes) -> Puma560:
    """A copy of ``model`` with some constants replaced.

    Parameters
    ----------
    model : Puma560
        The model to copy.
    **changes
        Constants of :class:`AKBConstants` to replace, by name.
    """
    return Puma560(replace(model.constants, **changes))


def fit_akb_constants(Q, M, G, motor_inertia) -> tuple[AKBConstants, float]:
    """AKB constants that reproduce another model's ``M(q)`` and ``G(q)`` (least squares on the AKB basis).

    Each entry of ``M`` and ``G`` is fitted on its own basis (:func:`basis_mass`,
    :func:`basis_gravity`); the constants are then read off one entry each (``I5`` and
    ``I12`` from M11, ``I8`` and ``I13`` from M12, ``I6`` from M23, ``g2`` and ``g4`` from
    G2), with the small constants (I15, I16, I18, I21, I22, g5) absorbed (set to 0).  The
    other entries that share those constants (M13, M22, M23's s3/c3, M33, G3) are not used,
    so agreement of the fitted model with the source on fresh configurations tests the AKB
    structure, not only the fit.

    Parameters
    ----------
    Q : array (K, 3)
        Configurations (AKB joint convention).
    M, G : arrays (K, 3, 3) and (K, 3)
        The other model's inertia matrices and gravity torques at ``Q``.
    motor_inertia : sequence of 3 floats
        Reflected motor inertias ``G_i^2 Jm_i`` (kg m^2) included in ``M``.

    Returns
    -------
    constants : AKBConstants
    residual : float
        Largest absolute fit residual over all entries (kg m^2 or N m).
    """
    Q, M, G = np.asarray(Q, float), np.asarray(M, float), np.asarray(G, float)
    coef, res = {}, 0.0
    for (i, j), (names, V) in basis_mass(Q).items():
        c = np.linalg.lstsq(V, M[:, i, j], rcond=None)[0]
        res = max(res, float(np.abs(V @ c - M[:, i, j]).max()))
        coef[(i, j)] = dict(zip(names, c))
    for i, (names, V) in basis_gravity(Q).items():
        c = np.linalg.lstsq(V, G[:, i], rcond=None)[0]
        res = max(res, float(np.abs(V @ c - G[:, i]).max()))
        coef[("G", i)] = dict(zip(names, c))
    res = max(res, float(np.abs(G[:, 0]).max()))
    Im1, Im2, Im3 = (float(v) for v in motor_inertia)
    m11, m12, g2 = coef[(0, 0)], coef[(0, 1)], coef[("G", 1)]
    I6 = coef[(1, 2)]["1"]
    k = AKBConstants(
        I1=m11["1"] - Im1, I3=m11["c2^2"], I7=m11["s23^2"], I10=m11["s23c23"], I11=m11["s2c2"],
        I5=m11["c2s23"] / 2, I12=m11["c2c23"] / 2,
        I4=m12["s2"], I8=m12["c23"], I9=m12["c2"], I13=m12["s23"],
        I6=I6, I2=coef[(1, 1)]["1"] - Im2 - I6,
        I15=0.0, I16=0.0, I18=0.0, I21=0.0, I22=0.0,
        Im1=Im1, Im2=Im2, Im3=Im3,
        g1=g2["c2"], g2=g2["s23"], g3=g2["s2"], g4=g2["c23"], g5=0.0)
    return k, res
