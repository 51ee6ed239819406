"""The registry of injection kinds: ``Param`` (a typed parameter), ``Injection`` (a kind a plan may
name), ``register_injection`` and ``injections()``."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from py_trees.behaviour import Behaviour

STATUSES = ("SUCCESS", "FAILURE", "RUNNING")


REQUIRED = object()


@dataclass(frozen=True)
class Param:
    """One parameter of an injection: kind is int, float, str, bool or vector3."""

    name: str
    kind: str
    default: Any = REQUIRED
    description: str = ""
    choices: tuple[str, ...] = ()
    minimum: float | None = None
    maximum: float | None = None  # for a vector3: of its length (a physical range)
    unit: str = ""

    def convert(self, value: Any) -> Any:
        """The TOML value as this parameter's type; raise ValueError saying why not."""
        checker = {"int": _as_int, "float": _as_float, "str": as_str, "bool": _as_bool,
                   "vector3": _as_vector3}[self.kind]
        converted = checker(value)
        if self.choices and converted not in self.choices:
            raise ValueError(f"must be one of {', '.join(self.choices)}")
        unit = f" {self.unit}" if self.unit else ""
        if self.kind == "vector3":
            if self.maximum is not None and math.hypot(*converted) > self.maximum:
                raise ValueError(f"{list(converted)} is longer than the allowed "
                                 f"{self.maximum:g}{unit}")
            return converted
        if self.minimum is not None and converted < self.minimum:
            raise ValueError(f"must be >= {self.minimum:g}{unit}")
        if self.maximum is not None and converted > self.maximum:
            raise ValueError(f"must be <= {self.maximum:g}{unit}")
        return converted


def _as_int(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"expected an integer, got {value!r}")
    return value


def _as_float(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"expected a finite number, got {value!r}")
    return float(value)


def as_str(value: Any) -> str:
    if not isinstance(value, str):
        raise ValueError(f"expected a string, got {value!r}")
    return value


def _as_bool(value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"expected true or false, got {value!r}")
    return value


def _as_vector3(value: Any) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise ValueError(f"expected three numbers [x, y, z], got {value!r}")
    x, y, z = (_as_float(v) for v in value)
    return x, y, z


class WorldFault(Protocol):
    """A sensor-, actuator- or world-level fault: started once, stopped when it ends.

    ``target``: for "sensor" and "actuator" faults the ``FaultyRobot`` proxy the nodes talk
    to (any backend); for "world" faults the backend's own robot object (a simulator).
    """

    def start(self, target: Any) -> None: ...

    def stop(self, target: Any) -> None: ...


@dataclass(frozen=True)
class Injection:
    """A kind of fault a plan may name with ``inject = "<name>"``.

    ``build(params)`` returns a ``BehaviourFault`` (level "behaviour": patched into the target
    nodes) or a ``WorldFault`` (levels "sensor", "actuator": started on the robot proxy;
    "world": started on the backend's world).
    ``node_check(node)`` returns why a behaviour fault cannot apply to a node, or "".
    """

    name: str
    level: str
    summary: str
    params: tuple[Param, ...]
    build: Callable[[Mapping[str, Any]], Any]
    node_check: Callable[[Behaviour], str] | None = None
    default_ticks: int | None = None  # duration when the plan gives none (None = to the end)
    on_nodes: bool = False  # patched into the target nodes (else started on the world)


_INJECTIONS: dict[str, Injection] = {}
_BACKENDS_ADDED = False


def register_injection(injection: Injection) -> Injection:
    """Add an injection kind (a backend's come from its ``injections()``)."""
    _INJECTIONS[injection.name] = injection
    return injection


def injections() -> dict[str, Injection]:
    """Every injection kind: the core's (behaviour, sensor, actuator: ``placing_bt.faults``
    registers them on import) and each installed robot backend's (loaded on first use)."""
    global _BACKENDS_ADDED
    if not _BACKENDS_ADDED:
        _BACKENDS_ADDED = True
        from placing_bt import backends

        for injection in backends.all_injections():
            _INJECTIONS.setdefault(injection.name, injection)
    return _INJECTIONS
