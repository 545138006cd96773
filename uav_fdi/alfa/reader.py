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
  GPS ground velocity and the wind estimate.
* ``mavros-wind_estimation`` points where the wind comes *from*: the air
  velocity is the ground velocity **plus** the wind vector
  (:func:`air_velocity`).  Against the pitot of the July 2018 flights this sign
  is the one that fits (:func:`wind_check`).
* Time stamps are checked before anything is allocated from them
  (:func:`read_topic`, :data:`MAX_SEQUENCE_S`): a row whose ``%time`` is not an
  integer inside 2000-2100, or lies more than :data:`MAX_SEQUENCE_S` from the
  median time of its topic or of the IMU, is dropped and counted
  (``FlightRecord.dropped_rows``); a topic that loses more than
  :data:`MAX_DROPPED_FRACTION` of its rows is refused.
* Known labelling errors of the dataset are corrected from a data file
  (:func:`label_corrections`): a "no failure" flight whose end is not fault
  free gets ``unlabelled_from_s``, the time from which it is left out of every
  fault-free calibration.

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
import json
import math
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uav_fdi import defaults
from uav_fdi.errors import UserInputError

__all__ = ["FlightRecord", "read_flight", "find_flights", "read_topic", "TOPICS", "OUTPUT_TOPICS",
           "ACTUATORS", "RC_CHANNELS", "pwm_to_unit", "excerpt_dir", "air_velocity", "wind_check",
           "label_corrections", "label_corrections_path", "MAX_SEQUENCE_S", "MAX_DROPPED_FRACTION",
           "EPOCH_RANGE_NS"]

#: Longest sequence accepted, s: a time stamp further than this from the median time of its topic (or of the
#: IMU) is a corrupt row (ALFA sequences last 30-300 s).  It bounds the grid (at 10 Hz, at most 72,000 rows).
MAX_SEQUENCE_S = 3600.0
#: Largest fraction of a topic's rows (or one row, if more) that may be dropped as corrupt before the file is refused.
MAX_DROPPED_FRACTION = 0.05
#: Accepted ``%time`` values, ns since the epoch: 2000-01-01 .. 2100-01-01.
EPOCH_RANGE_NS = (946_684_800 * 10 ** 9, 4_102_444_800 * 10 ** 9)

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

    Parameters
    ----------
    pwm : array_like
        Pulse widths, µs.
    channel : str
        Actuator name (:data:`ACTUATORS`): ``throttle`` is scaled as the throttle, any other name as a surface.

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


def _open_text(path: Path):
    return gzip.open(path, "rt", newline="") if path.suffix == ".gz" else open(path, newline="")


def read_topic(path: Path, columns, *, counts: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Read ``%time`` (ns) and the named columns of one topic CSV.

    Returns ``(time_ns int64 (K,), values float (K, len(columns)))``, sorted by time.
    Raises :class:`UserInputError` naming the file for a missing file, a
    missing column, an empty file, a non-numeric or non-finite value, a corrupt
    gzip stream, or a file that loses more than :data:`MAX_DROPPED_FRACTION` of
    its rows to the time-stamp checks.

    Time stamps are validated before any array is sized from them: a row whose
    ``%time`` lies outside :data:`EPOCH_RANGE_NS` or more than
    :data:`MAX_SEQUENCE_S` from the topic's median time is dropped; out-of-order
    rows are put in order.

    Parameters
    ----------
    path : path
        The CSV (or ``.csv.gz``) file.
    columns : list of str
        Columns to read besides ``%time``.
    counts : dict, optional
        If given, ``counts[path.name]`` is set to the number of rows dropped.

    Example
    -------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.csv"
    >>> _ = p.write_text("%time,field.data\\n1536675000000000000,2.5\\n0,1.0\\n1536675000100000000,3.0\\n")
    >>> n = {}
    >>> t, v = read_topic(p, ["field.data"], counts=n)
    >>> v[:, 0].tolist(), n["x.csv"]
    ([2.5, 3.0], 1)
    """
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"alfa: topic file {path} is missing; a sequence folder needs "
                             f"<flight>-<topic>.csv for every topic read")
    try:
        with _open_text(path) as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error, EOFError, zlib.error) as exc:
        raise UserInputError(f"alfa: cannot read {path}: {exc}; the file is corrupt") from None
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
    lo, hi = EPOCH_RANGE_NS
    t = np.zeros(len(body), dtype=np.int64)
    keep = np.ones(len(body), dtype=bool)
    v = np.empty((len(body), len(columns)))
    for k, r in enumerate(body):
        try:
            tk = int(r[idx[0]])
            for j, i in enumerate(idx[1:]):
                v[k, j] = float(r[i])
        except (ValueError, IndexError):
            raise UserInputError(f"alfa: {path} line {k + 2}: non-numeric or missing value "
                                 f"({','.join(r)[:80]!r}); the file is corrupt") from None
        if lo <= tk <= hi:  # checked as a Python int: no int64 overflow
            t[k] = tk
        else:
            keep[k] = False
    if not np.all(np.isfinite(v)):
        k = int(np.flatnonzero(~np.all(np.isfinite(v), axis=1))[0])
        raise UserInputError(f"alfa: {path} line {k + 2}: non-finite value in {columns}; the file is corrupt")
    if keep.any():
        med = int(np.median(t[keep]))
        keep &= np.abs(t - med) <= int(MAX_SEQUENCE_S * 1e9)
    t, v = _drop_counted(path, t, v, keep, counts)
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def _drop_counted(path, t, v, keep, counts):
    """Keep the rows ``keep``; refuse the file if more than :data:`MAX_DROPPED_FRACTION` of its rows go."""
    n_bad = int((~keep).sum())
    if counts is not None:
        counts[Path(path).name] = counts.get(Path(path).name, 0) + n_bad
    if n_bad > max(1.0, MAX_DROPPED_FRACTION * len(keep)) or not keep.any():
        raise UserInputError(f"alfa: {path}: {n_bad} of {len(keep)} rows have a %time outside "
                             f"{EPOCH_RANGE_NS[0]}..{EPOCH_RANGE_NS[1]} ns or more than {MAX_SEQUENCE_S:g} s from "
                             f"the sequence's median time (at most one row or {MAX_DROPPED_FRACTION:.0%} may be "
                             "dropped); "
                             "the file is corrupt")
    return t[keep], v[keep]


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
        Measured airspeed if ``airspeed_valid``, else ``|v_ground + wind|`` (:func:`air_velocity`).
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
    start_ns : int
        ``%time`` of the record start, ns.
    unlabelled_from_s : float or None
        From this time on the flight is not fault free although the dataset labels it so
        (:func:`label_corrections`); those samples never enter a fault-free calibration and an
        alarm there is not counted as a false alarm.
    dropped_rows : dict
        Topic file name -> rows dropped by the time-stamp checks (only files that lost rows).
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
    unlabelled_from_s: float | None = None
    dropped_rows: dict = field(default_factory=dict)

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
    """``%time`` of the first data row (only that line is read), or None (also when outside
    :data:`EPOCH_RANGE_NS`)."""
    try:
        with _open_text(path) as fh:
            fh.readline()
            t = int(fh.readline().split(",", 1)[0])
    except (OSError, ValueError, UnicodeDecodeError, EOFError, zlib.error):
        return None
    return t if EPOCH_RANGE_NS[0] <= t <= EPOCH_RANGE_NS[1] else None


def air_velocity(vel_ned, wind_ned):
    """Air velocity (NED, m/s) from the GPS ground velocity and the autopilot's wind estimate.

    ``mavros-wind_estimation`` points where the wind comes *from*, so the air
    velocity is ``v_ground + wind`` (horizontal wind; a missing wind sample counts
    as calm).

    Parameters
    ----------
    vel_ned : (K, 3) array
        Ground velocity, NED.
    wind_ned : (K, 3) array
        Wind estimate as logged, NED.

    Example
    -------
    >>> air_velocity(np.array([[15.0, 0.0, 0.0]]), np.array([[3.0, 0.0, 0.0]])).tolist()  # from the north
    [[18.0, 0.0, 0.0]]
    """
    w = np.nan_to_num(np.asarray(wind_ned, float))
    return np.asarray(vel_ned, float) + np.column_stack([w[:, 0], w[:, 1], np.zeros(len(w))])


def wind_check(rec: "FlightRecord", *, min_airspeed_mps: float = 8.0) -> dict:
    """The wind sign against the pitot of a record with a measured airspeed.

    On the samples in flight (pitot above ``min_airspeed_mps``, wind estimate
    present), the spread (standard deviation) of ``pitot - |v_ground + s wind|``
    for ``s = +1`` (the package's convention), ``0`` (no wind) and ``-1``, and
    the least-squares factor ``k`` in ``|v_ground + k wind| = pitot`` (scanned
    over -2..2 in steps of 0.05).

    Parameters
    ----------
    rec : FlightRecord
        A record with ``airspeed_valid`` (the July 2018 flights).
    min_airspeed_mps : float
        Samples with a lower pitot reading are left out (on the ground).

    Returns
    -------
    dict
        ``{"plus": ..., "none": ..., "minus": ..., "k": ..., "samples": n}`` (m/s; k unitless).
    """
    if not rec.airspeed_valid:
        raise UserInputError(f"alfa: {rec.name} has no measured airspeed (pitot reads 0); the wind check needs one")
    pitot = rec.airspeed_mps
    ok = np.isfinite(pitot) & (pitot > min_airspeed_mps) & np.all(np.isfinite(rec.wind_ned_mps), 1)
    ok &= np.all(np.isfinite(rec.vel_ned_mps), 1)
    v, w, a = rec.vel_ned_mps[ok], rec.wind_ned_mps[ok], pitot[ok]

    def spread(k):
        return float(np.std(a - np.linalg.norm(air_velocity(v, k * w), axis=1)))

    def sq(k):
        return float(np.mean((a - np.linalg.norm(air_velocity(v, k * w), axis=1)) ** 2))

    ks = np.round(np.arange(-2.0, 2.0001, 0.05), 2)
    return {"plus": spread(1.0), "none": spread(0.0), "minus": spread(-1.0),
            "k": float(ks[int(np.argmin([sq(k) for k in ks]))]), "samples": int(ok.sum())}


def label_corrections_path() -> Path:
    """The label corrections file, ``aircraft/carbonz-t28/label_corrections.json``."""
    from uav_fdi.aircraft.params import aircraft_root

    return aircraft_root() / "carbonz-t28" / "label_corrections.json"


def label_corrections(path=None) -> dict:
    """Known labelling errors of the dataset: flight name -> ``{"unlabelled_from_s": t, "reason": ...}``.

    Read from :func:`label_corrections_path` (or ``path``).  Each entry names a
    flight labelled fault free whose record is not fault free from time ``t``
    (s from the record start) on; how it was found is in the entry's ``check``.

    Parameters
    ----------
    path : path, optional
        Another corrections file (JSON ``{"flights": {name: entry}}``).

    Example
    -------
    >>> sorted(label_corrections())
    ['carbonZ_2018-09-11-15-05-11_2_no_failure']
    """
    path = Path(path) if path else label_corrections_path()
    if not path.is_file():
        return {}
    try:
        d = json.loads(path.read_text())
        out = {}
        for name, e in d["flights"].items():
            t = float(e["unlabelled_from_s"])
            if not (math.isfinite(t) and t >= 0):
                raise ValueError(f"unlabelled_from_s = {t}")
            out[str(name)] = {**e, "unlabelled_from_s": t}
        return out
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise UserInputError(f"alfa: label corrections file {path}: {exc}; expected "
                             '{"flights": {name: {"unlabelled_from_s": seconds >= 0, ...}}}') from None


def find_flights(root) -> list[Path]:
    """Sequence folders under ``root`` (a folder holding ALFA sequences, or one sequence).

    Parameters
    ----------
    root : path
        A folder of ALFA processed sequences (``<flight>/<flight>-<topic>.csv``), or one sequence folder.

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


def read_flight(folder, *, rate_hz: float = defaults.ALFA_RATE_HZ, outputs: bool = True) -> FlightRecord:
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
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and 1.0 <= rate_hz <= 1000.0):
        raise UserInputError(f"alfa: rate_hz = {rate_hz!r}; expected a number in 1..1000 Hz")
    topics = dict(TOPICS)
    if outputs:
        topics.update(OUTPUT_TOPICS)
    dropped: dict = {}
    raw = {name: read_topic(_topic_file(folder, name), cols, counts=dropped) for name, cols in topics.items()}
    truth = {}
    for ft in FAILURE_TOPICS:
        p = _topic_file(folder, f"failure_status-{ft}")
        if p.exists():
            truth[ft] = read_topic(p, ["field.data"], counts=dropped)
    # every topic within MAX_SEQUENCE_S of the IMU's median time: bounds the grid before it is allocated
    ref_ns = int(np.median(raw["mavros-imu-data_raw"][0]))
    span_ns = int(MAX_SEQUENCE_S * 1e9)
    for group in (raw, truth):
        for name, (t, v) in list(group.items()):
            keep = np.abs(t - ref_ns) <= span_ns
            if not keep.all():
                p = _topic_file(folder, name if group is raw else f"failure_status-{name}")
                group[name] = _drop_counted(p, t, v, keep, dropped)
    firsts = [t for t in (_first_time(p) for p in folder.glob(f"{folder.name}-*.csv*")
                          if not any(o in p.name for o in OUTPUT_TOPICS)) if t is not None and abs(t - ref_ns) <= span_ns]
    start_ns = min([int(t[0]) for t, _ in [*raw.values(), *truth.values()]] + firsts)
    end_ns = max(int(t[-1]) for t, _ in raw.values())
    step_ns = int(round(1e9 / rate_hz))
    n_grid = (end_ns - start_ns) // step_ns + 1
    if n_grid > 2 * MAX_SEQUENCE_S * rate_hz + 1:  # cannot happen after the checks above; kept as a guard
        raise UserInputError(f"alfa: {folder}: the topics span {(end_ns - start_ns) / 1e9:.0f} s, more than "
                             f"{2 * MAX_SEQUENCE_S:g} s; the time stamps are corrupt")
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
    air_from_gps = np.linalg.norm(air_velocity(vel, wind), axis=1)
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
        failure=failure, failed=tuple(failed), onset_s=onset, events=events, start_ns=start_ns,
        dropped_rows={k: n for k, n in dropped.items() if n})
    corr = label_corrections().get(folder.name)
    if corr is not None and failure is None:
        rec.unlabelled_from_s = corr["unlabelled_from_s"]
    return rec
