"""Script text -> ``Program``: a recursive-descent parser of BehaviorTree.CPP's script grammar.

Precedence, loosest first, as BT.CPP 4.10's binding powers (src/script_parser.cpp):
assignment (``:=``, ``=``, ``+=``, ``-=``, ``*=``, ``/=``; right to left), ternary
``c ? a : b``, ``||``, ``&&``, comparison ``== != < <= > >=`` (chained: ``a < b < c`` is
``a < b && b < c``), bitwise ``|`` ``^``, bitwise ``&``, sum ``+ -`` and concatenation ``..``,
product ``* /``, prefix ``- ! ~``, then literals, names and parentheses. Binary operators of
one level group left to right (``10 - 3 - 2`` is 5).

Nesting (parentheses, prefixes, ternaries, assignments) is limited to ``MAX_DEPTH``, so a
hostile script cannot exhaust Python's stack; a chain of one level (``1 + 1 + ... + 1``) is
built in a loop and evaluated in one, so it needs no depth at all.
"""

from __future__ import annotations

from py_trees_btcpp.scripting.lexer import ScriptError, Token, tokenize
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

MAX_DEPTH = 64
ASSIGNMENTS = (":=", "=", "+=", "-=", "*=", "/=")
COMPARISONS = ("==", "!=", "<", "<=", ">", ">=")
_BINARY_LEVELS: tuple[tuple[str, ...], ...] = (
    ("||",),
    ("&&",),
    COMPARISONS,
    ("|", "^"),
    ("&",),
    ("+", "-", ".."),
    ("*", "/"),
)
_LEVEL_OF = {operator: level for level, operators in enumerate(_BINARY_LEVELS)
             for operator in operators}
_KEYWORDS = {"true": True, "false": False}


def parse(text: str) -> Program:
    """Parse a script; ScriptError (with the offset of the problem) if it is not valid."""
    parser = _Parser(tokenize(text))
    statements = parser.statements()
    if not statements:
        raise ScriptError("empty script", 0)
    return Program(tuple(statements), text)


class _Parser:
    def __init__(self, tokens: list[Token]) -> None:
        self.tokens = tokens
        self.position = 0
        self.depth = 0

    # --- tokens ------------------------------------------------------------------------------
    @property
    def token(self) -> Token:
        return self.tokens[self.position]

    def accept(self, *operators: str) -> Token | None:
        token = self.token
        if token.kind == "op" and token.text in operators:
            self.position += 1
            return token
        return None

    def expect(self, operator: str, what: str) -> Token:
        token = self.accept(operator)
        if token is None:
            raise ScriptError(f"expected '{operator}' {what}, found {_describe(self.token)}",
                              self.token.offset)
        return token

    # --- statements --------------------------------------------------------------------------
    def statements(self) -> list[Expression]:
        statements: list[Expression] = []
        while self.token.kind != "end":
            if self.accept(";"):
                continue
            statements.append(self.statement())
            if self.token.kind != "end" and not self.accept(";"):
                raise ScriptError(f"expected ';' or the end of the script, found "
                                  f"{_describe(self.token)}", self.token.offset)
        return statements

    def statement(self) -> Expression:
        start = self.token
        expression = self.ternary()
        operator = self.accept(*ASSIGNMENTS)
        if operator is None:
            return expression
        if not isinstance(expression, Variable):
            raise ScriptError(f"'{operator.text}' needs a blackboard key on its left",
                              start.offset)
        return Assignment(expression, operator.text, self.nested(self.statement))

    # --- expressions -------------------------------------------------------------------------
    def ternary(self) -> Expression:
        condition = self.binary(0)
        if self.accept("?") is None:
            return condition
        if_true = self.nested(self.ternary)
        self.expect(":", "in 'condition ? a : b'")
        return Ternary(condition, if_true, self.nested(self.ternary))

    def binary(self, level: int) -> Expression:
        """Operators of ``level`` and tighter, by precedence climbing: one loop per level that
        is present, so a parenthesis costs a few Python frames, not one per level."""
        left = self.prefix()
        while (token := self.token).kind == "op" and token.text in _LEVEL_OF:
            operator_level = _LEVEL_OF[token.text]
            if operator_level < level:
                break
            if _BINARY_LEVELS[operator_level] is COMPARISONS:
                left = self.comparison(left, operator_level)
                continue
            self.position += 1
            left = Binary(token.text, left, self.binary(operator_level + 1), token.offset)
        return left

    def comparison(self, first: Expression, level: int) -> Comparison:
        operands, operators, offsets = [first], [], []
        while (operator := self.accept(*COMPARISONS)) is not None:
            operators.append(operator.text)
            offsets.append(operator.offset)
            operands.append(self.binary(level + 1))
        return Comparison(tuple(operands), tuple(operators), tuple(offsets))

    def prefix(self) -> Expression:
        operator = self.accept("-", "!", "~")
        if operator is not None:
            return Unary(operator.text, self.nested(self.prefix), operator.offset)
        return self.atom()

    def atom(self) -> Expression:
        token = self.token
        if self.accept("("):
            inner = self.nested(self.statement)
            self.expect(")", "to close '('")
            return inner
        self.position += 1
        if token.kind in ("number", "string"):
            return Constant(token.value)  # type: ignore[arg-type]
        if token.kind == "name":
            if self.token.kind == "op" and self.token.text == "(":
                raise ScriptError(f"'{token.text}(': function calls are not part of the script "
                                  "language", token.offset)
            if token.text in _KEYWORDS:
                return Constant(_KEYWORDS[token.text])
            return Variable(token.text, token.offset)
        self.position -= 1
        raise ScriptError(f"expected a value, found {_describe(token)}", token.offset)

    def nested(self, rule):  # type: ignore[no-untyped-def]
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise ScriptError(f"expression nested deeper than {MAX_DEPTH} levels",
                              self.token.offset)
        try:
            return rule()
        finally:
            self.depth -= 1


def _describe(token: Token) -> str:
    return "the end of the script" if token.kind == "end" else f"'{token.text}'"
