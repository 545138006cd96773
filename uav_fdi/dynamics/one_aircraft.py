"""The built-in model for one aircraft, in plain floats: what :mod:`.aero` and :mod:`.builtin` compute for N = 1.

At N = 1 numpy's cost per call (microseconds per operation on a 1-element
array) is nearly all of an RK4 step; the same equations written on Python
floats with :mod:`math` run about 10-20 times faster.  The arithmetic follows
the vectorised code term by term, in the same order, so the two agree to
rounding (the vectorised matrix products may be summed in another order):
``tests/test_one_aircraft.py`` flies both side by side for thousands of steps.
:class:`~uav_fdi.dynamics.builtin.BuiltinBackend` uses this class when it flies
one aircraft.

Example
-------
>>> import numpy as np
>>> from uav_fdi.aircraft.params import load_aircraft
>>> from uav_fdi.dynamics.aero import AeroModel
>>> ac = load_aircraft("aerosonde")
>>> one = OneAircraft(ac)
>>> f, m = one.forces_moments(25.0, 0.05, 0.0, 0.0, 0.0, 0.0, [0.5, 0.0, 0.0, -0.1, -0.1, 0.0], 1.2)
>>> F, M = AeroModel(ac).forces_moments(np.array([25.0]), np.array([0.05]), np.zeros(1), np.zeros((1, 3)),
...                                     np.array([[0.5, 0.0, 0.0, -0.1, -0.1, 0.0]]), np.array([1.2]))
>>> bool(np.allclose(f, F[0], rtol=1e-14) and np.allclose(m, M[0], rtol=1e-14))
True
"""

from __future__ import annotations

import math
from operator import mul

from uav_fdi.aircraft.params import AircraftParams
from uav_fdi.dynamics.aero import AeroModel
from uav_fdi.dynamics.atmosphere import _LAPSE, _P0, _R, _T0, G0

__all__ = ["OneAircraft"]


class OneAircraft:
    """Forces, derivatives and an RK4 step of one aircraft (12-state lists, see :mod:`.builtin`).

    Parameters
    ----------
    ac : AircraftParams
        The aircraft.
    """

    def __init__(self, ac: AircraftParams):
        aero = AeroModel(ac)
        a = ac.aero
        self.mass = float(ac.mass_kg)
        self.S, self.b, self.c = float(ac.wing_area_m2), float(ac.wing_span_m), float(ac.mean_chord_m)
        self.T_max = float(ac.max_thrust_N)
        self.ctrl = [[float(v) for v in row] for row in aero._ctrl]
        self.J = [[float(v) for v in row] for row in ac.inertia_kgm2]
        self.Jinv = [[float(v) for v in row] for row in aero.inertia_inv]
        self.k = {k: float(v) for k, v in a.items() if isinstance(v, (int, float))}
        self.induced = math.pi * float(ac.oswald_efficiency) * float(ac.aspect_ratio)

    def _lift_drag(self, alpha, qn, d_lift, d_drag):
        """(CL, CD) at ``alpha``, normalised pitch rate ``qn`` and the surfaces' lift and drag increments."""
        k = self.k
        M, a0 = k["stall_blend_M"], k["stall_alpha0_rad"]
        e1 = math.exp(min(max(-M * (alpha - a0), -700.0), 700.0))
        e2 = math.exp(min(max(M * (alpha + a0), -700.0), 700.0))
        s = (1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2))
        linear = k["CL0"] + k["CL_alpha"] * alpha
        sin_a = math.sin(alpha)
        sign = math.copysign(1.0, alpha) if alpha else 0.0
        flat_plate = 2.0 * sign * (sin_a * sin_a) * math.cos(alpha)
        CL = (1.0 - s) * linear + s * flat_plate + k["CL_q"] * qn + d_lift
        CD = k["CD_p"] + (linear * linear) / self.induced + k["CD_q"] * qn + d_drag
        return CL, CD

    def coefficients(self, V, alpha, beta, p, q, r, delta):
        """(CL, CD, CY, Cl, Cm, Cn) as :meth:`.aero.AeroModel.coefficients`."""
        k = self.k
        qn = self.c * q / (2.0 * V)
        pn = self.b * p / (2.0 * V)
        rn = self.b * r / (2.0 * V)
        # each increment summed from 0 in the order of the surfaces, as the generator sum it replaces
        d = [sum(map(mul, delta, row)) for row in self.ctrl]
        CL, CD = self._lift_drag(alpha, qn, d[0], d[1])
        CY = k["CY0"] + k["CY_beta"] * beta + k["CY_p"] * pn + k["CY_r"] * rn + d[2]
        Cl = k["Cl0"] + k["Cl_beta"] * beta + k["Cl_p"] * pn + k["Cl_r"] * rn + d[3]
        Cm = k["Cm0"] + k["Cm_alpha"] * alpha + k["Cm_q"] * qn + d[4]
        Cn = k["Cn0"] + k["Cn_beta"] * beta + k["Cn_p"] * pn + k["Cn_r"] * rn + d[5]
        return CL, CD, CY, Cl, Cm, Cn

    def forces_moments(self, V, alpha, beta, p, q, r, delta, rho):
        """Body-axis force (N) and moment (N m), thrust included, as :meth:`.aero.AeroModel.forces_moments`."""
        CL, CD, CY, Cl, Cm, Cn = self.coefficients(V, alpha, beta, p, q, r, delta)
        qS = 0.5 * rho * (V * V) * self.S
        ca, sa = math.cos(alpha), math.sin(alpha)
        force = (qS * (-CD * ca + CL * sa) + self.T_max * delta[0], qS * CY, qS * (-CD * sa - CL * ca))
        moment = (qS * self.b * Cl, qS * self.c * Cm, qS * self.b * Cn)
        return force, moment

    def force_x(self, V, alpha, q, delta, rho):
        """Body-x force (N), thrust included: ``forces_moments(...)[0][0]``, computing only what it needs."""
        ctrl = self.ctrl
        CL, CD = self._lift_drag(alpha, self.c * q / (2.0 * V), sum(map(mul, delta, ctrl[0])),
                                 sum(map(mul, delta, ctrl[1])))
        qS = 0.5 * rho * (V * V) * self.S
        return qS * (-CD * math.cos(alpha) + CL * math.sin(alpha)) + self.T_max * delta[0]

    @staticmethod
    def density(altitude_m):
        """ISA density (kg/m^3), as :func:`.atmosphere.isa_density`."""
        t = _T0 - _LAPSE * altitude_m
        return _P0 * (t / _T0) ** (G0 / (_LAPSE * _R)) / (_R * t)

    @staticmethod
    def air_data(s, wind):
        """(V, alpha, beta) relative to the air mass of the 12-state ``s`` with body wind ``wind`` (3 floats)."""
        ua, va, wa = s[3] - wind[0], s[4] - wind[1], s[5] - wind[2]
        V = math.sqrt(ua * ua + va * va + wa * wa)
        return V, math.atan2(wa, ua), math.asin(va / V)

    def derivatives(self, s, delta, wind):
        """d/dt of the 12-state ``s`` (a list) at positions ``delta``, body wind ``wind``: as ``body_derivatives``."""
        phi, theta, psi, u, v, w, p, q, r = s[:9]
        V, alpha, beta = self.air_data(s, wind)
        force, moment = self.forces_moments(V, alpha, beta, p, q, r, delta, self.density(-s[11]))
        m = self.mass
        sph, cph = math.sin(phi), math.cos(phi)
        sth, cth = math.sin(theta), math.cos(theta)
        sps, cps = math.sin(psi), math.cos(psi)
        J, Ji = self.J, self.Jinv
        Jw = [p * J[i][0] + q * J[i][1] + r * J[i][2] for i in range(3)]
        mg = (moment[0] - (q * Jw[2] - r * Jw[1]), moment[1] - (r * Jw[0] - p * Jw[2]),
              moment[2] - (p * Jw[1] - q * Jw[0]))
        return [
            p + (q * sph + r * cph) * sth / cth,
            q * cph - r * sph,
            (q * sph + r * cph) / cth,
            r * v - q * w + force[0] / m - G0 * sth,
            p * w - r * u + force[1] / m + G0 * sph * cth,
            q * u - p * v + force[2] / m + G0 * cph * cth,
            mg[0] * Ji[0][0] + mg[1] * Ji[0][1] + mg[2] * Ji[0][2],
            mg[0] * Ji[1][0] + mg[1] * Ji[1][1] + mg[2] * Ji[1][2],
            mg[0] * Ji[2][0] + mg[1] * Ji[2][1] + mg[2] * Ji[2][2],
            cth * cps * u + (sph * sth * cps - cph * sps) * v + (cph * sth * cps + sph * sps) * w,
            cth * sps * u + (sph * sth * sps + cph * cps) * v + (cph * sth * sps - sph * cps) * w,
            -sth * u + sph * cth * v + cph * cth * w,
        ]

    def rk4(self, s, delta, wind, dt):
        """One RK4 step of ``dt`` at held positions and wind: the new 12-state (a list)."""
        f = self.derivatives
        h = 0.5 * dt
        k1 = f(s, delta, wind)
        k2 = f([a + h * b for a, b in zip(s, k1)], delta, wind)
        k3 = f([a + h * b for a, b in zip(s, k2)], delta, wind)
        k4 = f([a + dt * b for a, b in zip(s, k3)], delta, wind)
        w6 = dt / 6.0
        return [a + w6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
