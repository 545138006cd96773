"""Figures of merit of one diagnosed flight (what ``uav-fdi fly --json`` reports).

* ``detection_delay_s``: from the first instant a true actuator position
  departs from where a healthy actuator would be (the command through the
  nominal servo model) by 2 deg (10 % for the throttle), to the detection
  (negative when a smaller deviation was already flagged);
* ``false_alarms``: logic states raised before the first fault's onset (all
  of them in a fault-free flight);
* ``estimation_rmse_deg``: RMS of estimated minus true position per actuator
  (throttle in percent), from the first onset + 1 s (from t = 1 s without a
  fault).

Example
-------
>>> import numpy as np
>>> t = np.arange(0, 3, 0.01)
>>> dev = np.zeros((t.size, 6)); dev[t >= 1.0, 3] = np.radians(3.0)
>>> round(departure_time(t, dev), 2)
1.0
"""

from __future__ import annotations

import math

import numpy as np

from uav_fdi.aircraft.params import ACTUATOR_NAMES

__all__ = ["DEPARTURE", "departure_time", "flight_metrics", "sensor_metrics", "diagnosis_lines"]

#: Deviation that counts as an actuator having departed: throttle 10 %, surfaces 2 deg.
DEPARTURE = np.array([0.10] + [math.radians(2.0)] * 5)
_TO_USER = np.array([100.0] + [180.0 / math.pi] * 5)


def departure_time(t, deviation) -> float | None:
    """First time any ``|deviation|`` reaches :data:`DEPARTURE` (None if never).

    Parameters
    ----------
    t : numpy.ndarray
        Sample times (n,), s.
    deviation : numpy.ndarray
        True minus healthy actuator positions (n, 6), SI: throttle fraction, rad.
    """
    hit = np.any(np.abs(deviation) >= DEPARTURE - 1e-12, axis=1)
    return float(t[np.argmax(hit)]) if hit.any() else None


def flight_metrics(t, u_pos, u_expected, u_hat, logic, faults, table_name, onset_faults=(), probes=(),
                   candidates_time_s=None) -> dict:
    """The diagnosis part of a flight's summary: departure, detection and isolation times and delays, false alarms, candidates and estimation RMSE.

    ``onset_faults`` (the sensor faults) count for the first onset, not for the departure.  ``probes``: the
    active-isolation probes flown (:meth:`~uav_fdi.diagnosis.active.ActiveIsolation.probes_of`);
    ``candidates_time_s``: when the logic first reported candidates.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times (n,), s.
    u_pos : numpy.ndarray
        True actuator positions (n, 6), SI: throttle fraction, rad.
    u_expected : numpy.ndarray
        Where healthy actuators would be, the command through the nominal servo model (n, 6), same units.
    u_hat : numpy.ndarray
        Estimated actuator positions (n, 6), same units (the RMSE is reported in throttle percent and deg).
    logic : IsolationLogic or HypothesisLogic
        The flight's logic as it ended (its flags, events and candidates).
    faults : sequence of Fault
        The actuator faults injected (each with its onset ``t_s``, s).
    table_name : str
        The signature table used (``"derived"`` or ``"paper"``).
    onset_faults : sequence, optional
        Further faults (the sensor faults) that count for the first onset only; default none.
    probes : sequence of dict, optional
        The active-isolation probes flown; default none.
    candidates_time_s : float, optional
        When the logic first reported candidates, s; None (default): never, or not known.
    """
    onset = min((f.t_s for f in (*faults, *onset_faults)), default=None)
    t_dep = departure_time(t, u_pos - u_expected) if faults else None
    flags_before = [ft for ft in logic.flag_times if onset is None or ft[0] < onset]
    start = (onset + 1.0) if onset is not None else 1.0
    m = t >= start
    err = (u_hat - u_pos) * _TO_USER
    rmse = {a: (float(np.sqrt(np.mean(err[m, i] ** 2))) if m.any() else None) for i, a in enumerate(ACTUATOR_NAMES)}
    # after a re-arm (a held actuator, uav_fdi.diagnosis.monitor.Diagnosis.hold) the summary's events stay the
    # first fault's; every detection and isolation, in order, is in "diagnosis_events"
    now = logic.event_of(0)
    history = list(logic.past_events) + ([now] if now["detection_time_s"] is not None else [])
    first = history[0] if history else now
    # an alarm an active probe retracted (every candidate followed its excitation) is no verdict: the verdict is the
    # first event that stands (a later detection and isolation, or the live one)
    standing = [e for e in history if e.get("retracted_at_s") is None]
    verdict = standing[0] if standing else now
    if standing and verdict is not now:
        candidates = [verdict["isolated"]] if verdict["isolated"] is not None else list(logic.candidates)
    else:
        candidates = list(logic.candidates) if now["detection_time_s"] is not None or not history else []
    # detected, isolated and the delays all belong to the verdict: no isolation without its detection.  A verdict
    # whose alarm rose before the fault began is said so (detected_before_onset), and counts as a false alarm.
    det = verdict["detection_time_s"]
    delay = (det - t_dep) if (det is not None and t_dep is not None) else None
    return {
        "faults": [f.to_dict() for f in faults],
        "table": table_name,
        "detected": det is not None,
        "detection_time_s": det,
        "detected_before_onset": det is not None and onset is not None and det < onset,
        "departure_time_s": t_dep,
        "detection_delay_s": delay,
        # a negative delay: the diagnosis flagged a deviation smaller than the 2 deg / 10 % departure
        "detected_before_departure": delay is not None and delay < 0.0,
        "first_flag": first["first_flag"],
        "isolated": verdict["isolated"],
        # the hypotheses still in the running: the isolated actuator, an ambiguity set, or [] (nothing detected)
        "candidates": candidates,
        "candidates_time_s": candidates_time_s,
        "method": logic.method,
        "isolation_time_s": verdict["isolation_time_s"],
        "retracted_at_s": [e["retracted_at_s"] for e in history if e.get("retracted_at_s") is not None],
        "probe": probes[0] if probes else None,
        "probes": list(probes),
        "diagnosis_events": history,
        "false_alarms": len(flags_before),
        "false_alarm_flags": [{"t_s": ft[0], "actuator": ft[1]} for ft in flags_before[:20]],
        "signature": None if first["signature"] is None else dict(zip(ACTUATOR_NAMES, first["signature"])),
        "estimation_rmse_deg": rmse,
        "estimation_rmse_units": "throttle %, surfaces deg",
    }


def sensor_metrics(summary: dict, report: dict, t, x_true, x_used, sensor_faults) -> dict:
    """The sensor monitor's part of a flight's summary, and the top-level verdict with it.

    ``sensor_diagnosis`` is the monitor's report plus, for an isolated sensor,
    ``reconstruction_rms`` (the reconstructed channel against the truth from
    the isolation + 1 s to the end, user units).  When a sensor is isolated it
    is the flight's verdict: ``isolated`` (``sensor:<name>``), ``candidates``
    and ``isolation_time_s`` are the monitor's, ``actuator_isolated`` keeps the
    actuator logic's own (None when the sensor alarm held it back).

    Parameters
    ----------
    summary : dict
        The flight's summary so far (:func:`flight_metrics`' part included).
    report : dict
        The sensor monitor's report (:meth:`~uav_fdi.diagnosis.sensor_monitor.SensorMonitor.report`).
    t : numpy.ndarray
        Sample times (n,), s.
    x_true : numpy.ndarray
        The true state (n, 9), SI: rad, m/s, rad/s, m.
    x_used : numpy.ndarray or None
        The measurements the observers and the autopilot used (n, 9), same units; None: not recorded.
    sensor_faults : sequence of SensorFault
        The sensor faults injected (each with its onset ``t_s``, s).
    """
    from uav_fdi.dynamics.interface import SENSOR_NAMES, SENSOR_USER_UNITS

    out = {"sensor_diagnosis": dict(report), "actuator_isolated": summary.get("isolated")}
    iso = report["isolated"]
    if iso is not None:
        j = SENSOR_NAMES.index(iso.split(":", 1)[1])
        if j < 9 and x_used is not None:
            m = t >= report["isolation_time_s"] + 1.0
            err = SENSOR_USER_UNITS[SENSOR_NAMES[j]][0] * (x_used[m, j] - x_true[m, j])
            out["sensor_diagnosis"]["reconstruction_rms"] = float(np.sqrt(np.mean(err ** 2))) if m.any() else None
        out.update(isolated=iso, candidates=[iso], isolation_time_s=report["isolation_time_s"])
        det = [d for d in (summary.get("detection_time_s"), report["detected_at_s"]) if d is not None]
        onset = min((f.t_s for f in sensor_faults), default=None)
        onset = min((x for x in (onset, *(f["t_s"] for f in summary.get("faults", ()))) if x is not None),
                    default=None)
        out["detection_time_s"] = min(det)
        out["detected"] = True  # the isolation's own detection (no isolation without one)
        out["detected_before_onset"] = onset is not None and out["detection_time_s"] < onset
    elif report["candidates"] and summary.get("isolated") is None:
        out["candidates"] = list(report["candidates"])
    return out


def diagnosis_lines(s: dict) -> list:
    """The diagnosis part of a flight's text printout: detection, candidate set, probes and verdicts, isolation.

    Until one actuator is isolated, the candidates are named as a set, never one of them alone.

    Parameters
    ----------
    s : dict
        The flight's summary (``fly --json``).

    Examples
    --------
    >>> diagnosis_lines({"detected": True, "detection_time_s": 10.33, "candidates": ["elevator_right",
    ...     "elevator_left"], "candidates_time_s": 10.33, "isolated": None, "probes": []})
    ['diagnosis: detected at t = 10.33 s; candidates {elevator_right, elevator_left} since t = 10.33 s, not isolated']
    """
    if "detected" not in s:
        return []
    out = []
    if s.get("calibrated") is False:
        name = f" {s['aircraft']}" if s.get("aircraft") else ""
        out.append(f"diagnosis: UNCALIBRATED aircraft{name}: the package's placeholder thresholds (--uncalibrated); "
                   "detections and isolations below are not to be trusted (run uav-fdi calibrate)")
    if s.get("detection_time_s") is None:
        head = "diagnosis: nothing detected"
    else:
        head = f"diagnosis: detected at t = {s['detection_time_s']:.2f} s"
        if s.get("detected_before_onset"):
            head += " (before the fault began: a false alarm)"
        elif s.get("detected_before_departure"):
            head += " (before the departure)"
    cands = s.get("candidates") or []
    if s.get("isolated") is not None:
        head += f"; isolated {s['isolated']} at t = {s['isolation_time_s']:.2f} s"
    elif len(cands) >= 2:
        since = s.get("candidates_time_s")
        head += f"; candidates {{{', '.join(cands)}}}" + (f" since t = {since:.2f} s" if since is not None else "") \
            + ", not isolated"
    elif s.get("detection_time_s") is not None:
        head += ", not isolated"
    out.append(head)
    for p in s.get("probes") or []:
        end = "still running" if p["end_s"] is None else f"verdict {p['verdict']} at t = {p['end_s']:.2f} s"
        out.append(f"  probe ({p.get('trigger', 'alarm')}) at t = {p['start_s']:.2f} s: {{{', '.join(p['surfaces'])}}} "
                   f"{p['amplitude_deg']:.1f} deg at {p['frequency_rad_s']:.1f} rad/s, {end}")
    for t in s.get("retracted_at_s") or []:
        out.append(f"  alarm retracted at t = {t:.2f} s (every candidate followed its excitation)")
    return out
