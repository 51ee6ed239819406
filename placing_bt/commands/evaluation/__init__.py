"""The evaluation campaign: the paper's Tables 1 and 2 as simulated placing trials.

    placing-bt evaluate [--tables 1,2] [--objects ...] [--methods ...] [--arm-poses N]
                        [--in-hand-angles DEG ...] [--trials-per-cell K] [--workers N]
                        [--executor pool|ray] [--address ADDR]
                        [--seed S] [--max-trials N] --out DIR

Protocol (the paper, section 4): every method places every object from 5 arm poses (indices
0..4 of ``sim_world/placing_poses.toml``) x 4 in-hand angles (-40, -15, 15, 40 deg about the
pad normal, two tilts each way like the variations of the paper's Fig. 2b), 20 trials per object
and method. Table 1: oracle ("OptiTrack"), the three PlaceNets, PCA, Hough and the structure
tensor on the training cylinder and cuboid; Table 2: the two tactile PlaceNets and the three
line fitters on the seven household objects.

Every trial is ``run_trial`` on ``trees/place_object.xml`` with port overrides (object,
method, arm_pose, in_hand_deg, seed, sensor, physics), i.e. exactly what ``placing-bt run``
does; every result (the CSV's ``sensor`` column, campaign.json, summary.json, the tables) names
the simulated sensor-and-grasp profile (``--sensor``, default realistic); campaign.json,
summary.json and the tables name the physics settings (``--physics``, default reference; the
CSV has no physics column, so a results.csv reads the same whatever its physics, and a
campaign.json without one was run on reference). Its seed comes
from a SHA-256 of (campaign seed, object, method, pose, angle, repeat), so a campaign is the
same whatever the number of workers or the order the trials finish in.

Writes to DIR: ``results.csv`` (one row per trial, appended and flushed as trials finish, then
rewritten in the canonical plan order), ``campaign.json`` (what a resume must match),
``summary.json``, ``table1.md`` / ``table2.md`` and PNG plots. A re-run of the same command
skips the trials already in ``results.csv``: an interrupted campaign resumes, and a campaign
with more methods (e.g. once PlaceNet weights exist) only runs the new trials.

Where it lives: ``protocol`` (tables, the plan, trial seeds), ``paper`` (the paper's numbers),
``preflight``, ``storage`` (results.csv, campaign.json), ``pool`` (one trial, its worker
setup, streaming rows from any executor of ``placing_bt.executors``), ``campaign`` (run or
resume), ``stats``, ``tables``, ``plots``, ``reports`` and ``cli``
(``placing-bt evaluate``); this package re-exports their public names.
"""

from __future__ import annotations

from placing_bt.commands.evaluation.campaign import (
    Outcome,
    run_campaign,
)
from placing_bt.commands.evaluation.cli import (
    add_subcommand,
    cmd_evaluate,
    config_from_args,
)
from placing_bt.commands.evaluation.paper import (
    METHOD_LABELS,
    OBJECT_LABELS,
    PAPER,
    PaperCell,
)
from placing_bt.commands.evaluation.plots import (
    write_plots,
)
from placing_bt.commands.evaluation.pool import (
    abandoned_row,
    default_workers,
    run_one,
    task_id,
    worker_setup,
)
from placing_bt.commands.evaluation.preflight import (
    preflight,
)
from placing_bt.commands.evaluation.protocol import (
    DEFAULT_ARM_POSES,
    DEFAULT_IN_HAND_DEG,
    HOUSEHOLD_OBJECTS,
    TABLES,
    TRAINING_OBJECTS,
    TREE,
    TREE_FILES,
    Z_95,
    CampaignConfig,
    CampaignError,
    Cell,
    RowKey,
    TableSpec,
    TrialKey,
    format_deg,
    plan_cells,
    plan_trials,
    table_of,
    trial_seed,
)
from placing_bt.commands.evaluation.reports import (
    write_reports,
)
from placing_bt.commands.evaluation.stats import (
    average_stats,
    cell_stats,
    summarize,
    wilson_interval,
)
from placing_bt.commands.evaluation.storage import (
    COLUMNS,
    KEY_COLUMNS,
    WALL_COLUMNS,
    Row,
    RowAppender,
    check_manifest,
    order_rows,
    read_rows,
    write_rows,
)
from placing_bt.commands.evaluation.tables import (
    format_error,
    format_success,
    render_comparison_table,
    render_table,
)

__all__ = [
    "abandoned_row",
    "task_id",
    "worker_setup",
    "RowKey",
    "DEFAULT_ARM_POSES",
    "DEFAULT_IN_HAND_DEG",
    "HOUSEHOLD_OBJECTS",
    "TABLES",
    "TRAINING_OBJECTS",
    "TREE",
    "TREE_FILES",
    "Z_95",
    "CampaignConfig",
    "CampaignError",
    "Cell",
    "TableSpec",
    "TrialKey",
    "format_deg",
    "plan_cells",
    "plan_trials",
    "table_of",
    "trial_seed",
    "METHOD_LABELS",
    "OBJECT_LABELS",
    "PAPER",
    "PaperCell",
    "preflight",
    "COLUMNS",
    "KEY_COLUMNS",
    "WALL_COLUMNS",
    "Row",
    "RowAppender",
    "check_manifest",
    "order_rows",
    "read_rows",
    "write_rows",
    "default_workers",
    "run_one",
    "Outcome",
    "run_campaign",
    "average_stats",
    "cell_stats",
    "summarize",
    "wilson_interval",
    "format_error",
    "format_success",
    "render_comparison_table",
    "render_table",
    "write_plots",
    "write_reports",
    "add_subcommand",
    "cmd_evaluate",
    "config_from_args",
]
