"""Evaluate a parsed script on an environment (the blackboard as a node's scope sees it).

Values are Python ``bool``, ``int``, ``float`` and ``str``; nothing else can be made by a
script. Rules (BehaviorTree.CPP's): arithmetic on two numbers; ``+`` and ``..`` join strings;
comparison of numbers numerically, of strings as text, of a string with a number by the
string's number; ``&&``/``||``/``!`` take numbers as booleans (non-zero is true); ``:=`` creates
or overwrites an entry, ``=`` and the compound operators need the entry to exist; an entry
keeps the type of its first write (BT.CPP's rule: a string entry takes strings, a number entry
strings that spell numbers, an integer entry whole numbers). A failure
is a ``ScriptRuntimeError`` naming the offset; the node running the script turns it into a
FAILURE with a reason.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Protocol

from placing_bt.scripting.syntax import (
    Assignment,
    Binary,
    Constant,
    Expression,
    Program,
    Ternary,
    Unary,
    Variable,
)

Value = bool | int | float | str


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
    """A script value as a condition (BT.CPP casts numbers and "true"/"false" strings)."""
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


def evaluate(node: Expression, env: Environment) -> Value:
    if isinstance(node, Constant):
        return node.value
    if isinstance(node, Variable):
        return _read(node, env)
    if isinstance(node, Unary):
        return _unary(node, evaluate(node.operand, env))
    if isinstance(node, Binary):
        if node.operator in ("&&", "||"):
            return _logic(node, env)
        return _binary(node, evaluate(node.left, env), evaluate(node.right, env))
    if isinstance(node, Ternary):
        branch = node.if_true if truth(evaluate(node.condition, env)) else node.if_false
        return evaluate(branch, env)
    if isinstance(node, Assignment):
        return _assign(node, env)
    raise ScriptRuntimeError(f"unknown syntax {type(node).__name__}")


def _read(node: Variable, env: Environment) -> Value:
    if node.name in env.enums:
        return env.enums[node.name]
    if not env.exists(node.name):
        raise ScriptRuntimeError(f"variable '{node.name}' is not on the blackboard", node.offset)
    value = env.read(node.name)
    if isinstance(value, bool | int | float | str):
        return value
    raise ScriptRuntimeError(f"variable '{node.name}' holds a {type(value).__name__}, which "
                             "scripts cannot use", node.offset)


def _number(value: Value, node: Unary | Binary) -> int | float:
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, int | float):
        return value
    try:
        number = float(value)
    except ValueError:
        raise ScriptRuntimeError(f"'{node.operator}' needs numbers, got {value!r}",
                                 node.offset) from None
    return int(number) if number.is_integer() and "." not in value else number


def _unary(node: Unary, value: Value) -> Value:
    if node.operator == "!":
        return not truth(value)
    number = _number(value, node)
    if node.operator == "-":
        return -number
    if isinstance(number, float):
        raise ScriptRuntimeError("'~' needs an integer", node.offset)
    return ~number


def _logic(node: Binary, env: Environment) -> bool:
    left = truth(evaluate(node.left, env))
    if node.operator == "&&":
        return left and truth(evaluate(node.right, env))
    return left or truth(evaluate(node.right, env))


def _binary(node: Binary, left: Value, right: Value) -> Value:
    operator = node.operator
    if operator == "..":
        if not (isinstance(left, str) and isinstance(right, str)):
            raise ScriptRuntimeError("'..' joins two strings", node.offset)
        return left + right
    if operator in ("==", "!=", "<", "<=", ">", ">="):
        return _compare(node, left, right)
    if operator == "+" and isinstance(left, str) and isinstance(right, str):
        return left + right
    a, b = _number(left, node), _number(right, node)
    if operator in ("&", "|", "^"):
        if isinstance(a, float) or isinstance(b, float):
            raise ScriptRuntimeError(f"'{operator}' needs integers", node.offset)
        return {"&": a & b, "|": a | b, "^": a ^ b}[operator]
    return _arithmetic(node, a, b)


def _arithmetic(node: Binary, a: int | float, b: int | float) -> int | float:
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
    if isinstance(result, float) and not math.isfinite(result):
        raise ScriptRuntimeError("the result is not a finite number", node.offset)
    return result


def _compare(node: Binary, left: Value, right: Value) -> bool:
    if isinstance(left, str) and isinstance(right, str):
        a: Any = left
        b: Any = right
    else:
        a, b = _number(left, node), _number(right, node)
    return {"==": a == b, "!=": a != b, "<": a < b, "<=": a <= b, ">": a > b,
            ">=": a >= b}[node.operator]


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
    value = _keep_type(name, env.read(name) if exists else None, value, node)
    env.write(name, value)
    return value


def _keep_type(name: str, current: Any, value: Value, node: Assignment) -> Value:
    """BT.CPP fixes an entry's type at its first write. A string entry takes only strings; a
    number or boolean entry takes a string only if it spells a number; an integer (or
    boolean) entry takes a number only if it is whole (an integer entry stores it as one),
    e.g. ``x := 3; x /= 3`` but not ``x /= 2``. Entries scripts cannot read are not checked."""
    def refuse(why: str) -> ScriptRuntimeError:
        return ScriptRuntimeError(f"'{name}' holds {why} (BT.CPP keeps an entry's type)",
                                  node.target.offset)

    if isinstance(current, str):
        if not isinstance(value, str):
            raise refuse(f"a string and {value!r} is not one")
        return value
    if not isinstance(current, bool | int | float):
        return value
    if isinstance(value, str):
        if not _spells_number(value):
            raise refuse(f"a number and {value!r} does not spell one")
        return value
    if isinstance(current, int) and isinstance(value, float) and not value.is_integer():
        kind = "a boolean" if isinstance(current, bool) else "an integer"
        raise refuse(f"{kind} and {value!r} is not whole")
    if isinstance(current, int) and not isinstance(current, bool) and isinstance(value, float):
        return int(value)
    return value


def _spells_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
