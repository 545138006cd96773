"""Reader for ALFA flight sequences (the "processed" per-topic CSV layout).

A sequence is a folder ``<flight>/`` holding ``<flight>-<topic>.csv`` files
exported from the rosbags (Keipour, Mousaei & Scherer, IJRR 2021).  The reader
turns one folder into a :class:`FlightRecord`: every topic resampled on one
uniform time grid (default 10 Hz, the IMU rate) starting at the earliest
``%time`` over the topics, in SI units and body FRD / NED axes, with the
ground truth (failure type, failed actuators, onset).

Resampling is *causal*: a grid point takes the newest sample at or before it
(zero-order hold), so a detector run on the record never sees a future
sample.  Before a topic's first sample the value is NaN.

Conversions (from the dataset README):

* ``mavros-imu-data_raw`` is body FLU: y and z are negated for FRD.  The
  accelerometer gives the specific force (about -9.81 m/s^2 on z in level
  flight, once in FRD).
* ``mavros-nav_info-{roll,pitch,yaw}`` are degrees; converted to radians.
* ``mavros-local_position-velocity`` and ``mavros-wind_estimation`` are ENU;
  converted to NED (north = y, east = x, down = -z).
* ``mavros-rc-out`` is PWM in microseconds; channel 1 elevator, 2 throttle,
  3 rudder, 4 left aileron, 5 right aileron.
* The record start is the earliest ``%time`` over the CSVs of the folder
  (only the first data line of a topic not read is opened), as the dataset
  defines it, except the logged outputs (rc-out, vfr_hud): they are never
  opened when evaluating, so they do not set the start either, and a record
  is the same with or without them.
* ``mavros-nav_info-airspeed`` ``measured`` reads 0 from September 2018 on;
  such a record has ``airspeed_valid = False`` and its airspeed comes from the
  ground velocity minus the wind estimate.

Example
-------
>>> from uav_fdi.alfa.reader import excerpt_dir, read_flight
>>> rec = read_flight(excerpt_dir() / "carbonZ_2018-09-11-14-16-55_no_failure")
>>> rec.rate_hz
10.0
"""

from __future__ import annotations

import csv
import gzip
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uav_fdi.errors import UserInputError

__all__ = ["FlightRecord", "read_flight", "find_flights", "read_topic", "TOPICS", "OUTPUT_TOPICS",
           "ACTUATORS", "RC_CHANNELS", "pwm_to_unit", "excerpt_dir"]

#: Actuator names, in the order used everywhere in :mod:`uav_fdi.alfa`.
ACTUATORS = ("throttle", "aileron_left", "aileron_right", "elevator", "rudder")

#: rc-out channel of each actuator (0-based ``field.channelsN``).
RC_CHANNELS = {"elevator": 1, "throttle": 2, "rudder": 3, "aileron_left": 4, "aileron_right": 5}

#: Topic -> columns read (besides ``%time``).  ``failure_status-*`` are optional (ground truth).
TOPICS = {
    "mavros-imu-data_raw": ["field.angular_velocity.x", "field.angular_velocity.y", "field.angular_velocity.z",
                            "field.linear_acceleration.x", "field.linear_acceleration.y",
                            "field.linear_acceleration.z"],
    "mavros-nav_info-roll": ["field.commanded", "field.measured"],
    "mavros-nav_info-pitch": ["field.commanded", "field.measured"],
    "mavros-nav_info-yaw": ["field.commanded", "field.measured"],
    "mavros-nav_info-airspeed": ["field.commanded", "field.measured"],
    "mavros-local_position-velocity": ["field.twist.linear.x", "field.twist.linear.y", "field.twist.linear.z"],
    "mavros-wind_estimation": ["field.twist.linear.x", "field.twist.linear.y", "field.twist.linear.z"],
    "mavros-global_position-rel_alt": ["field.data"],
}

#: The logged outputs: read for identification only, never by the evaluation of a flight.
OUTPUT_TOPICS = {
    "mavros-rc-out": [f"field.channels{i}" for i in range(8)],
    "mavros-vfr_hud": ["field.airspeed", "field.groundspeed", "field.throttle", "field.altitude"],
}

FAILURE_TOPICS = ("engines", "aileron", "elevator", "rudder")

# failure_status value -> (ground-truth label, failed actuators)
_FAILURE_CODES = {
    ("engines", 1): ("engine", ("throttle",)),
    ("aileron", 1): ("aileron_right", ("aileron_right",)),
    ("aileron", 2): ("aileron_left", ("aileron_left",)),
    ("aileron", 3): ("aileron_left+aileron_right", ("aileron_left", "aileron_right")),
    ("elevator", 1): ("elevator", ("elevator",)),
    ("rudder", 1): ("rudder_zero", ("rudder",)),
    ("rudder", 2): ("rudder_left", ("rudder",)),
    ("rudder", 3): ("rudder_right", ("rudder",)),
}


def excerpt_dir() -> Path:
    """Folder of the ALFA excerpt shipped with the tests (``tests/data/alfa-excerpt``)."""
    return Path(__file__).resolve().parents[2] / "tests" / "data" / "alfa-excerpt"


def pwm_to_unit(pwm, channel: str):
    """PWM (µs) to the normalised command used by the models.

    Surfaces: ``(pwm - 1500) / 400`` (-1 .. 1 over 1100 .. 1900 µs).  Throttle:
    ``(pwm - 1100) / 600`` (0 off .. 1 at 1700 µs).

    Example
    -------
    >>> float(pwm_to_unit(1900.0, "rudder")), float(pwm_to_unit(1100.0, "throttle"))
    (1.0, 0.0)
    """
    pwm = np.asarray(pwm, dtype=float)
    if channel == "throttle":
        return (pwm - 1100.0) / 600.0
    return (pwm - 1500.0) / 400.0


def _topic_file(folder: Path, topic: str) -> Path:
    """``<flight>-<topic>.csv``, or its gzip-compressed ``.csv.gz`` (the shipped excerpt)."""
    plain = folder / f"{folder.name}-{topic}.csv"
    gz = plain.with_name(plain.name + ".gz")
    return gz if (gz.exists() and not plain.exists()) else plain


def read_topic(path: Path, columns) -> tuple[np.ndarray, np.ndarray]:
    """Read ``%time`` (ns) and the named columns of one topic CSV.

    Returns ``(time_ns int64 (K,), values float (K, len(columns)))``, sorted by time.
    Raises :class:`UserInputError` naming the file for a missing file, a
    missing column, an empty file or a non-numeric value.

    Example
    -------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.csv"
    >>> _ = p.write_text("%time,field.data\\n1000000000,2.5\\n")
    >>> t, v = read_topic(p, ["field.data"])
    >>> int(t[0]), float(v[0, 0])
    (1000000000, 2.5)
    """
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"alfa: topic file {path} is missing; a sequence folder needs "
                             f"<flight>-<topic>.csv for every topic read")
    try:
        opener = gzip.open if path.suffix == ".gz" else open
        with opener(path, "rt", newline="") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error, EOFError) as exc:
        raise UserInputError(f"alfa: cannot read {path}: {exc}") from None
    if not rows:
        raise UserInputError(f"alfa: {path} is empty; expected a header line starting with %time")
    header = [h.strip() for h in rows[0]]
    want = ["%time", *columns]
    missing = [c for c in want if c not in header]
    if missing:
        raise UserInputError(f"alfa: {path} has no column {missing[0]!r} (header: {','.join(header[:6])}...); "
                             "is this an ALFA processed-sequence CSV?")
    idx = [header.index(c) for c in want]
    body = [r for r in rows[1:] if r]
    if not body:
        raise UserInputError(f"alfa: {path} has a header but no data rows")
    t = np.empty(len(body), dtype=np.int64)
    v = np.empty((len(body), len(columns)))
    for k, r in enumerate(body):
        try:
            t[k] = int(r[idx[0]])
            for j, i in enumerate(idx[1:]):
                v[k, j] = float(r[i])
        except (ValueError, IndexError):
            raise UserInputError(f"alfa: {path} line {k + 2}: non-numeric or missing value "
                                 f"({','.join(r)[:80]!r}); the file is corrupt") from None
    if not np.all(np.isfinite(v)):
        raise UserInputError(f"alfa: {path}: non-finite value in {columns}")
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


@dataclass
class FlightRecord:
    """One ALFA flight on a uniform grid, SI units, body FRD and NED axes.

    All arrays have the grid length ``K`` (rows); NaN before a topic's first sample.

    Attributes
    ----------
    name : str
        Sequence folder name.
    t_s : (K,) ndarray
        Time from the record start (earliest ``%time`` over the topics), s.
    rate_hz : float
        Grid rate.
    omega_radps : (K, 3)
        Body rates p, q, r (FRD), rad/s.
    accel_mps2 : (K, 3)
        Specific force (FRD), m/s^2.
    euler_rad, euler_cmd_rad : (K, 3)
        Measured and commanded roll, pitch, yaw (nav_info), rad.
    airspeed_cmd_mps : (K,)
        Commanded airspeed.
    airspeed_mps : (K,)
        Measured airspeed if ``airspeed_valid``, else ``|v_ground - wind|``.
    airspeed_valid : bool
        True when nav_info's measured airspeed is non-zero in flight (July flights).
    vel_ned_mps, wind_ned_mps : (K, 3)
        Ground velocity and wind estimate, NED.
    height_m : (K,)
        Height above home.
    pwm_us : (K, 8) or None
        rc-out channels 0..7 (None when not read).
    throttle_out : (K,) or None
        vfr_hud throttle 0..1 (None when not read).
    failure : str or None
        Ground-truth label (``engine``, ``elevator``, ``rudder_left`` ...) or None.
    failed : tuple of str
        Failed actuators (names of :data:`ACTUATORS`), empty if none.
    onset_s : float or None
        First ground-truth message, s from the record start.
    events : list of (t_s, label)
        Every change of the ground-truth value (for the two-stage aileron flight).
    """

    name: str
    t_s: np.ndarray
    rate_hz: float
    omega_radps: np.ndarray
    accel_mps2: np.ndarray
    euler_rad: np.ndarray
    euler_cmd_rad: np.ndarray
    airspeed_cmd_mps: np.ndarray
    airspeed_mps: np.ndarray
    airspeed_valid: bool
    vel_ned_mps: np.ndarray
    wind_ned_mps: np.ndarray
    height_m: np.ndarray
    pwm_us: np.ndarray | None = None
    throttle_out: np.ndarray | None = None
    failure: str | None = None
    failed: tuple = ()
    onset_s: float | None = None
    events: list = field(default_factory=list)
    start_ns: int = 0

    def commands(self) -> np.ndarray:
        """Logged servo outputs as normalised commands (K, 5), order :data:`ACTUATORS`."""
        if self.pwm_us is None:
            raise UserInputError(f"alfa: {self.name}: rc-out was not read")
        return np.column_stack([pwm_to_unit(self.pwm_us[:, RC_CHANNELS[a]], a) for a in ACTUATORS])


def _hold(t_ns, v, grid_ns):
    """Newest sample at or before each grid time (NaN before the first)."""
    i = np.searchsorted(t_ns, grid_ns, side="right") - 1
    out = v[np.clip(i, 0, None)].astype(float)
    out[i < 0] = np.nan
    return out


def _first_time(path: Path):
    """``%time`` of the first data row (only that line is read), or None."""
    try:
        with (gzip.open(path, "rt") if path.suffix == ".gz" else path.open()) as fh:
            fh.readline()
            return int(fh.readline().split(",", 1)[0])
    except (OSError, ValueError, UnicodeDecodeError):
        return None


def find_flights(root) -> list[Path]:
    """Sequence folders under ``root`` (a folder holding ALFA sequences, or one sequence).

    Example
    -------
    >>> find_flights("/nonexistent")
    Traceback (most recent call last):
    ...
    uav_fdi.errors.UserInputError: alfa: /nonexistent is not a folder; pass a folder of ALFA processed sequences
    """
    root = Path(root)
    if not root.is_dir():
        raise UserInputError(f"alfa: {root} is not a folder; pass a folder of ALFA processed sequences")
    if _topic_file(root, "mavros-imu-data_raw").exists():
        return [root]
    flights = sorted(p for p in root.iterdir() if p.is_dir() and any(p.glob(f"{p.name}-*.csv*")))
    if not flights:
        raise UserInputError(f"alfa: no ALFA sequence under {root} (expected folders <flight>/ holding "
                             "<flight>-mavros-imu-data_raw.csv and the other topic CSVs)")
    return flights


def read_flight(folder, *, rate_hz: float = 10.0, outputs: bool = True) -> FlightRecord:
    """Read one ALFA sequence folder into a :class:`FlightRecord`.

    Parameters
    ----------
    folder : path
        The sequence folder (``<flight>/<flight>-<topic>.csv``).
    rate_hz : float
        Grid rate (default 10 Hz).
    outputs : bool
        Also read ``mavros-rc-out`` and ``mavros-vfr_hud`` (for identification).
        The evaluation of a flight passes False: those files are then not opened
        and need not exist.

    Example
    -------
    >>> rec = read_flight("/nonexistent")
    Traceback (most recent call last):
    ...
    uav_fdi.errors.UserInputError: alfa: /nonexistent is not a folder; pass an ALFA sequence folder
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise UserInputError(f"alfa: {folder} is not a folder; pass an ALFA sequence folder")
    topics = dict(TOPICS)
    if outputs:
        topics.update(OUTPUT_TOPICS)
    raw = {name: read_topic(_topic_file(folder, name), cols) for name, cols in topics.items()}
    truth = {}
    for ft in FAILURE_TOPICS:
        p = _topic_file(folder, f"failure_status-{ft}")
        if p.exists():
            truth[ft] = read_topic(p, ["field.data"])
    start_ns = min([int(t[0]) for t, _ in [*raw.values(), *truth.values()]]
                   + [t for t in (_first_time(p) for p in folder.glob(f"{folder.name}-*.csv*")
                                  if not any(o in p.name for o in OUTPUT_TOPICS)) if t is not None])
    end_ns = max(int(t[-1]) for t, _ in raw.values())
    step_ns = int(round(1e9 / rate_hz))
    grid_ns = start_ns + np.arange(0, end_ns - start_ns + 1, step_ns, dtype=np.int64)
    H = {name: _hold(t, v, grid_ns) for name, (t, v) in raw.items()}

    imu = H["mavros-imu-data_raw"]
    flu_to_frd = np.array([1.0, -1.0, -1.0])
    omega = imu[:, 0:3] * flu_to_frd
    accel = imu[:, 3:6] * flu_to_frd
    deg = math.pi / 180.0
    euler = np.column_stack([H[f"mavros-nav_info-{a}"][:, 1] for a in ("roll", "pitch", "yaw")]) * deg
    euler_cmd = np.column_stack([H[f"mavros-nav_info-{a}"][:, 0] for a in ("roll", "pitch", "yaw")]) * deg

    def enu_to_ned(v):
        return np.column_stack([v[:, 1], v[:, 0], -v[:, 2]])

    vel = enu_to_ned(H["mavros-local_position-velocity"])
    wind = enu_to_ned(H["mavros-wind_estimation"])
    asp = H["mavros-nav_info-airspeed"]
    gs = np.linalg.norm(vel[:, :2], axis=1)
    flying = np.isfinite(gs) & (gs > 8.0)
    meas = asp[:, 1]
    valid = bool(np.any(flying) and np.nanmedian(np.where(flying, meas, np.nan)) > 3.0)
    w = np.nan_to_num(wind)
    air_from_gps = np.linalg.norm(vel - np.column_stack([w[:, 0], w[:, 1], np.zeros(len(w))]), axis=1)
    airspeed = meas.copy() if valid else air_from_gps

    failure, failed, onset, events = None, (), None, []
    if truth:
        evs = []
        for ft, (t, v) in truth.items():
            prev = None
            for tk, vk in zip(t, v[:, 0]):
                code = int(round(vk))
                if code != prev and code != 0:
                    if (ft, code) not in _FAILURE_CODES:
                        raise UserInputError(f"alfa: {_topic_file(folder, 'failure_status-' + ft)}: unknown "
                                             f"failure code {code}")
                    evs.append(((int(tk) - start_ns) / 1e9, ft, code))
                prev = code
        evs.sort()
        if evs:
            onset = evs[0][0]
            failure, failed = _FAILURE_CODES[(evs[0][1], evs[0][2])]
            events = [(ts, _FAILURE_CODES[(ft, c)][0]) for ts, ft, c in evs]
            if len({lab for _, lab in events}) > 1:
                failure = " then ".join(dict.fromkeys(lab for _, lab in events))
    rec = FlightRecord(
        name=folder.name, t_s=(grid_ns - start_ns) / 1e9, rate_hz=float(rate_hz), omega_radps=omega,
        accel_mps2=accel, euler_rad=euler, euler_cmd_rad=euler_cmd, airspeed_cmd_mps=asp[:, 0],
        airspeed_mps=airspeed, airspeed_valid=valid, vel_ned_mps=vel, wind_ned_mps=wind,
        height_m=H["mavros-global_position-rel_alt"][:, 0],
        pwm_us=H["mavros-rc-out"] if outputs else None,
        throttle_out=H["mavros-vfr_hud"][:, 2] if outputs else None,
        failure=failure, failed=tuple(failed), onset_s=onset, events=events, start_ns=start_ns)
    return rec
