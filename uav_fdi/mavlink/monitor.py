"""The online monitor: the diagnosis rebuilt from telemetry alone.

A diagnosis module on a real aircraft sees telemetry, not the plant.  The
monitor reads the stream of :mod:`uav_fdi.mavlink.telemetry` (live over UDP
or from a ``.tlog``), groups the messages into samples by their timestamps,
rebuilds the measurement ``y_k`` and the command ``u_bar_k`` of each sample,
and steps a :class:`~uav_fdi.diagnosis.monitor.Diagnosis` exactly as the
flight loop does: ``step(t_k, y_k, u_bar_{k-1})``.  Its observers are designed
on a committed linear model (``--trim FILE``) at the telemetry rate, with the
aircraft's committed diagnosis defaults.

Robustness (every event is counted in :attr:`TelemetryMonitor.warnings` and
reported on stderr, rate-limited per kind):

* bytes that fail the length or CRC check are skipped to the next valid
  frame (``malformed``, ``truncated``, ``unknown``); non-finite or absurd
  values are dropped (``invalid``);
* samples are keyed by ``round(t * rate)``; a message for a sample already
  processed is dropped (``late``), a second copy of one is dropped
  (``duplicate``), an older one within the reorder window of
  ``reorder_frames`` samples is used (``reordered``).  A sample is processed
  once it is complete, or once the stream is ``reorder_frames`` samples past it;
* a missing part (a sensor dropout, or a sample with no telemetry at all,
  ``gap``) is held from its last value for at most ``hold_s`` (``held``);
  beyond that the diagnosis is suspended (``suspended``, STATUSTEXT WARNING)
  and resumes when the data return: observers and logic re-initialised at the
  last command, the logic re-armed ``arm_after_s`` later (as at take-off).
  Detection and isolation found before stay latched;
* a timestamp more than ``max_jump_s`` from the stream's time is dropped
  (``time_jump``) unless three such messages agree within 1 s: then the
  stream restarted (a reboot, a new flight) and so does the diagnosis
  (``restart``).

Every message fed is accounted for: ``messages = messages_used +
messages_other`` plus the dropped kinds :data:`~uav_fdi.mavlink.warning_log.DROPPED_KINDS`.

Example
-------
>>> from uav_fdi.linear.linearize import load_linear_model
>>> from uav_fdi.control.autopilot import TRIM_DIR
>>> mon = TelemetryMonitor(load_linear_model(TRIM_DIR / "builtin_25mps_100m.json"), rate_hz=100.0,
...                        warnings=WarningLog(stream=None))
>>> mon.feed_tlog(b"not a tlog at all")
>>> mon.finish()["warnings"]
{'malformed': 1}
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from uav_fdi import defaults
from uav_fdi.mavlink.link import mavlink2
from uav_fdi.mavlink.telemetry import PARTS, TELEMETRY_COMPONENT, decode_part, measurement
from uav_fdi.mavlink.tlog import TlogStats, split_records
from uav_fdi.mavlink.warning_log import WarningLog

__all__ = ["TelemetryMonitor"]

_MAX_ABS = 1e6  # larger values (rad, m/s, m, command) are corrupt, not flight data


class TelemetryMonitor:
    """Diagnosis from a telemetry stream (see module docstring).

    Parameters
    ----------
    lm : LinearModel
        Design model (a committed ``trim/*.json``).
    config : DiagnosisConfig or None
        Default: the aircraft's committed ``fdi.toml``.
    rate_hz : float or None
        Telemetry rate (observers discretised at it); None: inferred from the
        first ATTITUDE timestamps.
    hold_s : float
        Longest a missing part is held before the diagnosis is suspended.
    reorder_frames : int
        Samples a sample waits for its late parts.
    max_jump_s : float
        Timestamps further than this from the stream's time are suspect.
    source_system, source_component : int
        Messages of other senders are ignored (system None: any).
    status : StatusStream or None
        Where the diagnosis status goes.
    warnings : WarningLog or None
        Default: print to stderr.
    diagnosis : Diagnosis or None
        A prebuilt diagnosis (its rate is the telemetry rate); it is reset here.
    keep_history : bool
        Keep ``t, u_hat, residual, mu`` of every processed sample in :attr:`history`.
    aircraft : str, Path or None
        The aircraft: a folder name under ``aircraft/`` or a folder path (a trim file's ``aircraft_folder``,
        ``monitor --aircraft``); its ``aircraft.toml`` must name ``lm.trim.aircraft``.  Default: the folder
        named ``lm.trim.aircraft`` under the aircraft root.
    uncalibrated : bool
        With no ``config``: run on the package's placeholder thresholds when the aircraft has no calibration
        (``monitor --uncalibrated``); without it such an aircraft is refused.  The result's ``calibrated`` and
        the status stream say so.
    """

    def __init__(self, lm=None, config=None, rate_hz=None, hold_s: float = defaults.TELEMETRY_HOLD_S,
                 reorder_frames: int = 5,
                 max_jump_s: float = 2.0, source_system=None, source_component: int = TELEMETRY_COMPONENT,
                 status=None, warnings: WarningLog | None = None, diagnosis=None, keep_history: bool = True,
                 aircraft=None, uncalibrated: bool = False):
        import dataclasses

        from uav_fdi.aircraft.params import load_aircraft
        from uav_fdi.diagnosis.config import load_fdi_defaults

        self.diag = diagnosis
        self.lm = lm if diagnosis is None else diagnosis.lm
        self.ac = load_aircraft(self.lm.trim.aircraft if aircraft is None else aircraft) if diagnosis is None else None
        if self.ac is not None and self.ac.name != self.lm.trim.aircraft:
            from uav_fdi.errors import UserInputError

            raise UserInputError(f"aircraft: {aircraft} is aircraft {self.ac.name!r}, but the design model was made "
                                 f"for {self.lm.trim.aircraft!r}; give the trim file of this aircraft "
                                 "(`uav-fdi trim --aircraft ... --out FILE`)")
        if diagnosis is not None:
            self.config = diagnosis.config
        elif config is not None:
            self.config = config
        else:  # the aircraft's own calibration, or the user's consent to placeholders
            from uav_fdi.diagnosis.config import require_calibration

            self.config = require_calibration(dataclasses.replace(load_fdi_defaults(self.ac.folder),
                                                                  uncalibrated=bool(uncalibrated)), self.ac.folder)
        if status is not None:
            status.uncalibrated = not self.config.calibrated
        if diagnosis is None and self.config.active_isolation:  # a telemetry monitor cannot excite the aircraft
            self.config = dataclasses.replace(self.config, active_isolation=False)
        # the accelerometer part is needed only when the throttle channel is the parity equation
        self.parts = PARTS if self.config.throttle_channel == "accelerometer" else \
            tuple(p for p in PARTS if p != "accel")
        self.hold_s = float(hold_s)
        self.reorder = int(reorder_frames)
        self.max_jump_s = float(max_jump_s)
        self.source_system = source_system
        self.source_component = int(source_component)
        self.status = status
        self.warnings = WarningLog() if warnings is None else warnings
        self.tlog_stats = TlogStats()
        self.rate_hz = None
        self._pending: list = []
        self._given_rate = rate_hz
        self.frames: dict[int, dict] = {}
        self.newest = self.next_k = self._last_timed_k = None
        self.last: dict = {}
        self._prev_cmd = None
        self._segment = None  # None: not started, "on": running, "off": suspended
        self._jump: list = []
        self._epoch_set = False
        self.t_now = None
        self.messages = self.used = self.other = 0
        self.frames_processed = self.frames_suspended = 0
        self.held_parts: Counter = Counter()
        self.suspensions: list = []
        self.detected_at_s = self.first_flag = self.isolated = self.isolated_at_s = None
        self.history = {"t": [], "u_hat": [], "residual": [], "mu": []} if keep_history else None
        if diagnosis is not None:
            self._set_rate(1.0 / diagnosis.dt)
        elif rate_hz is not None:
            self._set_rate(float(rate_hz))

    # ---- input --------------------------------------------------------------------------------
    def feed_tlog(self, data: bytes) -> None:
        """Feed ``.tlog`` bytes (8-byte big-endian microsecond stamp before each frame)."""
        self._feed_records(data, prefix=8, arrival_s=None)

    def feed_datagram(self, data: bytes, arrival_s: float | None = None) -> None:
        """Feed the bare MAVLink frames of one UDP datagram received at wall time ``arrival_s``."""
        self._feed_records(data, prefix=0, arrival_s=arrival_s)

    def _feed_records(self, data, prefix, arrival_s) -> None:
        st = self.tlog_stats
        before = (st.malformed, st.truncated, st.unknown, st.bytes_skipped)
        for ts, msg in split_records(data, st, prefix):
            self.feed(msg, arrival_s if ts is None else ts * 1e-6)
        d_mal, d_trunc, d_unk, d_bytes = (a - b for a, b in zip((st.malformed, st.truncated, st.unknown,
                                                                  st.bytes_skipped), before))
        if d_mal:
            self.warnings.warn("malformed", self.t_now, f"{d_mal} corrupted or malformed frame(s) skipped "
                                                        f"({d_bytes} bytes)", d_mal)
        if d_trunc:
            self.warnings.warn("truncated", self.t_now, "data ended inside a record (truncated file?)", d_trunc)
        if d_unk:
            self.warnings.warn("unknown", self.t_now, f"{d_unk} message(s) of an unknown id skipped", d_unk)

    def feed(self, msg, arrival_s: float | None = None) -> None:
        """Feed one decoded pymavlink message (``arrival_s``: its wall-clock or ``.tlog`` time)."""
        self.messages += 1
        if (self.source_system is not None and msg.get_srcSystem() != self.source_system) or \
                msg.get_srcComponent() != self.source_component:
            self.other += 1
            return
        dec = decode_part(msg)
        if dec is None:
            self.other += 1
            return
        part, t, values = dec
        if not (np.all(np.isfinite(values)) and np.all(np.abs(values) < _MAX_ABS)):
            self.warnings.warn("invalid", self.t_now, f"{msg.get_type()} with non-finite or implausible values dropped")
            return
        if self.rate_hz is None:
            self._pending.append((part, t, values, arrival_s))
            self._try_rate()
            return
        self._accept(part, t, values, arrival_s)

    def _try_rate(self, force: bool = False) -> None:
        ms = sorted({round(t * 1e3) for p, t, _, _ in self._pending if p == "attitude"})
        if len(ms) < 8 and len(self._pending) < 4000 and not force:
            return
        d = np.diff(ms)
        d = d[d > 0]
        rate = 1e3 / float(np.median(d)) if len(d) else math.nan
        if math.isfinite(rate) and abs(rate - round(rate)) < 0.02 * rate:
            rate = float(round(rate))
        if not 1.0 <= rate <= 1000.0:  # also NaN
            self.warnings.warn("rate", None, f"cannot infer the telemetry rate from {len(ms)} ATTITUDE "
                                             "timestamp(s); assuming 100 Hz (give --rate-hz)")
            rate = 100.0
        self._set_rate(rate)
        pending, self._pending = self._pending, []
        for item in pending:
            self._accept(*item)

    def _set_rate(self, rate: float) -> None:
        from uav_fdi.diagnosis.monitor import Diagnosis

        self.rate_hz = float(rate)
        if self.diag is None:
            self.diag = Diagnosis(self.lm, self.ac, self.rate_hz, self.config)
        self._jump_frames = self.max_jump_s * self.rate_hz

    def _accept(self, part, t, values, arrival_s) -> None:
        if t is None:
            if self._jump and self._jump[-1][1] is not None:  # follows a suspect timed message: goes with it
                self._jump_candidate(part, t, values, arrival_s, self._jump[-1][4])
                return
            if self._last_timed_k is None:
                self.warnings.warn("untimed", self.t_now, "VFR_HUD before any timed message dropped")
                return
            k = self._last_timed_k
        else:
            x = t * self.rate_hz
            k = int(round(x))
            if self.newest is not None and abs(k - self.newest) > self._jump_frames:
                self._jump_candidate(part, t, values, arrival_s, k)
                return
            if self._jump:
                self.warnings.warn("time_jump", self.t_now, f"{len(self._jump)} message(s) with timestamps far "
                                                            "from the stream's time dropped", len(self._jump))
                self._jump.clear()
            if abs(x - k) > 0.25:
                self.warnings.warn("off_grid", t, f"timestamp {t:.4f} s is off the {self.rate_hz:g} Hz grid")
            self._last_timed_k = k
            if arrival_s is not None and not self._epoch_set and self.status is not None:
                self._epoch_set = True
                if self.status.channel.tlog is not None:
                    self.status.channel.tlog.epoch_us = int(round((arrival_s - t) * 1e6))
        tk = k / self.rate_hz
        if self.next_k is not None and k < self.next_k:
            self.warnings.warn("late", tk, f"{part} for t={tk:.2f}s arrived after that sample was processed")
            return
        frame = self.frames.setdefault(k, {})
        if part in frame:
            self.warnings.warn("duplicate", tk, f"second {part} for t={tk:.2f}s dropped")
            return
        if t is not None and self.newest is not None and k < self.newest:
            self.warnings.warn("reordered", tk, f"{part} for t={tk:.2f}s arrived after newer samples")
        frame[part] = values
        self.used += 1
        if self.newest is None or k > self.newest:
            self.newest = k
        self._advance()

    def _jump_candidate(self, part, t, values, arrival_s, k) -> None:
        self._jump.append((part, t, values, arrival_s, k))
        if len(self._jump) > 16:
            self._jump.pop(0)
            self.warnings.warn("time_jump", self.t_now, "message with a timestamp far from the stream's time dropped")
        if t is None:
            return
        ks = [c[4] for c in self._jump]
        if len(ks) < 3 or max(ks) - min(ks) > self.rate_hz:
            return
        self.warnings.warn("restart", t, f"stream time jumped from {self.newest / self.rate_hz:.2f} s to "
                                           f"{t:.2f} s: diagnosis restarted")
        cands, self._jump = self._jump, []
        self._flush()
        self._end_suspension(self.t_now)
        self.frames, self.newest, self.next_k, self._last_timed_k = {}, None, None, None
        self.last, self._prev_cmd, self._segment = {}, None, None
        for c in sorted(cands, key=lambda c: c[4]):
            self._accept(*c[:4])

    # ---- samples ------------------------------------------------------------------------------
    def _advance(self) -> None:
        while self.frames:
            if self.next_k is None:
                kmin = min(self.frames)
                if self.newest - kmin < self.reorder:
                    return
                self.next_k = kmin
            k = self.next_k
            if len(self.frames.get(k, ())) == len(self.parts) or self.newest - k >= self.reorder:
                self._finalise(k)
            else:
                return

    def _flush(self) -> None:
        if self.frames and self.next_k is None:
            self.next_k = min(self.frames)
        while self.frames:
            self._finalise(self.next_k)

    def _finalise(self, k: int) -> None:
        frame = self.frames.pop(k, {})
        self.next_k = k + 1
        t = k / self.rate_hz
        self.t_now = t
        if not frame:
            self.warnings.warn("gap", t, f"no telemetry for the sample at t={t:.2f}s")
        vals, held, missing = {}, [], []
        for p in self.parts:
            if p in frame:
                vals[p] = frame[p]
                self.last[p] = (frame[p], t)
            elif p in self.last and t - self.last[p][1] <= self.hold_s + 1e-9:
                vals[p] = self.last[p][0]
                held.append(p)
            else:
                missing.append(p)
        if held and not missing:
            self.held_parts.update(held)
            self.warnings.warn("held", t, f"{', '.join(held)} missing, last value held")
        if missing:
            self._suspend(t, missing)
            return
        cmd = vals["command"]
        u_prev = self._prev_cmd
        if self._segment != "on":
            start = self.lm.u0 if (self._segment is None and k == 0) else (cmd if u_prev is None else u_prev)
            self.diag.reset(start)
            self.diag.logic.arm_after_s = t + self.config.arm_after_s
            if self._segment == "off":
                self._end_suspension(t)
                self.warnings.info(t, f"diagnosis resumed (armed again at t={t + self.config.arm_after_s:.2f}s)")
                if self.status is not None:
                    self.status.text(t, mavlink2.MAV_SEVERITY_NOTICE, f"FDI resumed t={t:.2f}s")
            self._segment, u_prev = "on", None
        u_hat, r, mu = self.diag.step(t, measurement(vals), u_prev,
                                      f_x=vals["accel"][0] if "accel" in vals else None)
        self._prev_cmd = cmd
        self.frames_processed += 1
        lg = self.diag.logic
        if self.detected_at_s is None and lg.detection_time_s is not None:
            self.detected_at_s, self.first_flag = lg.detection_time_s, lg.first_flag
        if self.isolated is None and lg.isolated is not None:
            self.isolated, self.isolated_at_s = lg.isolated, lg.isolation_time_s
        if self.history is not None:
            for key, v in (("t", t), ("u_hat", u_hat.copy()), ("residual", r.copy()), ("mu", mu.copy())):
                self.history[key].append(v)
        if self.status is not None:
            self.status.update(t, u_hat, r, mu, self.detected_at_s, self.isolated, self.isolated_at_s,
                               candidates=lg.candidates)

    def _suspend(self, t, missing) -> None:
        self.frames_suspended += 1
        if "command" in self.last:
            self._prev_cmd = self.last["command"][0]
        if self._segment != "off":
            self._segment = "off"
            self.suspensions.append([t, None])
            self.warnings.warn("suspended", t, f"no {', '.join(missing)} for more than {self.hold_s:g} s: "
                                               "diagnosis suspended")
            if self.status is not None:
                self.status.text(t, mavlink2.MAV_SEVERITY_WARNING,
                                 f"FDI suspended t={t:.2f}s: no {missing[0]}")
        if self.status is not None:
            self.status.update(t, None, None, None, self.detected_at_s, self.isolated, self.isolated_at_s,
                               suspended=True)

    def _end_suspension(self, t) -> None:
        if self.suspensions and self.suspensions[-1][1] is None:
            self.suspensions[-1][1] = t

    # ---- end ------------------------------------------------------------------------------------
    def finish(self) -> dict:
        """Process what is still buffered, close the status stream; returns :meth:`result`."""
        if self.rate_hz is None and self._pending:
            self._try_rate(force=True)
        if self._jump:
            self.warnings.warn("time_jump", self.t_now, f"{len(self._jump)} message(s) with timestamps far from "
                                                        "the stream's time dropped", len(self._jump))
            self._jump = []
        if self.rate_hz is not None:
            self._flush()
        if self.suspensions and self.suspensions[-1][1] is None:
            self.suspensions[-1][1] = self.t_now
        if self.status is not None:
            self.status.close()
        return self.result()

    def result(self) -> dict:
        """Counts, warnings and the diagnosis outcome (times in s, simulated)."""
        h = self.history
        out = {
            "rate_hz": self.rate_hz,
            "messages": self.messages,
            "messages_used": self.used,
            "messages_other": self.other,
            "frames_processed": self.frames_processed,
            "frames_suspended": self.frames_suspended,
            "first_t_s": h["t"][0] if h and h["t"] else None,
            "last_t_s": self.t_now,
            "warnings": dict(self.warnings.counts),
            "held_parts": dict(self.held_parts),
            "suspensions_s": [list(s) for s in self.suspensions],
            "calibrated": self.config.calibrated,
            "detected": self.detected_at_s is not None,
            "detection_time_s": self.detected_at_s,
            "first_flag": self.first_flag,
            "isolated": self.isolated,
            "isolation_time_s": self.isolated_at_s,
            "bytes_skipped": self.tlog_stats.bytes_skipped,
        }
        if self.status is not None:
            out["status"] = self.status.report()
        return out
