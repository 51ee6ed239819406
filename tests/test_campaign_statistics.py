"""The campaign's statistics on synthetic results.csv rows: counts, rates, Wilson intervals,
means and sample stds, the paper's Average column, failure classes, tables.

test_evaluation.py runs a real smoke campaign and checks its summary against its CSV.
"""

from __future__ import annotations

import math
import statistics

import pytest

from placing_bt.commands.evaluation import (
    COLUMNS,
    Cell,
    average_stats,
    cell_stats,
    format_error,
    format_success,
    read_rows,
    summarize,
    wilson_interval,
    write_rows,
)


def row(obj: str, method: str, *, success: bool, error: float | None = 0.1,
        reason: str = "") -> dict[str, str]:
    values = {"object": obj, "method": method, "arm_pose": "0", "in_hand_deg": "15",
              "repeat": "0", "seed": "1", "success": str(success),
              "angular_error_rad": "" if error is None else f"{error}",
              "failure_reason": "" if success else (reason or "object toppled: tilt 40.0 deg"),
              "sim_time_s": "9.0", "wall_time_s": "1.0", "sensor": "realistic"}
    assert tuple(values) == COLUMNS
    return values


def test_counts_are_the_rows() -> None:
    rows = [row("cylinder", "pca", success=True), row("cylinder", "pca", success=False),
            row("cylinder", "pca", success=True), row("cylinder", "pca", success=True)]
    stats = cell_stats(rows)
    assert (stats["n"], stats["successes"], stats["success_rate"]) == (4, 3, 0.75)
    assert stats["wilson95"] == list(wilson_interval(3, 4))


def test_an_empty_cell_has_no_rate() -> None:
    stats = cell_stats([])
    assert (stats["n"], stats["successes"], stats["success_rate"]) == (0, 0, None)
    assert stats["angular_error"] == {"n": 0, "mean": None, "std": None}
    assert stats["wilson95"] == [0.0, 1.0]


def test_angular_error_is_the_mean_and_sample_std_of_the_valid_estimates() -> None:
    rows = [row("cuboid", "pca", success=True, error=0.1),
            row("cuboid", "pca", success=True, error=0.3),
            row("cuboid", "pca", success=False, error=None, reason="invalid estimate"),
            row("cuboid", "pca", success=False, error=0.8)]
    error = cell_stats(rows)["angular_error"]
    assert error["n"] == 3
    assert error["mean"] == pytest.approx(0.4)
    assert error["std"] == pytest.approx(statistics.stdev([0.1, 0.3, 0.8]))  # n - 1
    assert error["std"] > statistics.pstdev([0.1, 0.3, 0.8])


def test_a_single_estimate_has_std_zero() -> None:
    error = cell_stats([row("cuboid", "pca", success=True, error=0.2)])["angular_error"]
    assert error == {"n": 1, "mean": pytest.approx(0.2), "std": 0.0}


def test_failures_are_counted_by_class_without_their_numbers() -> None:
    rows = [row("c", "m", success=False, reason="object toppled: tilt 40.0 deg > 10 deg"),
            row("c", "m", success=False, reason="object toppled: tilt 23.5 deg > 10 deg"),
            row("c", "m", success=False, reason="no table contact within the 15.0 s timeout"),
            row("c", "m", success=True)]
    assert cell_stats(rows)["failures"] == {
        "no table contact within the # s timeout": 1,
        "object toppled: tilt # deg > # deg": 2}


def test_the_average_column_is_the_papers() -> None:
    # The README's example: PCA, Table 1: 0.07 +- 0.02 and 0.83 +- 0.42 -> 0.45 +- 0.22.
    per_object = [{"angular_error": {"n": 20, "mean": 0.07, "std": 0.02}},
                  {"angular_error": {"n": 20, "mean": 0.83, "std": 0.42}},
                  {"angular_error": {"n": 0, "mean": None, "std": None}}]  # skipped
    rows = ([row("cylinder", "pca", success=True, error=0.07)] * 3
            + [row("cuboid", "pca", success=False, error=0.83)])
    average = average_stats(per_object, rows)
    assert average["angular_error"]["mean"] == pytest.approx(0.45)
    assert average["angular_error"]["std"] == pytest.approx(0.22)
    assert average["angular_error"]["n"] == 4
    assert average["pooled_angular_error"]["mean"] == pytest.approx((3 * 0.07 + 0.83) / 4)
    assert (average["n"], average["successes"], average["success_rate"]) == (4, 3, 0.75)


def test_summary_counts_equal_the_rows_of_results_csv(tmp_path) -> None:
    rows = ([row("cylinder", "oracle", success=True)] * 3
            + [row("cylinder", "oracle", success=False)]
            + [row("cuboid", "oracle", success=True)] * 2
            + [row("cylinder", "pca", success=False)] * 2
            + [row("pringles", "pca", success=True)] * 5
            + [row("pringles", "pca", success=False)])
    rows = [{**values, "repeat": str(i)} for i, values in enumerate(rows)]  # one row a trial
    write_rows(tmp_path / "results.csv", rows)
    read = read_rows(tmp_path / "results.csv")
    cells = [Cell(1, "cylinder", "oracle"), Cell(1, "cuboid", "oracle"),
             Cell(1, "cylinder", "pca"), Cell(1, "cuboid", "pca"), Cell(2, "pringles", "pca")]
    tables = summarize(cells, read)
    assert list(tables) == ["1", "2"]
    assert tables["1"]["objects"] == ["cylinder", "cuboid"]
    assert tables["1"]["methods"] == ["oracle", "pca"]
    for table in tables.values():
        for method, by_object in table["cells"].items():
            for obj in table["objects"]:
                mine = [r for r in read if r["object"] == obj and r["method"] == method]
                assert by_object[obj]["n"] == len(mine)
                assert by_object[obj]["successes"] == sum(r["success"] == "True" for r in mine)
            pooled = [r for r in read if r["method"] == method and r["object"] in
                      table["objects"]]
            assert by_object["average"]["n"] == len(pooled)
            assert by_object["average"]["successes"] == sum(r["success"] == "True"
                                                            for r in pooled)
    assert tables["1"]["cells"]["oracle"]["cylinder"]["successes"] == 3
    assert tables["1"]["cells"]["pca"]["cuboid"]["n"] == 0
    assert tables["2"]["cells"]["pca"]["average"]["success_rate"] == pytest.approx(5 / 6)
    total = sum(s["n"] for t in tables.values() for m in t["cells"].values()
                for o, s in m.items() if o != "average")
    assert total == len(read) == 14


@pytest.mark.parametrize("k,n", [(0, 20), (1, 20), (10, 20), (19, 20), (20, 20), (7, 13)])
def test_wilson_interval_contains_the_rate_and_stays_in_0_1(k: int, n: int) -> None:
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    assert lo < hi
    # Symmetric: k successes bound like n - k failures mirrored.
    mirrored = wilson_interval(n - k, n)
    assert lo == pytest.approx(1.0 - mirrored[1]) and hi == pytest.approx(1.0 - mirrored[0])


def test_wilson_interval_is_the_score_interval() -> None:
    z = 1.959963984540054
    k, n = 7, 13
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert wilson_interval(k, n) == pytest.approx((centre - half, centre + half))
    assert wilson_interval(0, 20) == (0.0, pytest.approx(0.16113, abs=1e-4))
    assert wilson_interval(20, 20) == (pytest.approx(0.83887, abs=1e-4), 1.0)


def test_cells_are_formatted_as_the_papers() -> None:
    stats = cell_stats([row("c", "m", success=True, error=0.1),
                        row("c", "m", success=False, error=0.3)])
    assert format_success(stats).startswith("50% [")
    assert format_error(stats) == "0.20 ± 0.14"


def test_wilson_interval_ends_are_exact_at_0_and_n() -> None:
    # Float error would leave 1e-17 above 0 or below 1 for many n: the ends are pinned.
    for n in range(1, 61):
        assert wilson_interval(0, n)[0] == 0.0, n
        assert wilson_interval(n, n)[1] == 1.0, n


def test_an_average_without_any_error_has_none() -> None:
    per_object = [{"angular_error": {"n": 0, "mean": None, "std": None}}]
    average = average_stats(per_object, [row("cheez_it", "pca", success=False, error=None)])
    assert average["angular_error"] == {"n": 0, "mean": None, "std": None}


def test_summary_tables_carry_their_titles() -> None:
    from placing_bt.commands.evaluation import TABLES

    tables = summarize([Cell(2, "pringles", "pca")], [row("pringles", "pca", success=True)])
    assert tables["2"]["title"] == TABLES[2].title


@pytest.mark.parametrize("rate,text", [(0.5, "50%"), (0.914, "91.4%"), (1.0, "100%"),
                                       (0.125, "12.5%"), (0.0, "0%"), (0.625, "62.5%")])
def test_percentages_drop_a_trailing_zero(rate: float, text: str) -> None:
    stats = {"n": 8, "success_rate": rate, "wilson95": [0.0, 1.0]}
    assert format_success(stats) == f"{text} [0–100]"


def test_success_and_error_cells_exactly() -> None:
    half = cell_stats([row("c", "m", success=True, error=0.1),
                       row("c", "m", success=False, error=None, reason="invalid")])
    assert format_success(half) == "50% [9–91]"
    assert format_error(half) == "0.10 ± 0.00 (n=1)"  # one of two trials had an estimate
    empty = cell_stats([])
    assert format_success(empty) == "—" and format_error(empty) == "—"
    no_estimate = cell_stats([row("c", "m", success=False, error=None, reason="invalid")])
    assert format_error(no_estimate) == "—"
