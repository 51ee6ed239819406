"""When the Groot2 monitor watches a node before its tick, and what it would miss without.

The monitor's pre-tick hook is on only while a breakpoint, a hook after the tick or a node
that ticks a child again within one tick (Repeat, RetryUntilSuccessful) needs it; without it
a visit reports the resets since the last call, then the ancestors entered, then the node's
result. tests/test_groot2.py and tests/test_btlog.py prove both ways against BT.CPP (the
"loops" case with the hook, every other case without it).
"""

from __future__ import annotations

from pathlib import Path

import py_trees
import pytest
from btcpp_oracle import Case
from groot2_harness import Ours

from placing_bt.groot2 import monitor as monitor_module
from placing_bt.groot2 import protocol
from py_trees_btcpp.nodes import control_base
from py_trees_btcpp.nodes.composites import Sequence
from py_trees_btcpp.nodes.decorators import Repeat, RetryUntilSuccessful

SEQUENCE = Case("sequence", "<Sequence><A/><B/><C/></Sequence>",
                {"A": "S", "B": "R,S", "C": "S"}, 3)
LOOP = Case("loop", '<Sequence><Repeat num_cycles="3"><A/></Repeat><B/></Sequence>',
            {"A": "R,S,R,S,R,S", "B": "S"}, 6)


def _hooked(monitor: monitor_module.StatusMonitor) -> tuple[bool, bool]:
    """Whether the monitor's pre-tick and post-tick hooks are in the engine's hooks."""
    return (monitor.pre_tick in control_base._pre_tick,
            monitor.post_tick in control_base._post_tick)


def _transitions(case: Case, folder: Path) -> list[tuple[str, int, int]]:
    folder.mkdir()
    ours = Ours(case, port=None, folder=folder)
    names = {node.uid: node.behaviour.name for node in ours.layout.nodes}
    seen: list[tuple[str, int, int]] = []
    ours.monitor.listeners.append(lambda uid, old, new, _us: seen.append((names[uid], old, new)))
    try:
        for _ in range(case.ticks):
            ours.tick()
    finally:
        ours.close()
    return seen


def test_the_pre_tick_hook_is_on_only_while_something_needs_it(tmp_path: Path) -> None:
    ours = Ours(SEQUENCE, port=None, folder=tmp_path)
    monitor = ours.monitor
    try:
        assert _hooked(monitor) == (False, False)
        monitor.gate = lambda _node: None  # a breakpoint was set
        assert _hooked(monitor) == (True, False)
        monitor.gate = None
        assert _hooked(monitor) == (False, False)
        monitor.hold_after_tick(True)  # a hook after the tick was set
        assert _hooked(monitor) == (True, True)
        monitor.hold_after_tick(False)
        assert _hooked(monitor) == (False, False)
        monitor.hold_after_tick(True)
    finally:
        ours.close()
    assert _hooked(monitor) == (False, False)  # detach() takes both away


def test_a_tree_that_ticks_a_child_again_keeps_the_hook_on(tmp_path: Path) -> None:
    ours = Ours(LOOP, port=None, folder=tmp_path)
    try:
        assert _hooked(ours.monitor) == (True, False)
        ours.monitor.gate = lambda _node: None
        ours.monitor.gate = None
        assert _hooked(ours.monitor) == (True, False)
    finally:
        ours.close()
    assert _hooked(ours.monitor) == (False, False)


def test_which_nodes_tick_a_child_again() -> None:
    leaf = py_trees.behaviours.Success(name="leaf")
    assert not monitor_module._ticks_child_again(leaf)
    assert not monitor_module._ticks_child_again(Sequence("s", [py_trees.behaviours.Success()]))
    assert Repeat.TICKS_CHILD_AGAIN and RetryUntilSuccessful.TICKS_CHILD_AGAIN
    # A control node that does not say (py_trees' own Sequence) is taken to tick again.
    foreign = py_trees.composites.Sequence("f", memory=False,
                                           children=[py_trees.behaviours.Success()])
    assert monitor_module._ticks_child_again(foreign)


def test_without_the_hook_a_repeat_would_hide_its_childs_reset(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    watched = _transitions(LOOP, tmp_path / "watched")
    # Repeat resets A after each SUCCESS and ticks it again in the same tick: BT.CPP shows A
    # SUCCESS -> IDLE -> RUNNING there, which only a look before A's tick can see.
    assert ("A", protocol.SUCCESS, protocol.IDLE) in watched
    assert ("A", protocol.SUCCESS, protocol.RUNNING) not in watched
    monkeypatch.setattr(monitor_module, "_ticks_child_again", lambda _node: False)
    blind = _transitions(LOOP, tmp_path / "blind")
    assert ("A", protocol.SUCCESS, protocol.RUNNING) in blind
    assert blind != watched
