"""Running one plan end to end (``run_plan``) and the shipped fault suite (``faults/``)."""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from placing_bt import inputs, interrupts, shipped
from placing_bt.backends import DEFAULT as DEFAULT_ROBOT
from placing_bt.faults.checks import Check, Outcome, check_expectation, check_safety
from placing_bt.faults.errors import PlanError, PlanProblem
from placing_bt.faults.injector import Injector
from placing_bt.faults.plan import Plan
from placing_bt.faults.reader import load_plan
from placing_bt.output_files import cache_dir
from py_trees_btcpp.diagnostics import BadInput, describe_exception

SUITE = shipped.folder("faults")


def run_plan(plan: Plan, *, tree: Path | None = None, out_dir: Path | None = None,
             verify: bool = True, robot: str = DEFAULT_ROBOT,
             hooks: Sequence[Callable[[Any, Any, Any], None]] = ()) -> Outcome:
    """Run ``plan`` on ``tree`` (default: the plan's), write JSON + recording, check it all.

    Bad input (the tree, a port, the plan's node globs) raises BadInput / PlanError.
    """
    from placing_bt.commands.trial import TrialSpec

    tree = tree or plan.tree
    if tree is None:
        raise PlanError([PlanProblem(str(plan.path), 1, "the plan names no tree: give one "
                                     "on the command line or tree = ... in [plan]")])
    # Without --out, the result and recording the checks read live in the per-user cache
    # (0700), not in the shared temp folder, and go when the plan is done.
    with tempfile.TemporaryDirectory(prefix="inject-", dir=cache_dir()) as scratch, \
            _folder(Path(out_dir) if out_dir else Path(scratch)) as out:
        # The reader checked the name is a plain file name; inside() checks it again.
        json_path = inputs.inside(out, f"{plan.name}.json")
        recording = inputs.inside(out, f"{plan.name}.rrd")
        holder: dict[str, Injector] = {}

        def hook(loaded: Any, robot: Any, runner: Any) -> None:
            holder["injector"] = Injector(plan, loaded, robot, runner, watch=True)

        spec = TrialSpec(tree=Path(tree), ports=plan.ports, nodes=plan.nodes, seed=plan.seed,
                         record=recording, max_sim_time=plan.max_sim_time, robot=robot,
                         origins=plan.origins)
        outcome = _run(spec, hook, holder, plan, str(tree), json_path, extra_hooks=hooks)
        if outcome.status == "INTERRUPTED":
            # Stopped by the user, not by the fault: nothing to judge, and nothing (such as
            # verifying the recording) may delay the end of the command.
            outcome.checks = [Check("ran to the end", False, "interrupted by the user")]
        else:
            outcome.checks = [*check_expectation(plan.expect, outcome),
                              *check_safety(plan.expect.safety, outcome, json_path, recording,
                                            verify=verify)]
        outcome.result_json = str(json_path) if out_dir else None
        outcome.recording = str(recording) if out_dir else None
    return outcome


@contextmanager
def _folder(out: Path) -> Iterator[Path]:
    """``out``, created if absent; removed again if bad input left it empty, so that a refused
    plan leaves nothing behind."""
    created = [folder for folder in (out, *out.parents) if not folder.exists()]
    out.mkdir(parents=True, exist_ok=True)
    try:
        yield out
    except (BadInput, PlanError):
        for folder in created:  # innermost first
            try:
                folder.rmdir()
            except OSError:  # not empty (another plan's results), or gone already
                break
        raise


def _run(spec: Any, hook: Callable[[Any, Any, Any], None], holder: dict[str, Injector],
         plan: Plan, tree: str, json_path: Path, *,
         extra_hooks: Sequence[Callable[[Any, Any, Any], None]] = ()) -> Outcome:
    from placing_bt.commands.trial import run_trial

    result, escaped = None, None
    try:
        result = run_trial(spec, hooks=[hook, *extra_hooks]).result
    except BadInput:
        raise
    except Exception as error:  # noqa: BLE001 - an escaped exception is an outcome to report
        escaped = describe_exception(error)
    injector = holder.get("injector")
    if result is not None:
        result.write(json_path)
    watch = injector.watch if injector else None
    # The runner turns an exception of a composite or an observer into status ERROR: it was
    # caught, not handled, and counts against no_exception as one that escaped would.
    caught = (result.failure_reason or "the tree raised") if result and result.status == "ERROR" \
        else None
    return Outcome(
        plan=str(plan.path), tree=tree,
        status=result.status if result else "EXCEPTION",
        failure_reason=result.failure_reason if result else escaped,
        exception=(injector.exception if injector else None) or escaped or caught,
        exit_code=0 if result is not None and result.success else 1,
        fault_log=list(injector.log) if injector else [],
        fault_phases=list(injector.phases) if injector else [],
        nodes=injector.records() if injector else {},
        safety=dict(watch.summary()) if watch else {},
        sim_time_s=result.sim_time_s if result else 0.0,
        wall_time_s=result.wall_time_s if result else 0.0)


def suite_plans(locations: Sequence[Path]) -> list[Path]:
    """Plan files: the .toml files of each directory, and the files given as such."""
    plans: list[Path] = []
    for location in locations:
        plans.extend(sorted(location.glob("*.toml")) if location.is_dir() else [location])
    return plans


@dataclass
class SuiteReport:
    """The plans that ran to the end (``outcomes``), and, when an interrupt stopped the suite,
    the plan it stopped (``interrupted``) and those it never started (``not_run``)."""

    outcomes: list[Outcome]
    interrupted: list[str] = field(default_factory=list)
    not_run: list[str] = field(default_factory=list)

    def numbers(self) -> dict[str, int]:
        tried = len(self.outcomes)
        return {"faults_tried": tried, "plans_passed": sum(o.passed for o in self.outcomes),
                "survived": sum(o.safe for o in self.outcomes),
                "dropped_from_height": sum(bool(o.safety.get("dropped_from_height"))
                                           for o in self.outcomes),
                "exceptions_escaped": sum(o.exception is not None for o in self.outcomes),
                "interrupted": len(self.interrupted), "not_run": len(self.not_run)}


def run_suite(plans: Sequence[Path], *, out_dir: Path | None = None,
              on_outcome: Callable[[Outcome], None] | None = None,
              robot: str = DEFAULT_ROBOT) -> SuiteReport:
    """Run the plans in order. An interrupt (``placing_bt.interrupts``) ends the plan in
    progress as INTERRUPTED (its result and recording are still complete files) and starts
    no further plan: an interrupted plan counts neither as passed nor as failed."""
    report = SuiteReport(outcomes=[])
    for index, path in enumerate(plans):
        if interrupts.interrupted():
            report.not_run = [str(p) for p in plans[index:]]
            break
        try:
            outcome = run_plan(load_plan(path), out_dir=out_dir, robot=robot)
        except KeyboardInterrupt:  # between the plan's trial and its checks
            outcome = None
        if outcome is None or outcome.status == "INTERRUPTED":
            report.interrupted.append(str(path))
            report.not_run = [str(p) for p in plans[index + 1:]]
            break
        report.outcomes.append(outcome)
        if on_outcome is not None:
            on_outcome(outcome)
    return report
