"""Speed of a flight against bare JSBSim, start-up, batched throughput: before and after, in one run.

Every figure is measured in fresh processes, alternating the two source trees
(``--before``: a checkout of the commit to compare with, made by the script
from ``--before-commit`` with ``git worktree`` unless a folder is given; the
"after" tree is this repository).  Each timing is the best of ``--repeat``.

* **bare JSBSim**: 6000 ``FGFDMExec.run()`` calls of the project's aircraft
  (``aircraft/aerosonde/jsbsim``, 100 Hz, moderate Milspec turbulence) from
  its trim, nothing else in the loop;
* **JSBSim flight / built-in flight**: a whole ``uav-fdi fly`` process of a
  60 s flight (sensor noise, moderate turbulence, autopilot, both observers,
  the throttle channel and the logic, an elevator fault at 30 s) and its
  flight loop alone (``wall_time_s`` minus the start-up, from a profile run);
* **start-up**: a whole ``uav-fdi fly`` process of a one-step flight, with an
  empty design cache (cold) and with the cache of the previous run (warm).
  Each tree's bytecode is compiled once, into a folder of the run
  (``PYTHONPYCACHEPREFIX``), as an installed package has it;
* **batched**: ``fly_batch`` of N built-in flights of 12.5 s with the
  diagnosis on (``scenarios/campaigns/surfaces-200.toml``'s faults), as
  flight-minutes per wall-minute, in one process;
* **campaign on 2 workers**: a whole ``uav-fdi campaign --workers 2
  --no-timeseries`` process of the same faults over 24 x ceil(N / 24) flights
  (the process pool, its automatic chunks and the summary included);
* **monitor**: ``uav-fdi monitor`` reading the telemetry ``.tlog`` of a
  built-in flight as fast as it can, for a short and a long flight; the
  difference per 100 Hz frame, times 100, is the share of one core it needs
  to follow live 100 Hz telemetry;
* **per-step profile**: microseconds per step of each part of the loop
  (plant, sensors, autopilot, diagnosis and its parts), from a 20 s flight with
  each part's method wrapped by a timer (the wrappers add about 1 us a call);
  each part's best over ``--repeat`` alternating runs.

::

    python benchmarks/bench_speed.py                      # before = the commit before the speed work
    python benchmarks/bench_speed.py --quick              # N = 200, 20 s flights, one repeat
    python benchmarks/bench_speed.py --before-commit HEAD~3 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: The commit before the speed work (start-up cache, lazy imports, batched step): the default "before".
START_COMMIT = "9b620d1"

BARE = """
import time, numpy as np
from uav_fdi.dynamics.jsbsim_backend import JSBSimBackend
from uav_fdi.runtime.loop import trim_plant
p = JSBSimBackend("aerosonde", rate_hz=100.0, turbulence="moderate", seed=3)
x, u = trim_plant(p, 25.0, 100.0)
p.reset(x, u)
run = p.fdm.run
best = 1e9
for _ in range(3):
    t = time.perf_counter()
    for _ in range(6000):
        run()
    best = min(best, time.perf_counter() - t)
print(best)
"""

PROFILE = """
import json, sys, time
from uav_fdi.runtime.scenario import parse_scenario
import uav_fdi.runtime.closed_loop as CL
import uav_fdi.runtime.loop as L
backend, dur = sys.argv[1], float(sys.argv[2])
sc = parse_scenario(json.loads(sys.argv[3]))
acc = {}
def wrap(obj, name, label):
    f = getattr(obj, name)
    def w(*a, **k):
        t = time.perf_counter(); r = f(*a, **k); acc[label] = acc.get(label, 0.0) + time.perf_counter() - t
        return r
    setattr(obj, name, w)
orig = CL.run_loop
def run(parts):
    for nm in ("step", "state", "set_commands", "specific_force", "actuator_positions"):
        wrap(parts.plant, nm, "plant." + nm)
    wrap(parts.sensors, "measure", "sensors"); wrap(parts.accel, "measure", "accelerometer")
    wrap(parts.autopilot, "update", "autopilot"); wrap(parts.injector, "apply", "fault injection")
    d = parts.diagnosis
    wrap(d, "step", "diagnosis (all)")
    wrap(d.gen, "step", "  residual generator"); wrap(d.logic, "step", "  isolation logic")
    wrap(d.servo, "step", "  servo prediction")
    if d.parity is not None:
        wrap(d.parity, "step", "  throttle parity")
    for rows, g in parts.gusts:
        wrap(g, "step", "gusts (built-in)")
    t = time.perf_counter(); r = orig(parts); acc["LOOP (whole step)"] = time.perf_counter() - t
    return r
L.run_loop = run
t = time.perf_counter(); L.fly(sc, write_log=False); total = time.perf_counter() - t
n = int(round(dur * 100))
print(json.dumps({"steps": n, "fly_s": total, "us_per_step": {k: v / n * 1e6 for k, v in acc.items()}}))
"""

BATCH = """
import json, sys, time
sys.path.insert(0, sys.argv[2])  # this script's folder, for batch_docs (the tree under test does the flying)
from bench_speed import batch_docs
from uav_fdi.runtime.batch import fly_batch
from uav_fdi.runtime.scenario import parse_scenario
scs = [parse_scenario(d) for d in batch_docs(int(sys.argv[1]))]
fly_batch(scs[:2])  # imports and designs outside the timing
t = time.perf_counter(); out = fly_batch(scs); wall = time.perf_counter() - t
print(json.dumps({"wall_s": wall, "flight_s": sum(float(r.t[-1] + 0.01) for r in out)}))
"""


def flight_doc(backend: str, duration_s: float, name: str = "bench") -> dict:
    return {"name": name, "duration_s": duration_s, "seed": 3, "backend": backend,
            "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
            "environment": {"turbulence": "moderate", "sensor_noise": True},
            "fault": [{"actuator": "elevator_right", "type": "stuck_at", "t_s": duration_s / 2, "value_deg": 0.0}]}


ACTUATORS = ("throttle", "aileron_right", "aileron_left", "elevator_right", "elevator_left", "rudder")
#: The batch's faults (each actuator x each type, at 9.5 s) and its flights' duration, as in surfaces-200.toml.
FAULT_TYPES = ("stuck_at", "float", "hardover", "loss_of_effectiveness")
BATCH_DURATION_S = 12.5


def batch_docs(n: int) -> list:
    """``n`` built-in flights of 12.5 s as in ``scenarios/campaigns/surfaces-200.toml`` (one airspeed: one batch)."""
    docs = []
    for k in range(n):
        a = ACTUATORS[k % 6]
        ftype = FAULT_TYPES[(k // 6) % 4]
        f = {"actuator": a, "type": ftype, "t_s": 9.5}
        if ftype == "stuck_at":
            f["value_pct" if a == "throttle" else "value_deg"] = 60.0 if a == "throttle" else 5.0
        elif ftype == "loss_of_effectiveness":
            f["effectiveness"] = 0.5
        docs.append({"name": f"batch-{k}", "duration_s": BATCH_DURATION_S, "seed": 1 + k, "backend": "builtin",
                     "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                     "environment": {"turbulence": "light", "sensor_noise": True}, "fault": [f]})
    return docs


def campaign_doc(n: int) -> dict:
    """The faults of :func:`batch_docs` as a campaign spec: 24 x ceil(n / 24) built-in flights of 12.5 s."""
    return {"campaign": {"name": "bench", "timeseries": False},
            "base": {"backend": "builtin", "duration_s": BATCH_DURATION_S,
                     "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                     "environment": {"turbulence": "light", "sensor_noise": True}},
            "sweep": {"seed": {"start": 1, "count": -(-n // (len(ACTUATORS) * len(FAULT_TYPES)))},
                      "actuator": list(ACTUATORS),
                      "fault_type": list(FAULT_TYPES), "onset_s": [9.5],
                      "value_deg": [5.0], "value_pct": [60.0], "effectiveness": [0.5]}}


def _toml(doc: dict) -> str:
    import tomlkit

    return tomlkit.dumps(doc)


class Tree:
    """A source tree run in fresh processes (``PYTHONPATH`` first), with its own design-cache folder."""

    def __init__(self, label: str, root: Path, work: Path):
        self.label, self.root = label, Path(root)
        self.cache = work / f"cache-{label}"
        # bytecode compiled once into a folder of the run, as an installed package has it (pip compiles at
        # install): with PYTHONDONTWRITEBYTECODE set, every process would compile the tree (~0.1 s)
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        self.env = dict(env, PYTHONPATH=str(self.root), UAV_FDI_CACHE_DIR=str(self.cache),
                        PYTHONPYCACHEPREFIX=str(work / f"pycache-{label}"))
        subprocess.run([sys.executable, "-m", "compileall", "-q", str(self.root / "uav_fdi")], env=self.env,
                       check=True, capture_output=True)

    def python(self, code: str, *args, timeout=3600) -> str:
        out = subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args], env=self.env, cwd=self.root,
                             capture_output=True, text=True, timeout=timeout)
        if out.returncode:
            raise RuntimeError(f"{self.label}: {out.stderr[-2000:]}")
        return out.stdout.strip().splitlines()[-1]

    def fly_process(self, scenario: Path, log_dir: Path, backend=None) -> float:
        cmd = [sys.executable, "-m", "uav_fdi.cli", "fly", str(scenario), "--log-dir", str(log_dir)]
        if backend:
            cmd += ["--backend", backend]
        t = time.perf_counter()
        out = subprocess.run(cmd, env=self.env, cwd=self.root, capture_output=True, text=True, timeout=3600)
        wall = time.perf_counter() - t
        if out.returncode:
            raise RuntimeError(f"{self.label}: uav-fdi fly failed: {out.stderr[-2000:]}")
        return wall

    def cli_process(self, *argv) -> float:
        t = time.perf_counter()
        out = subprocess.run([sys.executable, "-m", "uav_fdi.cli", *map(str, argv)], env=self.env, cwd=self.root,
                             capture_output=True, text=True, timeout=3600)
        wall = time.perf_counter() - t
        if out.returncode:
            raise RuntimeError(f"{self.label}: uav-fdi {argv[0]} failed: {out.stderr[-2000:]}")
        return wall

    def clear_cache(self) -> None:
        if self.cache.is_dir():
            for p in self.cache.rglob("*.pickle"):
                p.unlink()


def _before_tree(args, work: Path) -> Path:
    if args.before:
        return Path(args.before)
    path = work / "before"
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(path), args.before_commit],
                   check=True, capture_output=True)
    return path


def measure(args) -> dict:
    work = Path(tempfile.mkdtemp(prefix="bench-speed-"))
    trees = [Tree("before", _before_tree(args, work), work), Tree("after", REPO, work)]
    try:
        return _measure(args, work, trees)
    finally:
        if not args.before:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(trees[0].root)],
                           capture_output=True)


def _measure(args, work, trees) -> dict:
    dur = 20.0 if args.quick else 60.0
    rep = 1 if args.quick else args.repeat
    logs = work / "logs"
    logs.mkdir()
    scen = {}
    for b in ("jsbsim", "builtin"):
        scen[b] = work / f"fly-{b}.toml"
        scen[b].write_text(_toml(flight_doc(b, dur)))
    one_step = work / "one-step.toml"
    one_step.write_text(_toml(flight_doc("jsbsim", 0.01, "startup")))
    res = {t.label: {} for t in trees}
    for t in trees:
        t.fly_process(one_step, logs)  # untimed, from a cold cache: the bytecode of every module it loads
    for r in range(rep):
        for t in trees:  # alternating: both trees see the same machine load
            # bare JSBSim in every round, the best kept: one reading swung by 2x on this shared machine
            res[t.label]["bare_jsbsim_s"] = min(res[t.label].get("bare_jsbsim_s", 1e9), float(t.python(BARE)))
            t.clear_cache()
            cold = t.fly_process(one_step, logs)
            warm = t.fly_process(one_step, logs)
            for key, v in (("startup_cold_s", cold), ("startup_warm_s", warm)):
                res[t.label][key] = min(res[t.label].get(key, 1e9), v)
            for b in ("jsbsim", "builtin"):
                v = t.fly_process(scen[b], logs)
                res[t.label][f"{b}_flight_s"] = min(res[t.label].get(f"{b}_flight_s", 1e9), v)
    for r in range(rep):  # alternating too, each part's best kept (one profile alone moved by 50 % here)
        for t in trees:
            for b in ("jsbsim", "builtin"):
                prof = json.loads(t.python(PROFILE, b, "20", json.dumps(flight_doc(b, 20.0))))["us_per_step"]
                best = res[t.label].setdefault(f"{b}_profile_us", {})
                for part, us in prof.items():
                    best[part] = min(best.get(part, 1e18), us)
    # the monitor: telemetry of a short and a long built-in flight (flown once, by the "after" tree)
    tlogs = {}
    for secs in (5.0, 45.0):
        folder = work / f"tlog-{secs:.0f}"
        folder.mkdir()
        sc = work / f"monitor-{secs:.0f}.toml"
        sc.write_text(_toml(flight_doc("builtin", secs, f"monitor{secs:.0f}")))
        trees[1].cli_process("fly", sc, "--log-dir", folder, "--telemetry", "none")
        (tlogs[secs],) = folder.glob("*-telemetry.tlog")
    for r in range(rep):
        for t in trees:
            walls = [t.cli_process("monitor", "--telemetry", tlogs[secs], "--json") for secs in (5.0, 45.0)]
            per_frame = (walls[1] - walls[0]) / (40.0 * 100)
            res[t.label]["monitor_core_share_100hz"] = min(res[t.label].get("monitor_core_share_100hz", 1e9),
                                                          per_frame * 100)
    n = args.batch or (200 if args.quick else 1000)
    for t in trees:
        out = json.loads(t.python(BATCH, str(n), str(Path(__file__).resolve().parent)))
        res[t.label]["batch_n"] = n
        res[t.label]["batch_flight_min_per_wall_min"] = out["flight_s"] / out["wall_s"]
        res[t.label]["batch_wall_s"] = out["wall_s"]
    camp = work / "campaign.toml"
    doc = campaign_doc(n)
    camp.write_text(_toml(doc))
    n_camp = doc["sweep"]["seed"]["count"] * len(ACTUATORS) * len(FAULT_TYPES)
    for r in range(rep):
        for t in trees:
            out_dir = work / f"campaign-{t.label}-{r}"
            wall = t.cli_process("campaign", camp, "--workers", 2, "--no-timeseries", "--out", out_dir)
            res[t.label]["campaign_n"] = n_camp
            res[t.label]["campaign_flight_min_per_wall_min"] = max(
                res[t.label].get("campaign_flight_min_per_wall_min", 0.0), n_camp * BATCH_DURATION_S / wall)
    res["flight_duration_s"] = dur
    res["before_tree"] = str(trees[0].root)
    return res


def report(res: dict) -> str:
    b, a = res["before"], res["after"]
    steps = res["flight_duration_s"] * 100
    lines = [f"flight: {res['flight_duration_s']:.0f} s at 100 Hz ({steps:.0f} steps); bare JSBSim: 6000 steps",
             "", f"| figure | before | after | after/before | goal |", "|---|---|---|---|---|"]

    def row(name, key, fmt="{:.3f} s", goal=""):
        lines.append(f"| {name} | {fmt.format(b[key])} | {fmt.format(a[key])} | {a[key] / b[key]:.2f} | {goal} |")

    row("bare JSBSim, 6000 steps", "bare_jsbsim_s")
    row("JSBSim flight, whole `uav-fdi fly`", "jsbsim_flight_s",
        goal=f"<= 1 s + 3 x bare = {1 + 3 * a['bare_jsbsim_s'] * steps / 6000:.2f} s")
    row("built-in flight, whole `uav-fdi fly`", "builtin_flight_s",
        goal=f"<= 1 s + 2 x bare = {1 + 2 * a['bare_jsbsim_s'] * steps / 6000:.2f} s")
    row("start-up, cold design cache (one-step flight)", "startup_cold_s", goal="<= 1 s")
    row("start-up, warm design cache (one-step flight)", "startup_warm_s", goal="<= 1 s")
    row(f"batched built-in, N = {a['batch_n']}: flight-min per wall-min", "batch_flight_min_per_wall_min",
        fmt="{:.0f}", goal="10 x before")
    row(f"campaign, 2 workers, {a['campaign_n']} flights: flight-min per wall-min (whole process)",
        "campaign_flight_min_per_wall_min", fmt="{:.0f}",
        goal=f"10 x before's batch = {10 * b['batch_flight_min_per_wall_min']:.0f}")
    row("monitor: share of one core to follow 100 Hz telemetry", "monitor_core_share_100hz", fmt="{:.1%}",
        goal="<= 10 %")
    lines += ["", "| ratio | before | after |", "|---|---|---|"]
    for be in ("jsbsim", "builtin"):
        bare = lambda d: d["bare_jsbsim_s"] * steps / 6000  # noqa: E731
        lines.append(f"| {be} flight / bare JSBSim (same steps) | {b[f'{be}_flight_s'] / bare(b):.1f} | "
                     f"{a[f'{be}_flight_s'] / bare(a):.1f} |")
    for be in ("jsbsim", "builtin"):
        pb, pa = b[f"{be}_profile_us"], a[f"{be}_profile_us"]
        lines += ["", f"per-step profile, {be} (us per step, 20 s flight)", "",
                  "| part | before | after |", "|---|---|---|"]
        for k in sorted(set(pb) | set(pa), key=lambda k: -(pb.get(k, 0.0))):
            fb = f"{pb[k]:.0f}" if k in pb else "-"
            fa = f"{pa[k]:.0f}" if k in pa else "-"
            lines.append(f"| {k} | {fb} | {fa} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    from uav_fdi.threads import limit_blas_threads

    # every measured process with one BLAS thread unless the caller chose, as the `uav-fdi` command runs (the
    # snippets import numpy themselves, and inherit this environment)
    limit_blas_threads()
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--before", help="a source tree to compare with (default: a worktree of --before-commit)")
    p.add_argument("--before-commit", default=START_COMMIT, help=f"default {START_COMMIT} (before the speed work)")
    p.add_argument("--repeat", type=int, default=2, help="best of this many whole-process timings (default 2)")
    p.add_argument("--batch", type=int, default=None, help="batch size (default 1000, --quick 200)")
    p.add_argument("--quick", action="store_true", help="20 s flights, N = 200, one repeat")
    p.add_argument("--json", help="also write the figures to this file")
    args = p.parse_args(argv)
    res = measure(args)
    print(report(res))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
