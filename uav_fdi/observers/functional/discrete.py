"""Exact discretisation of a UIDFO at a run rate, with a first-order hold on y.

The continuous observer ``z' = A_o z + B_y y + B_u u``, ``d_hat = C_o z + D_y y``
is integrated exactly over each sample interval ``[t_{k-1}, t_k]`` with

* **y linearly interpolated** between the samples ``y_{k-1}`` and ``y_k``
  (first-order hold, the default), and
* the known input **held** (``u_hold="zoh"``, default: ``u_known`` passed at
  step k is the command applied over the interval that just ended, as from
  a digital controller) or **interpolated** (``u_hold="foh"``: ``u_known``
  is the sample at ``t_k``).

Why not a zero-order hold on y: a fast observer (|lambda| h >> 1) driven by
held measurements sees a staircase whose jumps it differentiates with gain
|lambda| instead of 1/h; at lambda = -1000 and 100 Hz that gives tens of
degrees of error during small manoeuvres (uidfo-noise-study.md).  With the
first-order hold the observer sees the mean slope of y over the interval.

Output time: with y interpolated, the continuous observer's estimate is
consistent (derivative and state terms at the same instant) at the middle of
the interval, where it equals the unknown input to second order in h.  By
default (``output="midpoint"``) :meth:`DiscreteUIDFO.step` therefore returns
the exact continuous-observer estimate at ``t_k - h/2``: the estimate of the
input applied over the interval that just ended.  ``output="end"`` returns
it at ``t_k`` instead, which carries a first-order error
``~ (h/2) (CG)^+ C A x'`` (2 % of a 2 deg, 3 rad/s aileron sine on the
Aerosonde-like model at 100 Hz, against 0.3 % at the midpoint).
Both holds are exact discretisations, so the discrete observer is stable at
any rate (``|eig(exp(A_o h))| < 1``).
"""

from __future__ import annotations

import copy

import numpy as np

from uav_fdi import defaults
from uav_fdi.batching import matvec
from uav_fdi.errors import ArgumentError, UserInputError
from uav_fdi.lazy import lazy_module

sla = lazy_module("scipy.linalg")

__all__ = ["hold_matrices", "DiscreteUIDFO", "run_discrete_uidfo", "discrete_uidfo_statespace"]


def hold_matrices(A, B, h):
    """Exact one-step matrices for an input that is linear over the step.

    For ``x' = A x + B w`` with ``w(t) = w0 + (t/h)(w1 - w0)`` on ``[0, h]``:
    ``x(h) = Phi x(0) + Gam0 w0 + Gam1 (w1 - w0)``.  A zero-order hold is the
    special case ``w1 = w0``.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    h : float
        Step (s).

    Returns
    -------
    (Phi, Gam0, Gam1) : tuple of ndarray
        ``Phi = e^{Ah}``, ``Gam0 = int_0^h e^{As} ds B``,
        ``Gam1 = (1/h) int_0^h e^{A(h-t)} t dt B``.

    Example
    -------
    >>> Phi, G0, G1 = hold_matrices(np.zeros((1, 1)), np.ones((1, 1)), 0.1)
    >>> float(G0[0, 0]), round(float(G1[0, 0]), 12)
    (0.1, 0.05)
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    if not (np.isfinite(h) and h > 0):
        raise UserInputError(f"sample period must be positive, got {h}")
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A
    M[:n, n:n + m] = B
    M[n:n + m, n + m:] = np.eye(m)
    E = sla.expm(M * h)
    # augmented state [x; w; w'] with w' = (w1 - w0)/h constant
    return E[:n, :n], E[:n, n:n + m], E[:n, n + m:] / h


def _check_hold(name, value):
    if value not in ("zoh", "foh"):
        raise UserInputError(f"{name} must be 'zoh' or 'foh', got {value!r}")


class DiscreteUIDFO:
    """A UIDFO discretised exactly at ``rate_hz``.

    Parameters
    ----------
    design : UIDFODesign
        The continuous design.
    rate_hz : float, optional
        Run rate (default 100 Hz).
    y_hold : {"foh", "zoh"}
        Hold on the measurement; ``"zoh"`` is available only to show why it
        should not be used at high bandwidth.
    u_hold : {"zoh", "foh"}
        Hold on the known input (see module docstring).
    output : {"midpoint", "end"}
        Time of the returned estimate: ``t_k - h/2`` (default) or ``t_k``.
    z0 : array_like, optional
        Observer state at the first sample; default ``T C^+ y_0`` (exact
        ``T x_0`` when C is invertible).

    Attributes
    ----------
    Phi, Y0, Y1, U0, U1 : ndarray
        ``z_k = Phi z_{k-1} + Y0 y_{k-1} + Y1 y_k + U0 u_{k-1} + U1 u_k``.
    Oz, Oy0, Oy1, Ou0, Ou1 : ndarray
        ``d_hat_k = Oz z_{k-1} + Oy0 y_{k-1} + Oy1 y_k + Ou0 u_{k-1} + Ou1 u_k``.
    z : ndarray or None
        Current observer state.

    Example
    -------
    >>> from uav_fdi.observers.functional.uidfo import design_uidfo
    >>> A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    >>> obs = DiscreteUIDFO(design_uidfo(A, np.array([[0.0], [1.0]]), np.eye(2)), 100.0)
    >>> obs.step(np.zeros(2)).shape
    (1,)
    """

    def __init__(self, design, rate_hz=defaults.RATE_HZ, *, y_hold="foh", u_hold="zoh",
                 output="midpoint", z0=None):
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise UserInputError(f"rate_hz must be positive, got {rate_hz}")
        _check_hold("y_hold", y_hold)
        _check_hold("u_hold", u_hold)
        if output not in ("midpoint", "end"):
            raise UserInputError(f"output must be 'midpoint' or 'end', got {output!r}")
        self.design = design
        self.rate_hz = float(rate_hz)
        self.h = 1.0 / self.rate_hz
        self.y_hold, self.u_hold, self.output = y_hold, u_hold, output
        Ao, By, Bu, self.C_o, self.D_y = design.closed_loop()
        self.n_y = By.shape[1]
        self.n_u = Bu.shape[1]

        def one_step(tau):
            # z(t_{k-1} + tau) = Ph z + Y0 y_prev + Y1 y + U0 u_prev + U1 u
            frac = tau / self.h
            Ph, Gy0, Gy1 = hold_matrices(Ao, By, tau)
            _, Gu0, Gu1 = hold_matrices(Ao, Bu, tau) if self.n_u else (None, np.zeros((Ao.shape[0], 0)),
                                                                      np.zeros((Ao.shape[0], 0)))
            if y_hold == "foh":
                Y0, Y1 = Gy0 - frac * Gy1, frac * Gy1
            else:
                Y0, Y1 = Gy0, np.zeros_like(Gy0)
            if u_hold == "foh":
                U0, U1 = Gu0 - frac * Gu1, frac * Gu1
            else:
                U0, U1 = np.zeros_like(Gu0), Gu0
            return Ph, Y0, Y1, U0, U1

        self.Phi, self.Y0, self.Y1, self.U0, self.U1 = one_step(self.h)
        if output == "end":
            Pz, Y0o, Y1o, U0o, U1o = self.Phi, self.Y0, self.Y1, self.U0, self.U1
            wy0, wy1 = 0.0, 1.0
        else:
            Pz, Y0o, Y1o, U0o, U1o = one_step(0.5 * self.h)
            wy0, wy1 = (0.5, 0.5) if y_hold == "foh" else (1.0, 0.0)
        # d_hat_k = Oz z_{k-1} + Oy0 y_{k-1} + Oy1 y_k + Ou0 u_{k-1} + Ou1 u_k
        self.Oz = self.C_o @ Pz
        self.Oy0 = self.C_o @ Y0o + wy0 * self.D_y
        self.Oy1 = self.C_o @ Y1o + wy1 * self.D_y
        self.Ou0 = self.C_o @ U0o
        self.Ou1 = self.C_o @ U1o
        # both recursions as one product: [d_hat_k; z_k] = M [z_{k-1}; y_{k-1}; y_k; u_{k-1}; u_k]
        self._M = np.block([[self.Oz, self.Oy0, self.Oy1, self.Ou0, self.Ou1],
                            [self.Phi, self.Y0, self.Y1, self.U0, self.U1]])
        self._n_d = self.Oz.shape[0]
        self._z0 = None if z0 is None else np.asarray(z0, dtype=float).copy()
        self.reset()

    def reset(self):
        """Forget the state; the next :meth:`step` initialises from its y."""
        self.z = None
        self._y_prev = None
        self._u_prev = None

    def _initial_state(self, y):
        if self._z0 is not None:
            return np.broadcast_to(self._z0, y.shape[:-1] + self._z0.shape[-1:]).copy()
        return matvec(self.design.T, np.linalg.lstsq(self.design.C, y.T, rcond=None)[0].T)

    def flight(self, i: int) -> "DiscreteUIDFO":
        """Flight ``i`` of a batch (its state copied) as a one-flight observer sharing the matrices."""
        out = copy.copy(self)
        out.z, out._y_prev, out._u_prev = (None if a is None else a[i].copy() for a in (self.z, self._y_prev,
                                                                                      self._u_prev))
        return out

    def step(self, y, u_known=None):
        """Advance one sample and return the unknown-input estimate (one flight, or N with a leading axis).

        Parameters
        ----------
        y : (p,) or (N, p) array_like
            Measurement at this sample.
        u_known : (m,) or (N, m) array_like, optional
            Known input (see ``u_hold``); may be omitted when m = 0.

        Returns
        -------
        ndarray
            (q,) or (N, q) estimate d_hat at this sample.
        """
        y = np.asarray(y, dtype=float)
        if y.ndim not in (1, 2) or y.shape[-1] != self.n_y:
            raise ArgumentError(f"y must have shape ({self.n_y},) or (N, {self.n_y}), got {y.shape}")
        u = np.zeros(y.shape[:-1] + (self.n_u,)) if u_known is None else np.asarray(u_known, dtype=float)
        if u.shape[-1:] != (self.n_u,) or u.ndim > 2:
            raise ArgumentError(f"u_known must have shape ({self.n_u},) or (N, {self.n_u}), got {u.shape}")
        if self.z is not None and (self._y_prev.shape != y.shape or self._u_prev.shape != u.shape):
            raise ArgumentError(f"y, u_known: shapes {y.shape}, {u.shape} differ from the previous sample's "
                                f"{self._y_prev.shape}, {self._u_prev.shape}")
        return self.advance(y, u)

    def advance(self, y, u):
        """:meth:`step` for inputs already checked: float arrays ``y`` and ``u`` of the previous sample's shapes.

        The residual generator calls it at every sample; :meth:`step` checks its arguments, then calls it.
        """
        if self.z is None:
            self.z = self._initial_state(y)
            d_hat = matvec(self.C_o, self.z) + matvec(self.D_y, y)
        else:
            out = matvec(self._M, np.concatenate([self.z, self._y_prev, y, self._u_prev, u], axis=-1))
            d_hat, self.z = out[..., :self._n_d], out[..., self._n_d:]
        self._y_prev = y
        self._u_prev = u
        return d_hat


def discrete_uidfo_statespace(obs):
    """The discrete observer as a standard control.StateSpace (dt = h).

    State ``[z_{k-1}; y_{k-1}; u_{k-1}]``, input ``[y_k; u_k]``, output d_hat_k.

    Parameters
    ----------
    obs : DiscreteUIDFO

    Returns
    -------
    control.StateSpace

    Example
    -------
    >>> from uav_fdi.observers.functional.uidfo import design_uidfo
    >>> A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    >>> obs = DiscreteUIDFO(design_uidfo(A, np.array([[0.0], [1.0]]), np.eye(2)), 100.0)
    >>> discrete_uidfo_statespace(obs).dt
    0.01
    """
    import control

    r = obs.Phi.shape[0]
    p, m = obs.n_y, obs.n_u
    Ad = np.zeros((r + p + m, r + p + m))
    Ad[:r, :r] = obs.Phi
    Ad[:r, r:r + p] = obs.Y0
    Ad[:r, r + p:] = obs.U0
    Bd = np.zeros((r + p + m, p + m))
    Bd[:r, :p] = obs.Y1
    Bd[:r, p:] = obs.U1
    Bd[r:, :] = np.eye(p + m)
    Cd = np.hstack([obs.Oz, obs.Oy0, obs.Ou0])
    Dd = np.hstack([obs.Oy1, obs.Ou1])
    return control.ss(Ad, Bd, Cd, Dd, obs.h)


def run_discrete_uidfo(design, Y, U_known=None, *, rate_hz=defaults.RATE_HZ, y_hold="foh",
                       u_hold="zoh", output="midpoint", z0=None):
    """Run the discrete observer over whole arrays (same result as ``step``).

    Implemented independently of :meth:`DiscreteUIDFO.step`, through
    :func:`scipy.signal.dlsim` on :func:`discrete_uidfo_statespace`.

    Parameters
    ----------
    design : UIDFODesign
    Y : (K, p) array_like
        Measurements at the samples.
    U_known : (K, m) array_like, optional
        Known inputs (same convention as ``step``).
    rate_hz, y_hold, u_hold, output, z0
        As for :class:`DiscreteUIDFO`.

    Returns
    -------
    ndarray
        (K, q) estimates.

    Example
    -------
    >>> from uav_fdi.observers.functional.uidfo import design_uidfo
    >>> A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    >>> d = design_uidfo(A, np.array([[0.0], [1.0]]), np.eye(2))
    >>> run_discrete_uidfo(d, np.zeros((5, 2))).shape
    (5, 1)
    """
    from scipy.signal import dlsim

    obs = DiscreteUIDFO(design, rate_hz, y_hold=y_hold, u_hold=u_hold, output=output, z0=z0)
    Y = np.atleast_2d(np.asarray(Y, dtype=float))
    K = Y.shape[0]
    U = (np.zeros((K, obs.n_u)) if U_known is None
         else np.asarray(U_known, dtype=float).reshape(K, obs.n_u))
    if Y.shape[1] != obs.n_y:
        raise ArgumentError(f"Y must have {obs.n_y} columns, got {Y.shape[1]}")
    z_init = obs._initial_state(Y[0])
    out = np.zeros((K, design.G.shape[1]))
    out[0] = obs.C_o @ z_init + obs.D_y @ Y[0]
    if K > 1:
        ss = discrete_uidfo_statespace(obs)
        x0 = np.concatenate([z_init, Y[0], U[0]])
        _, yout, _ = dlsim((ss.A, ss.B, ss.C, ss.D, ss.dt), np.hstack([Y[1:], U[1:]]), x0=x0)
        out[1:] = yout
    return out
