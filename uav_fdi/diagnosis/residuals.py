"""Residuals of the two-observer bank: estimate minus the expected actuator position.

The paper's residual (its eq. 13) is ``r_i = u_hat_i - u_bar_i``.  Two
refinements keep healthy manoeuvres from looking like faults:

* the command ``u_bar`` is first passed through the nominal servo model
  (:class:`uav_fdi.dynamics.actuators.ServoModel`): a healthy actuator lags
  its command, and that lag is not a fault.  The same *expected position* is
  what each observer is fed as its known inputs;
* the expected position is then passed through the observer's own ``H(s)``
  (discretised exactly like the observer: held input, estimate at the
  interval's midpoint), so the estimate's own lag cancels.

In the linear, noise-free case ``r = H(s) (u_true - u_expected)`` exactly:
zero while healthy, the fault's deviation (through H) once faulty.  A
throttle residual (its observer runs at ~1 rad/s on noisy measurements) can be
low-passed further (``residual_lowpass_rad_s``).

Correction (the paper's Fig. 6): :meth:`ResidualGenerator.correct` makes the
observer that takes actuator ``j`` as a known input use the estimate of ``j``
(from the other observer, one sample old) instead of its expected position.
The estimate can be low-passed first (``correction_lowpass_rad_s``; default
0, none): on the paper's scenario a 1-3 rad/s low-pass did not lower the
corrected observer's error (1.0-1.1 deg RMS on elevator_left, built-in),
which is model error at the compensating elevator's large deflection, not
fed-through noise.

Batches: ``reset(n=N)`` gives the observer, filter and residual states a
leading axis of N flights sharing one design; :meth:`ResidualGenerator.step`
then takes ``y`` (N, 9) and ``u_expected`` (N, 6); the discrete observers'
:meth:`~uav_fdi.observers.functional.discrete.DiscreteUIDFO.step` takes the same batch axis.

Example
-------
>>> from uav_fdi.linear.linearize import trim_and_linearize
>>> lm = trim_and_linearize("builtin", 25.0, 100.0)
>>> gen = ResidualGenerator(lm, rate_hz=100.0)
>>> u_hat, r = gen.step(lm.x0, lm.u0)
>>> float(abs(r).max()) < 1e-12
True
"""

from __future__ import annotations

import copy

import numpy as np

from uav_fdi import defaults
from uav_fdi.batching import matvec
from uav_fdi.diagnosis.config import (DEFAULT_BANDWIDTHS_RAD_S, DEFAULT_FREE_POLE_RAD_S, DEFAULT_GUST_BANDWIDTH_RAD_S,
                                     DEFAULT_RESIDUAL_LOWPASS_RAD_S)
from uav_fdi.dynamics.interface import STATE_NAMES
from uav_fdi.errors import UserInputError
from uav_fdi.observers.functional.discrete import DiscreteUIDFO
from uav_fdi.observers.functional.two_observer import DEFAULT_GROUPS
from uav_fdi.observers.functional.uidfo import design_uidfo
from uav_fdi.lazy import lazy_module

scipy_linalg = lazy_module("scipy.linalg")

__all__ = ["ResidualGenerator", "CorrectionInputs", "DiscreteHFilter", "gust_states", "resolve_groups", "unknown_input_matrix",
           "DEFAULT_BANDWIDTHS_RAD_S", "DEFAULT_FREE_POLE_RAD_S"]



def gust_states(estimated, input_names) -> tuple:
    """States whose equations an observer treats as driven by unknown gusts.

    With V, alpha and beta measured relative to the air (pitot, vanes), a gust
    enters the equations of motion only as the rates of its components in the
    V, alpha and beta equations (unit directions); every force and moment it
    causes goes through the measured alpha, beta, V.  Adding those directions
    to G decouples the estimates from turbulence.  The throttle acts along the
    same V direction as a horizontal gust, so the observer that estimates the
    throttle keeps only alpha and beta (its throttle estimate sees horizontal
    gusts: the throttle's limit, see docs/diagnosis.md).

    Parameters
    ----------
    estimated : sequence of int
        The observer's estimated inputs (column indices).
    input_names : sequence of str
        The inputs' names.
    """
    has_throttle = any(input_names[i] == "throttle" for i in estimated)
    return ("alpha", "beta") if has_throttle else ("V", "alpha", "beta")


def resolve_groups(groups, names) -> tuple:
    """The two estimated-input groups as index lists; they must split the six actuators.

    Parameters
    ----------
    groups : sequence of sequence of str or int
        The two estimated-input groups, by name or index.
    names : sequence of str
        The inputs' names.
    """
    grp = [[names.index(a) if isinstance(a, str) else int(a) for a in g] for g in groups]
    if sorted(grp[0] + grp[1]) != list(range(6)):
        raise UserInputError(f"groups: must split the six actuators into two sets, got {groups}")
    return grp[0], grp[1]


def unknown_input_matrix(B, estimated, names, gust_decoupling=True):
    """G of one observer: the estimated actuators' columns of B and the gust directions.

    Parameters
    ----------
    B : array_like (9, 6)
        The input matrix.
    estimated : sequence of int
        The observer's estimated inputs (column indices).
    names : sequence of str
        The inputs' names.
    gust_decoupling : bool
        Whether to add the gust directions (:func:`gust_states`).
    """
    gust = gust_states(estimated, names) if gust_decoupling else ()
    E = np.zeros((B.shape[0], len(gust)))
    for c, sname in enumerate(gust):
        E[STATE_NAMES.index(sname), c] = 1.0
    return np.hstack([B[:, estimated], E]), gust


class DiscreteHFilter:
    """x' = A x + B u, y = C x with a held input, output at the interval midpoint.

    The same hold and output convention as :class:`DiscreteUIDFO` with
    ``u_hold="zoh", output="midpoint"``, so that filtering the true input
    through ``H(s)`` reproduces the observer's estimate sample by sample.

    Parameters
    ----------
    A, B, C : array_like
        The filter's state space.
    h : float
        Sample time, s.
    """

    def __init__(self, A, B, C, h):
        n, m = B.shape
        M = np.zeros((n + m, n + m))
        M[:n, :n], M[:n, n:] = A * h, B * h
        E = scipy_linalg.expm(M)
        Eh = scipy_linalg.expm(0.5 * M)
        self.Phi, self.Gam = E[:n, :n], E[:n, n:]
        self.Oz, self.Ou = C @ Eh[:n, :n], C @ Eh[:n, n:]
        self._M = np.block([[self.Oz, self.Ou], [self.Phi, self.Gam]])  # [out; x_next] = M [x; u]
        self._n_out = self.Oz.shape[0]
        self.x = np.zeros(n)

    def reset(self, u0=None, n=None):
        """Zero state, or the steady state for a constant input ``u0``; ``n``: a batch of n (zero) states."""
        k = self.Phi.shape[0]
        if n is not None:
            self.x = np.zeros((n, k))
        else:
            self.x = np.zeros(k) if u0 is None else np.linalg.solve(np.eye(k) - self.Phi, self.Gam @ u0)

    def step(self, u):
        if np.shape(u)[:-1] != self.x.shape[:-1]:
            u = np.broadcast_to(u, self.x.shape[:-1] + np.shape(u)[-1:])
        v = matvec(self._M, np.concatenate([self.x, u], axis=-1))
        out, self.x = v[..., :self._n_out], v[..., self._n_out:]
        return out


class CorrectionInputs:
    """What the diagnosis calls on a residual bank around a correction (the paper's Fig. 6).

    A bank keeps ``corrected`` (a (6,) or (N, 6) mask), ``u_hat`` and
    ``u_hat_lp``; its step feeds ``u_hat_lp`` of a corrected actuator to the
    observer that takes it as known.
    """

    def correct(self, actuator: int, flights=None) -> None:
        """From now on, feed the estimate of ``actuator`` to the observer that takes it as known.

        In a batch, ``flights`` (indices) chooses the flights (default all).
        """
        self.corrected[Ellipsis if flights is None else flights, actuator] = True

    def replace_estimate(self, actuator: int, value) -> None:
        """Take the estimate of ``actuator`` from another channel (the accelerometer throttle) for this sample:
        it is what :meth:`correct` then feeds to the other observer."""
        self.u_hat[..., actuator] = value
        self.u_hat_lp[..., actuator] = value


class ResidualGenerator(CorrectionInputs):
    """The two discrete UIDFOs with their H filters and the servo model's prediction.

    Parameters
    ----------
    lm : LinearModel
        Linear model and trim (deviation coordinates are taken about it).
    rate_hz : float
    bandwidths_rad_s : sequence of 6
        Observer bandwidth per actuator (input order).
    free_pole_rad_s : float or sequence
        Eigenvalue(s) of the free x_b block of both observers.
    C : (p, 9) array, optional
        Sensor matrix (default all nine states).
    groups : pair
        Estimated inputs of observer 1 and observer 2.
    residual_lowpass_rad_s : sequence of 6, optional
        Extra first-order low-pass on each residual (0: none); default 1 rad/s
        on the throttle only.
    tuning : {"closed-form", "fmincon"}
        How the observers' free parameters are chosen (:mod:`uav_fdi.observers.functional.tuning`).
    gust_decoupling : bool
        Add the gust directions to each observer's unknown inputs.
    gust_bandwidth_rad_s : float
        Bandwidth of the gust-direction estimates.
    correction_lowpass_rad_s : float
        First-order low-pass on the estimate fed to the other observer after a correction (0: none).
    """

    def __init__(self, lm, rate_hz=defaults.RATE_HZ, bandwidths_rad_s=DEFAULT_BANDWIDTHS_RAD_S,
                 free_pole_rad_s=DEFAULT_FREE_POLE_RAD_S, C=None, groups=DEFAULT_GROUPS,
                 residual_lowpass_rad_s=DEFAULT_RESIDUAL_LOWPASS_RAD_S, tuning="closed-form",
                 gust_decoupling=True, gust_bandwidth_rad_s=DEFAULT_GUST_BANDWIDTH_RAD_S, correction_lowpass_rad_s=0.0):
        self.lm = lm
        self.h = 1.0 / float(rate_hz)
        bw = np.asarray(bandwidths_rad_s, dtype=float)
        self.C = np.eye(9) if C is None else np.asarray(C, float)
        names = list(lm.input_names)
        self.groups = resolve_groups(groups, names)
        self.gust_decoupling = bool(gust_decoupling)
        self.observers_design = []
        for k in range(2):
            est, known = self.groups[k], self.groups[1 - k]
            G, gust = unknown_input_matrix(lm.B, est, names, gust_decoupling)
            self.observers_design.append(design_uidfo(
                lm.A, G, self.C, lm.B[:, known], bandwidth_rad_s=np.concatenate([bw[est], [gust_bandwidth_rad_s] * len(gust)]),
                free_poles=free_pole_rad_s, tuning=tuning,
                estimated_names=[names[i] for i in est] + [f"gust_{g}" for g in gust],
                known_names=[names[i] for i in known]))
        self.observers = [DiscreteUIDFO(o, rate_hz, y_hold="foh", u_hold="zoh", output="midpoint")
                          for o in self.observers_design]
        self.h_filters = []
        for k, o in enumerate(self.observers_design):
            q = len(self.groups[k])
            Ao, _, _, Co, _ = o.closed_loop()
            # the actuator block of H(s): actuator inputs -> actuator estimates
            self.h_filters.append(DiscreteHFilter(Ao, -o.T @ o.G[:, :q], Co[:q], self.h))
        lp = np.asarray(residual_lowpass_rad_s, float)
        self._lp_a = np.where(lp > 0, np.exp(-lp * self.h), 0.0)
        self._lp_b = 1.0 - self._lp_a
        self._index = [np.array(g, dtype=np.intp) for g in self.groups]
        self._C_is_identity = self.C.shape == (9, 9) and np.array_equal(self.C, np.eye(9))
        self._c_a = float(np.exp(-correction_lowpass_rad_s * self.h)) if correction_lowpass_rad_s > 0 else 0.0
        self._fused = self._fused_matrix()
        #: every step after the first is one product (:meth:`_fused_matrix`); False: the per-observer code, which
        #: the first step runs and which the product is tested against
        self.fused = True
        self.reset()

    def _fused_matrix(self) -> np.ndarray:
        """Both observers and both H filters as one product:
        ``[d_hat; r; z_1; z_2; x_1; x_2] = M [z_1; z_2; x_1; x_2; dy_prev; dy; known_prev; known; du]``
        (d_hat and the unfiltered r in actuator order; ``known``: the observers' known inputs, ``du`` except
        where a correction feeds an estimate).  One product instead of a dozen small numpy calls."""
        obs, hf = self.observers, self.h_filters
        nz = [o.Phi.shape[0] for o in obs]
        nx = [f.Phi.shape[0] for f in hf]
        ny = obs[0].n_y
        c_z = np.cumsum([0] + nz)  # column offsets: z_1, z_2, then x_1, x_2, dy_prev, dy, known_prev, known, du
        c_x = c_z[-1] + np.cumsum([0] + nx)
        c_yp, c_y = c_x[-1], c_x[-1] + ny
        c_kp, c_k, c_u = c_y + ny, c_y + ny + 6, c_y + ny + 12
        r_z = 12 + np.cumsum([0] + nz)  # row offsets: d_hat (6), r (6), z_1, z_2, x_1, x_2
        r_x = r_z[-1] + np.cumsum([0] + nx)
        M = np.zeros((r_x[-1], c_u + 6))
        for k in range(2):
            est, kn = self._index[k], self._index[1 - k]
            q, n_d = len(est), obs[k]._n_d
            Mo, Mh = obs[k]._M, hf[k]._M  # Mo columns: z, y_prev, y, u_prev, u; Mh columns: x, u
            cols = np.concatenate([np.arange(c_z[k], c_z[k + 1]), np.arange(c_yp, c_yp + ny), np.arange(c_y, c_y + ny),
                                   c_kp + kn, c_k + kn])
            M[np.ix_(est, cols)] = Mo[:q]
            M[np.ix_(r_z[k] + np.arange(nz[k]), cols)] = Mo[n_d:]
            M[np.ix_(6 + est, cols)] = Mo[:q]
            hcols = np.concatenate([np.arange(c_x[k], c_x[k + 1]), c_u + est])
            M[np.ix_(6 + est, hcols)] -= Mh[:q]
            M[np.ix_(r_x[k] + np.arange(nx[k]), hcols)] = Mh[q:]
        # the output's state blocks as slices of Python ints (numpy integers slice more slowly)
        self._fused_out = tuple(slice(int(a), int(b)) for a, b in zip([*r_z[:-1], *r_x[:-1]], [*r_z[1:], *r_x[1:]]))
        return M

    def reset(self, n=None):
        """Initial state; ``n``: a batch of n flights (every state gets a leading axis)."""
        lead = () if n is None else (n,)
        for o in self.observers:
            o.reset()
        for f in self.h_filters:
            f.reset(n=n)
        self.u_hat = np.broadcast_to(self.lm.u0, lead + (6,)).copy()
        self.u_hat_lp = self.u_hat.copy()
        self.r = np.zeros(lead + (6,))
        self._r_lp = np.zeros(lead + (6,))
        self.corrected = np.zeros(lead + (6,), dtype=bool)
        self._known_prev = None  # the known inputs of the last step (both observers'), actuator order

    def _sync_observers(self) -> None:
        """Give each observer its previous known input, which the fused step keeps only in :attr:`_known_prev`."""
        if self._known_prev is not None:
            for k in range(2):
                self.observers[k]._u_prev = self._known_prev[..., self._index[1 - k]]

    def flight(self, i: int) -> "ResidualGenerator":
        """Flight ``i`` of a batch as a one-flight generator (its state copied)."""
        self._sync_observers()
        out = copy.copy(self)
        out.observers = [o.flight(i) for o in self.observers]
        out.h_filters = []
        for f in self.h_filters:
            g = copy.copy(f)
            g.x = f.x[i].copy()
            out.h_filters.append(g)
        for k in ("u_hat", "u_hat_lp", "r", "_r_lp", "corrected"):
            setattr(out, k, getattr(self, k)[i].copy())
        out._known_prev = None if self._known_prev is None else self._known_prev[i].copy()
        return out

    def step(self, y, u_expected):
        """One sample: measurement ``y`` and expected positions over the interval just ended.

        Returns
        -------
        (u_hat, r) : (ndarray, ndarray)
            Estimated positions (absolute) and residuals, both (6,) (or (N, 6)).
        """
        x0, u0 = self.lm.x0, self.lm.u0
        dy = np.asarray(y, float) - x0
        if not self._C_is_identity:
            dy = matvec(self.C, dy)
        du = np.asarray(u_expected, float) - u0
        known = np.where(self.corrected, self.u_hat_lp - u0, du) if self.corrected.any() else du
        if self.fused and self.observers[0].z is not None and self.observers[1].z is not None:
            return self._fused_step(dy, du, known)
        self._sync_observers()
        self._known_prev = known
        d_hat = np.empty(du.shape)  # the two groups split the six actuators: every entry is written
        r = np.empty(du.shape)
        for k in range(2):
            est, kn = self._index[k], self._index[1 - k]
            d_k = self.observers[k].advance(dy, known[..., kn])[..., :len(est)]
            d_hat[..., est] = d_k
            r[..., est] = d_k - self.h_filters[k].step(du[..., est])
        self._r_lp = self._lp_a * self._r_lp + (1.0 - self._lp_a) * r
        self.u_hat = self.lm.u0 + d_hat
        self.u_hat_lp = self._c_a * self.u_hat_lp + (1.0 - self._c_a) * self.u_hat
        self.r = self._r_lp
        return self.u_hat, self.r

    def _fused_step(self, dy, du, known):
        """:meth:`step` as one product (:meth:`_fused_matrix`)."""
        o1, o2 = self.observers
        h1, h2 = self.h_filters
        v = matvec(self._fused, np.concatenate([o1.z, o2.z, h1.x, h2.x, o1._y_prev, dy, self._known_prev, known, du],
                                               axis=-1))
        s1, s2, s3, s4 = self._fused_out
        o1.z, o2.z, h1.x, h2.x = v[..., s1], v[..., s2], v[..., s3], v[..., s4]
        o1._y_prev = o2._y_prev = dy
        self._known_prev = known
        self._r_lp = self._lp_a * self._r_lp + self._lp_b * v[..., 6:12]
        self.u_hat = self.lm.u0 + v[..., :6]
        self.u_hat_lp = self._c_a * self.u_hat_lp + (1.0 - self._c_a) * self.u_hat
        self.r = self._r_lp
        return self.u_hat, self.r
