"""``placing-bt compare``: finished campaigns side by side with the paper, refused input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from placing_bt.commands.cli import main
from placing_bt.commands.evaluation.stats import wilson_interval


def _average(successes: int, n: int) -> dict:
    return {"n": n, "successes": successes, "success_rate": successes / n,
            "wilson95": list(wilson_interval(successes, n))}


def _campaign(folder: Path, sensor: str, table2: dict[str, tuple[int, int]]) -> Path:
    folder.mkdir()
    tables = {"2": {"title": "seven unseen household objects", "methods": list(table2),
                    "cells": {m: {"average": _average(*counts)} for m, counts in table2.items()}}}
    (folder / "summary.json").write_text(json.dumps(
        {"protocol": {"sensor": sensor}, "tables": tables}))
    return folder


def test_campaigns_side_by_side_with_the_paper(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    real = _campaign(tmp_path / "r", "realistic", {"placenet-tactile": (116, 140),
                                                   "pca": (63, 140)})
    ideal = _campaign(tmp_path / "i", "ideal", {"placenet-tactile": (140, 140)})
    assert main(["compare", str(real), str(ideal)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "Table 2, seven unseen household objects: pooled success over its objects"
    assert lines[2] == ("| Method | `realistic` (r): % Suc. [95%] | `ideal` (i): % Suc. [95%] "
                        "| paper |")
    low, high = wilson_interval(116, 140)
    assert lines[4] == (f"| Tactile PlaceNet | 82.9% [{100 * low:.0f}–{100 * high:.0f}] | "
                        "100% [97–100] | 85% |")
    assert lines[5].startswith("| PCA (Tactile) | 45% [") and lines[5].endswith(" | — | 65% |")


def test_a_folder_without_a_finished_campaign_is_refused(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    good = _campaign(tmp_path / "r", "realistic", {"pca": (1, 2)})
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["compare", str(good), str(empty)]) == 2
    assert f"{empty}: no summary.json" in capsys.readouterr().err
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "summary.json").write_text('{"tables": {}}')
    assert main(["compare", str(broken)]) == 2
    assert "needs protocol.sensor and tables" in capsys.readouterr().err
    (broken / "summary.json").write_text(
        '{"protocol": {"sensor": "ideal"}, "tables": {"one": {"title": "t"}}}')
    assert main(["compare", str(broken)]) == 2
    assert "table 'one' is not a campaign table" in capsys.readouterr().err
    (broken / "summary.json").write_text("{not json")
    assert main(["compare", str(broken)]) == 2
    assert "not JSON" in capsys.readouterr().err
    assert main(["compare", str(good), str(good)]) == 2
    assert "the same folder is given twice" in capsys.readouterr().err
