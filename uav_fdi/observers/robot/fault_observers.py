"""Fault detection and estimation observers of the robot fault-diagnosis paper.

For any system of the form (paper eq. 7, reference notes ``uidfo-and-robot-observers.md`` §4)

    x' = f(q, x, tau) + eta + gamma(t - T_f) phi(q, x, tau),

with ``x`` (n,) measured, ``f`` the known nominal dynamics, ``eta`` the bounded modelling
uncertainty (|eta_i| <= eta_bar_i) and ``gamma phi`` the fault:

* :class:`DetectionObserver` -- eqs. (8)-(10), threshold ``x_bar_i(t) = eta_bar_i (1 - e^{-lambda_i t}) / lambda_i``;
* :class:`NNObserver` -- eqs. (11)-(20), a three-layer network ``N = W sigma(V x_bar)`` with the
  modified back-propagation laws and e-modification;
* :class:`SuperTwistingObserver` -- eqs. (35)-(38), the super-twisting SOSM with the fault
  reconstructed from the equivalent output injection ``k2 int sign(x_tilde)``;
* :class:`NSOSMObserver` -- eqs. (50)-(52), the SOSM plus the network switched in by
  ``s_t = 1`` when ``|x_tilde_i| > omega``.

All are discrete-time at a fixed step ``dt`` and are updated once per sample with the measured
``x_k`` and the nominal ``f_k = f(q_k, x_k, tau_k)`` (held over the step).  The linear part
``A (x_hat - x)`` with ``A = diag(-lambda)`` is discretised exactly (zero-order hold, the
matrix exponential of a diagonal A); the sliding-mode terms, which are discontinuous, and the
weight laws, which are slow, are integrated by explicit Euler at ``dt``.

State arrays take an optional leading batch axis: pass ``x0`` of shape (n,) for one system or
(N, n) for N systems; every later input then carries the same leading axis.

Example
-------
>>> import numpy as np
>>> obs = SuperTwistingObserver(np.zeros(1), k1=4.0, k2=4.0, dt=1e-3)
>>> for _ in range(4000):                       # x' = 0 + d with d = 1.5 unknown
...     _ = obs.update(np.array([1.5 * obs.t]), np.zeros(1))
>>> round(float(obs.estimate()[0]), 2)
1.5
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "detection_threshold",
    "DetectionObserver",
    "NNObserver",
    "SuperTwistingObserver",
    "NSOSMObserver",
    "sosm_gain_condition",
    "sosm_max_rate",
    "sosm_lyapunov",
    "logistic",
]


def detection_threshold(t, eta_bar, lam) -> np.ndarray:
    """Eq. (10): ``x_bar_i(t) = eta_bar_i (1 - exp(-lambda_i t)) / lambda_i``.

    Parameters
    ----------
    t : float or ndarray
        Time since the start, s.
    eta_bar : float or ndarray
        Bound of the modelling error, per joint.
    lam : float or ndarray
        The observer's ``lambda_i``, per joint.

    Example
    -------
    >>> round(float(detection_threshold(1e6, 2.0, 10.0)), 6)
    0.2
    """
    t = np.asarray(t, dtype=float)[..., None] if np.ndim(t) else float(t)
    return np.asarray(eta_bar) * (-np.expm1(-np.asarray(lam) * t)) / np.asarray(lam)


def logistic(z):
    """The logistic sigmoid ``1 / (1 + e^-z)`` (the paper's "sigmoid activation").

    Parameters
    ----------
    z : float or ndarray
        The argument.
    """
    return 0.5 * (1.0 + np.tanh(0.5 * z))


def sosm_gain_condition(k1: float, k2: float, delta: float) -> bool:
    """Sufficient gain condition of the super-twisting observer: ``k1 > 0`` and ``k2 > delta + 2 delta^2 / k1^2``.

    Derived in the notes (§4.4) from the Lyapunov function (41) with ``|rho| <= delta``.

    Parameters
    ----------
    k1, k2 : float
        Super-twisting gains.
    delta : float
        Bound of the rate of the perturbation, ``|rho| <= delta``.

    Example
    -------
    >>> sosm_gain_condition(4.0, 4.0, 2.9), sosm_gain_condition(4.0, 4.0, 3.0)
    (True, False)
    """
    return k1 > 0 and k2 > delta + 2.0 * delta ** 2 / k1 ** 2


def sosm_max_rate(k1: float, k2: float) -> float:
    """The largest ``delta`` with ``k2 > delta + 2 delta^2 / k1^2`` (root of the quadratic).

    Parameters
    ----------
    k1, k2 : float
        Super-twisting gains.

    Example
    -------
    >>> round(sosm_max_rate(4.0, 4.0), 4)           # 4 (sqrt(3) - 1)
    2.9282
    """
    a = 2.0 / k1 ** 2
    return float((-1.0 + np.sqrt(1.0 + 4.0 * a * k2)) / (2.0 * a))


def sosm_lyapunov(k1: float, k2: float, delta: float):
    """Lyapunov function (41) of the super-twisting error and its convergence-time bound.

    ``L = zeta^T P zeta`` with ``zeta = [|e|^{1/2} sign(e), xi]``,
    ``P = 1/2 [[4 k2 + k1^2, -k1], [-k1, 2]]``, and ``L' <= -c L^{1/2}`` with
    ``c = lambda_min(P)^{1/2} q_min / lambda_max(P)``, where ``q_min`` is the smallest eigenvalue
    of ``Q(rho)`` over ``|rho| <= delta`` (eqs. 43-45).  Convergence by ``T = 2 L(0)^{1/2} / c``.

    Returns ``(P, c, T)`` where ``T(e0, xi0)`` is a function.

    Parameters
    ----------
    k1, k2 : float
        Super-twisting gains.
    delta : float
        Bound of the rate of the perturbation, ``|rho| <= delta``.

    Example
    -------
    >>> P, c, T = sosm_lyapunov(4.0, 4.0, 1.0)
    >>> bool(c > 0), round(float(T(0.0, 0.0)), 6)
    (True, 0.0)
    """
    P = 0.5 * np.array([[4.0 * k2 + k1 ** 2, -k1], [-k1, 2.0]])
    # L' = -(1/|zeta1|) zeta^T Q(rho) zeta with (Moreno-Osorio 2008, zeta' = (1/|zeta1|)(A zeta + B rho~ zeta1))
    # A = [[-k1/2, 1/2], [-k2, 0]], rho~ in [-delta, delta] entering the xi row: Q = -(A~^T P + P A~).
    qmin = np.inf
    for rho in (-delta, delta):  # Q is affine in rho, so its smallest eigenvalue is least at an end
        At = np.array([[-0.5 * k1, 0.5], [-k2 + rho, 0.0]])
        Q = -(At.T @ P + P @ At)
        qmin = min(qmin, float(np.linalg.eigvalsh(0.5 * (Q + Q.T)).min()))
    lp = np.linalg.eigvalsh(P)
    c = float(np.sqrt(lp[0]) * qmin / lp[-1])

    def T(e0, xi0):
        z = np.array([np.sqrt(abs(e0)) * np.sign(e0), xi0])
        return 2.0 * np.sqrt(z @ P @ z) / c

    return P, c, T


def _as_lambda(lam, n):
    lam = np.broadcast_to(np.asarray(lam, dtype=float), (n,)).copy()
    if np.any(lam <= 0):
        raise ValueError(f"lambda must be positive (A = diag(-lambda) stable), got {lam.tolist()}")
    return lam


class _LinearPart:
    """Exact zero-order-hold step of ``x_hat' = -lambda (x_hat - x) + u`` with ``x``, ``u`` held."""

    def __init__(self, lam, dt):
        self.lam = lam
        self.Phi = np.exp(-lam * dt)
        self.Gam = -np.expm1(-lam * dt) / lam

    def step(self, xhat, x, u):
        return x + self.Phi * (xhat - x) + self.Gam * u


class DetectionObserver:
    """Eq. (8) ``x_hat' = A (x_hat - x) + f``, residual ``x_tilde = x - x_hat`` and threshold (10).

    Parameters
    ----------
    x0 : array (n,) or (N, n)
        Initial measured state; ``x_hat(0) = x0`` so ``x_tilde(0) = 0`` as (10) assumes.
    lam : float or array (n,)
        ``A = diag(-lambda)``, lambda > 0.
    eta_bar : float or array (n,)
        Known bound of the uncertainty, ``|eta_i| <= eta_bar_i`` (eq. 4).
    dt : float
        Sample time, s.

    Attributes
    ----------
    detected : bool array (...,)
        Whether some ``|x_tilde_i|`` has exceeded ``x_bar_i``.
    detection_time : float array (...,)
        The first sample time at which it did (nan if never).

    Example
    -------
    >>> import numpy as np
    >>> d = DetectionObserver(np.zeros(2), lam=10.0, eta_bar=1.0, dt=1e-3)
    >>> for k in range(100):
    ...     _ = d.update(np.zeros(2), np.zeros(2))
    >>> bool(d.detected)
    False
    """

    def __init__(self, x0, lam, eta_bar, dt):
        x0 = np.asarray(x0, dtype=float)
        n = x0.shape[-1]
        self.lam = _as_lambda(lam, n)
        self.eta_bar = np.broadcast_to(np.asarray(eta_bar, dtype=float), (n,)).copy()
        self.dt = float(dt)
        self._lin = _LinearPart(self.lam, self.dt)
        self.xhat = x0.copy()
        self.k = 0
        self.residual = np.zeros_like(x0)
        self.detected = np.zeros(x0.shape[:-1], dtype=bool)
        self.detection_time = np.full(x0.shape[:-1], np.nan)

    @property
    def t(self) -> float:
        return self.k * self.dt

    def threshold(self, t=None) -> np.ndarray:
        """``x_bar(t)`` of eq. (10) at ``t`` (default: the current sample time)."""
        return detection_threshold(self.t if t is None else t, self.eta_bar, self.lam)

    def update(self, x, f):
        """Take the sample ``x_k``, ``f_k``: test the residual, then advance ``x_hat`` to ``k + 1``."""
        self.residual = x - self.xhat
        fire = np.any(np.abs(self.residual) > self.threshold(), axis=-1) & ~self.detected
        self.detection_time = np.where(fire, self.t, self.detection_time)
        self.detected = self.detected | fire
        self.xhat = self._lin.step(self.xhat, x, f)                          # eq. (8)
        self.k += 1
        return self.residual


class _Network:
    """``N = W sigma(V x_bar)`` with the laws (19)-(20); W (..., n, h) starts at 0 (eq. 14)."""

    def __init__(self, batch_shape, n, n_inputs, n_hidden, alpha, rho, lam, v0_scale, seed):
        rng = np.random.default_rng(seed)
        V0 = rng.uniform(-v0_scale, v0_scale, (n_hidden, n_inputs))
        self.V = np.broadcast_to(V0, batch_shape + V0.shape).copy()
        self.W = np.zeros(batch_shape + (n, n_hidden))
        self.alpha1, self.alpha2 = (float(a) for a in alpha)
        self.rho1, self.rho2 = (float(r) for r in rho)
        self.Ainv = -1.0 / lam                  # A^-1 of A = diag(-lambda): the learning metric (17)-(18)
        self._sig = None

    def output(self, xbar):
        """``N_hat = W sigma(V x_bar)`` (eq. 13); caches sigma for the next :meth:`learn`."""
        self._net = np.einsum("...hm,...m->...h", self.V, xbar)
        self._sig = logistic(self._net)
        return np.einsum("...nh,...h->...n", self.W, self._sig)

    def learn(self, xtilde, xbar, dt, mask):
        """One Euler step of (19)-(20) where ``mask`` (...,) is true."""
        sig = self._sig
        dsig = sig * (1.0 - sig)                                            # Lambda of (18), logistic
        norm = np.sqrt(np.einsum("...n,...n->...", xtilde, xtilde))[..., None, None]
        e = xtilde * self.Ainv                                               # (x_tilde^T A^-1)^T
        Wdot = -self.alpha1 * e[..., :, None] * sig[..., None, :] - self.rho1 * norm * self.W      # (19)
        g = np.einsum("...n,...nh->...h", e, self.W) * dsig
        Vdot = -self.alpha2 * g[..., :, None] * xbar[..., None, :] - self.rho2 * norm * self.V     # (20)
        m = np.asarray(mask)[..., None, None]
        self.W = np.where(m, self.W + dt * Wdot, self.W)
        self.V = np.where(m, self.V + dt * Vdot, self.V)


class NNObserver:
    """Eqs. (11)-(20): ``x_hat' = A (x_hat - x) + f + N_hat``, ``N_hat = W sigma(V x_bar)`` from ``T_k`` on.

    Parameters
    ----------
    x0 : array (n,) or (N, n)
        Initial state (``x_hat(0) = x0``).
    lam : float or array (n,)
        ``A = diag(-lambda)``.
    dt : float
        Sample time, s.
    n_inputs : int
        Length of the network input ``x_bar`` (``[q, x, tau]``: 3 n for a robot).
    n_hidden : int
        Hidden neurons (paper: 30).
    alpha, rho : pairs of float
        Learning rates ``alpha1, alpha2`` and e-modification gains ``rho1, rho2`` (paper: 5, 5 and 0.02, 0.02).
    v0_scale : float
        ``V_hat(0)`` is uniform in ``[-v0_scale, v0_scale]`` (seeded); ``W_hat(0) = 0``.
    seed : int
        Seed of ``V_hat(0)`` (the same for every batch member).

    Notes
    -----
    The network is off (``N_hat = 0``, weights frozen) until :meth:`enable` is called for a
    member (eq. 12: ``T_k``, the detection time).

    Example
    -------
    >>> import numpy as np
    >>> nn = NNObserver(np.zeros(3), lam=10.0, dt=1e-3, n_inputs=9)
    >>> float(np.abs(nn.estimate(np.ones(9))).max())
    0.0
    """

    def __init__(self, x0, lam, dt, n_inputs, n_hidden=30, alpha=(5.0, 5.0), rho=(0.02, 0.02),
                 v0_scale=0.1, seed=0):
        x0 = np.asarray(x0, dtype=float)
        n = x0.shape[-1]
        self.lam = _as_lambda(lam, n)
        self.dt = float(dt)
        self._lin = _LinearPart(self.lam, self.dt)
        self.xhat = x0.copy()
        self.net = _Network(x0.shape[:-1], n, n_inputs, n_hidden, alpha, rho, self.lam, v0_scale, seed)
        self.enabled = np.zeros(x0.shape[:-1], dtype=bool)
        self.N = np.zeros_like(x0)
        self.k = 0

    @property
    def t(self) -> float:
        return self.k * self.dt

    def enable(self, mask=True):
        """Switch the network on (eq. 12, ``t >= T_k``) where ``mask`` is true."""
        self.enabled = self.enabled | np.asarray(mask, dtype=bool)

    def estimate(self, xbar) -> np.ndarray:
        """``N_hat`` at the current sample (0 where the network is off)."""
        return np.where(self.enabled[..., None], self.net.output(xbar), 0.0)

    def update(self, x, f, xbar):
        """Take the sample; return the fault estimate ``N_hat_k``; advance ``x_hat`` and the weights."""
        xtilde = x - self.xhat
        self.N = self.estimate(xbar)
        self.xhat = self._lin.step(self.xhat, x, f + self.N)                 # eq. (11)
        self.net.learn(xtilde, xbar, self.dt, self.enabled)                  # eqs. (19)-(20)
        self.k += 1
        return self.N


class SuperTwistingObserver:
    """Eqs. (35)-(36): ``x_hat' = f + nu``, ``nu = k1 |x_tilde|^{1/2} sign(x_tilde) + k2 int sign(x_tilde)``.

    The fault (with the uncertainty) is reconstructed from the equivalent output injection,
    ``phi_hat = k2 int sign(x_tilde)`` (eq. 37-38: it tends to ``eta + gamma phi`` once ``x_tilde = 0``).

    Parameters
    ----------
    x0 : array (n,) or (N, n)
        Initial state (``x_hat(0) = x0``).
    k1, k2 : float
        Super-twisting gains (paper: 4, 4).
    dt : float
        Sample time, s.

    Example
    -------
    >>> import numpy as np
    >>> st = SuperTwistingObserver(np.zeros((2, 3)), 4.0, 4.0, 1e-4)
    >>> st.update(np.ones((2, 3)), np.zeros((2, 3))).shape
    (2, 3)
    """

    def __init__(self, x0, k1, k2, dt):
        x0 = np.asarray(x0, dtype=float)
        self.k1, self.k2, self.dt = float(k1), float(k2), float(dt)
        self.xhat = x0.copy()
        self.z = np.zeros_like(x0)       # k2 int_0^t sign(x_tilde) ds
        self.residual = np.zeros_like(x0)
        self.k = 0

    @property
    def t(self) -> float:
        return self.k * self.dt

    def estimate(self) -> np.ndarray:
        """The equivalent-injection fault estimate ``k2 int sign(x_tilde)``."""
        return self.z

    def _injection(self, x):
        e = x - self.xhat
        self.residual = e
        s = np.sign(e)
        return e, s, self.k1 * np.sqrt(np.abs(e)) * s + self.z              # eq. (36)

    def update(self, x, f):
        """Take the sample; return the estimate at ``k``; advance ``x_hat`` and the integral."""
        _, s, nu = self._injection(x)
        est = self.z
        self.xhat = self.xhat + self.dt * (f + nu)                           # eq. (35)
        self.z = self.z + self.dt * self.k2 * s
        self.k += 1
        return est


class NSOSMObserver(SuperTwistingObserver):
    """Eqs. (50)-(52): ``x_hat' = f + nu + s_t N_hat``, ``s_t = 1`` where ``|x_tilde_i| > omega``.

    The SOSM part is :class:`SuperTwistingObserver`'s; the network and its laws (13), (19),
    (20) are :class:`NNObserver`'s, with ``A = diag(-lambda)`` kept only as the learning metric
    (eq. 50 has no linear term).  ``s_t`` is per joint (componentwise test); the network
    learns while it is enabled (from ``T_k``) and its output enters only where ``s_t = 1``.
    ``latch=False`` is eq. (51) as printed (``s_t = 1`` only while ``|x_tilde_i| > omega``);
    ``latch=True`` keeps ``s_t = 1`` once it has been 1 (our reading for the reproduction: as
    printed, the network's output is dropped as soon as it has restored sliding, so the
    estimate jumps between ``z`` and ``z + N_hat``; see docs/robot-observers.md).
    The fault estimate is ``k2 int sign(x_tilde) + s_t N_hat``.  When ``s_t`` stays 0 the
    observer computes exactly the SOSM's numbers (``(f + nu) + 0.0`` is ``f + nu`` in IEEE).

    Parameters
    ----------
    x0 : array (n,) or (N, n)
        Initial state (``x_hat(0) = x0``).
    k1, k2 : float
        Super-twisting gains (paper: 4, 4).
    dt : float
        Sample time, s.
    lam : float or array (n,)
        ``A = diag(-lambda)``, the network's learning metric.
    n_inputs : int
        Length of the network input ``x_bar`` (``[q, x, tau]``: 3 n for a robot).
    omega : float
        Error above which the network's output is switched in (eq. 51).
    n_hidden : int
        Hidden neurons (paper: 30).
    alpha, rho : pairs of float
        Learning rates ``alpha1, alpha2`` and e-modification gains ``rho1, rho2`` (paper: 5, 5 and 0.02, 0.02).
    v0_scale : float
        ``V_hat(0)`` is uniform in ``[-v0_scale, v0_scale]`` (seeded); ``W_hat(0) = 0``.
    seed : int
        Seed of ``V_hat(0)`` (the same for every batch member).
    latch : bool
        Keep ``s_t = 1`` once it has been 1 (see above); False: eq. (51) as printed.

    Example
    -------
    >>> import numpy as np
    >>> o = NSOSMObserver(np.zeros(3), 4.0, 4.0, 1e-4, lam=10.0, n_inputs=9, omega=0.1)
    >>> o.update(np.zeros(3), np.zeros(3), np.zeros(9)).tolist()
    [0.0, 0.0, 0.0]
    """

    def __init__(self, x0, k1, k2, dt, lam, n_inputs, omega=0.1, n_hidden=30, alpha=(5.0, 5.0),
                 rho=(0.02, 0.02), v0_scale=0.1, seed=0, latch=False):
        super().__init__(x0, k1, k2, dt)
        n = self.xhat.shape[-1]
        self.omega = float(omega)
        self.latch = bool(latch)
        self.net = _Network(self.xhat.shape[:-1], n, n_inputs, n_hidden, alpha, rho, _as_lambda(lam, n),
                            v0_scale, seed)
        self.enabled = np.zeros(self.xhat.shape[:-1], dtype=bool)
        self.switch = np.zeros(self.xhat.shape, dtype=bool)
        self.ever_switched = np.zeros(self.xhat.shape[:-1], dtype=bool)
        self.N = np.zeros_like(self.xhat)

    def enable(self, mask=True):
        """Switch the network on (from ``T_k``) where ``mask`` is true."""
        self.enabled = self.enabled | np.asarray(mask, dtype=bool)

    def update(self, x, f, xbar):
        """Take the sample; return the fault estimate at ``k``; advance the observer."""
        e, s, nu = self._injection(x)
        broken = (np.abs(e) > self.omega) & self.enabled[..., None]            # eq. (51)
        self.switch = (self.switch | broken) if self.latch else broken
        self.ever_switched = self.ever_switched | self.switch.any(axis=-1)
        self.N = np.where(self.enabled[..., None], self.net.output(xbar), 0.0)
        sN = np.where(self.switch, self.N, 0.0)
        est = self.z + sN
        self.xhat = self.xhat + self.dt * ((f + nu) + sN)                      # eq. (50)
        self.z = self.z + self.dt * self.k2 * s
        self.net.learn(e, xbar, self.dt, self.enabled)
        self.k += 1
        return est
