"""What every standard BehaviorTree.CPP node here shares: registration, SKIPPED, the wake-up
signal, the robot clock, and the two bases ``ControlDecorator`` and ``ControlComposite``.

- py_trees has no SKIPPED status: a node that is skipped keeps (or returns to) INVALID, BT.CPP's
  IDLE, and sets ``node.skipped``; parents read a child's result with ``tick_node`` (a Status, or
  ``SKIPPED``), as BT.CPP's parents see the SKIPPED that ``executeTick`` returns.
- BT.CPP's loops (Repeat, RetryUntilSuccessful, the async Sequence/Fallback) return RUNNING and
  *emit a wake-up* after a child that finished within one tick; ``tick_once`` (BT.CPP's
  ``Tree::tickOnce``) ticks the root again at once while that signal is set and the root runs, so
  a whole instantaneous loop completes within one control period, as in BT.CPP.
- Rules shared by every node: a node that *originates* a FAILURE writes a reason ("path: why")
  with ``blackboard.record_failure``; one that passes its child's FAILURE on does not. Ports are
  read when the node starts (leaves IDLE), like BT.CPP. Everything timed reads the robot's clock
  (``robot.time()``, from ``tree.setup(robot=...)``), never the wall clock.
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterable, Mapping
from typing import Any, ClassVar, TypeVar

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.base import Binding, BoundPorts, Clock, NodeFailure, node_path
from py_trees_btcpp.nodes.lazy import LazyBehaviour
from py_trees_btcpp.ports import Port
from py_trees_btcpp.registry import register

# Every standard node, by BT.CPP tag. The loader always offers these, whatever palette it gets.
CONTROL_NODES: dict[str, type] = {}

NodeType = TypeVar("NodeType", bound=type)
MAX_WAKE_UPS = 10_000  # re-ticks within one tick_once: a loop that never ends must not hang


class _Skipped:
    """BT.CPP's SKIPPED: the node did not run (neither a success nor a failure to its parent)."""

    name = value = "SKIPPED"

    def __repr__(self) -> str:
        return "SKIPPED"


SKIPPED = _Skipped()
Outcome = Status | _Skipped
TickGenerator = Generator[Behaviour, None, Outcome]


def standard(cls: NodeType) -> NodeType:
    """Register a standard node in CONTROL_NODES and in the global palette."""
    register(cls, into=CONTROL_NODES)
    register(cls)
    return cls


# --- SKIPPED and the wake-up signal --------------------------------------------------------
PreTickHook = Callable[[Behaviour], "Status | None"]
# Both replaced whole, never changed in place: another thread (the Groot2 server) may add or
# remove one while a tick iterates them.
_pre_tick: tuple[PreTickHook, ...] = ()
_post_tick: tuple[PreTickHook, ...] = ()


def add_pre_tick_hook(hook: PreTickHook) -> None:
    """Call ``hook(node)`` before a node is ticked, the root included, once its
    pre-conditions let it tick (BT.CPP's ``setPreTickFunction``, for every node: the Groot2
    monitor and its breakpoints); SUCCESS or FAILURE from it stands for the node's tick, which
    then does not happen."""
    global _pre_tick
    _pre_tick = (*_pre_tick, hook)


def remove_pre_tick_hook(hook: PreTickHook) -> None:
    global _pre_tick
    _pre_tick = tuple(other for other in _pre_tick if other != hook)


def add_post_tick_hook(hook: PreTickHook) -> None:
    """Call ``hook(node)`` after each tick of a node, its post-conditions done, before its
    status is set (BT.CPP's ``setPostTickFunction``: Groot2's hooks after the tick); SUCCESS
    or FAILURE from it becomes the node's result."""
    global _post_tick
    _post_tick = (*_post_tick, hook)


def remove_post_tick_hook(hook: PreTickHook) -> None:
    global _post_tick
    _post_tick = tuple(other for other in _post_tick if other != hook)


def run_pre_tick_hooks(node: Behaviour) -> Status | None:
    """Call the pre-tick hooks on ``node``: SUCCESS or FAILURE from one of them stands for the
    node's tick. As in BT.CPP's ``executeTick`` they come after the node's pre-conditions: a
    node with ``_skipIf``... calls this itself once those let it tick (``prepost``)."""
    for hook in _pre_tick:
        replaced = hook(node)
        if replaced is Status.SUCCESS or replaced is Status.FAILURE:
            return replaced
    return None


def tick_node(node: Behaviour) -> TickGenerator:
    """Tick ``node`` (a child, or the root); its result: a Status, or SKIPPED."""
    node.skipped = False  # type: ignore[attr-defined]
    replaced = (run_pre_tick_hooks(node) if _pre_tick and "conditions" not in vars(node)
                else None)
    steps = node.tick() if replaced is None else _stand_in(node, replaced)
    if _post_tick:
        steps = _then_post_tick_hooks(node, steps)
    yield from steps
    return SKIPPED if getattr(node, "skipped", False) else node.status


def _stand_in(node: Behaviour, outcome: Status) -> Generator[Behaviour, None, None]:
    """A pre-tick hook's result instead of the node's tick."""
    set_outcome(node, outcome)
    yield node


def _then_post_tick_hooks(node: Behaviour, steps: Generator[Behaviour, None, None]
                          ) -> Generator[Behaviour, None, None]:
    """``steps`` (the node's tick), holding back the node's own yield until the post-tick
    hooks have run: as in BT.CPP, a node's status is set only after them."""
    held = False
    for step in steps:
        if step is node:
            held = True
        else:
            yield step
    for hook in _post_tick:
        replaced = hook(node)
        if replaced is Status.SUCCESS or replaced is Status.FAILURE:
            set_outcome(node, replaced)
            held = True
            break
    if held:
        yield node


def outcome_of(node: Behaviour) -> Outcome:
    """The last result of ``node`` (after a tick): a Status, or SKIPPED."""
    return SKIPPED if getattr(node, "skipped", False) else node.status


def set_outcome(node: Behaviour, outcome: Outcome) -> None:
    """Record ``outcome`` as the node's status (SKIPPED: INVALID and ``node.skipped``)."""
    node.skipped = outcome is SKIPPED  # type: ignore[attr-defined]
    node.status = Status.INVALID if outcome is SKIPPED else outcome  # type: ignore[assignment]


_wake_up = [False]


def emit_wake_up() -> None:
    """Ask ``tick_once`` to tick the root again within this period (BT.CPP emitWakeUpSignal)."""
    _wake_up[0] = True


def take_wake_up() -> bool:
    woken, _wake_up[0] = _wake_up[0], False
    return woken


def tick_once(root: Behaviour,
              visit: Callable[[Behaviour], None] | None = None) -> list[Behaviour]:
    """One tick of the tree as BT.CPP's ``tickOnce``: tick, then again while woken and RUNNING.

    Returns the nodes the ticks yielded (the runner notes their phases). ``visit`` sees each
    node as it is yielded, with the status it just returned: a composite resets its finished
    children to IDLE within the same tick (as BT.CPP does), so afterwards it is gone.
    """
    take_wake_up()
    ticked: list[Behaviour] = []
    for _ in range(MAX_WAKE_UPS):
        for node in tick_node(root):  # the root too gets the pre-tick hooks, as in BT.CPP
            ticked.append(node)
            if visit is not None:
                visit(node)
        if root.status is not Status.RUNNING or not take_wake_up():
            break
    return ticked


def halt(node: Behaviour) -> None:
    """BT.CPP's haltChild: halt a RUNNING node, and leave it IDLE (INVALID) in every case."""
    if node.status is not Status.INVALID:
        node.stop(Status.INVALID)
    node.skipped = False  # type: ignore[attr-defined]


def halt_all(nodes: Iterable[Behaviour]) -> None:
    for node in nodes:
        halt(node)


def describe(error: Exception) -> str:
    return f"raised {type(error).__name__}: {error}"


def check_at_least(ports: BoundPorts, name: str, minimum: int, meaning: str) -> None:
    """Refuse an out-of-range literal when the node is built (the loader reports file:line)."""
    value = ports.literal(name)
    if value is not None and value < minimum:
        raise ValueError(f"port '{name}' must be >= {minimum} ({meaning}), got {value}")


class _Standard:
    """Ports, path, the robot clock and failure reasons, shared by decorators and composites."""

    PORTS: ClassVar[tuple[Port, ...]] = ()
    BUILTIN: ClassVar[bool] = True
    # True for a node that may reset a child and tick it again within one tick of its own
    # (Repeat, RetryUntilSuccessful): an observer then has to see that child before each of
    # its ticks to report the reset in between (``add_pre_tick_hook``). A node with children
    # that does not declare it is taken to do so.
    TICKS_CHILD_AGAIN: ClassVar[bool] = False
    robot: Clock | None
    name: str
    feedback_message: str

    @property
    def path(self) -> str:
        return node_path(self)  # type: ignore[arg-type]

    def fail(self, why: str) -> Status:
        self.feedback_message = why
        blackboard.record_failure(f"{self.path}: {why}")
        return Status.FAILURE

    def now(self) -> float:
        if self.robot is None:
            raise NodeFailure("no robot clock: call tree.setup(robot=...) before ticking")
        return float(self.robot.time())

    def setup(self, **kwargs: Any) -> None:
        self.robot = kwargs.get("robot", self.robot)

    def update(self) -> Status:
        # Unused: tick() decides (py_trees requires the method).
        return self.status  # type: ignore[attr-defined,no-any-return]

    def start(self) -> None:
        """Called when the node leaves IDLE (read ports, latch times)."""

    def run(self) -> TickGenerator:
        raise NotImplementedError

    def reset(self) -> None:
        """Forget the node's progress (on halt, and wherever BT.CPP resets it)."""

    def guarded_run(self) -> TickGenerator:
        # A standard node never lets an exception escape the tree: it becomes FAILURE + reason.
        try:
            if self.status is not Status.RUNNING:  # type: ignore[attr-defined]
                self.feedback_message = ""
                self.start()
            return (yield from self.run())
        except NodeFailure as failure:
            return self.fail(str(failure))
        except Exception as error:  # noqa: BLE001
            return self.fail(describe(error))


# --- decorators -------------------------------------------------------------------------------
class ControlDecorator(_Standard, py_trees.decorators.Decorator, LazyBehaviour):
    """Base of our decorators.

    Subclasses implement ``start()`` (on leaving IDLE: read ports, latch times) and ``run()``,
    a generator that may tick the child (``yield from self.tick_child()``) and returns the
    decorator's outcome. On SUCCESS / FAILURE a RUNNING child is halted.
    """

    CATEGORY: ClassVar[str] = "Decorator"

    def __init__(self, name: str, child: Behaviour, bindings: Mapping[str, Binding] | None = None,
                 scope: str = "/") -> None:
        super().__init__(name=name, child=child)
        self.scope = scope
        self.robot = None
        self.ports = BoundPorts(f"'{name}'", self.PORTS, bindings, scope)

    def tick(self) -> Generator[Behaviour, None, None]:
        outcome = yield from self.guarded_run()
        if outcome is not Status.RUNNING and outcome is not SKIPPED:
            self.stop(outcome)  # halts a RUNNING child (py_trees Decorator.stop)
        set_outcome(self, outcome)
        yield self

    def terminate(self, new_status: Status) -> None:
        if new_status is Status.INVALID:
            self.reset()

    def tick_child(self) -> TickGenerator:
        return (yield from tick_node(self.decorated))

    def halt_child(self) -> None:
        halt(self.decorated)


# --- composites -------------------------------------------------------------------------------
class ControlComposite(_Standard, py_trees.composites.Composite, LazyBehaviour):
    """Base of our composites: ``run()`` ticks children with ``tick_child`` and decides.

    Halting the composite halts its RUNNING children and calls ``reset()``.
    """

    CATEGORY: ClassVar[str] = "Control"
    MIN_CHILDREN: ClassVar[int] = 1
    MAX_CHILDREN: ClassVar[int | None] = None

    def __init__(self, name: str, children: Iterable[Behaviour] | None = None,
                 bindings: Mapping[str, Binding] | None = None, scope: str = "/") -> None:
        super().__init__(name=name)
        for child in children or ():
            self.adopt(child)  # not add_child: its return value would draw the child's uuid
        self.scope = scope
        self.robot = None
        count = len(self.children)
        if count < self.MIN_CHILDREN or (self.MAX_CHILDREN is not None
                                         and count > self.MAX_CHILDREN):
            raise ValueError(f"{type(self).__name__} takes {self.children_rule()} children, "
                             f"found {count}")
        self.ports = BoundPorts(f"'{name}'", self.PORTS, bindings, scope)

    @classmethod
    def children_rule(cls) -> str:
        if cls.MAX_CHILDREN is None:
            return f"at least {cls.MIN_CHILDREN}"
        if cls.MAX_CHILDREN == cls.MIN_CHILDREN:
            return f"exactly {cls.MIN_CHILDREN}"
        return f"{cls.MIN_CHILDREN} to {cls.MAX_CHILDREN}"

    def tick(self) -> Generator[Behaviour, None, None]:
        outcome = yield from self.guarded_run()
        set_outcome(self, outcome)
        yield self

    def stop(self, new_status: Status = Status.INVALID) -> None:
        if new_status is Status.INVALID:
            halt_all(self.children)
            self.reset()
        self.terminate(new_status)
        self.current_child = None
        self.status = new_status

    def tick_child(self, index: int) -> TickGenerator:
        self.current_child = self.children[index]
        return (yield from tick_node(self.children[index]))

    def halt_child(self, index: int) -> None:
        halt(self.children[index])

    def reset_children(self) -> None:
        halt_all(self.children)

    # py_trees Composite API that BT.CPP composites never use
    def adopt(self, child: Behaviour) -> None:
        child.parent = self
        self.children.append(child)

    def add_child(self, child: Behaviour) -> Any:
        self.adopt(child)
        return child.id
