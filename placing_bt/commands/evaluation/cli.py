"""``placing-bt evaluate``: the command line of the campaign."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from placing_bt import inputs
from placing_bt.backends import DEFAULT_SENSOR_PROFILE
from placing_bt.commands.evaluation.campaign import OUTPUT_NAMES, run_campaign
from placing_bt.commands.evaluation.protocol import (
    DEFAULT_ARM_POSES,
    DEFAULT_IN_HAND_DEG,
    EXIT_BAD_INPUT,
    EXIT_INCOMPLETE,
    EXIT_INTERRUPTED,
    EXIT_OK,
    CampaignConfig,
    CampaignError,
    format_deg,
)
from placing_bt.executors import WORKERS_RANGE, ExecutorError
from placing_bt.executors.options import add_executor_options, check_executor_options
from placing_bt.output_files import NoSpaceError
from py_trees_btcpp.ports import Range
from sim_world.physics_settings import DEFAULT_PHYSICS


def _split(values: Sequence[str] | None) -> tuple[str, ...] | None:
    """nargs lists that may also be comma-separated: "a b", "a,b" or "a, b"."""
    if values is None:
        return None
    return tuple(item.strip() for value in values for item in value.split(",") if item.strip())


def add_subcommand(sub: argparse._SubParsersAction) -> None:
    """Register ``placing-bt evaluate``."""
    parser = sub.add_parser(
        "evaluate", help="the paper's Tables 1 and 2 as simulated placing trials",
        description=_campaign_doc(), formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tables", default="1,2",
                        help="tables to run: 1 (training objects), 2 (household); default 1,2")
    parser.add_argument("--objects", nargs="+", metavar="OBJECT",
                        help="only these objects (each goes to its table)")
    parser.add_argument("--methods", nargs="+", metavar="METHOD",
                        help="these methods instead of each table's own")
    parser.add_argument("--arm-poses", type=inputs.count, default=DEFAULT_ARM_POSES, metavar="N",
                        help="arm poses 0..N-1 of sim_world/placing_poses.toml (default 5)")
    parser.add_argument("--in-hand-angles", nargs="+", metavar="DEG",
                        default=[format_deg(d) for d in DEFAULT_IN_HAND_DEG],
                        help="in-hand angles about the pad normal, deg (default -40 -15 15 40)")
    parser.add_argument("--trials-per-cell", type=inputs.count, default=1, metavar="K",
                        help="repeats of each (object, method, pose, angle) with own seeds")
    parser.add_argument("--workers", type=inputs.ranged(int, WORKERS_RANGE), default=None,
                        metavar="N",
                        help="parallel workers (default: all cores; with --address: every "
                             "CPU of the cluster)")
    add_executor_options(parser)
    parser.add_argument("--seed", type=inputs.seed, default=0, help="campaign seed (default 0)")
    parser.add_argument("--sensor", default=DEFAULT_SENSOR_PROFILE, metavar="PROFILE",
                        help="simulated sensor-and-grasp profile: realistic (default) or ideal")
    parser.add_argument("--physics", default=DEFAULT_PHYSICS, metavar="SETTINGS",
                        help="simulated physics settings: reference (default; every published "
                             "table) or fast (opt-in; docs/SIMULATION.md)")
    parser.add_argument("--max-trials", type=inputs.ranged(int, Range(0, 10**6)), default=None,
                        metavar="N",
                        help="run at most N new trials now; the same command resumes")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="results folder (outside the repository)")
    parser.set_defaults(func=cmd_evaluate)


def config_from_args(args: argparse.Namespace) -> CampaignConfig:
    try:
        tables = tuple(int(t) for t in _split([args.tables]) or ())
        angles = tuple(float(a) for a in _split(args.in_hand_angles) or ())
    except ValueError as error:
        raise CampaignError(f"--tables / --in-hand-angles: {error}") from None
    return CampaignConfig(tables=tables, objects=_split(args.objects),
                          methods=_split(args.methods), arm_poses=args.arm_poses,
                          in_hand_deg=angles, trials_per_cell=args.trials_per_cell,
                          seed=args.seed, sensor=args.sensor, physics=args.physics)


def cmd_evaluate(args: argparse.Namespace) -> int:
    try:
        inputs.check_output_folder("--out", args.out, writes=OUTPUT_NAMES)
        config = config_from_args(args)
        check_executor_options(args)
        outcome = run_campaign(config, out=args.out, workers=args.workers,
                               limit=args.max_trials, progress=not args.quiet,
                               executor=args.executor, address=args.address)
    except (CampaignError, inputs.InputError, ExecutorError) as error:
        print(f"placing-bt evaluate: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except NoSpaceError as error:  # the rows written so far are kept; the same command resumes
        print(f"placing-bt evaluate: {error}; free some space and run the same command again",
              file=sys.stderr)
        return EXIT_INCOMPLETE
    print(f"{outcome.done}/{outcome.total} trials in {args.out / 'results.csv'} "
          f"({outcome.ran} run now, {outcome.wall_s:.0f} s wall, executor {args.executor})",
          file=sys.stderr)
    if outcome.retried or outcome.abandoned:
        print(f"{outcome.retried} trial(s) retried after their worker died; "
              f"{outcome.abandoned} recorded as 'worker lost'", file=sys.stderr)
    if outcome.interrupted:
        print("interrupted: run the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not outcome.complete:
        print("stopped before the end (--max-trials): run the same command to go on",
              file=sys.stderr)
        return EXIT_INCOMPLETE
    print(f"tables, plots and summary.json in {args.out}", file=sys.stderr)
    return EXIT_OK


def _campaign_doc() -> str | None:
    """The package's docstring (the protocol and the files written) is the command's help.

    Read from ``sys.modules``, not imported: the package is initialised before this module."""
    return sys.modules[__name__.rpartition(".")[0]].__doc__
