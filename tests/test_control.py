"""The standard BT.CPP nodes of py_trees_btcpp.nodes.control, timed on a fake robot clock."""

from __future__ import annotations

from typing import ClassVar

import py_trees
import pytest
from py_trees.behaviour import Behaviour
from py_trees.common import Status
from tree_support import FakeClock

from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes import control, control_base
from py_trees_btcpp.nodes.base import Literal, PortedBehaviour, Reference
from py_trees_btcpp.ports import input_port

_OUTCOMES = {"S": Status.SUCCESS, "R": Status.RUNNING}


class Scripted(PortedBehaviour):
    """Test leaf: ``script`` lists per-tick outcomes (S/F/R) per start, starts split by "|".

    "F|F|S" fails on its first two runs and succeeds on the third; "R,R,S" runs two ticks and
    succeeds on the third. The last entry repeats.
    """

    PORTS = (input_port("script", str, default="S"),)
    _plan: ClassVar[list[str]] = []

    def __init__(self, name: str, bindings: dict | None = None, scope: str = "/") -> None:
        super().__init__(name, bindings, scope)
        self.starts = 0
        self.ticks = 0
        self.halts = 0

    def start(self) -> None:
        self.starts += 1
        runs = self.get("script").split("|")
        self._plan = runs[min(self.starts, len(runs)) - 1].split(",")
        self._step = 0

    def step(self) -> Status:
        self.ticks += 1
        outcome = self._plan[min(self._step, len(self._plan) - 1)]
        self._step += 1
        return self.fail("scripted failure") if outcome == "F" else _OUTCOMES[outcome]

    def halt(self) -> None:
        self.halts += 1


@pytest.fixture(autouse=True)
def _fresh_blackboard() -> None:
    blackboard.reset()


def leaf(script: str = "S", name: str = "leaf") -> Scripted:
    return Scripted(name=name, bindings={"script": Literal(script)})


def run(root: Behaviour, clock: FakeClock | None = None, ticks: int = 1,
        dt: float = 0.1) -> list[Status]:
    """Tick ``root`` ``ticks`` times, advancing the fake clock by ``dt`` after each tick."""
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(robot=clock) if clock is not None else tree.setup()
    statuses = []
    for _ in range(ticks):
        tree.tick()
        statuses.append(root.status)
        if clock is not None:
            clock.now += dt
    return statuses


# --- timing on the robot clock ----------------------------------------------------------------
def test_timeout_halts_its_child_after_msec_of_robot_time() -> None:
    child = leaf("R")
    timeout = control.Timeout("limit", child, {"msec": Literal(500)})
    statuses = run(timeout, FakeClock(), ticks=6, dt=0.1)
    assert statuses[:5] == [Status.RUNNING] * 5
    assert statuses[5] is Status.FAILURE
    assert child.halts == 1
    assert child.ticks == 5  # not ticked once the deadline had passed
    assert blackboard.failure_reason() == "limit: timed out after 0.5 s"


def test_timeout_passes_a_result_reached_in_time() -> None:
    child = leaf("R,R,S")
    timeout = control.Timeout("limit", child, {"msec": Literal(1000)})
    assert run(timeout, FakeClock(), ticks=3)[-1] is Status.SUCCESS
    assert child.halts == 0


def test_timeout_ignores_the_wall_clock() -> None:
    # A huge simulated step ends it at once; no wall time passes in between.
    timeout = control.Timeout("limit", leaf("R"), {"msec": Literal(60_000)})
    assert run(timeout, FakeClock(), ticks=2, dt=61.0) == [Status.RUNNING, Status.FAILURE]


def test_timed_nodes_without_a_robot_fail_with_a_reason() -> None:
    timeout = control.Timeout("limit", leaf("R"), {"msec": Literal(100)})
    assert run(timeout) == [Status.FAILURE]
    assert "no robot clock" in (blackboard.failure_reason() or "")


def test_delay_does_not_tick_its_child_before_the_delay() -> None:
    child = leaf("S")
    delay = control.Delay("wait", child, {"delay_msec": Literal(300)})
    statuses = run(delay, FakeClock(), ticks=4, dt=0.1)
    assert statuses == [Status.RUNNING] * 3 + [Status.SUCCESS]
    assert child.ticks == 1


def test_sleep_runs_for_msec_of_robot_time() -> None:
    sleep = control.Sleep("nap", {"msec": Literal(200)})
    assert run(sleep, FakeClock(), ticks=3) == [Status.RUNNING, Status.RUNNING, Status.SUCCESS]


def test_timeout_msec_can_come_from_the_blackboard() -> None:
    py_trees.blackboard.Blackboard.set("/limit_ms", 200)
    timeout = control.Timeout("limit", leaf("R"), {"msec": Reference("/limit_ms")})
    assert run(timeout, FakeClock(), ticks=3)[-1] is Status.FAILURE


# --- loops --------------------------------------------------------------------------------------
def test_retry_restarts_a_failed_child_until_it_succeeds() -> None:
    child = leaf("F|F|S")
    retry = control.RetryUntilSuccessful("retry", child, {"num_attempts": Literal(3)})
    assert run(retry, ticks=3) == [Status.RUNNING, Status.RUNNING, Status.SUCCESS]
    assert child.starts == 3


def test_retry_gives_up_with_the_last_reason() -> None:
    retry = control.RetryUntilSuccessful("retry", leaf("F"), {"num_attempts": Literal(2)})
    assert run(retry, ticks=2) == [Status.RUNNING, Status.FAILURE]
    assert blackboard.failure_reason() == ("retry: gave up after 2 attempts; "
                                           "last: retry/leaf: scripted failure")


def test_repeat_runs_num_cycles_successes() -> None:
    child = leaf("S")
    repeat = control.Repeat("again", child, {"num_cycles": Literal(3)})
    assert run(repeat, ticks=3) == [Status.RUNNING, Status.RUNNING, Status.SUCCESS]
    assert child.starts == 3


def test_repeat_stops_at_a_failure() -> None:
    repeat = control.Repeat("again", leaf("S|F"), {"num_cycles": Literal(5)})
    assert run(repeat, ticks=2) == [Status.RUNNING, Status.FAILURE]


def test_keep_running_until_failure() -> None:
    node = control.KeepRunningUntilFailure("keep", leaf("S|S|F"))
    assert run(node, ticks=3) == [Status.RUNNING, Status.RUNNING, Status.FAILURE]


def test_negative_counts_are_refused_when_built() -> None:
    with pytest.raises(ValueError, match="num_attempts' must be >= -1"):
        control.RetryUntilSuccessful("retry", leaf(), {"num_attempts": Literal(-2)})


# --- result rewriting ---------------------------------------------------------------------------
@pytest.mark.parametrize(("node_class", "script", "expected"), [
    (control.Inverter, "S", Status.FAILURE),
    (control.Inverter, "F", Status.SUCCESS),
    (control.Inverter, "R", Status.RUNNING),
    (control.ForceSuccess, "F", Status.SUCCESS),
    (control.ForceSuccess, "R", Status.RUNNING),
    (control.ForceFailure, "S", Status.FAILURE),
])
def test_result_decorators(node_class: type, script: str, expected: Status) -> None:
    assert run(node_class("deco", leaf(script))) == [expected]


def test_force_failure_writes_a_reason() -> None:
    run(control.ForceFailure("deco", leaf("S")))
    assert blackboard.failure_reason() == "deco: forced failure (child returned SUCCESS)"


def test_run_once_skips_after_the_first_run() -> None:
    child = leaf("F")
    once = control.RunOnce("once", child)
    assert run(once, ticks=1) == [Status.FAILURE]
    for _ in range(2):
        assert list(once.tick())[-1] is once and control.outcome_of(once) is control.SKIPPED
    assert child.starts == 1


def test_run_once_without_skip_repeats_its_first_result() -> None:
    once = control.RunOnce("once", leaf("F"), {"then_skip": Literal(False)})
    assert run(once, ticks=2) == [Status.FAILURE, Status.FAILURE]


# --- parallel -----------------------------------------------------------------------------------
def test_parallel_succeeds_at_success_count_and_halts_the_rest() -> None:
    slow = leaf("R", "slow")
    children = [leaf("S", "a"), leaf("R,S", "b"), slow]
    parallel = control.Parallel("par", children, {"success_count": Literal(2)})
    assert run(parallel, ticks=2) == [Status.RUNNING, Status.SUCCESS]
    assert children[0].ticks == 1  # a finished child is not ticked again
    assert slow.halts == 1


def test_parallel_default_needs_all_and_fails_at_the_first_failure() -> None:
    running = leaf("R", "running")
    parallel = control.Parallel("par", [leaf("S", "a"), running, leaf("R,F", "c")])
    assert run(parallel, ticks=2) == [Status.RUNNING, Status.FAILURE]
    assert running.halts == 1
    assert "par: 1 of 3 children failed" in (blackboard.failure_reason() or "")


def test_parallel_fails_when_success_count_is_out_of_reach() -> None:
    parallel = control.Parallel("par", [leaf("F", "a"), leaf("F", "b"), leaf("R", "c")],
                                {"success_count": Literal(2), "failure_count": Literal(3)})
    assert run(parallel) == [Status.FAILURE]
    assert "can no longer be reached" in (blackboard.failure_reason() or "")


def test_parallel_failure_count_all() -> None:
    parallel = control.Parallel("par", [leaf("F", "a"), leaf("S", "b")],
                                {"success_count": Literal(2), "failure_count": Literal(-1)})
    assert run(parallel) == [Status.FAILURE]  # 1 failure: 2 successes are out of reach


def test_parallel_refuses_impossible_counts() -> None:
    with pytest.raises(ValueError, match="impossible with 2 children"):
        control.Parallel("par", [leaf(name="a"), leaf(name="b")], {"success_count": Literal(3)})


# --- composites and leaves ----------------------------------------------------------------------
@pytest.mark.parametrize("node_class", [
    control.Sequence, control.SequenceWithMemory, control.ReactiveSequence, control.Fallback,
    control.ReactiveFallback, control.IfThenElse, control.Parallel, control.TryCatch,
])
def test_composites_are_py_trees_composites(node_class: type) -> None:
    # py_trees' visitors, iterate() and display work on them.
    node = node_class("c", [leaf("S", "a"), leaf("S", "b")])
    assert isinstance(node, py_trees.composites.Composite)
    assert {child.name for child in node.iterate()} == {"c", "a", "b"}


def test_halting_a_sequence_halts_its_running_child_and_rewinds() -> None:
    first, second = leaf("S", "a"), leaf("R", "b")
    sequence = control.Sequence("s", [first, second])
    assert run(sequence, ticks=1) == [Status.RUNNING]
    sequence.stop(Status.INVALID)
    assert second.halts == 1 and sequence.index == 0


def test_a_child_count_outside_the_rule_is_refused() -> None:
    with pytest.raises(ValueError, match="IfThenElse takes 2 to 3 children, found 1"):
        control.IfThenElse("if", [leaf()])


def test_set_blackboard_writes_its_key() -> None:
    node = control.SetBlackboard("set", {"value": Literal("42"),
                                         "output_key": Literal(Reference("/answer"))})
    assert run(node) == [Status.SUCCESS]
    assert py_trees.blackboard.Blackboard.get("/answer") == "42"


def test_always_failure_writes_a_reason() -> None:
    assert run(control.AlwaysFailure("nope")) == [Status.FAILURE]
    assert blackboard.failure_reason() == "nope: AlwaysFailure"


def test_every_standard_node_documents_its_rules() -> None:
    for tag, cls in control.CONTROL_NODES.items():
        assert (cls.__doc__ or "").strip(), tag


# --- BT.CPP v4 nodes beyond the differential suite ----------------------------------------------
def test_tick_once_runs_an_instant_loop_within_one_tick_but_cannot_hang() -> None:
    child = leaf("F")
    retry = control.RetryUntilSuccessful("retry", child, {"num_attempts": Literal(-1)})
    control.tick_once(retry)
    assert retry.status is Status.RUNNING
    assert child.starts == control_base.MAX_WAKE_UPS  # then the next control period


def test_a_loop_consumes_a_blackboard_list_in_place() -> None:
    py_trees.blackboard.Blackboard.set("/queue", [1, 2])
    child = leaf("S")
    loop = control.LoopInt("loop", child, {"queue": Reference("/queue"),
                                           "value": Reference("/value")})
    assert run(loop, ticks=3) == [Status.RUNNING, Status.RUNNING, Status.SUCCESS]
    assert py_trees.blackboard.Blackboard.get("/queue") == []
    assert py_trees.blackboard.Blackboard.get("/value") == 2


def test_try_catch_on_halt_runs_the_catch_child() -> None:
    body, catch = leaf("R", "body"), leaf("S", "catch")
    node = control.TryCatch("try", [body, catch], {"catch_on_halt": Literal(True)})
    assert run(node, ticks=1) == [Status.RUNNING]
    node.stop(Status.INVALID)
    assert body.halts == 1 and catch.ticks == 1


def test_sequence_with_memory_keeps_its_place_when_halted() -> None:
    first, second = leaf("S", "a"), leaf("R", "b")
    sequence = control.SequenceWithMemory("s", [first, second])
    run(sequence, ticks=2)
    sequence.stop(Status.INVALID)
    run(sequence, ticks=1)
    assert first.starts == 1 and second.starts == 2 and second.halts == 1
