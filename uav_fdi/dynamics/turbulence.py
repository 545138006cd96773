"""Dryden turbulence (MIL-F-8785C) for the built-in back-end, batched and seeded.

Translational gusts ``(u_g, v_g, w_g)`` in body axes (m/s), from the
MIL-F-8785C Dryden forms, low-altitude model (below 1000 ft), driven by
unit-intensity white noise::

    H_u(s) = sigma_u sqrt(2 L_u / V) / (1 + (L_u / V) s)
    H_v(s) = sigma_v sqrt(L_v / V) (1 + sqrt(3) (L_v / V) s) / (1 + (L_v / V) s)^2
    H_w(s) = sigma_w sqrt(L_w / V) (1 + sqrt(3) (L_w / V) s) / (1 + (L_w / V) s)^2

(the spectra ``Phi(omega)`` of MIL-F-8785C, one-sided, integrate to
``sigma^2``), with, for altitude ``h`` in ft (clamped to 10..1000 ft)::

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2          (ft)
    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

and ``W20`` the wind speed at 20 ft: light 15 kt, moderate 30 kt, severe
45 kt (25, 50, 75 ft/s, the values the JSBSim back-end gives JSBSim's own
Milspec model).

Exact discretisation: each filter's state-space form ``(A, B, C)`` is
sampled with Van Loan's method, ``x[k+1] = Ad x[k] + w[k]`` with
``w ~ N(0, Qd)``, ``Qd = int_0^dt e^{A t} B B^T e^{A^T t} dt``, so the
samples have exactly the continuous process's covariance at any ``dt``.
The filters start in their stationary distribution (no warm-up transient).
Rotational gust components are not modelled (the built-in back-end takes a
translational air-mass velocity only).

Seeds: one generator for the whole batch (``seed`` an int or a Generator:
each sample draws an ``(n, k)`` block from it), or one generator per row
(``seed`` a sequence of ``n`` ints or Generators): row ``i`` then draws exactly
the numbers a one-row generator seeded with ``seed[i]`` draws, so ``n``
flights stepped together get the gusts each would get alone.

Example
-------
>>> g = DrydenTurbulence("moderate", airspeed_mps=25.0, altitude_m=100.0, dt=0.01, n=2, seed=1)
>>> g.step().shape
(2, 3)
"""

from __future__ import annotations

import math

from operator import mul

import numpy as np

from uav_fdi.batching import NormalStreams
from uav_fdi.errors import ArgumentError, UserInputError
from uav_fdi.lazy import lazy_module

sla = lazy_module("scipy.linalg")

__all__ = ["DrydenTurbulence", "TURBULENCE_W20_MPS", "dryden_parameters"]

FT = 0.3048
KT = 0.514444
#: Wind speed at 20 ft (m/s) per MIL-F-8785C low-altitude severity.
TURBULENCE_W20_MPS = {"none": 0.0, "light": 15.0 * KT, "moderate": 30.0 * KT, "severe": 45.0 * KT}


def dryden_parameters(level: str, altitude_m: float):
    """(sigma_u, sigma_v, sigma_w) in m/s and (L_u, L_v, L_w) in m, low-altitude model.

    Parameters
    ----------
    level : str
        Turbulence level: ``"light"``, ``"moderate"`` or ``"severe"``.
    altitude_m : float
        Altitude, m.
    """
    if level not in TURBULENCE_W20_MPS:
        raise UserInputError(
            f"turbulence: unknown level {level!r}; choose one of {', '.join(TURBULENCE_W20_MPS)}"
        )
    h = min(max(float(altitude_m) / FT, 10.0), 1000.0)
    k = 0.177 + 0.000823 * h
    Lw = h * FT
    Lu = Lv = h / k**1.2 * FT
    sw = 0.1 * TURBULENCE_W20_MPS[level]
    su = sv = sw / k**0.4
    return np.array([su, sv, sw]), np.array([Lu, Lv, Lw])


def _first_order(sigma, L, V):
    T = L / V
    return np.array([[-1.0 / T]]), np.array([[1.0]]), np.array([[sigma * math.sqrt(2.0 * L / V) / T]])


def _second_order(sigma, L, V):
    # sigma sqrt(L/V) (1 + sqrt3 T s) / (1 + T s)^2, controllable canonical form
    T = L / V
    g = sigma * math.sqrt(L / V)
    A = np.array([[0.0, 1.0], [-1.0 / T**2, -2.0 / T]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[g / T**2, g * math.sqrt(3.0) / T]])
    return A, B, C


def _van_loan(A, B, dt):
    n = A.shape[0]
    M = np.block([[-A, B @ B.T], [np.zeros((n, n)), A.T]]) * dt
    E = sla.expm(M)
    Ad = E[n:, n:].T
    Qd = Ad @ E[:n, n:]
    return Ad, 0.5 * (Qd + Qd.T)


def _sqrtm_psd(Q):
    w, U = np.linalg.eigh(Q)
    return U * np.sqrt(np.clip(w, 0.0, None))


class DrydenTurbulence:
    """Batched Dryden gust generator.

    Parameters
    ----------
    level : {"none", "light", "moderate", "severe"}
    airspeed_mps, altitude_m : float
        Flight condition that sets the length scales and time constants.
    dt : float
        Sample period, s.
    n : int
        Batch size (independent gust histories).
    seed : int, numpy.random.Generator, or a sequence of n of them
        One generator for all rows, or one per row (module docstring).
    block : int
        With per-row generators, normals drawn from each at a time (speed only).
    """

    def __init__(self, level, airspeed_mps, altitude_m, dt, n=1, seed=0, block=1024):
        if not (isinstance(airspeed_mps, (int, float)) and airspeed_mps > 0):
            raise UserInputError(f"airspeed_mps: must be positive for the turbulence model, got {airspeed_mps!r}")
        self.level = level
        self.sigma, self.L = dryden_parameters(level, altitude_m)
        self.n = int(n)
        self.dt = float(dt)
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.n:
                raise ArgumentError(f"seed: {len(seed)} generators for a batch of n = {self.n}; give one per row")
            self.rng, self._streams = None, NormalStreams(seed, block)
        else:
            self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
            self._streams = None
        V = float(airspeed_mps)
        self._filters = []
        for i in range(3):
            if self.sigma[i] == 0.0:
                self._filters.append(None)
                continue
            A, B, C = (_first_order if i == 0 else _second_order)(self.sigma[i], self.L[i], V)
            Ad, Qd = _van_loan(A, B, self.dt)
            P = sla.solve_continuous_lyapunov(A, -B @ B.T)  # stationary covariance
            self._filters.append((Ad, _sqrtm_psd(Qd), C, _sqrtm_psd(P)))
        # the filters as float rows and the normals a step draws, for the one-history step (_step_one)
        self._one = [None if f is None else tuple(tuple(map(tuple, np.atleast_2d(a).tolist())) for a in f[:3])
                     for f in self._filters]
        self._one_k = sum(0 if f is None else f[1].shape[1] for f in self._filters)
        self.reset()

    def _normal(self, k):
        if self._streams is None:
            return self.rng.standard_normal((self.n, k))
        return self._streams.take(k)

    def reset(self) -> None:
        """Draw the filter states from their stationary distribution."""
        self._x = []
        for f in self._filters:
            if f is None:
                self._x.append(None)
            else:
                Ad, Sq, C, Sp = f
                self._x.append(self._normal(Sp.shape[1]) @ Sp.T)

    def _step_one(self) -> np.ndarray:
        """:meth:`step` of one gust history on Python floats: the channels' normals in one draw (the same
        numbers, in the same order, as one draw per channel), the filters' products summed on floats."""
        w = self.rng.standard_normal(self._one_k).tolist()
        out, j = [0.0, 0.0, 0.0], 0
        for i, f in enumerate(self._one):
            if f is None:
                continue
            Ad, Sq, C = f
            x = self._x[i][0].tolist()
            k = len(Sq[0])
            e = w[j:j + k]
            j += k
            x = [sum(map(mul, a, x)) + sum(map(mul, q, e)) for a, q in zip(Ad, Sq)]
            self._x[i] = np.array([x])
            out[i] = sum(map(mul, x, C[0]))
        return np.array([out])

    def value(self) -> np.ndarray:
        """Current gust velocities (n, 3), m/s, body axes."""
        out = np.zeros((self.n, 3))
        for i, f in enumerate(self._filters):
            if f is not None:
                out[:, i] = self._x[i] @ f[2][0]
        return out

    def step(self) -> np.ndarray:
        """Advance one sample; return the gust velocities (n, 3) in m/s."""
        if self.n == 1 and self._streams is None:
            return self._step_one()
        for i, f in enumerate(self._filters):
            if f is None:
                continue
            Ad, Sq, C, Sp = f
            self._x[i] = self._x[i] @ Ad.T + self._normal(Sq.shape[1]) @ Sq.T
        return self.value()
