"""Many flights at once: ``fly_batch(scenarios)``.

On the built-in back-end the flights are grouped by what they must share and
each group is flown as one vectorised loop: the step of
:func:`~uav_fdi.runtime.loop.fly`, with every piece carrying a leading axis of
N flights -- the plant (:class:`~uav_fdi.dynamics.builtin.BuiltinBackend`),
gusts (one :class:`~uav_fdi.dynamics.turbulence.DrydenTurbulence` per
turbulence level, each flight with its own generator), sensors, autopilot,
fault injection and diagnosis (observers, H filters, isolation logic,
correction).  Trim, linearisation, autopilot and observer design are done
once per group.  Each flight gets the :class:`~uav_fdi.runtime.loop.FlightResult`
that ``fly(sc, "builtin", write_log=False)`` gives (``tests/test_batch.py``:
recorded arrays to 1e-9, the same diagnosis events and summary), except that
``summary["wall_time_s"]`` is the flight's share of its group's wall time.

Shared within a group (the group key): aircraft, loop rate, trim airspeed and
altitude, sensor sample rate, the autopilot's gain schedule (as
:func:`~uav_fdi.runtime.loop.build_autopilot` chooses it) and the diagnosis
settings except ``correction``.  Free per flight: seed, duration, turbulence
level, sensor noise and biases, commands, faults, ``[diagnosis] correction``.
A departure ends only its own flight, with the arrays truncated as ``fly``
truncates them.

Flown one by one with ``fly`` (the fallback): back-end ``"jsbsim"``,
``[diagnosis] estimator = "smo"``, and scenarios carrying tables other than ``[[fault]]`` and ``[diagnosis]``
(a later module's table may change what ``fly`` does).

Example
-------
>>> from uav_fdi.runtime.scenario import parse_scenario
>>> scs = [parse_scenario({"name": f"s{k}", "duration_s": 0.5, "seed": k,
...                        "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}) for k in range(3)]
>>> [r.x_true.shape for r in fly_batch(scs)]
[(50, 9), (50, 9), (50, 9)]
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from uav_fdi.runtime.closed_loop import LoopParts, run_loop
from uav_fdi.runtime.loop import (_schedule_speeds, accel_bias, build_autopilot, build_diagnosis, fly, loop_results,
                                  sensor_bias, trim_plant)

__all__ = ["fly_batch", "batch_groups", "MAX_BATCH", "BATCHED_TABLES"]

#: Largest number of flights stepped together (wider batches are split; 1000 is the largest size measured).
MAX_BATCH = 1000
#: Scenario tables the vectorised loop implements; a scenario with any other table is flown by ``fly``.
BATCHED_TABLES = ("fault", "diagnosis")


class _Designs:
    """Plants, trims, autopilots and diagnosis configurations, built once per distinct input."""

    def __init__(self, diagnosis_config):
        self.config = diagnosis_config
        self._cache = {}

    def _get(self, key, make):
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    def plant(self, sc):
        from uav_fdi.dynamics.builtin import BuiltinBackend

        return self._get(("plant", sc.aircraft, sc.rate_hz), lambda: BuiltinBackend(sc.aircraft, rate_hz=sc.rate_hz))

    def diagnosis_config(self, sc):
        from uav_fdi.diagnosis.config import load_fdi_defaults, require_calibration, with_overrides

        if self.config is not None:
            return with_overrides(self.config, sc.extensions.get("diagnosis", {}))
        plant = self.plant(sc)
        base = self._get(("fdi", sc.aircraft), lambda: load_fdi_defaults(plant.ac.folder))
        return require_calibration(with_overrides(base, sc.extensions.get("diagnosis", {})), plant.ac.folder)

    def autopilot(self, sc):
        """(autopilot, schedule description) of ``build_autopilot``, one per distinct schedule input."""
        key = ("ap", sc.aircraft, sc.rate_hz, sc.altitude_m, sc.schedule, tuple(_schedule_speeds(sc)),
               sc.airspeed_loop)
        return self._get(key, lambda: build_autopilot(sc, self.plant(sc)))

    def trim(self, sc):
        key = ("trim", sc.aircraft, sc.rate_hz, sc.airspeed_mps, sc.altitude_m)
        return self._get(key, lambda: trim_plant(self.plant(sc), sc.airspeed_mps, sc.altitude_m))


def _config_key(cfg):
    if not cfg.enabled:
        return ("disabled",)
    return tuple((f.name, getattr(cfg, f.name)) for f in dataclasses.fields(cfg)
                 if f.name not in ("correction", "notes", "noise_model"))  # the noise model: one per aircraft


def _group_key(sc, backend, designs):
    """The key of the vectorised group ``sc`` joins, or None for the fallback to ``fly``."""
    if backend != "builtin" or any(k not in BATCHED_TABLES for k in sc.extensions):
        return None
    cfg = designs.diagnosis_config(sc)
    if cfg.enabled and cfg.estimator == "smo":  # the SMO bank runs one flight at a time
        return None
    _, sched = designs.autopilot(sc)
    return ("batch", sc.aircraft, sc.rate_hz, sc.airspeed_mps, sc.altitude_m, sc.sensor_rate_hz or sc.rate_hz,
            repr(sched), _config_key(cfg))


def batch_groups(scenarios, backend: str | None = "builtin", diagnosis_config=None) -> list:
    """How :func:`fly_batch` splits ``scenarios``: a list of index lists, ``[i]`` alone for a ``fly`` fallback.

    Parameters
    ----------
    scenarios : iterable of Scenario
        The flights, as :func:`fly_batch` takes them.
    backend : str or None, optional
        The back-end of every flight (default ``"builtin"``); None: each
        scenario's own ``backend``.  Only built-in flights are grouped.
    diagnosis_config : DiagnosisConfig or None, optional
        The diagnosis settings of every flight (a scenario's ``[diagnosis]``
        table still overrides them); None (default): each aircraft's
        ``fdi.toml``.

    Returns
    -------
    list of list of int
        Indices into ``scenarios``, one list per vectorised group (at most
        :data:`MAX_BATCH` each) or per flight flown by ``fly``.

    Example
    -------
    >>> from uav_fdi.runtime.scenario import parse_scenario
    >>> d = {"duration_s": 1.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}
    >>> scs = [parse_scenario(dict(d, name="a")), parse_scenario(dict(d, name="b", rate_hz=50.0)),
    ...        parse_scenario(dict(d, name="c"))]
    >>> batch_groups(scs)
    [[0, 2], [1]]
    """
    return [idx for _, idx in _plan(list(scenarios), backend, _Designs(diagnosis_config))]


def _plan(scenarios, backend, designs):
    """[(key, indices)]: vectorised groups (at most MAX_BATCH flights each) and single ``fly`` fallbacks."""
    groups = {}
    for i, sc in enumerate(scenarios):
        be = backend or sc.backend
        key = _group_key(sc, be, designs)
        groups.setdefault(("fly", i, be) if key is None else key, []).append(i)
    out = []
    for key, idx in groups.items():
        step = len(idx) if key[0] == "fly" else MAX_BATCH
        out.extend((key, idx[j:j + step]) for j in range(0, len(idx), step))
    return out


def fly_batch(scenarios, backend: str = "builtin", diagnosis_config=None, hooks=None) -> list:
    """Fly ``scenarios`` (list of :class:`~uav_fdi.runtime.scenario.Scenario`); one FlightResult each, in order.

    ``backend`` None flies each scenario on its own ``backend``.  Each result
    equals ``fly(sc, backend, write_log=False, diagnosis_config=diagnosis_config)``;
    built-in flights are vectorised (module docstring).  No logs are written
    (use :func:`~uav_fdi.runtime.loop.write_flight_log`).  ``hooks``: a callable
    ``hooks(i, scenario) -> list of hooks`` for flight ``i``; each flight's hooks
    see what they would see in ``fly`` (:mod:`uav_fdi.runtime.hooks`).  The
    recorded arrays of one group's flights are views into one block.  A
    scenario ``fly`` would reject raises the same error here (nothing is returned).

    Parameters
    ----------
    scenarios : iterable of Scenario
        The flights.
    backend : str or None, optional
        ``"builtin"`` (default) or ``"jsbsim"`` for every flight; None: each
        scenario's own ``backend``.
    diagnosis_config : DiagnosisConfig or None, optional
        The diagnosis settings of every flight (a scenario's ``[diagnosis]``
        table still overrides them); None (default): each aircraft's
        ``fdi.toml``.
    hooks : callable or None, optional
        ``hooks(i, scenario) -> list of hooks`` for flight ``i``; None
        (default): no hooks.

    Returns
    -------
    list of FlightResult
        One per scenario, in order, without logs (``log_path`` None).
    """
    scenarios = list(scenarios)
    designs = _Designs(diagnosis_config)
    plan = _plan(scenarios, backend, designs)
    per_flight = [list(hooks(i, sc)) if hooks is not None else [] for i, sc in enumerate(scenarios)]
    results = [None] * len(scenarios)
    for key, idx in plan:
        if key[0] == "fly":
            results[idx[0]] = fly(scenarios[idx[0]], key[2], write_log=False, diagnosis_config=diagnosis_config,
                                  hooks=per_flight[idx[0]])
        else:
            for i, res in zip(idx, _fly_group([scenarios[i] for i in idx], designs, [per_flight[i] for i in idx])):
                results[i] = res
    return results


def _fly_group(scs, designs, hooks) -> list:
    """One vectorised closed loop (:func:`~uav_fdi.runtime.closed_loop.run_loop`) for scenarios sharing a group key."""
    from uav_fdi.dynamics.builtin import BuiltinBackend
    from uav_fdi.dynamics.turbulence import DrydenTurbulence
    from uav_fdi.runtime.faults import FaultInjector
    from uav_fdi.runtime.sensors import Accelerometer, GpsAltimeter, Sensors

    wall0 = time.perf_counter()
    sc0, N = scs[0], len(scs)
    plant1 = designs.plant(sc0)
    ap, sched = designs.autopilot(sc0)
    x0, u0 = designs.trim(sc0)
    diag = build_diagnosis(sc0, plant1, x0, u0, designs.config)
    dt = plant1.dt
    plant = BuiltinBackend(plant1.ac, rate_hz=sc0.rate_hz, n=N)
    plant.reset(np.tile(x0, (N, 1)), np.tile(u0, (N, 1)))
    faults = [tuple(sc.extensions.get("fault", ())) for sc in scs]
    levels = {}
    for i, sc in enumerate(scs):
        if sc.turbulence != "none":
            levels.setdefault(sc.turbulence, []).append(i)
    # per-flight generators seeded as fly() seeds them: gusts [seed, 1], sensors [seed, 2], accelerometer [seed, 3],
    # GPS [seed, 5]
    gusts = [(np.array(rows), DrydenTurbulence(level, sc0.airspeed_mps, sc0.altitude_m, dt, n=len(rows),
                                                seed=[np.random.default_rng([scs[i].seed, 1]) for i in rows]))
             for level, rows in levels.items()]
    sensors = Sensors(noise=[sc.sensor_noise for sc in scs], rate_hz=sc0.sensor_rate_hz or sc0.rate_hz, dt=dt,
                      seed=[np.random.default_rng([sc.seed, 2]) for sc in scs],
                      bias=np.array([sensor_bias(sc) for sc in scs]))
    accel = Accelerometer(noise=[sc.sensor_noise for sc in scs], rate_hz=sc0.sensor_rate_hz or sc0.rate_hz, dt=dt,
                          seed=[np.random.default_rng([sc.seed, 3]) for sc in scs],
                          bias=np.array([accel_bias(sc) for sc in scs]))
    if diag is not None:
        diag.reset(u0, n=N, correction=[designs.diagnosis_config(sc).correction for sc in scs],
                   sensor_noise=[sc.sensor_noise for sc in scs])
    ap.reset(sc0.airspeed_mps, sc0.altitude_m, 0.0, n=N)
    parts = LoopParts(scenarios=scs, backend="builtin", plant=plant, sensors=sensors, accel=accel, autopilot=ap,
                      diagnosis=diag, injector=FaultInjector(faults, plant.ac.u_min, plant.ac.u_max), x0=x0, u0=u0,
                      batched=True, gusts=gusts, hooks=hooks,
                      gps=GpsAltimeter(noise=[sc.sensor_noise for sc in scs], dt=dt,
                                       seed=[np.random.default_rng([sc.seed, 5]) for sc in scs])
                      if diag is not None and diag.sensors is not None else None)
    record = run_loop(parts)
    out = loop_results(parts, record, sched, round((time.perf_counter() - wall0) / N, 3))
    for res in out:
        res.summary["log"] = None
    return out
