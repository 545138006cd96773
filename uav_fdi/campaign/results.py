"""The results file of a campaign: JSON lines, one per finished flight, appended atomically.

Line 1 is a header (``"kind": "campaign"``: the campaign's name, ``spec_id``,
flight count and package version); every further line is one finished flight
(``"kind": "flight"``: its ``key``, ``index``, ``name``, ``axes``, the flight's
``summary`` or the ``error`` it raised, and the diagnosis' ``arm_after_s``).

Each line is written with a single ``os.write`` of the whole line on an
``O_APPEND`` descriptor, then ``fsync``: a line is either entirely in the file
or not at all, except for a torn last line when the machine (not the process)
dies mid-write or the disk is full.  Opening for resume detects such a line,
reports it and cuts it off (its flight is flown again); a line with a key
already present is reported and ignored, so every flight counts once.  The
file is locked (``flock``) while a campaign writes it, so two campaigns never
append to the same file.

Example
-------
>>> import tempfile, pathlib
>>> from uav_fdi.campaign.spec import parse_campaign
>>> spec = parse_campaign({"base": {"duration_s": 10.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}},
...                        "sweep": {"seed": [1, 2]}})
>>> path = pathlib.Path(tempfile.mkdtemp()) / "results.jsonl"
>>> rf = ResultsFile(path)
>>> rf.open(spec, resume=False)
{}
>>> rf.append({"kind": "flight", "key": spec.flights[0].key, "summary": {}})
>>> rf.close()
>>> header, records, notes = read_results(path)
>>> header["n_flights"], list(records) == [spec.flights[0].key], notes
(2, True, [])
"""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path

import numpy as np

from uav_fdi import __version__
from uav_fdi.errors import UserInputError

__all__ = ["ResultsFile", "read_results", "RESULTS_NAME", "FORMAT"]

RESULTS_NAME = "results.jsonl"
FORMAT = 1


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _parse(data: bytes, path) -> tuple[dict | None, dict, list[str], int]:
    """(header, records by key, notes, bytes of complete lines)."""
    notes = []
    end = data.rfind(b"\n") + 1
    if end < len(data):
        notes.append(f"{path}: ignored an incomplete last line ({len(data) - end} bytes, from an interrupted "
                     "write); its flight is flown again")
    header, records = None, {}
    for no, line in enumerate(data[:end].split(b"\n")[:-1], 1):
        try:
            rec = json.loads(line)
        except (ValueError, UnicodeDecodeError):
            rec = None
        if not isinstance(rec, dict) or rec.get("kind") not in ("campaign", "flight") or \
                (rec["kind"] == "flight" and not isinstance(rec.get("key"), str)):
            raise UserInputError(f"{path}: line {no} is not a campaign record (the file was edited or damaged); "
                                 "delete that line, or run the campaign into a new --out folder")
        if rec["kind"] == "campaign":
            if no != 1:
                raise UserInputError(f"{path}: line {no} is a second campaign header; the file was assembled from "
                                     "two campaigns: split it, or use a new --out folder")
            header = rec
        elif rec["key"] in records:
            notes.append(f"{path}: line {no} repeats flight {rec['key']} ({rec.get('name')}); ignored")
        else:
            records[rec["key"]] = rec
    if records and header is None:
        raise UserInputError(f"{path}: no campaign header on line 1; the file was edited or is not a results file: "
                             "use a new --out folder")
    return header, records, notes, end


def read_results(path) -> tuple[dict | None, dict, list[str]]:
    """Read a results file: (header or None, finished-flight records by key, notes on ignored lines).

    Parameters
    ----------
    path : str or Path
        The results file.
    """
    path = Path(path)
    header, records, notes, _ = _parse(path.read_bytes() if path.exists() else b"", path)
    return header, records, notes


class ResultsFile:
    """The append-only results file of one campaign run (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The results file (``results.jsonl`` in the campaign's folder).
    """

    def __init__(self, path):
        self.path = Path(path)
        self.fd = None
        self.notes: list[str] = []
        self._header = None

    def open(self, spec, resume: bool) -> dict:
        """Lock the file and return the records already finished (by key).

        Raises :class:`~uav_fdi.errors.UserInputError` (nothing in the file
        changed) when the folder cannot be written, another campaign holds the
        file, the file holds results but ``resume`` is False, or they were
        written by a different spec.
        """
        folder = self.path.parent
        opt = "--out"
        if folder.exists() and not folder.is_dir():
            raise UserInputError(f"{opt}: {folder} is a file, not a folder; give a folder path")
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o644)
        except OSError as exc:
            raise UserInputError(f"{opt}: cannot write the results file {self.path} ({exc.strerror}); give a "
                                 "writable folder") from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise UserInputError(f"{opt}: another campaign is writing {self.path}; wait for it to finish or give "
                                     "another --out folder") from None
            data = b""
            while chunk := os.pread(fd, 1 << 20, len(data)):
                data += chunk
            header, records, notes, end = _parse(data, self.path)
            if data and not resume:
                raise UserInputError(f"{opt}: {self.path} already holds {len(records)} finished flights"
                                     f"{' of campaign ' + repr(header['name']) if header else ''}; pass --resume to "
                                     "continue it, or give another --out folder")
            if header is not None and header.get("spec_id") != spec.spec_id:
                raise UserInputError(
                    f"{opt}: {self.path} was written by a different campaign spec ({header.get('name')!r}, "
                    f"{header.get('n_flights')} flights, spec id {header.get('spec_id')}); this spec has "
                    f"{len(spec.flights)} flights (spec id {spec.spec_id}); run it into another --out folder")
            if header is not None and header.get("format") != FORMAT:
                raise UserInputError(f"{opt}: {self.path} has results format {header.get('format')}, this version "
                                     f"writes {FORMAT}; use another --out folder")
        except BaseException:
            os.close(fd)
            raise
        self.fd = fd
        self.notes = notes
        if header is not None and header.get("package_version") != __version__:
            self.notes.append(f"{self.path}: written by uav-fdi {header.get('package_version')}, resumed with "
                              f"{__version__}")
        if end < len(data):
            os.ftruncate(fd, end)  # the torn tail is no flight's record
        if header is None:  # written with the first flight, so a run that flies nothing leaves the file empty
            self._header = {"kind": "campaign", "format": FORMAT, "name": spec.name, "spec_id": spec.spec_id,
                            "n_flights": len(spec.flights), "package_version": __version__,
                            "spec": None if spec.path is None else str(spec.path)}
        return records

    def append(self, record: dict) -> None:
        """Append one record as one line: a single write, then fsync."""
        if self._header is not None:
            header, self._header = self._header, None
            self.append(header)
        line = (json.dumps(record, separators=(",", ":"), default=_json_default) + "\n").encode()
        n = os.write(self.fd, line)
        if n != len(line):  # disk full: the torn tail is cut off on resume
            raise OSError(f"short write to {self.path} ({n} of {len(line)} bytes)")
        os.fsync(self.fd)

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)  # releases the lock
            self.fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
