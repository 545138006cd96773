"""The README's "From Python" example runs as a doctest and prints what it shows."""

from __future__ import annotations

import doctest
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FLAGS = doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS


def _from_python_block() -> tuple[str, int]:
    """The ``pycon`` block of README.md's "From Python" section, and the README line it starts on."""
    text = (ROOT / "README.md").read_text()
    section = re.search(r"^## From Python\n(.*?)(?=^## )", text, re.S | re.M)
    assert section, 'README.md has no "## From Python" section'
    block = re.search(r"^```pycon\n(.*?)^```", section.group(1), re.S | re.M)
    assert block, 'README.md\'s "From Python" section has no ```pycon block'
    line = text[:section.start(1) + block.start(1)].count("\n")
    return block.group(1), line


def _run(source: str, line: int = 0) -> doctest.TestResults:
    test = doctest.DocTestParser().get_doctest(source, {}, "README.md: From Python", "README.md", line)
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    runner.run(test)
    return runner.summarize(verbose=False)


def test_the_example_flies_detects_isolates_and_estimates():
    source, line = _from_python_block()
    assert "fly(" in source and 'summary["isolated"]' in source and "u_hat" in source
    res = _run(source, line)
    assert res.attempted >= 8
    assert res.failed == 0, f"{res.failed} of {res.attempted} README examples failed (output above)"


@pytest.mark.parametrize("broken, failures", [(">>> 1 + 1\n3\n", 1), (">>> 1 + 1\n2\n", 0),
                                               (">>> {}['isolated']\n'elevator_right'\n", 1)])
def test_the_runner_reports_a_wrong_output(broken, failures):
    assert _run(broken).failed == failures
