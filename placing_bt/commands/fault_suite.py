"""Running one plan end to end (``run_plan``) and the fault suite (``tests/faults/``)."""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from placing_bt import inputs
from placing_bt.backends import DEFAULT as DEFAULT_ROBOT
from placing_bt.diagnostics import BadInput, describe_exception
from placing_bt.faults.checks import Outcome, check_expectation, check_safety
from placing_bt.faults.errors import PlanError, PlanProblem
from placing_bt.faults.injector import Injector
from placing_bt.faults.plan import Plan
from placing_bt.faults.reader import load_plan

REPO = Path(__file__).resolve().parents[2]
SUITE = REPO / "tests" / "faults"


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
    with tempfile.TemporaryDirectory(prefix="placing-bt-inject-") as scratch:
        out = Path(out_dir) if out_dir else Path(scratch)
        out.mkdir(parents=True, exist_ok=True)
        # The reader checked the name is a plain file name; inside() checks it again.
        json_path = inputs.inside(out, f"{plan.name}.json")
        recording = inputs.inside(out, f"{plan.name}.rrd")
        holder: dict[str, Injector] = {}

        def hook(loaded: Any, robot: Any, runner: Any) -> None:
            holder["injector"] = Injector(plan, loaded, robot, runner, watch=True)

        spec = TrialSpec(tree=Path(tree), ports=plan.ports, nodes=plan.nodes, seed=plan.seed,
                         record=recording, max_sim_time=plan.max_sim_time, robot=robot)
        outcome = _run(spec, hook, holder, plan, str(tree), json_path, extra_hooks=hooks)
        outcome.checks = [*check_expectation(plan.expect, outcome),
                          *check_safety(plan.expect.safety, outcome, json_path, recording,
                                        verify=verify)]
        outcome.result_json = str(json_path) if out_dir else None
        outcome.recording = str(recording) if out_dir else None
    return outcome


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
    outcomes: list[Outcome]

    def numbers(self) -> dict[str, int]:
        tried = len(self.outcomes)
        return {"faults_tried": tried, "plans_passed": sum(o.passed for o in self.outcomes),
                "survived": sum(o.safe for o in self.outcomes),
                "dropped_from_height": sum(bool(o.safety.get("dropped_from_height"))
                                           for o in self.outcomes),
                "exceptions_escaped": sum(o.exception is not None for o in self.outcomes)}


def run_suite(plans: Sequence[Path], *, out_dir: Path | None = None,
              on_outcome: Callable[[Outcome], None] | None = None,
              robot: str = DEFAULT_ROBOT) -> SuiteReport:
    outcomes = []
    for path in plans:
        outcome = run_plan(load_plan(path), out_dir=out_dir, robot=robot)
        outcomes.append(outcome)
        if on_outcome is not None:
            on_outcome(outcome)
    return SuiteReport(outcomes)


