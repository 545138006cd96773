"""pyproject's explicit package list covers every sub-package of the source tree."""

import json
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        ".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "uav_fdi").rglob("__init__.py")
    }
    assert found | {"uav_fdi.aircraft_data", "uav_fdi.scenarios_data", "uav_fdi.trim_data"} == listed


def test_aircraft_data_is_shipped():
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    files = globs["uav_fdi.aircraft_data"]
    base = ROOT / "aircraft"
    shipped = {p for g in files for p in base.glob(g)}
    needed = {p for p in base.rglob("*") if p.is_file()}
    assert needed <= shipped, sorted(map(str, needed - shipped))


def test_wheel_ships_trim_files_and_monitor_runs_with_defaults(tmp_path):
    """Build the wheel, install it into a fresh folder and run `uav-fdi monitor` with its default --trim there.

    The monitor's default trim file (and the `schedule = "trim-files"` gain schedule) must come from the
    installed package, not from a checkout: the command runs outside the repository with only the
    installed folder on its path.
    """
    import shutil
    import subprocess
    import sys

    from uav_fdi.mavlink.telemetry import TelemetryStream
    from uav_fdi.mavlink.tlog import TlogWriter
    from uav_fdi.runtime.loop import fly
    from uav_fdi.runtime.scenario import parse_scenario

    src = tmp_path / "src"  # a copy: the build writes build/ and egg-info beside the sources
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "uav_fdi", "aircraft", "scenarios", "trim"):
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            shutil.copy(ROOT / name, src / name)
    wheels, site, work = tmp_path / "wheels", tmp_path / "site", tmp_path / "work"
    work.mkdir()
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(wheels), str(src)],
                   check=True, capture_output=True, timeout=300)
    (wheel,) = wheels.glob("uav_fdi-*.whl")
    subprocess.run([*pip, "install", "--no-deps", "-q", "--target", str(site), str(wheel)], check=True,
                   capture_output=True, timeout=300)
    shipped = sorted(p.name for p in (site / "uav_fdi" / "trim_data").glob("*.json"))
    assert shipped == sorted(p.name for p in (ROOT / "trim").glob("*.json"))

    tlog = work / "telemetry.tlog"
    doc = {"name": "wheel", "duration_s": 2.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}
    fly(parse_scenario(doc), write_log=False, hooks=[TelemetryStream(tlog=TlogWriter(tlog, epoch_s=1.7e9))])
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(site), "HOME": str(work), "MPLCONFIGDIR": str(work),
           "OMP_NUM_THREADS": "1", "PYTHONNOUSERSITE": "1"}
    code = ("import sys, uav_fdi, uav_fdi.control.autopilot as a; from uav_fdi.cli import main; "
            "print(uav_fdi.__file__); print(a.TRIM_DIR); sys.exit(main(sys.argv[1:]))")
    p = subprocess.run([sys.executable, "-c", code, "monitor", "--telemetry", str(tlog), "--json"], cwd=work,
                       env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    where, trim_dir, payload = p.stdout.splitlines()[:3]
    assert Path(where).is_relative_to(site) and Path(trim_dir) == site / "uav_fdi" / "trim_data"
    res = json.loads(payload)
    assert Path(res["trim"]) == site / "uav_fdi" / "trim_data" / "builtin_25mps_100m.json"
    assert res["frames_processed"] >= 190 and not res["detected"]  # 2 s at 100 Hz, fault-free
