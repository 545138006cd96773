"""The monitor's warnings: every kind it counts, and a log that prints them rate-limited.

Example
-------
>>> log = WarningLog(stream=None)
>>> log.warn("late", 1.0, "message for a sample already processed")
>>> dict(log.counts)
{'late': 1}
"""

from __future__ import annotations

import sys
from collections import Counter

__all__ = ["WarningLog", "WARNING_KINDS", "DROPPED_KINDS"]

#: Every warning the monitor counts, with what it means.
WARNING_KINDS = {
    "malformed": "bytes skipped: a frame failed its length or CRC check",
    "truncated": "the data ended inside a record",
    "unknown": "message id not in the dialect (skipped)",
    "invalid": "non-finite or implausible value (message dropped)",
    "untimed": "VFR_HUD before any timed message (dropped)",
    "off_grid": "timestamp not on the telemetry rate's grid (used at the nearest sample)",
    "late": "message for a sample already processed (dropped)",
    "duplicate": "second copy of a message for one sample (dropped)",
    "reordered": "message older than the newest one, within the reorder window (used)",
    "time_jump": "timestamp far from the stream's time (message dropped)",
    "restart": "the stream's time jumped and stayed there (a reboot, a new flight): diagnosis restarted",
    "gap": "sample with no telemetry at all",
    "held": "sample with a missing part, last value held",
    "suspended": "diagnosis suspended: a part missing for longer than hold_s",
    "rate": "telemetry rate could not be inferred (100 Hz assumed)",
}
#: Warning kinds that count dropped messages (one each).
DROPPED_KINDS = ("invalid", "untimed", "late", "duplicate", "time_jump")
_STDERR = object()


class WarningLog:
    """Counts warnings by kind; prints the first of each kind, then at most one per ``interval_s`` of stream time.

    ``stream``: a text file, the default is ``sys.stderr`` at the time of printing; None counts without printing.

    Parameters
    ----------
    stream : file, optional
        Where the warnings are printed (see above).
    interval_s : float
        Least stream time between two prints of one kind, s.
    """

    def __init__(self, stream=_STDERR, interval_s: float = 5.0):
        self.stream = stream
        self.interval_s = float(interval_s)
        self.counts: Counter = Counter()
        self._last: dict = {}

    def warn(self, kind: str, t, text: str, n: int = 1) -> None:
        self.counts[kind] += n
        t = 0.0 if t is None else float(t)
        last = self._last.get(kind)
        if self.stream is None or (last is not None and 0.0 <= t - last < self.interval_s):
            return
        self._last[kind] = t
        total = self.counts[kind]
        self._print(f"monitor: warning: t={t:.2f}s: {text}" + (f" [{kind}: {total} so far]" if total > n else ""))

    def info(self, t, text: str) -> None:
        if self.stream is not None:
            self._print(f"monitor: t={0.0 if t is None else t:.2f}s: {text}")

    def _print(self, line: str) -> None:
        print(line, file=sys.stderr if self.stream is _STDERR else self.stream)
