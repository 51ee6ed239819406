"""Behaviour-level injections, patched into the target nodes: ``force_status``, ``delay``,
``raise``, ``ik_no_solution``. They register themselves on import."""

from __future__ import annotations

from collections.abc import Generator, Iterator, Mapping
from dataclasses import replace
from typing import Any, Protocol

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from placing_bt.faults.errors import InjectedFault
from placing_bt.faults.registry import REQUIRED, STATUSES, Injection, Param, register_injection
from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.base import PortedBehaviour, node_path
from py_trees_btcpp.nodes.control import ControlDecorator


class _Armed(Protocol):
    """One behaviour fault armed on one node (the injector's): its ticks left, its label."""

    remaining: int | None
    needs_reset: bool

    @property
    def label(self) -> str: ...

    @property
    def done(self) -> bool: ...

    def spend(self) -> None: ...


class _NodeProbe(Protocol):
    """The injector's wrapper of one node: what a behaviour fault may use of it."""

    node: Behaviour
    path: str
    forced: set[str]

    def real_tick(self) -> Iterator[Behaviour]: ...

    def halt_quietly(self) -> None: ...


class BehaviourFault:
    """Decides what a node's tick does while the fault is armed on it."""

    def tick(self, probe: _NodeProbe, armed: _Armed) -> Generator[Behaviour, None, None]:
        raise NotImplementedError
        yield  # pragma: no cover - makes this a generator


class ForceStatus(BehaviourFault):
    """Report ``status`` without running the node (BT.CPP's substitution by a TestNode)."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.status = Status[params["status"]]

    def tick(self, probe: _NodeProbe, armed: _Armed) -> Generator[Behaviour, None, None]:
        node = probe.node
        armed.spend()
        if self.status is Status.RUNNING:
            if node.status is not Status.RUNNING:
                armed.needs_reset = True  # never initialised: it must start when the fault ends
            node.status = Status.RUNNING
        else:
            if node.status is Status.RUNNING:
                probe.halt_quietly()  # it stops what it commanded, as a halted node does
            if self.status is Status.FAILURE:
                blackboard.record_failure(f"{probe.path}: injected fault: forced FAILURE "
                                          f"({armed.label})")
            node.status = self.status
        probe.forced.add(node.status.name)
        yield node


class Delay(BehaviourFault):
    """The node runs as usual, but its SUCCESS/FAILURE is reported ``ticks`` ticks late."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self._held: dict[int, Status] = {}

    def tick(self, probe: _NodeProbe, armed: _Armed) -> Generator[Behaviour, None, None]:
        node = probe.node
        held = self._held.get(id(node))
        if held is None:
            for each in probe.real_tick():
                if each is node and node.status in (Status.SUCCESS, Status.FAILURE):
                    self._held[id(node)] = node.status
                    node.status = Status.RUNNING  # the parent sees it still running
                yield each
            return
        armed.spend()
        if armed.done:
            node.status = held
            self._held.pop(id(node))
            armed.remaining = 0
        yield node


class Raise(BehaviourFault):
    """An exception inside the node's own code: ``step`` of a leaf, ``run`` of a decorator."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.message = params["message"]

    def tick(self, probe: _NodeProbe, armed: _Armed) -> Generator[Behaviour, None, None]:
        armed.spend()
        node = probe.node
        name = "run" if isinstance(node, ControlDecorator) else "step"
        message = f"{self.message} ({armed.label})"

        def raising(*_args: Any) -> Any:
            raise InjectedFault(message)

        def raising_run() -> Generator[Behaviour, None, Status]:
            raise InjectedFault(message)
            yield  # pragma: no cover

        setattr(node, name, raising_run if name == "run" else raising)
        try:
            yield from probe.real_tick()
        finally:
            delattr(node, name)  # the class's method again


def _raise_check(node: Behaviour) -> str:
    if isinstance(node, (PortedBehaviour, ControlDecorator)):
        return ""
    return (f"'raise' needs a node that runs code of its own (a leaf or a decorator); "
            f"'{node_path(node)}' is a {type(node).__name__}")


class IKNoSolution(BehaviourFault):
    """SolveReorientationIK's solver finds nothing: every seed is reported as not converged.

    The node solves for real; while the fault is armed, its ``solve_filters`` seam turns the
    result into "no seed converged" (the solver and the node's code are left alone).
    """

    def __init__(self, params: Mapping[str, Any]) -> None:
        pass

    def tick(self, probe: _NodeProbe, armed: _Armed) -> Generator[Behaviour, None, None]:
        armed.spend()
        node = probe.node
        label = armed.label

        def no_solution(result: Any, q_current: Any) -> Any:
            return _no_solution(result, q_current, label)

        node.solve_filters = (*type(node).solve_filters, no_solution)
        try:
            yield from probe.real_tick()
        finally:
            del node.solve_filters  # the class's (empty) filters again


def _no_solution(result: Any, q_current: Any, label: str) -> Any:
    """The IK result as if no seed had converged (the candidates' errors stay real)."""
    import numpy as np

    candidates = [replace(c, converged=False) for c in result.candidates]
    return replace(result, success=False, q=np.asarray(q_current, dtype=float).copy(),
                   seed_name="", fallback_used=False, candidates=candidates,
                   reason=f"no IK solution: none of {len(candidates)} seeds converged "
                          f"(injected fault: {label})")


def _ik_check(node: Behaviour) -> str:
    if isinstance(getattr(type(node), "solve_filters", None), tuple):
        return ""
    return (f"'ik_no_solution' applies to SolveReorientationIK nodes; '{node_path(node)}' is a "
            f"{type(node).__name__}")


register_injection(Injection(
    "force_status", "behaviour", "the node reports a status without running",
    (Param("status", "str", REQUIRED, "SUCCESS, FAILURE or RUNNING", choices=STATUSES),),
    ForceStatus, default_ticks=1, on_nodes=True))
register_injection(Injection(
    "delay", "behaviour", "the node's result is reported `ticks` ticks late",
    (), Delay, default_ticks=None, on_nodes=True))
register_injection(Injection(
    "raise", "behaviour", "an exception inside the node's own code",
    (Param("message", "str", "injected fault", "the exception's message"),),
    Raise, node_check=_raise_check, default_ticks=1, on_nodes=True))
register_injection(Injection(
    "ik_no_solution", "actuator", "SolveReorientationIK finds no solution from any seed",
    (), IKNoSolution, node_check=_ik_check, default_ticks=None, on_nodes=True))


