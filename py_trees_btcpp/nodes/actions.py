"""BehaviorTree.CPP's standard leaves (actions and conditions), plus our own ``Fail``.

Each docstring gives the rules. Ports follow BT.CPP v4 exactly, so a tree using these loads in
BT.CPP too; ``Fail reason=...`` is ours (a recovery that gives up says why).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import py_trees
from py_trees.common import Status

from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.base import Binding, Literal, PortedBehaviour, Reference, scoped_key
from py_trees_btcpp.nodes.control_base import standard
from py_trees_btcpp.ports import Port, at_least, input_port


class _StandardLeaf(PortedBehaviour):
    BUILTIN: ClassVar[bool] = True


@standard
class AlwaysSuccess(_StandardLeaf):
    """SUCCESS on every tick."""

    def step(self) -> Status:
        return Status.SUCCESS


@standard
class AlwaysFailure(_StandardLeaf):
    """FAILURE on every tick (reason: "AlwaysFailure"; use ``Fail reason=...`` to say why)."""

    def step(self) -> Status:
        return self.fail("AlwaysFailure")


@standard
class Fail(PortedBehaviour):
    """FAILURE on every tick, with ``reason`` as the failure reason (ours, not BT.CPP's: a
    recovery that gives up says why instead of hiding the cause behind "AlwaysFailure")."""

    PORTS = (input_port("reason", str, "Fail", "the failure reason to report"),)

    def step(self) -> Status:
        return self.fail(self.get("reason"))


@standard
class Sleep(_StandardLeaf):
    """RUNNING until ``msec`` ms of robot time have passed since it started, then SUCCESS
    (msec = 0: SUCCESS at once)."""

    PORTS = (input_port("msec", int, description="how long, in ms of robot time",
                        range=at_least(0, "ms")),)
    _until: float = 0.0

    def __init__(self, name: str, bindings: Mapping[str, Binding] | None = None,
                 scope: str = "/") -> None:
        super().__init__(name, bindings, scope)
        literal = self.ports.literal("msec")
        if literal is not None and literal < 0:
            raise ValueError(f"port 'msec' must be >= 0 (an unsigned duration), got {literal}")

    def start(self) -> None:
        msec = int(self.get("msec"))
        if msec < 0:
            raise ValueError(f"msec must be >= 0 (unsigned), got {msec}")
        self._until = self.require_robot().time() + msec / 1000.0 if msec else 0.0

    def step(self) -> Status:
        if self._until == 0.0:
            return Status.SUCCESS
        return Status.SUCCESS if self.require_robot().time() >= self._until else Status.RUNNING


def target_key(node: PortedBehaviour, port_name: str) -> str:
    """The key a key-name port names: a literal name (resolved by the loader in the node's
    scope), or ``{entry}``, whose *value* is the name (BT.CPP's getInput of a string)."""
    binding = node.binding(port_name)
    if isinstance(binding, Literal):
        value = binding.value
        return value.key if isinstance(value, Reference) else scoped_key(node.scope, str(value))
    return scoped_key(node.scope, str(node.ports.read_key(binding.key, port_name=port_name)))


@standard
class SetBlackboard(_StandardLeaf):
    """Write ``value`` to the entry named by ``output_key``, then SUCCESS (BT.CPP semantics).

    - ``output_key="name"`` writes the entry ``name`` of the node's scope;
      ``output_key="{k}"`` writes the entry whose *name* is the value of ``k``;
    - ``value="{other}"`` copies that entry; a literal is stored as text, unless the loader
      found the nodes that read the key and typed it for them (``type_value_as``);
    - copying an entry that does not exist -> FAILURE.
    """

    PORTS = (
        input_port("value", str, description="literal, or {key} to copy"),
        input_port("output_key", str, description="name of the entry to write"),
    )
    # The loader keeps this port's literal as text (it is typed by its readers, not here).
    RAW_LITERAL_PORTS: ClassVar[frozenset[str]] = frozenset({"value"})
    # A literal here is a blackboard entry's name: the loader resolves it in the node's scope.
    KEY_NAME_PORTS: ClassVar[frozenset[str]] = frozenset({"output_key"})
    value_type: str = "str"

    def __init__(self, name: str, bindings: Mapping[str, Binding] | None = None,
                 scope: str = "/") -> None:
        if "output_key" not in (bindings or {}):
            raise ValueError("SetBlackboard needs output_key (the name of the entry to write)")
        super().__init__(name, bindings, scope)

    def type_value_as(self, port: Port, value: Any) -> None:
        """Store the literal as ``value`` (already converted for the reader's ``port``)."""
        if isinstance(self.binding("value"), Literal):
            self.ports.bind_literal("value", value)
        self.value_type = port.type_name

    def step(self) -> Status:
        binding = self.binding("value")
        if isinstance(binding, Literal):
            value = binding.value
        else:
            value = self.ports.read_key(binding.key, port_name="value")  # copied untyped
        key = target_key(self, "output_key")
        py_trees.blackboard.Blackboard.set(key, blackboard.validate(key, value))
        blackboard.mark_written(key)
        return Status.SUCCESS


@standard
class UnsetBlackboard(_StandardLeaf):
    """Remove the entry named ``key`` (a name, like SetBlackboard's output_key); SUCCESS, also
    when it did not exist."""

    PORTS = (input_port("key", str, description="name of the entry to remove"),)
    KEY_NAME_PORTS: ClassVar[frozenset[str]] = frozenset({"key"})

    def step(self) -> Status:
        blackboard.unset(target_key(self, "key"))
        return Status.SUCCESS


@standard
class Script(_StandardLeaf):
    """Run the script ``code`` (parsed at load); SUCCESS. A run-time error (a missing entry, a
    type mismatch) -> FAILURE with the script and column in the reason."""

    PORTS = (input_port("code", "script", description="the script to run"),)
    SCRIPT_PORTS: ClassVar[frozenset[str]] = frozenset({"code"})

    def step(self) -> Status:
        self.get("code").execute()
        return Status.SUCCESS


@standard
class ScriptCondition(_StandardLeaf):
    """SUCCESS if the script ``code`` is true, else FAILURE (reason: the script)."""

    PORTS = (input_port("code", "script", description="the condition (a script)"),)
    SCRIPT_PORTS: ClassVar[frozenset[str]] = frozenset({"code"})
    CATEGORY = "Condition"

    def step(self) -> Status:
        script = self.get("code")
        if script.condition():
            return Status.SUCCESS
        return self.fail(f"'{script.text}' is false")


@standard
class WasEntryUpdated(_StandardLeaf):
    """SUCCESS if ``entry`` was written since this node last looked, else FAILURE."""

    PORTS = (input_port("entry", "any", description="the blackboard entry to watch"),)
    KEY_NAME_PORTS: ClassVar[frozenset[str]] = frozenset({"entry"})
    CATEGORY = "Condition"

    def __init__(self, name: str, bindings: Mapping[str, Binding] | None = None,
                 scope: str = "/") -> None:
        super().__init__(name, bindings, scope)
        binding = self.binding("entry")
        if isinstance(binding, Literal) and isinstance(binding.value, Reference):
            self._key = binding.value.key
        elif isinstance(binding, Reference):
            self._key = binding.key
        else:
            raise ValueError("port 'entry' needs a blackboard key: {key} or a name")
        self._seen = 0

    def step(self) -> Status:
        current = blackboard.sequence_id(self._key)
        previous, self._seen = self._seen, current
        if current != 0 and current != previous:
            return Status.SUCCESS
        return self.fail(f"{{{blackboard.leaf_name(self._key)}}} was not updated")
