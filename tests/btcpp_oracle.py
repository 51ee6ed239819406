"""The differential harness: one tree, ticked in BehaviorTree.CPP (behaviortreepy) and here.

A case is BT.CPP XML whose leaves are *scripted leaves*: each leaf tag (``A``, ``B``...) names
a stateful action that returns, on its k-th tick in the run, the k-th status of its script (the
last repeats). Both executives count each leaf's starts, ticks and halts, and report the root's
status after every tick; the suite compares the two traces.

Time: BT.CPP's timed nodes (Timeout, Delay, Sleep) run on the wall clock, ours on the robot's.
A timed case is ticked in BT.CPP on a fixed wall-clock schedule, tick k at t0 + k * period
(sleeping until then, so jitter does not accumulate), with ``tick_exactly_once`` (BT.CPP's
timers also wake the tree up, which would add wall-clock-dependent re-ticks); here the robot
clock reads t0 + k * period at tick k. Every duration in a timed case lies half a period away
from any tick, so both see the same ticks before and after it. Untimed cases use ``tick_once``
on both sides (BT.CPP's wake-up re-ticks included).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from py_trees.common import Status

from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.base import PortedBehaviour
from py_trees_btcpp.nodes.control_base import outcome_of, tick_once

PERIOD_S = 0.2  # the tick period of timed cases (durations sit at k * PERIOD + PERIOD / 2)


@dataclass(frozen=True)
class Case:
    """One differential test: ``xml`` is the body of ``<BehaviorTree ID="Main">``."""

    name: str
    xml: str
    leaves: Mapping[str, str] = field(default_factory=dict)  # tag -> "S,R,F..." per tick
    ticks: int = 4
    timed: bool = False
    nodes: tuple[str, ...] = ()  # the BT.CPP built-ins this case exercises
    sync: tuple[str, ...] = ()  # leaves that are BT.CPP conditions (ticked afresh every time)

    def document(self) -> str:
        return (f'<root BTCPP_format="4" main_tree_to_execute="Main">\n'
                f'  <BehaviorTree ID="Main">\n{self.xml}\n  </BehaviorTree>\n</root>\n')


@dataclass
class Trace:
    statuses: list[str]
    counts: dict[str, tuple[int, int, int]]  # leaf -> (starts, ticks, halts)

    def __str__(self) -> str:
        return f"statuses={self.statuses} counts={self.counts}"


def _plan(script: str) -> list[str]:
    return [part.strip() for part in script.split(",") if part.strip()]


class LeafCounter:
    """One scripted leaf's plan and counts (shared by both executives' leaves)."""

    def __init__(self, script: str) -> None:
        self.plan = _plan(script)
        self.starts = self.ticks = self.halts = 0

    def next_status(self) -> str:
        status = self.plan[min(self.ticks, len(self.plan) - 1)]
        self.ticks += 1
        return status

    def counts(self) -> tuple[int, int, int]:
        return (self.starts, self.ticks, self.halts)


_NAMES = {"S": "SUCCESS", "F": "FAILURE", "R": "RUNNING"}


# --- ours ---------------------------------------------------------------------------------
class _ScriptedLeaf(PortedBehaviour):
    COUNTER: ClassVar[LeafCounter]

    def start(self) -> None:
        self.COUNTER.starts += 1

    def step(self) -> Status:
        status = Status[_NAMES[self.COUNTER.next_status()]]
        return self.fail("scripted failure") if status is Status.FAILURE else status

    def halt(self) -> None:
        self.COUNTER.halts += 1


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def time(self) -> float:
        return self.now


def run_ours(case: Case) -> Trace:
    from py_trees_btcpp.trees import load_tree

    blackboard.reset()
    counters = {tag: LeafCounter(script) for tag, script in case.leaves.items()}
    palette = {tag: type(tag, (_ScriptedLeaf,), {"COUNTER": counter})
               for tag, counter in counters.items()}
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"{case.name}.xml"
        path.write_text(case.document())
        tree = load_tree(path, palette=palette)
    clock = FakeClock()
    for node in tree.root.iterate():
        node.setup(robot=clock)
    statuses = []
    for tick in range(case.ticks):
        clock.now = tick * PERIOD_S
        tick_once(tree.root)
        statuses.append(outcome_of(tree.root).name)
    return Trace(statuses, {tag: counter.counts() for tag, counter in counters.items()})


# --- BT.CPP -------------------------------------------------------------------------------
def run_btcpp(case: Case) -> Trace:
    import behaviortreepy as bt  # noqa: PLC0415 - only where the oracle is installed

    factory = bt.BehaviorTreeFactory()
    counters = {tag: LeafCounter(script) for tag, script in case.leaves.items()}
    for tag, counter in counters.items():
        if tag in case.sync:
            _register_btcpp_condition(bt, factory, tag, counter)
        else:
            _register_btcpp_leaf(bt, factory, tag, counter)
    tree = factory.create_tree_from_text(case.document())
    statuses = []
    start = time.monotonic()
    for tick in range(case.ticks):
        if case.timed:
            delay = start + tick * PERIOD_S - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            status = tree.tick_exactly_once()
        else:
            status = tree.tick_once()
        statuses.append(_status_name(status))
    return Trace(statuses, {tag: counter.counts() for tag, counter in counters.items()})


def _status_name(status: Any) -> str:
    return str(getattr(status, "name", status)).rsplit(".", 1)[-1].upper()


def _register_btcpp_leaf(bt: Any, factory: Any, tag: str, counter: LeafCounter) -> None:
    def on_start(*_args: Any) -> Any:
        counter.starts += 1
        return getattr(bt.NodeStatus, _NAMES[counter.next_status()])

    def on_running(*_args: Any) -> Any:
        return getattr(bt.NodeStatus, _NAMES[counter.next_status()])

    def on_halted(*_args: Any) -> None:
        counter.halts += 1

    factory.register_simple_stateful_action(tag, on_start, on_running, on_halted)


def _register_btcpp_condition(bt: Any, factory: Any, tag: str, counter: LeafCounter) -> None:
    def tick(*_args: Any) -> Any:
        counter.starts += 1
        return getattr(bt.NodeStatus, _NAMES[counter.next_status()])

    factory.register_simple_condition(tag, tick)


def btcpp_available() -> bool:
    try:
        import behaviortreepy  # noqa: F401, PLC0415
    except ImportError:
        return False
    return True


def compare(case: Case) -> tuple[Trace, Trace]:
    return run_btcpp(case), run_ours(case)


def all_nodes(cases: Sequence[Case]) -> set[str]:
    return {node for case in cases for node in case.nodes}
