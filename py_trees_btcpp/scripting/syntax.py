"""The abstract syntax tree of a script: plain data, built by the parser, read by the interpreter.

There is no node for a call, an attribute or an index: the language has none, so no script can
reach anything but blackboard entries and the enums the loader was given.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Constant:
    value: int | float | str | bool


@dataclass(frozen=True)
class Variable:
    name: str  # a blackboard key of the node's scope ("@key": the root's)
    offset: int


@dataclass(frozen=True)
class Unary:
    operator: str  # "-" | "!" | "~"
    operand: Expression
    offset: int


@dataclass(frozen=True)
class Binary:
    operator: str
    left: Expression
    right: Expression
    offset: int


@dataclass(frozen=True)
class Comparison:
    """``a < b <= c``: true when every adjacent pair holds, as BT.CPP chains comparisons
    (``3 < 2 < 1`` is false); the operands are evaluated left to right, each once, and the
    first pair that fails ends it."""

    operands: tuple[Expression, ...]
    operators: tuple[str, ...]  # "==" | "!=" | "<" | "<=" | ">" | ">="
    offsets: tuple[int, ...]  # of each operator


@dataclass(frozen=True)
class Ternary:
    condition: Expression
    if_true: Expression
    if_false: Expression


@dataclass(frozen=True)
class Assignment:
    target: Variable
    operator: str  # ":=" | "=" | "+=" | "-=" | "*=" | "/="
    value: Expression


Expression = Constant | Variable | Unary | Binary | Comparison | Ternary | Assignment


@dataclass(frozen=True)
class Program:
    """Statements separated by ";"; the value of a program is that of its last statement."""

    statements: tuple[Expression, ...]
    text: str

    def variables(self) -> set[str]:
        """Every blackboard key the program names (read or written)."""
        names: set[str] = set()
        pending: list[Expression] = list(self.statements)
        while pending:
            node = pending.pop()
            if isinstance(node, Variable):
                names.add(node.name)
            elif isinstance(node, Unary):
                pending.append(node.operand)
            elif isinstance(node, Binary):
                pending += [node.left, node.right]
            elif isinstance(node, Comparison):
                pending += node.operands
            elif isinstance(node, Ternary):
                pending += [node.condition, node.if_true, node.if_false]
            elif isinstance(node, Assignment):
                pending += [node.target, node.value]
        return names
