"""The diagnosis status stream: what a ground station sees of the FDI, as a flight hook.

Component ``MAV_COMP_ID_ONBOARD_COMPUTER`` (191) of system ``sysid``
(default 1, the aircraft's), MAVLink 2.  Rates are in simulated time:

=========================  ==========  ===============================================
message                    rate        content
=========================  ==========  ===============================================
HEARTBEAT                  1 Hz        MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID;
                                       system_status ACTIVE, CRITICAL once isolated
ACTUATOR_OUTPUT_STATUS     10 Hz       ``actuator[0:6]`` the estimated positions u_hat
                                       (throttle 0..1, surfaces rad), ``active`` = 0x3f
NAMED_VALUE_FLOAT x 6      10 Hz       residual per actuator, names :data:`RESIDUAL_NAMES`
                                       (throttle fraction, surfaces rad)
NAMED_VALUE_INT            10 Hz       ``fdi_mask``: the fault bit mask (:func:`fault_mask`)
STATUSTEXT                 on events   WARNING on detection (``FDI fault detected t=10.33s
                                       elev_r|elev_l``: the candidate set, never one
                                       actuator before it is isolated), CRITICAL on
                                       isolation; NOTICE at an active-isolation probe's
                                       start (``FDI probe t=10.53s elev_r|elev_l
                                       6.0deg``) and at its verdict (``FDI probe
                                       verdict t=11.77s elevator_left``, WARNING; or
                                       ``no fault``, ``timeout``, ``saturated``);
                                       WARNING ``FDI ambiguous t=10.52s ail_r|ail_l``
                                       when an ambiguity set (two or more
                                       candidates, nothing isolated) has held for
                                       ``ambiguity_hold_s``, once per set; CRITICAL
                                       ``FTC reconfigured t=11.36s elev_l`` (or
                                       ``glide``, ``conservative``) when the
                                       fault-tolerance mode changes
=========================  ==========  ===============================================

``time_boot_ms`` / ``time_usec`` are the simulated time since the flight
started; ``.tlog`` records are stamped with the wall clock at the start plus
the simulated time.

Example
-------
>>> import numpy as np
>>> s = StatusStream()
>>> for k in range(200):
...     s.update(k * 0.01, np.zeros(6), np.zeros(6), np.zeros(6, int), None, None, None)
>>> s.report()["sent"]["HEARTBEAT"], s.report()["sent"]["NAMED_VALUE_FLOAT"]
(2, 120)
>>> fault_mask([0, 0, 0, 1, 0, 0], "elevator_right", True)
67592
"""

from __future__ import annotations

import math

from uav_fdi import defaults
from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.diagnosis.active import VERDICTS
from uav_fdi.mavlink.link import Channel, Every, check_rate, mavlink2, time_boot_ms, time_usec
from uav_fdi.runtime.ftc import FTC_MODES

__all__ = ["StatusStream", "UNCALIBRATED_TEXT", "UNCALIBRATED_REPEAT_S", "RESIDUAL_NAMES", "SHORT_NAMES", "MASK_NAME", "fault_mask", "MASK_DETECTED", "MASK_SUSPENDED",
           "MASK_ISOLATED_SHIFT", "MASK_FTC_SHIFT", "STATUS_COMPONENT"]

#: NAMED_VALUE_FLOAT names of the residuals (at most 10 characters, MAVLink's limit).
RESIDUAL_NAMES = {"throttle": "r_thr", "aileron_right": "r_ail_r", "aileron_left": "r_ail_l",
                  "elevator_right": "r_elev_r", "elevator_left": "r_elev_l", "rudder": "r_rud"}
#: Short actuator names of the ambiguity STATUSTEXT (it holds 50 characters).
SHORT_NAMES = {a: n[2:] for a, n in RESIDUAL_NAMES.items()}
#: NAMED_VALUE_INT name of the fault bit mask.
MASK_NAME = "fdi_mask"
#: Bits 0-5: logic state mu of each actuator (ACTUATOR_NAMES order); bits 8-13: the isolated actuators (a first
#: fault held by the fault-tolerant reconfiguration keeps its bit while a second one is diagnosed).
MASK_ISOLATED_SHIFT = 8
#: Bit 16: a fault has been detected (latched).
MASK_DETECTED = 1 << 16
#: Bit 17: the diagnosis is suspended (monitor: sensor dropout).
MASK_SUSPENDED = 1 << 17
#: Bits 18-19: the fault-tolerance mode, its index in FTC_MODES (0 nominal, 1 reconfigured, 2 conservative, 3 glide).
MASK_FTC_SHIFT = 18

STATUS_COMPONENT = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER


def fault_mask(mu, isolated, detected, suspended=False, ftc_mode="nominal") -> int:
    """The ``fdi_mask`` integer: mu bits 0-5, isolated actuator bits 8-13, detected bit 16, suspended bit 17,
    the fault-tolerance mode in bits 18-19.  ``isolated``: a name, a sequence of names, or None.

    Parameters
    ----------
    mu : sequence of bool, optional
        The six logic states (None: none raised).
    isolated : str, sequence of str or None
        The isolated actuator(s).
    detected : bool
        Whether a fault is detected.
    suspended : bool
        Whether the diagnosis is suspended (the monitor: a sensor dropout).
    ftc_mode : str
        The fault-tolerance mode, one of :data:`~uav_fdi.runtime.ftc.FTC_MODES`.
    """
    m = 0 if mu is None else sum(1 << i for i, v in enumerate(mu) if v)
    for name in (() if isolated is None else (isolated,) if isinstance(isolated, str) else isolated):
        m |= 1 << (MASK_ISOLATED_SHIFT + ACTUATOR_NAMES.index(name))
    if detected:
        m |= MASK_DETECTED
    if suspended:
        m |= MASK_SUSPENDED
    return m | FTC_MODES.index(ftc_mode) << MASK_FTC_SHIFT


#: STATUSTEXT of a diagnosis on the package's placeholder thresholds (``--uncalibrated``), sent at the start and
#: every :data:`UNCALIBRATED_REPEAT_S` of simulated time.
UNCALIBRATED_TEXT = "FDI UNCALIBRATED aircraft: placeholder thresholds"
UNCALIBRATED_REPEAT_S = 10.0


def _detection_text(t, candidates=()) -> str:
    """``FDI fault detected t=8.62s`` and, when the logic already holds two or more candidates, the set in short
    names (``elev_r|elev_l``): never one actuator before it is isolated."""
    base = f"FDI fault detected t={t:.2f}s"
    if len(candidates) < 2:
        return base
    names = [SHORT_NAMES.get(c, c) for c in candidates]
    for n in range(len(names), 0, -1):
        more = f"+{len(names) - n}" if n < len(names) else ""
        text = f"{base} {'|'.join(names[:n])}{more}"
        if len(text) <= 50:
            return text
    return base


def _probe_text(p) -> str:
    """``FDI probe t=10.53s elev_r|elev_l 6.0deg`` at a probe's start."""
    names = "|".join(SHORT_NAMES.get(c, c) for c in p["surfaces"])
    return f"FDI probe t={p['start_s']:.2f}s {names} {p['amplitude_deg']:.1f}deg"[:50]


def _verdict_text(p) -> str:
    """``FDI probe verdict t=11.77s elevator_left`` (or ``no fault``, ``timeout``, ``saturated``)."""
    return f"FDI probe verdict t={p['end_s']:.2f}s {p['verdict']}"[:50]


def _ambiguity_text(t, candidates) -> str:
    """``FDI ambiguous t=10.52s ail_r|ail_l``: the ambiguity set (since ``t``) in short names, ``+k`` for
    the ones that do not fit in 50 characters."""
    names = [SHORT_NAMES.get(c, c) for c in candidates]
    for n in range(len(names), 0, -1):
        more = f"+{len(names) - n}" if n < len(names) else ""
        text = f"FDI ambiguous t={t:.2f}s {'|'.join(names[:n])}{more}"
        if len(text) <= 50:
            return text
    return f"FDI ambiguous t={t:.2f}s"


def _text(s: str) -> bytes:
    return s.encode("ascii", "replace")[:50]


class StatusStream:
    """Flight hook sending the diagnosis status (see module docstring).

    Parameters
    ----------
    output : UdpOutput or None
        Where to send (:func:`uav_fdi.mavlink.link.open_output`); None: only the ``.tlog``.
    tlog : TlogWriter or None
        ``.tlog`` of the same stream.
    sysid : int
        MAVLink system id (the component is 191, the onboard computer).
    rate_hz : float
        Rate of ACTUATOR_OUTPUT_STATUS, the residuals and the mask.
    heartbeat_hz : float
        Rate of HEARTBEAT.
    ambiguity_hold_s : float
        How long an ambiguity set must hold before its STATUSTEXT (the logics pass through brief
        ambiguities on the way to most isolations).
    """

    def __init__(self, output=None, tlog=None, sysid: int = 1, rate_hz: float = defaults.STATUS_RATE_HZ,
                 heartbeat_hz: float = 1.0,
                 ambiguity_hold_s: float = 0.5):
        self.rate_hz = check_rate(rate_hz, "status rate_hz")
        self.heartbeat_hz = check_rate(heartbeat_hz, "heartbeat_hz")
        self.channel = Channel(sysid, STATUS_COMPONENT, output, tlog)
        self._hb = Every(self.heartbeat_hz)
        self._every = Every(self.rate_hz)
        self._detected = False
        self._isolated = set()  # names already announced
        self.ambiguity_hold_s = float(ambiguity_hold_s)
        self._ambiguity, self._ambiguity_since, self._reported = (), 0.0, set()
        self._ftc_mode = "nominal"
        self._probes_started, self._probes_ended = 0, 0
        self.uncalibrated = False  # the flight's diagnosis runs on placeholders (set by on_start)
        self._uncalibrated_next_s = -math.inf
        self.events: list[tuple[float, int, str]] = []

    # flight hook
    def on_start(self, flight) -> None:
        check_rate(self.rate_hz, "status rate_hz", 1.0 / flight.dt)
        check_rate(self.heartbeat_hz, "heartbeat_hz", 1.0 / flight.dt)
        diag = flight.diagnosis
        self.uncalibrated = diag is not None and not diag.config.calibrated

    def on_step(self, s) -> None:
        self.update(s.t, s.u_hat, s.residual, s.mu, s.detected_at_s, s.isolated, s.isolated_at_s,
                    candidates=s.candidates, ftc_mode=s.ftc_mode, held=s.held, probes=s.probes)

    def on_finish(self, res) -> None:
        self.close()
        res.summary["mavlink_status"] = self.report()

    # the stream
    def update(self, t, u_hat, residual, mu, detected_at_s, isolated, isolated_at_s, suspended=False,
               candidates=(), ftc_mode="nominal", held=(), probes=()) -> None:
        """One sample of the diagnosis at simulated time ``t`` (None entries: nothing to report).

        ``candidates``: the logic's ambiguity set (its ``candidates``); two or more while nothing is
        isolated are reported by a STATUSTEXT once the set has held for ``ambiguity_hold_s``.
        ``held``: actuators isolated earlier and held by the reconfiguration (they keep their mask bits).
        ``probes``: active isolation's probes so far (:mod:`uav_fdi.diagnosis.active`); a STATUSTEXT at the
        start and at the verdict of each.
        """
        mav, send = self.channel.mav, self.channel.send
        if self.uncalibrated and t >= self._uncalibrated_next_s:
            # a ground station that connects late still learns that the verdicts below come from placeholders
            self._uncalibrated_next_s = t + UNCALIBRATED_REPEAT_S
            self.text(t, mavlink2.MAV_SEVERITY_WARNING, UNCALIBRATED_TEXT)
        if self._hb.due(t):
            state = mavlink2.MAV_STATE_CRITICAL if isolated is not None or held else mavlink2.MAV_STATE_ACTIVE
            send(mav.heartbeat_encode(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID,
                                      0, 0, state), t)
        if detected_at_s is None and self._detected:
            self._detected = False  # a retracted alarm (or a re-armed logic): the next detection is announced
        if detected_at_s is not None and not self._detected:
            self._detected = True
            self.text(t, mavlink2.MAV_SEVERITY_WARNING,
                      _detection_text(detected_at_s, candidates if isolated is None else ()))
        if len(probes) > self._probes_started:
            for p in probes[self._probes_started:]:
                self.text(t, mavlink2.MAV_SEVERITY_NOTICE, _probe_text(p))
            self._probes_started = len(probes)
        ended = sum(p["verdict"] is not None for p in probes)
        if ended > self._probes_ended:
            for p in [p for p in probes if p["verdict"] is not None][self._probes_ended:]:
                self.text(t, mavlink2.MAV_SEVERITY_NOTICE if p["verdict"] in VERDICTS
                          else mavlink2.MAV_SEVERITY_WARNING, _verdict_text(p))  # WARNING: an actuator named
            self._probes_ended = ended
        ambiguity = tuple(candidates) if isolated is None and len(candidates) >= 2 else ()
        if ambiguity != self._ambiguity:
            self._ambiguity, self._ambiguity_since = ambiguity, t
        elif (ambiguity and ambiguity not in self._reported
              and t - self._ambiguity_since >= self.ambiguity_hold_s - 1e-9):
            self._reported.add(ambiguity)
            self.text(t, mavlink2.MAV_SEVERITY_WARNING, _ambiguity_text(self._ambiguity_since, ambiguity))
        if isolated is not None and isolated not in self._isolated:
            self._isolated.add(isolated)
            self.text(t, mavlink2.MAV_SEVERITY_CRITICAL, f"FDI {isolated} fault isolated t={isolated_at_s:.2f}s")
        if ftc_mode != self._ftc_mode:
            self._ftc_mode = ftc_mode
            who = f" {SHORT_NAMES.get(isolated, isolated)}" if isolated is not None and ftc_mode != "conservative" else ""
            self.text(t, mavlink2.MAV_SEVERITY_CRITICAL, f"FTC {ftc_mode} t={t:.2f}s{who}")
        if not self._every.due(t):
            return
        ms = time_boot_ms(t)
        if u_hat is not None:
            send(mav.actuator_output_status_encode(time_usec(t), 0x3F, [float(v) for v in u_hat] + [0.0] * 26), t)
        if residual is not None:
            for a, v in zip(ACTUATOR_NAMES, residual):
                send(mav.named_value_float_encode(ms, RESIDUAL_NAMES[a].encode(), float(v)), t)
        send(mav.named_value_int_encode(ms, MASK_NAME.encode(),
                                        fault_mask(mu, (*held, *(() if isolated is None else (isolated,))),
                                                   detected_at_s is not None or bool(held), suspended, ftc_mode)),
             t)

    def text(self, t, severity: int, text: str) -> None:
        """A STATUSTEXT (at most 50 characters) at simulated time ``t``."""
        self.events.append((float(t), int(severity), text))
        self.channel.send(self.channel.mav.statustext_encode(severity, _text(text)), t)

    def close(self) -> None:
        self.channel.close()

    def report(self) -> dict:
        """Counts of messages sent per type, datagrams dropped by the network, the STATUSTEXT events."""
        out = self.channel.report()
        out["rate_hz"], out["heartbeat_hz"] = self.rate_hz, self.heartbeat_hz
        out["statustext"] = [{"t_s": t, "severity": sev, "text": txt} for t, sev, txt in self.events]
        return out
