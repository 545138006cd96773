"""Analytic A and B of the UAV paper's appendix C, evaluated for the built-in model.

The paper (Bateman, Noura & Ouladsine, appendix C) writes the Jacobians of the
wind-axis equations of motion entry by entry, in ONERA notation: ``Cx`` drag,
``Cy`` side force, ``Cz`` lift (aerodynamic axes), ``F_xprop0`` the thrust
gain, ``J11 ... J33`` entries of the inverse inertia matrix.  This module
evaluates those formulas with the built-in model's coefficients, as an
independent check of the finite-difference linearisation.  Where the reference
notes mark a formula as reconstructed, or where our model has a term the
paper's does not, the code says so:

* thrust is static (``T = max_thrust_N * throttle``), so the paper's
  ``-F_xprop0 cos(alpha) cos(beta) dx / (m V)`` term of A_VV is absent;
* our lift has a pitch-rate term ``CL_q``, which adds ``-qbar S CL_q c / (2 V)
  / (m V cos beta)`` to A_alpha_q (the paper has exactly 1) and a V-derivative
  to A_alpha_V; the side force has ``CY_p``, ``CY_r`` terms in A_beta_p,
  A_beta_r;
* the lateral derivatives do not depend on alpha in Beard & McLain's model, so
  the paper's ``Cl_beta_alpha ...`` terms of A_p_alpha and A_r_alpha vanish;
* signs of the bracketed A_alpha_V and A_beta_V terms, unclear in the OCR,
  follow from differentiating the equations;
* the density gradient with height (Z column) is neglected, as in the paper.

Example
-------
>>> import numpy as np
>>> from uav_fdi.dynamics.builtin import BuiltinBackend
>>> from uav_fdi.linear.trim import trim
>>> plant = BuiltinBackend("aerosonde")
>>> tp = trim(plant, 25.0, 100.0)
>>> A, B = appendix_c_matrices(plant.ac, tp.x, tp.u)
>>> round(float(A[0, 5]), 6)   # A_phi_p = 1
1.0
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from uav_fdi.aircraft.params import AircraftParams
from uav_fdi.aircraft.surfaces import control_derivatives
from uav_fdi.dynamics.aero import AeroModel
from uav_fdi.dynamics.atmosphere import G0, isa_density

__all__ = ["appendix_c_matrices", "lift_slope"]


def lift_slope(alpha: float, aero: dict) -> float:
    """dCL/dalpha of the stall-blended static lift curve (analytic).

    Parameters
    ----------
    alpha : float
        Angle of attack, rad.
    aero : dict
        The aircraft's aerodynamic coefficients (``AircraftParams.aero``).
    """
    M, a0 = aero["stall_blend_M"], aero["stall_alpha0_rad"]
    e1, e2 = np.exp(-M * (alpha - a0)), np.exp(M * (alpha + a0))
    de1, de2 = -M * e1, M * e2
    num, den = 1 + e1 + e2, (1 + e1) * (1 + e2)
    sig = num / den
    dsig = ((de1 + de2) * den - num * (de1 * (1 + e2) + (1 + e1) * de2)) / den**2
    lin = aero["CL0"] + aero["CL_alpha"] * alpha
    sgn = np.sign(alpha)
    fp = 2 * sgn * np.sin(alpha) ** 2 * np.cos(alpha)
    dfp = 2 * sgn * (2 * np.sin(alpha) * np.cos(alpha) ** 2 - np.sin(alpha) ** 3)
    return float((1 - sig) * aero["CL_alpha"] - dsig * lin + sig * dfp + dsig * fp)


def appendix_c_matrices(ac: AircraftParams, x, u) -> tuple[np.ndarray, np.ndarray]:
    """A (9x9) and B (9x6) from the appendix-C formulas at state x, input u.

    Parameters
    ----------
    ac : AircraftParams
        The aircraft.
    x : array_like (9,)
        The state ``[phi, theta, V, alpha, beta, p, q, r, Z]`` (SI).
    u : array_like (6,)
        The input ``[throttle, aileron_right, aileron_left, elevator_right, elevator_left, rudder]``.
    """
    o = _operating_point(ac, x, u)
    _aero_coefficients(ac, o, u)
    A = np.zeros((9, 9))
    _kinematics_rows(A, o)
    _airspeed_row(A, o)
    _sideslip_row(A, o)
    _angle_of_attack_row(A, o)
    _angular_rate_rows(A, o)
    B = _control_matrix(o)
    return A, B


def _operating_point(ac, x, u):
    """The state's angles and rates, their sines and cosines, dynamic pressure, thrust and inertia."""
    phi, th, V, al, be, p, q, r, Z = map(float, x)
    o = SimpleNamespace(phi=phi, th=th, V=V, al=al, be=be, p=p, q=q, r=r, Z=Z)
    o.a = ac.aero
    o.ctl = control_derivatives(ac)
    o.m, o.S, o.b, o.c = ac.mass_kg, ac.wing_area_m2, ac.wing_span_m, ac.mean_chord_m
    o.rho = float(isa_density(-Z))
    o.qbar = 0.5 * o.rho * V**2
    o.qS = o.qbar * o.S
    o.T_max = ac.max_thrust_N
    o.T = o.T_max * u[0]
    o.g = G0
    o.sf, o.cf, o.st, o.ct = np.sin(phi), np.cos(phi), np.sin(th), np.cos(th)
    o.sa, o.ca, o.sb, o.cb = np.sin(al), np.cos(al), np.sin(be), np.cos(be)
    o.tb = o.sb / o.cb
    I = ac.inertia_kgm2
    o.Ix, o.Iy, o.Iz, o.Ixz = I[0, 0], I[1, 1], I[2, 2], -I[0, 2]
    Ji = np.linalg.inv(I)
    o.J11, o.J13, o.J22, o.J31, o.J33 = Ji[0, 0], Ji[0, 2], Ji[1, 1], Ji[2, 0], Ji[2, 2]
    return o


def _aero_coefficients(ac, o, u):
    """The aerodynamic coefficients, their alpha and V derivatives and the ONERA aerodynamic-axis ones (set on o)."""
    V, al, be, p, q, r, a, b, c = o.V, o.al, o.be, o.p, o.q, o.r, o.a, o.b, o.c
    cb, sb = o.cb, o.sb
    model = AeroModel(ac)
    CL, CD, CY, Cl, Cm, Cn = (float(v[0]) for v in model.coefficients(
        np.array([V]), np.array([al]), np.array([be]), np.array([[p, q, r]]), np.atleast_2d(u)))
    o.CL, o.CD, o.CY, o.Cl, o.Cm, o.Cn = CL, CD, CY, Cl, Cm, Cn
    e_ar = np.pi * ac.oswald_efficiency * ac.aspect_ratio
    o.CL_a = lift_slope(al, a)
    o.CD_a = 2 * a["CL_alpha"] * (a["CL0"] + a["CL_alpha"] * al) / e_ar
    # V-derivatives of the coefficients through the rate terms c q / (2V), b p / (2V)
    o.CL_V = -a["CL_q"] * c * q / (2 * V**2)
    o.CD_V = -a["CD_q"] * c * q / (2 * V**2)
    o.CY_V = -(a["CY_p"] * p + a["CY_r"] * r) * b / (2 * V**2)
    o.Cl_V = -(a["Cl_p"] * p + a["Cl_r"] * r) * b / (2 * V**2)
    o.Cn_V = -(a["Cn_p"] * p + a["Cn_r"] * r) * b / (2 * V**2)
    o.Cm_V = -a["Cm_q"] * c * q / (2 * V**2)

    # ONERA aerodynamic-axis coefficients: Cx drag, Cy side force, Cz lift
    o.Cx = CD * cb - CY * sb
    o.Cy = CD * sb + CY * cb
    o.Cx_b = -CD * sb - a["CY_beta"] * sb - CY * cb
    o.Cy_b = CD * cb + a["CY_beta"] * cb - CY * sb


def _kinematics_rows(A, o):
    """The rows of phi, theta and Z (the kinematics)."""
    iphi, ith, iV, ia, ib, ip, iq, ir, iZ = range(9)
    V, q, r = o.V, o.q, o.r
    sf, cf, st, ct, sa, ca, sb, cb = o.sf, o.cf, o.st, o.ct, o.sa, o.ca, o.sb, o.cb
    A[iphi, ip] = 1.0
    A[iphi, iq] = sf * st / ct
    A[iphi, ir] = cf * st / ct
    A[iphi, iphi] = (q * cf - r * sf) * st / ct
    A[iphi, ith] = (q * sf + r * cf) / ct**2
    A[ith, iq] = cf
    A[ith, ir] = -sf
    A[ith, iphi] = -q * sf - r * cf
    A[iZ, iV] = -st * ca * cb + sf * ct * sb + sa * cb * cf * ct
    A[iZ, ib] = V * (st * ca * sb + sf * ct * cb - sa * cf * ct * sb)
    A[iZ, ia] = V * (st * cb * sa + cb * cf * ct * ca)
    A[iZ, iphi] = V * (ct * sb * cf - sa * cb * ct * sf)
    A[iZ, ith] = -V * (ct * ca * cb + sf * sb * st + sa * cb * cf * st)


def _airspeed_row(A, o):
    """The row of the airspeed V."""
    iphi, ith, iV, ia, ib, ip, iq, ir, iZ = range(9)
    V, a, b, c, m, g, T, qS = o.V, o.a, o.b, o.c, o.m, o.g, o.T, o.qS
    sf, cf, st, ct, sa, ca, sb, cb = o.sf, o.cf, o.st, o.ct, o.sa, o.ca, o.sb, o.cb
    Cx, Cx_b, CD_V, CY_V, CD_a = o.Cx, o.Cx_b, o.CD_V, o.CY_V, o.CD_a
    A[iV, iV] = -2 * qS * Cx / (m * V) - qS * (CD_V * cb - CY_V * sb) / m
    A[iV, ib] = g * (ca * st * sb + ct * sf * cb - sa * sb * ct * cf) - T * ca * sb / m - qS * Cx_b / m
    A[iV, ia] = g * (cb * st * sa + ca * cb * ct * cf) - T * sa * cb / m - qS * CD_a * cb / m
    A[iV, iphi] = g * (sb * ct * cf - sa * cb * ct * sf)
    A[iV, ith] = -g * (ca * cb * ct + sa * cb * st * cf + sb * sf * st)
    A[iV, iq] = -qS * a["CD_q"] * c / (2 * V) * cb / m
    A[iV, ip] = qS * a["CY_p"] * b / (2 * V) * sb / m
    A[iV, ir] = qS * a["CY_r"] * b / (2 * V) * sb / m


def _sideslip_row(A, o):
    """The row of the sideslip beta."""
    iphi, ith, iV, ia, ib, ip, iq, ir, iZ = range(9)
    V, p, r, a, b, m, g, T, qS = o.V, o.p, o.r, o.a, o.b, o.m, o.g, o.T, o.qS
    sf, cf, st, ct, sa, ca, sb, cb = o.sf, o.cf, o.st, o.ct, o.sa, o.ca, o.sb, o.cb
    Cy, Cy_b, CY_V, CD_a = o.Cy, o.Cy_b, o.CY_V, o.CD_a
    Gb = ca * sb * st + cb * sf * ct - sa * sb * cf * ct
    A[ib, iV] = (
        qS * Cy / (m * V**2) + qS * CY_V * cb / (m * V) + T * ca * sb / (m * V**2) - g * Gb / V**2
    )
    A[ib, ib] = (
        -g / V * (sb * ct * sf - ca * cb * st + sa * cb * ct * cf) + qS * Cy_b / (m * V) - T * ca * cb / (m * V)
    )
    A[ib, ia] = p * ca + r * sa + (qS * CD_a * sb + T * sa * sb) / (m * V) - g * (sa * sb * st + ca * sb * cf * ct) / V
    A[ib, ip] = sa + qS * a["CY_p"] * b / (2 * V) * cb / (m * V)
    A[ib, ir] = -ca + qS * a["CY_r"] * b / (2 * V) * cb / (m * V)
    A[ib, iphi] = g / V * (cb * ct * cf + sa * sb * ct * sf)
    A[ib, ith] = -g / V * (cb * st * sf - ca * sb * ct - sa * sb * st * cf)


def _angle_of_attack_row(A, o):
    """The row of the angle of attack alpha."""
    iphi, ith, iV, ia, ib, ip, iq, ir, iZ = range(9)
    V, p, r, a, c, m, g, T, qS = o.V, o.p, o.r, o.a, o.c, o.m, o.g, o.T, o.qS
    sf, cf, st, ct, sa, ca, sb, cb, tb = o.sf, o.cf, o.st, o.ct, o.sa, o.ca, o.sb, o.cb, o.tb
    CL, CL_V, CL_a = o.CL, o.CL_V, o.CL_a
    N_a = -qS * CL - T * sa
    Ga = sa * st + ca * ct * cf
    A[ia, iV] = -qS * CL / (m * V**2 * cb) + T * sa / (m * V**2 * cb) - qS * CL_V / (m * V * cb) - g * Ga / (V**2 * cb)
    A[ia, ib] = -(p * ca + r * sa) / cb**2 + g * sb / (V * cb**2) * Ga + N_a * sb / (m * V * cb**2)
    A[ia, ia] = g / (V * cb) * (ca * st - sa * ct * cf) + (p * sa - r * ca) * tb - T * ca / (m * V * cb) - qS * CL_a / (m * V * cb)
    A[ia, ip] = -ca * tb
    A[ia, iq] = 1.0 - qS * a["CL_q"] * c / (2 * V) / (m * V * cb)
    A[ia, ir] = -sa * tb
    A[ia, ith] = g * (sa * ct - ca * st * cf) / (V * cb)
    A[ia, iphi] = -g * ca * ct * sf / (V * cb)


def _angular_rate_rows(A, o):
    """The rows of the body rates p, q and r."""
    iphi, ith, iV, ia, ib, ip, iq, ir, iZ = range(9)
    V, p, q, r, a, b, c, qS = o.V, o.p, o.q, o.r, o.a, o.b, o.c, o.qS
    Ix, Iy, Iz, Ixz = o.Ix, o.Iy, o.Iz, o.Ixz
    J11, J13, J22, J31, J33 = o.J11, o.J13, o.J22, o.J31, o.J33
    Cl, Cn, Cm, Cl_V, Cn_V, Cm_V = o.Cl, o.Cn, o.Cm, o.Cl_V, o.Cn_V, o.Cm_V
    # roll and yaw rates: J11/J13 (p row) and J31/J33 (r row)
    for row, (Jl, Jn) in ((ip, (J11, J13)), (ir, (J31, J33))):
        A[row, iV] = qS * b * (2 * (Jl * Cl + Jn * Cn) / V + Jl * Cl_V + Jn * Cn_V)
        A[row, ib] = qS * b * (Jl * a["Cl_beta"] + Jn * a["Cn_beta"])
        A[row, ia] = 0.0
        A[row, ip] = qS * b * b / (2 * V) * (Jl * a["Cl_p"] + Jn * a["Cn_p"]) + (Jl * Ixz + Jn * (Ix - Iy)) * q
        A[row, iq] = Jl * ((Iy - Iz) * r + Ixz * p) + Jn * ((Ix - Iy) * p - Ixz * r)
        A[row, ir] = qS * b * b / (2 * V) * (Jl * a["Cl_r"] + Jn * a["Cn_r"]) + (Jl * (Iy - Iz) - Jn * Ixz) * q
    # pitch rate
    A[iq, iV] = qS * c * J22 * (2 * Cm / V + Cm_V)
    A[iq, ia] = J22 * qS * c * a["Cm_alpha"]
    A[iq, iq] = J22 * qS * c * a["Cm_q"] * c / (2 * V)
    A[iq, ip] = J22 * ((Iz - Ix) * r - 2 * Ixz * p)
    A[iq, ir] = J22 * ((Iz - Ix) * p + 2 * Ixz * r)


def _control_matrix(o):
    """B: the thrust column and the five surfaces' control derivatives."""
    iphi, ith, iV, ia, ib, ip, iq, ir, iZ = range(9)
    V, b, c, m, qS, T_max, ctl = o.V, o.b, o.c, o.m, o.qS, o.T_max, o.ctl
    sa, ca, sb, cb = o.sa, o.ca, o.sb, o.cb
    J11, J13, J22, J31, J33 = o.J11, o.J13, o.J22, o.J31, o.J33
    B = np.zeros((9, 6))
    B[iV, 0] = T_max * ca * cb / m
    B[ib, 0] = -T_max * ca * sb / (m * V)
    B[ia, 0] = -T_max * sa / (m * V * cb)
    for j in range(1, 6):
        B[iV, j] = -qS * (ctl["CD"][j] * cb - ctl["CY"][j] * sb) / m
        B[ib, j] = qS * (ctl["CD"][j] * sb + ctl["CY"][j] * cb) / (m * V)
        B[ia, j] = -qS * ctl["CL"][j] / (m * V * cb)
        B[ip, j] = qS * b * (J11 * ctl["Cl"][j] + J13 * ctl["Cn"][j])
        B[iq, j] = qS * c * J22 * ctl["Cm"][j]
        B[ir, j] = qS * b * (J31 * ctl["Cl"][j] + J33 * ctl["Cn"][j])
    return B
