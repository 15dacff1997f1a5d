"""docs/safety.md is what strongarm.safety.safety_markdown() produces today (the runtime's fault table
and the faults injected into the exported example designs, ~30 s), and every row of both tables passes."""

import re
import shutil
from pathlib import Path

import pytest

from strongarm import hil
from strongarm.safety import safety_markdown

DOC = Path(__file__).resolve().parents[1] / "docs" / "safety.md"
needs_cc = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler")


@pytest.fixture(scope="module")
def text():
    return safety_markdown()


@needs_cc
def test_safety_markdown_is_current(text):
    committed = DOC.read_text()
    assert text == committed, ("docs/safety.md is stale: python3 -c \"import strongarm.safety as s; "
                               "open('docs/safety.md', 'w').write(s.safety_markdown())\"")


def _rows(doc, first):
    """Table rows whose first cell matches ``first`` (a regex), as lists of cells."""
    return [[c.strip() for c in line.strip().strip("|").split(" | ")]
            for line in doc.splitlines() if re.match(rf"^\| ({first}) \|", line)]


def test_every_fault_row_of_the_runtime_table_passes():
    doc = DOC.read_text()
    rows = _rows(doc, r"\d+")
    assert len(rows) == 11
    faults = [r[1] for r in rows]
    for needed in ("NaN", "spike", "stuck", "dropped", "frozen encoder", "late step", "lost link", "lets go",
                   "contact lost with the load", "saturation"):
        assert any(needed in f for f in faults), needed
    for r in rows:
        assert r[-1] == "PASS", r
        assert r[-3] == "yes", r  # at rest within the stated time
        if r[0] != "0":
            assert r[3] == "yes", r  # detected
    assert "11 of 11 rows pass." in doc


def test_every_fault_row_of_the_exported_designs_passes():
    doc = DOC.read_text()
    rows = _rows(doc, "kazerooni_part2|kazerooni1990|gadi2013")
    assert len(rows) == 21
    for r in rows:
        assert r[3] == "yes" and r[2] in r[4] and r[-3] == "yes" and r[-1] == "PASS", r
    assert "21 of 21 rows pass." in doc


@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed")
def test_the_table_is_the_one_the_cmake_build_prints(text):
    exe = hil.build_runtime() / "sa_fault_table"
    assert hil.fault_table(exe).strip("\n") in text
