"""The docs, model cards and tests describe the software, never how or when it was made.

No rounds, sittings or sessions of work, no brief, no issue of ours, no path of a developer's
machine, no module of sim_world that does not exist. (Upstream bugs keep their names:
"BT.CPP issue #1029" is about BT.CPP.)
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCANNED = sorted(
    [ROOT / "README.md", ROOT / "CHANGELOG.md",
     *(ROOT / "docs").rglob("*.md"), *(ROOT / "models").rglob("*.md"),
     *(path for suffix in ("*.py", "*.toml", "*.xml", "*.md")
       for path in (ROOT / "tests").rglob(suffix) if path.name != Path(__file__).name)])

# (pattern, what it says about the text); matched case-insensitively.
WORDS = (
    (r"\b(this|that|an? earlier|earlier|the previous|previous|the last|next|a later|later|"
     r"each|every|one|the first|the second) (round|sitting|session)s?\b", "when the work was done"),
    (r"\bround \d+\b|\bsessions?\b(?!\.py)|\bsittings?\b", "a sitting of work"),
    (r"\bbriefs?\b", "a brief"),
    (r"\bthe issue\b|(?<!BT\.CPP )\bissues? #?\d+", "an issue of the project"),
    (r"(?<![\w.])/(work|home|root|Users|mnt|opt)/", "a path of a developer's machine"),
)


def _problems(path: Path, *, root: Path = ROOT) -> list[str]:
    found = []
    shown = path.relative_to(root)
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        for pattern, what in WORDS:
            match = re.search(pattern, line, flags=re.IGNORECASE)
            if match:
                found.append(f"{shown}:{number}: {match.group(0)!r} ({what})")
        for module in re.findall(r"\bsim_world\.(\w+)", line):
            if not ((ROOT / "sim_world" / f"{module}.py").is_file()
                    or (ROOT / "sim_world" / module).is_dir()):
                found.append(f"{shown}:{number}: sim_world.{module} does not exist")
    return found


def test_something_is_scanned() -> None:
    names = {path.relative_to(ROOT).as_posix() for path in SCANNED}
    assert {"README.md", "docs/TESTING.md", "models/ideal/placenet-tactile.md",
            "tests/conftest.py"} <= names


@pytest.mark.parametrize("text,caught", [
    ("measured in an earlier round", True), ("this session's figures", True),
    ("as the brief asks", True), ("what the issue says", True), ("(issue 14)", True),
    ("data: `/work/datasets/train_v2`", True), ("sim_world.collect v1", True),
    ("a write / read round trip", False), ("BT.CPP issue #1029", False),
    ("`/tmp/ray/session_latest/logs`", False), ("`sim_world.snapshot`", False),
])
def test_the_scan_catches_what_it_should(tmp_path: Path, text: str, caught: bool) -> None:
    probe = tmp_path / "probe.md"
    probe.write_text(text + "\n")
    assert bool(_problems(probe, root=tmp_path)) == caught, _problems(probe, root=tmp_path)


def test_no_doc_card_or_test_speaks_of_how_or_when_it_was_made() -> None:
    problems = [problem for path in SCANNED for problem in _problems(path)]
    assert problems == []
