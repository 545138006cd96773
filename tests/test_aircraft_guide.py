"""docs/aircraft.md runs: every command of its ``console`` blocks, in order, in a sandbox folder.

A line ``$ CMD`` is a command (``# exit N`` at its end: the exit code it must give, else 0); a command that
ends with ``<<'EOF'`` takes the lines up to ``EOF``; other lines are shown output, checked against the
command's (``...`` stands for anything).  ``uav-fdi`` runs in this interpreter (:func:`hostile.cli`), the
rest (``cp``, ``sed``, ``cat``) in bash.  The sandbox links the repository's ``aircraft/`` and
``scenarios/``; nothing under them is written.
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess

from hostile import ROOT, cli, snapshot

GUIDE = ROOT / "docs" / "aircraft.md"


def guide_commands(text: str) -> list:
    """(command, expected exit code, expected output lines) of each ``$`` line in the console blocks."""
    out, block, cmd = [], False, None
    lines = iter(text.splitlines())
    for line in lines:
        if line.startswith("```"):
            block = line.strip() == "```console"
            continue
        if not block:
            continue
        if line.startswith("$ "):
            c = line[2:]
            m = re.search(r"\s+#\s*exit (\d+)\s*$", c)
            rc = int(m.group(1)) if m else 0
            c = c[:m.start()] if m else c
            if c.rstrip().endswith("<<'EOF'"):
                body = []
                for more in lines:
                    body.append(more)
                    if more == "EOF":
                        break
                c = c + "\n" + "\n".join(body)
            cmd = [c, rc, []]
            out.append(cmd)
        elif cmd is not None and line.strip():
            cmd[2].append(line)
    return out


def _matches(expected: str, text: str) -> bool:
    pattern = ".*".join(re.escape(part) for part in expected.split("..."))
    return re.search(pattern, text) is not None


def test_the_guide_has_its_commands():
    cmds = [c for c, _, _ in guide_commands(GUIDE.read_text())]
    assert any(c.startswith("uav-fdi calibrate") for c in cmds)
    assert any(c.startswith("uav-fdi campaign") for c in cmds)
    assert any(c.startswith("uav-fdi aircraft import-jsbsim") for c in cmds)


def test_the_guide_runs(tmp_path):
    before = snapshot(ROOT / "aircraft")
    (tmp_path / "aircraft").symlink_to(ROOT / "aircraft")
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    outputs = {}
    for cmd, rc_expected, shown in guide_commands(GUIDE.read_text()):
        if cmd.startswith("uav-fdi "):
            rc, out, err = cli(shlex.split(cmd)[1:], cwd=tmp_path)
        else:
            p = subprocess.run(["bash", "-c", cmd], cwd=tmp_path, capture_output=True, text=True, timeout=60)
            rc, out, err = p.returncode, p.stdout, p.stderr
        assert rc == rc_expected, (cmd, rc, err[-2000:])
        for line in shown:
            assert _matches(line, out + err), (cmd, line, (out + err)[-2000:])
        outputs[cmd.split(" --")[0]] = out
    # what the guide promises of the results
    fly = json.loads(outputs["uav-fdi fly scenarios/airspeed-step.toml"])
    assert fly["calibrated"] is True and fly["aircraft"].endswith("my-plane")
    toml = (tmp_path / "my-plane" / "fdi.toml").read_text()
    assert "aircraft_digest" in toml
    summary = json.loads((tmp_path / "my-plane-campaign" / "summary.json").read_text())
    assert summary["finished"] == 4 and summary["uncalibrated_flights"] == 0
    assert "rank C B = 4 of 4" in outputs["uav-fdi check"] or "rank C B = 6 of 6" in outputs["uav-fdi check"]
    assert snapshot(ROOT / "aircraft") == before
