"""The PNG plots of a campaign: success, error distributions, error vs angle."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from placing_bt.commands.evaluation.paper import METHOD_LABELS, OBJECT_LABELS
from placing_bt.commands.evaluation.stats import mean_std
from placing_bt.commands.evaluation.storage import Row


def write_plots(*, out: Path, tables: Mapping[str, Any], rows: Sequence[Row],
                in_hand_deg: Sequence[float]) -> None:
    """Per table: success per method and object, error distributions, error vs angle."""
    import matplotlib

    matplotlib.use("Agg")  # files only: no display on a campaign machine
    import matplotlib.pyplot as plt

    for number, table in tables.items():
        mine = [r for r in rows if r["method"] in table["methods"]
                and r["object"] in table["objects"]]
        for name, draw in (("success", _plot_success), ("angular_error", _plot_errors),
                           ("error_vs_in_hand_angle", _plot_error_vs_angle)):
            figure = draw(plt, table=table, rows=mine, in_hand_deg=in_hand_deg)
            figure.suptitle(f"Table {number}, simulated: {table['title']}", fontsize=10)
            figure.savefig(out / f"{name}_table{number}.png", dpi=110, bbox_inches="tight")
            plt.close(figure)


def _plot_success(plt: Any, *, table: Mapping[str, Any], rows: Sequence[Row],
                  in_hand_deg: Sequence[float]) -> Any:
    columns = [*table["objects"], "average"]
    methods = table["methods"]
    figure, axes = plt.subplots(figsize=(max(6.0, 1.3 * len(columns) + 2), 4))
    width = 0.8 / len(methods)
    for i, method in enumerate(methods):
        stats = [table["cells"][method][c] for c in columns]
        rates = [100 * (s["success_rate"] or 0.0) for s in stats]
        below = [r - 100 * s["wilson95"][0] for r, s in zip(rates, stats, strict=True)]
        above = [100 * s["wilson95"][1] - r for r, s in zip(rates, stats, strict=True)]
        x = [j + (i - (len(methods) - 1) / 2) * width for j in range(len(columns))]
        axes.bar(x, rates, width, yerr=[below, above], capsize=2,
                 label=METHOD_LABELS.get(method, method))
    axes.set_xticks(range(len(columns)), [OBJECT_LABELS.get(c, c.title()) for c in columns],
                    rotation=20)
    axes.set_ylabel("placing success, % (Wilson 95%)")
    axes.set_ylim(0, 105)
    axes.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return figure


def _plot_errors(plt: Any, *, table: Mapping[str, Any], rows: Sequence[Row],
                 in_hand_deg: Sequence[float]) -> Any:
    methods = table["methods"]
    figure, axes = plt.subplots(figsize=(max(6.0, 1.1 * len(methods) + 2), 4))
    data = [[float(r["angular_error_rad"]) for r in rows
             if r["method"] == m and r["angular_error_rad"]] for m in methods]
    axes.boxplot([d or [math.nan] for d in data], showfliers=False)
    for i, values in enumerate(data, start=1):
        # Every trial as a dot, beside the box, with a deterministic jitter.
        jitter = [i + 0.25 + 0.1 * ((j * 0.618) % 1 - 0.5) for j in range(len(values))]
        axes.plot(jitter, values, ".", markersize=3, alpha=0.5, color="tab:gray")
    axes.set_xticks(range(1, len(methods) + 1),
                    [METHOD_LABELS.get(m, m) for m in methods], rotation=20, fontsize=8)
    axes.set_ylabel("angular error, rad (all objects)")
    return figure


def _plot_error_vs_angle(plt: Any, *, table: Mapping[str, Any], rows: Sequence[Row],
                         in_hand_deg: Sequence[float]) -> Any:
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(6.5, 6), sharex=True)
    angles = sorted(in_hand_deg)
    for method in table["methods"]:
        mine = [r for r in rows if r["method"] == method]
        means, stds, rates = [], [], []
        for angle in angles:
            at = [r for r in mine if float(r["in_hand_deg"]) == angle]
            mean, std = mean_std([float(r["angular_error_rad"]) for r in at
                                   if r["angular_error_rad"]])
            means.append(math.nan if mean is None else mean)
            stds.append(math.nan if std is None else std)
            rates.append(100 * sum(r["success"] == "True" for r in at) / max(1, len(at)))
        label = METHOD_LABELS.get(method, method)
        top.errorbar(angles, means, yerr=stds, marker="o", capsize=2, label=label)
        bottom.plot(angles, rates, marker="o", label=label)
    top.set_ylabel("angular error, rad\n(mean ± std)")
    bottom.set_ylabel("placing success, %")
    bottom.set_xlabel("in-hand angle about the pad normal, deg")
    bottom.set_ylim(-5, 105)
    top.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return figure


