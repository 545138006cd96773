"""Helpers of the hardening tests: run the CLI in-process, snapshot folders, write TOML, run as another user."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import io
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from uav_fdi.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = {"name": "h", "backend": "builtin", "duration_s": 2.0,
            "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}


def cli(argv, cwd=None):
    """(exit code, stdout, stderr) of ``uav-fdi ARGV`` in this process; an escaping exception is a traceback.

    Any exception other than SystemExit propagates, so the calling test fails with the traceback.
    """
    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main([str(a) for a in argv])
    finally:
        os.chdir(old)
    return rc, out.getvalue(), err.getvalue()


def error_line(err: str) -> str:
    """The one ``error:`` line of stderr (asserts there is exactly one and no traceback)."""
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, err
    # argparse's usage lines may precede it; nothing else may (no warnings before the error)
    others = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith(("error:", "usage:", " "))]
    assert not others, err
    return lines[0]


def assert_rejected(argv, pattern=None, cwd=None) -> str:
    import re

    rc, _, err = cli(argv, cwd=cwd)
    assert rc == 2, (argv, rc, err)
    line = error_line(err)
    if pattern is not None:
        assert re.search(pattern, line), line
    return line


def snapshot(folder) -> dict:
    """Every file under ``folder``: relative path -> (size, sha256, mtime_ns)."""
    folder = Path(folder)
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            out[str(p.relative_to(folder))] = (p.stat().st_size, hashlib.sha256(p.read_bytes()).hexdigest(),
                                               p.stat().st_mtime_ns)
        elif p.is_dir():
            out[str(p.relative_to(folder)) + "/"] = None
    return out


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def dumps_toml(doc: dict, prefix: str = "") -> str:
    """A small TOML writer for test documents (tables as sections, arrays of tables inline)."""
    lines, subs = [], []
    for k, v in doc.items():
        if isinstance(v, dict) and v:
            subs.append((k, v))
        else:
            lines.append(f"{json.dumps(str(k))} = {_toml_value(v)}")
    text = "\n".join(lines) + ("\n" if lines else "")
    for k, v in subs:
        name = f"{prefix}.{json.dumps(str(k))}" if prefix else json.dumps(str(k))
        text += f"\n[{name}]\n" + dumps_toml(v, name)
    return text


def copy_aircraft(dest: Path) -> Path:
    """A copy of the aerosonde aircraft folder (with its JSBSim files) at ``dest``."""
    shutil.copytree(ROOT / "aircraft" / "aerosonde", dest)
    return dest


def world_dir() -> Path:
    """A fresh folder every user can enter (for the tests that run as another user)."""
    d = Path(tempfile.mkdtemp(prefix="uav-fdi-hardening-", dir="/tmp"))
    d.chmod(0o755)
    return d


def run_as_other_user(argv, cwd, timeout=120) -> subprocess.CompletedProcess:
    """``uav-fdi ARGV`` in a subprocess as an ordinary user.

    As root the command runs as ``nobody`` (setpriv), since root may write anywhere and read every file;
    as an ordinary user it runs as that user.  Returns the completed process.
    """
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(cwd), "MPLCONFIGDIR": str(cwd),
           "PYTHONDONTWRITEBYTECODE": "1", "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "uav_fdi.cli", *map(str, argv)]
    if os.geteuid() == 0:
        cmd = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", *cmd]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@functools.lru_cache(maxsize=None)
def can_run_as_other_user() -> bool:
    """Whether ``run_as_other_user`` works here: as root, ``setpriv`` must exist and the ordinary user must
    be able to import the package's dependencies (an interpreter under root's home may not let it)."""
    if os.geteuid() != 0:
        return True
    if shutil.which("setpriv") is None:
        return False
    probe = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", sys.executable, "-c",
             "import numpy, scipy, tomllib"]
    try:
        return subprocess.run(probe, capture_output=True, timeout=60, cwd="/").returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False
