"""The report files of a complete campaign: summary.json and tableN.md."""

from __future__ import annotations

import json
import statistics
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from placing_bt import shipped
from placing_bt.commands.evaluation.plots import write_plots
from placing_bt.commands.evaluation.protocol import TREE, CampaignConfig, Cell
from placing_bt.commands.evaluation.stats import summarize
from placing_bt.commands.evaluation.storage import Row
from placing_bt.commands.evaluation.tables import render_comparison_table, render_table
from placing_bt.output_files import write_atomically


def write_reports(*, out: Path, config: CampaignConfig, cells: Sequence[Cell],
                  rows: Sequence[Row], weights: Mapping[str, Any],
                  invocations: Sequence[Mapping[str, Any]]) -> None:
    """summary.json, tableN.md and the plots, from the complete results."""
    tables = summarize(cells, rows)
    per_object = config.arm_poses * len(config.in_hand_deg) * config.trials_per_cell
    for number, table in tables.items():
        text = render_table(int(number), table, trials_per_object=per_object)
        text += "\n" + render_comparison_table(int(number), table)
        text += (f"\nSimulated sensor-and-grasp profile: `{config.sensor}` "
                 "(docs/SENSOR_MODEL.md).\n")
        text += (f"Simulated physics: `{config.physics}` (docs/SIMULATION.md, \"Physics "
                 "settings and their speed\").\n")
        write_atomically(out / f"table{number}.md", text)
    summary = {
        "protocol": {**asdict(config), "tree": shipped.shown(TREE),
                     "arm_pose_indices": list(range(config.arm_poses)),
                     "trials_per_object_and_method": per_object, "trials": len(rows),
                     "success": "CheckPlacement: released at most 10 mm above the table, "
                                "upright within 10 deg, on the table, out of the gripper"},
        "weights": dict(weights),
        "tables": tables,
        # Everything that may differ between two runs with the same seed lives here.
        "timing": {"campaign_wall_s": round(sum(i["wall_s"] for i in invocations), 1),
                   "invocations": list(invocations),
                   "trial_wall_mean_s": _rounded_mean([float(r["wall_time_s"]) for r in rows]),
                   "trial_wall_sum_s": round(sum(float(r["wall_time_s"]) for r in rows), 1),
                   "trials_retried": sum(i.get("retried", 0) for i in invocations),
                   "trials_worker_lost": sum(i.get("worker_lost", 0) for i in invocations),
                   "git": git_revision()},
    }
    write_atomically(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    write_plots(out=out, tables=tables, rows=rows, in_hand_deg=config.in_hand_deg)


def _rounded_mean(values: Sequence[float]) -> float | None:
    return round(statistics.fmean(values), 3) if values else None


def git_revision() -> str | None:
    """The checkout's revision; None from an installed wheel (or without git)."""
    checkout = shipped.checkout()
    if checkout is None:
        return None
    try:
        head = subprocess.run(["git", "-C", str(checkout), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(checkout), "status", "--porcelain"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+uncommitted" if dirty else "")


