"""The Markdown tables: simulated, and simulated beside the paper's."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from placing_bt.commands.evaluation.paper import METHOD_LABELS, OBJECT_LABELS, PAPER


def _percent(rate: float) -> str:
    text = f"{100 * rate:.1f}"
    return (text[:-2] if text.endswith(".0") else text) + "%"


def format_success(stats: Mapping[str, Any]) -> str:
    if not stats["n"]:
        return "—"
    lo, hi = stats["wilson95"]
    return f"{_percent(stats['success_rate'])} [{100 * lo:.0f}–{100 * hi:.0f}]"


def format_error(stats: Mapping[str, Any]) -> str:
    error = stats["angular_error"]
    if not error["n"]:
        return "—"
    text = f"{error['mean']:.2f} ± {error['std']:.2f}"
    # Errors exist only where the estimator gave an estimate: say so when some did not.
    return text if error["n"] == stats["n"] else f"{text} (n={error['n']})"


def render_table(number: int, table: Mapping[str, Any], *, trials_per_object: int) -> str:
    """Markdown like the paper's table: per method a "% Suc." and an "Ang.Err." row."""
    objects, methods = table["objects"], table["methods"]
    header = ["Method", "Metric", *(OBJECT_LABELS.get(o, o) for o in objects), "Average"]
    lines = [f"## Table {number}, simulated: placing methods on {table['title']}", "",
             f"{trials_per_object} trials per object and method. % Suc.: placing success "
             f"[Wilson 95% interval, %]. Ang.Err.: angle between the estimated and the true "
             f"placing normal, rad, mean ± sample std over the trials with a valid estimate "
             f"(n shown when fewer). Average: pooled success; mean of the per-object means ± "
             f"mean of the per-object stds, as in the paper (objects without any valid "
             f"estimate left out).", "",
             md_row(header), md_row(["---"] * len(header))]
    for method in methods:
        cells = [table["cells"][method][o] for o in [*objects, "average"]]
        label = METHOD_LABELS.get(method, method)
        lines.append(md_row([label, "% Suc.", *map(format_success, cells)]))
        lines.append(md_row(["", "Ang.Err.", *map(format_error, cells)]))
    return "\n".join(lines) + "\n"


def render_comparison_table(number: int, table: Mapping[str, Any]) -> str:
    """The same rows and columns, each cell "simulated / paper" (— where the paper has none)."""
    objects, methods = table["objects"], table["methods"]
    header = ["Method", "Metric", *(OBJECT_LABELS.get(o, o) for o in objects), "Average"]
    lines = [f"## Table {number}: simulated / the paper (real TIAGo, 20 trials per cell)", "",
             md_row(header), md_row(["---"] * len(header))]
    for method in methods:
        paper = PAPER.get(number, {}).get(method, {})
        columns = [*objects, "average"]
        ours = [table["cells"][method][o] for o in columns]
        theirs = [paper.get(o, ("—", None)) for o in columns]
        label = METHOD_LABELS.get(method, method)
        lines.append(md_row([label, "% Suc.", *(
            f"{_percent(s['success_rate']) if s['n'] else '—'} / {p[0]}"
            for s, p in zip(ours, theirs, strict=True))]))
        lines.append(md_row(["", "Ang.Err.", *(
            f"{_plain_error(s)} / {p[1] or '—'}" for s, p in zip(ours, theirs, strict=True))]))
    return "\n".join(lines) + "\n"


def _plain_error(stats: Mapping[str, Any]) -> str:
    error = stats["angular_error"]
    return f"{error['mean']:.2f} ± {error['std']:.2f}" if error["n"] else "—"


def md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


