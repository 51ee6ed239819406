"""Statistics of the results: Wilson intervals, per-cell figures, the paper's Average, the
summary."""

from __future__ import annotations

import math
import re
import statistics
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

from placing_bt.commands.evaluation.protocol import TABLES, Z_95, Cell
from placing_bt.commands.evaluation.storage import Row


def wilson_interval(successes: int, n: int, *, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95% by default); (0, 1) for n = 0."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    # Pin the ends against float error: k = 0 gives exactly 0, k = n exactly 1.
    lower = max(0.0, centre - half) if successes > 0 else 0.0
    upper = min(1.0, centre + half) if successes < n else 1.0
    return lower, upper


def mean_std(values: Sequence[float]) -> tuple[float | None, float | None]:
    if not values:
        return None, None
    # Sample std (n-1), as a real-robot table would report; a single value has std 0.
    return statistics.fmean(values), statistics.stdev(values) if len(values) > 1 else 0.0


def _reason_class(reason: str) -> str:
    """Failure reasons without their numbers, so that they count together."""
    return re.sub(r"-?\d+(\.\d+)?", "#", reason)


def cell_stats(rows: Sequence[Row]) -> dict[str, Any]:
    """n, successes, rate, Wilson 95%, angular error (valid estimates), failure classes."""
    n = len(rows)
    k = sum(r["success"] == "True" for r in rows)
    errors = [float(r["angular_error_rad"]) for r in rows if r["angular_error_rad"]]
    mean, std = mean_std(errors)
    lo, hi = wilson_interval(k, n)
    failures = Counter(_reason_class(r["failure_reason"]) for r in rows if r["success"] != "True")
    return {"n": n, "successes": k, "success_rate": k / n if n else None, "wilson95": [lo, hi],
            "angular_error": {"n": len(errors), "mean": mean, "std": std},
            "failures": dict(sorted(failures.items()))}


def average_stats(per_object: Sequence[Mapping[str, Any]], rows: Sequence[Row]
                  ) -> dict[str, Any]:
    """The Average column as the paper computes it, plus the pooled figures.

    Success: pooled over the objects (= the mean of the object rates for equal n), with its
    Wilson interval. Angular error: mean of the per-object means +- mean of the per-object
    stds (the paper's Average; e.g. Table 1, PCA: 0.07 +- 0.02 and 0.83 +- 0.42 -> 0.45 +-
    0.22), and the pooled mean and std over every trial under "pooled".
    """
    stats = cell_stats(rows)
    means = [s["angular_error"]["mean"] for s in per_object if s["angular_error"]["n"]]
    stds = [s["angular_error"]["std"] for s in per_object if s["angular_error"]["n"]]
    stats["pooled_angular_error"] = stats["angular_error"]
    stats["angular_error"] = {"n": stats["pooled_angular_error"]["n"],
                              "mean": statistics.fmean(means) if means else None,
                              "std": statistics.fmean(stds) if stds else None}
    return stats


def summarize(cells: Sequence[Cell], rows: Sequence[Row]) -> dict[str, Any]:
    """{table: {"objects", "methods", "cells": {method: {object | "average": stats}}}}."""
    by_cell: dict[tuple[str, str], list[Row]] = {}
    for row in rows:
        by_cell.setdefault((row["object"], row["method"]), []).append(row)
    tables: dict[str, Any] = {}
    for number in dict.fromkeys(c.table for c in cells):
        mine = [c for c in cells if c.table == number]
        objects = list(dict.fromkeys(c.object for c in mine))
        methods = list(dict.fromkeys(c.method for c in mine))
        table: dict[str, Any] = {}
        for method in methods:
            per_object = {o: cell_stats(by_cell.get((o, method), [])) for o in objects}
            pooled = [r for o in objects for r in by_cell.get((o, method), [])]
            table[method] = {**per_object,
                             "average": average_stats(list(per_object.values()), pooled)}
        tables[str(number)] = {"title": TABLES[number].title, "objects": objects,
                               "methods": methods, "cells": table}
    return tables


