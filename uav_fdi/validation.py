"""Shared checks for values and paths that come from the user.

Every reader at the package boundary (CLI options, scenario and campaign
files, aircraft files, ``fdi.toml``, ``--system`` JSON, telemetry) uses these
instead of its own copy, so that every message has the same shape: the
field, the value, the allowed range and a fix.  All raise
:class:`~uav_fdi.errors.UserInputError`.

* :func:`known_keys` -- the keys of a TOML table (scenario, campaign, aircraft,
  ``fdi.toml``): the first unknown one is named with the closest allowed key
  (difflib) and the list of allowed keys;
* :func:`number` -- a finite real number (not a bool), optionally within a
  range that the message states;
* :func:`integer` -- an int (not a bool) within a range;
* :func:`safe_name` -- a name that becomes a file or folder name: letters,
  digits, ``_ . + -``, not starting with a dot, at most ``max_len`` characters;
* :func:`inside` -- a path that must resolve inside a folder;
* :func:`readable_file` / :func:`read_bytes` / :func:`read_text` -- input files,
  checked to exist, be files (not folders) and be readable;
* :func:`writable_folder` / :func:`output_file` -- output places, checked
  writable (by creating and removing a probe file) *before* any work starts;
* :func:`output_path` -- the one check every command that writes makes on its
  output option before the work starts: each name within the file system's
  limit (:func:`check_path_names`), the parent writable, nothing of the
  user's overwritten.

Physical bounds used by several readers are named here: :data:`MAX_AIRSPEED_MPS`
(Mach 0.3 at sea level, the limit of the incompressible aerodynamic model),
:data:`MAX_ALTITUDE_M` (the atmosphere model's range) and
:data:`MAX_NAME_LEN`.

Example
-------
>>> number(25.0, "trim.airspeed_mps", lo=0.0, lo_open=True, hi=MAX_AIRSPEED_MPS, unit="m/s")
25.0
>>> safe_name("aerosonde", "aircraft name")
'aerosonde'
"""

from __future__ import annotations

import difflib
import math
import os
import re
import tempfile
from pathlib import Path

from uav_fdi.errors import UserInputError

__all__ = [
    "MAX_AIRSPEED_MPS",
    "MAX_ALTITUDE_M",
    "MAX_NAME_LEN",
    "MAX_FLIGHT_NAME_LEN",
    "known_keys",
    "number",
    "integer",
    "safe_name",
    "check_name",
    "inside",
    "readable_file",
    "read_bytes",
    "read_text",
    "writable_folder",
    "output_file",
    "output_path",
    "check_path_names",
    "name_max",
    "DEFAULT_NAME_MAX",
]

#: Highest airspeed any reader accepts, m/s: Mach 0.3 at sea level, where the
#: incompressible aerodynamic model stops being meaningful.
MAX_AIRSPEED_MPS = 100.0
#: Highest altitude, m: the range of the atmosphere model.
MAX_ALTITUDE_M = 10000.0
#: Longest aircraft or campaign name (it becomes a folder or file name).
MAX_NAME_LEN = 64
#: Longest scenario or flight name (it becomes part of the log file names).
MAX_FLIGHT_NAME_LEN = 200

#: Longest file or folder name, in bytes, when the file system does not say (ext4, XFS, APFS, NTFS: 255).
DEFAULT_NAME_MAX = 255
#: Longest whole path, in bytes, when the system does not say (Linux: 4096).
DEFAULT_PATH_MAX = 4096

_SAFE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]*")


def known_keys(table, allowed, field: str = "", *, prefix: str = "", place: str | None = None,
               what: str = "key") -> None:
    """Refuse a table with a key that is not in ``allowed``, naming it and the closest allowed one.

    ``field`` is the table's dotted name (``""``: the top level), ``prefix``
    what the message starts with (e.g. the file), ``place`` overrides where the
    message says the keys are allowed, ``what`` names a key (``"axis"`` for a
    campaign sweep).

    Parameters
    ----------
    table : Mapping
        The table read from the file (only its keys are looked at).
    allowed : iterable
        The allowed keys; compared as strings.
    field : str, optional
        The table's dotted name; ``""`` (default) is the top level of the file.
    prefix : str, optional
        Text the message starts with, e.g. the file name and ``": "``; default
        none.
    place : str or None, optional
        Overrides where the message says the keys are allowed; None (default)
        says ``in [field]`` or ``at the top level``.
    what : str, optional
        What one key is called in the message (default ``"key"``; ``"axis"``
        for a campaign sweep, pluralised as ``"axes"``).

    Raises
    ------
    UserInputError
        On the first key of ``table`` that is not in ``allowed``.

    Example
    -------
    >>> known_keys({"airspeed": 25.0}, ("airspeed_mps", "altitude_m"), "trim")
    Traceback (most recent call last):
    ...
    uav_fdi.errors.UserInputError: trim.airspeed: unknown key (did you mean 'airspeed_mps'?); remove it or use one \
of the keys allowed in [trim]: airspeed_mps, altitude_m
    """
    allowed = [str(a) for a in allowed]
    for k in table:
        if str(k) in allowed:
            continue
        close = difflib.get_close_matches(str(k), allowed, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        where = place or (f"in [{field}]" if field else "at the top level")
        plural = "axes" if what == "axis" else f"{what}s"
        name = f"{field}.{k}" if field else str(k)
        raise UserInputError(f"{prefix}{name}: unknown {what}{hint}; remove it or use one of the {plural} allowed "
                             f"{where}: {', '.join(allowed)}")


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float) else repr(v)


def _range_text(lo, hi, lo_open, hi_open, unit) -> str:
    u = f" {unit}" if unit else ""
    if lo is not None and hi is not None:
        return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}{u}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}{u}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {hi:g}{u}"
    return ""


def number(value, field: str, *, lo=None, hi=None, lo_open=False, hi_open=False, unit: str = "",
           fix: str | None = None) -> float:
    """``value`` as a finite float within ``lo`` .. ``hi`` (None: unbounded).

    ``lo_open`` / ``hi_open`` exclude the bound itself.  Booleans, strings and
    non-finite numbers are rejected.  ``fix`` replaces the default advice.

    Parameters
    ----------
    value : object
        The value read; must be an int or a float, not a bool or a string.
    field : str
        The option or dotted key the value came from, named at the start of
        every message (e.g. ``"--out"`` or ``"trim.airspeed_mps"``).
    lo, hi : float or None, optional
        The lower and upper bound, in ``unit``; None (default) leaves that side
        unbounded.
    lo_open, hi_open : bool, optional
        Exclude the bound itself (default False: the bound is allowed).
    unit : str, optional
        The unit the bounds are in, only written into the message (default
        none).
    fix : str or None, optional
        Advice that ends the message instead of the default one.

    Returns
    -------
    float
        ``value`` as a float.

    >>> number(0.0, "x", lo=0.0, lo_open=True)
    Traceback (most recent call last):
    ...
    uav_fdi.errors.UserInputError: x: 0 is out of range; allowed: > 0
    """
    rng = _range_text(lo, hi, lo_open, hi_open, unit)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UserInputError(f"{field}: expected a number{' in ' + rng if rng else ''}, got "
                             f"{type(value).__name__} {value!r}" + (f"; {fix}" if fix else "; write it without quotes"))
    try:
        v = float(value)
    except OverflowError:  # an int beyond the float range
        v = math.inf if value > 0 else -math.inf
    if not math.isfinite(v):
        raise UserInputError(f"{field}: must be a finite number{' in ' + rng if rng else ''}, got {_fmt(v)}"
                             + (f"; {fix}" if fix else ""))
    bad = (lo is not None and (v < lo or (lo_open and v == lo))) or \
          (hi is not None and (v > hi or (hi_open and v == hi)))
    if bad:
        raise UserInputError(f"{field}: {v:g} is out of range; allowed: {rng}" + (f"; {fix}" if fix else ""))
    return v


def integer(value, field: str, *, lo=None, hi=None, fix: str | None = None) -> int:
    """``value`` as an int (not a bool, not a float) within ``lo`` .. ``hi``.

    Parameters
    ----------
    value : object
        The value read; must be an int, not a bool or a float.
    field : str
        The option or dotted key the value came from, named at the start of
        every message (e.g. ``"--out"`` or ``"trim.airspeed_mps"``).
    lo, hi : int or None, optional
        The lowest and highest value allowed (both included); None (default)
        leaves that side unbounded.
    fix : str or None, optional
        Advice that ends the message; None (default): none.

    Returns
    -------
    int
        ``value`` itself.
    """
    rng = _range_text(lo, hi, False, False, "")
    if isinstance(value, bool) or not isinstance(value, int):
        raise UserInputError(f"{field}: expected an integer{' in ' + rng if rng else ''}, got "
                             f"{type(value).__name__} {value!r}" + (f"; {fix}" if fix else ""))
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise UserInputError(f"{field}: {value} is out of range; allowed: {rng}" + (f"; {fix}" if fix else ""))
    return value


def check_name(value, field: str, *, max_len: int = MAX_FLIGHT_NAME_LEN) -> str:
    """A non-empty, printable name of at most ``max_len`` characters (no path separators).

    Parameters
    ----------
    value : object
        The name read; must be a string.
    field : str
        The option or dotted key the value came from, named at the start of
        every message (e.g. ``"--out"`` or ``"trim.airspeed_mps"``).
    max_len : int, optional
        The most characters allowed; default :data:`MAX_FLIGHT_NAME_LEN` (200).

    Returns
    -------
    str
        ``value`` itself.
    """
    if not isinstance(value, str):
        raise UserInputError(f"{field}: must be a string, got {type(value).__name__} {value!r}; write it in quotes")
    if not value.strip():
        raise UserInputError(f"{field}: must not be empty; give a name such as \"my-flight\"")
    if len(value) > max_len:
        raise UserInputError(f"{field}: {len(value)} characters, more than the {max_len} allowed; give a shorter "
                             "name")
    if not value.isprintable() or "/" in value or "\\" in value:
        raise UserInputError(f"{field}: {value!r} holds a path separator or a control character; use letters, "
                             "digits, '_', '.', '+' and '-'")
    return value


def safe_name(value, field: str, *, max_len: int = MAX_NAME_LEN) -> str:
    """A name that is used as a file or folder name as it is.

    Letters, digits and ``_ . + -``, not starting with ``.`` or ``-``, at most
    ``max_len`` characters: no path separators, no ``..``, no hidden files.

    Parameters
    ----------
    value : object
        The name read; must be a string.
    field : str
        The option or dotted key the value came from, named at the start of
        every message (e.g. ``"--out"`` or ``"trim.airspeed_mps"``).
    max_len : int, optional
        The most characters allowed; default :data:`MAX_NAME_LEN` (64).

    Returns
    -------
    str
        ``value`` itself.

    Example
    -------
    >>> safe_name("../etc", "aircraft name")
    Traceback (most recent call last):
    ...
    uav_fdi.errors.UserInputError: aircraft name: ...
    """
    check_name(value, field, max_len=max_len)
    if not _SAFE.fullmatch(value):
        bad = sorted({ch for ch in value if not (ch.isascii() and (ch.isalnum() or ch in "_.+-"))})
        why = (f"the character(s) {''.join(bad)!r} are not allowed" if bad
               else "it must start with a letter, a digit or '_'")
        suggestion = re.sub(r"[^A-Za-z0-9_.+-]", "_", value).lstrip(".-") or "name"
        raise UserInputError(f"{field}: {value!r} cannot be used as a file name ({why}); use letters, digits, "
                             f"'_', '.', '+' and '-', e.g. {suggestion[:max_len]!r}")
    return value


def inside(folder, path, field: str) -> Path:
    """``path`` (relative to ``folder`` or absolute), resolved, checked to lie inside ``folder``.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder everything must stay inside.
    path : str or os.PathLike
        The path given, relative to ``folder`` or absolute.
    field : str
        The option or dotted key the value came from, named at the start of
        every message (e.g. ``"--out"`` or ``"trim.airspeed_mps"``).

    Returns
    -------
    pathlib.Path
        The resolved path (``folder`` itself is allowed).
    """
    root = Path(folder).resolve()
    p = (root / path).resolve()
    if p != root and root not in p.parents:
        raise UserInputError(f"{field}: {path} resolves to {p}, outside {root}; nothing is written outside the "
                             "folder: give a plain name")
    return p


def readable_file(path, field: str, *, what: str = "file") -> Path:
    """``path`` as a Path, checked to be an existing, readable regular file.

    Parameters
    ----------
    path : str or os.PathLike
        The file to read.
    field : str
        The option or dotted key the value came from, named at the start of
        every message (e.g. ``"--out"`` or ``"trim.airspeed_mps"``).
    what : str, optional
        What the file is called in the messages (default ``"file"``, e.g.
        ``"scenario file"``).

    Returns
    -------
    pathlib.Path
        ``path`` as a Path.
    """
    p = Path(path)
    if p.is_dir():
        raise UserInputError(f"{field}: {p} is a folder, not a {what}; give the path of the {what}")
    if not p.exists():
        parent = next((q for q in p.parents if q.exists()), None)
        if parent is not None and not parent.is_dir():
            raise UserInputError(f"{field}: {p} lies under {parent}, which is a file; give the path of the {what}")
        raise UserInputError(f"{field}: {p}: file not found; check the path of the {what}")
    try:
        with open(p, "rb"):
            pass
    except OSError as exc:
        raise UserInputError(f"{field}: cannot read {p} ({exc.strerror}); check its permissions "
                             f"(e.g. `chmod u+r {p}`)") from None
    return p


def read_bytes(path, field: str, *, what: str = "file") -> bytes:
    """The bytes of a readable file (see :func:`readable_file`).

    Parameters
    ----------
    path : str or os.PathLike
        The file to read.
    field : str
        The option or dotted key the value came from, named at the start of
        every message (e.g. ``"--out"`` or ``"trim.airspeed_mps"``).
    what : str, optional
        What the file is called in the messages (default ``"file"``).

    Returns
    -------
    bytes
        The whole content of the file.
    """
    p = readable_file(path, field, what=what)
    try:
        return p.read_bytes()
    except OSError as exc:
        raise UserInputError(f"{field}: cannot read {p} ({exc.strerror}); check the file") from None


def read_text(path, field: str, *, what: str = "file") -> str:
    """The UTF-8 text of a readable file (see :func:`readable_file`).

    Parameters
    ----------
    path : str or os.PathLike
        The file to read.
    field : str
        The option or dotted key the value came from, named at the start of
        every message (e.g. ``"--out"`` or ``"trim.airspeed_mps"``).
    what : str, optional
        What the file is called in the messages (default ``"file"``).

    Returns
    -------
    str
        The content decoded as UTF-8.
    """
    data = read_bytes(path, field, what=what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise UserInputError(f"{field}: {path} is not a UTF-8 text file; give a text {what}") from None


def _pathconf(folder, name: str, default: int) -> int:
    try:
        v = os.pathconf(folder, name)
    except (OSError, ValueError, AttributeError):  # not a folder, no such limit, or a platform without pathconf
        return default
    return int(v) if v and v > 0 else default


def name_max(folder) -> int:
    """The longest name (bytes) of a file or folder in ``folder``: ``PC_NAME_MAX``, else :data:`DEFAULT_NAME_MAX`.

    Parameters
    ----------
    folder : str or os.PathLike
        An existing folder whose file system is asked; if it is not one (or
        the platform has no ``pathconf``), :data:`DEFAULT_NAME_MAX` is returned.

    Returns
    -------
    int
        The limit, in bytes of the encoded name.
    """
    return _pathconf(folder, "PC_NAME_MAX", DEFAULT_NAME_MAX)


def _is_dir(p: Path) -> bool:
    try:
        return p.is_dir()
    except (OSError, ValueError):
        return False


def check_path_names(path, field: str) -> Path:
    """``path`` as a Path, checked to be one the file system can hold, before anything is made.

    Every name component must be at most :func:`name_max` bytes (of the
    deepest existing folder on the way), the whole path at most the system's
    ``PC_PATH_MAX``, with no NUL character and encodable as a file name.

    Parameters
    ----------
    path : str, bytes or os.PathLike
        The path to check; nothing is created.
    field : str
        The option or dotted key the value came from, named at the start of
        every message (e.g. ``"--out"`` or ``"trim.airspeed_mps"``).

    Returns
    -------
    pathlib.Path
        ``path`` as a Path.

    Example
    -------
    >>> check_path_names("x" * 300, "--out")
    Traceback (most recent call last):
    ...
    uav_fdi.errors.UserInputError: --out: the name 'xxxxxxxxxxxxxxxxxxxxxxxx...' is 300 bytes, more than the 255 \
the file system allows for one name; give a shorter name
    """
    text = os.fspath(path)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if not text:
        raise UserInputError(f"{field}: an empty path; give a file or folder name")
    if "\x00" in text:
        raise UserInputError(f"{field}: {text[:60]!r} holds a NUL character, which no file name can; give another "
                             "name")
    p = Path(text)
    try:
        full = os.fsencode(os.path.abspath(text))
        parts = [(part, os.fsencode(part)) for part in p.parts]
    except UnicodeEncodeError:
        raise UserInputError(f"{field}: {text[:60]!r} cannot be encoded as a file name on this system; use other "
                             "characters") from None
    known = Path(p.anchor) if p.is_absolute() else Path(".")
    for part, raw in (parts[1:] if p.is_absolute() else parts):
        limit = name_max(known)
        if len(raw) > limit:
            shown = part if len(part) <= 24 else part[:24] + "..."
            raise UserInputError(f"{field}: the name {shown!r} is {len(raw)} bytes, more than the {limit} the file "
                                 "system allows for one name; give a shorter name")
        nxt = known / part
        if _is_dir(nxt):
            known = nxt
    limit = _pathconf(known, "PC_PATH_MAX", DEFAULT_PATH_MAX)
    if len(full) >= limit:
        raise UserInputError(f"{field}: the path is {len(full)} bytes, more than the {limit - 1} the system allows; "
                             "give a shorter path")
    return p


def _probe(folder: Path, field: str) -> None:
    """Create and remove a probe file in ``folder`` (holds for root on a read-only file system and for ACLs)."""
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".uav-fdi-write-check-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise UserInputError(f"{field}: cannot write into {folder} ({exc.strerror}); give a folder you can write to") \
            from None


def output_path(path, field: str, *, folder: bool = False, create: bool = True, overwrite: bool = False) -> Path:
    """The check of an output option (file or folder) before any work starts; returns it as a Path.

    Every name component within the file system's limit and the whole path
    within the system's (:func:`check_path_names`); the parent writable; for a
    file (``folder=False``): not a folder and, unless ``overwrite``, not an
    existing file (see :func:`output_file`); for a folder: not a file, and
    created now (``create``) or, with ``create=False``, either an existing
    writable folder or one that can be made in the nearest existing folder
    above it (nothing is made yet).

    Parameters
    ----------
    path : str, bytes or os.PathLike
        The output file or folder.
    field : str
        The option or dotted key the value came from, named at the start of
        every message (e.g. ``"--out"`` or ``"trim.airspeed_mps"``).
    folder : bool, optional
        True if the output is a folder, False (default) if it is a file.
    create : bool, optional
        For a folder: create it now (default True); False only checks it could
        be made.  Ignored for a file.
    overwrite : bool, optional
        For a file: allow an existing file to be replaced (default False).
        Ignored for a folder.

    Example
    -------
    >>> import tempfile
    >>> d = Path(tempfile.mkdtemp())
    >>> output_path(d / "out.json", "--out") == d / "out.json"
    True
    >>> output_path(d / ("y" * 256), "--out-dir", folder=True)
    Traceback (most recent call last):
    ...
    uav_fdi.errors.UserInputError: --out-dir: the name 'yyyyyyyyyyyyyyyyyyyyyyyy...' is 256 bytes, more than the 255 \
the file system allows for one name; give a shorter name
    """
    p = check_path_names(path, field)
    if not folder:
        return output_file(p, field, overwrite=overwrite)
    if create:
        return writable_folder(p, field, create=True)
    if p.exists() and not p.is_dir():
        raise UserInputError(f"{field}: {p} is a file, not a folder; give a folder path")
    if p.is_dir():
        _probe(p, field)
        return p
    up = next((q for q in p.parents if q.exists()), Path("."))
    if not up.is_dir():
        raise UserInputError(f"{field}: {p} lies under {up}, which is a file, not a folder; give another folder")
    _probe(up, field)
    return p


def writable_folder(folder, field: str, *, create: bool = True) -> Path:
    """``folder`` as a Path, checked (and, if ``create``, created) writable before any work starts.

    The check creates and removes a probe file, so it also holds for root on a
    read-only file system and for access-control lists, where permission bits
    would mislead.

    Parameters
    ----------
    folder : str, bytes or os.PathLike
        The output folder.
    field : str
        The option or dotted key the value came from, named at the start of
        every message (e.g. ``"--out"`` or ``"trim.airspeed_mps"``).
    create : bool, optional
        Create the folder (and its parents) if missing (default True); False
        requires it to exist already.

    Returns
    -------
    pathlib.Path
        ``folder`` as a Path.
    """
    p = check_path_names(folder, field)
    if p.exists() and not p.is_dir():
        raise UserInputError(f"{field}: {p} is a file, not a folder; give a folder path")
    parent = next((q for q in p.parents if q.exists()), None)
    if not p.exists() and parent is not None and not parent.is_dir():
        raise UserInputError(f"{field}: {p} lies under {parent}, which is a file, not a folder; give another folder")
    try:
        if create:
            p.mkdir(parents=True, exist_ok=True)
        elif not p.is_dir():
            raise UserInputError(f"{field}: folder {p} does not exist; create it or choose another path")
    except OSError as exc:
        raise UserInputError(f"{field}: cannot write into {p} ({exc.strerror}); give a folder you can write to") \
            from None
    _probe(p, field)
    return p


def output_file(path, field: str, *, overwrite: bool = True) -> Path:
    """``path`` as a Path for a new output file, checked before any work starts.

    Its folder must exist and be writable; ``path`` must not be a folder, and
    must not exist unless ``overwrite``.

    Parameters
    ----------
    path : str, bytes or os.PathLike
        The output file.
    field : str
        The option or dotted key the value came from, named at the start of
        every message (e.g. ``"--out"`` or ``"trim.airspeed_mps"``).
    overwrite : bool, optional
        Allow an existing file to be replaced (default True); it is then
        checked writable.

    Returns
    -------
    pathlib.Path
        ``path`` as a Path.
    """
    p = check_path_names(path, field)
    if p.is_dir():
        raise UserInputError(f"{field}: {p} is a folder; give a file name (e.g. {p / 'out.json'})")
    if p.exists() and not overwrite:
        raise UserInputError(f"{field}: {p} exists; give a new file name (nothing is overwritten)")
    parent = p.parent
    if parent.exists() and not parent.is_dir():
        raise UserInputError(f"{field}: {p} lies under {parent}, which is a file, not a folder; give another path")
    if not parent.exists():
        up = next((q for q in parent.parents if q.exists()), None)
        if up is not None and not up.is_dir():
            raise UserInputError(f"{field}: {p} lies under {up}, which is a file, not a folder; give another path")
        raise UserInputError(f"{field}: folder {parent} does not exist; create it or choose another path")
    writable_folder(parent, field, create=False)
    if p.exists():
        try:
            with open(p, "ab"):
                pass
        except OSError as exc:
            raise UserInputError(f"{field}: cannot write {p} ({exc.strerror}); give a file you can write") from None
    return p
