"""The runner: ticks a tree at 100 Hz in lock-step with the robot's clock, and reports.

One tick, then ``robot.advance(period)``: every sensor a node reads in tick k was sampled at
the end of the previous period. The run ends when the root leaves RUNNING, when the sim-time
limit is reached, on Ctrl-C, or when setup fails; in every case the robot is left safe (the
tree is halted, which stops the torso) and a ``RunResult`` says what happened and why.

The runner and its result know nothing of a skill: what a run of the placing skill means (its
phases, the angular error, the tilt) is ``placing_bt.outcome``'s, built from this result and
from observers the skill hands the runner.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import py_trees
from py_trees.common import Status

from placing_bt.output_files import write_atomically
from placing_bt.robot import Robot
from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.control_base import tick_once

TICK_PERIOD = 0.01  # s: the seed code's 100 Hz contact monitoring


@dataclass
class RunResult:
    """What a run of any tree did: how it ended and why, how long it took, the blackboard."""

    status: str  # SUCCESS | FAILURE | INTERRUPTED | ERROR
    success: bool
    failure_reason: str | None
    sim_time_s: float
    wall_time_s: float
    tick_wall_time_s: float  # ticking + blackboard, with what the nodes' robot calls cost
    ticks: int
    tree: str = ""
    failures: list[str] = field(default_factory=list)
    blackboard: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2, default=jsonable)

    def write(self, path: Path | str) -> None:
        """Write the JSON beside ``path`` and move it into place: never a truncated file."""
        write_atomically(Path(path), self.to_json() + "\n")


def jsonable(value: Any) -> Any:
    """``json.dumps``'s ``default``: arrays as lists, statuses by name, the rest as text."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Status):
        return value.name
    return str(value)


TickObserver = Callable[[py_trees.trees.BehaviourTree, Robot, int], None]


class Runner:
    """Ticks ``root`` against ``robot``; ``observers`` see the tree after every tick."""

    def __init__(self, *, root: py_trees.behaviour.Behaviour, robot: Robot,
                 max_sim_time: float = 60.0, observers: list[TickObserver] | None = None,
                 setup_kwargs: dict[str, Any] | None = None, name: str = "") -> None:
        self.tree = py_trees.trees.BehaviourTree(root)
        self.robot = robot
        self.max_sim_time = max_sim_time
        self.observers: list[TickObserver] = []
        for observer in observers or []:
            self.observe(observer)
        self.setup_kwargs = {"robot": robot, **(setup_kwargs or {})}
        self.name = name
        self.ticks = 0
        self.ticked: list[py_trees.behaviour.Behaviour] = []  # the nodes the last tick ticked
        self._set_up = False

    def observe(self, observer: TickObserver) -> None:
        """Call ``observer(tree, robot, tick)`` after every tick. An observer may bring a
        py_trees visitor (``observer.visitor``): it sees each node as the tick yields it (the
        recorder's status log), before a parent resets a finished child to IDLE."""
        self.observers.append(observer)
        visitor = getattr(observer, "visitor", None)
        if visitor is not None and visitor not in self.tree.visitors:
            self.tree.visitors.append(visitor)

    def use_robot(self, robot: Robot) -> None:
        """Give the nodes ``robot`` instead (before ``setup``): the fault injector's proxy."""
        if self._set_up:
            raise RuntimeError("use_robot() after setup(): the nodes already hold the robot")
        self.robot = robot
        self.setup_kwargs["robot"] = robot

    def setup(self) -> None:
        """Set every node up (builds estimators, loads weights): raises on bad input."""
        self._set_up = True
        self.tree.setup(**self.setup_kwargs)

    def run(self) -> RunResult:
        started = time.perf_counter()
        self._tick_time = 0.0
        t0 = self._t0 = self.robot.time()
        status = "FAILURE"
        limit_reason = None
        try:
            while True:
                tick_started = time.perf_counter()
                self._tick()
                self._tick_time += time.perf_counter() - tick_started
                self.ticks += 1
                for observer in self.observers:
                    observer(self.tree, self.robot, self.ticks)
                root_status = self.tree.root.status
                if root_status in (Status.SUCCESS, Status.FAILURE):
                    status = root_status.name
                    break
                if self.robot.time() - t0 >= self.max_sim_time:
                    limit_reason = f"sim-time limit of {self.max_sim_time:.0f} s reached"
                    self.halt()
                    blackboard.record_failure(f"{self.tree.root.name}: {limit_reason}")
                    break
                self.robot.advance(TICK_PERIOD)
        except KeyboardInterrupt:
            self._halt_safely()
            blackboard.record_failure(f"{self.tree.root.name}: interrupted by the user")
            status = "INTERRUPTED"
        except Exception as error:  # noqa: BLE001 - a composite or observer raised: report it
            self._halt_safely()
            blackboard.record_failure(f"{self.tree.root.name}: the tree raised "
                                      f"{type(error).__name__}: {error}")
            status = "ERROR"
        return self.result(status, time.perf_counter() - started)

    def halt_quietly(self) -> None:
        """Halt, noting (not raising) what halting raised: the result must still be written."""
        self._halt_safely()

    def _halt_safely(self) -> None:
        try:
            self.halt()
        except Exception as error:  # noqa: BLE001 - still write the result
            blackboard.record_failure(f"{self.tree.root.name}: halting raised {error!r}")

    def halt(self) -> None:
        """Halt every running node: each stops what it commanded (torso, arm)."""
        self.tree.root.stop(Status.INVALID)

    def _tick(self) -> None:
        """One tick of the root; ``ticked`` holds the nodes it ticked, in the order yielded.

        ``BehaviourTree.tick`` would also walk the whole tree after every tick (a fifth of
        the executive's cost), so the runner ticks the root itself; like ``BehaviourTree.tick``
        it hands every node it ticks to the tree's visitors, as the node is yielded.
        """
        visitors = self.tree.visitors
        for visitor in visitors:
            visitor.initialise()
        visit = None
        if len(visitors) == 1:
            visit = visitors[0].run  # what ``Behaviour.visit`` calls, without two calls a node
        elif visitors:
            visit = lambda node: [node.visit(visitor) for visitor in visitors]  # noqa: E731
        # BT.CPP's tickOnce: ticks again while a node woke the tree up
        self.ticked = tick_once(self.tree.root, visit)
        self.tree.count += 1

    def result(self, status: str, wall: float) -> RunResult:
        """The run's result so far (also for a run interrupted before its first tick)."""
        tick_wall = getattr(self, "_tick_time", 0.0)
        sim = self.robot.time() - getattr(self, "_t0", self.robot.time())
        values = _blackboard_values()
        success = status == "SUCCESS"
        reason = None if success else (blackboard.failure_reason() or "the tree failed")
        return RunResult(
            status=status, success=success, failure_reason=reason,
            sim_time_s=round(sim, 3), wall_time_s=round(wall, 3),
            tick_wall_time_s=round(tick_wall, 4), ticks=self.ticks, tree=self.name,
            failures=list(values.get("/failures") or []),
            blackboard={k: v for k, v in values.items() if _is_small(v)})


def _blackboard_values() -> dict[str, Any]:
    storage = py_trees.blackboard.Blackboard.storage
    return dict(storage)


def _is_small(value: Any) -> bool:
    """Scalars, short strings and small arrays go into the JSON; images do not."""
    if isinstance(value, (bool, int, float, str)) or value is None:
        return True
    size = getattr(value, "size", None)
    return size is not None and size <= 16
