"""BehaviorTree.CPP's control nodes (composites), with BT.CPP v4's semantics.

Each docstring gives the rules; "reset" means: every child is halted if RUNNING and left IDLE.
A child's SKIPPED is neither success nor failure: the composite moves on, and a composite whose
children were all skipped is SKIPPED itself.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any, ClassVar

from py_trees.common import Status

from py_trees_btcpp.nodes.base import NodeFailure
from py_trees_btcpp.nodes.control_base import (
    SKIPPED,
    ControlComposite,
    Outcome,
    TickGenerator,
    emit_wake_up,
    halt,
    standard,
)
from py_trees_btcpp.ports import input_port


class _Ordered(ControlComposite):
    """Sequence and Fallback share this loop over their children from a remembered index."""

    ASYNC: ClassVar[bool] = False
    STOP_AT: ClassVar[Status] = Status.FAILURE  # the child result that ends the loop early
    WHEN_DONE: ClassVar[Status] = Status.SUCCESS  # the result after the last child
    RESET_ON_STOP: ClassVar[bool] = True  # False: SequenceWithMemory resumes at that child

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.index = 0
        self.skipped_count = 0

    def reset(self) -> None:
        self.index = 0
        self.skipped_count = 0

    def start(self) -> None:
        self.skipped_count = 0

    def run(self) -> TickGenerator:
        count = len(self.children)
        while self.index < count:
            before = self.children[self.index].status
            outcome = yield from self.tick_child(self.index)
            if outcome is Status.RUNNING:
                return Status.RUNNING
            if outcome is self.STOP_AT:
                return self.stopped()
            if outcome is SKIPPED:
                self.skipped_count += 1
            self.index += 1
            if (outcome is not SKIPPED and self.ASYNC and before is Status.INVALID
                    and self.index < count):
                emit_wake_up()
                return Status.RUNNING
        all_skipped = self.skipped_count == count
        self.reset_children()
        self.index = 0
        return SKIPPED if all_skipped else self.WHEN_DONE

    def stopped(self) -> Outcome:
        if self.RESET_ON_STOP:
            self.reset_children()
            self.index = 0
        else:
            for index in range(self.index, len(self.children)):
                self.halt_child(index)
        return self.STOP_AT


@standard
class Sequence(_Ordered):
    """Tick children in order, resuming a RUNNING child (BT.CPP Sequence).

    - RUNNING while a child runs; the next tick resumes it (earlier children are not re-ticked);
    - FAILURE at the first child that fails: reset, the next tick starts from the first child;
    - SUCCESS when the last child succeeds (SKIPPED children are passed over; all skipped ->
      SKIPPED); then reset.
    """


@standard
class AsyncSequence(Sequence):
    """As Sequence, but after a child that succeeded within one tick it returns RUNNING (and
    emits a wake-up) before ticking the next, so a parent can interrupt between children."""

    ASYNC = True


@standard
class SequenceWithMemory(Sequence):
    """As AsyncSequence, but a FAILURE does not rewind (BT.CPP SequenceWithMemory).

    - FAILURE at a failing child: the children from it on are halted; the next tick ticks that
      same child again, not the first;
    - after a child that succeeded within one tick: RUNNING and a wake-up (as AsyncSequence);
    - halting the node does not rewind it either (BT.CPP keeps the index on halt).
    """

    RESET_ON_STOP = False
    ASYNC = True

    def stop(self, new_status: Status = Status.INVALID) -> None:
        index = self.index
        super().stop(new_status)
        self.index = index


@standard
class Fallback(_Ordered):
    """Tick children in order until one succeeds, resuming a RUNNING child (BT.CPP Fallback).

    - RUNNING while a child runs; the next tick resumes it;
    - SUCCESS at the first child that succeeds: reset;
    - FAILURE when the last child fails (SKIPPED children are passed over; all skipped ->
      SKIPPED); then reset.
    """

    STOP_AT = Status.SUCCESS
    WHEN_DONE = Status.FAILURE


@standard
class AsyncFallback(Fallback):
    """As Fallback, but after a child that failed within one tick it returns RUNNING (and emits
    a wake-up) before ticking the next."""

    ASYNC = True


class _Reactive(ControlComposite):
    STOP_AT: ClassVar[Status] = Status.FAILURE
    WHEN_DONE: ClassVar[Status] = Status.SUCCESS

    def run(self) -> TickGenerator:
        all_skipped = True
        for index in range(len(self.children)):
            outcome = yield from self.tick_child(index)
            all_skipped = all_skipped and outcome is SKIPPED
            if outcome is Status.RUNNING:
                for other in range(len(self.children)):
                    if other != index:
                        self.halt_child(other)
                return Status.RUNNING
            if outcome is self.STOP_AT:
                self.reset_children()
                return self.STOP_AT
            if outcome is SKIPPED:
                self.halt_child(index)
        self.reset_children()
        return SKIPPED if all_skipped else self.WHEN_DONE


@standard
class ReactiveSequence(_Reactive):
    """Tick every child from the first on each tick (BT.CPP ReactiveSequence).

    - RUNNING at a child that runs: every other child is halted (a later one that ran before);
    - FAILURE at the first child that fails: reset;
    - SUCCESS when all children succeed in one tick (all skipped -> SKIPPED).
    """


@standard
class ReactiveFallback(_Reactive):
    """Tick every child from the first on each tick until one succeeds (BT.CPP ReactiveFallback).

    - RUNNING at a child that runs: every other child is halted;
    - SUCCESS at the first child that succeeds: reset;
    - FAILURE when all children fail in one tick (all skipped -> SKIPPED).
    """

    STOP_AT = Status.SUCCESS
    WHEN_DONE = Status.FAILURE


@standard
class IfThenElse(ControlComposite):
    """``if`` child 1 ``then`` child 2 ``else`` child 3 (BT.CPP IfThenElse; 2 or 3 children).

    - the condition (first child) is ticked until it ends; RUNNING while it runs;
    - condition SUCCESS -> tick the second child; FAILURE -> the third (none: FAILURE);
    - the chosen branch is ticked until it ends; its result is the node's; then reset.
    """

    MIN_CHILDREN = 2
    MAX_CHILDREN = 3

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.branch = 0

    def reset(self) -> None:
        self.branch = 0

    def run(self) -> TickGenerator:
        if self.branch == 0:
            condition = yield from self.tick_child(0)
            if condition is Status.RUNNING:
                return Status.RUNNING
            if condition is Status.SUCCESS:
                self.branch = 1
            elif condition is Status.FAILURE:
                if len(self.children) == 2:
                    return Status.FAILURE
                self.branch = 2
            else:
                raise NodeFailure("the condition (first child) was skipped")
        outcome = yield from self.tick_child(self.branch)
        if outcome is not Status.RUNNING:
            self.reset_children()
            self.branch = 0
        return outcome


@standard
class WhileDoElse(ControlComposite):
    """Re-check the condition (first child) on every tick (BT.CPP WhileDoElse; 2 or 3 children).

    - condition RUNNING -> RUNNING;
    - SUCCESS -> halt the third child, tick the second; FAILURE -> halt the second, tick the
      third (none: FAILURE);
    - RUNNING while that branch runs; when it ends, its result, and reset.
    """

    MIN_CHILDREN = 2
    MAX_CHILDREN = 3

    def run(self) -> TickGenerator:
        condition = yield from self.tick_child(0)
        if condition is Status.RUNNING:
            return Status.RUNNING
        outcome: Outcome = Status.INVALID
        three = len(self.children) == 3
        if condition is Status.SUCCESS:
            if three:
                self.halt_child(2)
            outcome = yield from self.tick_child(1)
        elif condition is Status.FAILURE:
            if three:
                self.halt_child(1)
                outcome = yield from self.tick_child(2)
            else:
                outcome = Status.FAILURE
        if outcome is Status.RUNNING:
            return Status.RUNNING
        self.reset_children()
        if outcome is Status.INVALID:
            raise NodeFailure("the condition (first child) was skipped")
        return outcome


class _Switch(ControlComposite):
    """Tick the child of the case that equals ``variable``, else the last child (default).

    - cases are compared as text exactly as written (no trimming: " b" is not "b"), then as
      whole numbers, then as real numbers within float epsilon ("1" == "1.0"); a name of a
      scripting enum (``load_tree(enums=...)``) counts as its number ("GREEN" == "2");
    - a child that ran before and is no longer selected is halted;
    - the selected child's result is the node's; when it ends, reset.
    """

    CASES: ClassVar[int] = 0
    USES_ENUMS: ClassVar[bool] = True  # the loader hands it the scripting enums

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.running = -1
        self.enums: dict[str, int] = {}

    def reset(self) -> None:
        self.running = -1

    def selected(self) -> int:
        try:
            variable = self.ports.get("variable")
        except NodeFailure:
            return self.CASES  # no variable: the default child, as in BT.CPP
        for index in range(self.CASES):
            case = str(self.ports.get(f"case_{index + 1}"))
            if same_case(_switch_text(variable), case, self.enums):
                return index
        return self.CASES

    def run(self) -> TickGenerator:
        match = self.selected()
        if self.running not in (-1, match):
            self.halt_child(self.running)
        outcome = yield from self.tick_child(match)
        if outcome is SKIPPED:
            self.running = -1
        elif outcome is Status.RUNNING:
            self.running = match
        else:
            self.reset_children()
            self.running = -1
        return outcome


def same_case(variable: str, case: str, enums: Mapping[str, int]) -> bool:
    """BT.CPP 4.10's Switch comparison (details::CheckStringEquality, src/controls/
    switch_node.cpp): equal text; else both whole numbers (std::from_chars: no sign '+', no
    spaces) and equal; else both real numbers within float epsilon. An enum name is its
    number in both numeric steps."""
    if variable == case:
        return True
    left, right = _whole(variable, enums), _whole(case, enums)
    if left is not None and left == right:
        return True
    left_real, right_real = _real(variable, enums), _real(case, enums)
    return (left_real is not None and right_real is not None
            and abs(left_real - right_real) <= _FLOAT_EPSILON)


_FLOAT_EPSILON = 1.1920928955078125e-07  # std::numeric_limits<float>::epsilon()
_INT32 = range(-2**31, 2**31)
_WHOLE = re.compile(r"-?[0-9]+")  # what std::from_chars(int) reads, whole text only
_REAL = re.compile(r"-?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|inf|infinity|nan)",
                   re.IGNORECASE)


def _whole(text: str, enums: Mapping[str, int]) -> int | None:
    if text in enums:
        return enums[text]
    if _WHOLE.fullmatch(text) and int(text) in _INT32:
        return int(text)
    return None


def _real(text: str, enums: Mapping[str, int]) -> float | None:
    if text in enums:
        return float(enums[text])
    return float(text) if _REAL.fullmatch(text) else None


def _switch_text(value: Any) -> str:
    """The variable as BT.CPP reads it into a std::string (booleans as "true"/"false")."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _switch(cases: int) -> type:
    ports = (input_port("variable", "any", description="the value to switch on"),
             *(input_port(f"case_{index}", str, default="",
                          description=f"value of case {index}") for index in range(1, cases + 1)))
    doc = (f"Switch on ``variable`` among {cases} cases (BT.CPP Switch{cases}; "
           f"{cases + 1} children, the last is the default).\n\n" + (_Switch.__doc__ or ""))
    # Cases and a literal variable are compared as written: BT.CPP does not trim them.
    raw = frozenset({"variable", *(f"case_{index}" for index in range(1, cases + 1))})
    cls = type(f"Switch{cases}", (_Switch,), {"CASES": cases, "PORTS": ports,
                                             "RAW_LITERAL_PORTS": raw,
                                             "MIN_CHILDREN": cases + 1,
                                             "MAX_CHILDREN": cases + 1, "__doc__": doc,
                                             "__module__": __name__})
    return standard(cls)


Switch2 = _switch(2)
Switch3 = _switch(3)
Switch4 = _switch(4)
Switch5 = _switch(5)
Switch6 = _switch(6)


def _threshold(value: int, count: int) -> int:
    return max(count + value + 1, 0) if value < 0 else value


class _ParallelBase(ControlComposite):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.completed: set[int] = set()
        self.successes = 0
        self.failures = 0

    def reset(self) -> None:
        self.completed = set()
        self.successes = self.failures = 0

    def check_literal(self, port_name: str) -> None:
        value = self.ports.literal(port_name)
        if value is not None and _threshold(value, len(self.children)) > len(self.children):
            raise ValueError(f"port '{port_name}' = {value} is impossible with "
                             f"{len(self.children)} children (use up to {len(self.children)}, "
                             "or -1 for all)")

    def count(self, index: int, outcome: Outcome) -> None:
        if outcome is Status.SUCCESS:
            self.successes += 1
        elif outcome is Status.FAILURE:
            self.failures += 1
        else:
            return
        self.completed.add(index)


@standard
class Parallel(_ParallelBase):
    """Tick every unfinished child each tick; end on counts (BT.CPP Parallel).

    - a child that finished is not ticked again until the Parallel ends;
    - SUCCESS as soon as ``success_count`` children succeeded (-1 = all, -2 = all but one...;
      with a negative count, skipped children count as successes);
    - FAILURE as soon as ``failure_count`` children failed, or when too few are left to reach
      ``success_count`` (reason written);
    - counts are checked after each child; on SUCCESS / FAILURE: reset (running ones halted);
    - otherwise RUNNING (all children skipped: SKIPPED).
    """

    PORTS = (
        input_port("success_count", int, default=-1,
                   description="successes needed; -1 = all children"),
        input_port("failure_count", int, default=1,
                   description="failures that fail the parallel; -1 = all children"),
    )

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.check_literal("success_count")
        self.check_literal("failure_count")

    def run(self) -> TickGenerator:
        count = len(self.children)
        success_port = int(self.ports.get("success_count"))
        needed_success = _threshold(success_port, count)
        needed_failure = _threshold(int(self.ports.get("failure_count")), count)
        if needed_success > count or needed_failure > count:
            raise NodeFailure(f"success_count / failure_count impossible with {count} children")
        skipped = 0
        for index in range(count):
            if index not in self.completed:
                outcome = yield from self.tick_child(index)
                skipped += outcome is SKIPPED
                self.count(index, outcome)
            if self.successes >= needed_success or (
                    success_port < 0 and self.successes + skipped >= needed_success):
                return self.finish(Status.SUCCESS, "")
            if count - self.failures < needed_success:
                return self.finish(Status.FAILURE, f"{self.failures} of {count} children "
                                   f"failed: {needed_success} successes can no longer be reached")
            if self.failures == needed_failure:
                return self.finish(Status.FAILURE, f"{self.failures} of {count} children "
                                   f"failed (failure_count needs {needed_failure})")
        return SKIPPED if skipped == count else Status.RUNNING

    def finish(self, status: Status, why: str) -> Status:
        self.reset()
        self.reset_children()
        return self.fail(why) if status is Status.FAILURE else status


@standard
class ParallelAll(_ParallelBase):
    """Tick every unfinished child each tick until all have finished (BT.CPP ParallelAll).

    - RUNNING while any child runs (finished children are not ticked again);
    - when all have finished: FAILURE if at least ``max_failures`` failed (-1 = all), else
      SUCCESS; then reset. All children skipped in a tick: SKIPPED.
    """

    PORTS = (input_port("max_failures", int, default=1,
                        description="failures that fail it; -1 = all children"),)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.check_literal("max_failures")

    def run(self) -> TickGenerator:
        count = len(self.children)
        threshold = _threshold(int(self.ports.get("max_failures")), count)
        if threshold > count:
            raise NodeFailure(f"max_failures is impossible with {count} children")
        skipped = 0
        for index in range(count):
            if index in self.completed:
                continue
            outcome = yield from self.tick_child(index)
            skipped += outcome is SKIPPED
            self.count(index, outcome)
        if skipped == count:
            return SKIPPED
        if skipped + len(self.completed) < count:
            return Status.RUNNING
        failures = self.failures
        self.reset_children()
        self.reset()
        if failures >= threshold:
            return self.fail(f"{failures} of {count} children failed (max_failures "
                             f"{threshold})")
        return Status.SUCCESS


@standard
class TryCatch(ControlComposite):
    """The first children are a Sequence (try), the last is the catch (BT.CPP TryCatch, 4.9).

    - try children run in order as a Sequence: RUNNING while one runs; all succeed -> SUCCESS;
    - a try child fails -> the try children are halted and the catch child runs: RUNNING while it
      runs, then FAILURE whatever the catch returned;
    - halted while the try runs and ``catch_on_halt`` is true: the catch child is ticked once.
    """

    PORTS = (input_port("catch_on_halt", bool, default=False,
                        description="run the catch child when halted during the try"),)
    MIN_CHILDREN = 2

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.index = 0
        self.catching = False
        self.skipped_count = 0

    def reset(self) -> None:
        self.index = 0
        self.catching = False
        self.skipped_count = 0

    def start(self) -> None:
        self.skipped_count = 0

    def run(self) -> TickGenerator:
        tries = len(self.children) - 1
        if not self.catching:
            while self.index < tries:
                outcome = yield from self.tick_child(self.index)
                if outcome is Status.RUNNING:
                    return Status.RUNNING
                if outcome is Status.FAILURE:
                    for index in range(tries):
                        self.halt_child(index)
                    self.catching = True
                    break
                self.skipped_count += outcome is SKIPPED
                self.index += 1
            if not self.catching:
                all_skipped = self.skipped_count == tries
                self.reset_children()
                self.reset()
                return SKIPPED if all_skipped else Status.SUCCESS
        outcome = yield from self.tick_child(tries)
        if outcome is Status.RUNNING:
            return Status.RUNNING
        self.reset_children()
        self.reset()
        return self.fail("a try child failed; the catch child ran")

    def stop(self, new_status: Status = Status.INVALID) -> None:
        if (new_status is Status.INVALID and self.status is Status.RUNNING
                and not self.catching and self.ports.get("catch_on_halt")):
            for child in self.children[:-1]:
                halt(child)
            for _ in self.children[-1].tick():  # the catch child, ticked once
                pass
        super().stop(new_status)
