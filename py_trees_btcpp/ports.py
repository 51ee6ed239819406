"""Typed ports of tree nodes, as in BehaviorTree.CPP: declaration, literal conversion, binding.

A node class lists its ports in ``PORTS``. In a tree file an attribute named like a port is
either a literal (converted to the port's type when the file loads) or a blackboard reference
``{key}`` resolved in the enclosing (sub)tree's scope. The rules are in
docs/PORT_CONNECTION_RULES.md.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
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
    range: Range | None = None
    check: Callable[[Any], str | None] | None = None  # a problem with the value, or None

    @property
    def required(self) -> bool:
        return self.default is None and self.direction is not Direction.OUTPUT

    @property
    def type_name(self) -> str:
        return type_name(self.type)


def input_port(name: str, type: Any, default: Any = None, description: str = "",
               choices: tuple[str, ...] = (), *, range: Range | None = None,
               check: Callable[[Any], str | None] | None = None) -> Port:
    return Port(name, Direction.INPUT, type, default, description, tuple(choices),
                range=range, check=check)


@dataclass(frozen=True)
class Range:
    """The allowed values of a numeric port: ``low``..``high`` in ``unit``.

    ``low_open``/``high_open`` exclude the bound itself (a speed must be > 0, not >= 0).
    ``None`` means unbounded on that side; every value must be finite anyway.
    """

    low: float | None = None
    high: float | None = None
    unit: str = ""
    low_open: bool = False
    high_open: bool = False

    def __str__(self) -> str:
        left = "-inf" if self.low is None else _number(self.low)
        right = "inf" if self.high is None else _number(self.high)
        brackets = ("(" if self.low_open or self.low is None else "[",
                    ")" if self.high_open or self.high is None else "]")
        unit = f" {self.unit}" if self.unit else ""
        return f"{brackets[0]}{left}, {right}{brackets[1]}{unit}"

    def problem(self, value: float) -> str | None:
        """Why ``value`` is outside the range, or None. An integer too large for a float
        (``1`` and 400 zeros) is outside every range; the message gives its size, not its
        digits."""
        if isinstance(value, int) and abs(value) > 2**63:
            digits = int(abs(value).bit_length() * math.log10(2)) + 1
            return f"an integer of about {digits} digits is outside the allowed range {self}"
        below = self.low is not None and (value < self.low or (self.low_open
                                                                and value == self.low))
        above = self.high is not None and (value > self.high or (self.high_open
                                                                  and value == self.high))
        if not math.isfinite(value) or below or above:
            return f"{_number(value)} is outside the allowed range {self}"
        return None


def _number(value: float) -> str:
    """Integers in full (a seed's 4294967295, not 4.29497e+09), other values short."""
    if math.isfinite(value) and float(value).is_integer() and abs(value) < 1e15:
        return str(int(value))
    return f"{value:g}"


def positive(unit: str, high: float | None = None) -> Range:
    """> 0 (and <= ``high``): durations, speeds, tolerances."""
    return Range(0.0, high, unit, low_open=True)


def at_least(low: float, unit: str = "", high: float | None = None) -> Range:
    return Range(low, high, unit)


SEED_RANGE = Range(0, 2**32 - 1, "")  # numpy's seed space: a negative seed is refused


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
    check_allowed(port, value)
    return value


def check_allowed(port: Port, value: Any) -> None:
    """Raise PortTypeError when a typed ``value`` is outside the port's range or check."""
    if port.range is not None:
        values = value if isinstance(value, list) else [value]
        for each in values:
            if isinstance(each, (int, float)) and not isinstance(each, bool):
                problem = port.range.problem(each)
                if problem:
                    raise PortTypeError(problem)
    if port.check is not None and value is not None:
        problem = port.check(value)
        if problem:
            raise PortTypeError(problem)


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
        check_allowed(port, float(value))
        return float(value)
    if expected is int and isinstance(value, float) and value.is_integer():
        # a script's arithmetic gives doubles, as in BT.CPP (4 / 2 == 2.0); the range still holds
        check_allowed(port, int(value))
        return int(value)
    if expected == list[float]:
        if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value):
            check_allowed(port, [float(v) for v in value])
            return [float(v) for v in value]
    elif isinstance(value, expected) and not (expected is int and isinstance(value, bool)):
        check_allowed(port, value)
        return value
    raise PortTypeError(
        f"port '{port.name}' expects {port.type_name}, got {type(value).__name__} {value!r}"
    )
