"""Detection and isolation as a test of single-fault hypotheses on whitened residuals.

The per-channel thresholds of :mod:`uav_fdi.diagnosis.logic` look at each
residual alone.  In turbulence the six residuals are strongly correlated
(JSBSim's rotational gusts act like aileron moments: the two aileron residuals
correlate at -0.96), and the information that tells a right surface from a
left one lies in small shifts of the *other* observer's residuals.  This
module keeps the structure instead:

1. **Hypothesis residuals (dynamic signatures).**  Under "actuator ``j`` is
   faulty" the other observer is fed a wrong known input.  What the residuals
   would be had it been fed the estimate of ``j`` instead (the correction of
   the paper's Fig. 6) is linear in ``delta_j = u_hat_j - u_exp_j``: the other
   observer's known-input response, run as a small exact discrete filter
   (:class:`HypothesisBank`), plus the throttle parity equation's drag term.
   So for every hypothesis ``h`` (0: healthy, ``1 + j``: actuator ``j``)
   ``eps_h = r + K_j delta_j`` is the residual vector the corrected diagnosis
   would see -- noise if the hypothesis is true, the unexplained leak if not.
   The hypothesis' own channel ``j`` carries the (free) fault and is left out.
2. **Window means and their covariance.**  ``ebar_h`` is an exponential
   window mean of ``eps_h`` (``window_s``); its second-moment matrix
   ``S_h`` is a running average (``rms_window_s``) of ``ebar_h ebar_h^T`` fed
   with the window means of ``rms_delay_s`` ago and frozen while the alarm
   stands; it starts from the calibrated turbulence prior (the mean second
   moment of the calibration flights in turbulence) with the weight
   ``prior_weight`` of a full window, which fades as the flight's own window
   means accumulate (without it the first seconds after arming whiten with too
   little data).  Because the statistic is the window mean, ``S_h`` includes the
   residuals' time correlation.  The noise model is
   ``Sigma_h = F_h + S_h + beta^2 diag(p_h^2)``: ``F_h`` the calm-air floor
   matrix from calibration (it regularises directions that turbulence never
   fills and covers the model error of manoeuvres), ``p_h`` the hypothesis'
   predicted shift (a relative model error ``beta`` of the leak filters).
3. **Detection:** ``J_0 = ebar_0^T Sigma_0^-1 ebar_0`` (chi-squared with 6
   degrees of freedom for Gaussian window means) above ``detect_chi2`` for
   ``persist_s`` raises the alarm; the first alarm is the detection.
4. **Isolation:** while the alarm stands, ``J_h = ebar_h^T Sigma_h^-1 ebar_h``
   over the five channels other than the hypothesis' own (chi-squared 5 if
   ``h`` is true).  The likeliest hypothesis ``b`` (smallest ``J``) is
   isolated when it is consistent (``J_b < consistent_chi2``) and every other
   hypothesis is worse by ``margin`` (twice the log-likelihood ratio) for
   ``isolate_hold_s``.  The **candidates** are the hypotheses within
   ``margin`` of the best: while two mirrored surfaces stay close the logic
   reports the ambiguity set (e.g. ``{aileron_right, aileron_left}``)
   instead of guessing.

The logic has the attributes of :class:`~uav_fdi.diagnosis.logic.IsolationLogic`
(``mu``, ``sigma``, ``detection_time_s``, ``isolated``, ``flag_times``, ...),
plus ``candidates``, ``statistic`` (``J_0``) and ``misfit`` (``J_h`` by name);
``mu_i`` is 1 while the alarm stands and channel ``i``'s own window mean
exceeds ``sqrt(detect_chi2)`` of its standard deviation (what the MAVLink
status bits carry).

Batches: ``reset(n=N)`` runs N flights; :meth:`HypothesisLogic.step` then
takes (N, 6) arrays.

Example
-------
>>> import numpy as np
>>> bank = HypothesisBank.from_static(np.eye(6))
>>> logic = HypothesisLogic(bank, floors=np.tile(np.eye(6) * 1e-4, (7, 1, 1)), dt=0.01, window_s=0.05,
...                         detect_chi2=30.0, consistent_chi2=20.0, margin=10.0, isolate_hold_s=0.05)
>>> r = np.zeros(6); r[3] = 0.1  # a 0.1 rad residual on elevator_right alone
>>> for k in range(60):
...     _ = logic.step(k * 0.01, r)
>>> logic.isolated, logic.candidates
('elevator_right', ['elevator_right'])
"""

from __future__ import annotations

import copy
import math

import numpy as np

from uav_fdi import defaults
from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.diagnosis.events import FaultEvents


__all__ = ["HypothesisBank", "HypothesisLogic", "hypothesis_names", "chi2_exceedance_rate"]

#: Name of hypothesis 0.
HEALTHY = "healthy"


def hypothesis_names(names=ACTUATOR_NAMES) -> tuple:
    """``("healthy", *names)``: the hypotheses in order.

    Parameters
    ----------
    names : sequence of str, optional
        The actuators' names, input order; default :data:`~uav_fdi.aircraft.params.ACTUATOR_NAMES`.
    """
    return (HEALTHY, *names)


def chi2_exceedance_rate(threshold: float, dof: int, window_s: float) -> float:
    """Nominal up-crossing rate (per second) of a chi-squared statistic of exponential window means.

    For Gaussian window means the statistic is chi-squared with ``dof``
    degrees of freedom; its samples decorrelate over about twice the window,
    so the rate is ``P(chi2_dof > threshold) / (2 window_s)`` (a Rice-style
    estimate used to state the design false-alarm rate, checked against
    fault-free campaigns).

    Parameters
    ----------
    threshold : float
        The threshold on the statistic (dimensionless, chi-squared).
    dof : int
        Degrees of freedom of the statistic.
    window_s : float
        Time constant of the exponential window mean, s.
    """
    from scipy.stats import chi2

    return float(chi2.sf(threshold, dof) / (2.0 * window_s))


class HypothesisBank:
    """The residual vector under each single-actuator hypothesis, ``eps_h`` (..., 7, 6).

    Under "actuator ``j`` is faulty" (fault ``Delta_j``, any profile) the
    linear residuals are ``r_j = H_jj(s) Delta_j`` on ``j``'s own channel and
    ``r_i = -K_ij(s) Delta_j`` on the other observer's channels ``i``, where
    ``K_ij`` is that observer's known-input path (it is fed ``u_exp_j``, not
    ``u_exp_j + Delta_j``).  Both are scalar discrete LTI operators, so they
    commute and

        ``eps_j = H_jj r + K_j r_j``

    is exactly zero under the hypothesis (for the linear model, whatever the
    fault's time course) and noise once filtered: every channel is passed
    through ``j``'s own ``H_jj`` (the observer's exact discrete H filter, or
    the parity equation's low-pass for the throttle), and ``K_j`` is the
    other observer's discrete known-input recursion (the same arithmetic as
    :meth:`~uav_fdi.observers.functional.discrete.DiscreteUIDFO.step`, restricted to
    ``u``).  The throttle parity residual sees a surface fault through its
    drag: ``LP(parity_shift_j)``, from the aero model evaluated with the
    surface moved by ``r_j``.  Hypothesis 0 (healthy) is ``r`` itself.

    Build with :meth:`from_generator` (a
    :class:`~uav_fdi.diagnosis.residuals.ResidualGenerator`) or
    :meth:`from_static` (a memoryless signature matrix, for tests).

    Parameters
    ----------
    k_paths : sequence of tuple or None
        Per actuator ``j`` (six, input order), the other observer's discrete known-input path ``K_j``
        driven by ``r_j`` (the residual on ``j``'s own channel, SI): ``(channels, Phi, U0, U1, Oz, Ou0,
        Ou1)`` with ``channels`` the residual channels it reaches, state update
        ``s+ = Phi s + U0 r_j[k-1] + U1 r_j[k]`` and output ``Oz s + Ou0 r_j[k-1] + Ou1 r_j[k]`` per channel;
        None: no leak.
    h_filters : sequence of tuple or None
        Per actuator ``j``, the SISO discrete filter ``H_jj`` applied to every channel:
        ``(Phi, Gam, Oz, Ou)``, ``s+ = Phi s + Gam r_i``, output ``Oz s + Ou r_i``; None: identity.
    parity_a : float, optional
        Pole of the throttle parity equation's first-order discrete low-pass, ``exp(-lowpass dt)``
        (dimensionless, in [0, 1)); 0 (default): no low-pass, or no parity channel.
    """

    def __init__(self, k_paths, h_filters, parity_a=0.0):
        # k_paths[j]: (channels, Phi, U0, U1, Oz, Ou0, Ou1) of the other observer's input j, or None (no leak)
        # h_filters[j]: (Phi, Gam, Oz, Ou) SISO discrete filter H_jj, or None (identity)
        self.k_paths = k_paths
        self.h_filters = h_filters
        self.parity_a = float(parity_a)
        self._fuse()
        self.reset()

    @classmethod
    def from_generator(cls, gen, parity=None):
        k_paths, h_filters = [None] * 6, [None] * 6
        for g in range(2):
            o = 1 - g
            obs, est_o = gen.observers[o], list(gen.groups[o])
            q = len(est_o)
            # with the parity channel the throttle residual is not the UIDFO's: its row is left out
            rows = [c for c in range(q) if not (parity is not None and est_o[c] == 0)]
            hf = gen.h_filters[g]
            for a, j in enumerate(gen.groups[g]):  # observer o's known inputs are group g, in that order
                k_paths[j] = (np.array(est_o)[rows], obs.Phi, obs.U0[:, a], obs.U1[:, a], obs.Oz[rows],
                              obs.Ou0[rows, a], obs.Ou1[rows, a])
                h_filters[j] = (hf.Phi, hf.Gam[:, a], hf.Oz[a], float(hf.Ou[a, a]))
        if parity is not None:  # the throttle's own channel is the parity equation's low-pass
            a = parity.a
            h_filters[0] = (np.array([[a]]), np.array([1.0 - a]), np.array([a]), 1.0 - a)
        return cls(k_paths, h_filters, parity_a=0.0 if parity is None else parity.a)

    @classmethod
    def from_static(cls, G):
        """Memoryless: hypothesis ``j`` expects residual ``i != j`` to be ``G[i, j] r_j / G[j, j]``."""
        G = np.asarray(G, float)
        paths = []
        for j in range(G.shape[1]):
            others = np.array([i for i in range(G.shape[0]) if i != j])
            paths.append((others, np.zeros((1, 1)), np.zeros(1), np.zeros(1), np.zeros((len(others), 1)),
                          np.zeros(len(others)), -G[others, j] / G[j, j]))
        return cls(paths, [None] * G.shape[1])

    def _fuse(self):
        """The whole bank as one discrete system: ``eps = C s + D u``, ``s+ = A s + B u``, ``u = [r, shift]``.

        The state stacks every H filter (one per hypothesis and channel), every
        known-input path, the previous residuals and the parity shift's low-pass;
        one matrix product per step replaces the per-hypothesis loop (same
        arithmetic, summed in another order).
        """
        blocks = []  # (kind, j, size)
        for j, f in enumerate(self.h_filters):
            if f is not None:
                blocks += [("h", j, i, f[0].shape[0]) for i in range(6)]
        for j, p in enumerate(self.k_paths):
            if p is not None:
                blocks.append(("k", j, None, p[1].shape[0]))
        off, o = {}, 0
        for b in blocks:
            off[b[:3]] = o
            o += b[3]
        i_prev, i_lp = o, o + 6
        S = o + 12
        A, B = np.zeros((S, S)), np.zeros((S, 12))
        C, D = np.zeros((42, S)), np.zeros((42, 12))
        row = lambda h, i: 6 * h + i  # noqa: E731  (eps[h, i] in the flattened output)
        for i in range(6):
            D[row(0, i), i] = 1.0
        for j in range(6):
            f = self.h_filters[j]
            if f is None:
                for i in range(6):
                    D[row(1 + j, i), i] += 1.0
            else:
                Phi, Gam, Oz, Ou = f
                n = Phi.shape[0]
                for i in range(6):
                    a = off[("h", j, i)]
                    A[a:a + n, a:a + n] = Phi
                    B[a:a + n, i] = Gam
                    C[row(1 + j, i), a:a + n] = Oz
                    D[row(1 + j, i), i] += Ou
            p = self.k_paths[j]
            if p is not None:
                est, Phi, U0, U1, Oz, Ou0, Ou1 = p
                a, n = off[("k", j, None)], Phi.shape[0]
                A[a:a + n, a:a + n] = Phi
                A[a:a + n, i_prev + j] = U0
                B[a:a + n, j] = U1
                for c, i in enumerate(np.atleast_1d(est)):
                    C[row(1 + j, int(i)), a:a + n] += Oz[c]
                    C[row(1 + j, int(i)), i_prev + j] += Ou0[c]
                    D[row(1 + j, int(i)), j] += Ou1[c]
        for i in range(6):
            B[i_prev + i, i] = 1.0
        a = self.parity_a  # the parity shift's low-pass, already updated when it is added
        for i in range(6):
            A[i_lp + i, i_lp + i] = a
            B[i_lp + i, 6 + i] = 1.0 - a
        for j in range(1, 6):  # hypothesis j's throttle channel
            C[row(1 + j, 0), i_lp + j] += a
            D[row(1 + j, 0), 6 + j] += 1.0 - a
        # [s+; eps] = M [s; u]: one sparse product (about 1 % of M is non-zero)
        # imported here, at design time, not through a lazy module: an instance made from a lazily loaded
        # scipy.sparse failed to pickle into the design cache in campaign workers ("not the same object")
        import scipy.sparse

        self._M = scipy.sparse.csr_array(np.block([[A, B], [C, D]]))
        self._n_state = S

    def reset(self, n=None):
        lead = () if n is None else (n,)
        self._s = np.zeros(lead + (self._n_state,))

    def flight(self, i):
        out = copy.copy(self)
        out._s = self._s[i].copy()
        return out

    def clear(self, flights=None) -> None:
        """Zero the filter states of ``flights`` (None: all; one bank without a batch axis: all)."""
        if flights is None or self._s.ndim == 1:
            self._s[...] = 0.0
        else:
            self._s[flights] = 0.0

    def step(self, r, parity_shift=None) -> np.ndarray:
        """``eps`` (..., 7, 6) for this sample's residuals ``r`` (..., 6).

        ``parity_shift`` (..., 6): the change of the unfiltered throttle parity
        estimate had each surface been moved by its residual
        (:meth:`~uav_fdi.diagnosis.throttle_parity.ThrottleParity.hypothesis_shift`).
        """
        r = np.asarray(r, float)
        shift = np.zeros_like(r) if parity_shift is None else np.broadcast_to(parity_shift, r.shape)
        v = np.concatenate([self._s, r, shift], axis=-1)
        y = self._M @ v if v.ndim == 1 else (self._M @ v.T).T
        self._s = y[..., :self._n_state]
        return y[..., self._n_state:].reshape(r.shape[:-1] + (7, 6))


class HypothesisLogic(FaultEvents):
    """Whitened single-fault hypothesis tests (see the module docstring).

    Parameters
    ----------
    bank : HypothesisBank
        The hypothesis residuals ``eps_h``.
    floors : array_like
        (7, 6, 6): the calm-air floor matrix ``F_h`` of each hypothesis (healthy, then each actuator), second
        moments of the window means in products of SI residual units (throttle fraction, rad).
    dt : float
        Sample period, s.
    window_s : float
        Time constant of the exponential window mean ``ebar_h``, s.
    detect_chi2 : float
        Detection threshold on the detection statistic (dimensionless, chi-squared).
    consistent_chi2 : float
        The likeliest hypothesis is isolated only while its ``J_h`` is below this (dimensionless).
    margin : float
        Every other hypothesis must be worse by this (twice the log-likelihood ratio, dimensionless); the
        hypotheses within it of the best are the candidates.
    isolate_hold_s : float
        How long one unique consistent hypothesis must hold to isolate, s.
    persist_s : float
        How long the detection statistic must stay above (or below) ``detect_chi2`` for the alarm to rise
        (or fall), s.
    rms_window_s : float
        Time constant of the running average of the window means' second moments ``S_h``, s.
    rms_delay_s : float
        Delay of the window means that feed ``S_h``, s.
    arm_after_s : float
        The logic raises no alarm before this time, s.
    beta : float
        Relative model error of the predicted shifts (dimensionless; adds ``beta^2 diag(p_h^2)``).
    update_every : int
        The second moments and the weights are updated every this many samples.
    names : sequence of str
        The actuators' names, input order.
    detector : {"glr", "chi2"}
        The detection statistic: ``"glr"``, the largest share of ``J_0`` one actuator's hypothesis explains
        (``max_h J_0 - J_h``); ``"chi2"``, ``J_0`` itself.
    prior : array_like, optional
        (7, 6, 6): the turbulence prior the learned second moments start from, same units as ``floors``;
        None (default): none.
    prior_weight : float
        The prior's initial weight, as a fraction of a full learning window (dimensionless; ignored without
        ``prior``).
    """

    _ROWS = ("_ebar", "_ms", "_w", "_W", "_sig0", "_alarm", "_above", "_below", "_cand_count", "_cand",
             "_isolated_index", "_detected", "_J", "_mu", "_cands_mask", "_pred", "_D")
    _LISTS = ("_detection_time_s", "_first_flag", "_isolated", "_isolation_time_s", "_signature", "_flag_times",
              "_past_events")
    _STATS = ("_ms", "_w", "_W", "_sig0")
    method = "hypothesis"
    uses_parity_shift = True

    def __init__(self, bank, floors, dt, *, window_s=defaults.HYPOTHESIS_WINDOW_S, detect_chi2=defaults.DETECT_CHI2,
                 consistent_chi2=defaults.CONSISTENT_CHI2, margin=defaults.HYPOTHESIS_MARGIN,
                 isolate_hold_s=defaults.HYPOTHESIS_ISOLATE_HOLD_S, persist_s=defaults.PERSIST_S,
                 rms_window_s=defaults.RMS_WINDOW_S, rms_delay_s=defaults.RMS_DELAY_S, arm_after_s=defaults.ARM_AFTER_S,
                 beta=defaults.HYPOTHESIS_BETA, update_every=5, names=ACTUATOR_NAMES, detector="glr", prior=None,
                 prior_weight=0.0):
        self.bank = bank
        self.floors = np.asarray(floors, float)  # (7, 6, 6)
        self.names = tuple(names)
        self.dt = float(dt)
        self._b = float(np.exp(-dt / window_s))
        self.window_s = float(window_s)
        self.detect_chi2 = float(detect_chi2)
        self.consistent_chi2 = float(consistent_chi2)
        self.margin = float(margin)
        self.n_on = max(1, int(round(persist_s / dt)))
        self.n_hold = max(1, int(round(isolate_hold_s / dt)))
        self.update_every = int(update_every)
        self._a = float(np.exp(-dt * update_every / rms_window_s))
        self.n_delay = max(1, int(round(rms_delay_s / (dt * update_every))))
        self.rms_delay_s = float(rms_delay_s)
        self.arm_after_s = float(arm_after_s)
        self.beta = float(beta)
        # the turbulence prior: the learned second moments start from it, with the weight of a fraction of a
        # full window, and it fades as the flight's own window means accumulate
        self.prior = None if prior is None else np.asarray(prior, float)
        self.prior_weight = float(prior_weight) if prior is not None else 0.0
        if detector not in ("glr", "chi2"):
            raise ValueError(f"detector must be 'glr' or 'chi2', got {detector!r}")
        self.detector = detector
        self.reset()

    # -- state -----------------------------------------------------------------------------------------
    def reset(self, n=None):
        self._single = n is None
        N = 1 if n is None else int(n)
        self._inhibit = None
        self.bank.reset(n=N)
        H = len(self.names) + 1
        self._ebar = np.zeros((N, H, 6))
        self._ms = np.zeros((N, H, 6, 6)) if self.prior is None else np.broadcast_to(
            self.prior_weight * self.prior, (N, H, 6, 6)).copy()
        self._hist = np.zeros((self.n_delay, N, H, 6))
        self._w = np.full(N, self.prior_weight)
        self._W = np.zeros((N, H, 6, 6))
        self._sig0 = np.zeros((N, 6))
        self._k = 0
        self._alarm = np.zeros(N, dtype=bool)
        self._above = np.zeros(N, dtype=int)
        self._below = np.zeros(N, dtype=int)
        self._cand = np.full(N, -1)
        self._cand_count = np.zeros(N, dtype=int)
        self._isolated_index = np.full(N, -1)
        self._detected = np.zeros(N, dtype=bool)
        self._J = np.zeros((N, H))
        self._mu = np.zeros((N, 6), dtype=int)
        self._cands_mask = np.zeros((N, H - 1), dtype=bool)
        self._pred = np.zeros((N, H, 6))
        self._D = np.zeros(N)
        self._lists_reset(N)
        self._update_weights(np.ones(N, dtype=bool), np.zeros((N, H, 6)))

    def _copy_extra(self, out, i: int) -> None:
        out.bank = self.bank.flight(i)
        out._hist = self._hist[:, i:i + 1].copy()

    def _rearm_extra(self, rows) -> None:
        self.bank.clear(rows)

    @property
    def statistic(self):
        """The detection statistic at the last sample: ``max_h (J_0 - J_h)`` ("glr") or ``J_0`` ("chi2")."""
        return float(self._D[0]) if self._single else self._D.copy()

    @property
    def sigma(self):
        """Per-channel equivalent thresholds ``sqrt(detect_chi2 Sigma_0,ii)`` (rad / throttle fraction)."""
        s = np.sqrt(self.detect_chi2) * self._sig0
        return s[0].copy() if self._single else s

    @property
    def misfit(self):
        """``J_h`` of every actuator hypothesis by name at the last sample (None before the alarm)."""
        def one(i):
            if not self._detected[i]:
                return None
            return {n: float(self._J[i, 1 + j]) for j, n in enumerate(self.names)}
        return one(0) if self._single else [one(i) for i in range(len(self._J))]

    # -- noise model -----------------------------------------------------------------------------------
    def _update_weights(self, rows, pred):
        """Inverse noise covariances (masked to each hypothesis' channels) for the flights ``rows``."""
        idx = np.flatnonzero(rows)
        if idx.size == 0:
            return
        w = np.maximum(self._w[idx], 1e-12)
        S = self.floors[None] + self._ms[idx] / w[:, None, None, None]
        # relative model error of the predicted shifts
        diag = np.arange(6)
        S[..., diag, diag] += (self.beta ** 2) * pred[idx] ** 2
        own = np.arange(S.shape[1] - 1)  # hypothesis 1 + j leaves channel j out
        S[:, 1 + own, own, :] = 0.0
        S[:, 1 + own, :, own] = 0.0
        S[:, 1 + own, own, own] = 1.0
        W = np.linalg.inv(S)
        W[:, 1 + own, own, own] = 0.0
        self._W[idx] = W
        self._sig0[idx] = np.sqrt(np.diagonal(S[:, 0], axis1=-2, axis2=-1))

    # -- step ------------------------------------------------------------------------------------------
    def step(self, t, r, parity_shift=None):
        """Update with the residuals ``r`` (6,) or (N, 6) (and the parity shifts, see :meth:`HypothesisBank.step`).

        Returns ``mu``.
        """
        N = self._ebar.shape[0]
        R = np.asarray(r, float).reshape(N, 6)
        DP = None if parity_shift is None else np.asarray(parity_shift, float).reshape(N, 6)
        eps = self.bank.step(R, DP)  # (N, 7, 6)
        b = self._b
        self._ebar = b * self._ebar + (1.0 - b) * eps
        self._pred = b * self._pred + (1.0 - b) * (eps - R[:, None, :])
        self._k += 1
        if self._k % self.update_every == 0:
            slot = (self._k // self.update_every) % self.n_delay
            old = self._hist[slot].copy()
            self._hist[slot] = self._ebar
            if self._k // self.update_every > self.n_delay:
                quiet = self._learning(t, ~self._alarm)
                if quiet.any():
                    a = self._a
                    q = np.flatnonzero(quiet)
                    self._ms[q] = a * self._ms[q] + (1.0 - a) * (old[q][..., :, None] * old[q][..., None, :])
                    self._w[q] = a * self._w[q] + (1.0 - a)
            self._update_weights(np.ones(N, dtype=bool), self._pred)
        J = np.sum((self._W @ self._ebar[..., None])[..., 0] * self._ebar, axis=-1)
        self._J = J
        # "glr": the largest share of J_0 that one actuator's hypothesis explains (a one-direction test per
        # hypothesis, more sensitive than the six-direction chi-squared J_0 itself)
        self._D = np.max(J[:, :1] - J[:, 1:], axis=1) if self.detector == "glr" else J[:, 0]
        if t < self.arm_after_s:
            return self.mu
        over = self._D > self.detect_chi2
        self._above = np.where(over, self._above + 1, 0)
        self._below = np.where(over, 0, self._below + 1)
        rise = ~self._alarm & (self._above >= self.n_on)
        fall = self._alarm & (self._below >= self.n_on)
        for i in np.flatnonzero(rise):
            # what the alarm names: the hypotheses within the margin of the likeliest (never one of a mirrored
            # pair alone when the other is as likely)
            Jh = self._J[i, 1:]
            name = "|".join(n for n, j in zip(self.names, Jh) if j <= Jh.min() + self.margin)
            self._flag_times[i].append((float(t), name))
            if not self._detected[i]:
                self._detected[i] = True
                self._detection_time_s[i] = float(t)
                self._first_flag[i] = name
        self._alarm = (self._alarm | rise) & ~fall
        z = np.abs(self._ebar[:, 0]) / np.maximum(self._sig0, 1e-12)
        self._mu = (self._alarm[:, None] & (z > math.sqrt(self.detect_chi2))).astype(int)
        pending = np.flatnonzero(self._alarm & (self._isolated_index < 0))
        if pending.size:
            self._decide(t, pending)
        idle = ~self._alarm & (self._isolated_index < 0)
        self._cand_count[idle] = 0
        self._cand[idle] = -1
        return self.mu

    def _decide(self, t, rows):
        Jh = self._J[rows, 1:]
        order = np.argsort(Jh, axis=1)
        best = order[:, 0]
        jb = Jh[np.arange(rows.size), best]
        js = Jh[np.arange(rows.size), order[:, 1]]
        self._cands_mask[rows] = Jh <= (jb + self.margin)[:, None]
        unique = (js - jb > self.margin) & (jb < self.consistent_chi2)
        cand = np.where(unique, best, -1)
        same = (cand >= 0) & (cand == self._cand[rows])
        self._cand_count[rows] = np.where(same, self._cand_count[rows] + 1, np.where(cand >= 0, 1, 0))
        self._cand[rows] = cand
        for a in np.flatnonzero((cand >= 0) & (self._cand_count[rows] >= self.n_hold) & self._allowed(rows)):
            i, j = rows[a], int(cand[a])
            self._isolated_index[i] = j
            self._isolated[i] = self.names[j]
            self._isolation_time_s[i] = float(t)
            self._signature[i] = self._mu[i].copy()
