"""Super-twisting (second-order sliding mode) observer with an implicit discretisation.

For a system whose whole state is measured,

    x' = f(t) + M d(t),      f known (e.g. ``A y + B_known u_known``), d unknown,

the super-twisting observer of the robot paper (its eqs. 35-38,
:class:`~uav_fdi.observers.robot.fault_observers.SuperTwistingObserver`) is

    x_hat' = f + nu,   nu = k1 |e|^{1/2} sign(e) + z,   z' = k2 sign(e),   e = x - x_hat,

per component.  Once the output error slides (``e = e' = 0``, reached in
finite time when ``|d/dt (M d)_i| <= L_i`` and the gains follow Levant's
``k1 = 1.5 sqrt(L)``, ``k2 = 1.1 L``), ``z`` equals the equivalent injection
``M d``, and ``d_hat = M^+ z`` reconstructs the unknown inputs with no low-pass
of the switching term.

Discretisation.  The explicit (Euler) step of the robot observer chatters with
an amplitude of order ``k2 h`` on ``z``: with the large gains a fast actuator
needs, that chatter is the reconstruction's noise.  Here the injection is
evaluated at the end of the step (the implicit scheme of Brogliato, Polyakov
and Efimov, IEEE TAC 2020), which has a closed form per component: with the
error the step would reach without injection,

    p = x_{k+1} - x_hat_k - h (f_k + z_k),    f_k the known part over the step,

the new error solves ``e + h k1 |e|^{1/2} sign(e) + h^2 k2 sign(e) = p``:

* ``|p| <= h^2 k2``: ``e = 0`` (discrete sliding) and ``sign(e)`` takes the
  value ``p / (h^2 k2)`` in [-1, 1];
* otherwise ``sign(e) = sign(p)`` and ``s = |e|^{1/2}`` is the positive root
  of ``s^2 + h k1 s - (|p| - h^2 k2) = 0``.

``z`` then moves by ``h k2 sign(e)``.  In discrete sliding ``z_{k+1}`` is
exactly the finite-difference equivalent injection over the step, and a
constant ``d`` is reconstructed exactly after a finite number of steps (no
chattering).  The linear part has no feedback through ``f``: ``f`` is a known
signal (the measured state enters it), so there are no fast linear poles to
discretise.

Example
-------
>>> import numpy as np
>>> M = np.array([[1.0], [0.0]])
>>> st = DiscreteSuperTwisting(M, L=np.array([10.0, 10.0]), h=0.01)
>>> x = np.zeros(2)
>>> for k in range(300):                  # x' = M d with d = 0.3
...     x = x + 0.01 * M[:, 0] * 0.3
...     d_hat = st.step(x, np.zeros(2))
>>> round(float(d_hat[0]), 12)
0.3
"""

from __future__ import annotations

import numpy as np

__all__ = ["implicit_super_twisting", "levant_gains", "DiscreteSuperTwisting"]


def implicit_super_twisting(p, k1, k2, h):
    """Solve ``e + h k1 |e|^{1/2} sign(e) + h^2 k2 sign(e) = p`` per component (sign set-valued at 0).

    Returns ``(e, sigma)``: the new error and the value taken by ``sign(e)``
    (in [-1, 1]; ``p / (h^2 k2)`` where the error slides).  Any shape;
    ``k1``, ``k2`` broadcast.

    Parameters
    ----------
    p : ndarray
        The predicted error, any shape.
    k1, k2 : float or ndarray
        Super-twisting gains (broadcast against ``p``).
    h : float
        Sample time, s.

    Example
    -------
    >>> e, s = implicit_super_twisting(np.array([1e-6, 0.5]), 2.0, 4.0, 0.01)
    >>> float(e[0]), round(float(s[0]), 6), bool(np.isclose(e[1] + 0.02 * np.sqrt(e[1]) + 4e-4, 0.5))
    (0.0, 0.0025, True)
    """
    p = np.asarray(p, float)
    hh = h * h * k2
    a = np.abs(p)
    slide = a <= hh
    c = np.maximum(a - hh, 0.0)
    hk = h * k1
    s = 2.0 * c / (hk + np.sqrt(hk * hk + 4.0 * c))  # the positive root, without cancellation
    sgn = np.sign(p)
    e = np.where(slide, 0.0, sgn * s * s)
    sigma = np.where(slide, p / hh, sgn)
    return e, sigma


def levant_gains(L):
    """Levant's super-twisting gains ``k1 = 1.5 sqrt(L)``, ``k2 = 1.1 L`` for a derivative bound ``L``.

    Parameters
    ----------
    L : float
        Bound of the derivative of the perturbation.

    Example
    -------
    >>> levant_gains(4.0)
    (3.0, 4.4)
    """
    L = np.asarray(L, float)
    if np.any(L <= 0):
        raise ValueError(f"the derivative bound L must be positive, got {np.atleast_1d(L).tolist()}")
    k1, k2 = 1.5 * np.sqrt(L), 1.1 * L
    return (float(k1), float(k2)) if k1.ndim == 0 else (k1, k2)


class DiscreteSuperTwisting:
    """The implicit super-twisting observer of ``x' = f + M d`` with every state measured (module docstring).

    Parameters
    ----------
    M : (n, m) array
        Unknown-input directions (full column rank).
    L : (n,) array
        Bound on ``|d/dt (M d)_i|`` per state; the gains are :func:`levant_gains`.
    h : float
        Sample time, s.

    Notes
    -----
    The state (``x_hat``, ``z``) takes a leading batch axis from :meth:`reset`.
    :meth:`step` takes the new sample ``x`` and the known part ``f`` over the
    step just ended, and returns ``d_hat = M^+ z``.  ``reset(x0)`` starts at
    ``x0``; without it the first sample starts the observer.
    """

    def __init__(self, M, L, h):
        self.M = np.asarray(M, float)
        n, m = self.M.shape
        if np.linalg.matrix_rank(self.M) < m:
            raise ValueError(f"M ({n}x{m}) must have full column rank")
        self.L = np.broadcast_to(np.asarray(L, float), (n,)).copy()
        self.k1, self.k2 = levant_gains(self.L)
        self.h = float(h)
        self.M_pinv = np.linalg.pinv(self.M)
        self.reset()

    def reset(self, x0=None, n=None):
        """Start at ``x_hat = x0`` (the first sample when None) and ``z = 0``; ``n``: a batch of n."""
        lead = () if n is None else (n,)
        k = self.M.shape[0]
        self.x_hat = None if x0 is None else np.broadcast_to(np.asarray(x0, float), lead + (k,)).copy()
        self.z = np.zeros(lead + (k,))
        self.e = np.zeros(lead + (k,))

    def flight(self, i: int) -> "DiscreteSuperTwisting":
        """Flight ``i`` of a batch as a one-flight observer (its state copied)."""
        out = object.__new__(type(self))
        out.__dict__.update(self.__dict__)
        for key in ("x_hat", "z", "e"):
            v = getattr(self, key)
            setattr(out, key, None if v is None else v[i].copy())
        return out

    def step(self, x, f):
        """Sample ``x``; ``f`` the known part of ``x'`` over the step just ended (ignored at the first sample,
        which only starts the observer).  Returns ``d_hat``."""
        x = np.asarray(x, float)
        if self.x_hat is None:
            self.x_hat = x.copy()
            self.z = np.zeros(x.shape)
            self.e = np.zeros(x.shape)
        else:
            # error the step would reach with the injection's integral part held and no switching term
            p = x - self.x_hat - self.h * (np.asarray(f, float) + self.z)
            self.e, sigma = implicit_super_twisting(p, self.k1, self.k2, self.h)
            self.z = self.z + self.h * self.k2 * sigma
            self.x_hat = x - self.e
        return self.z @ self.M_pinv.T
