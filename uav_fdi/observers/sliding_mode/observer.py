"""Sliding mode observer runtime and actuator fault reconstruction.

The continuous observer (notes §0, (4.8)-(4.10), (4.73))::

    xhat' = (A - G_l C) xhat + B u + G_l y + G_n nu,   e_y = C xhat - y
    nu    = -rho P0 e_y / (||P0 e_y|| + delta)

is stiff: inside the boundary layer its injection has the gain
``rho ||P0|| / delta`` (4e6 for the thesis' aircraft example), so an explicit
method needs steps of about 1e-6 s.

Integration scheme (one sample interval ``h``)
----------------------------------------------
* **Linear part exact.** ``A - G_l C``, ``B`` and ``G_l`` are discretised
  exactly with the matrix exponential (:func:`~uav_fdi.observers.functional.discrete.hold_matrices`):
  ``u`` held over the interval, ``y`` linearly interpolated between samples
  (first-order hold, as for the discrete UIDFO), so the linear error dynamics
  are reproduced exactly at any rate.
* **Injection implicit (backward Euler).**  ``nu`` is held over the interval
  at the value it takes at the *end* of the interval, as in the implicit
  discretisation of sliding modes of Acary & Brogliato (2010).  The structure
  of the design gives ``C G_n = P0^{-1}`` (``P G_n = C^T``, (4.17)), so over the
  interval the injection moves the output error by
  ``K P0^{-1} nu`` with ``K = C (int_0^h e^{(A-G_lC)s} ds) G_n P0 = h I + O(h^2)``.
  The implicit equation ``e = e_pred - K sigma e``,
  ``sigma = rho / (||P0 e|| + delta)``, reduces to one scalar equation in
  sigma (``e = (I + sigma K)^{-1} e_pred``), solved by a safeguarded Newton
  iteration (:class:`ImplicitInjection`, default ``scheme="exact"``).  With
  ``K ~ kappa I`` (``kappa = trace(K)/p``, ``scheme="scalar"``) it has the
  closed-form solution ``e = s e_pred``, s the positive root of
  ``a s^2 + (delta + rho kappa - a) s - delta = 0``, ``a = ||P0 e_pred||``
  (:func:`implicit_injection`), used as the Newton starting point.
  The discrete injection is bounded by rho, never overshoots the boundary
  layer (no numerical chattering) and, once sliding, puts ``e_y`` back in the
  layer every step: stable for any step, unlike explicit schemes, and exact
  for the linear part.  With the scalar scheme the approximation leaves an
  output error ``(I - K/kappa) e_pred`` per step (a contraction, required
  ``injection_mismatch = ||I - K/kappa|| < 0.5``); it is 0.48 for the thesis
  aircraft design at 100 Hz, where the exact scheme is clearly better.
* **Equivalent injection.**  While sliding, the held ``nu_k`` is the average
  over the interval of the injection that keeps ``e_y`` in the layer, i.e. the
  equivalent output error injection ``nu_eq``; no extra low-pass filter is
  needed (the thesis' chapters 5-7 use ``nu_delta`` itself; an optional
  first-order filter with time constant ``filter_tau`` gives the chapter 3
  variant (3.27)).

Fault reconstruction (5.18)/(6.31): ``f_hat = R P0^{-1} nu_eq`` with
``R = (CM)^+`` (chapter 4 design) or ``R = W_sc T^T`` (chapter 6 design).

Example
-------
>>> import numpy as np
>>> from uav_fdi.observers.sliding_mode.design import design_smo
>>> A = np.array([[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, -3.0]])
>>> M = np.array([[0.0], [0.0], [1.0]])
>>> C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
>>> obs = DiscreteSMO(design_smo(A, M, C), rate_hz=1000.0, rho=5.0, delta=1e-4)
>>> obs.step(np.zeros(2)).shape
(1,)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uav_fdi import defaults
from uav_fdi.errors import ArgumentError, DesignError, UserInputError
from uav_fdi.observers.functional.discrete import hold_matrices

__all__ = ["DiscreteSMO", "SMORun", "run_smo", "smo_estimator", "continuous_smo_rhs",
           "implicit_injection", "ImplicitInjection"]


def implicit_injection(e_pred, P0, rho, delta, kappa):
    """Backward-Euler injection over one step (see the module docstring).

    Parameters
    ----------
    e_pred : (p,) ndarray
        Output error at the end of the step without injection.
    P0 : (p, p) ndarray
    rho, delta : float
        Injection gain and boundary layer.
    kappa : float
        Effective step ``trace(K)/p`` (about h).

    Returns
    -------
    ndarray
        ``nu = -rho P0 e / (||P0 e|| + delta)`` at the implicit end-of-step
        error ``e = s e_pred``.

    Example
    -------
    >>> implicit_injection(np.array([1.0]), np.eye(1), 1.0, 0.0, 0.1).round(12).tolist()
    [-1.0]
    """
    v = P0 @ e_pred
    a = float(np.sqrt(v @ v))
    if a == 0.0:
        return np.zeros_like(v)
    s = _scalar_root(a, rho, delta, kappa)
    return -rho * s * v / (s * a + delta)


def _scalar_root(a, rho, delta, kappa):
    """Positive root s of ``a s^2 + (delta + rho kappa - a) s - delta = 0`` (a > 0)."""
    if a == 0.0:
        return 1.0
    b = delta + rho * kappa - a
    disc = np.sqrt(b * b + 4.0 * a * delta)
    return 2.0 * delta / (b + disc) if b > 0 else (disc - b) / (2.0 * a)


class ImplicitInjection:
    """Exact backward-Euler injection for one step with the matrix ``K``.

    Solves ``e = e_pred - K sigma e`` with ``sigma = rho / (||P0 e|| + delta)``
    for the end-of-step output error e (a scalar equation in sigma, since
    ``e(sigma) = (I + sigma K)^{-1} e_pred``), by a safeguarded Newton
    iteration started from the closed form of :func:`implicit_injection`.
    Returns ``nu = -rho P0 e / (||P0 e|| + delta)``.  Requires the
    eigenvalues of K to have positive real parts (then ``I + sigma K`` is
    invertible for every ``sigma >= 0``).

    Parameters
    ----------
    K : (p, p) array_like
        The matrix of the output error's one-step update.
    P0 : (p, p) array_like
        Lyapunov matrix of the output error.
    rho : float
        Injection gain.
    delta : float
        Boundary layer of the smoothed unit vector (0: the discontinuous injection).
    rtol : float
        Relative tolerance of the Newton iteration on sigma.
    max_iter : int
        Most Newton iterations.

    Example
    -------
    >>> inj = ImplicitInjection(0.1 * np.eye(1), np.eye(1), 1.0, 0.0)
    >>> inj(np.array([1.0])).round(12).tolist()
    [-1.0]
    """

    def __init__(self, K, P0, rho, delta, *, rtol=1e-13, max_iter=60):
        self.K = np.asarray(K, dtype=float)
        self.P0 = np.asarray(P0, dtype=float)
        self.rho, self.delta = float(rho), float(delta)
        lam, S = np.linalg.eig(self.K)
        if lam.real.min() <= 0:
            raise DesignError("the one-step injection matrix C Gamma_n P0 has an eigenvalue with "
                              "non-positive real part: the rate is far too low for this "
                              "observer. Fix: raise rate_hz or slow the observer poles.")
        self.lam, self.S_inv = lam, np.linalg.inv(S)
        self.P0S = self.P0 @ S
        self.K_inv_P0 = self.P0 @ np.linalg.inv(self.K)
        self.kappa = float(np.trace(self.K).real / self.K.shape[0])
        self.rtol, self.max_iter = rtol, max_iter

    def _phi(self, sig, w):
        d = 1.0 / (1.0 + sig * self.lam)
        v = (self.P0S @ (d * w)).real
        dv = -(self.P0S @ (self.lam * d * d * w)).real
        nv = float(np.sqrt(v @ v))
        dn = float(v @ dv) / nv if nv > 0 else 0.0
        return sig * (nv + self.delta) - self.rho, nv + self.delta + sig * dn, nv

    def __call__(self, e_pred):
        e_pred = np.asarray(e_pred, dtype=float)
        if not np.any(e_pred):
            return np.zeros_like(e_pred)
        rho, delta = self.rho, self.delta
        if delta == 0.0:
            nu0 = -self.K_inv_P0 @ e_pred
            if np.linalg.norm(nu0) <= rho:
                return nu0          # ideal discrete sliding: e_y = 0 at the end of the step
        w = self.S_inv @ e_pred
        a = float(np.linalg.norm(self.P0 @ e_pred))
        sa = _scalar_root(a, rho, delta, self.kappa) * a
        sig = rho / (sa + delta) if sa + delta > 0 else 10.0 / self.kappa
        lo, hi = 0.0, (rho / delta if delta > 0 else np.inf)
        sig = min(sig, hi)
        for _ in range(self.max_iter):
            f, df, _ = self._phi(sig, w)
            if f == 0.0:  # the root itself (a bisection from here would walk away from it and back)
                break
            if f > 0:
                hi = sig
            else:
                lo = sig
            new = sig - f / df if df > 0 else np.nan
            # the bracket's ends included: a Newton step below the resolution of sig gives new == sig == lo
            if not (lo <= new <= hi):
                new = 0.5 * (lo + hi) if np.isfinite(hi) else 2.0 * max(sig, 1e-300)
            if abs(new - sig) <= self.rtol * new:
                sig = new
                break
            sig = new
        d = 1.0 / (1.0 + sig * self.lam)
        v = (self.P0S @ (d * w)).real
        return -rho * v / (np.sqrt(v @ v) + delta)


def continuous_smo_rhs(design, rho, delta):
    """Right-hand side ``f(xhat, y, u)`` of the continuous smoothed observer.

    For reference integrations (e.g. :func:`scipy.integrate.solve_ivp` with a
    stiff method).

    Parameters
    ----------
    design : SMODesign
        The design (:func:`~uav_fdi.observers.sliding_mode.design.design_smo`).
    rho : float
        Injection gain.
    delta : float
        Boundary layer of the smoothed unit vector.

    Example
    -------
    >>> from uav_fdi.observers.sliding_mode.design import design_smo
    >>> d = design_smo(np.diag([-1.0, -2.0]), [[1.0], [0.0]], np.eye(2))
    >>> continuous_smo_rhs(d, 1.0, 1e-3)(np.zeros(2), np.zeros(2), np.zeros(0)).tolist()
    [0.0, 0.0]
    """
    A, B, C, Gl, Gn, P0 = design.A, design.B, design.C, design.G_l, design.G_n, design.P0

    def f(xhat, y, u):
        ey = C @ xhat - y
        v = P0 @ ey
        nu = -rho * v / (np.linalg.norm(v) + delta)
        return A @ xhat + B @ u - Gl @ ey + Gn @ nu

    return f


class DiscreteSMO:
    """Sliding mode observer discretised at ``rate_hz`` (module docstring scheme).

    Parameters
    ----------
    design : SMODesign
        From :func:`~uav_fdi.observers.sliding_mode.design.design_smo` or
        :func:`~uav_fdi.observers.sliding_mode.robust_reconstruction.design_smo_robust`.
    rate_hz : float
        Sample rate (Hz).
    rho : float
        Injection gain; must exceed ``design.rho_bound(alpha, eta0)`` for a
        fault bound alpha to guarantee sliding.
    delta : float
        Boundary layer of the smoothed unit vector.
    x0 : (n,) array_like, optional
        Initial estimate; default ``C^+ y_0`` from the first sample.
    filter_tau : float, optional
        Time constant (s) of an extra first-order low-pass filter on the
        reconstruction (3.27); default none.
    scheme : {"exact", "scalar"}
        Solution of the implicit injection equation (module docstring).

    Attributes
    ----------
    Phi, Gu, Gy0, Gy1, Gn : ndarray
        ``xhat_k = Phi xhat_{k-1} + Gu u_k + Gy0 y_{k-1} + Gy1 y_k + Gn nu_k``.
    kappa : float
        Effective injection step ``trace(C Gn P0)/p``.
    injection_mismatch : float
        ``||I - C Gn P0 / kappa||_2``.
    x, nu : ndarray
        Current state estimate and injection (held over the last interval).
    inject : callable
        ``e_pred -> nu``, the implicit injection of the chosen scheme.

    Example
    -------
    >>> from uav_fdi.observers.sliding_mode.design import design_smo
    >>> d = design_smo(np.diag([-1.0, -2.0]), [[1.0], [0.0]], np.eye(2))
    >>> obs = DiscreteSMO(d, 100.0, rho=1.0, delta=1e-4)
    >>> float(obs.step([0.0, 0.0])[0])
    0.0
    """

    def __init__(self, design, rate_hz=defaults.RATE_HZ, *, rho, delta=1e-4, x0=None, filter_tau=None,
                 scheme="exact"):
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise UserInputError(f"rate_hz must be positive, got {rate_hz}")
        if not (np.isfinite(rho) and rho > 0):
            raise UserInputError(f"rho must be positive, got {rho}")
        if not (np.isfinite(delta) and delta >= 0):
            raise UserInputError(f"delta must be >= 0, got {delta}")
        if scheme not in ("exact", "scalar"):
            raise UserInputError(f"scheme must be 'exact' or 'scalar', got {scheme!r}")
        if filter_tau is not None and not filter_tau > 0:
            raise UserInputError(f"filter_tau must be positive, got {filter_tau}")
        self.design = design
        self.rate_hz = float(rate_hz)
        self.h = h = 1.0 / self.rate_hz
        self.rho, self.delta = float(rho), float(delta)
        A, B, C = design.A, design.B, design.C
        self.n, self.p = A.shape[0], C.shape[0]
        self.n_u = B.shape[1]
        A0 = A - design.G_l @ C
        self.Phi, Gy0, Gy1 = hold_matrices(A0, design.G_l, h)
        self.Gy0, self.Gy1 = Gy0 - Gy1, Gy1
        self.Gu = hold_matrices(A0, B, h)[1] if self.n_u else np.zeros((self.n, 0))
        self.Gn = hold_matrices(A0, design.G_n, h)[1]
        K = C @ self.Gn @ design.P0
        self.scheme = scheme
        self.kappa = float(np.trace(K) / self.p)
        self.injection_mismatch = float(np.linalg.norm(np.eye(self.p) - K / self.kappa, 2))
        if scheme == "exact":
            self.inject = ImplicitInjection(K, design.P0, self.rho, self.delta)
        else:
            P0, rho_, dl, kp = design.P0, self.rho, self.delta, self.kappa
            self.inject = lambda e: implicit_injection(e, P0, rho_, dl, kp)
        if scheme == "scalar" and not (self.kappa > 0 and self.injection_mismatch < 0.5):
            raise DesignError(
                f"rate {rate_hz} Hz is too low for this observer's linear part "
                f"(injection mismatch {self.injection_mismatch:.3g} >= 0.5). Fix: raise "
                "rate_hz or choose slower observer poles (W, V, pole regions).")
        self.R = design.reconstruction @ np.linalg.inv(design.P0)
        self.q = self.R.shape[0]
        self.filter_a = None if filter_tau is None else float(np.exp(-h / filter_tau))
        self._x0 = None if x0 is None else np.asarray(x0, dtype=float).ravel().copy()
        self.reset()

    @classmethod
    def from_system(cls, A, B_known, G_unknown, C, rate_hz=defaults.RATE_HZ, *, rho, delta=1e-4,
                    x0=None, filter_tau=None, **design_kwargs):
        """Design (chapter 4, :func:`design_smo`) and discretise in one call.

        The estimator interface of the discrete UIDFO: ``step(y, u_known)``
        returns the estimate of the unknown inputs ``d`` of
        ``x' = A x + B_known u_known + G_unknown d``, ``y = C x``.

        Example
        -------
        >>> obs = DiscreteSMO.from_system(np.diag([-1.0, -2.0]), np.zeros((2, 0)),
        ...                               [[1.0], [0.0]], np.eye(2), 100.0, rho=1.0)
        >>> obs.step(np.zeros(2)).shape
        (1,)
        """
        from uav_fdi.observers.sliding_mode.design import design_smo

        d = design_smo(A, G_unknown, C, B_known, **design_kwargs)
        return cls(d, rate_hz, rho=rho, delta=delta, x0=x0, filter_tau=filter_tau)

    def reset(self):
        """Forget the state; the next :meth:`step` initialises from its y."""
        self.x = None
        self.nu = np.zeros(self.p)
        self._y_prev = None
        self._f = np.zeros(self.q)

    def _initial_state(self, y):
        if self._x0 is not None:
            return self._x0.copy()
        return np.linalg.lstsq(self.design.C, y, rcond=None)[0]

    def step(self, y, u_known=None):
        """Advance one sample and return the unknown-input (fault) estimate.

        Parameters
        ----------
        y : (p,) array_like
            Measurement at this sample.
        u_known : (m,) array_like, optional
            Known input held over the interval that just ended.

        Returns
        -------
        ndarray
            (q,) reconstruction ``R P0^{-1} nu`` from the injection held over
            the interval that just ended (zeros at the first sample).
        """
        y = np.asarray(y, dtype=float).ravel()
        if y.shape[0] != self.p:
            raise ArgumentError(f"y must have {self.p} entries, got {y.shape[0]}")
        u = np.zeros(self.n_u) if u_known is None else np.asarray(u_known, dtype=float).ravel()
        if u.shape[0] != self.n_u:
            raise ArgumentError(f"u_known must have {self.n_u} entries, got {u.shape[0]}")
        if self.x is None:
            self.x = self._initial_state(y)
            self._y_prev = y
            return self._f.copy()
        x_pred = self.Phi @ self.x + self.Gu @ u + self.Gy0 @ self._y_prev + self.Gy1 @ y
        e_pred = self.design.C @ x_pred - y
        self.nu = self.inject(e_pred)
        self.x = x_pred + self.Gn @ self.nu
        self._y_prev = y
        f = self.R @ self.nu
        if self.filter_a is None:
            self._f = f
        else:
            self._f = self.filter_a * self._f + (1.0 - self.filter_a) * f
        return self._f.copy()

    @property
    def output_error(self):
        """Current ``e_y = C xhat - y`` (after the last step)."""
        return None if self.x is None else self.design.C @ self.x - self._y_prev


@dataclass
class SMORun:
    """Arrays from :func:`run_smo` (row k = sample k).

    Attributes
    ----------
    f_hat : (K, q) ndarray
    x_hat : (K, n) ndarray
    e_y : (K, p) ndarray
    nu : (K, p) ndarray
    """

    f_hat: np.ndarray
    x_hat: np.ndarray
    e_y: np.ndarray
    nu: np.ndarray


def run_smo(design, Y, U_known=None, *, rate_hz=defaults.RATE_HZ, rho, delta=1e-4, x0=None,
            filter_tau=None, scheme="exact"):
    """Run the discrete sliding mode observer over arrays (same as ``step``).

    Written as its own loop over the precomputed matrices (it does not call
    :meth:`DiscreteSMO.step`), so that agreement of the two is a check.

    Parameters
    ----------
    design : SMODesign
    Y : (K, p) array_like
        Measurements at the samples.
    U_known : (K, m) array_like, optional
        Known inputs (row k held over the interval ending at sample k).
    rate_hz, rho, delta, x0, filter_tau, scheme
        As for :class:`DiscreteSMO`.

    Returns
    -------
    SMORun

    Example
    -------
    >>> from uav_fdi.observers.sliding_mode.design import design_smo
    >>> d = design_smo(np.diag([-1.0, -2.0]), [[1.0], [0.0]], np.eye(2))
    >>> run_smo(d, np.zeros((5, 2)), rho=1.0).f_hat.shape
    (5, 1)
    """
    obs = DiscreteSMO(design, rate_hz, rho=rho, delta=delta, x0=x0, filter_tau=filter_tau,
                      scheme=scheme)
    Y = np.atleast_2d(np.asarray(Y, dtype=float))
    K = Y.shape[0]
    if Y.shape[1] != obs.p:
        raise ArgumentError(f"Y must have {obs.p} columns, got {Y.shape[1]}")
    U = (np.zeros((K, obs.n_u)) if U_known is None
         else np.asarray(U_known, dtype=float).reshape(K, obs.n_u))
    C = design.C
    Xh = np.zeros((K, obs.n))
    Nu = np.zeros((K, obs.p))
    Xh[0] = obs._initial_state(Y[0])
    # the known-input and measurement terms do not depend on the injection
    drive = U[1:] @ obs.Gu.T + Y[:-1] @ obs.Gy0.T + Y[1:] @ obs.Gy1.T
    for j in range(1, K):
        xp = obs.Phi @ Xh[j - 1] + drive[j - 1]
        Nu[j] = obs.inject(C @ xp - Y[j])
        Xh[j] = xp + obs.Gn @ Nu[j]
    F = Nu @ obs.R.T
    if obs.filter_a is not None:
        from scipy.signal import lfilter

        a = obs.filter_a
        F[1:] = lfilter([1.0 - a], [1.0, -a], F[1:], axis=0)
    return SMORun(f_hat=F, x_hat=Xh, e_y=Xh @ C.T - Y, nu=Nu)


def smo_estimator(A, B_known, G_unknown, C, rate_hz=defaults.RATE_HZ, *, rho, delta=1e-4, **kwargs):
    """Alias of :meth:`DiscreteSMO.from_system` (the pluggable estimator).

    Parameters
    ----------
    A, B_known, G_unknown, C : array_like
        The system ``x' = A x + B_known u_known + G_unknown d``, ``y = C x``.
    rate_hz : float
        Sample rate, Hz.
    rho : float
        Injection gain.
    delta : float
        Boundary layer of the smoothed unit vector.
    **kwargs
        Further arguments of :meth:`DiscreteSMO.from_system` (``x0``, ``filter_tau``, the design's).

    Example
    -------
    >>> est = smo_estimator(np.diag([-1.0, -2.0]), np.zeros((2, 0)), [[1.0], [0.0]],
    ...                     np.eye(2), 50.0, rho=1.0)
    >>> est.rate_hz
    50.0
    """
    return DiscreteSMO.from_system(A, B_known, G_unknown, C, rate_hz, rho=rho, delta=delta,
                                   **kwargs)
