"""The blackboard rules of the engine: checked writes, write counts, failure reasons.

Nodes write through their output ports; every write is checked against the bounds of a value
(``value_bounds``: 64-bit integers, strings of at most 1 MiB), and a write to a key whose type
an application added (``add_key_types``) against that type, so a wrongly typed value fails at
the node that wrote it. Other keys are free-form.

Two keys live at the root of the blackboard, outside every subtree scope:
``/failure_reason`` (the last failure: "node/path: why") and ``/failures`` (all of them, in order).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import py_trees

from py_trees_btcpp import value_bounds

FAILURE_REASON = "/failure_reason"
FAILURES = "/failures"


class BlackboardTypeError(TypeError):
    """A value written to a key does not have the type added for that key."""


# A check of the values of one key (by its leaf name): "" when the value is fine, else what
# is wrong with it ("expected shape (3,), got (2,)").
KeyCheck = Callable[[Any], str]


@dataclass(frozen=True)
class KeyType:
    kind: str  # what the message calls the key's type ("vector3", "float")
    check: KeyCheck


_KEY_TYPES: dict[str, KeyType] = {}


def add_key_types(types: Mapping[str, KeyType]) -> None:
    """Check every later write of these keys (by leaf name) against their type."""
    _KEY_TYPES.update(types)


def leaf_name(key: str) -> str:
    return key.rsplit("/", 1)[-1]


def validate(key: str, value: Any) -> Any:
    """Check ``value`` against the bounds of every value (64-bit integers, strings of at most
    ``value_bounds.MAX_STRING_CHARS`` characters) and against the type added for ``key`` (by its
    leaf name, ``add_key_types``); return it."""
    out_of_bounds = value_bounds.problem(value)
    if out_of_bounds:
        raise BlackboardTypeError(f"blackboard key '{key}': {out_of_bounds}")
    key_type = _KEY_TYPES.get(leaf_name(key))
    if key_type is None or value is None:
        return value
    problem = key_type.check(value)
    if problem:
        raise BlackboardTypeError(f"blackboard key '{key}' ({key_type.kind}): {problem}")
    return value


# How often each key was written (BT.CPP's entry sequence_id), for SkipUnlessUpdated & co.
_SEQUENCE: dict[str, int] = {}


def mark_written(key: str) -> None:
    """Note a write of ``key`` (every port write and script assignment calls this)."""
    _SEQUENCE[key] = _SEQUENCE.get(key, 0) + 1


def sequence_id(key: str) -> int:
    """How often ``key`` was written since the last reset; 0 when it does not exist."""
    if not py_trees.blackboard.Blackboard.exists(key):
        return 0
    return _SEQUENCE.get(key, 1)


def unset(key: str) -> None:
    """Remove ``key`` (BT.CPP UnsetBlackboard); nothing happens if it does not exist."""
    py_trees.blackboard.Blackboard.unset(key)
    _SEQUENCE.pop(key, None)


def reset() -> None:
    """Forget every key (py_trees keeps one store per process)."""
    py_trees.blackboard.Blackboard.clear()
    _SEQUENCE.clear()
    py_trees.blackboard.Blackboard.set(FAILURES, [])


def record_failure(reason: str) -> None:
    py_trees.blackboard.Blackboard.set(FAILURE_REASON, reason)
    failures = _get(FAILURES) or []
    py_trees.blackboard.Blackboard.set(FAILURES, [*failures, reason])


def failure_reason() -> str | None:
    return _get(FAILURE_REASON)


def _get(key: str) -> Any:
    try:
        return py_trees.blackboard.Blackboard.get(key)
    except KeyError:
        return None
