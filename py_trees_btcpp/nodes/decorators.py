"""BehaviorTree.CPP's decorators, with BT.CPP v4's semantics, timed on the robot clock.

Each docstring gives the rules. A decorator that ends (SUCCESS / FAILURE) or is halted halts a
RUNNING child. Loops (Repeat, RetryUntilSuccessful) run the next attempt at once when the child
was RUNNING before it ended; after a child that ended within one tick they return RUNNING and
emit a wake-up, so ``tick_once`` runs the next attempt within the same period (BT.CPP's
``tickOnce``) while a parent still gets the chance to halt them in between.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.base import Binding, Literal, NodeFailure, Reference
from py_trees_btcpp.nodes.control_base import (
    SKIPPED,
    ControlDecorator,
    Outcome,
    TickGenerator,
    check_at_least,
    emit_wake_up,
    standard,
)
from py_trees_btcpp.ports import (
    Direction,
    Port,
    at_least,
    convert_literal,
    input_port,
    output_port,
)

STATUS_NAMES = ("SUCCESS", "FAILURE", "RUNNING", "SKIPPED")


def status_named(name: str) -> Outcome:
    return SKIPPED if name == "SKIPPED" else Status[name]


@standard
class Timeout(ControlDecorator):
    """Fail if the child runs for ``msec`` ms of robot time (0: never times out).

    - on start: latch the robot time t0; the first tick always ticks the child;
    - a later tick with now - t0 >= msec while the child runs: halt it, FAILURE ("timed out");
    - otherwise tick the child and return its status.
    """

    PORTS = (input_port("msec", int, description="time limit in ms of robot time; 0 = none",
                        range=at_least(0, "ms")),)

    def __init__(self, name: str, child: Behaviour, bindings: Mapping[str, Binding] | None = None,
                 scope: str = "/") -> None:
        super().__init__(name, child, bindings, scope)
        check_at_least(self.ports, "msec", 0, "an unsigned duration")
        self._t0 = 0.0
        self._limit = 0.0

    def start(self) -> None:
        self._limit = self.ports.get("msec") / 1000.0
        self._t0 = self.now()

    def run(self) -> TickGenerator:
        if (self.status is Status.RUNNING and self._limit > 0
                and self.now() - self._t0 >= self._limit):
            return self.fail(f"timed out after {self._limit:g} s")
        outcome = yield from self.tick_child()
        if outcome in (Status.SUCCESS, Status.FAILURE):
            self.halt_child()  # BT.CPP resets a finished child
        return outcome


@standard
class Delay(ControlDecorator):
    """Wait ``delay_msec`` ms of robot time, then run the child.

    - RUNNING (child not ticked) until now - t0 >= delay_msec;
    - then tick the child each tick and return its status;
    - halted: the wait restarts on the next start.
    """

    PORTS = (input_port("delay_msec", int, description="delay in ms of robot time",
                        range=at_least(0, "ms")),)

    def __init__(self, name: str, child: Behaviour, bindings: Mapping[str, Binding] | None = None,
                 scope: str = "/") -> None:
        super().__init__(name, child, bindings, scope)
        check_at_least(self.ports, "delay_msec", 0, "an unsigned duration")
        self._t0 = 0.0
        self._delay = 0.0

    def start(self) -> None:
        self._delay = self.ports.get("delay_msec") / 1000.0
        self._t0 = self.now()

    def run(self) -> TickGenerator:
        if self.now() - self._t0 < self._delay:
            return Status.RUNNING
        outcome = yield from self.tick_child()
        if outcome in (Status.SUCCESS, Status.FAILURE):
            self.halt_child()  # BT.CPP resets a finished child
        return outcome


class _Loop(ControlDecorator):
    """Repeat and RetryUntilSuccessful: attempts of the child, BT.CPP's inner loop."""

    COUNT_PORT: ClassVar[str] = ""
    AGAIN_ON: ClassVar[Status] = Status.SUCCESS  # the child result that starts another attempt
    TICKS_CHILD_AGAIN: ClassVar[bool] = True  # the next attempt within the same tick

    def __init__(self, name: str, child: Behaviour, bindings: Mapping[str, Binding] | None = None,
                 scope: str = "/") -> None:
        super().__init__(name, child, bindings, scope)
        check_at_least(self.ports, self.COUNT_PORT, -1, "-1 means forever")
        self.done = 0

    def reset(self) -> None:
        self.done = 0

    def run(self) -> TickGenerator:
        limit = int(self.ports.get(self.COUNT_PORT))
        while limit == -1 or self.done < limit:
            before = self.decorated.status
            outcome = yield from self.tick_child()
            if outcome is Status.RUNNING:
                return Status.RUNNING
            if outcome is SKIPPED:
                self.halt_child()
                return SKIPPED
            if outcome is not self.AGAIN_ON:
                self.done = 0
                self.halt_child()
                return self.ended(outcome)
            self.done += 1
            self.halt_child()
            if before is Status.INVALID and (limit == -1 or self.done < limit):
                emit_wake_up()
                return Status.RUNNING
        attempts, self.done = self.done, 0
        return self.exhausted(attempts)

    def ended(self, outcome: Outcome) -> Outcome:
        return outcome

    def exhausted(self, attempts: int) -> Status:
        raise NotImplementedError


@standard
class Repeat(_Loop):
    """Run the child ``num_cycles`` times in a row (-1: forever).

    - child SUCCESS -> the next cycle (RUNNING + wake-up if it ended within the tick);
      after num_cycles successes -> SUCCESS; num_cycles = 0 -> SUCCESS without ticking;
    - child FAILURE -> FAILURE (the child's reason stands); RUNNING -> RUNNING;
      SKIPPED -> SKIPPED.
    """

    PORTS = (input_port("num_cycles", int, description="cycles to run; -1 = forever",
                        range=at_least(-1)),)
    COUNT_PORT = "num_cycles"

    def exhausted(self, attempts: int) -> Status:
        return Status.SUCCESS


@standard
class RetryUntilSuccessful(_Loop):
    """Run the child up to ``num_attempts`` times until it succeeds (-1: forever).

    - child SUCCESS -> SUCCESS; RUNNING -> RUNNING; SKIPPED -> SKIPPED;
    - child FAILURE -> the next attempt (RUNNING + wake-up if it ended within the tick), until
      the attempts are used up -> FAILURE ("gave up after N attempts; last: <child's reason>");
    - num_attempts = 0 -> FAILURE without ticking the child.
    """

    PORTS = (input_port("num_attempts", int, description="attempts before failing; -1 = forever",
                        range=at_least(-1)),)
    COUNT_PORT = "num_attempts"
    AGAIN_ON = Status.FAILURE

    def exhausted(self, attempts: int) -> Status:
        if attempts == 0:
            return self.fail("num_attempts is 0: the child was never run")
        last = blackboard.failure_reason() or "no reason recorded"
        return self.fail(f"gave up after {attempts} attempts; last: {last}")


@standard
class Inverter(ControlDecorator):
    """Swap the child's result.

    - child SUCCESS -> FAILURE ("child succeeded (inverted)"); child FAILURE -> SUCCESS;
    - RUNNING and SKIPPED pass through.
    """

    def run(self) -> TickGenerator:
        outcome = yield from self.tick_child()
        if outcome in (Status.SUCCESS, Status.FAILURE):
            self.halt_child()  # BT.CPP resets a finished child (IDLE again, as Groot2 shows)
        if outcome is Status.SUCCESS:
            return self.fail("child succeeded (inverted)")
        return Status.SUCCESS if outcome is Status.FAILURE else outcome


@standard
class ForceSuccess(ControlDecorator):
    """SUCCESS when the child ends, whatever its result; RUNNING and SKIPPED pass through."""

    def run(self) -> TickGenerator:
        outcome = yield from self.tick_child()
        if outcome in (Status.RUNNING, SKIPPED):
            return outcome
        self.halt_child()  # BT.CPP resets a finished child
        return Status.SUCCESS


@standard
class ForceFailure(ControlDecorator):
    """FAILURE (reason written) when the child ends; RUNNING and SKIPPED pass through."""

    def run(self) -> TickGenerator:
        outcome = yield from self.tick_child()
        if outcome in (Status.RUNNING, SKIPPED):
            return outcome
        self.halt_child()  # BT.CPP resets a finished child
        return self.fail(f"forced failure (child returned {outcome.name})")


@standard
class KeepRunningUntilFailure(ControlDecorator):
    """Run the child again and again until it fails.

    - child SUCCESS -> RUNNING (the child restarts on the next tick);
    - child FAILURE -> FAILURE (the child's reason stands); RUNNING passes through;
    - child SKIPPED -> RUNNING: BT.CPP 4.10 returns the status it set before ticking the child
      (keep_running_until_failure_node.h, the default branch), so it keeps running.
    """

    def run(self) -> TickGenerator:
        outcome = yield from self.tick_child()
        if outcome in (Status.SUCCESS, Status.FAILURE):
            self.halt_child()  # BT.CPP resets the child after either result
        if outcome is SKIPPED:
            return Status.RUNNING
        return Status.RUNNING if outcome is Status.SUCCESS else outcome


@standard
class RunOnce(ControlDecorator):
    """Run the child to completion once in the tree's life; afterwards do not tick it.

    - until the child has finished once: its status (RUNNING / SUCCESS / FAILURE);
    - afterwards: then_skip = true (default) -> SKIPPED; false -> the status it finished with;
    - halted before the child finished: the child runs again from the start.
    """

    PORTS = (input_port("then_skip", bool, default=True,
                        description="after the first run: true = SKIPPED, "
                                    "false = repeat the first result"),)

    def __init__(self, name: str, child: Behaviour, bindings: Mapping[str, Binding] | None = None,
                 scope: str = "/") -> None:
        super().__init__(name, child, bindings, scope)
        self._result: Status | None = None

    def run(self) -> TickGenerator:
        skip = bool(self.ports.get("then_skip"))
        if self._result is not None:
            if skip:
                return SKIPPED
            if self._result is Status.FAILURE:
                return self.fail("ran once already and failed then")
            return self._result
        outcome = yield from self.tick_child()
        if outcome in (Status.SUCCESS, Status.FAILURE):
            self._result = outcome  # type: ignore[assignment]
            self.halt_child()
        return outcome


@standard
class Precondition(ControlDecorator):
    """Tick the child only while the script ``if`` holds (BT.CPP Precondition).

    - ``if`` is evaluated when the child is not running: true -> tick the child (its status);
      false -> the ``else`` status (default FAILURE) without ticking;
    - while the child runs, ``if`` is not re-evaluated; when the child ends, it is reset.
    """

    PORTS = (input_port("if", "script", description="the condition (a script)"),
             input_port("else", str, default="FAILURE", choices=STATUS_NAMES,
                        description="status when the condition is false"))
    SCRIPT_PORTS: ClassVar[frozenset[str]] = frozenset({"if"})

    def __init__(self, name: str, child: Behaviour, bindings: Mapping[str, Binding] | None = None,
                 scope: str = "/") -> None:
        super().__init__(name, child, bindings, scope)
        self._running = False

    def reset(self) -> None:
        self._running = False

    def run(self) -> TickGenerator:
        if not self._running:
            script = self.ports.get("if")
            self._running = bool(script.condition())
            if not self._running:
                otherwise = status_named(str(self.ports.get("else")))
                if otherwise is Status.FAILURE:
                    return self.fail(f"precondition '{script.text}' is false")
                return otherwise
        outcome = yield from self.tick_child()
        if outcome is not Status.RUNNING:
            self._running = False
            self.halt_child()
        return outcome


class _EntryUpdated(ControlDecorator):
    """Tick the child only when ``entry`` was written since the last check.

    - while the child runs it is ticked (the entry is not checked);
    - entry written since this node last looked -> tick the child, its status;
    - not written (or missing) -> the "not updated" status, without ticking.
    """

    PORTS = (input_port("entry", "any", description="the blackboard entry to watch"),)
    KEY_NAME_PORTS: ClassVar[frozenset[str]] = frozenset({"entry"})
    NOT_UPDATED: ClassVar[Outcome] = SKIPPED

    def __init__(self, name: str, child: Behaviour, bindings: Mapping[str, Binding] | None = None,
                 scope: str = "/") -> None:
        super().__init__(name, child, bindings, scope)
        self._key = _entry_key(self.ports.binding("entry"), name)
        self._seen = 0
        self._child_running = False

    def run(self) -> TickGenerator:
        if not self._child_running:
            current = blackboard.sequence_id(self._key)
            previous, self._seen = self._seen, current
            if current == 0 or current == previous:
                return self.NOT_UPDATED
        outcome = yield from self.tick_child()
        self._child_running = outcome is Status.RUNNING
        return outcome


def _entry_key(binding: Binding, name: str) -> str:
    """``entry="{key}"`` or ``entry="key"`` (a name the loader resolved): both name the key."""
    if isinstance(binding, Literal) and isinstance(binding.value, Reference):
        return binding.value.key
    if not isinstance(binding, Reference):
        raise ValueError(f"'{name}': port 'entry' needs a blackboard key: {{key}} or a name")
    return binding.key


@standard
class SkipUnlessUpdated(_EntryUpdated):
    __doc__ = (_EntryUpdated.__doc__ or "") + "\n    Not updated: SKIPPED.\n"


@standard
class WaitValueUpdate(_EntryUpdated):
    __doc__ = (_EntryUpdated.__doc__ or "") + "\n    Not updated: RUNNING (it waits).\n"
    NOT_UPDATED = Status.RUNNING


class _QueueLoop(ControlDecorator):
    """Pop a value from ``queue`` into ``value`` and tick the child, once per value.

    - the child not running: pop the front of the queue into ``value``; queue empty -> the
      ``if_empty`` status (default SUCCESS) without ticking;
    - child SUCCESS -> RUNNING (the next value on the next tick); FAILURE -> FAILURE;
      RUNNING -> RUNNING;
    - a literal queue ("1;2;3") starts full each time the node starts; so does a {key} queue
      whose entry is text: it is parsed into a private copy at each start and the entry is left
      as it is (BT.CPP 4.10 LoopNode: "Accept string values", issue #1065); a {key} queue
      holding a list (BT.CPP's shared queue) is consumed where it is.
    """

    ITEM: ClassVar[Any] = str

    def __init__(self, name: str, child: Behaviour, bindings: Mapping[str, Binding] | None = None,
                 scope: str = "/") -> None:
        super().__init__(name, child, bindings, scope)
        self._queue: list[Any] | None = None  # the private copy (a literal or a text entry)
        self._child_running = False

    def start(self) -> None:
        self._child_running = False
        literal = self.ports.literal("queue")
        self._queue = None if literal is None else self._parse(literal)

    def run(self) -> TickGenerator:
        popped = False
        if not self._child_running:
            queue = self._current_queue()
            if queue:
                popped = True
                self.ports.set("value", queue.pop(0))
                if queue is not self._queue:  # a shared list entry: consumed where it is
                    _write(self.ports.binding("queue").key, queue)  # type: ignore[union-attr]
        if not popped and not self._child_running:
            return status_named(str(self.ports.get("if_empty")))
        outcome = yield from self.tick_child()
        self._child_running = outcome is Status.RUNNING
        if outcome in (Status.SUCCESS, Status.FAILURE):
            self.halt_child()
        return Status.FAILURE if outcome is Status.FAILURE else Status.RUNNING

    def _current_queue(self) -> list[Any]:
        if self._queue is not None:
            return self._queue
        key = self.ports.binding("queue").key  # type: ignore[union-attr]
        value = self.ports.read_key(key, port_name="queue")
        if isinstance(value, str):
            self._queue = self._parse(value)  # read once per start, as BT.CPP 4.10
            return self._queue
        if isinstance(value, list | tuple):
            return list(value)
        raise NodeFailure(f"port 'queue' reads a {type(value).__name__}: a list or "
                          "'a;b;c' text is needed")

    def _parse(self, text: str) -> list[Any]:
        return [_convert_item(self.ITEM, item) for item in _split(text)]


def _split(text: str) -> list[str]:
    return [part for part in text.split(";") if part.strip()]


def _convert_item(item_type: Any, text: str) -> Any:
    return convert_literal(Port("queue", Direction.INPUT, item_type), text)


def _write(key: str, value: Any) -> None:
    py_trees.blackboard.Blackboard.set(key, value)
    blackboard.mark_written(key)


def _queue_loop(tag: str, item: Any, item_name: str) -> type:
    ports = (input_port("queue", str, description="values to loop over: '1;2;3' or {key}"),
             input_port("if_empty", str, default="SUCCESS", choices=STATUS_NAMES,
                        description="status when the queue is empty"),
             output_port("value", item, description=f"the current {item_name}"))
    cls = type(tag, (_QueueLoop,), {"ITEM": item, "PORTS": ports, "__module__": __name__,
                                   "__doc__": f"Loop over a queue of {item_name}s (BT.CPP "
                                              f"{tag}).\n\n" + (_QueueLoop.__doc__ or "")})
    return standard(cls)


LoopInt = _queue_loop("LoopInt", int, "int")
LoopDouble = _queue_loop("LoopDouble", float, "double")
LoopString = _queue_loop("LoopString", str, "string")
LoopBool = _queue_loop("LoopBool", bool, "bool")


class SubTreeNode(ControlDecorator):
    """One instance of a ``<SubTree>``: passes its child's status through.

    Its name is the instance name; the subtree's nodes see the blackboard scope ``scope``.
    Not in the palette: the loader builds it for ``<SubTree ID=...>`` elements.
    """

    CATEGORY = "SubTree"

    def __init__(self, name: str, child: Behaviour, tree_id: str, scope: str) -> None:
        super().__init__(name, child, None, scope)
        self.tree_id = tree_id

    def run(self) -> TickGenerator:
        outcome = yield from self.tick_child()
        if outcome in (Status.SUCCESS, Status.FAILURE):
            self.halt_child()  # BT.CPP resets the subtree once it is done (IDLE again)
        return outcome

