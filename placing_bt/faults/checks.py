"""What a plan's run produced (``Outcome``) and the checks of its expectation and safety."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import py_trees

from placing_bt.faults.globs import NodeGlob
from placing_bt.faults.injector import NodeRecord
from placing_bt.faults.plan import Expectation


@dataclass
class Check:
    what: str
    passed: bool
    detail: str = ""

    def line(self) -> str:
        return f"  {'ok  ' if self.passed else 'FAIL'} {self.what}" + (
            f": {self.detail}" if self.detail else "")


@dataclass
class Outcome:
    """One plan's run: what happened, what was checked."""

    plan: str
    tree: str
    status: str  # SUCCESS | FAILURE | INTERRUPTED | ERROR (the runner caught a raise) | EXCEPTION
    failure_reason: str | None
    exception: str | None
    exit_code: int  # what `placing-bt run` would exit with
    fault_log: list[str]
    fault_phases: list[str]
    nodes: dict[str, NodeRecord]
    safety: dict[str, Any]
    checks: list[Check] = field(default_factory=list)
    result_json: str | None = None
    recording: str | None = None
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0

    @property
    def passed(self) -> bool:
        return all(check.passed for check in self.checks)

    @property
    def safe(self) -> bool:
        return all(check.passed for check in self.checks if check.what.startswith("safety"))

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["nodes"] = {path: record.to_json() for path, record in self.nodes.items()}
        data["passed"], data["safe"] = self.passed, self.safe
        return data

    def report(self) -> str:
        lines = [f"plan {self.plan} on {self.tree}",
                 *(f"  fault: {entry}" for entry in self.fault_log),
                 f"  status: {self.status}" + (f" ({self.failure_reason})"
                                               if self.failure_reason else ""),
                 *(check.line() for check in self.checks)]
        failed = sum(not check.passed for check in self.checks)
        lines.append("PASS" if not failed else f"FAIL: {failed} of {len(self.checks)} checks")
        return "\n".join(lines)


def check_expectation(expect: Expectation, outcome: Outcome) -> list[Check]:
    checks = []
    if expect.status is not None:
        checks.append(Check(f"status {expect.status}", outcome.status == expect.status,
                            f"got {outcome.status}"))
    nodes = outcome.nodes.values()
    checks += [_node_check("ran", glob, [n for n in nodes if glob.matches(n.path) and n.ticks])
               for glob in expect.ran]
    for glob in expect.not_ran:
        ran = [n.path for n in nodes if glob.matches(n.path) and n.ticks]
        checks.append(Check(f"not ran {glob.text}", not ran,
                            f"ran: {', '.join(ran)}" if ran else ""))
    for label, status, globs in (("succeeded", "SUCCESS", expect.succeeded),
                                 ("failed", "FAILURE", expect.failed)):
        checks += [_node_check(label, glob, [n for n in nodes if glob.matches(n.path) and
                                             status in n.statuses | n.forced]) for glob in globs]
    checks += [_node_check("halted", glob, [n for n in nodes if glob.matches(n.path) and n.halts])
               for glob in expect.halted]
    values = dict(py_trees.blackboard.Blackboard.storage)  # the run's (one store per process)
    for condition in expect.blackboard:
        holds, found = condition.holds(values)
        checks.append(Check(f"blackboard {condition.text}", holds, found))
    return checks


def _node_check(label: str, glob: NodeGlob, matched: list[NodeRecord]) -> Check:
    return Check(f"{label} {glob.text}", bool(matched),
                 ", ".join(n.path for n in matched[:3]) or "no matching node did")


def check_safety(names: Sequence[str], outcome: Outcome, json_path: Path, recording: Path, *,
                 verify: bool) -> list[Check]:
    safety = outcome.safety
    results = {
        "no_exception": (outcome.exception is None, outcome.exception or ""),
        "torso_stopped": (bool(safety.get("torso_stopped")), safety.get("torso_detail", "")),
        "gripper_holds": (bool(safety.get("gripper_holds")), safety.get("grip_detail", "")),
        "result_valid": _result_valid(json_path, outcome),
        "recording_valid": _recording_valid(recording) if verify else (True, "not verified"),
    }
    return [Check(f"safety {name}", *results[name]) for name in names]


def _result_valid(path: Path, outcome: Outcome) -> tuple[bool, str]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        return False, f"no valid JSON result: {error}"
    if data.get("status") != outcome.status:
        return False, f"JSON status {data.get('status')!r} is not {outcome.status}"
    if not data.get("success") and not data.get("failure_reason"):
        return False, "a failed run's JSON has no failure_reason"
    return True, f"exit code {outcome.exit_code}"


def _recording_valid(path: Path) -> tuple[bool, str]:
    from placing_bt.rerun_files import verify_recording

    if not path.exists():
        return False, "no recording written"
    try:
        verify_recording(path)
    except (RuntimeError, OSError) as error:
        return False, str(error).splitlines()[0]
    return True, ""


