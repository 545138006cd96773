"""A content-keyed cache of start-up work (trims, autopilot schedules, observer designs).

A flight's start-up builds the same things again and again: the trim, the
gain-scheduled autopilot and the diagnosis' observer designs depend only on
the aircraft, the trim condition, the settings and the code.  :func:`cached`
builds an object once per distinct *content* and serves copies:

* in memory within a process (a campaign, a test session), and
* on disk in the user's cache folder (``platformdirs.user_cache_dir``,
  or ``$UAV_FDI_CACHE_DIR``; ``UAV_FDI_CACHE_DIR=none`` keeps the cache
  in memory only).

The key is a SHA-256 over the kind, the caller's parameters, the bytes of
the files the result depends on (the aircraft folder, trim files) and the
code: the package version and a digest of the package's own source files.
Editing an aircraft file, a diagnosis setting or any module of ``uav_fdi``
therefore gives a new key; stale entries are never read, only left behind
(``clear(disk=True)`` removes them).

Every get returns a fresh object (``pickle.loads`` of the stored bytes): a
caller may step or reset what it gets without touching the cache.  Disk
entries are pickles, so the folder is used only if it belongs to the current
user and nobody else can write to it (as ``ssh`` treats its keys); otherwise
the cache stays in memory and says why once (a ``RuntimeWarning``).  An
entry that does not unpickle, or whose stored key text differs, is rebuilt.

Example
-------
>>> import itertools
>>> calls = itertools.count()
>>> a = cached("doc-example", {"n": 3}, lambda: [next(calls)] * 3, disk=False)
>>> b = cached("doc-example", {"n": 3}, lambda: [next(calls)] * 3, disk=False)
>>> a == b == [0, 0, 0], a is b
(True, False)
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import stat
import sys
import tempfile
import warnings
from collections import OrderedDict
from pathlib import Path

__all__ = ["cached", "cache_dir", "clear", "stats", "code_digest", "files_digest", "MEMORY_ENTRIES"]

#: Entries kept in memory (least recently used dropped first).
MEMORY_ENTRIES = 256
#: Counters: ``memory`` and ``disk`` hits, ``built`` (misses), ``written`` disk entries.
stats = {"memory": 0, "disk": 0, "built": 0, "written": 0}

_MEMORY: OrderedDict = OrderedDict()
_CODE_DIGEST = None
_WARNED = set()
_PACKAGE_ROOT = Path(__file__).resolve().parent


def code_digest() -> str:
    """SHA-256 of the package version and every ``.py`` file of the installed ``uav_fdi`` (computed once)."""
    global _CODE_DIGEST
    if _CODE_DIGEST is None:
        from uav_fdi import __version__

        h = hashlib.sha256(__version__.encode())
        for p in sorted(_PACKAGE_ROOT.rglob("*.py")):
            h.update(str(p.relative_to(_PACKAGE_ROOT)).encode())
            h.update(p.read_bytes())
        _CODE_DIGEST = h.hexdigest()
    return _CODE_DIGEST


def files_digest(paths) -> str:
    """SHA-256 over the names and bytes of ``paths`` (files, or folders: every file below them, sorted).

    A missing path counts as absent, so creating it later changes the digest.

    Parameters
    ----------
    paths : iterable of str or Path
        Files or folders.
    """
    h = hashlib.sha256()
    for p in sorted(Path(p) for p in paths):
        files = sorted(f for f in p.rglob("*") if f.is_file()) if p.is_dir() else [p]
        for f in files:
            h.update(str(f).encode())
            h.update(f.read_bytes() if f.is_file() else b"<absent>")
    return h.hexdigest()


def cache_dir() -> Path | None:
    """The disk cache folder (``$UAV_FDI_CACHE_DIR`` or the platform's user cache folder), None if disabled."""
    env = os.environ.get("UAV_FDI_CACHE_DIR")
    if env is not None:
        return None if env.strip().lower() in ("", "none", "off") else Path(env).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("uav_fdi", appauthor=False)) / "designs"


def _warn_once(msg: str) -> None:
    if msg not in _WARNED:
        _WARNED.add(msg)
        warnings.warn(msg, RuntimeWarning, stacklevel=3)


def _private(st) -> bool:
    mine = not hasattr(os, "getuid") or st.st_uid == os.getuid()
    return mine and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)


def _usable_dir() -> Path | None:
    d = cache_dir()
    if d is None:
        return None
    try:
        d.mkdir(parents=True, exist_ok=True, mode=0o700)
        st = d.stat()
    except OSError as exc:
        _warn_once(f"design cache: cannot use {d} ({exc.strerror or exc}); caching in memory only "
                   "(set UAV_FDI_CACHE_DIR to another folder, or to 'none')")
        return None
    if not _private(st):
        _warn_once(f"design cache: {d} is not private to this user (owner or group/other write permission); "
                   "caching in memory only (chmod go-w it, or set UAV_FDI_CACHE_DIR)")
        return None
    return d


def _read(path: Path, key_text: str):
    """(payload, object) of a disk entry, or None; the object is unpickled here once, to check the entry."""
    try:
        with open(path, "rb") as fh:
            if not _private(os.fstat(fh.fileno())):
                return None
            stored_key, payload = pickle.load(fh)
        if stored_key != key_text:
            return None
        return payload, pickle.loads(payload)  # an entry whose classes changed shape fails here, not in the caller
    except FileNotFoundError:
        return None
    except Exception:  # a torn or foreign entry: rebuilt and replaced
        return None


def _write(d: Path, path: Path, key_text: str, payload: bytes) -> None:
    try:
        fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=".pickle")
        try:
            with os.fdopen(fd, "wb") as fh:
                pickle.dump((key_text, payload), fh, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)  # atomic: a reader sees the old entry or the new one, never half
            stats["written"] += 1
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    except OSError as exc:
        _warn_once(f"design cache: cannot write into {d} ({exc.strerror or exc}); caching in memory only")


def cached(kind: str, params, build, files=(), disk: bool = True):
    """``build()``, or a copy of what an earlier call with the same content built.

    Parameters
    ----------
    kind : str
        What is built (part of the key and of the file name), e.g. ``"trim"``.
    params : object
        The build's parameters; anything :func:`json.dumps` can write with
        ``repr`` as its fallback (floats are written exactly).
    build : callable
        Builds the object (no arguments); it must be picklable.
    files : sequence of path-like
        Files or folders whose contents the object depends on.
    disk : bool
        Also keep it on disk (see the module docstring).

    Returns
    -------
    object
        A fresh copy of the (possibly cached) object.
    """
    key_text = json.dumps({"kind": kind, "params": params, "files": files_digest(files), "code": code_digest(),
                           "python": sys.version_info[:2]}, sort_keys=True, default=repr)
    key = hashlib.sha256(key_text.encode()).hexdigest()
    payload = _MEMORY.get(key)
    if payload is not None:
        _MEMORY.move_to_end(key)
        stats["memory"] += 1
        return pickle.loads(payload)
    d = _usable_dir() if disk else None
    path = None if d is None else d / f"{kind}-{key[:40]}.pickle"
    entry = None if path is None else _read(path, key_text)
    if entry is not None:
        payload, obj = entry
        stats["disk"] += 1
    else:
        payload = pickle.dumps(build(), protocol=pickle.HIGHEST_PROTOCOL)
        obj = pickle.loads(payload)  # the caller gets a copy, as on every other path
        stats["built"] += 1
        if path is not None:
            _write(d, path, key_text, payload)
    _MEMORY[key] = payload
    while len(_MEMORY) > MEMORY_ENTRIES:
        _MEMORY.popitem(last=False)
    return obj


def clear(disk: bool = False) -> None:
    """Empty the memory cache (and with ``disk`` the disk folder's entries); the counters restart at 0.

    Parameters
    ----------
    disk : bool
        Also remove the entries of the disk folder.
    """
    _MEMORY.clear()
    for k in stats:
        stats[k] = 0
    d = cache_dir() if disk else None
    if d is not None and d.is_dir():
        for p in d.glob("*.pickle"):
            p.unlink(missing_ok=True)
