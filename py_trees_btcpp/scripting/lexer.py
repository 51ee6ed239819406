"""The tokens of BehaviorTree.CPP's script language, with the column each one starts at.

The lexer reads a script once, left to right; it never builds Python source and refuses, with
its column, every character that is not part of the language (``.`` after a name is attribute
access, which the language does not have).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from py_trees_btcpp.value_bounds import INT64_MAX

MAX_SCRIPT_CHARS = 65_536  # a script is a line or two; a megabyte is an attack or a mistake


class ScriptError(ValueError):
    """A script that is not valid BT.CPP script; ``offset`` is 0-based into the script."""

    def __init__(self, message: str, offset: int) -> None:
        super().__init__(message)
        self.message = message
        self.offset = offset


@dataclass(frozen=True)
class Token:
    kind: str  # "number" | "string" | "name" | "op" | "end"
    text: str
    offset: int
    value: object = None


# Longest first, so that ":=" wins over ":" and "&&" over "&".
OPERATORS = (
    ":=", "+=", "-=", "*=", "/=", "==", "!=", "<=", ">=", "&&", "||", "..",
    "=", "+", "-", "*", "/", "<", ">", "!", "~", "&", "|", "^", "?", ":", "(", ")", ";",
)
_NUMBER = re.compile(r"0[xX][0-9a-fA-F]+|(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?")
_NAME = re.compile(r"@?[A-Za-z_][A-Za-z0-9_]*")
_SPACE = re.compile(r"\s+")


def tokenize(text: str) -> list[Token]:
    """The tokens of ``text``, ending with an "end" token; ScriptError at the first bad one."""
    if len(text) > MAX_SCRIPT_CHARS:
        raise ScriptError(f"script is {len(text)} characters long; the limit is "
                          f"{MAX_SCRIPT_CHARS}", 0)
    tokens: list[Token] = []
    position = 0
    while position < len(text):
        space = _SPACE.match(text, position)
        if space:
            position = space.end()
            continue
        token = _next_token(text, position)
        tokens.append(token)
        position += len(token.text)
    tokens.append(Token("end", "", len(text)))
    return tokens


def _next_token(text: str, position: int) -> Token:
    char = text[position]
    if char in "'\"":
        end = text.find(char, position + 1)
        if end < 0:
            raise ScriptError("unterminated string", position)
        return Token("string", text[position:end + 1], position, text[position + 1:end])
    number = _NUMBER.match(text, position)
    if number and not (char == "." and text.startswith("..", position)):
        return _number_token(number.group(), position)
    name = _NAME.match(text, position)
    if name:
        after = name.end()
        following = _SPACE.match(text, after)
        next_char = text[following.end() if following else after:][:1]
        if next_char == "(":
            raise ScriptError(f"'{name.group()}(': function calls are not part of the script "
                              "language", position)
        if text.startswith(".", after) and not text.startswith("..", after):
            raise ScriptError(f"'{name.group()}.': attribute access is not part of the "
                              "script language", after)
        return Token("name", name.group(), position)
    if char == "." and not text.startswith("..", position):
        raise ScriptError("'.': attribute access is not part of the script language", position)
    for operator in OPERATORS:
        if text.startswith(operator, position):
            return Token("op", operator, position)
    raise ScriptError(f"unexpected character {char!r}", position)


def _number_token(text: str, position: int) -> Token:
    """An integer literal is a 64-bit integer, as in BT.CPP (which refuses a larger one at
    load); its digits are counted before they are converted, so no huge number is made."""
    if text[:2].lower() == "0x":
        digits, base, most = text[2:].lstrip("0"), 16, 16
    elif any(mark in text for mark in ".eE"):
        value = float(text)
        if not math.isfinite(value):
            raise ScriptError(f"number {text[:24]!r} is not a finite double", position)
        return Token("number", text, position, value)
    else:
        digits, base, most = text.lstrip("0"), 10, 19
    if len(digits) > most or int(digits or "0", base) > INT64_MAX:
        shown = text if len(text) <= 24 else f"{text[:20]}... ({len(text)} characters)"
        raise ScriptError(f"integer {shown} is outside the 64-bit range (at most {INT64_MAX})",
                          position)
    return Token("number", text, position, int(digits or "0", base))
