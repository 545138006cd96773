"""Closed-loop runtime: one flight of a scenario, ``fly(sc)``, and what is shared with batches.

``fly`` builds the plant (either back-end), the autopilot (gain schedule),
the trim, the diagnosis, the sensors and the fault injector, and flies them
with the one closed-loop step of :mod:`uav_fdi.runtime.closed_loop` (which
:func:`~uav_fdi.runtime.batch.fly_batch` uses too, with a leading axis).

Recorded (one row per step, SI, radians): ``t``, ``x_true``, ``x_meas``,
``u_cmd`` (unsaturated), ``u_bar`` (saturated, sent), ``u_pos`` (true
actuator positions at ``t_k``), ``reference`` (commanded airspeed m/s,
altitude m, bank rad), ``reference_filtered`` (after the prefilter) and
``wind_body`` (built-in gusts, m/s; NaN on JSBSim, whose turbulence is
internal), ``accel_meas`` (the accelerometer: measured body specific force, m/s^2),
``x_used`` (the measurements the observers and the autopilot used: ``x_meas``, or the sensor
monitor's reconstruction once it has isolated a sensor; NaN without a diagnosis).

Tracking figures use the true state against the commanded (step)
reference, only at times when the last command (or the start) is at least
:data:`SETTLE_S` old -- except at the start, which is trimmed: the window
before the first command counts from t = 0.

Logs: ``<log_dir>/<name>-<backend>-<UTC time>[-k].npz`` (arrays + their
names and units) and a ``.json`` summary beside it; an existing file is
never overwritten (exclusive create, then a numeric suffix).

Example
-------
>>> from uav_fdi.runtime.scenario import parse_scenario
>>> s = parse_scenario({"name": "doc", "duration_s": 1.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}})
>>> r = fly(s, write_log=False)
>>> r.x_true.shape
(100, 9)
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import json
import math
import pickle
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uav_fdi import __version__
from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.design_cache import cached
from uav_fdi.dynamics.interface import INPUT_UNITS, STATE_NAMES, STATE_UNITS
from uav_fdi.errors import UserInputError
from uav_fdi.runtime.closed_loop import RECORDED, LoopParts, departed, departure_message, run_loop
from uav_fdi.runtime.hooks import call_hooks
from uav_fdi.runtime.scenario import ACCEL_BIAS_KEYS, BIAS_KEYS, Scenario
from uav_fdi.validation import writable_folder

__all__ = ["FlightResult", "fly", "flight_summary", "write_flight_log", "check_log_dir", "log_stem", "build_plant",
           "trim_plant", "build_autopilot", "loop_results", "check_calibrated", "build_diagnosis",
           "SETTLE_S", "tracking_errors", "sensor_bias", "accel_bias", "departed", "departure_message",
           "RECORDED"]

#: Settling allowance after each command before tracking errors count, s.
SETTLE_S = 15.0
_BIAS_SCALE = np.array([math.pi / 180] * 2 + [1.0] + [math.pi / 180] * 5 + [1.0])
_BIAS_SCALE[8] = -1.0  # Z_m bias given as a height bias: Z = -h


@dataclass
class FlightResult:
    """A flown scenario: recorded arrays, summary, log paths.

    Every array has one row per recorded step (n rows: fewer than the
    duration's steps after a departure), SI, radians; actuator arrays are
    (n, 6): throttle as a fraction, surfaces in rad.

    Attributes
    ----------
    scenario : Scenario
        The scenario flown.
    backend : str
        The back-end it was flown on, ``"builtin"`` or ``"jsbsim"``.
    t : numpy.ndarray
        The step times (n,), s.
    x_true : numpy.ndarray
        The true state X (n, 9): rad, m/s, rad/s, m (Z positive down).
    x_meas : numpy.ndarray
        The measured state (n, 9), same units.
    u_cmd : numpy.ndarray
        The autopilot's unsaturated command (n, 6).
    u_bar : numpy.ndarray
        The saturated command sent (n, 6).
    u_pos : numpy.ndarray
        The true actuator positions (n, 6).
    reference : numpy.ndarray
        The commanded references (n, 3): airspeed m/s, altitude m, bank rad.
    reference_filtered : numpy.ndarray
        The references after the autopilot's prefilter (n, 3), same units.
    wind_body : numpy.ndarray
        The built-in back-end's gusts in body axes (n, 3), m/s; NaN on JSBSim.
    u_applied : numpy.ndarray, optional
        What reached the actuators after fault injection (n, 6).
    u_expected : numpy.ndarray, optional
        The diagnosis' servo model of the healthy positions (n, 6); NaN
        without a diagnosis.
    u_hat : numpy.ndarray, optional
        The estimated actuator positions (n, 6); NaN without a diagnosis.
    residual : numpy.ndarray, optional
        The residuals (n, 6); NaN without a diagnosis.
    mu : numpy.ndarray, optional
        The per-actuator fault flags, 0/1 (n, 6); NaN without a diagnosis.
    accel_meas : numpy.ndarray, optional
        The measured body specific force (n, 3), m/s^2.
    x_used : numpy.ndarray, optional
        The measurements the observers and the autopilot used (n, 9); NaN
        without a diagnosis.
    diagnosis : Diagnosis or None
        The flight's diagnosis as it ended; None without one.
    summary : dict
        The JSON summary (:func:`flight_summary`, plus the wall time, the log
        paths and the FTC entries).
    log_path, summary_path : pathlib.Path or None
        The ``.npz`` log and the ``.json`` summary written; None when no log
        was written.
    autopilot : object
        The autopilot as it ended.
    """

    scenario: Scenario
    backend: str
    t: np.ndarray
    x_true: np.ndarray
    x_meas: np.ndarray
    u_cmd: np.ndarray
    u_bar: np.ndarray
    u_pos: np.ndarray
    reference: np.ndarray
    reference_filtered: np.ndarray
    wind_body: np.ndarray
    u_applied: np.ndarray = None
    u_expected: np.ndarray = None
    u_hat: np.ndarray = None
    residual: np.ndarray = None
    mu: np.ndarray = None
    accel_meas: np.ndarray = None
    x_used: np.ndarray = None
    diagnosis: object = field(default=None, repr=False)
    summary: dict = field(default_factory=dict)
    log_path: Path | None = None
    summary_path: Path | None = None
    autopilot: object = field(default=None, repr=False)

    @property
    def altitude_m(self) -> np.ndarray:
        return -self.x_true[:, 8]


def sensor_bias(sc: Scenario) -> np.ndarray:
    """The scenario's fixed sensor biases as a nine-state vector (SI; ``Z_m`` given as a height).

    Parameters
    ----------
    sc : Scenario
        The scenario; its ``sensor_bias`` holds user units (deg, m/s, deg/s,
        m of height), keyed as ``BIAS_KEYS``.

    Returns
    -------
    numpy.ndarray
        The biases of X (9,): rad, m/s, rad/s, m of Z (the sign of a height
        bias flipped).
    """
    bias = np.zeros(9)
    for k, v in sc.sensor_bias.items():
        if k in BIAS_KEYS:
            i = BIAS_KEYS.index(k)
            bias[i] = v * _BIAS_SCALE[i]
    return bias


def accel_bias(sc: Scenario) -> np.ndarray:
    """The scenario's fixed accelerometer biases (3,), m/s^2.

    Parameters
    ----------
    sc : Scenario
        The scenario; its ``sensor_bias`` keys ``ACCEL_BIAS_KEYS``, m/s^2
        (absent: 0).

    Returns
    -------
    numpy.ndarray
        The body-axis biases (3,), m/s^2.
    """
    return np.array([float(sc.sensor_bias.get(k, 0.0)) for k in ACCEL_BIAS_KEYS])


def build_plant(sc: Scenario, backend: str):
    """(plant, gust generator or None) for a scenario on a back-end.

    Parameters
    ----------
    sc : Scenario
        The scenario (aircraft, loop rate, turbulence, seed, trim).
    backend : str
        ``"builtin"`` (with a Dryden gust generator when the scenario has
        turbulence) or ``"jsbsim"`` (turbulence internal, no generator).

    Returns
    -------
    tuple
        ``(plant, gust)``; ``gust`` is None without turbulence and on JSBSim.
    """
    if backend == "builtin":
        from uav_fdi.dynamics.builtin import BuiltinBackend
        from uav_fdi.dynamics.turbulence import DrydenTurbulence

        plant = BuiltinBackend(sc.aircraft, rate_hz=sc.rate_hz)
        gust = None
        if sc.turbulence != "none":
            gust = DrydenTurbulence(sc.turbulence, sc.airspeed_mps, sc.altitude_m, plant.dt, n=1,
                                    seed=np.random.default_rng([sc.seed, 1]))
        return plant, gust
    if backend == "jsbsim":
        try:
            from uav_fdi.dynamics.jsbsim_backend import JSBSimBackend
        except ImportError as exc:
            raise UserInputError(f"backend: the JSBSim back-end is not available ({exc}); use --backend builtin") \
                from None
        return JSBSimBackend(sc.aircraft, rate_hz=sc.rate_hz, turbulence=sc.turbulence, seed=sc.seed), None
    raise UserInputError(f"backend: unknown back-end {backend!r}; choose 'builtin' or 'jsbsim'")


def check_calibrated(sc: Scenario) -> None:
    """Refuse, before anything is written, a scenario whose diagnosis would run on placeholder thresholds.

    :class:`~uav_fdi.errors.UserInputError` unless the scenario's aircraft has its own calibration, its
    diagnosis is off, or it says ``[diagnosis] uncalibrated = true``
    (:func:`~uav_fdi.diagnosis.config.require_calibration`; :func:`fly` checks the same when it builds the
    diagnosis).

    Parameters
    ----------
    sc : Scenario
        A parsed scenario.
    """
    from uav_fdi.diagnosis.config import load_fdi_defaults, require_calibration, with_overrides

    require_calibration(with_overrides(load_fdi_defaults(sc.aircraft), sc.extensions.get("diagnosis", {})),
                        sc.aircraft)


def build_diagnosis(sc: Scenario, plant, x0, u0, config=None):
    """The flight's :class:`~uav_fdi.diagnosis.monitor.Diagnosis` (None if disabled).

    The observers are designed on the plant's own linear model at the
    scenario's trim (finite differences about ``x0``, ``u0``).  ``config``
    replaces the aircraft's committed defaults (``fdi.toml``), e.g. while
    calibrating; the scenario's ``[diagnosis]`` switches apply on top.

    Parameters
    ----------
    sc : Scenario
        The scenario (its aircraft, trim and ``[diagnosis]`` switches).
    plant : Backend
        The flight's back-end, linearised about the trim.
    x0, u0 : ndarray
        The trim's state and inputs.
    config : DiagnosisConfig, optional
        The settings to use instead of the aircraft's own (no calibration check: the caller's choice).
    """
    from uav_fdi.diagnosis.config import load_fdi_defaults, require_calibration, with_overrides
    from uav_fdi.diagnosis.monitor import Diagnosis
    from uav_fdi.linear.linearize import linearize
    from uav_fdi.linear.trim import TrimPoint

    base = load_fdi_defaults(plant.ac.folder) if config is None else config
    cfg = with_overrides(base, sc.extensions.get("diagnosis", {}))
    if config is None:  # a configuration given by the caller (a calibration, a study) is the caller's
        require_calibration(cfg, plant.ac.folder)
    if not cfg.enabled:
        return None
    run_cfg = cfg
    if cfg.estimator == "smo":
        from uav_fdi.diagnosis.smo_residuals import smo_config, smo_diagnosis

        run_cfg = smo_config(cfg)
    elif cfg.estimator == "sosm":
        from uav_fdi.diagnosis.sosm_residuals import sosm_config, sosm_diagnosis

        run_cfg = sosm_config(cfg)

    def design():
        tp = TrimPoint(aircraft=plant.ac.name, backend=plant.name, airspeed_mps=sc.airspeed_mps,
                       altitude_m=sc.altitude_m, bank_rad=0.0, x=np.asarray(x0, float), u=np.asarray(u0, float),
                       psi_dot_rad_s=0.0)
        # from the trim itself, not from whatever the plant did before: JSBSim's finite differences
        # differ by ~3e-10 between a just-trimmed FDM and a fresh one (a trim from the cache leaves it fresh)
        plant.reset(x0, u0)
        lm = linearize(plant, tp)
        if cfg.estimator == "smo":
            diag = smo_diagnosis(lm, plant.ac, sc.rate_hz, run_cfg)
        elif cfg.estimator == "sosm":
            diag = sosm_diagnosis(lm, plant.ac, sc.rate_hz, run_cfg)
        else:
            diag = Diagnosis(lm, plant.ac, sc.rate_hz, run_cfg)
        diag.reset(u0)
        return diag

    # the settings enter the key as their pickle's digest: DiagnosisConfig holds arrays and nested tables
    diag = cached("diagnosis", {**_depends_on(plant), "airspeed_mps": sc.airspeed_mps, "altitude_m": sc.altitude_m,
                                "rate_hz": sc.rate_hz, "x0": np.asarray(x0, float).tolist(),
                                "u0": np.asarray(u0, float).tolist(),
                                "config": hashlib.sha256(pickle.dumps(cfg, protocol=4)).hexdigest()},
                  design, files=[plant.ac.folder])
    # the settings object itself, as without the cache (the cached design was built from an equal one)
    diag.config = run_cfg
    return diag


def _depends_on(plant) -> dict:
    """What a design on ``plant`` depends on besides its parameters: back-end, step and library versions."""
    # the parameters as loaded too, not only their files: a caller may fly a plant with edited parameters
    out = {"backend": plant.name, "aircraft": plant.ac.name, "dt": plant.dt, "numpy": np.__version__,
           "parameters": hashlib.sha256(pickle.dumps(plant.ac, protocol=4)).hexdigest()}
    if plant.name == "jsbsim":
        import jsbsim

        out["jsbsim"] = jsbsim.__version__
    return out


def trim_plant(plant, airspeed_mps, altitude_m):
    """Trim (x, u) of the plant, straight and level (from the design cache, :mod:`uav_fdi.design_cache`).

    The plant's state afterwards is not the trim: callers ``reset`` it (a JSBSim reset rebuilds the FDM).

    Parameters
    ----------
    plant : Backend
        The back-end to trim.
    airspeed_mps : float
        Trim airspeed, m/s.
    altitude_m : float
        Trim altitude, m.

    Returns
    -------
    tuple of numpy.ndarray
        ``(x, u)``: the trim state X (9,), SI, and input (6,).
    """
    return cached("trim", {**_depends_on(plant), "airspeed_mps": float(airspeed_mps), "altitude_m": float(altitude_m)},
                  lambda: _trim_plant(plant, airspeed_mps, altitude_m), files=[plant.ac.folder])


def _trim_plant(plant, airspeed_mps, altitude_m):
    if plant.name == "jsbsim":
        from uav_fdi.linear.jsbsim_trim import trim_jsbsim

        out = trim_jsbsim(plant, airspeed_mps, altitude_m, 0.0)
        return (out[0], out[1]) if isinstance(out, tuple) else (out.x, out.u)
    from uav_fdi.linear.trim import trim

    tp = trim(plant, airspeed_mps, altitude_m, 0.0)
    return tp.x, tp.u


def _schedule_speeds(sc: Scenario):
    return sorted({sc.airspeed_mps, *(c.airspeed_mps for c in sc.commands if c.airspeed_mps is not None)})


def build_autopilot(sc: Scenario, plant):
    """Autopilot for the scenario; returns (autopilot, schedule description).

    Parameters
    ----------
    sc : Scenario
        The scenario: its ``schedule`` (``"auto"``, ``"trim-files"`` or
        ``"backend"``), airspeed loop, trim and commanded airspeeds.
    plant : Backend
        The flight's back-end, on which the gains are designed.

    Returns
    -------
    tuple
        ``(autopilot, schedule)``: the autopilot and a dict describing its
        gain schedule (the summary's ``gain_schedule``).
    """
    from uav_fdi.control.autopilot import SCHEDULE_AIRSPEEDS_MPS, TRIM_DIR, Autopilot
    from uav_fdi.linear.linearize import trim_file_name

    files = [TRIM_DIR / trim_file_name(plant.name, v, 100.0) for v in SCHEDULE_AIRSPEEDS_MPS]
    speeds = _schedule_speeds(sc)
    in_range = SCHEDULE_AIRSPEEDS_MPS[0] <= speeds[0] and speeds[-1] <= SCHEDULE_AIRSPEEDS_MPS[-1]
    usable = all(f.is_file() for f in files) and sc.altitude_m == 100.0 and sc.aircraft == "aerosonde"
    mode = sc.schedule
    if mode == "trim-files" and not usable:
        raise UserInputError(
            f"controller.schedule: 'trim-files' needs trim/{plant.name}_{{20,25,30}}mps_100m.json, aircraft "
            "'aerosonde' and trim.altitude_m = 100; use schedule = \"backend\" (or \"auto\")"
        )
    # the default design keeps its cache key and schedule description; another airspeed loop is in both
    loop = {} if sc.airspeed_loop == "throttle" else {"airspeed_loop": sc.airspeed_loop}
    if mode == "trim-files" or (mode == "auto" and usable and in_range):
        ap = cached("autopilot", {**_depends_on(plant), "source": "trim-files", **loop},
                    lambda: Autopilot.from_trim_files(plant.name, dt=plant.dt, aircraft=plant.ac, **loop),
                    files=[plant.ac.folder, *files])
        return ap, {"source": "trim-files", "airspeeds_mps": list(SCHEDULE_AIRSPEEDS_MPS),
                    "files": [f.name for f in files], **loop}
    ap = cached("autopilot", {**_depends_on(plant), "source": "backend", "airspeeds_mps": speeds,
                              "altitude_m": sc.altitude_m, **loop},
                lambda: Autopilot.for_backend(plant, sc.altitude_m, airspeeds=speeds, dt=plant.dt, **loop),
                files=[plant.ac.folder])
    return ap, {"source": "backend", "airspeeds_mps": speeds, "altitude_m": sc.altitude_m, **loop}


def tracking_errors(t, x_true, reference, command_times, settle_s=SETTLE_S) -> dict:
    """Max |true - commanded| per channel over the settled windows (None if no window).

    Parameters
    ----------
    t : numpy.ndarray
        The step times (n,), s.
    x_true : numpy.ndarray
        The true states X (n, 9), SI (Z positive down).
    reference : numpy.ndarray
        The commanded references (n, 3): airspeed m/s, altitude m, bank rad.
    command_times : sequence of float
        The times of the scenario's commands, s; before the first, the
        trimmed start counts.
    settle_s : float, optional
        How long after each command the errors start to count, s (default
        :data:`SETTLE_S`, 15 s).

    Returns
    -------
    dict
        ``airspeed_mps`` (m/s), ``altitude_m`` (m), ``bank_deg`` (deg).
    """
    age = np.full(t.shape, np.inf)
    for tc in command_times:
        age = np.where(t >= tc - 1e-12, t - tc, age)
    ok = age >= settle_s - 1e-9
    if command_times:
        ok |= t < min(command_times) - 1e-12
    else:
        ok[:] = True

    def mx(a):
        return float(np.max(np.abs(a[ok]))) if ok.any() else None

    bank = mx(np.degrees(x_true[:, 0] - reference[:, 2]))
    return {
        "airspeed_mps": mx(x_true[:, 2] - reference[:, 0]),
        "altitude_m": mx(-x_true[:, 8] - reference[:, 1]),
        "bank_deg": bank,
    }


#: Longest file-name stem taken from a flight's name (the file names stay well below 255 bytes).
MAX_STEM = 100


def log_stem(name: str) -> str:
    """The file-name-safe stem of a flight name: ``[A-Za-z0-9_-]``, at most :data:`MAX_STEM` characters.

    A longer name is cut and gets 8 hex digits of its SHA-256, so two long names stay apart.

    Parameters
    ----------
    name : str
        The flight's (scenario's) name.

    Returns
    -------
    str
        The stem; ``"flight"`` for an empty name.

    >>> log_stem("climb and turn")
    'climb_and_turn'
    """
    safe = "".join(ch if (ch.isascii() and ch.isalnum()) or ch in "-_" else "_" for ch in name) or "flight"
    if len(safe) > MAX_STEM:
        safe = safe[:MAX_STEM - 9] + "-" + hashlib.sha256(name.encode()).hexdigest()[:8]
    return safe


def check_log_dir(log_dir=None) -> Path:
    """The log folder (default ``logs/``), created and checked writable; call it before flying.

    Parameters
    ----------
    log_dir : str or os.PathLike or None, optional
        The folder; None (default): ``logs/`` in the working folder.

    Returns
    -------
    pathlib.Path
        The folder.
    """
    return writable_folder(Path("logs") if log_dir is None else Path(log_dir), "--log-dir")


def _unique_stem(log_dir: Path, base: str) -> tuple[Path, Path]:
    k = 0
    while True:
        stem = base if k == 0 else f"{base}-{k}"
        npz, js = log_dir / f"{stem}.npz", log_dir / f"{stem}.json"
        try:
            fh = open(npz, "xb")  # exclusive: never overwrite
        except FileExistsError:
            k += 1
            continue
        if js.exists():
            fh.close()
            npz.unlink()
            k += 1
            continue
        fh.close()
        return npz, js


def write_flight_log(res: FlightResult, log_dir=None) -> None:
    """Write the flight's ``.npz`` time series and ``.json`` summary into ``log_dir`` (default ``logs/``).

    The ``.npz`` holds the arrays, their column names with units, the scenario
    document and the package version; nothing existing is overwritten.

    Parameters
    ----------
    res : FlightResult
        The flown scenario; its ``log_path``, ``summary_path`` and the
        summary's ``log`` and ``summary_file`` are set.
    log_dir : str or os.PathLike or None, optional
        The folder; None (default): ``logs/``.
    """
    log_dir = check_log_dir(log_dir)
    try:
        _write_log(res, log_dir)
    except OSError as exc:
        raise UserInputError(f"--log-dir: cannot write the flight's log into {log_dir} ({exc.strerror or exc}); "
                             "free space or give another --log-dir") from None


def _write_log(res: FlightResult, log_dir: Path) -> None:
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    safe = log_stem(res.scenario.name)
    npz, js = _unique_stem(log_dir, f"{safe}-{res.backend}-{stamp}")
    columns = {
        "t": ["t (s)"],
        "x_true": [f"{n} ({u})" for n, u in zip(STATE_NAMES, STATE_UNITS)],
        "x_meas": [f"{n} ({u})" for n, u in zip(STATE_NAMES, STATE_UNITS)],
        "u_cmd": [f"{n} ({u})" for n, u in zip(ACTUATOR_NAMES, INPUT_UNITS)],
        "u_bar": [f"{n} ({u})" for n, u in zip(ACTUATOR_NAMES, INPUT_UNITS)],
        "u_pos": [f"{n} ({u})" for n, u in zip(ACTUATOR_NAMES, INPUT_UNITS)],
        "reference": ["airspeed (m/s)", "altitude (m)", "bank (rad)"],
        "reference_filtered": ["airspeed (m/s)", "altitude (m)", "bank (rad)"],
        "wind_body": ["u_gust (m/s)", "v_gust (m/s)", "w_gust (m/s)"],
        "accel_meas": ["f_x (m/s^2)", "f_y (m/s^2)", "f_z (m/s^2)"],
    }
    inputs = [f"{n} ({u})" for n, u in zip(ACTUATOR_NAMES, INPUT_UNITS)]
    arrays = dict(t=res.t, x_true=res.x_true, x_meas=res.x_meas, u_cmd=res.u_cmd, u_bar=res.u_bar, u_pos=res.u_pos,
                  reference=res.reference, reference_filtered=res.reference_filtered, wind_body=res.wind_body,
                  accel_meas=res.accel_meas)
    for key in ("u_applied", "u_expected", "u_hat", "residual"):
        arrays[key] = getattr(res, key)
        columns[key] = inputs
    arrays["mu"] = res.mu
    columns["mu"] = [f"mu_{n} (0/1)" for n in ACTUATOR_NAMES]
    if res.diagnosis is not None and getattr(res.diagnosis, "sensors", None) is not None:
        arrays["x_used"] = res.x_used  # the measurements as the sensor monitor reconstructed them
        columns["x_used"] = columns["x_meas"]
    with open(npz, "wb") as fh:
        np.savez_compressed(fh, columns=np.array(json.dumps(columns)),
                            scenario=np.array(json.dumps(res.scenario.document, default=str)),
                            package_version=np.array(__version__), **arrays)
    res.log_path, res.summary_path = npz, js
    res.summary["log"] = str(npz)
    res.summary["summary_file"] = str(js)
    with open(js, "x") as fh:
        fh.write(json.dumps(res.summary, indent=2) + "\n")


def flight_summary(res: FlightResult, sched: dict, aborted, faults) -> dict:
    """The JSON summary of a flown scenario (``wall_time_s`` left None).

    Parameters
    ----------
    res : FlightResult
        The flown scenario, arrays filled.
    sched : dict
        The autopilot's gain schedule (from :func:`build_autopilot`).
    aborted : str or None
        Why the flight ended early (:func:`departure_message`); None if it
        flew its duration.
    faults : tuple of Fault
        The scenario's actuator faults.

    Returns
    -------
    dict
        The summary (tracking errors, saturation, command ranges in throttle
        fraction and deg, and the diagnosis' metrics when it ran).
    """
    sc, t, n = res.scenario, res.t, len(res.t)
    dt = 1.0 / sc.rate_hz
    diag = res.diagnosis
    sat = np.abs(res.u_cmd - res.u_bar) > 0
    summary = {
        "scenario": sc.name,
        "scenario_file": None if sc.path is None else str(sc.path),
        "backend": res.backend,
        "aircraft": sc.aircraft,
        "package_version": __version__,
        "duration_s": float(n * dt),
        "rate_hz": sc.rate_hz,
        "seed": sc.seed,
        "turbulence": sc.turbulence,
        "sensor_noise": sc.sensor_noise,
        "settle_window_s": SETTLE_S,
        "max_abs_tracking_error": tracking_errors(t, res.x_true, res.reference, [c.t_s for c in sc.commands]),
        "saturated_fraction": {a: float(sat[:, i].mean()) if n else 0.0 for i, a in enumerate(ACTUATOR_NAMES)},
        "command_range": {
            a: ([float(res.u_bar[:, i].min()), float(res.u_bar[:, i].max())] if i == 0 else
                [math.degrees(res.u_bar[:, i].min()), math.degrees(res.u_bar[:, i].max())]) if n else None
            for i, a in enumerate(ACTUATOR_NAMES)
        },
        "command_range_units": "throttle 0..1, surfaces deg",
        "gain_schedule": sched,
        "aborted": aborted,
        "wall_time_s": None,
    }
    if diag is not None:
        from uav_fdi.diagnosis.metrics import flight_metrics, sensor_metrics

        sensor_faults = sc.extensions.get("sensor_fault", ())
        summary.update(flight_metrics(t, res.u_pos, res.u_expected, res.u_hat, diag.logic, faults,
                                      diag.config.table, onset_faults=sensor_faults,
                                      probes=diag.active.probes_of(0) if diag.active is not None else (),
                                      candidates_time_s=diag.candidates_time_s[0]))
        if diag.sensors is not None:
            summary.update(sensor_metrics(summary, diag.sensors.report(), t, res.x_true, res.x_used,
                                          sensor_faults))
        summary["calibrated"] = diag.config.calibrated
        summary["correction"] = diag.config.correction
        summary["corrected_at_s"] = diag.corrected_at_s
        summary["thresholds"] = diag.config.thresholds.tolist()
    elif faults:
        summary["faults"] = [f.to_dict() for f in faults]
    sensor_faults = sc.extensions.get("sensor_fault", ())
    if sensor_faults:
        summary["sensor_faults"] = [f.to_dict() for f in sensor_faults]
    return summary


def build_ftc(sc: Scenario, plant):
    """The scenario's fault-tolerance supervisor (``[ftc] reconfigure = true``), or None."""
    st = sc.extensions.get("ftc")
    if st is None or not st.reconfigure:
        return None
    from uav_fdi.linear.linearize import linearize
    from uav_fdi.linear.trim import make_backend
    from uav_fdi.runtime.ftc import FaultTolerance

    design = make_backend("builtin", sc.aircraft, rate_hz=sc.rate_hz)

    def diagnosis_model(tp):
        """The flight's own back-end linearised about the fault trim (JSBSim: another instance, not the plant)."""
        own = design if plant.name == "builtin" else make_backend(plant.name, sc.aircraft, rate_hz=sc.rate_hz)
        return linearize(own, dataclasses.replace(tp, backend=plant.name))

    return FaultTolerance(st, design, sc.altitude_m, plant.dt, diagnosis_model=diagnosis_model)


def ftc_summary(res, ftc) -> dict:
    """``ftc_mode``, ``reconfigured_at_s``, the plan and ``post_fault_tracking`` (also without reconfiguration)."""
    from uav_fdi.runtime.ftc import SETTLE_AFTER_S, post_fault_tracking

    out = ftc.report() if ftc is not None else {"ftc_mode": "nominal", "reconfigured_at_s": None,
                                                "conservative_at_s": None, "ftc_events": [], "ftc_limited": None}
    s = res.summary
    start = next((v for v in (out["reconfigured_at_s"], out["conservative_at_s"], s.get("isolation_time_s"))
                  if v is not None), None)
    if start is None:
        onsets = [f.t_s for f in res.scenario.extensions.get("fault", ())]
        start = min(onsets) if onsets else None
    plan = out.get("reconfiguration") or {}
    out["post_fault_tracking"] = post_fault_tracking(
        res.t, res.x_true, res.reference_filtered, None if start is None else start + SETTLE_AFTER_S,
        bank_command_times=[c.t_s for c in res.scenario.commands if c.bank_deg is not None], bank_offset_rad=math.radians(plan.get("trim_bank_deg", 0.0)), track_height=out["ftc_mode"] != "glide")
    return out


def loop_results(parts: LoopParts, record, sched: dict, wall_time_s: float) -> list:
    """One :class:`FlightResult` per flight of a flown loop (summary filled, ``on_finish`` hooks called).

    The arrays are views into the loop's record, cut at each flight's length.

    Parameters
    ----------
    parts : LoopParts
        The parts that were flown.
    record : LoopRecord
        What :func:`~uav_fdi.runtime.closed_loop.run_loop` recorded.
    sched : dict
        The autopilot's gain schedule (from :func:`build_autopilot`).
    wall_time_s : float
        Each flight's wall time, s (the summary's ``wall_time_s``).

    Returns
    -------
    list of FlightResult
        One per scenario of ``parts``, in order.
    """
    out = []
    for i, sc in enumerate(parts.scenarios):
        n = int(record.n_steps[i])
        ix = (i,) if parts.batched else ()
        ap, diag = record.ends[i]
        res = FlightResult(scenario=sc, backend=parts.backend, t=record.t[:n], autopilot=ap, diagnosis=diag,
                           **{k: a[ix][:n] for k, a in record.arrays.items()})
        res.summary = flight_summary(res, sched, record.aborted[i], tuple(sc.extensions.get("fault", ())))
        # when a flight ended early (a departure, the ground): its figures above are up to then
        res.summary["aborted_at_s"] = None if record.aborted[i] is None else float(n * record.t[1])
        if "ftc" in sc.extensions:
            res.summary.update(ftc_summary(res, parts.ftc))
        res.summary["wall_time_s"] = wall_time_s
        call_hooks(parts.hooks[i], "on_finish", res)
        out.append(res)
    return out


def fly(sc: Scenario, backend: str | None = None, log_dir=None, write_log: bool = True,
        diagnosis_config=None, hooks=()) -> FlightResult:
    """Fly a scenario; returns the :class:`FlightResult` (log written unless ``write_log`` is False).

    ``diagnosis_config`` (a :class:`~uav_fdi.diagnosis.config.DiagnosisConfig`)
    replaces the aircraft's committed diagnosis defaults.  ``hooks`` are
    per-step observers (:mod:`uav_fdi.runtime.hooks`), e.g. a MAVLink status
    stream.  The recorded arrays are those of the module docstring.

    Parameters
    ----------
    sc : Scenario
        The scenario to fly.
    backend : str or None, optional
        ``"builtin"`` or ``"jsbsim"``; None (default): the scenario's own.
    log_dir : str or os.PathLike or None, optional
        Where the log goes; None (default): ``logs/``.  Checked writable
        before the flight.
    write_log : bool, optional
        Write the ``.npz`` and ``.json`` log (default True).
    diagnosis_config : DiagnosisConfig or None, optional
        Replaces the aircraft's diagnosis defaults (no calibration check);
        None (default): the aircraft's ``fdi.toml``.
    hooks : iterable, optional
        Per-step observers; default none.

    Returns
    -------
    FlightResult
        The flown scenario.
    """
    from uav_fdi.runtime.faults import FaultInjector
    from uav_fdi.runtime.sensor_faults import SensorFaultInjector
    from uav_fdi.runtime.sensors import Accelerometer, GpsAltimeter, Sensors

    backend = backend or sc.backend
    if write_log:  # before the flight: a flight is not flown for minutes and then lost at the write
        log_dir = check_log_dir(log_dir)
    faults = tuple(sc.extensions.get("fault", ()))  # onsets checked by parse_scenario
    wall0 = time.perf_counter()
    plant, gust = build_plant(sc, backend)
    ap, sched = build_autopilot(sc, plant)
    x0, u0 = trim_plant(plant, sc.airspeed_mps, sc.altitude_m)
    diag = build_diagnosis(sc, plant, x0, u0, diagnosis_config)
    if diag is not None and diag.sensors is not None:
        diag.sensors.set_noise(sc.sensor_noise)
    plant.reset(x0, u0)
    dt = plant.dt
    sensors = Sensors(noise=sc.sensor_noise, rate_hz=sc.sensor_rate_hz or sc.rate_hz, dt=dt,
                      seed=np.random.default_rng([sc.seed, 2]), bias=sensor_bias(sc))
    accel = Accelerometer(noise=sc.sensor_noise, rate_hz=sc.sensor_rate_hz or sc.rate_hz, dt=dt,
                          seed=np.random.default_rng([sc.seed, 3]), bias=accel_bias(sc))
    ap.reset(sc.airspeed_mps, sc.altitude_m, 0.0)
    parts = LoopParts(scenarios=[sc], backend=backend, plant=plant, sensors=sensors, accel=accel, autopilot=ap,
                      diagnosis=diag, injector=FaultInjector(faults, plant.ac.u_min, plant.ac.u_max), x0=x0, u0=u0,
                      batched=False, gusts=[] if gust is None else [(np.array([0]), gust)], hooks=[list(hooks)],
                      sensor_faults=SensorFaultInjector(sc.extensions.get("sensor_fault", ()),
                                                        seed=np.random.default_rng([sc.seed, 4])),
                      ftc=build_ftc(sc, plant),
                      gps=GpsAltimeter(noise=sc.sensor_noise, dt=dt, seed=np.random.default_rng([sc.seed, 5]))
                      if diag is not None and diag.sensors is not None else None)
    record = run_loop(parts)
    res = loop_results(parts, record, sched, round(time.perf_counter() - wall0, 3))[0]
    if write_log:
        write_flight_log(res, log_dir)
    else:
        res.summary["log"] = None
    return res
