"""Sensor faults on the UAV: the sensor monitor's table, both back-ends.

Run from the repository root::

    python benchmarks/sensor_faults.py              # the tables of docs/sensors.md ("Sensor faults on the UAV")
    python benchmarks/sensor_faults.py --calibrate  # the statistics' peaks behind fdi.toml [sensors]

Every flight: 36 s (the slow baro drift: 90 s) at the scenario's airspeed and 100 m, sensor noise, a fault at 10 s, then the
manoeuvres of the fault-free campaign (a 20 deg bank at 14 s, level at 22 s, +10 m at 26 s).

1. **Sensor faults** (light turbulence), flown twice: with the sensor monitor
   (``[diagnosis] sensor_monitor = true``) and without it, to show what the actuator diagnosis
   alone makes of them.  The reconstruction error is the reconstructed channel against the truth
   from the isolation + 1 s to the end.
2. **Actuator faults** (light turbulence) with the monitor on: none may be isolated as a sensor;
   the actuator verdict is compared with the same flight without the monitor.
3. **Fault-free** 60 s flights in moderate turbulence with the monitor on: no sensor alarm.

``--calibrate`` flies 2 and 3 with unit thresholds and prints each statistic's peak after arming, and
each channel's peak RMS second difference (the committed thresholds are about twice these).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from multiprocessing import Pool

import numpy as np

MANOEUVRES = [{"t_s": 14.0, "bank_deg": 20.0}, {"t_s": 22.0, "bank_deg": 0.0}, {"t_s": 26.0, "altitude_m": 110.0}]
SENSOR_CASES = [
    ("pitot bias +3 m/s", dict(sensor="V", type="bias", value_mps=3.0)),
    ("pitot frozen", dict(sensor="V", type="stuck")),
    ("alpha vane stuck", dict(sensor="alpha", type="stuck")),
    ("q gyro bias +2 deg/s", dict(sensor="q", type="bias", value_deg_s=2.0)),
    ("baro drift to +20 m (0.4 m/s at onset), 90 s flight", dict(sensor="Z", type="drift", value_m=20.0, rate_per_s=0.02)),
    ("baro drift to +40 m (4 m/s at onset)", dict(sensor="Z", type="drift", value_m=40.0, rate_per_s=0.1)),
    ("baro bias +15 m", dict(sensor="Z", type="bias", value_m=15.0)),
    ("alpha vane bias +3 deg", dict(sensor="alpha", type="bias", value_deg=3.0)),
    ("beta vane bias +3 deg", dict(sensor="beta", type="bias", value_deg=3.0)),
    ("p gyro bias +2 deg/s", dict(sensor="p", type="bias", value_deg_s=2.0)),
    ("r gyro bias +2 deg/s", dict(sensor="r", type="bias", value_deg_s=2.0)),
    ("pitot noise 1 m/s", dict(sensor="V", type="noise", value_mps=1.0)),
    ("phi bias +3 deg", dict(sensor="phi", type="bias", value_deg=3.0)),
    ("theta bias -3 deg", dict(sensor="theta", type="bias", value_deg=-3.0)),
    ("p gyro frozen", dict(sensor="p", type="stuck")),
    ("q gyro frozen", dict(sensor="q", type="stuck")),
    ("r gyro frozen", dict(sensor="r", type="stuck")),
    ("accel_x bias +1 m/s^2", dict(sensor="accel_x", type="bias", value_mps2=1.0)),
]
ACTUATOR_CASES = [dict(actuator="throttle", type="stuck_at", value_pct=25.0)] + [
    dict(actuator=a, type=t, **({"value_deg": 4.0} if t == "stuck_at" else {}))
    for a in ("aileron_right", "aileron_left", "elevator_right", "elevator_left", "rudder")
    for t in ("stuck_at", "hardover", "float")]


def _doc(backend, fault, turbulence, seed, airspeed, duration, monitor):
    d = {"name": "sf", "backend": backend, "duration_s": duration, "seed": seed,
         "trim": {"airspeed_mps": airspeed, "altitude_m": 100.0},
         "environment": {"sensor_noise": True, "turbulence": turbulence},
         "command": [c for c in MANOEUVRES if c["t_s"] < duration],
         "diagnosis": {"sensor_monitor": monitor}}
    if fault:
        d["fault"] = [dict(t_s=10.0, **fault)]
    return d


_PEAKS = {"on": False, "fault": None, "peaks": None}


def _patch_once():
    """Record each statistic's peak (after arming; before the onset of a sensor fault) in ``_PEAKS``."""
    import uav_fdi.diagnosis.sensor_monitor as sm

    if getattr(sm.SensorMonitor.step, "_bench", False):
        return
    orig = sm.SensorMonitor.step

    def step(self, t, *a, **kw):
        out = orig(self, t, *a, **kw)
        f = _PEAKS["fault"]
        if t >= 8.0 and (not f or "sensor" not in f or t < 10.0):
            np.maximum(_PEAKS["peaks"], self._stats[0], out=_PEAKS["peaks"])
            np.maximum(_PEAKS["msd"], self._msd[0], out=_PEAKS["msd"])
        return out

    step._bench = True
    sm.SensorMonitor.step = step


def _fly(job):
    """One flight; returns the summary's verdicts and the statistics' peaks."""
    from uav_fdi.threads import limit_blas_threads

    limit_blas_threads()
    import dataclasses

    from uav_fdi.diagnosis.config import load_fdi_defaults
    from uav_fdi.diagnosis.sensor_monitor import FAMILIES
    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import parse_scenario

    backend, fault, turbulence, seed, airspeed, duration, monitor, calibrate = job
    _patch_once()
    _PEAKS.update(fault=fault, peaks=np.zeros(len(FAMILIES)), msd=np.zeros(10))
    cfg = None
    if calibrate:  # unit thresholds and no decisions: the statistics are the raw residuals
        base = load_fdi_defaults("aerosonde")
        cfg = dataclasses.replace(base, sensors=dataclasses.replace(
            base.sensors, gyro_bias_threshold_rad_s=1.0, lift_threshold_N=1.0, side_threshold_N=1.0,
            climb_threshold_mps=1.0, thrust_threshold_mps2=1.0, baro_gps_threshold_m=1.0, noise_threshold=(1.0,) * 10,
            pre_alarm=math.inf,
            arm_after_s=math.inf))
    t0 = time.perf_counter()
    res = fly(parse_scenario(_doc(backend, fault, turbulence, seed, airspeed, duration, monitor), source="bench"),
              write_log=False, diagnosis_config=cfg)
    s = res.summary
    out = {k: s.get(k) for k in ("isolated", "isolation_time_s", "candidates", "detection_time_s", "actuator_isolated",
                                 "sensor_diagnosis", "false_alarms")}
    out["wall_s"] = time.perf_counter() - t0
    out["peaks"] = _PEAKS["peaks"].tolist()
    out["msd"] = _PEAKS["msd"].tolist()
    return out


def _cell(v, fmt="{:.2f}"):
    return "-" if v is None else fmt.format(v)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--backends", nargs="+", default=["builtin", "jsbsim"])
    ap.add_argument("--airspeed", type=float, default=25.0)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--calibrate", action="store_true")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    jobs, keys = [], []
    for be in a.backends:
        if not a.calibrate:
            for name, f in SENSOR_CASES:
                for mon in (True, False):
                    jobs.append((be, f, "light", a.seed, a.airspeed, 90.0 if "90 s" in name else 36.0, mon, False))
                    keys.append(("sensor", be, name, mon))
        for f in ACTUATOR_CASES:
            for mon in ((True,) if a.calibrate else (True, False)):
                jobs.append((be, f, "light", a.seed, a.airspeed, 36.0, mon, a.calibrate))
                keys.append(("actuator", be, f"{f['actuator']} {f['type']}", mon))
        for seed in (101, 102, 103):
            jobs.append((be, None, "moderate", seed, a.airspeed, 60.0, True, a.calibrate))
            keys.append(("free", be, f"seed {seed}", True))
    with Pool(a.workers) as pool:
        outs = pool.map(_fly, jobs, chunksize=1)
    res = dict(zip(keys, outs))
    wall = time.perf_counter() - t0
    if a.calibrate:
        from uav_fdi.diagnosis.sensor_monitor import FAMILIES
        print("| back-end | set | " + " | ".join(FAMILIES[:6]) + " |")
        print("|---|---|" + "---|" * 6)
        for be in a.backends:
            for kind in ("actuator", "free"):
                pk = np.max([o["peaks"] for k, o in res.items() if k[0] == kind and k[1] == be], axis=0)
                print(f"| {be} | {kind} | " + " | ".join(f"{v:.3g}" for v in pk[:6]) + " |")
        print("units: kinematic rad/s, lift N, side N, climb m/s, thrust m/s^2, baro-GPS m\n")
        from uav_fdi.dynamics.interface import SENSOR_USER_UNITS
        print("RMS second difference, peak over both sets (user units: deg, m/s, deg/s, m, m/s^2):\n")
        print("| back-end | " + " | ".join(SENSOR_USER_UNITS) + " |")
        print("|---|" + "---|" * len(SENSOR_USER_UNITS))
        for be in a.backends:
            pk = np.max([o["msd"] for k, o in res.items() if k[1] == be], axis=0)
            print(f"| {be} | " + " | ".join(f"{math.sqrt(v) * abs(u[0]):.3g}" for v, u in zip(pk, SENSOR_USER_UNITS.values()))
                  + " |")
        print(f"wall {wall:.0f} s for {len(jobs)} flights on {a.workers} workers")
        return 0
    print(f"Sensor faults, light turbulence, {a.airspeed:g} m/s, seed {a.seed} (`python benchmarks/sensor_faults.py`):\n")
    print("| back-end | sensor fault | isolated (monitor on) | delay (s) | fault estimate | reconstruction RMS "
          "| actuator logic's verdict | without the monitor |")
    print("|---|---|---|---|---|---|---|---|")
    for be in a.backends:
        for name, f in SENSOR_CASES:
            on, off = res[("sensor", be, name, True)], res[("sensor", be, name, False)]
            sd = on["sensor_diagnosis"] or {}
            est = sd.get("fault_estimate")
            delay = None if on["isolation_time_s"] is None or not str(on["isolated"]).startswith("sensor") \
                else on["isolation_time_s"] - 10.0
            verdict = on["isolated"] or ("{" + ", ".join(on["candidates"]) + "}" if on["candidates"] else "none")
            print(f"| {be} | {name} | {verdict} | {_cell(delay)} | "
                  f"{'-' if est is None else '{:.2f} {}'.format(est['value'], est['unit'])} | "
                  f"{_cell(sd.get('reconstruction_rms'))} | {on['actuator_isolated'] or 'none'} | "
                  f"{off['isolated'] or 'none'} |")
    print("\nActuator faults with the monitor on (light turbulence): verdict with / without the monitor\n")
    print("| back-end | fault | with the monitor | isolation (s) | without | isolation (s) | sensor candidates |")
    print("|---|---|---|---|---|---|---|")
    bad = 0
    for be in a.backends:
        for f in ACTUATOR_CASES:
            name = f"{f['actuator']} {f['type']}"
            on, off = res[("actuator", be, name, True)], res[("actuator", be, name, False)]
            sd = on["sensor_diagnosis"] or {}
            bad += bool(sd.get("detected_at_s"))
            print(f"| {be} | {name} | {on['isolated'] or 'none'} | {_cell(on['isolation_time_s'])} | "
                  f"{off['isolated'] or 'none'} | {_cell(off['isolation_time_s'])} | "
                  f"{', '.join(sd.get('candidates') or []) or '-'} |")
    print("\nFault-free, moderate turbulence, 60 s, monitor on:\n")
    for be in a.backends:
        fr = [o for k, o in res.items() if k[0] == "free" and k[1] == be]
        alarms = sum(bool((o["sensor_diagnosis"] or {}).get("detected_at_s")) for o in fr)
        print(f"- {be}: {len(fr)} flights, {alarms} with a sensor alarm, "
              f"{sum(o['isolated'] is not None for o in fr)} with an isolation")
    walls = [o["wall_s"] for k, o in res.items() if k[0] == "sensor"]
    print(f"\n{len(jobs)} flights in {wall:.0f} s on {a.workers} workers; actuator flights with a sensor alarm: {bad}")
    print(f"(sensor-fault flights: wall median {np.median(walls):.1f} s per 36 s flight)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
