"""A parsed script bound to the blackboard keys of the node that runs it.

The loader parses every script of a tree (``Script code``, ``ScriptCondition code``,
``Precondition if``, the ``_skipIf``... attributes) when the file loads and resolves each name
the script uses in the node's (sub)tree scope, as a port ``{name}`` would be: the result is a
``BoundScript``. Running it reads and writes only those keys.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import py_trees

from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.base import Binding, Literal, NodeFailure
from py_trees_btcpp.scripting import Program, ScriptRuntimeError, run, to_bool


class BoundScript:
    """``program`` with its names bound: ``names[name]`` is a Reference or a Literal."""

    def __init__(self, program: Program, names: Mapping[str, Binding],
                 enums: Mapping[str, int]) -> None:
        self.program = program
        self.text = program.text
        self.names = dict(names)
        self.enums = dict(enums)
        self._literals: dict[str, Any] = {name: binding.value for name, binding in names.items()
                                          if isinstance(binding, Literal)}

    # --- the environment the interpreter sees ----------------------------------------------
    def _key(self, name: str) -> str:
        binding = self.names[name]
        return binding.key  # type: ignore[union-attr]

    def exists(self, name: str) -> bool:
        if name in self._literals:
            return True
        return py_trees.blackboard.Blackboard.exists(self._key(name))

    def read(self, name: str) -> Any:
        if name in self._literals:
            return self._literals[name]
        return py_trees.blackboard.Blackboard.get(self._key(name))

    def write(self, name: str, value: Any) -> None:
        if name in self._literals:
            self._literals[name] = value  # a subtree port bound to a literal: local to the run
            return
        key = self._key(name)
        py_trees.blackboard.Blackboard.set(key, blackboard.validate(key, value))
        blackboard.mark_written(key)

    # --- running -----------------------------------------------------------------------------
    def execute(self) -> Any:
        """Run the script; NodeFailure (with the column) if it fails at run time."""
        try:
            return run(self.program, self)
        except ScriptRuntimeError as error:
            raise NodeFailure(f"script '{self.text}': {error} (column {error.offset + 1})"
                              ) from None

    def condition(self) -> bool:
        """The script's value cast to bool as BT.CPP casts it (``2`` and ``'true'`` are not
        booleans: NodeFailure with the reason)."""
        value = self.execute()
        try:
            return to_bool(value)
        except ScriptRuntimeError as error:
            raise NodeFailure(f"script '{self.text}': {error}") from None

    def __repr__(self) -> str:
        return f"BoundScript({self.text!r})"
