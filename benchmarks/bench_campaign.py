"""Campaign throughput (flights per minute), every mode measured side by side in one run.

Run: ``python benchmarks/bench_campaign.py [--quick]``.  The flights are those of
``scenarios/campaigns/surfaces-200.toml`` (12.5 s at 100 Hz, light turbulence,
sensor noise, one fault at 9.5 s or none), cycled with fresh seeds to the
count each mode needs:

* JSBSim one by one (``fly``);
* built-in one by one (``fly``);
* built-in batched, N = 100 and N = 1000 (``fly_batch``; ``--quick``: 20 and 100);
* the campaign's process pool with 2 workers (``run_campaign``), with chunks of
  one flight (each worker flies one by one) and with the automatic chunks
  (each worker batches).

Ratios are to the built-in one-by-one rate of the same run.  On a shared
machine, compare ratios rather than absolute rates.
"""

from __future__ import annotations

import argparse
import copy
import tempfile
import time
from pathlib import Path

from uav_fdi.campaign.runner import run_campaign
from uav_fdi.campaign.spec import CampaignSpec, Flight, flight_key, load_campaign
from uav_fdi.runtime.batch import fly_batch
from uav_fdi.runtime.loop import fly
from uav_fdi.runtime.scenario import parse_scenario

SPEC = Path(__file__).resolve().parents[1] / "scenarios" / "campaigns" / "surfaces-200.toml"


def _docs(n: int, backend: str = "builtin", offset: int = 0) -> list[dict]:
    base = load_campaign(SPEC).flights
    out = []
    for i in range(n):
        d = copy.deepcopy(base[i % len(base)].doc)
        d["seed"] = 1000 + offset + i
        d["name"] = f"{d['name']}-b{offset + i}"
        d["backend"] = backend
        out.append(d)
    return out


def _rate(n, wall):
    return 60.0 * n / wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer flights per mode (a few minutes)")
    args = ap.parse_args(argv)
    q = args.quick
    n_single, batches, n_pool = (3, (20, 100), 16) if q else (10, (100, 1000), 80)
    rows = []

    fly(parse_scenario(_docs(1)[0]), write_log=False)  # warm up caches (trim files, imports) outside the timing
    for backend in ("jsbsim", "builtin"):
        scs = [parse_scenario(d) for d in _docs(n_single, backend, offset=10_000)]
        t0 = time.perf_counter()
        for sc in scs:
            fly(sc, backend, write_log=False)
        rows.append((f"{backend} one by one", n_single, time.perf_counter() - t0))

    for n in batches:
        scs = [parse_scenario(d) for d in _docs(n, offset=20_000 + n)]
        t0 = time.perf_counter()
        res = fly_batch(scs)
        rows.append((f"builtin batched N={n}", n, time.perf_counter() - t0))
        assert len(res) == n

    for label, chunk in (("pool 2 workers, chunks of 1", 1), ("pool 2 workers, auto chunks", None)):
        docs = _docs(n_pool, offset=30_000 + (chunk or 0) * 1000)
        flights = [Flight(key=flight_key(d), index=i, name=d["name"], doc=d, axes={}, backend="builtin",
                          fault_free=not d.get("fault")) for i, d in enumerate(docs)]
        spec = CampaignSpec(name="bench", flights=flights, timeseries=False)
        with tempfile.TemporaryDirectory() as tmp:
            run = run_campaign(spec, tmp, workers=2, chunk_size=chunk, figures=False)
        # the pool's start (fork server, imports) is part of what a campaign costs
        rows.append((f"{label} ({run.chunk_size})", n_pool, run.wall_s))

    base = next(_rate(n, w) for name, n, w in rows if name == "builtin one by one")
    print(f"{'mode':<40} {'flights':>8} {'wall s':>9} {'flights/min':>12} {'x builtin 1-by-1':>17}")
    for name, n, w in rows:
        print(f"{name:<40} {n:>8} {w:>9.1f} {_rate(n, w):>12.1f} {_rate(n, w) / base:>17.2f}")


if __name__ == "__main__":
    main()
