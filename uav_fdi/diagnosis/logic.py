"""Logic states, detection and isolation by matching the incidence table.

Per sample, for every actuator ``i``:

* the threshold is ``sigma_i = max(floor_i, kappa s_i)``: a fixed floor (the
  calm-air noise level, from calibration) or ``kappa`` times a running RMS
  ``s_i`` of the residual (exponential window ``rms_window_s``), whichever is
  larger.  Turbulence raises the residuals of every channel for as long as it
  lasts, so a fixed threshold must choose between false alarms in rough air
  and blindness in calm air; the running RMS follows the conditions.  The RMS
  is fed with the residuals of ``rms_delay_s`` ago and frozen while any logic
  state is raised, so a fault (even a slowly growing one) does not raise its
  own threshold; the logic arms only after ``arm_after_s`` (the RMS warms up);
* ``mu_i`` (the paper's eq. 13) rises when ``|r_i| > sigma_i`` has held for
  ``persist_s`` and falls when ``|r_i| <= sigma_i`` has held as long: a single
  sample over a 99.9th-percentile threshold happens about 0.1 times per
  second per channel at 100 Hz, a run of several almost never;
* the first raised ``mu`` is the detection (latched with its time);
* the mu vector is matched against the table's columns (don't-care entries
  ignored); one consistent column, held for ``isolate_hold_s``, isolates that
  actuator (latched with its time and the signature).  Several or none: the
  fault is "detected, not isolated".

With the DC signatures ``G`` of the observers (the derived table), each
candidate column is evaluated at the fault size the residuals show: for a
fault on ``j`` the own residual is ``r_j = G_jj Delta``, so ``Delta`` is known
and the column predicts ``|G_ij Delta|`` against each threshold (1 above twice
the threshold, 0 below half of it, don't care between).  A fixed table can
only be right for one fault size: the leak entries that tell a right-side
fault from a left-side one are a tenth of the fault, below threshold for a
3 deg fault and far above it for a 30 deg one.

When several columns remain consistent (mirrored surfaces whose separating
leak entries sit between the thresholds), the residual vector itself decides:
for each remaining candidate ``j`` the least-squares fault size ``Delta_j``
and the weighted misfit ``J_j = sum_i ((rbar_i - G_ij Delta_j) / w_i)^2`` are
computed from the residuals averaged since detection (``rbar``, exponential
window ``average_s``), with ``w_i`` the threshold over ``max(kappa_i, 5)`` (a
noise-level scale).  The best candidate wins when the next one's misfit is
larger by ``chi2_margin`` -- the signed entries carry the information that the
logic states' magnitudes lose.

Batches: ``reset(n=N)`` runs N flights with the same table, thresholds and
timing; :meth:`IsolationLogic.step` then takes residuals (N, 6) and every
state attribute (``mu``, ``sigma``, ``detection_time_s``, ``isolated``, ...)
holds one entry per flight.  The thresholds, persistence and table matching
are computed for all flights at once, the least-squares tie-break and the
latching of events flight by flight (they are rare); :meth:`IsolationLogic.flight`
gives one flight's logic as if it had run alone.

Example
-------
>>> import numpy as np
>>> logic = IsolationLogic(np.eye(2, dtype=int), sigma=[1.0, 1.0], dt=0.01, persist_s=0.03,
...                        isolate_hold_s=0.05, names=("a", "b"))
>>> for k in range(20):
...     _ = logic.step(k * 0.01, np.array([0.0, 2.0]))
>>> logic.isolated, round(logic.isolation_time_s, 2)
('b', 0.06)
"""

from __future__ import annotations

import warnings

import numpy as np

from uav_fdi import defaults
from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.batching import per_flight
from uav_fdi.diagnosis.events import FaultEvents
from uav_fdi.diagnosis.incidence import DONT_CARE
from uav_fdi.errors import ArgumentError

__all__ = ["IsolationLogic", "consistent_columns", "scaled_table"]


def scaled_table(G, r, sigma, hi=2.0, lo=0.5) -> np.ndarray:
    """Table whose column ``j`` predicts the logic states of a fault of the size ``r_j / G_jj``.

    ``r`` and ``sigma`` may carry a leading batch axis (one table per flight).

    Parameters
    ----------
    G : array_like (6, 6)
        The DC signatures.
    r : array_like (6,) or (N, 6)
        The residuals.
    sigma : array_like (6,) or (N, 6)
        The thresholds.
    hi, lo : float
        An entry is 1 above ``hi`` thresholds, 0 below ``lo``, don't care between.
    """
    G = np.asarray(G, float)
    delta = np.asarray(r, float) / np.diag(G)
    level = np.abs(G * delta[..., None, :]) / np.asarray(sigma, float)[..., :, None]
    table = np.full(level.shape, DONT_CARE, dtype=int)
    table[level > hi] = 1
    table[level < lo] = 0
    return table


def _consistent(table, mu) -> np.ndarray:
    """Mask of the columns whose determinate entries all equal ``mu`` (batch axes allowed)."""
    t = np.asarray(table)
    ok = (t == DONT_CARE) | (t == np.asarray(mu, int)[..., :, None])
    return ok.all(axis=-2)


def consistent_columns(table, mu) -> list[int]:
    """Columns of ``table`` whose determinate entries all equal ``mu``.

    Parameters
    ----------
    table : array_like (6, 6)
        The logic-state table.
    mu : array_like (6,)
        The logic states.
    """
    return [int(j) for j in np.flatnonzero(_consistent(table, mu))]


class IsolationLogic(FaultEvents):
    """Persistence, latching detection and table matching (see module docstring).

    Parameters
    ----------
    table : array_like (6, 6)
        The logic-state table (rows mu_i, columns faulty actuator; 1, 0 or DONT_CARE).
    sigma : array_like (6,)
        The thresholds' floors (SI).
    dt : float
        Sample time, s.
    persist_s : float
        How long ``|r_i| > sigma_i`` (or below) must hold before ``mu_i`` changes, s.
    isolate_hold_s : float
        How long one consistent column must hold to isolate, s.
    names : sequence of str
        The actuators' names.
    kappa : float or array_like (6,)
        Multiplier of the running RMS in each threshold (0: fixed thresholds).
    rms_window_s : float
        Time constant of the running RMS, s (the name of the same setting in ``fdi.toml`` and
        :class:`~uav_fdi.diagnosis.config.DiagnosisConfig`).
    arm_after_s : float
        The logic arms after this time, s.
    G : array_like (6, 6), optional
        The DC signatures; with them each column is evaluated at the fault size the residuals show.
    rms_delay_s : float
        Delay of the residuals that feed the running RMS, s.
    average_s : float
        Time constant of the residual average used by the least-squares tie-break, s.
    chi2_margin : float
        How much larger the next candidate's misfit must be for the best one to win.
    tau_s : float, optional
        Deprecated alias of ``rms_window_s`` (a :class:`DeprecationWarning`); giving both is an error.
    """

    _ROWS = ("_sigma", "_ms", "_w", "_r_avg", "_avg_w", "_mu", "_above", "_below", "_cand", "_cand_count",
             "_isolated_index", "_detected", "_cands_mask")
    _LISTS = ("_misfit", "_detection_time_s", "_first_flag", "_isolated", "_isolation_time_s", "_signature",
              "_flag_times", "_past_events")
    _STATS = ("_sigma", "_ms", "_w")
    method = "thresholds"

    sigma = per_flight("sigma", "current thresholds (6,)")
    misfit = per_flight("misfit", "least-squares misfits of the last tie-break, by actuator name")

    def __init__(self, table, sigma, dt, persist_s=defaults.PERSIST_S, isolate_hold_s=defaults.ISOLATE_HOLD_S,
                 names=ACTUATOR_NAMES, kappa=defaults.KAPPA, rms_window_s=defaults.RMS_WINDOW_S,
                 arm_after_s=defaults.ARM_AFTER_S, G=None, rms_delay_s=defaults.RMS_DELAY_S, average_s=0.2,
                 chi2_margin=9.0, *, tau_s=None):
        if tau_s is not None:
            if rms_window_s != defaults.RMS_WINDOW_S:
                raise ArgumentError("IsolationLogic: give rms_window_s, not both it and its old name tau_s")
            warnings.warn("IsolationLogic(tau_s=...) is deprecated: the setting is rms_window_s (as in fdi.toml "
                          "and DiagnosisConfig)", DeprecationWarning, stacklevel=2)
            rms_window_s = tau_s
        self.table = np.asarray(table, int)
        self.G = None if G is None else np.asarray(G, float)
        self.floor = np.asarray(sigma, float)
        self.names = tuple(names)
        self.n_on = max(1, int(round(persist_s / dt)))
        self.n_hold = max(1, int(round(isolate_hold_s / dt)))
        self.kappa = kappa
        self._a = float(np.exp(-dt / rms_window_s))
        self.arm_after_s = float(arm_after_s)
        self.n_delay = max(1, int(round(rms_delay_s / dt)))
        self.rms_delay_s = float(rms_delay_s)
        self._b = float(np.exp(-dt / average_s))
        self.chi2_margin = float(chi2_margin)
        self.reset()

    @property
    def kappa(self) -> np.ndarray:
        """Multiplier of the running RMS in each threshold (6,), a read-only array (assign ``kappa`` to change it);
        0 everywhere: fixed thresholds."""
        return self._kappa

    @kappa.setter
    def kappa(self, value) -> None:
        self._kappa = np.broadcast_to(np.asarray(value, float), self.floor.shape).copy()
        self._kappa.setflags(write=False)
        self._adaptive = bool(np.any(self._kappa > 0))

    def reset(self, n=None):
        """Initial state; ``n``: a batch of n flights."""
        self._single = n is None
        N = 1 if n is None else int(n)
        self._inhibit = None
        m = len(self.floor)
        self._sigma = np.tile(self.floor, (N, 1))
        self._ms = np.zeros((N, m))  # running mean square of the (delayed) residuals
        self._hist = np.zeros((self.n_delay, N, m))
        self._w = np.zeros(N)
        self._r_avg = np.zeros((N, m))
        self._avg_w = np.zeros(N)
        self._k = 0
        self._mu = np.zeros((N, m), dtype=int)
        self._above = np.zeros((N, m), dtype=int)
        self._below = np.zeros((N, m), dtype=int)
        self._cand = np.full(N, -1)  # candidate column, -1: none
        self._cand_count = np.zeros(N, dtype=int)
        self._isolated_index = np.full(N, -1)
        self._detected = np.zeros(N, dtype=bool)
        self._cands_mask = np.zeros((N, m), dtype=bool)  # consistent columns at the last match
        self._lists_reset(N)

    def step(self, t, r, parity_shift=None):
        """Update with the residual vector at time ``t`` ((N, 6) in a batch); returns mu (int array).

        ``parity_shift`` is not used (the argument keeps one logic interface).
        """
        R = np.asarray(r, float).reshape(self._mu.shape)
        if self._adaptive:
            self._update_statistics(t, R)
        if self._single:
            return self._step_one(t, R)
        if t < self.arm_after_s:
            return self.mu
        over = np.abs(R) > self._sigma
        self._above = np.where(over, self._above + 1, 0)
        self._below = np.where(over, 0, self._below + 1)
        rise = (self._mu == 0) & (self._above >= self.n_on)
        fall = (self._mu == 1) & (self._below >= self.n_on)
        if rise.any():
            for i, j in np.argwhere(rise):
                self._flag_times[i].append((float(t), self.names[j]))
            for i in np.flatnonzero(rise.any(axis=1) & ~self._detected):  # a first raised state is a rise
                self._detected[i] = True
                self._detection_time_s[i] = float(t)
                self._first_flag[i] = self.names[int(np.flatnonzero(rise[i])[0])]
        self._mu = np.where(rise, 1, np.where(fall, 0, self._mu))
        raised = self._mu.any(axis=1)
        if raised.any():
            pending = np.flatnonzero(raised & (self._isolated_index < 0))
            if pending.size:
                self._match(t, R, pending)
        return self.mu

    def _update_statistics(self, t, R) -> None:
        """The running RMS behind the adaptive thresholds: fed with the residuals of ``rms_delay_s`` ago, in the
        flights whose logic is quiet and whose statistics are not frozen."""
        slot = self._k % self.n_delay
        old = self._hist[slot].copy()
        self._hist[slot] = R
        self._k += 1
        if self._k <= self.n_delay:
            return
        if self._single:  # one flight: the same test on Python values
            frozen = self._frozen_until
            if self._mu.any() or (frozen is not None and t < frozen[0]):
                return
            quiet = None
        else:
            quiet = self._learning(t, ~self._mu.any(axis=1))
            if not quiet.any():
                return
            quiet = None if quiet.all() else quiet
        ms = self._a * self._ms + (1.0 - self._a) * old ** 2
        w = self._a * self._w + (1.0 - self._a)  # weight so far: unbiased early RMS
        sig = np.maximum(self.floor, self.kappa * np.sqrt(ms / w[:, None]))
        if quiet is None:  # every flight learns
            self._ms, self._w, self._sigma = ms, w, sig
        else:
            self._ms = np.where(quiet[:, None], ms, self._ms)
            self._w = np.where(quiet, w, self._w)
            self._sigma = np.where(quiet[:, None], sig, self._sigma)

    def _step_one(self, t, R):
        """:meth:`step` of one flight after the statistics: the same arithmetic, its flags and counters on Python
        values (numpy's masks and reductions on six entries cost more than the work)."""
        if t < self.arm_after_s:
            return self.mu
        over = (np.abs(R[0]) > self._sigma[0]).tolist()
        mu, n_on = self._mu[0].tolist(), self.n_on
        above = [a + 1 if o else 0 for a, o in zip(self._above[0].tolist(), over)]
        below = [0 if o else b + 1 for b, o in zip(self._below[0].tolist(), over)]
        self._above, self._below = np.array([above]), np.array([below])
        rise = [m == 0 and a >= n_on for m, a in zip(mu, above)]
        fall = [m == 1 and b >= n_on for m, b in zip(mu, below)]
        if any(rise):
            names = [self.names[j] for j, x in enumerate(rise) if x]
            self._flag_times[0].extend((float(t), n) for n in names)
            if not self._detected[0]:  # a first raised state is a rise
                self._detected[0] = True
                self._detection_time_s[0] = float(t)
                self._first_flag[0] = names[0]
        if any(rise) or any(fall):
            mu = [1 if x else 0 if f else m for m, x, f in zip(mu, rise, fall)]
            self._mu = np.array([mu])
        if any(mu) and self._isolated_index[0] < 0:
            self._match_one(t, R[0])
        return self.mu

    def _match_one(self, t, r):
        """:meth:`_match` of one flight (row 0, basic indexing): it runs at every sample from a detection to
        the isolation, and for the rest of the flight when the fault is never isolated."""
        b = self._b
        self._r_avg[0] = b * self._r_avg[0] + (1.0 - b) * r
        self._avg_w[0] = b * self._avg_w[0] + (1.0 - b)
        mu = self._mu[0]
        table = self.table if self.G is None else scaled_table(self.G, r, self._sigma[0])
        cols = _consistent(table, mu) & (mu == 1)
        n = int(cols.sum())
        cand = int(cols.argmax()) if n == 1 else -1
        if self.G is not None and n > 1:
            choice = self._least_squares_choice(0, [int(j) for j in np.flatnonzero(cols)])
            if len(choice) == 1:
                cand = choice[0]
                cols = np.arange(cols.shape[0]) == choice[0]
        self._cands_mask[0] = cols
        count = int(self._cand_count[0]) + 1 if 0 <= cand == self._cand[0] else (1 if cand >= 0 else 0)
        self._cand[0], self._cand_count[0] = cand, count
        if cand >= 0 and count >= self.n_hold and (self._inhibit is None or not self._inhibit[0]):
            self._isolated_index[0] = cand
            self._isolated[0] = self.names[cand]
            self._isolation_time_s[0] = float(t)
            self._signature[0] = self._mu[0].copy()

    def _match(self, t, R, rows):
        """Table matching, candidate persistence and isolation for the flights ``rows``."""
        b = self._b
        self._r_avg[rows] = b * self._r_avg[rows] + (1.0 - b) * R[rows]
        self._avg_w[rows] = b * self._avg_w[rows] + (1.0 - b)
        mu = self._mu[rows]
        table = self.table if self.G is None else scaled_table(self.G, R[rows], self._sigma[rows])
        cols = _consistent(table, mu) & (mu == 1)
        ncols = cols.sum(axis=1)
        cand = np.where(ncols == 1, cols.argmax(axis=1), -1)
        if self.G is not None:
            for a in np.flatnonzero(ncols > 1):
                choice = self._least_squares_choice(rows[a], [int(j) for j in np.flatnonzero(cols[a])])
                if len(choice) == 1:
                    cand[a] = choice[0]
                    cols[a] = np.arange(cols.shape[1]) == choice[0]
        self._cands_mask[rows] = cols
        same = (cand >= 0) & (cand == self._cand[rows])
        count = np.where(same, self._cand_count[rows] + 1, np.where(cand >= 0, 1, 0))
        self._cand[rows], self._cand_count[rows] = cand, count
        for a in np.flatnonzero((cand >= 0) & (count >= self.n_hold) & self._allowed(rows)):
            i, j = rows[a], int(cand[a])
            self._isolated_index[i] = j
            self._isolated[i] = self.names[j]
            self._isolation_time_s[i] = float(t)
            self._signature[i] = self._mu[i].copy()

    def _least_squares_choice(self, i, cols):
        rbar = self._r_avg[i] / self._avg_w[i]
        w = self._sigma[i] / np.maximum(self.kappa, 5.0)
        misfit = {}
        for j in cols:
            g = self.G[:, j] / w
            delta = float(g @ (rbar / w) / (g @ g))
            misfit[j] = float(np.sum(((rbar - self.G[:, j] * delta) / w) ** 2))
        order = sorted(misfit, key=misfit.get)
        self._misfit[i] = {self.names[j]: misfit[j] for j in order}
        if misfit[order[1]] - misfit[order[0]] > self.chi2_margin:
            return [order[0]]
        return cols
