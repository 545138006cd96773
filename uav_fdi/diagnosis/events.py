"""What every detection and isolation logic reports, one flight or a batch: the shared event attributes.

:class:`~uav_fdi.diagnosis.logic.IsolationLogic` (per-channel thresholds) and
:class:`~uav_fdi.diagnosis.hypothesis.HypothesisLogic` (hypothesis tests)
both keep their state with a leading batch axis and expose the same event
attributes (read by the flight metrics, the MAVLink status stream and the
monitor), among them ``candidates``, the ambiguity set, and the same
``step(t, r, parity_shift=None)``; :meth:`FaultEvents.flight` gives one flight of a batch as a
one-flight logic.  A subclass lists its per-flight arrays in ``_ROWS`` and
its per-flight Python values in ``_LISTS``.

Re-arming (after a fault-tolerant reconfiguration holds the isolated actuator
at a known position, :meth:`~uav_fdi.diagnosis.monitor.Diagnosis.hold`):
:meth:`FaultEvents.rearm` files the flight's detection and isolation under
``past_events`` and clears them, so that a second fault is detected and
isolated like a first.  The noise statistics the thresholds rest on (listed
in a subclass's ``_STATS``) are kept; :meth:`FaultEvents.freeze_statistics`
stops them learning from the residuals of the switch-over.

Example
-------
>>> import numpy as np
>>> from uav_fdi.diagnosis.logic import IsolationLogic
>>> logic = IsolationLogic(np.eye(6, dtype=int), np.ones(6), 0.01)
>>> logic.reset(n=2)
>>> logic.flight(1).isolated is None
True
"""

from __future__ import annotations

import copy

import numpy as np

from uav_fdi.batching import per_flight

__all__ = ["FaultEvents"]


class FaultEvents:
    """Base of the logics: the event attributes and the per-flight copy."""

    _ROWS: tuple = ()
    _LISTS: tuple = ()
    #: Rows of ``_ROWS`` that :meth:`rearm` keeps (the noise statistics); the others go back to their reset value.
    _STATS: tuple = ()
    #: Rows whose reset value is -1 (the others: 0 / False).
    _MINUS_ONE = ("_cand", "_isolated_index")
    #: Lists that grow over the whole flight (the others reset to None).
    _GROWING = ("_flag_times", "_past_events")
    _single = True
    #: The ``[diagnosis] method`` this logic implements.
    method: str = ""
    #: Whether :meth:`step` uses the throttle parity shifts (costly: the caller computes them only then).
    uses_parity_shift: bool = False

    mu = per_flight("mu", "logic states (6,) of int")
    detection_time_s = per_flight("detection_time_s", "time of the first alarm (None: none)")
    first_flag = per_flight("first_flag", "actuator (channel) that raised the first alarm")
    isolated = per_flight("isolated", "isolated actuator name (None: not isolated)")
    isolation_time_s = per_flight("isolation_time_s", "time of the isolation")
    signature = per_flight("signature", "logic states at the isolation")
    flag_times = per_flight("flag_times", "(t, actuator name) each time an alarm rose")
    isolated_index = per_flight("isolated_index", "index of the isolated actuator (-1: not isolated)")

    past_events = per_flight("past_events", "earlier detections and isolations, cleared by :meth:`rearm` (dicts)")

    _inhibit = None  # (N,) bool: no isolation is made where set (a sensor alarm stands)
    _frozen_until = None  # (N,) s: the noise statistics learn nothing before this time

    def inhibit(self, mask) -> None:
        """Make no isolation in the flights where ``mask`` is true (one bool, or (N,)), until called again."""
        n = len(self._isolated)
        self._inhibit = np.broadcast_to(np.asarray(mask, bool), (n,)).copy()

    def _allowed(self, rows):
        """Which of the flights ``rows`` may isolate now."""
        return np.ones(len(rows), dtype=bool) if self._inhibit is None else ~self._inhibit[rows]

    def _lists_reset(self, N: int) -> None:
        for k in self._LISTS:
            setattr(self, k, [[] for _ in range(N)] if k in self._GROWING else [None] * N)
        self._frozen_until = None

    def _learning(self, t: float, quiet):
        """``quiet`` (N,) restricted to the flights whose statistics are not frozen at ``t``."""
        return quiet if self._frozen_until is None else quiet & (t >= self._frozen_until)

    def _rows_of(self, flights):
        n = len(self._isolated)
        return np.arange(n) if flights is None else np.atleast_1d(np.asarray(flights, dtype=np.intp))

    def freeze_statistics(self, until_s: float, flights=None) -> None:
        """The noise statistics of ``flights`` (None: all) learn nothing before ``until_s``."""
        if self._frozen_until is None:
            self._frozen_until = np.full(len(self._isolated), -np.inf)
        self._frozen_until[self._rows_of(flights)] = float(until_s)

    def event_of(self, i: int = 0) -> dict:
        """Flight ``i``'s current detection and isolation as ``past_events`` files them (times None: none)."""
        sig = self._signature[i]
        return {"detection_time_s": self._detection_time_s[i], "first_flag": self._first_flag[i],
                "isolated": self._isolated[i], "isolation_time_s": self._isolation_time_s[i],
                "signature": None if sig is None else [int(v) for v in sig]}

    def rearm(self, flights=None) -> None:
        """File each flight's detection and isolation under ``past_events`` and clear them (see module docstring)."""
        rows = self._rows_of(flights)
        for i in rows:
            if self._detection_time_s[i] is not None:
                self._past_events[i].append(self.event_of(i))
        for k in self._ROWS:
            if k not in self._STATS:
                getattr(self, k)[rows] = -1 if k in self._MINUS_ONE else 0
        for k in self._LISTS:
            if k not in self._GROWING:
                lst = getattr(self, k)
                for i in rows:
                    lst[i] = None
        self._rearm_extra(rows)

    def alarm_mask(self) -> np.ndarray:
        """(N,) bool: the flights whose alarm stands now (the hypothesis tests' alarm, or any raised logic state)."""
        alarm = getattr(self, "_alarm", None)
        return np.asarray(alarm, bool) if alarm is not None else np.asarray(self._mu, int).reshape(
            len(self._isolated), -1).any(axis=1)

    def assign_detection(self, i: int, t: float, name: str) -> None:
        """Record a detection in flight ``i`` at ``t`` on outside evidence (an active probe's verdict); ``name``: what
        the detection names (e.g. the probed set)."""
        self._detected[i] = True
        self._detection_time_s[i] = float(t)
        self._first_flag[i] = name
        self._flag_times[i].append((float(t), name))
        if hasattr(self, "_alarm"):
            self._alarm[i] = True

    def assign_isolation(self, i: int, j: int, t: float) -> None:
        """Isolate actuator ``j`` in flight ``i`` at ``t`` on outside evidence (an active probe's verdict)."""
        self._isolated_index[i] = int(j)
        self._isolated[i] = self.names[int(j)]
        self._isolation_time_s[i] = float(t)
        self._signature[i] = np.asarray(self._mu[i]).copy()

    def retract(self, i: int, t: float, relearn_after_s: float = 0.0) -> None:
        """Withdraw flight ``i``'s alarm at ``t`` (an active probe found every candidate healthy).

        The detection is filed under ``past_events`` with ``retracted_at_s`` and the logic re-arms at once; its noise
        statistics learn nothing for ``relearn_after_s`` (what they would learn next is the probe's own window).
        """
        self.rearm([i])
        if self._past_events[i]:
            self._past_events[i][-1]["retracted_at_s"] = float(t)
        if relearn_after_s > 0.0:
            self.freeze_statistics(float(t) + float(relearn_after_s), None if self._single else [i])

    def carry_history(self, past_events, flag_times) -> None:
        """A one-flight logic that replaces another (a redesign) takes over its events and alarm times."""
        self._past_events[0] = list(past_events)
        self._flag_times[0] = list(flag_times)

    def _rearm_extra(self, rows) -> None:
        """Clear the subclass's state outside ``_ROWS`` for ``rows`` (e.g. filter states)."""

    @property
    def candidates(self):
        """The actuators still in the running: ``[isolated]``, the ambiguity set while detected, or []."""
        if self._single:
            return list(self._candidates_of(0))
        return [list(self._candidates_of(i)) for i in range(len(self._isolated))]

    def _candidates_of(self, i: int) -> tuple:
        iso = self._isolated[i]
        return (iso,) if iso is not None else tuple(n for j, n in enumerate(self.names) if self._cands_mask[i, j])

    def events_of(self, i: int = 0) -> tuple:
        """Flight ``i``'s ``(detection_time_s, isolated, isolation_time_s, candidates)`` (a batch or one flight)."""
        return self._detection_time_s[i], self._isolated[i], self._isolation_time_s[i], self._candidates_of(i)

    @property
    def detected(self):
        return bool(self._detected[0]) if self._single else self._detected.copy()

    def _copy_extra(self, out, i: int) -> None:
        """Copy flight ``i``'s state that is not in ``_ROWS`` / ``_LISTS`` into ``out`` (subclasses)."""
        out._hist = self._hist[:, i:i + 1].copy()

    def flight(self, i: int):
        """Flight ``i`` of a batch as a one-flight logic (its state copied)."""
        out = copy.copy(self)
        out._single = True
        for k in self._ROWS:
            setattr(out, k, getattr(self, k)[i:i + 1].copy())
        for k in self._LISTS:
            setattr(out, k, [copy.deepcopy(getattr(self, k)[i])])
        if self._inhibit is not None:
            out._inhibit = self._inhibit[i:i + 1].copy()
        if self._frozen_until is not None:
            out._frozen_until = self._frozen_until[i:i + 1].copy()
        self._copy_extra(out, i)
        return out
