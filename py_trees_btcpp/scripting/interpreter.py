"""Evaluate a parsed script on an environment (the blackboard as a node's scope sees it).

Values are Python ``bool``, ``int``, ``float`` and ``str``; nothing else can be made by a
script. The rules are BehaviorTree.CPP 4.10's (include/behaviortree_cpp/scripting/operators.hpp):

- numbers are booleans, integers and doubles; arithmetic (``+ - * /``, prefix ``-``) and the
  bitwise operators (``& | ^ ~``, on whole numbers) compute in doubles, as BT.CPP does, so
  ``1 + 1`` is ``2.0``; an integer beyond 2**53 that would lose precision as a double is an
  error; a string is never a number in arithmetic (``'12' + 1`` is an error), ``+`` of two
  strings joins them;
- ``..`` joins two strings, or a string and a number (an integer as its digits, a double as
  C's ``%f``: ``'n=' .. 3`` is ``'n=3'``, ``'x=' .. 2.5`` is ``'x=2.500000'``);
- comparisons chain (``3 < 2 < 1`` is false); numbers compare as doubles, ``==`` and ``!=``
  within float epsilon (``0.1 + 0.2 == 0.3``); strings compare as text; a string and a number
  by the string's number ("true" and "false" are 1 and 0, enum names their values);
- ``&&`` and ``||`` take numbers cast to bool (``to_bool``: a double is true when non-zero, an
  integer must be 0 or 1, BT.CPP's "Implicit casting to bool is not allowed"), and both sides
  are evaluated, as in BT.CPP; ``!`` takes any number (non-zero is true);
- ``:=`` creates or overwrites an entry, ``=`` and the compound operators need the entry to
  exist; an entry keeps the type of its first write (a string entry takes strings, a number
  entry strings that spell numbers, as doubles, an integer entry whole numbers, a boolean
  entry numbers, since 4.10's ``true`` is the double 1.0);
- values stay within ``value_bounds`` (64-bit integers, strings of ``MAX_STRING_CHARS``).

A failure is a ``ScriptRuntimeError`` naming the offset; the node running the script turns it
into a FAILURE with a reason. Left-deep chains are evaluated in a loop, not by recursion.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any, Protocol

from py_trees_btcpp import value_bounds
from py_trees_btcpp.scripting.syntax import (
    Assignment,
    Binary,
    Comparison,
    Constant,
    Expression,
    Program,
    Ternary,
    Unary,
    Variable,
)

Value = bool | int | float | str
Number = bool | int | float

FLOAT_EPSILON = 2.0 ** -23  # C++'s std::numeric_limits<float>::epsilon(), BT.CPP's IsSame
MAX_EXACT_INTEGER = 2 ** 53 - 1  # the largest integer BT.CPP converts to a double
_NUMBER_TEXT = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


class ScriptRuntimeError(RuntimeError):
    def __init__(self, message: str, offset: int = 0) -> None:
        super().__init__(message)
        self.offset = offset


class Environment(Protocol):
    enums: Mapping[str, int]

    def exists(self, name: str) -> bool: ...

    def read(self, name: str) -> Any: ...

    def write(self, name: str, value: Value) -> None: ...


def run(program: Program, env: Environment) -> Value:
    """Run every statement; the value of the last one."""
    value: Value = False
    for statement in program.statements:
        value = evaluate(statement, env)
    return value


def truth(value: Any) -> bool:
    """A ternary's condition: a number is true when non-zero; "true"/"false" strings too."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int | float):
        return value != 0
    if isinstance(value, str):
        lowered = value.strip().lower()
        if lowered in ("true", "1"):
            return True
        if lowered in ("false", "0"):
            return False
    raise ScriptRuntimeError(f"{value!r} is not a boolean")


def to_bool(value: Any, offset: int = 0) -> bool:
    """A value as BT.CPP casts it to bool (a ScriptCondition's or a pre-condition's result, an
    operand of ``&&``/``||``): a double is true when non-zero, an integer must be 0 or 1, a
    string is not a boolean."""
    if isinstance(value, bool):
        return value
    if isinstance(value, float):
        return value != 0.0
    if isinstance(value, int):
        if value not in (0, 1):
            raise ScriptRuntimeError(f"{value} is not a boolean: Implicit casting to bool is not "
                                     "allowed (only the integers 0 and 1 are booleans)", offset)
        return value == 1
    if isinstance(value, str):
        raise ScriptRuntimeError(f"{_show(value)}: a string is not a boolean", offset)
    raise ScriptRuntimeError(f"a {type(value).__name__} is not a boolean", offset)


def evaluate(node: Expression, env: Environment) -> Value:
    if isinstance(node, Constant):
        return node.value
    if isinstance(node, Variable):
        return _read(node, env)
    if isinstance(node, Unary):
        return _unary(node, evaluate(node.operand, env))
    if isinstance(node, Binary):
        return _chain(node, env)
    if isinstance(node, Comparison):
        return _comparison(node, env)
    if isinstance(node, Ternary):
        branch = node.if_true if truth(evaluate(node.condition, env)) else node.if_false
        return evaluate(branch, env)
    if isinstance(node, Assignment):
        return _assign(node, env)
    raise ScriptRuntimeError(f"unknown syntax {type(node).__name__}")


def _chain(node: Binary, env: Environment) -> Value:
    """A left-deep chain (``1 + 1 + ... + 1``) in a loop: the leftmost operand first, then each
    operator with its right operand, so a long chain needs no Python stack."""
    spine: list[Binary] = []
    current: Expression = node
    while isinstance(current, Binary):
        spine.append(current)
        current = current.left
    value = evaluate(current, env)
    for link in reversed(spine):
        value = _binary(link, value, evaluate(link.right, env))
    return value


def _read(node: Variable, env: Environment) -> Value:
    if node.name in env.enums:
        return float(env.enums[node.name])  # 4.10 reads an enum name as a double
    if not env.exists(node.name):
        raise ScriptRuntimeError(f"variable '{node.name}' is not on the blackboard", node.offset)
    value = env.read(node.name)
    if isinstance(value, bool | int | float | str):
        return value
    raise ScriptRuntimeError(f"variable '{node.name}' holds a {type(value).__name__}, which "
                             "scripts cannot use", node.offset)


def _is_number(value: Value) -> bool:
    return isinstance(value, bool | int | float)


def _double(value: Number, offset: int) -> float:
    """A number as BT.CPP's double: an integer beyond 2**53 - 1 would lose precision."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_EXACT_INTEGER:
        raise ScriptRuntimeError(f"the integer {value} loses precision as a double (BT.CPP "
                                 f"converts integers up to {MAX_EXACT_INTEGER})", offset)
    return float(value)


def _integer(value: Number, operator: str, offset: int) -> int:
    """A whole number for a bitwise operator (BT.CPP casts it to int64_t)."""
    if isinstance(value, float):
        if not value.is_integer():
            raise ScriptRuntimeError(f"'{operator}' needs whole numbers, got {value!r}", offset)
        if not value_bounds.INT64_MIN <= value <= value_bounds.INT64_MAX:
            raise ScriptRuntimeError(f"'{operator}': {value!r} is outside the 64-bit integer "
                                     "range", offset)
    return int(value)


def _unary(node: Unary, value: Value) -> Value:
    if not _is_number(value):
        raise ScriptRuntimeError(f"'{node.operator}' needs a number, got {_show(value)}",
                                 node.offset)
    if node.operator == "!":
        return not _double(value, node.offset)  # type: ignore[arg-type]
    if node.operator == "-":
        return -_double(value, node.offset)  # type: ignore[arg-type]
    if isinstance(value, float) and not (value_bounds.INT64_MIN <= value
                                         <= value_bounds.INT64_MAX):
        raise ScriptRuntimeError("'~': the number is outside the 64-bit integer range",
                                 node.offset)
    return float(~int(value))  # BT.CPP truncates a double to int64_t here


def _binary(node: Binary, left: Value, right: Value) -> Value:
    operator = node.operator
    if operator == "..":
        return _concatenate(node, left, right)
    if operator == "+" and isinstance(left, str) and isinstance(right, str):
        return _bounded_string(left + right, node.offset)
    if not (_is_number(left) and _is_number(right)):
        extra = " or two strings" if operator == "+" else ""
        raise ScriptRuntimeError(f"'{operator}' needs two numbers{extra}, got {_show(left)} and "
                                 f"{_show(right)}", node.offset)
    if operator in ("&&", "||"):
        a, b = to_bool(left, node.offset), to_bool(right, node.offset)
        return (a and b) if operator == "&&" else (a or b)
    if operator in ("&", "|", "^"):
        i, j = (_integer(value, operator, node.offset) for value in (left, right))  # type: ignore[arg-type]
        return float({"&": i & j, "|": i | j, "^": i ^ j}[operator])
    return _arithmetic(node, _double(left, node.offset), _double(right, node.offset))  # type: ignore[arg-type]


def _arithmetic(node: Binary, a: float, b: float) -> float:
    if node.operator == "+":
        result = a + b
    elif node.operator == "-":
        result = a - b
    elif node.operator == "*":
        result = a * b
    else:  # "/" divides as doubles, as BT.CPP does (5 / 2 == 2.5)
        if b == 0:
            raise ScriptRuntimeError("division by zero", node.offset)
        result = a / b
    if not math.isfinite(result):
        raise ScriptRuntimeError("the result is not a finite number", node.offset)
    return result


def _concatenate(node: Binary, left: Value, right: Value) -> str:
    if not (isinstance(left, str) or isinstance(right, str)):
        raise ScriptRuntimeError(f"'..' joins a string with a string or a number, got "
                                 f"{_show(left)} and {_show(right)}", node.offset)
    return _bounded_string(_as_text(left) + _as_text(right), node.offset)


def _as_text(value: Value) -> str:
    """A value as BT.CPP's std::to_string writes it: integers plain, doubles as "%f" (4.10's
    booleans are the doubles 1.0 and 0.0)."""
    if isinstance(value, str):
        return value
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    return f"{float(value):f}"


def _bounded_string(text: str, offset: int) -> str:
    problem = value_bounds.problem(text)
    if problem:
        raise ScriptRuntimeError(problem, offset)
    return text


def _comparison(node: Comparison, env: Environment) -> bool:
    left = evaluate(node.operands[0], env)
    for operator, offset, operand in zip(node.operators, node.offsets, node.operands[1:],
                                         strict=True):
        right = evaluate(operand, env)
        if not _compare(operator, offset, left, right, env):
            return False
        left = right
    return True


def _compare(operator: str, offset: int, left: Value, right: Value, env: Environment) -> bool:
    if isinstance(left, str) and isinstance(right, str):
        a: Any = left
        b: Any = right
    else:
        a, b = (_comparable(value, operator, offset, env) for value in (left, right))
        if operator in ("==", "!="):
            same = abs(a - b) <= FLOAT_EPSILON
            return same if operator == "==" else not same
    return {"==": a == b, "!=": a != b, "<": a < b, "<=": a <= b, ">": a > b,
            ">=": a >= b}[operator]


def _comparable(value: Value, operator: str, offset: int, env: Environment) -> float:
    """A number, or a string compared with one: "true"/"false", an enum name, or a number's
    text (BT.CPP's StringToDouble)."""
    if not isinstance(value, str):
        return _double(value, offset)
    number = _string_number(value, env)
    if number is None:
        raise ScriptRuntimeError(f"'{operator}' cannot compare the string {_show(value)} with "
                                 "a number", offset)
    return number


def _string_number(text: str, env: Environment) -> float | None:
    """The number a string spells for BT.CPP's StringToDouble ("true"/"false", an enum name,
    a number's text), or None."""
    if text in ("true", "false"):
        return 1.0 if text == "true" else 0.0
    if text in env.enums:
        return float(env.enums[text])
    if _NUMBER_TEXT.fullmatch(text):
        return float(text)
    return None


def _assign(node: Assignment, env: Environment) -> Value:
    name = node.target.name
    if name in env.enums:
        raise ScriptRuntimeError(f"'{name}' is an enum value and cannot be assigned",
                                 node.target.offset)
    value = evaluate(node.value, env)
    exists = env.exists(name)
    if node.operator != ":=" and not exists:
        raise ScriptRuntimeError(f"'{name} {node.operator}' needs an existing entry (use ':=' "
                                 "to create one)", node.target.offset)
    if node.operator not in (":=", "="):
        compound = Binary(node.operator[0], node.target, node.value, node.target.offset)
        value = _binary(compound, _read(node.target, env), value)
    # The raw entry: ':=' may overwrite what scripts cannot read (an array, a pose).
    value = _keep_type(name, env.read(name) if exists else None, value, node, env)
    problem = value_bounds.problem(value)
    if problem:
        raise ScriptRuntimeError(f"'{name}': {problem}", node.target.offset)
    env.write(name, value)
    return value


def _keep_type(name: str, current: Any, value: Value, node: Assignment,
               env: Environment) -> Value:
    """BT.CPP fixes an entry's type at its first write. A string entry takes only strings; a
    number entry takes a string only if it spells a number, and stores that number as a double
    (BT.CPP's StringToDouble: ``x := 1; x = '5'`` gives 5.0); an integer entry takes a number
    only if it is whole and within 64 bits (and stores it as an integer), e.g.
    ``x := 3; x /= 3`` but not ``x /= 2``; a double entry stores numbers as doubles; a boolean
    entry takes any number (4.10's ``true`` is the double 1.0, so ``b := true; b = 0.5``
    holds). Entries scripts cannot read are not checked."""
    def refuse(why: str) -> ScriptRuntimeError:
        return ScriptRuntimeError(f"'{name}' holds {why} (BT.CPP keeps an entry's type)",
                                  node.target.offset)

    if isinstance(current, str):
        if not isinstance(value, str):
            raise refuse(f"a string and {_show(value)} is not one")
        return value
    if not isinstance(current, bool | int | float):
        return value
    if isinstance(value, str):
        number = _string_number(value, env)
        if number is None:
            raise refuse(f"a number and {_show(value)} does not spell one")
        return number
    if isinstance(current, bool):
        return value
    if isinstance(current, float):
        return float(value)
    if isinstance(value, float):
        if not value.is_integer():
            raise refuse(f"an integer and {value!r} is not whole")
        if not value_bounds.INT64_MIN <= value <= value_bounds.INT64_MAX:
            raise refuse(f"an integer and {value!r} is outside the 64-bit integer range")
        return int(value)
    return int(value)


def _show(value: Value) -> str:
    """A value for a message: a long string is cut (a reason must stay readable)."""
    text = repr(value)
    if len(text) <= 60:
        return text
    return f"{text[:50]}... ({len(text)} characters)"
