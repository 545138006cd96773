"""The README's Quick start and .ci/run agree, and the CLI contract holds."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from uav_fdi.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _quick_start_lines():
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Quick start\s+```\n(.*?)```", text, re.S).group(1)
    return [ln for ln in block.splitlines() if ln.strip()]


def test_quick_start_has_exactly_two_lines_and_ci_runs_the_test_line():
    lines = _quick_start_lines()
    assert len(lines) == 2
    assert "uav-fdi demo" in lines[0] and "pytest" in lines[1]
    assert "--durations=15" in lines[1].split()  # the suite reports its slowest tests
    ci = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert lines[1].strip() in ci


def test_help_describes_every_option(capsys):
    for argv in (["--help"], ["trim", "--help"], ["demo", "--help"], ["aircraft", "--help"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 0
    out = capsys.readouterr().out
    for opt in ("--backend", "--airspeed-mps", "--altitude-m", "--bank-deg", "--json", "--out"):
        assert opt in out


def test_trim_json_contract(capsys):
    assert main(["trim", "--backend", "builtin", "--airspeed-mps", "25", "--altitude-m", "100", "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    d = json.loads(out)
    for key in ("aircraft", "backend", "state_names", "input_names", "x", "u", "A", "B", "residual", "modes",
                "isolability"):
        assert key in d
    assert set(d["modes"]) >= {"short_period", "phugoid", "roll", "dutch_roll", "spiral"}
    for m in d["modes"].values():
        assert {"eigenvalues", "natural_frequency_rad_s", "damping"} <= set(m)
    assert len(d["A"]) == 9 and len(d["B"][0]) == 6
    assert d["isolability"]["groups"][0]["rank_CB"] == 3


@pytest.mark.parametrize(
    "argv, match",
    [
        (["trim", "--backend", "xplane", "--airspeed-mps", "25", "--altitude-m", "100"], "invalid choice: 'xplane'"),
        (["trim", "--airspeed-mps", "-4", "--altitude-m", "100"], "airspeed_mps: must be positive"),
        (["trim", "--airspeed-mps", "fast", "--altitude-m", "100"], "expected a number"),
        (["trim", "--airspeed-mps", "25", "--altitude-m", "100", "--aircraft", "nowhere"], "no aircraft folder"),
        (["trim", "--airspeed-mps", "8", "--altitude-m", "100"], "below the stall speed"),
    ],
)
def test_bad_input_exit_2_with_message(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert re.search(match, err)
    assert "Traceback" not in err


def test_malformed_parameter_file_in_a_subprocess(tmp_path):
    d = tmp_path / "broken"
    d.mkdir()
    (d / "aircraft.toml").write_text("name = 'broken'\nmass = [\n")
    proc = subprocess.run(
        [sys.executable, "-m", "uav_fdi.cli", "trim", "--airspeed-mps", "25", "--altitude-m", "100",
         "--aircraft", str(d)],
        capture_output=True, text=True, cwd=ROOT,
    )
    assert proc.returncode == 2
    assert "malformed TOML" in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stdout == ""
