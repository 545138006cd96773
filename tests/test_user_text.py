"""Docs, docstrings, tests and benchmarks speak to users: no internal issue numbers.

A reader has no access to the project's tracker, so "(issue 17)" in a docstring or a
page title says nothing; the text says what the thing is instead.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: "issue 12", "issues 3 and 4", "issue #12", "(issue", "the issue's": references to a tracker entry.
TRACKER = re.compile(r"\bissues? #?\d+|\(issue\b|\bthe issue's\b", re.I)


def _files() -> list[Path]:
    files = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    for folder in ("uav_fdi", "tests", "benchmarks"):
        files += sorted((ROOT / folder).rglob("*.py"))
    return [f for f in files if f.resolve() != Path(__file__).resolve()]


def test_the_files_are_found():
    names = {f.relative_to(ROOT).as_posix() for f in _files()}
    assert {"README.md", "docs/architecture.md", "uav_fdi/__init__.py", "benchmarks/bench_speed.py"} <= names


@pytest.mark.parametrize("text, found", [("the contract (issue 17).", True), ("Issue 14 asks", True),
                                         ("issue #3", True), ("mask #1 must have n = 4", False),
                                         ("any issue with the file", False)])
def test_the_pattern(text, found):
    assert bool(TRACKER.search(text)) == found


def test_no_issue_numbers_in_user_facing_text():
    hits = []
    for f in _files():
        for k, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            if TRACKER.search(line):
                hits.append(f"{f.relative_to(ROOT)}:{k}: {line.strip()}")
    assert not hits, "internal issue numbers (say what the thing is instead):\n" + "\n".join(hits)
