"""Per-step cost of the sensor monitor, one flight and batches, replayed from recorded flights.

The monitor's inputs (time, measurements, specific force, expected and
estimated actuator positions, GPS height) are recorded from closed-loop
flights with the monitor on (built-in back-end, light turbulence, sensor
noise, one sensor fault each), then replayed into a fresh monitor: as one
flight (``reset(x0)``) and as batches of N flights (``reset(x0, n=N)``, the
recorded flights repeated along the batch axis).  A replay is open loop (the
monitor's output is not fed back), so two implementations fed the same
stream must give the same outputs; ``--before FILE`` times a copy of an
earlier ``sensor_monitor.py`` beside the installed one, alternating, and
reports the largest difference of every output, statistic and decision.

Each figure is the best of ``--repeat`` replays, in microseconds per step
(per step of the whole batch, and per flight-step).

::

    python benchmarks/bench_sensor_monitor.py                          # N = 1, 100, 1000
    python benchmarks/bench_sensor_monitor.py --before /tmp/old_sensor_monitor.py
    python benchmarks/bench_sensor_monitor.py --quick                  # shorter flights, one repeat
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # this tree's uav_fdi, before an installed copy

#: The recorded flights: (label, sensor fault at 10 s), built-in, light turbulence, sensor noise.
CASES = [
    ("pitot bias +3 m/s", dict(sensor="V", type="bias", value_mps=3.0)),
    ("pitot frozen", dict(sensor="V", type="stuck")),
    ("alpha vane stuck", dict(sensor="alpha", type="stuck")),
    ("q gyro bias +2 deg/s", dict(sensor="q", type="bias", value_deg_s=2.0)),
    ("p gyro frozen", dict(sensor="p", type="stuck")),
    ("theta bias -3 deg", dict(sensor="theta", type="bias", value_deg=-3.0)),
    ("baro drift to +40 m", dict(sensor="Z", type="drift", value_m=40.0, rate_per_s=0.1)),
    ("fault-free", None),
]
MANOEUVRES = [{"t_s": 14.0, "bank_deg": 20.0}, {"t_s": 22.0, "bank_deg": 0.0}, {"t_s": 26.0, "altitude_m": 110.0}]


def record(duration_s: float, cases=CASES, backend: str = "builtin") -> list:
    """Fly each case with the monitor on; returns one dict of input arrays per flight."""
    import uav_fdi.diagnosis.sensor_monitor as sm
    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import parse_scenario

    rec = {}
    orig_step = sm.SensorMonitor.step

    def step(self, t, y, f, u_exp, u_hat, h_gps=None):
        if not rec:  # the first sample: the monitor is as its reset left it (the loop's diagnosis may come from
            # the design cache, reset when it was built), its last measurement the initial state
            rec.update(x0=np.array(self._y[0], float), settings=self.s, dt=self.dt, rows=[],
                       noise=bool(np.asarray(self._noisy).all()))
        rec["rows"].append((float(t), np.array(y, float), np.array(f, float), np.array(u_exp, float),
                            np.array(u_hat, float), np.nan if h_gps is None else float(h_gps)))
        return orig_step(self, t, y, f, u_exp, u_hat, h_gps)

    out = []
    sm.SensorMonitor.step = step
    try:
        for label, fault in cases:
            doc = {"name": "bench-sm", "backend": backend, "duration_s": duration_s, "seed": 3,
                   "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                   "environment": {"sensor_noise": True, "turbulence": "light"},
                   "command": [c for c in MANOEUVRES if c["t_s"] < duration_s],
                   "diagnosis": {"sensor_monitor": True}}
            if fault:
                doc["fault"] = [dict(t_s=10.0, **fault)]
            rec.clear()
            fly(parse_scenario(doc, source="bench"), write_log=False)
            rows = rec["rows"]
            out.append({"label": label, "x0": rec["x0"], "settings": rec["settings"], "dt": rec["dt"],
                        "noise": rec["noise"], "t": np.array([r[0] for r in rows]),
                        **{k: np.stack([r[i] for r in rows]) for i, k in enumerate(("y", "f", "u_exp", "u_hat"), 1)},
                        "h_gps": np.array([r[5] for r in rows])})
    finally:
        sm.SensorMonitor.step = orig_step
    return out


def load_module(path: str, name: str = "_sensor_monitor_before"):
    """A copy of ``sensor_monitor.py`` at ``path``, imported under another name."""
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def _batch_inputs(recs: list, n: int, steps: int) -> dict:
    """The recorded streams repeated along a batch axis of ``n`` flights: (steps, n, ...) arrays."""
    pick = [recs[i % len(recs)] for i in range(n)]
    out = {k: np.ascontiguousarray(np.stack([r[k][:steps] for r in pick], axis=1))
           for k in ("y", "f", "u_exp", "u_hat", "h_gps")}
    out["t"] = recs[0]["t"][:steps]
    out["x0"] = recs[0]["x0"]
    out["noise"] = np.array([r["noise"] for r in pick])
    return out


def replay(mod, ac, recs: list, n, steps: int, keep: bool = False):
    """Replay ``steps`` samples into a fresh ``mod.SensorMonitor`` (``n`` None: one flight, recs[0]).

    Each step is ``step``, ``inhibit_mask`` and ``corrected_f_x`` (what the diagnosis calls).  Returns (seconds
    for the whole replay, outputs): the outputs (when ``keep``) are per step the returned measurements, the
    statistics, the alarm with the inhibit mask and the corrected body-x force; at the end each flight's report.
    """
    r0 = recs[0]
    mon = mod.SensorMonitor(ac, r0["dt"], noise=True, settings=r0["settings"])
    B = _batch_inputs(recs, 1 if n is None else n, steps)
    mon.reset(B["x0"], n=n)
    mon.set_noise(B["noise"][0] if n is None else B["noise"])
    T, Y, F, UE, UH, HG = B["t"], B["y"], B["f"], B["u_exp"], B["u_hat"], B["h_gps"]
    gps = np.isfinite(HG).all()
    outs, stats, alarms, fxs = [], [], [], []
    if n is None:
        Y, F, UE, UH, HG = Y[:, 0], F[:, 0], UE[:, 0], UH[:, 0], HG[:, 0]
    t0 = time.perf_counter()
    for k in range(len(T)):
        y = mon.step(T[k], Y[k], F[k], UE[k], UH[k], h_gps=HG[k] if gps else None)
        inh = mon.inhibit_mask(T[k])             # the diagnosis calls these two every step too
        fx = mon.corrected_f_x(F[k][..., 0])
        if keep:
            outs.append(np.array(y, float).reshape(-1, 9))
            stats.append(np.array(mon._stats, float))
            alarms.append(np.concatenate([np.array(mon._alarm), inh]))
            fxs.append(np.array(fx, float).reshape(-1))
    wall = time.perf_counter() - t0
    if not keep:
        return wall, None
    N = 1 if n is None else n
    reports = [mon.report() if n is None else mon.report(i) for i in range(N)]
    return wall, {"out": np.stack(outs), "stats": np.stack(stats), "alarm": np.stack(alarms), "fx": np.stack(fxs),
                  "reports": reports}


def max_difference(a: dict, b: dict) -> dict:
    """The largest absolute difference of each output of two replays (reports: 0 when equal, else inf)."""
    d = {k: float(np.max(np.abs(a[k].astype(float) - b[k].astype(float)))) for k in ("out", "stats", "alarm", "fx")}
    same = True
    for ra, rb in zip(a["reports"], b["reports"]):
        for key in ra:
            va, vb = ra[key], rb[key]
            if isinstance(va, dict) and isinstance(vb, dict):
                same &= va["unit"] == vb["unit"] and abs(va["value"] - vb["value"]) <= 1e-9 * max(1, abs(va["value"]))
            elif isinstance(va, float) and isinstance(vb, float):
                same &= abs(va - vb) <= 1e-9
            else:
                same &= va == vb
    d["reports"] = 0.0 if same else np.inf
    return d


def main(argv=None) -> int:
    from uav_fdi.threads import limit_blas_threads

    limit_blas_threads()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", help="a copy of an earlier sensor_monitor.py to time and compare with")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 100, 1000], help="batch sizes (1: also one flight)")
    ap.add_argument("--duration", type=float, default=30.0, help="recorded flight length, s (default 30)")
    ap.add_argument("--steps", type=int, default=None, help="steps replayed (default: the whole recorded flights)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="20 s flights, one repeat")
    a = ap.parse_args(argv)
    if a.quick:
        a.duration, a.repeat = 20.0, 1
    import uav_fdi.diagnosis.sensor_monitor as now
    from uav_fdi.aircraft.params import load_aircraft

    ac = load_aircraft()
    t0 = time.perf_counter()
    recs = record(a.duration)
    print(f"recorded {len(recs)} flights of {a.duration:g} s in {time.perf_counter() - t0:.0f} s "
          f"({', '.join(r['label'] for r in recs)})\n")
    mods = [("after", now)] + ([("before", load_module(a.before))] if a.before else [])
    n_all = len(recs[0]["t"])
    rows = []
    for n in [None] + list(a.sizes):
        steps = min(a.steps or n_all, n_all)
        best = {lab: np.inf for lab, _ in mods}
        for _ in range(a.repeat):
            for lab, mod in mods:  # alternating: both see the same machine load
                best[lab] = min(best[lab], replay(mod, ac, recs, n, steps)[0] / steps)
        diff = None
        if a.before:
            _, oa = replay(now, ac, recs, n, steps, keep=True)
            _, ob = replay(mods[1][1], ac, recs, n, steps, keep=True)
            diff = max_difference(oa, ob)
        rows.append((n, steps, best, diff))
    head = "| flights | steps | after, us/step | after, us/flight-step |"
    if a.before:
        head += " before, us/step | before/after | max abs out diff | max abs stat diff | reports equal |"
    print(head)
    print("|" + "---|" * (9 if a.before else 4))
    for n, steps, best, diff in rows:
        N = 1 if n is None else n
        name = "one flight" if n is None else f"batch of {n}"
        line = f"| {name} | {steps} | {best['after'] * 1e6:.0f} | {best['after'] * 1e6 / N:.1f} |"
        if a.before:
            line += (f" {best['before'] * 1e6:.0f} | {best['before'] / best['after']:.1f} | {diff['out']:.1e} | "
                     f"{diff['stats']:.1e} | {'yes' if diff['reports'] == 0 and diff['alarm'] == 0 else 'NO'} |")
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
