"""A flight with its MAVLink outputs: status stream, simulated telemetry, pacing, ``.tlog`` files.

The hooks write their ``.tlog`` files into a private temporary folder while
the flight runs (the flight log's name is chosen only when it is written);
afterwards they are moved beside the ``.npz`` log with the same stem::

    <log_dir>/<name>-<backend>-<stamp>.npz
    <log_dir>/<name>-<backend>-<stamp>.tlog              status stream (component 191)
    <log_dir>/<name>-<backend>-<stamp>-telemetry.tlog    simulated autopilot (component 1)

An existing file is never overwritten (a numeric suffix is added).

Example
-------
>>> import tempfile
>>> from uav_fdi.runtime.scenario import parse_scenario
>>> sc = parse_scenario({"name": "doc", "duration_s": 1.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}})
>>> res = fly_with_mavlink(sc, log_dir=tempfile.mkdtemp(), mavlink="none", telemetry="none")
>>> res.summary["tlog"].endswith(".tlog"), res.summary["mavlink_status"]["sent"]["HEARTBEAT"]
(True, 1)
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

from uav_fdi.errors import UserInputError
from uav_fdi.mavlink.link import check_rate, open_output
from uav_fdi.mavlink.pacing import RealtimePacer
from uav_fdi.mavlink.status import StatusStream
from uav_fdi.mavlink.telemetry import TelemetryStream
from uav_fdi.mavlink.tlog import TlogWriter

__all__ = ["fly_with_mavlink", "place_beside"]


def place_beside(src: Path, log_path: Path, suffix: str) -> Path:
    """Move ``src`` to ``<log stem><suffix>`` beside ``log_path`` without overwriting; returns the new path.

    Parameters
    ----------
    src : Path
        The file to move.
    log_path : Path
        The flight log it goes beside.
    suffix : str
        What follows the log's stem in the new name, e.g. ``"-telemetry.tlog"``.
    """
    k = 0
    while True:
        dest = log_path.with_name(log_path.stem + ("" if k == 0 else f"-{k}") + suffix)
        try:
            with open(src, "rb") as fin, open(dest, "xb") as fout:
                shutil.copyfileobj(fin, fout)
        except FileExistsError:
            k += 1
            continue
        src.unlink()
        return dest


def fly_with_mavlink(sc, backend=None, log_dir=None, mavlink=None, telemetry=None, sysid: int = 1,
                     status_rate_hz: float = 10.0, heartbeat_hz: float = 1.0, telemetry_rate_hz=None,
                     realtime: bool = False, speed: float = 1.0, diagnosis_config=None, epoch_s=None):
    """Fly ``sc`` with the MAVLink hooks and write the log and the ``.tlog`` files.

    Parameters
    ----------
    sc, backend, log_dir, diagnosis_config
        As for :func:`~uav_fdi.runtime.loop.fly`.
    mavlink, telemetry : str or None
        Status stream / simulated telemetry output: ``udpout:HOST:PORT``, ``"none"``
        (only the ``.tlog``) or None (stream off).
    sysid : int
        MAVLink system id of both streams.
    status_rate_hz, heartbeat_hz, telemetry_rate_hz : float
        Rates (simulated time); ``telemetry_rate_hz`` None is the loop rate.
    realtime, speed : bool, float
        Pace the flight at ``speed`` times the wall clock.
    epoch_s : float or None
        Wall-clock time of t = 0 in the ``.tlog`` stamps (default: now).

    Returns
    -------
    FlightResult
        With ``summary["tlog"]`` / ``summary["telemetry_tlog"]`` (paths) and the
        streams' reports ``summary["mavlink_status"]`` / ``summary["mavlink_telemetry"]``.
    """
    from uav_fdi.runtime.loop import fly

    if not 1 <= int(sysid) <= 255:
        raise UserInputError(f"--sysid: must be 1..255, got {sysid}")
    for v, where in ((status_rate_hz, "--status-rate-hz"), (heartbeat_hz, "--heartbeat-hz"),
                     (telemetry_rate_hz, "--telemetry-rate-hz")):
        if v is not None:
            check_rate(v, where, sc.rate_hz)
    epoch_s = time.time() if epoch_s is None else float(epoch_s)
    tmp = Path(tempfile.mkdtemp(prefix="uav-fdi-tlog-"))
    hooks, files, streams = [], {}, []
    try:
        if realtime:
            hooks.append(RealtimePacer(speed))
        if mavlink is not None:
            files["tlog"] = (tmp / "status.tlog", ".tlog")
            s = StatusStream(open_output(mavlink, "--mavlink"), TlogWriter(files["tlog"][0], epoch_s), sysid,
                             status_rate_hz, heartbeat_hz)
            hooks.append(s)
            streams.append(s)
        if telemetry is not None:
            files["telemetry_tlog"] = (tmp / "telemetry.tlog", "-telemetry.tlog")
            s = TelemetryStream(open_output(telemetry, "--telemetry"), TlogWriter(files["telemetry_tlog"][0], epoch_s),
                                sysid, telemetry_rate_hz)
            hooks.append(s)
            streams.append(s)
        res = fly(sc, backend=backend, log_dir=log_dir, diagnosis_config=diagnosis_config, hooks=hooks)
    except BaseException:
        kept = []
        for s in streams:
            s.close()
            if s.channel.tlog.records:
                kept.append(str(s.channel.tlog.path))
        if kept:
            print(f"partial .tlog kept: {', '.join(kept)}", file=sys.stderr)
        else:
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        for s in streams:
            if s.channel.output is not None:
                s.channel.output.close()
    for key, (path, suffix) in files.items():
        res.summary[key] = str(place_beside(path, res.log_path, suffix))
    tmp.rmdir()
    return res
