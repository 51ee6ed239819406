"""Typed ports of tree nodes, as in BehaviorTree.CPP: declaration, literal conversion, binding.

A node class lists its ports in ``PORTS``. In a tree file an attribute named like a port is
either a literal (converted to the port's type when the file loads) or a blackboard reference
``{key}`` resolved in the enclosing (sub)tree's scope. The rules are in
docs/PORT_CONNECTION_RULES.md.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

_REFERENCE = re.compile(r"^\{([A-Za-z_][A-Za-z0-9_]*)\}$")


class Direction(StrEnum):
    INPUT = "input"
    OUTPUT = "output"
    INOUT = "inout"


class PortTypeError(ValueError):
    """A literal that cannot be converted to its port's type."""


@dataclass(frozen=True)
class Port:
    """One port of a node: name, direction, type, default and a one-line description.

    ``type`` is one of ``str``, ``float``, ``int``, ``bool``, ``list[float]`` (a literal like
    ``"0.5;-0.2"``), or ``"any"`` (blackboard values such as matrices; no literal allowed).
    ``choices`` restricts a ``str`` port to a set of values.
    """

    name: str
    direction: Direction
    type: Any
    default: Any = None
    description: str = ""
    choices: tuple[str, ...] = field(default_factory=tuple)

    @property
    def required(self) -> bool:
        return self.default is None and self.direction is not Direction.OUTPUT

    @property
    def type_name(self) -> str:
        return type_name(self.type)


def input_port(name: str, type: Any, default: Any = None, description: str = "",
               choices: tuple[str, ...] = ()) -> Port:
    return Port(name, Direction.INPUT, type, default, description, tuple(choices))


def output_port(name: str, type: Any = "any", description: str = "") -> Port:
    return Port(name, Direction.OUTPUT, type, None, description)


def type_name(port_type: Any) -> str:
    if port_type == list[float]:
        return "list[float]"
    if isinstance(port_type, str):
        return port_type
    return port_type.__name__


def reference_key(text: str) -> str | None:
    """``"{key}"`` -> ``"key"``; anything else -> None."""
    match = _REFERENCE.match(text.strip())
    return match.group(1) if match else None


def convert_literal(port: Port, text: str) -> Any:
    """Convert the literal ``text`` to ``port``'s type, or raise PortTypeError saying why."""
    value = _convert(port.type, text.strip())
    if port.choices and value not in port.choices:
        raise PortTypeError(f"{value!r} is not one of {', '.join(port.choices)}")
    return value


def _convert(port_type: Any, text: str) -> Any:
    if port_type is str:
        return text
    if port_type is bool:
        lowered = text.lower()
        if lowered in ("true", "1", "yes"):
            return True
        if lowered in ("false", "0", "no"):
            return False
        raise PortTypeError(f"{text!r} is not a bool (true/false)")
    if port_type is int:
        try:
            return int(text)
        except ValueError:
            raise PortTypeError(f"{text!r} is not an int") from None
    if port_type is float:
        return _finite_float(text)
    if port_type == list[float]:
        parts = [p for p in re.split(r"[;,\s]+", text) if p]
        if not parts:
            raise PortTypeError(f"{text!r} is not a list of numbers (e.g. '0.6;-0.1')")
        return [_finite_float(p) for p in parts]
    raise PortTypeError(f"ports of type {type_name(port_type)} take no literal, use {{key}}")


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise PortTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise PortTypeError(f"{text!r} is not a finite number")
    return value


def check_value(port: Port, value: Any) -> Any:
    """Check a value read from the blackboard against the port type; ints widen to float."""
    expected = port.type
    if expected == "any" or value is None:
        return value
    if expected is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if expected == list[float]:
        if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value):
            return [float(v) for v in value]
    elif isinstance(value, expected) and not (expected is int and isinstance(value, bool)):
        return value
    raise PortTypeError(
        f"port '{port.name}' expects {port.type_name}, got {type(value).__name__} {value!r}"
    )
