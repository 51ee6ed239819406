"""BehaviorTree.CPP's script language: parsed into an AST, interpreted on the blackboard.

``compile_script(text)`` tokenizes and parses (``lexer``, ``parser``, ``syntax``); errors are a
``ScriptError`` with the offset of the problem, raised when the tree is loaded. ``run``
(``interpreter``) evaluates it; ``to_bool`` casts a condition's value as BT.CPP does. Nothing
is ever handed to Python's ``eval``/``exec``: the AST has no call, attribute or index node, so
a script reaches only blackboard entries.
"""

from py_trees_btcpp.scripting.interpreter import (
    Environment,
    ScriptRuntimeError,
    run,
    to_bool,
    truth,
)
from py_trees_btcpp.scripting.lexer import MAX_SCRIPT_CHARS, ScriptError
from py_trees_btcpp.scripting.parser import MAX_DEPTH, parse
from py_trees_btcpp.scripting.syntax import Program
from py_trees_btcpp.value_bounds import MAX_STRING_CHARS

compile_script = parse

__all__ = ["MAX_DEPTH", "MAX_SCRIPT_CHARS", "MAX_STRING_CHARS", "Environment", "Program",
           "ScriptError", "ScriptRuntimeError", "compile_script", "run", "to_bool", "truth"]
