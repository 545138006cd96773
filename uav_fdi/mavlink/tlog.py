"""``.tlog`` files: each MAVLink frame preceded by its 8-byte big-endian microsecond timestamp.

That is the layout ground stations (MAVProxy, Mission Planner, QGroundControl)
write and pymavlink's ``mavutil`` / ``mavlogdump.py`` read.  The writer stamps
each frame with ``epoch_us + round(t * 1e6)``: the wall-clock time at which
the flight started plus the simulated time, so a fast-forward flight still has
its simulated timeline.

:func:`split_records` is the reader the monitor uses on untrusted bytes: it
checks every frame's length and CRC, skips what does not decode and resyncs on
the next valid record, and accounts for every input byte.

Example
-------
>>> import io
>>> from uav_fdi.mavlink.link import mavlink2
>>> mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
>>> frame = mav.heartbeat_encode(1, 0, 0, 0, 4).pack(mav)
>>> data = record(1_000_000, frame) + record(2_000_000, frame) + b"junk"
>>> stats = TlogStats()
>>> [(ts, m.get_type()) for ts, m in split_records(data, stats)]
[(1000000, 'HEARTBEAT'), (2000000, 'HEARTBEAT')]
>>> stats.records, stats.bytes_skipped, stats.truncated
(2, 4, 1)
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass
from pathlib import Path

from uav_fdi.mavlink.link import mavlink2

__all__ = ["record", "TlogWriter", "TlogStats", "split_records", "frame_length"]

_TS = struct.Struct(">Q")
_V1, _V2 = mavlink2.PROTOCOL_MARKER_V1, mavlink2.PROTOCOL_MARKER_V2


def record(t_us: int, frame: bytes) -> bytes:
    """One ``.tlog`` record: big-endian uint64 microseconds, then the frame.

    Parameters
    ----------
    t_us : int
        Timestamp, microseconds since the Unix epoch.
    frame : bytes
        The MAVLink frame.
    """
    return _TS.pack(int(t_us)) + bytes(frame)


class TlogWriter:
    """Append-only ``.tlog`` writer; ``write(t, frame)`` stamps the frame with ``epoch_us + t``.

    The file is created exclusively (an existing file is never overwritten).
    ``epoch_s`` defaults to the wall clock when the writer is created.

    Parameters
    ----------
    path : str or Path
        The file to create (it must not exist).
    epoch_s : float, optional
        Unix time of simulated time 0, s; default now.
    """

    def __init__(self, path, epoch_s: float | None = None):
        self.path = Path(path)
        self.epoch_us = int(round((time.time() if epoch_s is None else float(epoch_s)) * 1e6))
        self._fh = open(self.path, "xb")
        self.records = 0

    def write(self, t: float, frame: bytes) -> None:
        self._fh.write(record(self.epoch_us + int(round(t * 1e6)), frame))
        self.records += 1

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()


@dataclass
class TlogStats:
    """What :func:`split_records` met: every input byte is in a record or skipped.

    Parameters
    ----------
    records : int
        Records decoded (known message, CRC good).
    unknown : int
        Records of a message id the dialect does not know (CRC unverifiable).
    malformed : int
        Places where bytes were skipped to resync.
    truncated : int
        1 if the data ended inside a record.
    bytes_in_records, bytes_skipped : int
        The bytes in records and the bytes skipped.
    """

    records: int = 0          # records decoded (known message, CRC good)
    unknown: int = 0          # records of a message id the dialect does not know (CRC unverifiable)
    malformed: int = 0        # places where bytes were skipped to resync
    truncated: int = 0        # 1 if the data ended inside a record
    bytes_in_records: int = 0
    bytes_skipped: int = 0


def frame_length(buf, j: int) -> int | None:
    """Length of the MAVLink frame starting at ``buf[j]`` from its header, None if not a frame start.

    Parameters
    ----------
    buf : bytes
        The data.
    j : int
        Offset of the candidate frame start.
    """
    if j >= len(buf):
        return None
    if buf[j] == _V2:
        if j + 3 > len(buf):
            return 0  # header incomplete
        return 10 + buf[j + 1] + 2 + (mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN if buf[j + 2] & 1 else 0)
    if buf[j] == _V1:
        if j + 2 > len(buf):
            return 0
        return 6 + buf[j + 1] + 2
    return None


def _decode(decoder, buf, j: int):
    """(message, length) of a CRC-checked frame at ``buf[j]``; (None, length or None) otherwise."""
    n = frame_length(buf, j)
    if not n or j + n > len(buf):
        return None, n
    try:
        msg = decoder.decode(bytearray(buf[j:j + n]))
    except Exception:  # pymavlink raises MAVError, and on hostile payloads occasionally others
        return None, n
    return msg, n


def split_records(data: bytes, stats: TlogStats | None = None, prefix: int = 8):
    """Yield ``(timestamp_us or None, message)`` from ``.tlog`` bytes (``prefix=8``) or bare frames (0).

    Frames that fail the length or CRC check are skipped up to the next
    offset where a known message decodes; the skipped bytes count in
    ``stats.bytes_skipped`` (one ``malformed`` per skipped run, or
    ``truncated`` when the data ends inside a record).  Messages of unknown
    id are counted and passed over by their length.

    Parameters
    ----------
    data : bytes
        The file's bytes, or bare frames.
    stats : TlogStats, optional
        Counted into when given.
    prefix : int
        Bytes of timestamp before each frame: 8 for a ``.tlog``, 0 for bare frames.
    """
    stats = TlogStats() if stats is None else stats
    decoder = mavlink2.MAVLink(None)
    buf = memoryview(bytes(data))
    n = len(buf)
    i = 0
    while i < n:
        msg, length = _decode(decoder, buf, i + prefix)
        if msg is not None and not isinstance(msg, mavlink2.MAVLink_unknown):
            ts = _TS.unpack_from(buf, i)[0] if prefix else None
            stats.records += 1
            stats.bytes_in_records += prefix + length
            i += prefix + length
            yield ts, msg
            continue
        if msg is not None:  # MAVLink_unknown: id not in the dialect
            stats.unknown += 1
            stats.bytes_in_records += prefix + length
            i += prefix + length
            continue
        nxt = _resync(decoder, buf, i + 1, prefix)
        if nxt is None:
            stats.bytes_skipped += n - i
            if length == 0 or (length is not None and i + prefix + length > n) or n - i < prefix + 8:
                stats.truncated += 1
            else:
                stats.malformed += 1
            return
        stats.bytes_skipped += nxt - i
        stats.malformed += 1
        i = nxt


def _resync(decoder, buf, start: int, prefix: int) -> int | None:
    """First offset >= ``start`` where a known, CRC-valid frame follows ``prefix`` bytes."""
    raw = buf.obj if isinstance(buf, memoryview) else buf
    pos = start + prefix
    while True:
        a, b = raw.find(bytes([_V2]), pos), raw.find(bytes([_V1]), pos)
        cands = [c for c in (a, b) if c >= 0]
        if not cands:
            return None
        j = min(cands)
        msg, _ = _decode(decoder, buf, j)
        if msg is not None and not isinstance(msg, mavlink2.MAVLink_unknown):
            return j - prefix
        pos = j + 1
