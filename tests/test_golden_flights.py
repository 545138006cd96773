"""The committed golden flights (tests/golden_flights.py) flown with ``fly`` and with ``fly_batch``.

The golden file was written before the closed-loop step was made one
(``runtime/closed_loop.py``) and pins what both entry points give: arrays to
1e-9 (relative 1e-9), events (detection, isolation, correction) exactly.  The
observers' outputs (``u_hat`` and the residual) are pinned to 1e-8 absolute:
estimating an unknown input amplifies rounding, so on another CPU (OpenBLAS
picks its kernels per CPU) they move by about 1e-9 rad while the flown states
agree to 3e-13 (measured: the committed file, flown on a newer machine, an
AMD EPYC with numpy 2.4.6: 1.22-1.33e-9 on u_hat and the residual).
A batch also runs each flight's hooks as ``fly`` runs them.
"""

from __future__ import annotations

import numpy as np
import pytest

import golden_flights as G
from uav_fdi.runtime.batch import fly_batch
from uav_fdi.runtime.loop import fly
from uav_fdi.runtime.scenario import parse_scenario


def _jsbsim_available():
    try:
        from uav_fdi.dynamics.jsbsim_backend import JSBSimBackend  # noqa: F401
    except Exception:
        return False
    return True


GOLDEN = dict(np.load(G.FILE))
#: Arrays computed by the observers, and their tolerance across CPUs (rad; see the module docstring).
OBSERVER_OUTPUTS = ("u_hat", "residual")
OBSERVER_ATOL = 1e-8
BUILTIN = [n for n, d in G.SCENARIOS.items() if d["backend"] == "builtin"]


def _check(name, res):
    got = G.extract(res)
    assert str(got["events"]) == str(GOLDEN[f"{name}/events"]), name
    for k in G.ARRAYS:
        atol = OBSERVER_ATOL if k in OBSERVER_OUTPUTS else 1e-9
        np.testing.assert_allclose(got[k], GOLDEN[f"{name}/{k}"], rtol=1e-9, atol=atol, err_msg=f"{name}: {k}")


@pytest.mark.parametrize("name", list(G.SCENARIOS))
def test_fly_reproduces_the_golden_flight(name):
    if G.SCENARIOS[name]["backend"] == "jsbsim" and not _jsbsim_available():
        pytest.skip("JSBSim back-end not available")
    _check(name, fly(parse_scenario(G.SCENARIOS[name]), write_log=False))


class _Steps:
    def __init__(self):
        self.started, self.steps, self.finished, self.last = 0, 0, 0, None

    def on_start(self, flight):
        self.started += 1
        self.n_steps = flight.n_steps
        self.full_state = flight.plant.full_state()

    def on_step(self, sample):
        self.steps += 1
        self.last = (sample.k, sample.isolated, sample.isolated_at_s, sample.candidates, sample.u_hat.copy())

    def on_finish(self, res):
        self.finished += 1
        self.result = res


def test_fly_batch_reproduces_the_golden_flights_and_runs_their_hooks():
    scs = [parse_scenario(G.SCENARIOS[n]) for n in BUILTIN]
    hooks = {}
    results = fly_batch(scs, hooks=lambda i, sc: [hooks.setdefault(i, _Steps())])
    for i, (name, res) in enumerate(zip(BUILTIN, results)):
        _check(name, res)
        h = hooks[i]
        n = len(res.t)
        assert (h.started, h.steps, h.finished) == (1, n, 1) and h.n_steps == n and h.result is res
        assert h.full_state.shape == (12,)
        k, iso, iso_t, cands, u_hat = h.last
        assert k == n - 1 and iso == res.summary["isolated"] and iso_t == res.summary["isolation_time_s"]
        assert cands == (iso,)
        np.testing.assert_array_equal(u_hat, res.u_hat[-1])
