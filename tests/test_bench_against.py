"""``placing-bt bench trees|episode|world --against REV``: this source against another revision's.

The loader moved from ``placing_bt/trees/`` into ``py_trees_btcpp`` at the merge e4ec800; its
first parent is a revision from before. Each side measures in a child process on its own
source, so a revision with another layout is measured the same way as this one.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from placing_bt.commands.bench import generated_tree_xml
from placing_bt.commands.bench_against import tree_load_against, world_against
from placing_bt.commands.cli import main

ROOT = Path(__file__).resolve().parents[1]
BEFORE_THE_SPLIT = "e4ec800^1"


def _has(revision: str) -> bool:
    return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", "--quiet",
                           f"{revision}^{{commit}}"], capture_output=True,
                          check=False).returncode == 0


def test_a_revision_that_is_not_one_is_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "trees", "--against", "no-such-revision"]) == 2
    error = capsys.readouterr().err
    assert "--against no-such-revision: names no commit" in error


def test_against_is_refused_where_there_is_nothing_to_compare(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "campaign", "--against", "HEAD"]) == 2
    assert "--against is for trees, episode and world, not campaign" in capsys.readouterr().err


@pytest.mark.parametrize(("arguments", "why"), [
    (["world", "--physics", "kinematic-arm"], "it sets this source's physics in world or "
                                              "episode --against REV"),
    (["trees", "--against", "HEAD", "--physics", "kinematic-arm"], "it sets this source's"),
    (["episode", "--against", "HEAD", "--physics", "no-such"], "unknown physics 'no-such'"),
])
def test_physics_is_refused_where_it_sets_nothing_or_names_none(
        arguments: list[str], why: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", *arguments]) == 2
    error = capsys.readouterr().err
    assert f"--physics {arguments[-1]}: {why}" in error and "Traceback" not in error


def test_world_against_a_revision_times_this_source_on_the_physics_asked_for(
        capsys: pytest.CaptureFixture[str]) -> None:
    """HEAD's source runs its default physics, this one kinematic-arm: the physics alone is
    several times faster here, so the printed ratio says which side ran what."""
    world_against("HEAD", rounds=1, seconds=0.5, physics="kinematic-arm")
    out = capsys.readouterr().out
    assert "this source on the 'kinematic-arm' physics" in out
    figures = {}
    for label in ("physics only", "with pads at 100 Hz", "placing-like motion"):
        found = re.search(rf"{label}: +([0-9.]+) against +([0-9.]+) = ([0-9.]+) x \(median of "
                          rf"the rounds' ratios ([0-9.]+) x\)", out)
        assert found, out
        ours, theirs, ratio, paired = (float(value) for value in found.groups())
        assert ratio == pytest.approx(ours / theirs, abs=0.01)
        figures[label] = paired
    assert figures["physics only"] > 1.5


@pytest.mark.skipif(not _has(BEFORE_THE_SPLIT), reason="a checkout without that history")
def test_tree_load_against_a_revision_from_before_the_loader_moved(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "small.xml"
    path.write_text(generated_tree_xml(200))
    tree_load_against(BEFORE_THE_SPLIT, path, rounds=1)
    line = capsys.readouterr().out
    found = re.search(r"this source ([0-9.]+) s, 'e4ec800\^1' ([0-9.]+) s = ([0-9.]+) x", line)
    assert found, line
    ours, theirs, ratio = (float(value) for value in found.groups())
    assert ours > 0 and theirs > 0 and ratio == pytest.approx(ours / theirs, rel=0.05)
