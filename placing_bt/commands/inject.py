"""``placing-bt inject``: run a tree with a fault plan, or the suite with ``--coverage``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from placing_bt import inputs, interrupts, shipped
from placing_bt.backends import add_robot_option
from placing_bt.commands.fault_suite import SUITE, run_plan, run_suite, suite_plans
from placing_bt.commands.trial import trial_inputs
from placing_bt.faults.checks import Outcome
from placing_bt.faults.node_coverage import coverage, coverage_json, coverage_text
from placing_bt.faults.plan import Plan
from placing_bt.faults.reader import load_plan
from placing_bt.groot2 import options as groot2_options
from placing_bt.output_files import write_atomically
from py_trees_btcpp.diagnostics import BadInput


def add_subcommand(sub: Any) -> None:
    """``placing-bt inject``: registered by placing_bt.commands.cli."""
    parser = sub.add_parser("inject", help="run a tree with a fault plan and check the outcome",
                            description=_INJECT_HELP,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("tree", nargs="?", type=shipped.tree_argument,
                        help="tree file or shipped tree name (with --coverage: the tree file "
                             "to report on)")
    parser.add_argument("plan", nargs="?", type=Path, help="fault plan (TOML)")
    parser.add_argument("--coverage", action="store_true",
                        help="run the fault suite and report node coverage")
    parser.add_argument("--suite", action="append", type=Path, default=None, metavar="PATH",
                        help="plan directory or file for --coverage (default the shipped "
                             f"{shipped.shown(SUITE)})")
    parser.add_argument("--out", type=Path, help="keep the JSON results and recordings here")
    parser.add_argument("--json", metavar="FILE", help="write the report as JSON")
    parser.add_argument("--quiet", action="store_true", help="only the verdict")
    groot2_options.add_options(parser)
    add_robot_option(parser)
    parser.set_defaults(func=cmd_inject)


_INJECT_HELP = """Fault injection (docs/FAULTS.md).

  placing-bt inject TREE PLAN            run TREE with the plan's faults, check its [expect]
  placing-bt inject --coverage [TREE]    run the suite, report node coverage (of TREE's file)

Exit codes: 0 the expectation held (coverage: every plan passed), 1 it did not, 2 bad input."""


def cmd_inject(args: argparse.Namespace) -> int:
    try:
        if args.coverage and (args.groot is not None or args.btlog is not None):
            print("placing-bt inject: --groot and --btlog watch the run of one plan (TREE "
                  "PLAN), not --coverage", file=sys.stderr)
            return 2
        if args.coverage:
            return _cmd_coverage(args)
        if args.tree is None or args.plan is None:
            print("placing-bt inject: give TREE and PLAN (or --coverage)", file=sys.stderr)
            return 2
        plan = load_plan(args.plan)
        _check_outputs(args, plans=[plan], tree=args.tree)
        watch = _groot2_session(args)
        try:
            outcome = run_plan(plan, tree=args.tree, out_dir=args.out, robot=args.robot,
                               hooks=[watch] if watch else ())
        except BaseException:
            if watch is not None:
                watch.discard()
            raise
        if watch is not None:
            watch.close()  # a complete .btlog
    except (BadInput, inputs.InputError) as error:
        print(f"placing-bt: {error}", file=sys.stderr)
        return 2
    print(outcome.report() if not args.quiet else
          f"{'PASS' if outcome.passed else 'FAIL'} {outcome.plan}")
    if args.json:
        write_atomically(Path(args.json),
                              json.dumps(outcome.to_json(), indent=2, default=str) + "\n")
    return 0 if outcome.passed else 1


def _groot2_session(args: argparse.Namespace) -> Any:
    """The ``--groot``/``--btlog`` hook of the plan's run (None without them)."""
    if args.groot is None and args.btlog is None:
        return None
    from placing_bt.commands.trial import palette
    from placing_bt.groot2.session import Session

    return Session(port=args.groot, btlog=groot2_options.check_btlog(args.btlog),
                   palette=palette(args.robot))


def _check_outputs(args: argparse.Namespace, *, plans: list[Plan], tree: Path | None) -> None:
    """--json, --btlog and --out are checked before any plan runs (raises InputError) against every
    file the plans read: the plans, their trees (``tree`` instead, if given) with includes
    and weights, and the shipped data. --out gets each plan's NAME.json and NAME.rrd."""
    read: list[Path] = [plan.path for plan in plans]
    for plan in plans:
        plan_tree = tree or plan.tree
        if plan_tree is not None:
            read += trial_inputs(Path(plan_tree), ports=plan.ports, nodes=plan.nodes)
    if args.coverage and args.tree is not None:  # the tree reported on
        read += trial_inputs(Path(args.tree))
    known = inputs.Inputs(read)
    inputs.check_outputs({"--json": args.json, "--btlog": args.btlog}, inputs=known)
    if args.out is not None:
        writes = [f"{plan.name}{suffix}" for plan in plans for suffix in (".json", ".rrd")]
        inputs.check_output_folder("--out", args.out, writes=writes, inputs=known)


def _cmd_coverage(args: argparse.Namespace) -> int:
    if args.plan is not None:
        print("placing-bt inject --coverage: plans come from --suite, not a PLAN argument",
              file=sys.stderr)
        return 2
    plans = suite_plans(args.suite or [SUITE])
    if not plans:
        print("placing-bt inject --coverage: no plans found", file=sys.stderr)
        return 2
    seen: dict[str, Path] = {}
    loaded = []
    for path in plans:
        plan = load_plan(path)  # every plan is checked before any runs
        if plan.name in seen:
            # Its result and recording would overwrite the first one's in --out.
            print(f"placing-bt inject --coverage: plans {seen[plan.name]} and {path} are both "
                  f"named '{plan.name}'; plan names must be unique within a suite",
                  file=sys.stderr)
            return 2
        seen[plan.name] = path
        loaded.append(plan)
    _check_outputs(args, plans=loaded, tree=None)

    def progress(outcome: Outcome) -> None:
        if not args.quiet:
            print(f"{'PASS' if outcome.passed else 'FAIL'}  {outcome.plan}  ({outcome.status})",
                  flush=True)

    report = run_suite(plans, out_dir=args.out, on_outcome=progress, robot=args.robot)
    with interrupts.deferred():  # the report is written whatever arrives now
        files = coverage(report.outcomes, only=args.tree)
        numbers = report.numbers()
        print(coverage_text(files))
        print(", ".join(f"{key.replace('_', ' ')} {value}" for key, value in numbers.items()))
        if args.json:
            write_atomically(Path(args.json), json.dumps(
                {"numbers": numbers, "coverage": coverage_json(files),
                 "plans": [o.to_json() for o in report.outcomes],
                 "interrupted": report.interrupted, "not_run": report.not_run},
                indent=2, default=str) + "\n")
    if report.interrupted or report.not_run:
        where = f"during {', '.join(report.interrupted)}" if report.interrupted else \
            "between plans"
        print(f"placing-bt inject --coverage: interrupted {where}; {len(report.outcomes)} "
              f"plan(s) ran to the end, {len(report.not_run)} not run", file=sys.stderr)
        return interrupts.EXIT_INTERRUPTED
    return 0 if numbers["plans_passed"] == numbers["faults_tried"] else 1
