"""A fault plan as data: triggers, fault specs, the expectation, the plan."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from placing_bt.faults.conditions import Condition
from placing_bt.faults.globs import NodeGlob

SAFETY_CONDITIONS: dict[str, str] = {
    "no_exception": "no exception escaped the tree",
    "torso_stopped": "the torso is not moving once the run has ended",
    "gripper_holds": "the gripper kept holding the object unless it rested on the table",
    "result_valid": "the JSON result was written and reads back with status and reason",
    "recording_valid": "the Rerun recording was written and passes `rerun rrd verify`",
}
STATUSES = ("SUCCESS", "FAILURE", "RUNNING")
FINAL_STATUSES = ("SUCCESS", "FAILURE", "INTERRUPTED")


@dataclass(frozen=True)
class Trigger:
    kind: str  # tick | time | when
    tick: int = 1
    time: float = 0.0
    condition: Condition | None = None

    def describe(self) -> str:
        if self.kind == "tick":
            return f"tick {self.tick} of the target"
        if self.kind == "time":
            return f"sim time {self.time:g} s"
        assert self.condition is not None
        return f"when {self.condition.text}"


@dataclass(frozen=True)
class FaultSpec:
    index: int
    line: int
    inject: str
    targets: tuple[NodeGlob, ...]
    trigger: Trigger
    ticks: int | None
    params: dict[str, Any]

    @property
    def label(self) -> str:
        return f"fault {self.index + 1}: {self.inject}, line {self.line}"


@dataclass(frozen=True)
class Expectation:
    status: str | None = None
    ran: tuple[NodeGlob, ...] = ()
    not_ran: tuple[NodeGlob, ...] = ()
    succeeded: tuple[NodeGlob, ...] = ()
    failed: tuple[NodeGlob, ...] = ()
    halted: tuple[NodeGlob, ...] = ()
    blackboard: tuple[Condition, ...] = ()
    safety: tuple[str, ...] = tuple(SAFETY_CONDITIONS)


@dataclass(frozen=True)
class Plan:
    path: Path
    name: str
    description: str
    tree: Path | None
    seed: int | None
    max_sim_time: float
    ports: dict[str, str]
    nodes: dict[str, dict[str, str]]
    faults: tuple[FaultSpec, ...]
    expect: Expectation
    origins: dict[str, str] = field(default_factory=dict)  # set key -> "plan.toml:LINE"


