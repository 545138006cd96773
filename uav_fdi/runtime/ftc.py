"""Fault-tolerant flight: reconfigure the autopilot after an isolation, never on a guess.

The scenario contract::

    [ftc]
    reconfigure = true          # default false: the healthy autopilot flies on
    ambiguity_hold_s = 1.0      # an ambiguity set held this long enters the conservative mode
    conservative_bank_deg = 10  # the conservative mode's bank limit
    conservative_height_m = 5   # ... and height band about the height held
    blend_s = 1.0               # bumpless transfer's time constant
    estimate_settle_s = 1.0     # the reconfiguration waits this long after the isolation ...
    estimate_window_s = 0.5     # ... and takes the mean estimate over this last window

Per step (after the diagnosis, before the autopilot), :class:`FaultTolerance`
reads the actuator logic's events:

* an **isolation** of one actuator: ``estimate_settle_s`` later (the corrected
  observer's estimate is still moving at the isolation), its position is the
  mean of the UIDFOs' estimate over the last ``estimate_window_s`` (never the
  true position);
  :func:`~uav_fdi.control.reconfigure.plan_reconfiguration` re-trims the
  built-in model (the design model, on the aircraft's aerodynamic data) with it
  held there and designs the law; the autopilot switches to it bumplessly
  (mode ``"reconfigured"``, or ``"glide"`` after a throttle loss).  No trim: the
  mode is ``"conservative"`` and the reason is reported.
* an **ambiguity set** (two or more candidates, e.g. the two aileron halves)
  held for ``ambiguity_hold_s`` (the clock waits while an active-isolation probe
  runs, :mod:`uav_fdi.diagnosis.active`): mode ``"conservative"``: wings level, the
  height held, later bank and height commands clamped.  A later isolation still
  reconfigures.
* a sensor isolation (``sensor:<name>``): no action; the actuator logic is held
  while a sensor alarm stands, so no reconfiguration follows it.

At the reconfiguration the diagnosis is redesigned about the fault trim, on
the flight's own back-end, with the failed actuator a known input at the same
held position (:meth:`~uav_fdi.diagnosis.monitor.Diagnosis.hold`); it arms
again after ``arm_after_s`` of ``fdi.toml``.  A **second fault** then detected is
reported (``ftc_events``, ``second_fault``):

* another surface isolated (the first failure a surface too): the aircraft is
  re-trimmed with both held and flown by a law on the four surfaces left, as
  after the first (mode ``"reconfigured"``; ``second_fault.reconfigured_at_s``).
  Nothing trims: ``"conservative"``;
* the held actuator isolated again (it moved), a failure with the throttle
  among the two, a third failure, or a second ambiguity held
  ``ambiguity_hold_s``: the conservative mode (the law flies on, the wings
  held level and the references limited).

Example
-------
>>> parse_ftc_table({"reconfigure": True}, "[ftc]").reconfigure
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.errors import DesignError, TrimError, UserInputError
from uav_fdi.validation import known_keys, number

__all__ = ["FtcSettings", "parse_ftc_table", "FaultTolerance", "FTC_MODES", "post_fault_tracking", "SETTLE_AFTER_S",
           "reconfiguration_success", "SUCCESS_LIMITS"]

#: The modes ``fly --json`` reports in ``ftc_mode``.
FTC_MODES = ("nominal", "reconfigured", "conservative", "glide")
#: Below this authority margin of the fault trim (``ReconfigurationPlan.margin``) the reconfigured flight keeps the
#: conservative mode's reference limits.
MIN_MARGIN = 0.25
#: ``post_fault_tracking`` starts this long after the isolation (or the onset).
SETTLE_AFTER_S = 5.0


@dataclass(frozen=True)
class FtcSettings:
    """The ``[ftc]`` table (SI inside: radians, metres, seconds).

    Attributes
    ----------
    reconfigure : bool
        Reconfigure the autopilot after an isolation (default False: the
        healthy autopilot flies on).
    ambiguity_hold_s : float
        How long an ambiguity set must stand before the conservative mode,
        s (default 1.0).
    conservative_bank_rad : float
        The conservative mode's bank limit, rad (default 10 deg; the file
        gives ``conservative_bank_deg``).
    conservative_height_m : float
        Half-width of the conservative mode's height band about the height
        held, m (default 5.0).
    blend_s : float
        Time constant of the bumpless transfer to the reconfigured law, s
        (default 1.0).
    estimate_window_s : float
        The held position is the mean estimate over this last window, s
        (default 0.5).
    estimate_settle_s : float
        How long after the isolation the reconfiguration waits, s (default
        1.0).
    """

    reconfigure: bool = False
    ambiguity_hold_s: float = 1.0
    conservative_bank_rad: float = math.radians(10.0)
    conservative_height_m: float = 5.0
    blend_s: float = 1.0
    estimate_window_s: float = 0.5
    estimate_settle_s: float = 1.0


_KEYS = ("reconfigure", "ambiguity_hold_s", "conservative_bank_deg", "conservative_height_m", "blend_s",
         "estimate_window_s", "estimate_settle_s")


def parse_ftc_table(value, where: str = "[ftc]") -> FtcSettings:
    """Validate a scenario's ``[ftc]`` table.

    Parameters
    ----------
    value : dict
        The table as read, in user units (``conservative_bank_deg`` in deg,
        the rest in s and m; see the module docstring).  Absent keys take the
        :class:`FtcSettings` defaults.
    where : str, optional
        The table's name in messages (default ``"[ftc]"``; the brackets are
        dropped).

    Returns
    -------
    FtcSettings
        The settings, SI.
    """
    field = where.strip("[]")
    if not isinstance(value, dict):
        raise UserInputError(f"{field}: expected a table, e.g. [ftc] reconfigure = true")
    known_keys(value, _KEYS, field)
    rec = value.get("reconfigure", False)
    if not isinstance(rec, bool):
        raise UserInputError(f"{field}.reconfigure: expected true or false, got {rec!r}")
    kw = {"reconfigure": rec}
    for key, lo, hi, unit in (("ambiguity_hold_s", 0.0, 60.0, "s"), ("conservative_height_m", 0.0, 100.0, "m"),
                              ("blend_s", 0.0, 30.0, "s"), ("estimate_window_s", 0.0, 10.0, "s"),
                              ("estimate_settle_s", 0.0, 30.0, "s")):
        if key in value:
            kw[key] = number(value[key], f"{field}.{key}", lo=lo, hi=hi, unit=unit)
    if "conservative_bank_deg" in value:
        kw["conservative_bank_rad"] = math.radians(number(value["conservative_bank_deg"],
                                                          f"{field}.conservative_bank_deg", lo=0.0, hi=45.0,
                                                          unit="deg"))
    return FtcSettings(**kw)


class FaultTolerance:
    """The supervisor of one flight: watches the diagnosis, decides the mode, reconfigures the autopilot.

    Parameters
    ----------
    settings : FtcSettings
    design_backend
        The model re-trimmed and linearised at a reconfiguration (the built-in
        back-end of the flight's aircraft).
    altitude_m : float
        Altitude of the re-trim.
    dt : float
        Loop period, s.
    diagnosis_model : callable, optional
        ``TrimPoint -> LinearModel`` of the flight's own back-end: the diagnosis is
        redesigned about the fault trim on it.  None: the diagnosis keeps its design
        and re-arms.
    """

    def __init__(self, settings: FtcSettings, design_backend, altitude_m: float, dt: float, diagnosis_model=None):
        self.settings = settings
        self.backend = design_backend
        self.diagnosis_model = diagnosis_model
        self.altitude_m = float(altitude_m)
        self.dt = float(dt)
        self.mode = "nominal"
        self.reconfigured_at_s = None
        self.conservative_at_s = None
        self.plan = None
        self.reason = None
        self.events = []
        n = max(1, int(round(settings.estimate_window_s / dt)))
        self._u_hat = np.full((n, 6), np.nan)
        self._k = 0
        self._ambiguous_since = None
        self._gave_up = False  # an isolation that could not be reconfigured is not retried
        self.limited = None  # why the reconfigured flight keeps reference limits, or None
        self.second_fault = None  # what the re-armed diagnosis found after the reconfiguration
        self.held = {}  # index -> held position of the actuators the flown law holds

    def step(self, t: float, diagnosis, u_hat, autopilot) -> None:
        """One step: after ``diagnosis.step`` (whose estimate is ``u_hat``), before ``autopilot.update``."""
        if u_hat is not None:
            self._u_hat[self._k % len(self._u_hat)] = u_hat
            self._k += 1
        if diagnosis is None or self._gave_up:
            return
        det, iso, iso_t, cands = diagnosis.logic.events_of(0)
        if self.held:
            armed = diagnosis.rearmed_at_s[0]  # before it, the logic's events are still the last fault's
            if det is not None and armed and t >= armed[-1] - 1e-9:
                self._after_reconfiguration(t, det, iso, iso_t, cands, autopilot, diagnosis)
            return
        if iso in ACTUATOR_NAMES:
            if t - iso_t >= self.settings.estimate_settle_s - 1e-9:
                self._reconfigure(t, ACTUATOR_NAMES.index(iso), autopilot, diagnosis)
            return
        if getattr(diagnosis, "probing", False):  # an active-isolation probe is asking: wait for its verdict
            self._ambiguous_since = None
            return
        if self._ambiguity_held(t, det, cands) and self.mode == "nominal":
            self._conservative(t, autopilot, f"ambiguity {{{', '.join(cands)}}}")

    def _ambiguity_held(self, t, det, cands) -> bool:
        """Whether an ambiguity set has stood ``ambiguity_hold_s`` (the clock restarts when it goes)."""
        if det is None or len(cands) < 2:
            self._ambiguous_since = None
            return False
        if self._ambiguous_since is None:
            self._ambiguous_since = t
        return t - self._ambiguous_since >= self.settings.ambiguity_hold_s - 1e-9

    def _estimate(self, j: int) -> float:
        v = self._u_hat[: min(self._k, len(self._u_hat)), j]
        v = v[np.isfinite(v)]
        lo, hi = self.backend.ac.u_min[j], self.backend.ac.u_max[j]
        return float(np.clip(v.mean(), lo, hi)) if v.size else float("nan")

    def _after_reconfiguration(self, t, det, iso, iso_t, cands, autopilot, diagnosis) -> None:
        """The re-armed diagnosis after a reconfiguration (see the module docstring)."""
        if iso is None:
            if self._ambiguity_held(t, det, cands) and self.second_fault is None:
                self.second_fault = {"t_s": float(t), "detection_time_s": float(det), "isolated": None,
                                     "candidates": list(cands)}
                self._conservative(t, autopilot, f"second fault after the reconfiguration: ambiguity "
                                                 f"{{{', '.join(cands)}}}")
            return
        j = ACTUATOR_NAMES.index(iso)
        if self.second_fault is None or self.second_fault["isolated"] != iso:
            self.second_fault = {"t_s": float(t), "detection_time_s": float(det), "isolated": iso,
                                 "candidates": list(cands)}
        why = None
        if j in self.held:
            why = f"{iso} isolated again (the held actuator moved)"
        elif len(self.held) >= 2:
            why = f"{iso} isolated with {len(self.held)} actuators held already"
        elif j == 0 or 0 in self.held:
            why = f"{iso} isolated; no reconfiguration for two failures with the throttle among them"
        if why is not None:
            self._conservative(t, autopilot, f"second fault after the reconfiguration: {why}")
            self._gave_up = True
        elif t - iso_t >= self.settings.estimate_settle_s - 1e-9:
            if self._reconfigure(t, j, autopilot, diagnosis):
                self.second_fault["reconfigured_at_s"] = float(t)

    def _reconfigure(self, t, j, autopilot, diagnosis=None) -> bool:
        """Re-trim with actuator ``j`` held (and those held already) and fly the new law; False if nothing trims."""
        from uav_fdi.control.reconfigure import plan_reconfiguration

        pos = self._estimate(j)
        V = float(autopilot.reference[0])
        try:
            if not math.isfinite(pos):
                raise TrimError(f"no estimate of {ACTUATOR_NAMES[j]}'s position")
            plan = plan_reconfiguration(self.backend, j, pos, V, self.altitude_m, held=self.held)
        except (TrimError, DesignError) as e:
            self.reason = f"{ACTUATOR_NAMES[j]} isolated but not reconfigured: {e}"
            if self.mode != "conservative":
                self._conservative(t, autopilot, self.reason)
            self._gave_up = True
            return False
        autopilot.reconfigure(plan.law, blend_s=self.settings.blend_s)
        self.held[j] = pos
        if diagnosis is not None:
            lm = None if self.diagnosis_model is None else self.diagnosis_model(plan.trim)
            diagnosis.hold(j, pos, t, lm=lm)
        self.limited = None
        if plan.margin < MIN_MARGIN:  # the trim leaves no authority to manoeuvre: hold the wings level
            self._hold_level(autopilot)
            self.limited = (f"the trim leaves {100 * plan.margin:.0f} % of the travel of its most used surface: "
                            f"bank and height commands limited")
        self.plan, self.mode = plan, plan.mode
        if self.reconfigured_at_s is None:
            self.reconfigured_at_s = float(t)
        event = {"t_s": float(t), "mode": plan.mode, "actuator": ACTUATOR_NAMES[j], "estimated_position": pos,
                 "held": [ACTUATOR_NAMES[i] for i in plan.law.failed]}
        if diagnosis is not None:
            event["diagnosis"] = "redesigned" if getattr(diagnosis, "redesigned_at_s", None) == t else "re-armed"
            event["diagnosis_armed_at_s"] = diagnosis.rearmed_at_s[0][-1] if diagnosis.rearmed_at_s[0] else None
            event["diagnosis_method"] = diagnosis.logic.method
        self.events.append(event)
        return True

    def _hold_level(self, autopilot) -> None:
        """Wings level, the height held, and the conservative mode's limits on later commands."""
        s = self.settings
        h = float(autopilot.reference[1])
        autopilot.set_reference(altitude_m=h, bank_rad=0.0)
        autopilot.limit_references(s.conservative_bank_rad, h - s.conservative_height_m, h + s.conservative_height_m)

    def _conservative(self, t, autopilot, reason) -> None:
        self._hold_level(autopilot)
        self.mode, self.conservative_at_s = "conservative", float(t)
        self.events.append({"t_s": float(t), "mode": "conservative", "reason": reason})

    def report(self) -> dict:
        """The summary's FTC entries (``post_fault_tracking`` is added by the caller from the record)."""
        out = {"ftc_mode": self.mode, "reconfigured_at_s": self.reconfigured_at_s,
               "conservative_at_s": self.conservative_at_s, "ftc_events": self.events}
        if self.plan is not None:
            out["reconfiguration"] = self.plan.to_dict()
        if self.reason:
            out["ftc_reason"] = self.reason
        out["ftc_limited"] = self.limited
        out["second_fault"] = self.second_fault
        return out


#: The bank error counts from this long after each bank command (the bank loop's settling).
BANK_SETTLE_S = 5.0


def post_fault_tracking(t, x_true, reference, start_s, bank_command_times=(), bank_offset_rad=0.0,
                        track_height=True) -> dict:
    """Tracking from ``start_s`` to the end: airspeed RMS (m/s), height and bank max abs errors (m, deg).

    Errors are against the autopilot's prefiltered references.  The bank error
    counts only :data:`BANK_SETTLE_S` after each of ``bank_command_times``
    (after settling), about the reference plus ``bank_offset_rad`` (the
    reconfigured trim's bank: a stuck rudder is flown straight with a wing
    down).  ``track_height`` False (a glide): no height error (None).

    Parameters
    ----------
    t : array_like (n,)
        The flight's times, s.
    x_true : array_like (n, 9)
        The true states X (SI: rad, m/s, rad/s, m with Z positive down).
    reference : array_like (n, 3)
        The prefiltered references per step: airspeed (m/s), height (m, up),
        bank (rad).
    start_s : float or None
        Where the tracking starts, s (e.g. the isolation plus
        :data:`SETTLE_AFTER_S`); None: nothing is tracked (all None).
    bank_command_times : sequence of float, optional
        The times of the bank commands, s; default none.
    bank_offset_rad : float, optional
        The trim's bank the bank error is taken about, rad (default 0.0).
    track_height : bool, optional
        Report the height error (default True); False for a glide.

    Returns
    -------
    dict
        ``from_s``, ``airspeed_rms_mps``, ``altitude_max_abs_m`` and
        ``bank_max_abs_deg`` (None where nothing counts).
    """
    t = np.asarray(t)
    ok = t >= (np.inf if start_s is None else start_s - 1e-9)
    if not ok.any():
        return {"from_s": start_s, "airspeed_rms_mps": None, "altitude_max_abs_m": None, "bank_max_abs_deg": None}
    settled = ok.copy()
    for tc in bank_command_times:
        settled &= ~((t >= tc - 1e-9) & (t < tc + BANK_SETTLE_S - 1e-9))
    x, r = np.asarray(x_true), np.asarray(reference)
    bank = np.abs(x[settled, 0] - r[settled, 2] - bank_offset_rad)
    return {"from_s": float(start_s),
            "airspeed_rms_mps": float(np.sqrt(np.mean((x[ok, 2] - r[ok, 0]) ** 2))),
            "altitude_max_abs_m": float(np.max(np.abs(-x[ok, 8] - r[ok, 1]))) if track_height else None,
            "bank_max_abs_deg": float(np.degrees(bank.max())) if bank.size else None}


#: The criteria of a successful reconfiguration: height error (m), airspeed RMS (m/s), bank error (deg).
SUCCESS_LIMITS = {"altitude_max_abs_m": 3.0, "airspeed_rms_mps": 1.0, "bank_max_abs_deg": 3.0}


def reconfiguration_success(summary: dict) -> bool:
    """Whether a flight's reconfiguration met :data:`SUCCESS_LIMITS` (False when it was not reconfigured).

    No departure; the height within 3 m (a glide excepted), the airspeed RMS at
    most 1 m/s (a held throttle excepted: the airspeed is then the thrust's),
    the bank within 3 deg of the command after settling.  A flight that went
    conservative after its reconfiguration (a second fault) is judged the same way.

    Parameters
    ----------
    summary : dict
        The flight's summary (``FlightResult.summary``): ``aborted``,
        ``reconfigured_at_s``, ``reconfiguration`` and
        ``post_fault_tracking`` are read.

    Example
    -------
    >>> ok = {"reconfigured_at_s": 11.0, "aborted": None, "ftc_mode": "reconfigured",
    ...       "reconfiguration": {"mode": "reconfigured", "tracked": ["V", "Z", "phi"]},
    ...       "post_fault_tracking": {"airspeed_rms_mps": 0.5, "altitude_max_abs_m": 1.2, "bank_max_abs_deg": 2.0}}
    >>> reconfiguration_success(ok), reconfiguration_success({**ok, "reconfigured_at_s": None})
    (True, False)
    """
    tr = summary.get("post_fault_tracking") or {}
    plan = summary.get("reconfiguration") or {}
    if summary.get("aborted") or summary.get("reconfigured_at_s") is None:
        return False
    thrust_held = plan.get("tracked") != ["V", "Z", "phi"]

    def within(key):
        v = tr.get(key)
        return v is not None and v <= SUCCESS_LIMITS[key]
    return bool((thrust_held or within("airspeed_rms_mps")) and (plan.get("mode") == "glide"
                                                                 or within("altitude_max_abs_m"))
                and within("bank_max_abs_deg"))
