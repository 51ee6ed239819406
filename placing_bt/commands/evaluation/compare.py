"""``placing-bt compare DIR [DIR ...]``: finished campaigns side by side with the paper.

Each DIR is an ``evaluate --out`` folder; its ``summary.json`` names the sensor profile it was
run on. Per table, one row per method and one column per campaign: the pooled success with its
Wilson 95% interval (the table's "Average"), then the paper's. A method a campaign did not run
shows "—". Nothing is re-run and nothing is written.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from placing_bt.commands.evaluation.paper import METHOD_LABELS, PAPER
from placing_bt.commands.evaluation.protocol import EXIT_BAD_INPUT, EXIT_OK
from placing_bt.commands.evaluation.tables import format_success, md_row

SUMMARY_FILE = "summary.json"


class CompareError(ValueError):
    """A folder that is not a finished campaign (names the folder and what is missing)."""


def read_summary(folder: Path) -> dict[str, Any]:
    path = folder / SUMMARY_FILE
    if not path.is_file():
        raise CompareError(f"{folder}: no {SUMMARY_FILE} (not a finished `placing-bt "
                           "evaluate --out` folder)")
    try:
        summary = json.loads(path.read_text())
    except ValueError as error:
        raise CompareError(f"{path}: not JSON ({error})") from None
    protocol = summary.get("protocol") if isinstance(summary, dict) else None
    if not isinstance(protocol, dict) or "sensor" not in protocol \
            or not isinstance(summary.get("tables"), dict):
        raise CompareError(f"{path}: not a campaign summary (needs protocol.sensor and tables)")
    for number, table in summary["tables"].items():
        if not str(number).isdigit() or not isinstance(table, dict) \
                or not {"title", "methods", "cells"} <= set(table):
            raise CompareError(f"{path}: table {number!r} is not a campaign table (needs a "
                               "number and title, methods, cells)")
    return summary


def render_profiles_table(number: int, campaigns: Sequence[tuple[str, Mapping[str, Any]]]
                          ) -> str:
    """Table ``number``'s pooled success per method: one column per (label, summary), then
    the paper's (— where the paper or a campaign has none)."""
    tables = [(label, summary["tables"].get(str(number))) for label, summary in campaigns]
    present = [table for _, table in tables if table is not None]
    if not present:
        return ""
    methods = list(dict.fromkeys(m for table in present for m in table["methods"]))
    title = present[0]["title"]
    header = ["Method", *(f"{label}: % Suc. [95%]" for label, _ in tables), "paper"]
    lines = [f"Table {number}, {title}: pooled success over its objects", "",
             md_row(header), md_row(["---"] * len(header))]
    for method in methods:
        cells = [format_success(table["cells"][method]["average"])
                 if table is not None and method in table["cells"] else "—"
                 for _, table in tables]
        paper = PAPER.get(number, {}).get(method, {}).get("average", ("—", None))[0]
        lines.append(md_row([METHOD_LABELS.get(method, method), *cells, paper]))
    return "\n".join(lines) + "\n"


def compare(folders: Sequence[Path]) -> str:
    """The side-by-side tables of ``folders`` (columns labelled by their sensor profile)."""
    campaigns = []
    for folder in folders:
        summary = read_summary(folder)
        campaigns.append((f"`{summary['protocol']['sensor']}` ({folder.name})", summary))
    numbers = sorted({int(n) for _, summary in campaigns for n in summary["tables"]})
    return "\n".join(text for n in numbers if (text := render_profiles_table(n, campaigns)))


def add_subcommand(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("compare", help="finished campaigns side by side with the paper")
    parser.add_argument("folders", nargs="+", type=Path, metavar="DIR",
                        help="evaluate --out folders (e.g. one per sensor profile)")
    parser.set_defaults(func=_cmd_compare)


def _cmd_compare(args: argparse.Namespace) -> int:
    if len(set(args.folders)) != len(args.folders):
        print("placing-bt compare: the same folder is given twice", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        print(compare(args.folders), end="")
    except CompareError as error:
        print(f"placing-bt compare: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK
