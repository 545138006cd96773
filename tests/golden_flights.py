"""Golden flights: a few short scenarios whose results are committed (tests/data/golden_flights.npz).

They pin the closed loop's behaviour (plant, gusts, sensors, autopilot,
faults, both diagnosis logics, the correction) independently of how the step
is written: ``tests/test_golden_flights.py`` flies them with ``fly`` and with
``fly_batch`` and compares with the file.  After a change that is meant to
alter the flights, regenerate with ``python tests/golden_flights.py`` and say
why in the commit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

FILE = Path(__file__).resolve().parent / "data" / "golden_flights.npz"
#: Every EVERY-th step of these arrays is kept.
ARRAYS = ("x_true", "x_meas", "u_bar", "u_pos", "u_hat", "residual", "mu")
EVERY = 25
#: Summary entries compared exactly.
EVENTS = ("detection_time_s", "isolated", "isolation_time_s", "false_alarms", "corrected_at_s", "aborted", "probes")


def _doc(name, backend, duration, faults, commands, turbulence="light", diagnosis=None, seed=3):
    d = {"name": name, "backend": backend, "duration_s": duration, "seed": seed,
         "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
         "environment": {"turbulence": turbulence, "sensor_noise": True},
         "fault": faults, "command": commands}
    if diagnosis:
        d["diagnosis"] = diagnosis
    return d


#: The passive logics (no active-isolation probe): what the first four golden flights were recorded with.
PASSIVE = {"active_isolation": False}

#: name -> scenario document
SCENARIOS = {
    "builtin-elevator-stuck-thresholds": _doc(
        "golden-1", "builtin", 16.0, [{"actuator": "elevator_right", "type": "stuck_at", "t_s": 10.0, "value_deg": 8.0}],
        [{"t_s": 2.0, "bank_deg": 15.0}, {"t_s": 11.0, "altitude_m": 105.0}],
        diagnosis={"method": "thresholds", **PASSIVE}),
    "builtin-throttle-cut-hypothesis": _doc(
        "golden-2", "builtin", 14.0, [{"actuator": "throttle", "type": "stuck_at", "t_s": 9.0, "value_pct": 0.0}],
        [{"t_s": 3.0, "airspeed_mps": 27.0}], turbulence="moderate", diagnosis={"method": "hypothesis", **PASSIVE},
        seed=8),
    "builtin-rudder-float-no-correction-uidfo-throttle": _doc(
        "golden-3", "builtin", 12.0, [{"actuator": "rudder", "type": "float", "t_s": 9.0}],
        [{"t_s": 9.5, "bank_deg": 25.0}],
        diagnosis={"correction": False, "throttle_channel": "uidfo", "method": "thresholds", **PASSIVE}, seed=5),
    "jsbsim-aileron-hardover": _doc(
        "golden-4", "jsbsim", 12.0, [{"actuator": "aileron_left", "type": "hardover", "t_s": 9.0, "side": "max"}],
        [{"t_s": 1.0, "bank_deg": 10.0}], diagnosis={"method": "thresholds", **PASSIVE}),
    # the default diagnosis (hypothesis tests, active isolation): a probe names the stuck aileron half
    "builtin-aileron-stuck-active": _doc(
        "golden-5", "builtin", 14.0, [{"actuator": "aileron_left", "type": "stuck_at", "t_s": 10.0, "value_deg": 4.0}],
        [], turbulence="moderate", seed=3),
}


def extract(res) -> dict:
    """What is compared of one flight: arrays (every EVERY-th step) and its events."""
    out = {f"{k}": np.asarray(getattr(res, k))[::EVERY] for k in ARRAYS}
    events = {k: res.summary.get(k) for k in EVENTS}
    # a probe's times and verdict (its statistics and amplitude are floats that differ by rounding across CPUs)
    events["probes"] = [(p["start_s"], p["end_s"], p["trigger"], p["verdict"]) for p in events["probes"] or ()]
    out["events"] = np.array(repr(events))
    return out


def write(path=FILE) -> None:
    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import parse_scenario

    data = {}
    for name, doc in SCENARIOS.items():
        for k, v in extract(fly(parse_scenario(doc), write_log=False)).items():
            data[f"{name}/{k}"] = v
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **data)
    print(f"wrote {path} ({path.stat().st_size} bytes)")


if __name__ == "__main__":
    write()
