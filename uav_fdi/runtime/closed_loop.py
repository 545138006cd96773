"""The closed-loop step, written once: one flight, or N flights with a leading axis.

:func:`~uav_fdi.runtime.loop.fly` (one flight, either back-end) and
:func:`~uav_fdi.runtime.batch.fly_batch` (N built-in flights as one vectorised
loop) build their parts (:class:`LoopParts`) and hand them to
:func:`run_loop`, which flies them.  Per step ``k`` (period ``dt``)::

    commands due at t_k  -> autopilot references
    (built-in back-end)     Dryden gust -> set_wind_body
    x_k   = plant.state()                      true state; a departed flight ends here
    y_k   = sensors.measure(x_k, t_k)          measured state
    f_k   = accelerometer.measure(plant.specific_force(), t_k)
    (y_k, f_k) = sensor_faults.apply(t_k, y_k, f_k)   faulty sensors (one flight)
    h_gps_k = gps.measure(x_k, t_k)            (with the sensor monitor) the GPS height
    diagnosis.step(t_k, y_k, u_bar_{k-1}, f_k, h_gps_k)  sensor monitor, estimates, residuals, logic states
    ftc.step(t_k, diagnosis, u_hat_k, autopilot)  (one flight, [ftc] reconfigure) a reconfiguration or the
                                               conservative mode after an isolation or an ambiguity
    u_bar = autopilot.update(y_used_k)         saturated command (u: unsaturated), on the measurements
                                               as the sensor monitor reconstructs them
    u_bar = diagnosis.excite(u_bar)            (while a probe runs) active isolation's excitation added
    u_applied = faults.apply(t_k, u_bar, positions); plant.set_commands(u_applied)
    record; hooks.on_step; plant.step(1)

Every piece takes the same leading axis: without it (``batched`` False) the
arrays are those of one flight, with it each row is a flight.  In a batch a
flight ends on its own (its duration, or a departure): its rows stop being
recorded and its autopilot and diagnosis are copied out, while the others fly
on.  Hooks (:mod:`uav_fdi.runtime.hooks`) are per flight, in a batch too.

Example
-------
>>> from uav_fdi.runtime.scenario import parse_scenario
>>> from uav_fdi.runtime.loop import fly
>>> fly(parse_scenario({"name": "doc", "duration_s": 0.2, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}),
...     write_log=False).x_true.shape
(20, 9)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uav_fdi.runtime.hooks import FlightStart, StepSample, call_hooks

__all__ = ["LoopParts", "LoopRecord", "run_loop", "RECORDED", "RECORD_BYTES_PER_STEP", "DIAGNOSIS_ARRAYS", "departed",
           "departure_message"]

#: The per-step arrays of a flight and their widths.
RECORDED = (("x_true", 9), ("x_meas", 9), ("u_cmd", 6), ("u_bar", 6), ("u_pos", 6), ("reference", 3),
            ("reference_filtered", 3), ("wind_body", 3), ("u_applied", 6), ("u_expected", 6), ("u_hat", 6),
            ("residual", 6), ("mu", 6), ("accel_meas", 3), ("x_used", 9))
#: Bytes a flight's record takes per step (float64).
RECORD_BYTES_PER_STEP = 8 * sum(w for _, w in RECORDED)
#: The arrays only the diagnosis writes (NaN without one).
DIAGNOSIS_ARRAYS = ("u_expected", "u_hat", "residual", "mu", "x_used")


_BANK_LIMIT_RAD = math.radians(90)


def departed(x):
    """True where the true state ``x`` (9,) or (N, 9) ends a flight: not finite, V <= 1 m/s, |phi| > 90 deg, or
    below the ground (``Z > 0``: the height under 0 m).

    Parameters
    ----------
    x : array_like (9,) or (N, 9)
        The true state X, SI (rad, m/s, rad/s, m with Z positive down).

    Returns
    -------
    bool or numpy.ndarray of bool
        One flight: a bool; a batch: one per row.

    Example
    -------
    >>> import numpy as np
    >>> departed(np.array([0.0, 0.0, 25.0, 0.0, 0.0, 0.0, 0.0, 0.0, -100.0]))
    False
    >>> departed(np.array([[0.0, 0.0, 25.0, 0, 0, 0, 0, 0, -100.0], [0.0, 0.0, 0.5, 0, 0, 0, 0, 0, -100.0]])).tolist()
    [False, True]
    """
    x = np.asarray(x, float)
    if x.ndim == 1:  # one flight: Python floats (numpy's reductions cost microseconds on nine numbers)
        v = x.tolist()
        return not (all(map(math.isfinite, v)) and v[2] > 1.0 and abs(v[0]) <= _BANK_LIMIT_RAD and v[8] <= 0.0)
    return ~np.all(np.isfinite(x), axis=-1) | (x[..., 2] <= 1.0) | (np.abs(x[..., 0]) > _BANK_LIMIT_RAD) | \
        (x[..., 8] > 0.0)


def departure_message(t: float, x) -> str:
    """The summary's ``aborted`` text for a flight ended at ``t`` in state ``x``: ``"ground"`` when it has flown
    into the ground (the time is the summary's ``aborted_at_s``), else the departure and its state.

    Parameters
    ----------
    t : float
        The time the flight ended, s.
    x : array_like (9,)
        Its true state X then, SI (rad, m/s, rad/s, m with Z positive down).

    Returns
    -------
    str
        ``"ground"``, or ``"departure at t = ... s (state [...])"``.

    Example
    -------
    >>> departure_message(12.0, [0.0, 0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5])
    'ground'
    """
    x = np.asarray(x, float)
    if np.all(np.isfinite(x)) and x[8] > 0.0:
        return "ground"
    return f"departure at t = {t:.2f} s (state {x.round(3).tolist()})"


@dataclass
class LoopParts:
    """Everything a closed loop needs, built by ``fly`` (one flight) or ``fly_batch`` (a leading axis of N).

    ``gusts``: ``[(rows, generator)]``, the flights each Dryden generator
    blows on (built-in back-end; empty for JSBSim, whose turbulence is
    internal).  ``hooks``: one list of hooks per flight.

    Attributes
    ----------
    scenarios : list of Scenario
        The flights (one, or the N of a batch).
    backend : str
        ``"builtin"`` or ``"jsbsim"``; the wind is recorded on the built-in
        back-end only.
    plant : object
        The back-end's plant, trimmed and reset (a leading axis of N when
        ``batched``).
    sensors : Sensors
        The measurement model of X.
    accel : Accelerometer
        The accelerometer model.
    autopilot : object
        The autopilot, reset at the trim references.
    diagnosis : Diagnosis or None
        The diagnosis, reset; None to fly without one.
    injector : FaultInjector
        The actuator faults.
    x0 : numpy.ndarray
        The trim state X (9,), SI.
    u0 : numpy.ndarray
        The trim input (6,): throttle fraction, surfaces in rad.
    batched : bool
        Whether every piece carries a leading axis of N flights.
    gusts : list of tuple
        ``[(rows, generator)]``: the Dryden generators and the flights each
        blows on; default empty (no turbulence, or JSBSim).
    hooks : list of list, optional
        One list of hooks per flight; None (default) becomes empty lists.
    sensor_faults : SensorFaultInjector or None
        The sensor faults (one flight); default None.
    ftc : FaultTolerance or None
        The fault-tolerance supervisor (one flight, ``[ftc] reconfigure``);
        default None.
    gps : GpsAltimeter or None
        The sensor monitor's height reference; default None.
    """

    scenarios: list
    backend: str
    plant: object
    sensors: object
    accel: object
    autopilot: object
    diagnosis: object
    injector: object
    x0: np.ndarray
    u0: np.ndarray
    batched: bool
    gusts: list = field(default_factory=list)
    hooks: list = None
    sensor_faults: object = None
    ftc: object = None  # FaultTolerance (one flight) or None
    gps: object = None  # GpsAltimeter (the sensor monitor's height reference) or None

    def __post_init__(self):
        if self.hooks is None:
            self.hooks = [[] for _ in self.scenarios]


@dataclass
class LoopRecord:
    """What :func:`run_loop` flew: arrays with the parts' leading axis, each flight's length and end state.

    Attributes
    ----------
    t : numpy.ndarray
        The step times, s (n_max,), of the longest flight.
    arrays : dict of str to numpy.ndarray
        The recorded arrays named in :data:`RECORDED`, each ``(n_max, width)``
        (``(N, n_max, width)`` in a batch), SI; NaN where a flight did not
        write (no diagnosis, JSBSim's wind, after its end).
    n_steps : numpy.ndarray
        Each flight's number of recorded steps (int, (N,)).
    aborted : list of str or None
        Each flight's :func:`departure_message`, or None if it flew to its
        duration.
    ends : list of tuple
        Per flight, ``(autopilot, diagnosis)`` as they were when it ended.
    """

    t: np.ndarray
    arrays: dict
    n_steps: np.ndarray
    aborted: list
    ends: list  # per flight: (autopilot, diagnosis) as they were when the flight ended


class _PlantRow:
    """Flight ``i`` of a batched plant, as a hook sees it (its limits, its full state)."""

    def __init__(self, plant, i: int):
        self._plant, self._i = plant, i

    def __getattr__(self, name):
        return getattr(self._plant, name)

    def full_state(self):
        x = np.asarray(self._plant.full_state())
        return x.reshape(-1, x.shape[-1])[self._i]  # a batch of one gives its row unbatched


def run_loop(p: LoopParts) -> LoopRecord:
    """Fly the parts from their trim to each scenario's duration (or departure); see the module docstring.

    Parameters
    ----------
    p : LoopParts
        The flights' parts, trimmed and reset.

    Returns
    -------
    LoopRecord
        The recorded arrays and each flight's end.
    """
    scs, plant, ap, diag = p.scenarios, p.plant, p.autopilot, p.diagnosis
    N, dt = len(scs), plant.dt
    lead = (N,) if p.batched else ()
    hooks = p.hooks
    n_steps = np.array([int(round(sc.duration_s / dt)) for sc in scs])
    n_max = int(n_steps.max())
    # written at every step: what stays NaN is what a flight does not have (diagnosis, JSBSim's wind)
    rec = {k: np.full(lead + (n_max, w), np.nan) for k, w in RECORDED}
    t = np.arange(n_max) * dt
    cmds = [list(sc.commands) for sc in scs]
    ci = np.zeros(N, dtype=int)
    t_next = np.array([c[0].t_s if c else np.inf for c in cmds])
    t_due = float(t_next.min())  # the next reference command of any flight
    ref = np.tile([scs[0].airspeed_mps, scs[0].altitude_m, 0.0], (N, 1))
    aborted = [None] * N
    live = np.ones(N, dtype=bool)
    ends = [None] * N
    wind = np.zeros((N, 3))
    record_wind = p.backend == "builtin"
    row = (lambda i, k: (i, k)) if p.batched else (lambda i, k: (k,))

    def end(rows):
        for i in rows:
            ends[i] = (ap.flight(i), None if diag is None else diag.flight(i)) if p.batched else (ap, diag)
            live[i] = False
        return int(n_steps[live].min()) if live.any() else n_max  # the next step at which a flight ends

    for i, sc in enumerate(scs):
        call_hooks(hooks[i], "on_start", FlightStart(
            scenario=sc, backend=p.backend, dt=dt, n_steps=int(n_steps[i]), x0=np.asarray(p.x0, float),
            u0=np.asarray(p.u0, float), diagnosis=diag, plant=_PlantRow(plant, i) if p.batched else plant))
    any_hooks = any(hooks)
    u_prev = None
    next_end = int(n_steps.min())
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # departed flights of a batch fly on
        for k in range(n_max):
            tk = t[k]
            if k >= next_end:
                next_end = end(np.flatnonzero(live & (n_steps <= k)))
                if not live.any():
                    break
            for i in (np.flatnonzero(t_next <= tk + 1e-9) if t_due <= tk + 1e-9 else ()):
                while ci[i] < len(cmds[i]) and cmds[i][ci[i]].t_s <= tk + 1e-9:
                    c = cmds[i][ci[i]]
                    ap.set_reference(c.airspeed_mps, c.altitude_m, None if c.bank_deg is None
                                     else math.radians(c.bank_deg), **({"flights": [i]} if p.batched else {}))
                    ref[i] = ap.target[i] if p.batched else ap.target
                    ci[i] += 1
                t_next[i] = cmds[i][ci[i]].t_s if ci[i] < len(cmds[i]) else np.inf
                t_due = float(t_next.min())
            if p.gusts:
                for rows, g in p.gusts:
                    wind[rows] = g.step()
                plant.set_wind_body(wind)
            if record_wind:
                rec["wind_body"][..., k, :] = wind if p.batched else wind[0]
            x = np.asarray(plant.state(), float).reshape(lead + (9,))
            gone = np.flatnonzero(live & departed(x)) if p.batched else (np.zeros(1, int) if departed(x) else ())
            if len(gone):
                for i in gone:
                    aborted[i] = departure_message(tk, x[i] if p.batched else x)
                    n_steps[i] = k
                next_end = end(gone)
                if not live.any():
                    break
            y = p.sensors.measure(x, tk)
            f_meas = p.accel.measure(np.asarray(plant.specific_force()).reshape(lead + (3,)), tk)
            if p.sensor_faults:
                y, f_meas = p.sensor_faults.apply(tk, y, f_meas)
            pos = np.asarray(plant.actuator_positions()).reshape(lead + (6,))
            if diag is not None:
                h_gps = None if p.gps is None else p.gps.measure(x, tk)
                u_hat, r, mu = diag.step(tk, y, u_prev, f_x=f_meas[..., 0], f=f_meas, h_gps=h_gps)
                rec["u_expected"][..., k, :], rec["u_hat"][..., k, :] = diag.servo.position, u_hat
                rec["residual"][..., k, :], rec["mu"][..., k, :] = r, mu
                rec["x_used"][..., k, :] = y_used = diag.y_used
            else:
                u_hat, y_used = None, y
            if p.ftc is not None:
                p.ftc.step(tk, diag, u_hat, ap)
            u_bar = ap.update(y_used)
            if diag is not None:  # active isolation's excitation, after the law and before the actuators
                u_bar = diag.excite(u_bar)
            u_applied = p.injector.apply(tk, u_bar, pos)
            plant.set_commands(u_applied)
            u_prev = u_bar
            rec["x_true"][..., k, :], rec["x_meas"][..., k, :], rec["accel_meas"][..., k, :] = x, y, f_meas
            rec["u_cmd"][..., k, :], rec["u_bar"][..., k, :], rec["u_applied"][..., k, :] = ap.u, u_bar, u_applied
            rec["u_pos"][..., k, :] = pos
            rec["reference"][..., k, :] = ref if p.batched else ref[0]
            rec["reference_filtered"][..., k, :] = ap.reference
            if any_hooks:
                for i in np.flatnonzero(live):
                    if hooks[i]:
                        call_hooks(hooks[i], "on_step", _sample(rec, row(i, k), k, tk, diag, i, p.ftc))
            plant.step(1)
    end(np.flatnonzero(live))
    return LoopRecord(t=t, arrays=rec, n_steps=n_steps, aborted=aborted, ends=ends)


def _sample(rec, ix, k, tk, diag, i, ftc=None) -> StepSample:
    """Flight ``i``'s :class:`StepSample` at step ``k`` (``ix``: its index into the recorded arrays)."""
    has = diag is not None
    det, iso, iso_t, cands = diag.logic.events_of(i) if has else (None, None, None, ())
    return StepSample(k=k, t=float(tk), x_true=rec["x_true"][ix], x_meas=rec["x_meas"][ix],
                      accel_meas=rec["accel_meas"][ix], u_bar=rec["u_bar"][ix], u_applied=rec["u_applied"][ix],
                      u_pos=rec["u_pos"][ix], u_hat=rec["u_hat"][ix] if has else None,
                      residual=rec["residual"][ix] if has else None, mu=rec["mu"][ix] if has else None,
                      detected_at_s=det, isolated=iso, isolated_at_s=iso_t, candidates=tuple(cands),
                      ftc_mode="nominal" if ftc is None else ftc.mode,
                      held=diag.held_of(i) if has else (),
                      probes=tuple(diag.active.probes_of(i)) if has and diag.active is not None else ())
