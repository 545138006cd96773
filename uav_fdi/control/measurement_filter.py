"""Measurement conditioning for the autopilot: a model-aided complementary filter.

Why.  The PI loops are full state feedback on ``[V, alpha, theta, q, Z]``
and ``[phi, beta, p, r]``.  Fed the raw sensor outputs (white noise at
100 Hz: attitude 0.2 deg, airspeed 0.2 m/s, alpha/beta vanes 0.5 deg,
baro 0.5 m; ``docs/sensors.md``), the earlier gain of 0.36 rad/m on the baro
height alone put 10 deg RMS of noise on the elevator command, which hit both
limits.  Only the rate gyros (0.13 deg/s) are clean enough to be fed back
directly.  This filter turns the noisy, but unbiased, attitude, air-data and
baro measurements into smooth estimates, using the gyros, the commanded
inputs and the trim linear model for the fast part of each signal and the
measurements only at low frequency.

Attitude and air data.  State ``z = [phi, theta, V, alpha, beta]``
(positions ``[0, 1, 2, 3, 4]`` of X); the gyros ``[p, q, r]`` and the
saturated command ``u`` held over the step are inputs::

    z' = f_kin(x) + A_aero dx + B_z du  +  L (y_z - z)

* ``f_kin`` (:func:`kinematics`) are the exact rigid-body terms: Euler rates
  ``phi' = p + (q sin phi + r cos phi) tan theta``, ``theta' = q cos phi -
  r sin phi``; gravity along the wind axes in ``V'``, ``alpha'``,
  ``beta'``; ``alpha' = q - tan beta (p cos alpha + r sin alpha) + ...``,
  ``beta' = p sin alpha - r cos alpha + ...``.
* ``A_aero = A - J_kin`` is the aerodynamic/propulsive part of the trim
  Jacobian (``J_kin`` the Jacobian of ``f_kin`` at the trim), so at the trim
  the sum is exactly the linear model and in a 20 deg bank the kinematics
  stay exact.
* ``L = diag(1, 1, 1, 1, 10)`` rad/s (:data:`FILTER_GAINS_RAD_S`).  phi and
  theta are complementary filters (gyro integration, attitude correction)
  with crossover 1 rad/s, near the optimum ``sigma_gyro / sigma_att = 0.65
  rad/s`` and a decade below the short period.  V, alpha and beta are
  model-aided: the estimation error decays at ``L`` plus that state's
  aerodynamic damping (``Z_alpha``: 4.3 rad/s, so alpha follows the vane up
  to about 5.3 rad/s with the vane noise scaled by ``1 / 5.3``; beta 0.74
  rad/s, so beta needs ``L = 10`` to follow lateral gusts -- with
  ``L = 1.5`` the bank in JSBSim moderate turbulence reached 10.9 deg).

Height.  A third-order complementary filter ``[h, h', b]``::

    h'  = h_dot + 3w (h_m - h)
    h_dot' = a + b + 3w^2 (h_m - h),   b' = w^3 (h_m - h),   w = 0.5 rad/s

where ``a`` is the inertial vertical acceleration, the derivative of the
kinematic climb rate ``h' = V (cos a cos b sin th - sin b sin ph cos th -
sin a cos b cos ph cos th)`` along the model derivative above, evaluated
with the raw airspeed and vanes (the forces respond to the air-relative
angles at once; the vane white noise is integrated twice) and the filtered
attitude; ``b`` absorbs the model's acceleration error, so ``h`` is
unbiased.  Why not the first-order filter integrating the kinematic climb
rate: that rate is air-relative, and in moderate turbulence the vertical
gust (1.7 m/s RMS) made the height estimate wrong by 0.6-0.8 m RMS and the
height excursion exceeded 4 m; the acceleration form sees the gust's effect
through the lift.  ``w = 0.5 rad/s`` is the measured compromise: 1 rad/s
doubled the elevator noise, 0.3-0.4 rad/s let model error through.
:meth:`MeasurementFilter.feedback_estimate` also offers the inertial angle
of attack from this climb rate (not used by default: it was noisier and no
better in turbulence).

Discretisation.  With the nonlinear residue held over a step (zero-order
hold, like the inputs and measurements) each filter is linear, ``z' = F z +
w``, and is stepped exactly, ``z+ = Phi z + Gamma w`` with ``Phi =
expm(F dt)``, ``Gamma = int_0^dt expm(F s) ds`` from one ``scipy.linalg.expm``
of ``[[F, I], [0, 0]] dt`` (``F = A_zz - L`` for the attitude/air data,
recomputed when the scheduled model changes; the constant companion matrix
of the height filter once).  No forward Euler: the fastest pole (beta,
about -10.7 rad/s) is exact at any rate.

Bias.  A model error ``delta`` in a model-aided derivative gives a steady
error ``delta / (L + damping)``; the autopilot's airspeed and bank
integrators act on the raw measurements, the height integrator on the
(unbiased) filtered height.

Batches.  Every function and method also takes a leading batch axis (N
flights: ``x`` (N, 9), filter states (N, 5) and (N, 3)); a
:class:`FilterModel` may be one model for all flights or
:meth:`FilterModel.stack` of one per flight.  Without the batch axis the
arithmetic is the one-flight arithmetic unchanged.

Example
-------
>>> import numpy as np
>>> x = np.zeros((4, 9)); x[:, 2] = 25.0
>>> kinematics(x).shape, climb_rate(x)[1].shape
((4, 5), (4, 5))
"""

from __future__ import annotations

import math

import numpy as np

from uav_fdi.batching import dot, matvec, stack_last
from uav_fdi.lazy import lazy_module

sla = lazy_module("scipy.linalg")

__all__ = ["MeasurementFilter", "FilterModel", "FILTER_STATE_INDEX", "GYRO_INDEX", "FILTER_GAINS_RAD_S",
           "HEIGHT_FILTER_RAD_S", "kinematics", "kinematic_terms", "climb_rate", "climb_terms", "alpha_from_climb",
           "GRAVITY"]

#: Positions in X of the filtered states phi, theta, V, alpha, beta (Z has its own filter).
FILTER_STATE_INDEX = (0, 1, 2, 3, 4)
_Z = slice(0, 5)  # FILTER_STATE_INDEX as a slice (a view, not a fancy-index copy, in the step)
#: Positions in X of the gyro rates p, q, r (used directly).
GYRO_INDEX = (5, 6, 7)
#: Output-injection gains L (rad/s) for phi, theta, V, alpha, beta.
FILTER_GAINS_RAD_S = (1.0, 1.0, 1.0, 1.0, 10.0)
#: Triple pole (rad/s) of the third-order height complementary filter.
HEIGHT_FILTER_RAD_S = 0.5
GRAVITY = 9.80665


def _columns(x, k):
    # one flight: Python floats (the scalar arithmetic it always was); a batch: (N,) columns
    x = np.asarray(x, float)
    return x[:k].tolist() if x.ndim == 1 else [x[..., i] for i in range(k)]


def _trig(v):
    # one flight's floats take math's functions (numpy's cost a microsecond per call on a scalar)
    return math if isinstance(v, float) else np


def climb_rate(x):
    """Kinematic climb rate ``h' = V S`` and the gradient of ``h'`` w.r.t. (phi, theta, V, alpha, beta).

    Parameters
    ----------
    x : array_like (9,)
        The state (SI, rad).
    """
    cols = _columns(x, 5)
    hdot, grad = climb_terms(*cols, _trig(cols[0]))
    return hdot, stack_last(grad)


def climb_terms(phi, th, V, a, b, m):
    """:func:`climb_rate` on columns (floats, or (N,) arrays) with ``m`` = :mod:`math` or numpy:
    ``(hdot, [d hdot / d phi, theta, V, alpha, beta])``.

    Parameters
    ----------
    phi, th, V, a, b : float or ndarray
        Bank, pitch, airspeed, angle of attack and sideslip (SI).
    m : module
        :mod:`math` for floats, numpy for arrays.
    """
    sph, cph, sth, cth = m.sin(phi), m.cos(phi), m.sin(th), m.cos(th)
    sa, ca, sb, cb = m.sin(a), m.cos(a), m.sin(b), m.cos(b)
    S = ca * cb * sth - sb * sph * cth - sa * cb * cph * cth
    grad = [
        V * (-sb * cph * cth + sa * cb * sph * cth),
        V * (ca * cb * cth + sb * sph * sth + sa * cb * cph * sth),
        S,
        V * (-sa * cb * sth - ca * cb * cph * cth),
        V * (-ca * sb * sth - cb * sph * cth + sa * sb * cph * cth),
    ]
    return V * S, grad


def alpha_from_climb(hdot, x) -> float:
    """Angle of attack that gives climb rate ``hdot`` at the attitude, airspeed and sideslip of ``x``.

    Inverts ``hdot = V (cos a cos b sin th - sin b sin ph cos th - sin a cos b cos ph cos th)``:
    ``cos b (sin th cos a - cos ph cos th sin a) = hdot / V + sin b sin ph cos th``.

    Parameters
    ----------
    hdot : float
        The climb rate, m/s.
    x : array_like (9,)
        The state whose attitude, airspeed and sideslip are used.
    """
    phi, th, V, _, b = _columns(x, 5)
    if isinstance(phi, float) and np.ndim(hdot) == 0:
        hdot = float(hdot)
        c = hdot / V + math.sin(b) * math.sin(phi) * math.cos(th)
        s_, k = math.sin(th), math.cos(phi) * math.cos(th)
        R = math.cos(b) * math.hypot(s_, k)
        return math.atan2(s_, k) - math.asin(min(max(c / R, -1.0), 1.0))
    c = hdot / V + np.sin(b) * np.sin(phi) * np.cos(th)
    s_, k = np.sin(th), np.cos(phi) * np.cos(th)
    R = np.cos(b) * np.hypot(s_, k)
    out = np.arctan2(s_, k) - np.arcsin(np.clip(c / R, -1.0, 1.0))
    return float(out) if np.ndim(out) == 0 else out


def kinematics(x) -> np.ndarray:
    """Exact kinematic and gravity part of the derivatives of phi, theta, V, alpha, beta.

    ``x`` is the nine-state X (SI, rad); returns five derivatives.

    Parameters
    ----------
    x : array_like (9,)
        The state (SI, rad).
    """
    cols = _columns(x, 8)
    return stack_last(kinematic_terms(*cols, _trig(cols[0])))


def kinematic_terms(phi, th, V, a, b, p, q, r, m) -> list:
    """:func:`kinematics` on columns (floats, or (N,) arrays) with ``m`` = :mod:`math` or numpy.

    Parameters
    ----------
    phi, th, V, a, b, p, q, r : float or ndarray
        Bank, pitch, airspeed, angle of attack, sideslip and the body rates (SI).
    m : module
        :mod:`math` for floats, numpy for arrays.
    """
    g = GRAVITY
    sph, cph, sth, cth = m.sin(phi), m.cos(phi), m.sin(th), m.cos(th)
    sa, ca, sb, cb = m.sin(a), m.cos(a), m.sin(b), m.cos(b)
    hdot = V * (ca * cb * sth - sb * sph * cth - sa * cb * cph * cth)  # climb_rate(x)[0]
    return [
        p + (q * sph + r * cph) * m.tan(th),
        q * cph - r * sph,
        -g * hdot / V,
        q - m.tan(b) * (p * ca + r * sa) + g / (V * cb) * (ca * cph * cth + sa * sth),
        p * sa - r * ca + g / V * (ca * sb * sth + cb * sph * cth - sa * sb * cph * cth),
    ]


def _kin_jacobian(x0, h=1e-6) -> np.ndarray:
    J = np.zeros((5, 9))
    for j in range(9):
        d = np.zeros(9)
        d[j] = h
        J[:, j] = (kinematics(x0 + d) - kinematics(x0 - d)) / (2 * h)
    return J


def _expm_zoh(F, dt):
    """(Phi, Gamma) of ``z' = F z + w`` with ``w`` held over ``dt``: one expm of ``[[F, I], [0, 0]] dt``."""
    n = F.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = F
    M[:n, n:] = np.eye(n)
    E = sla.expm(M * dt)
    return E[:n, :n], E[:n, n:]


class FilterModel:
    """The filter's linear data at one trim: ``A_aero``, ``B_z``, ``F``, trim ``x0``, ``u0``.

    Its exact discretisation at a step ``dt`` (:meth:`zoh`) is computed once
    per model and step.

    Parameters
    ----------
    A, B : array_like
        The linear model about the trim (9x9, 9x6).
    x0 : array_like (9,)
        The trimmed state.
    u0 : array_like (6,)
        The trimmed input.
    gains : array_like (5,), optional
        The filter's correction gains, rad/s; default :data:`FILTER_GAINS_RAD_S`.
    """

    _FIELDS = ("x0", "u0", "J", "A_aero", "B_z", "f0", "L", "F")

    def __init__(self, A, B, x0, u0, gains=None):
        gains = FILTER_GAINS_RAD_S if gains is None else gains
        A, B = np.asarray(A, float), np.asarray(B, float)
        zi = list(FILTER_STATE_INDEX)
        self.x0 = np.asarray(x0, float).copy()
        self.u0 = np.asarray(u0, float).copy()
        self.J = _kin_jacobian(self.x0)
        #: aerodynamic/propulsive Jacobian rows (model minus kinematics), (5, 9) and (5, 6)
        self.A_aero = A[zi, :] - self.J
        self.B_z = B[zi, :].copy()
        self.f0 = kinematics(self.x0)  # zero at a straight-and-level trim, kept for generality
        self.L = np.diag(np.asarray(gains, float))
        self.F = A[np.ix_(zi, zi)] - self.L
        self._zoh = {}

    def interpolate(self, other, w) -> "FilterModel":
        out = FilterModel.__new__(FilterModel)
        for k in self._FIELDS:
            setattr(out, k, (1.0 - w) * getattr(self, k) + w * getattr(other, k))
        out._zoh = {}
        return out

    @classmethod
    def stack(cls, models, index) -> "FilterModel":
        """One model per flight: flight ``i`` gets ``models[index[i]]`` (arrays with a leading batch axis)."""
        out = cls.__new__(cls)
        for k in cls._FIELDS:
            setattr(out, k, np.stack([getattr(m, k) for m in models])[index])
        out._zoh = {}
        out._members = (list(models), np.asarray(index))
        return out

    def zoh(self, dt) -> tuple:
        """(Phi, Gamma) of the attitude/air-data filter ``z' = F z + w`` at step ``dt`` (cached)."""
        if dt not in self._zoh:
            members = getattr(self, "_members", None)
            if members is None:
                self._zoh[dt] = _expm_zoh(self.F, dt)
            else:
                models, index = members
                pairs = [m.zoh(dt) for m in models]
                self._zoh[dt] = tuple(np.stack([p[i] for p in pairs])[index] for i in range(2))
        return self._zoh[dt]

    @property
    def A_zz(self) -> np.ndarray:
        """The filter states' block of the trim Jacobian, ``F + L`` (computed once)."""
        a = self.__dict__.get("_A_zz")
        if a is None:
            a = self.__dict__["_A_zz"] = self.F + self.L
        return a

    def derivative(self, x, u, input_term=None) -> np.ndarray:
        """Model derivative of (phi, theta, V, alpha, beta) at the nine-state ``x`` and input ``u``.

        ``input_term``: ``B_z (u - u0)`` when the caller has it (two derivatives at one input).
        """
        dx = np.asarray(x, float) - self.x0
        if input_term is None:
            input_term = self.input_term(u)
        return kinematics(x) - self.f0 + matvec(self.A_aero, dx) + input_term

    def input_term(self, u) -> np.ndarray:
        """``B_z (u - u0)``: the input's part of :meth:`derivative`."""
        return matvec(self.B_z, np.asarray(u, float) - self.u0)


class MeasurementFilter:
    """Model-aided complementary filter of the nine-state measurement (see the module docstring).

    Parameters
    ----------
    dt : float
        Step, s (the control period).
    height_rad_s : float, optional
        Triple pole of the height filter, default :data:`HEIGHT_FILTER_RAD_S`.

    Notes
    -----
    The exact discretisation (``expm``) is recomputed whenever the scheduled
    :class:`FilterModel` passed to :meth:`step` changes.
    """

    def __init__(self, dt: float, height_rad_s=None):
        self.dt = float(dt)
        w = HEIGHT_FILTER_RAD_S if height_rad_s is None else float(height_rad_s)
        self.height_rad_s = w
        # h' = hd + k1 e,  hd' = a + b + k2 e,  b' = k3 e,  e = h_m - h: poles (s + w)^3
        self.k_h = np.array([3 * w, 3 * w * w, w ** 3])
        Fh = np.array([[-self.k_h[0], 1.0, 0.0], [-self.k_h[1], 0.0, 1.0], [-self.k_h[2], 0.0, 0.0]])
        self._Phi_h, self._Gam_h = _expm_zoh(Fh, self.dt)
        self.z = np.zeros(5)
        self.hz = np.zeros(3)  # height (m, up), inertial climb rate (m/s), acceleration bias (m/s^2)
        self._model = None
        self._Phi = self._Gam = None

    def reset(self, x) -> None:
        """Start at a known state (nine-state X, or (N, 9) for N flights), e.g. the trim."""
        x = np.asarray(x, float)
        self.z = x[..., list(FILTER_STATE_INDEX)].copy()
        self.hz = np.stack([-x[..., 8], climb_rate(x)[0], np.zeros(x.shape[:-1])], axis=-1)

    def estimate(self, y) -> np.ndarray:
        """Nine-state estimate: filtered attitude, air data and height with the measured gyro rates."""
        x = np.asarray(y, float).copy()
        x[..., _Z] = self.z
        x[..., 8] = -self.hz[..., 0]
        return x

    def feedback_estimate(self, y) -> np.ndarray:
        """:meth:`estimate` with alpha replaced by the *inertial* angle of attack.

        ``alpha_i`` is the angle of attack that gives the filtered (inertial)
        climb rate at the filtered attitude and airspeed
        (:func:`alpha_from_climb`).  In still air it equals alpha; in a
        vertical gust ``w`` the vane angle is ``alpha_i + w / V``.  Feeding
        back ``alpha_i`` makes the loop hold the inertial flight path (and
        so the height) through gusts instead of weathervaning into them.
        """
        x = self.estimate(y)
        x[..., 3] = alpha_from_climb(self.hz[..., 1], x)
        return x

    def step(self, y, u, model: FilterModel) -> None:
        """Advance from ``t_k`` to ``t_k + dt`` with the measurement ``y`` (9,) taken at ``t_k`` and
        the command ``u`` (6,) held over the step (both zero-order hold).

        The autopilot feeds back :meth:`estimate` at ``t_k`` (the filter
        state propagated up to ``t_k``, with that step's gyro rates), then
        calls this.
        """
        if model is not self._model:
            self._Phi, self._Gam = model.zoh(self.dt)
            self._model = model
        y = np.asarray(y, float)
        x = self.estimate(y)
        bu = model.input_term(u)
        xdot = model.derivative(x, u, bu)
        # z' = xdot + L (y - z) = F z + w,  F = A_zz - L,  w = xdot - A_zz z + L y (held over the step)
        w = xdot - matvec(model.A_zz, self.z) + matvec(model.L, y[..., _Z])
        # height: inertial vertical acceleration = d/dt of the kinematic climb rate along the force-driven
        # model derivative (in a gust the wind terms cancel); raw air data, filtered attitude
        xa = y.copy()
        xa[..., :2] = self.z[..., :2]
        _, grad = climb_rate(xa)
        acc = np.zeros(y.shape[:-1] + (3,))
        acc[..., 1] = dot(grad, model.derivative(xa, u, bu))
        h_m = -y[..., 8]
        self.hz = matvec(self._Phi_h, self.hz) + matvec(self._Gam_h, self.k_h * h_m[..., None] + acc)
        self.z = matvec(self._Phi, self.z) + matvec(self._Gam, w)
