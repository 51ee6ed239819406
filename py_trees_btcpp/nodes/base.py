"""PortedBehaviour: the base of every tree node with ports, and the lifecycle rules they share.

Lifecycle (py_trees'): ``initialise`` on leaving IDLE, ``update`` each tick, ``terminate`` on
SUCCESS, FAILURE or halt. Subclasses implement ``start()``, ``step() -> Status`` and, where a
halt must stop hardware, ``halt()``. The base class turns every exception into FAILURE with a
reason ("node/path: why") written to ``/failure_reason``: no exception escapes the tree.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import py_trees
from py_trees.common import Access, Status

from py_trees_btcpp import blackboard
from py_trees_btcpp.diagnostics import describe_exception
from py_trees_btcpp.nodes.lazy import LazyBehaviour
from py_trees_btcpp.ports import Direction, Port, check_value, reference_key


class Clock(Protocol):
    """What the standard nodes need of the object given as ``setup(robot=...)``."""

    def time(self) -> float:
        """Seconds on the robot's clock."""


@dataclass(frozen=True)
class Literal:
    value: Any


@dataclass(frozen=True)
class Reference:
    key: str  # absolute blackboard key, e.g. "/place_1/method"


Binding = Literal | Reference


class NodeFailure(Exception):
    """Raised inside a node to end its tick with FAILURE and the given reason."""


def node_path(node: py_trees.behaviour.Behaviour) -> str:
    """Names from the root to ``node`` joined by "/": how errors and logs name a node."""
    names = []
    current: py_trees.behaviour.Behaviour | None = node
    while current is not None:
        names.append(current.name)
        current = current.parent
    return "/".join(reversed(names))


def scoped_key(scope: str, key: str) -> str:
    """The absolute blackboard key of ``key`` in the subtree ``scope`` ("/" is the root)."""
    return f"{scope.rstrip('/')}/{key}"


class BoundPorts:
    """The port values of one node: literals, or blackboard keys read and written on demand.

    Unbound inputs take their default (a literal, or a "{key}" of the node's scope); unbound
    outputs write the same-named key of the node's scope (docs/PORT_CONNECTION_RULES.md).
    """

    def __init__(self, owner: str, ports: Iterable[Port],
                 bindings: Mapping[str, Binding] | None, scope: str) -> None:
        self._ports = {port.name: port for port in ports}
        self._bindings: dict[str, Binding] = dict(bindings or {})
        # A blackboard client only for a node that uses keys: most control nodes have none,
        # and a client per node was a third of loading a big tree.
        self._client: py_trees.blackboard.Client | None = None
        for port in self._ports.values():
            if port.name not in self._bindings:
                self._bindings[port.name] = _default_binding(owner, port, scope)
            binding = self._bindings[port.name]
            if isinstance(binding, Reference):
                if self._client is None:
                    self._client = py_trees.blackboard.Client(name=f"{scope}:{owner}")
                access = Access.READ if port.direction is Direction.INPUT else Access.WRITE
                self._client.register_key(binding.key, access=access)

    def binding(self, name: str) -> Binding:
        return self._bindings[name]

    def bind_literal(self, name: str, value: Any) -> None:
        self._bindings[name] = Literal(value)

    def literal(self, name: str) -> Any | None:
        """The literal value of port ``name``; None when it is bound to a key."""
        binding = self._bindings[name]
        return binding.value if isinstance(binding, Literal) else None

    def read_key(self, key: str, *, port_name: str) -> Any:
        try:
            return self._client.get(key)
        except KeyError:
            raise NodeFailure(f"port '{port_name}' reads {{{blackboard.leaf_name(key)}}} "
                              "but no node has written it") from None

    def get(self, name: str) -> Any:
        """The value of input port ``name``: its literal, or the blackboard key it names."""
        binding = self._bindings[name]
        if isinstance(binding, Literal):
            return binding.value
        return check_value(self._ports[name], self.read_key(binding.key, port_name=name))

    def set(self, name: str, value: Any) -> None:
        """Write output port ``name`` (checked against the blackboard schema)."""
        binding = self._bindings[name]
        if isinstance(binding, Reference):
            self._client.set(binding.key, blackboard.validate(binding.key, value))
            blackboard.mark_written(binding.key)


def _default_binding(owner: str, port: Port, scope: str) -> Binding:
    if port.direction is Direction.OUTPUT:
        return Reference(scoped_key(scope, port.name))
    default_key = reference_key(port.default) if isinstance(port.default, str) else None
    if default_key is not None:  # a default like "{R_gripper_placing}"
        return Reference(scoped_key(scope, default_key))
    if port.default is None:
        raise ValueError(f"{owner}: required port '{port.name}' is not set")
    return Literal(port.default)


class PortedBehaviour(LazyBehaviour):
    """A py_trees behaviour whose inputs and outputs are typed ports bound by the tree file."""

    PORTS: ClassVar[tuple[Port, ...]] = ()
    CATEGORY: ClassVar[str] = "Action"  # Action | Condition (for the Groot palette)

    def __init__(self, name: str, bindings: Mapping[str, Binding] | None = None,
                 scope: str = "/") -> None:
        super().__init__(name=name)
        self.scope = scope
        # The object given as setup(robot=...): a Clock for the standard nodes, the robot
        # interface of its backend for the nodes of a skill.
        self.robot: Any = None
        self.ports = BoundPorts(f"{type(self).__name__} '{name}'", self.PORTS, bindings, scope)
        self._pending_failure: str | None = None

    @classmethod
    def port(cls, name: str) -> Port:
        for port in cls.PORTS:
            if port.name == name:
                return port
        raise KeyError(f"{cls.__name__} has no port '{name}'")

    # --- ports ---------------------------------------------------------------------------
    def get(self, name: str) -> Any:
        """The value of input port ``name``: its literal, or the blackboard key it names."""
        return self.ports.get(name)

    def set(self, name: str, value: Any) -> None:
        """Write output port ``name`` (checked against the blackboard schema)."""
        self.ports.set(name, value)

    def binding(self, name: str) -> Binding:
        return self.ports.binding(name)

    # --- paths and failures --------------------------------------------------------------
    @property
    def path(self) -> str:
        return node_path(self)

    def fail(self, why: str) -> Status:
        reason = f"{self.path}: {why}"
        self.feedback_message = why
        blackboard.record_failure(reason)
        return Status.FAILURE

    # --- py_trees lifecycle --------------------------------------------------------------
    def setup(self, **kwargs: Any) -> None:
        self.robot = kwargs.get("robot", self.robot)

    def initialise(self) -> None:
        self._pending_failure = None
        self.feedback_message = ""
        try:
            self.start()
        except NodeFailure as failure:
            self._pending_failure = str(failure)
        except Exception as error:  # noqa: BLE001 - a node never lets an exception escape
            self._pending_failure = _describe(error)

    def update(self) -> Status:
        if self._pending_failure is not None:
            return self.fail(self._pending_failure)
        try:
            return self.step()
        except NodeFailure as failure:
            return self._failed_mid_action(str(failure))
        except Exception as error:  # noqa: BLE001
            return self._failed_mid_action(_describe(error))

    def _failed_mid_action(self, why: str) -> Status:
        """A node that fails by raising may have been moving: stop what it commanded."""
        try:
            self.halt()
        except Exception as error:  # noqa: BLE001
            why += f" (and halting raised {_describe(error)})"
        return self.fail(why)

    def terminate(self, new_status: Status) -> None:
        if new_status is Status.INVALID and self.status is Status.RUNNING:
            try:
                self.halt()
            except Exception as error:  # noqa: BLE001
                blackboard.record_failure(f"{self.path}: halt raised {_describe(error)}")

    # --- what subclasses implement -------------------------------------------------------
    def start(self) -> None:
        """Called when the node leaves IDLE (read ports, latch the start time)."""

    def step(self) -> Status:
        raise NotImplementedError

    def halt(self) -> None:
        """Called when the node is halted while RUNNING: stop what it commanded."""

    def require_robot(self) -> Any:
        if self.robot is None:
            raise NodeFailure("no robot: call tree.setup(robot=...) before ticking")
        return self.robot


def _describe(error: Exception) -> str:
    return f"raised {describe_exception(error)}"
