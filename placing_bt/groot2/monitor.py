"""A runner observer that turns ticks into BT.CPP's status transitions, as they happen.

BT.CPP reports every change of a node's status: a control node becomes RUNNING when it is
entered, a node SUCCESS/FAILURE/RUNNING when its tick returns, and IDLE when a parent resets or
halts it. py_trees nodes only hold a status, so ``StatusMonitor`` rebuilds the changes from
what it sees: its visitor gets each node as the tick yields it (right after the node's tick);
at that moment the node's not-yet-entered ancestors were entered (RUNNING), and any node of the
surrounding subtree whose status became INVALID was reset (IDLE, children before parents, as
BT.CPP halts them); after a decorator's result its finished child goes IDLE (BT.CPP's
``DecoratorNode::executeTick``). What is left after the tick (a halt) is swept at its end.

Between those visits, the monitor's pre-tick hook (``attach()``) sees each child just before its
parent ticks it: resets that happened since (a Repeat resets its child and ticks it again in
the same tick) are reported then, and a control node's entry comes there, as in BT.CPP; the
optional ``gate`` (the server's breakpoints) is asked between the two.

The monitor never changes a node; ``listeners`` get ``(uid, previous, new, timestamp_us)``
with statuses as BT.CPP's codes (``protocol``) and the time on the robot's clock.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from placing_bt.groot2 import protocol
from placing_bt.groot2.layout import LayoutNode, TreeLayout
from py_trees_btcpp.nodes.control_base import add_pre_tick_hook, remove_pre_tick_hook

Listener = Callable[[int, int, int, int], None]
Gate = Callable[[Behaviour], "Status | None"]

_CODES = {Status.INVALID: protocol.IDLE, Status.RUNNING: protocol.RUNNING,
          Status.SUCCESS: protocol.SUCCESS, Status.FAILURE: protocol.FAILURE}
# BT.CPP's control nodes that do not set RUNNING when entered (their status comes with their
# result); every other control node and decorator does.
NOT_RUNNING_ON_ENTRY = frozenset({"Precondition", "Switch2", "Switch3", "Switch4", "Switch5",
                                  "Switch6", "SkipUnlessUpdated",
                                  "WaitValueUpdate"})
# ... and those that set it only when they tick their child (RunOnce, once it has run, answers
# without it): entered by their child's tick, not by their own.
RUNNING_WITH_CHILD = frozenset({"RunOnce"})


class _Visitor(py_trees.visitors.VisitorBase):
    def __init__(self, monitor: StatusMonitor) -> None:
        super().__init__(full=False)
        self.monitor = monitor

    def initialise(self) -> None:
        self.monitor.begin_tick()

    def run(self, behaviour: Behaviour) -> None:
        self.monitor.visited(behaviour)


class StatusMonitor:
    """Observes a runner (``runner.observe(monitor)``); ``clock`` is the robot (``time()``)."""

    def __init__(self, layout: TreeLayout, *, clock: Any) -> None:
        self.layout = layout
        self.clock = clock
        self.listeners: list[Listener] = []
        self.gate: Gate | None = None
        self.status = {node.uid: protocol.IDLE for node in layout.nodes}
        self.visitor = _Visitor(self)
        self.now_us = 0
        self._t0: float | None = None
        self._parents: dict[int, LayoutNode | None] = {}
        self._entered: dict[int, bool] = {}
        self._around: dict[int, tuple[LayoutNode, ...]] = {}
        self._all = _post_order(layout, layout.nodes[0])
        self._decorated = {node.uid: layout.node_of(node.behaviour.decorated).uid
                           for node in layout.nodes
                           if isinstance(node.behaviour, py_trees.decorators.Decorator)}
        for node in layout.nodes:
            parent = node.behaviour.parent
            self._parents[node.uid] = layout.node_of(parent) if parent is not None else None
            self._entered[node.uid] = (node.node_id not in NOT_RUNNING_ON_ENTRY
                                       and bool(node.behaviour.children))
        self._enters = {uid: entered and layout.by_uid[uid].node_id not in RUNNING_WITH_CHILD
                        for uid, entered in self._entered.items()}
        for node in layout.nodes:
            parent = self._parents[node.uid]
            # The parent is still inside its tick (its status is set when it returns).
            self._around[node.uid] = (_post_order(layout, parent)[:-1] if parent
                                      else self._all)

    def attach(self) -> None:
        """See every child before it is ticked (until ``detach()``)."""
        add_pre_tick_hook(self.pre_tick)

    def detach(self) -> None:
        remove_pre_tick_hook(self.pre_tick)

    def pre_tick(self, behaviour: Behaviour) -> Status | None:
        """Before ``behaviour``'s tick: resets so far, the gate, then a control node's entry."""
        node = self.layout.node_of(behaviour)
        if node is None:
            return None
        self._enter_ancestors(node)
        self._resets(self._around[node.uid])
        if self.gate is not None:
            replaced = self.gate(behaviour)
            if replaced is not None:
                return replaced
        # With pre/post conditions (wrapped tick) a skip may still come: the visit decides.
        if (self._enters[node.uid] and self.status[node.uid] == protocol.IDLE
                and "tick" not in vars(behaviour)):
            self._emit(node.uid, protocol.RUNNING)
        return None

    # --- the runner's observer protocol -----------------------------------------------------
    def __call__(self, tree: object, robot: object, tick: int) -> None:
        self.sweep()

    def begin_tick(self) -> None:
        now = float(self.clock.time())
        if self._t0 is None:
            self._t0 = now
        self.now_us = round((now - self._t0) * 1e6)

    def visited(self, behaviour: Behaviour) -> None:
        node = self.layout.node_of(behaviour)
        if node is None:
            return
        self._enter_ancestors(node)
        self._resets(self._around[node.uid])
        if getattr(behaviour, "skipped", False):
            return  # BT.CPP keeps a skipped node's status
        new = _CODES.get(behaviour.status, protocol.IDLE)
        if new == protocol.IDLE:
            return
        if self._enters[node.uid] and self.status[node.uid] == protocol.IDLE:
            self._emit(node.uid, protocol.RUNNING)
        self._emit(node.uid, new)
        child = self._decorated.get(node.uid)
        if child is not None and self.status[child] in (protocol.SUCCESS, protocol.FAILURE):
            # BT.CPP's DecoratorNode::executeTick resets a finished child after the tick.
            self._emit(child, protocol.IDLE)

    def sweep(self) -> None:
        """After a tick: resets the last visit did not see (a halt), and the root's own: BT.CPP
        resets a root that finished to IDLE (``Tree::tickRoot``)."""
        self._resets(self._all)
        root = self.layout.nodes[0].uid
        if self.status[root] in (protocol.SUCCESS, protocol.FAILURE):
            self._emit(root, protocol.IDLE)

    # --- transitions -------------------------------------------------------------------------
    def _enter_ancestors(self, node: LayoutNode) -> None:
        entering = []
        parent = self._parents[node.uid]
        while parent is not None and self.status[parent.uid] == protocol.IDLE:
            if self._entered[parent.uid]:
                entering.append(parent.uid)
            parent = self._parents[parent.uid]
        for uid in reversed(entering):
            self._emit(uid, protocol.RUNNING)

    def _resets(self, nodes: tuple[LayoutNode, ...]) -> None:
        status = self.status
        for node in nodes:
            if status[node.uid] != protocol.IDLE and node.behaviour.status is Status.INVALID:
                self._emit(node.uid, protocol.IDLE)

    def _emit(self, uid: int, new: int) -> None:
        previous = self.status[uid]
        if previous == new:
            return
        self.status[uid] = new
        for listener in self.listeners:
            listener(uid, previous, new, self.now_us)


def _post_order(layout: TreeLayout, top: LayoutNode) -> tuple[LayoutNode, ...]:
    """``top``'s subtree, children before parents (the order BT.CPP halts them in)."""
    out: list[LayoutNode] = []

    def walk(behaviour: Behaviour) -> None:
        for child in behaviour.children:
            walk(child)
        node = layout.node_of(behaviour)
        if node is not None:
            out.append(node)

    walk(top.behaviour)
    return tuple(out)
