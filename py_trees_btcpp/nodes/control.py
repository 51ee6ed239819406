"""BehaviorTree.CPP's 42 standard nodes, gathered from the modules that define them.

- ``control_base``: registration (``CONTROL_NODES``), SKIPPED, the wake-up signal and
  ``tick_once``, the bases ``ControlDecorator`` / ``ControlComposite``;
- ``composites``: Sequence, Fallback and their reactive / async / memory variants, IfThenElse,
  WhileDoElse, Switch2-6, Parallel, ParallelAll, TryCatch;
- ``decorators``: Timeout, Delay, Repeat, RetryUntilSuccessful, Inverter, ForceSuccess,
  ForceFailure, KeepRunningUntilFailure, RunOnce, Precondition, SkipUnlessUpdated,
  WaitValueUpdate, LoopInt/Double/String/Bool, and SubTreeNode (what ``<SubTree>`` builds);
- ``actions``: AlwaysSuccess, AlwaysFailure, Sleep, SetBlackboard, UnsetBlackboard, Script,
  ScriptCondition, WasEntryUpdated, and our ``Fail reason=``;
- ``prepost``: the pre/post-condition attributes (``_skipIf`` ... ``_post``) of any node.

Everything timed reads the robot's clock, never the wall clock, so a run under a simulator
faster than real time is deterministic (BT.CPP issue #781). The semantics of each node are in
its docstring and in docs/trees.md, proven against BT.CPP by tests/test_btcpp_conformance.py.
"""

from py_trees_btcpp.nodes.actions import (
    AlwaysFailure,
    AlwaysSuccess,
    Fail,
    Script,
    ScriptCondition,
    SetBlackboard,
    Sleep,
    UnsetBlackboard,
    WasEntryUpdated,
)
from py_trees_btcpp.nodes.base import Clock
from py_trees_btcpp.nodes.composites import (
    AsyncFallback,
    AsyncSequence,
    Fallback,
    IfThenElse,
    Parallel,
    ParallelAll,
    ReactiveFallback,
    ReactiveSequence,
    Sequence,
    SequenceWithMemory,
    Switch2,
    Switch3,
    Switch4,
    Switch5,
    Switch6,
    TryCatch,
    WhileDoElse,
)
from py_trees_btcpp.nodes.control_base import (
    CONTROL_NODES,
    SKIPPED,
    ControlComposite,
    ControlDecorator,
    TickGenerator,
    emit_wake_up,
    outcome_of,
    tick_node,
    tick_once,
)
from py_trees_btcpp.nodes.decorators import (
    Delay,
    ForceFailure,
    ForceSuccess,
    Inverter,
    KeepRunningUntilFailure,
    LoopBool,
    LoopDouble,
    LoopInt,
    LoopString,
    Precondition,
    Repeat,
    RetryUntilSuccessful,
    RunOnce,
    SkipUnlessUpdated,
    SubTreeNode,
    Timeout,
    WaitValueUpdate,
)

# SubTree is BT.CPP's 42nd: the loader builds SubTreeNode for it.
BTCPP_BUILTINS: tuple[str, ...] = tuple(sorted(
    [*(tag for tag, cls in CONTROL_NODES.items() if getattr(cls, "BUILTIN", False)), "SubTree"]))

__all__ = [
    "BTCPP_BUILTINS", "CONTROL_NODES", "SKIPPED", "AlwaysFailure", "AlwaysSuccess",
    "AsyncFallback", "AsyncSequence", "Clock", "ControlComposite", "ControlDecorator", "Delay",
    "Fail", "Fallback", "ForceFailure", "ForceSuccess", "IfThenElse", "Inverter",
    "KeepRunningUntilFailure", "LoopBool", "LoopDouble", "LoopInt", "LoopString", "Parallel",
    "ParallelAll", "Precondition", "ReactiveFallback", "ReactiveSequence", "Repeat",
    "RetryUntilSuccessful", "RunOnce", "Script", "ScriptCondition", "Sequence",
    "SequenceWithMemory", "SetBlackboard", "SkipUnlessUpdated", "Sleep", "SubTreeNode",
    "Switch2", "Switch3", "Switch4", "Switch5", "Switch6", "TickGenerator", "Timeout",
    "TryCatch", "UnsetBlackboard", "WaitValueUpdate", "WasEntryUpdated", "WhileDoElse",
    "emit_wake_up", "outcome_of", "tick_node", "tick_once",
]
