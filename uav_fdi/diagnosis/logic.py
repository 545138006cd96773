"""Logic states, detection and isolation by matching the incidence table.

Per sample, for every actuator ``i``:

* the threshold is ``sigma_i = max(floor_i, kappa s_i)``: a fixed floor (the
  calm-air noise level, from calibration) or ``kappa`` times a running RMS
  ``s_i`` of the residual (exponential window ``tau_s``), whichever is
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

import numpy as np

from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.diagnosis.incidence import DONT_CARE

__all__ = ["IsolationLogic", "consistent_columns", "scaled_table"]


def scaled_table(G, r, sigma, hi=2.0, lo=0.5) -> np.ndarray:
    """Table whose column ``j`` predicts the logic states of a fault of the size ``r_j / G_jj``."""
    G = np.asarray(G, float)
    delta = np.asarray(r, float) / np.diag(G)
    level = np.abs(G * delta[None, :]) / np.asarray(sigma, float)[:, None]
    table = np.full(G.shape, DONT_CARE, dtype=int)
    table[level > hi] = 1
    table[level < lo] = 0
    return table


def consistent_columns(table, mu) -> list[int]:
    """Columns of ``table`` whose determinate entries all equal ``mu``."""
    t = np.asarray(table)
    ok = (t == DONT_CARE) | (t == np.asarray(mu, int)[:, None])
    return [j for j in range(t.shape[1]) if ok[:, j].all()]


class IsolationLogic:
    """Persistence, latching detection and table matching (see module docstring)."""

    def __init__(self, table, sigma, dt, persist_s=0.05, isolate_hold_s=0.25, names=ACTUATOR_NAMES,
                 kappa=0.0, tau_s=5.0, arm_after_s=0.0, G=None, rms_delay_s=2.0, average_s=0.2,
                 chi2_margin=9.0):
        self.table = np.asarray(table, int)
        self.G = None if G is None else np.asarray(G, float)
        self.floor = np.asarray(sigma, float)
        self.names = tuple(names)
        self.n_on = max(1, int(round(persist_s / dt)))
        self.n_hold = max(1, int(round(isolate_hold_s / dt)))
        self.kappa = np.broadcast_to(np.asarray(kappa, float), self.floor.shape).copy()
        self._a = float(np.exp(-dt / tau_s))
        self.arm_after_s = float(arm_after_s)
        self.n_delay = max(1, int(round(rms_delay_s / dt)))
        self._b = float(np.exp(-dt / average_s))
        self.chi2_margin = float(chi2_margin)
        self.reset()

    def reset(self):
        n = len(self.floor)
        self.sigma = self.floor.copy()
        self._ms = np.zeros(n)  # running mean square of the (delayed) residuals
        self._hist = np.zeros((self.n_delay, n))
        self._w = 0.0
        self._r_avg = np.zeros(n)
        self._avg_w = 0.0
        self.misfit = None
        self._k = 0
        self.mu = np.zeros(n, dtype=int)
        self._above = np.zeros(n, dtype=int)
        self._below = np.zeros(n, dtype=int)
        self.detection_time_s = None
        self.first_flag = None
        self.isolated = None
        self.isolation_time_s = None
        self.signature = None
        self._candidate = None
        self._candidate_count = 0
        self.flag_times = []  # (t, actuator name) each time a mu rises

    @property
    def detected(self) -> bool:
        return self.detection_time_s is not None

    def step(self, t, r):
        """Update with the residual vector at time ``t``; returns mu (int array)."""
        if np.any(self.kappa > 0):
            slot = self._k % self.n_delay
            old = self._hist[slot].copy()
            self._hist[slot] = r
            self._k += 1
            if self._k > self.n_delay and not self.mu.any():
                self._ms = self._a * self._ms + (1.0 - self._a) * old ** 2
                self._w = self._a * self._w + (1.0 - self._a)  # weight so far: unbiased early RMS
                self.sigma = np.maximum(self.floor, self.kappa * np.sqrt(self._ms / self._w))
        if t < self.arm_after_s:
            return self.mu
        over = np.abs(r) > self.sigma
        self._above = np.where(over, self._above + 1, 0)
        self._below = np.where(over, 0, self._below + 1)
        rise = (self.mu == 0) & (self._above >= self.n_on)
        fall = (self.mu == 1) & (self._below >= self.n_on)
        for i in np.flatnonzero(rise):
            self.flag_times.append((float(t), self.names[i]))
        self.mu = np.where(rise, 1, np.where(fall, 0, self.mu))
        if self.mu.any() and self.detection_time_s is None:
            self.detection_time_s = float(t)
            self.first_flag = self.names[int(np.flatnonzero(rise)[0])]
        if self.isolated is None and self.mu.any():
            self._r_avg = self._b * self._r_avg + (1.0 - self._b) * np.asarray(r, float)
            self._avg_w = self._b * self._avg_w + (1.0 - self._b)
            table = self.table if self.G is None else scaled_table(self.G, r, self.sigma)
            cols = [j for j in consistent_columns(table, self.mu) if self.mu[j]]
            if len(cols) > 1 and self.G is not None:
                cols = self._least_squares_choice(cols)
            cand = cols[0] if len(cols) == 1 else None
            if cand is not None and cand == self._candidate:
                self._candidate_count += 1
            else:
                self._candidate, self._candidate_count = cand, (1 if cand is not None else 0)
            if cand is not None and self._candidate_count >= self.n_hold:
                self.isolated = self.names[cand]
                self.isolation_time_s = float(t)
                self.signature = self.mu.copy()
        return self.mu

    def _least_squares_choice(self, cols):
        rbar = self._r_avg / self._avg_w
        w = self.sigma / np.maximum(self.kappa, 5.0)
        misfit = {}
        for j in cols:
            g = self.G[:, j] / w
            delta = float(g @ (rbar / w) / (g @ g))
            misfit[j] = float(np.sum(((rbar - self.G[:, j] * delta) / w) ** 2))
        order = sorted(misfit, key=misfit.get)
        self.misfit = {self.names[j]: misfit[j] for j in order}
        if misfit[order[1]] - misfit[order[0]] > self.chi2_margin:
            return [order[0]]
        return cols
