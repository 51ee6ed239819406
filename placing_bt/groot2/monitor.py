"""A runner observer that turns ticks into BT.CPP's status transitions, as they happen.

BT.CPP reports every change of a node's status: a control node becomes RUNNING when it is
entered, a node SUCCESS/FAILURE/RUNNING when its tick returns, and IDLE when a parent resets or
halts it. py_trees nodes only hold a status, so ``StatusMonitor`` rebuilds the changes from
what it sees: its visitor gets each node as the tick yields it (right after the node's tick);
at that moment the node's not-yet-entered ancestors were entered (RUNNING), and any node of the
surrounding subtree whose status became INVALID was reset (IDLE, children before parents, as
BT.CPP halts them); after a decorator's result its finished child goes IDLE (BT.CPP's
``DecoratorNode::executeTick``). What is left after the tick (a halt) is swept at its end.

Between those visits, the monitor's pre-tick hook sees each node (the root too) just before it
is ticked, once its pre-conditions let it tick: resets that happened since are reported then,
and a control node's entry comes there, as in BT.CPP; the optional ``gate`` (the server's
breakpoints) is asked between the two. ``post_tick`` (a post-tick hook while the server holds
hooks after the tick, ``hold_after_tick``) sees a node after its tick, before its result is
visited, and asks ``after_gate``.

The pre-tick hook is on only while something needs it: a breakpoint or a hook after the tick,
or a node that resets a child and ticks it again within one tick (Repeat, RetryUntilSuccessful:
``TICKS_CHILD_AGAIN``), whose reset no visit would see. Without it a visit reports, in this
order, what was reset since the last call (anywhere: the control code that ran in between
halted only nodes outside the ancestors it entered, whose subtrees were IDLE), the ancestors
entered, then the node's result: the order the hook gives, with about half the calls.

The resets are found among the few nodes not reported IDLE (``_live``; with the hook, within a
range of the tree's post order), and a visit looks for them only when it reports something:
the monitor's cost grows with the nodes not reported IDLE, not with the tree.

The monitor never changes a node; ``listeners`` get ``(uid, previous, new, timestamp_us)``
with statuses as BT.CPP's codes (``protocol``) and the time on the robot's clock.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right, insort
from collections.abc import Callable
from typing import Any

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from placing_bt.groot2 import protocol
from placing_bt.groot2.layout import LayoutNode, TreeLayout
from py_trees_btcpp.nodes.control_base import (
    add_post_tick_hook,
    add_pre_tick_hook,
    remove_post_tick_hook,
    remove_pre_tick_hook,
)

Listener = Callable[[int, int, int, int], None]
Gate = Callable[[Behaviour], "Status | None"]

_DONE = (protocol.SUCCESS, protocol.FAILURE)
_NO_NODES: frozenset[int] = frozenset()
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
        self.run = monitor.visited  # type: ignore[method-assign]  # one call less per node

    def run(self, behaviour: Behaviour) -> None:
        self.monitor.visited(behaviour)


class StatusMonitor:
    """Observes a runner (``runner.observe(monitor)``); ``clock`` is the robot (``time()``)."""

    def __init__(self, layout: TreeLayout, *, clock: Any) -> None:
        self.layout = layout
        self.clock = clock
        self.listeners: list[Listener] = []
        self.after_gate: Gate | None = None  # the server's hooks after a node's tick
        self.status = {node.uid: protocol.IDLE for node in layout.nodes}
        self.visitor = _Visitor(self)
        self.now_us = 0  # the robot's clock at the last transition or the end of a tick
        self._t0: float | None = None
        self._stamp_due = True  # the clock is read at a tick's first transition
        self._root = layout.nodes[0].uid
        # The tree children before parents (the order BT.CPP halts them in): a node's subtree
        # is a range of it, so a scope to check for resets is two indices.
        self._post = _post_order(layout, layout.nodes[0])
        index = {node.uid: position for position, node in enumerate(self._post)}
        first = _first_indices(layout, self._post)
        self._all = (0, len(self._post) - 1)
        self._parent: dict[int, int | None] = {}
        self._entered: dict[int, bool] = {}
        for node in layout.nodes:
            parent = layout.node_of(node.behaviour.parent) if node.behaviour.parent else None
            self._parent[node.uid] = parent.uid if parent is not None else None
            self._entered[node.uid] = (node.node_id not in NOT_RUNNING_ON_ENTRY
                                       and bool(node.behaviour.children))
        self._inside = {uid: (first[uid], position - 1) for uid, position in index.items()}
        self._index = index
        self._post_behaviours = [node.behaviour for node in self._post]
        self._post_uids = [node.uid for node in self._post]
        # What the tick path needs of a node, found by one look-up: id(behaviour) -> (uid,
        # parent uid, scope around it, scope inside it, enters RUNNING when ticked, the
        # decorated child's uid, its ancestors' post-order indices). Around: the parent is
        # still inside its tick (its status is set when it returns), so its subtree without
        # it; the ancestors are all inside their ticks when it is visited, never reset.
        self._facts: dict[int, tuple[int, int | None, tuple[int, int], tuple[int, int], bool,
                                     int | None, frozenset[int]]] = {}
        for node in layout.nodes:
            parent_uid = self._parent[node.uid]
            around = ((first[parent_uid], index[parent_uid] - 1) if parent_uid is not None
                      else self._all)
            child = (layout.node_of(node.behaviour.decorated)
                     if isinstance(node.behaviour, py_trees.decorators.Decorator) else None)
            enters = self._entered[node.uid] and node.node_id not in RUNNING_WITH_CHILD
            self._facts[id(node.behaviour)] = (node.uid, parent_uid, around,
                                               self._inside[node.uid], enters,
                                               child.uid if child is not None else None,
                                               self._ancestor_indices(node.uid))
        # The post-order indices of the nodes whose reported status is not IDLE, sorted: a
        # scope's share of them is found by bisection.
        self._live: list[int] = []
        self._ticking: set[int] = set()  # pre-ticked, not yet visited
        self._substituted: set[int] = set()  # a hook stood for their tick (until visited)
        self._gate: Gate | None = None
        self._after_tick = False  # the post-tick hook is on
        self._attached = False
        self._hooked = False  # the pre-tick hook is on
        self._scan_wide = False  # the next pre-tick looks for resets outside its scope too
        self._ticks_child_again = any(_ticks_child_again(node.behaviour)
                                      for node in layout.nodes)

    def _ancestor_indices(self, uid: int) -> frozenset[int]:
        ancestors = []
        parent = self._parent[uid]
        while parent is not None:
            ancestors.append(self._index[parent])
            parent = self._parent[parent]
        return frozenset(ancestors)

    def metered(self, meter: Callable[[Callable[..., Any]], Callable[..., Any]]) -> None:
        """Pass every call the tick thread makes into the monitor (the pre-tick and post-tick
        hooks, the visitor, the after-tick sweep; the listeners run inside them) through
        ``meter``, a wrapper such as the bench's clock. Call before ``attach()``."""
        self.pre_tick = meter(self.pre_tick)  # type: ignore[method-assign]
        self.post_tick = meter(self.post_tick)  # type: ignore[method-assign]
        self.sweep = meter(self.sweep)  # type: ignore[method-assign]
        self.visitor.run = meter(self.visitor.run)  # type: ignore[method-assign]

    def attach(self) -> None:
        """Watch the ticks (until ``detach()``): before each node's tick too while needed."""
        self._attached = True
        self._sync_pre_tick()

    def detach(self) -> None:
        self._attached = False
        self._sync_pre_tick()
        self.hold_after_tick(False)

    @property
    def gate(self) -> Gate | None:
        """Asked before a node's tick (the server's breakpoints): a status stands for it."""
        return self._gate

    @gate.setter
    def gate(self, gate: Gate | None) -> None:
        self._gate = gate
        self._sync_pre_tick()

    def hold_after_tick(self, hold: bool) -> None:
        """See every node after its tick too (``post_tick``, which asks ``after_gate``)."""
        if hold and not self._after_tick:
            add_post_tick_hook(self.post_tick)
        elif not hold and self._after_tick:
            remove_post_tick_hook(self.post_tick)
        self._after_tick = hold
        self._sync_pre_tick()

    def _sync_pre_tick(self) -> None:
        wanted = self._attached and (self._ticks_child_again or self._gate is not None
                                     or self._after_tick)
        if wanted and not self._hooked:
            self._scan_wide = True
            add_pre_tick_hook(self.pre_tick)
        elif not wanted and self._hooked:
            remove_pre_tick_hook(self.pre_tick)
        self._hooked = wanted

    def pre_tick(self, behaviour: Behaviour) -> Status | None:
        """Before ``behaviour``'s tick: resets so far, the gate, then a control node's entry."""
        facts = self._facts.get(id(behaviour))
        if facts is None:
            return None
        uid, parent, around, _inside, enters, _child, ancestors = facts
        status = self.status
        if parent is not None:  # the root's resets were swept after the last tick
            if self._live:
                if self._scan_wide:  # the first look since the hook came on mid-tick: the
                    self._scan_wide = False  # visits before it may have left resets anywhere
                    self._resets_outside(ancestors)
                else:
                    self._resets(around)
            if status[parent] == protocol.IDLE:
                self._enter_ancestors(uid)
        gate = self._gate
        if gate is not None:
            replaced = gate(behaviour)
            if replaced is not None:
                self._substituted.add(uid)  # not ticked: it does not enter RUNNING
                return replaced
        # The pre-conditions (_skipIf...) came first: this node is ticked now.
        if enters and status[uid] == protocol.IDLE:
            self._emit(uid, protocol.RUNNING)
        self._ticking.add(uid)
        return None

    def post_tick(self, behaviour: Behaviour) -> Status | None:
        """After ``behaviour``'s tick, before its result is visited (a post-tick hook, which
        the server adds while it holds hooks after the tick): the resets inside it so far, as
        BT.CPP has made them by then, then the after gate."""
        gate = self.after_gate
        facts = self._facts.get(id(behaviour))
        if gate is None or facts is None:
            return None
        self._resets(facts[3])
        return gate(behaviour)

    # --- the runner's observer protocol -----------------------------------------------------
    def __call__(self, tree: object, robot: object, tick: int) -> None:
        self.sweep()

    def visited(self, behaviour: Behaviour) -> None:
        facts = self._facts.get(id(behaviour))
        if facts is None:
            return
        uid, parent, _around, inside, enters, child, ancestors = facts
        status = self.status
        ticking = self._ticking
        pre_ticked = uid in ticking
        if pre_ticked:
            ticking.discard(uid)
        substituted = uid in self._substituted
        if substituted:
            self._substituted.discard(uid)
        skipped = getattr(behaviour, "skipped", False)  # BT.CPP keeps a skipped node's status
        new = protocol.IDLE if skipped else _CODES.get(behaviour.status, protocol.IDLE)
        entering = parent is not None and status[parent] == protocol.IDLE
        if not (entering or (new != protocol.IDLE and new != status[uid])
                or (child is not None and status[child] in _DONE)):
            # Nothing to report: the resets since the last call wait for the next report.
            # None of them is ticked again before that without a pre-tick to see it.
            return
        if self._live:
            if pre_ticked:  # since its pre-tick only its own tick ran: its resets are inside
                self._resets(inside)
            else:  # no pre-tick (not needed, or a hook stood for the tick)
                self._resets_outside(ancestors)
        if entering:
            self._enter_ancestors(uid)
        if new == protocol.IDLE:
            return
        if not substituted and enters and status[uid] == protocol.IDLE:
            self._emit(uid, protocol.RUNNING)
        self._emit(uid, new)
        if child is not None and status[child] in _DONE:
            # BT.CPP's DecoratorNode::executeTick resets a finished child after the tick.
            self._emit(child, protocol.IDLE)

    def sweep(self) -> None:
        """After a tick: resets the last visit did not see (a halt), and the root's own: BT.CPP
        resets a root that finished to IDLE (``Tree::tickRoot``)."""
        if self._ticking:
            self._ticking.clear()
        if self._live:
            self._resets_outside(_NO_NODES)
        if self.status[self._root] in _DONE:
            self._emit(self._root, protocol.IDLE)
        self._stamp()  # for the server, between ticks
        self._stamp_due = True  # the robot's clock moves on before the next tick

    def _stamp(self) -> None:
        now = float(self.clock.time())
        if self._t0 is None:
            self._t0 = now
        self.now_us = round((now - self._t0) * 1e6)
        self._stamp_due = False

    # --- transitions -------------------------------------------------------------------------
    def _enter_ancestors(self, uid: int) -> None:
        entering = []
        parent = self._parent[uid]
        while parent is not None and self.status[parent] == protocol.IDLE:
            if self._entered[parent]:
                entering.append(parent)
            parent = self._parent[parent]
        for ancestor in reversed(entering):
            self._emit(ancestor, protocol.RUNNING)

    def _resets(self, scope: tuple[int, int]) -> None:
        """Report IDLE for the nodes of ``scope`` (a range of the post order) that were reset:
        only the few not reported IDLE need a look."""
        low, high = scope
        live = self._live
        start, stop = bisect_left(live, low), bisect_right(live, high)
        if start >= stop:
            return
        behaviours, invalid = self._post_behaviours, Status.INVALID
        found = [index for index in live[start:stop] if behaviours[index].status is invalid]
        for index in found:  # in post order: children before parents
            self._emit(self._post_uids[index], protocol.IDLE)

    def _resets_outside(self, ancestors: frozenset[int]) -> None:
        """Report IDLE for the reset nodes anywhere but on ``ancestors`` (the nodes inside
        their ticks, whose status py_trees sets only when they return)."""
        behaviours, invalid = self._post_behaviours, Status.INVALID
        found = [index for index in self._live
                 if behaviours[index].status is invalid and index not in ancestors]
        for index in found:  # in post order: children before parents
            self._emit(self._post_uids[index], protocol.IDLE)

    def _emit(self, uid: int, new: int) -> None:
        previous = self.status[uid]
        if previous == new:
            return
        self.status[uid] = new
        if new == protocol.IDLE:
            live = self._live
            del live[bisect_left(live, self._index[uid])]
        elif previous == protocol.IDLE:
            insort(self._live, self._index[uid])
        if self._stamp_due:
            self._stamp()
        for listener in self.listeners:
            listener(uid, previous, new, self.now_us)


def _ticks_child_again(behaviour: Behaviour) -> bool:
    """Whether ``behaviour`` may reset a child and tick it again in one tick: as its class
    declares (``TICKS_CHILD_AGAIN``), and a node with children that declares nothing may."""
    if not behaviour.children:
        return False
    return bool(getattr(type(behaviour), "TICKS_CHILD_AGAIN", True))


def _first_indices(layout: TreeLayout, post: tuple[LayoutNode, ...]) -> dict[int, int]:
    """For each uid, the post-order index of the first node of its subtree (its first
    child's first, as a node's children come right before it)."""
    first: dict[int, int] = {}
    for index, node in enumerate(post):
        children = node.behaviour.children
        child = layout.node_of(children[0]) if children else None
        first[node.uid] = first[child.uid] if child is not None else index
    return first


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
