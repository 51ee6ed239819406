"""BT.CPP's script language: the parser, the interpreter, and hostile scripts refused at load.

Nothing in a script is evaluated by Python: the tests replace ``eval``/``exec``/``compile`` and
``__import__``'s reach by tripwires while trees load and run.
"""

from __future__ import annotations

import builtins
import contextlib
import re
from collections.abc import Iterator
from pathlib import Path

import py_trees
import pytest

from placing_bt.tree_files import load_tree
from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.control import tick_once
from py_trees_btcpp.scripting import (
    MAX_DEPTH,
    MAX_SCRIPT_CHARS,
    ScriptError,
    ScriptRuntimeError,
    compile_script,
    run,
)
from py_trees_btcpp.trees import TreeError


class Env:
    def __init__(self, **values: object) -> None:
        self.values = dict(values)
        self.enums = {"RED": 1, "BLUE": 2}

    def exists(self, name: str) -> bool:
        return name in self.values

    def read(self, name: str) -> object:
        return self.values[name]

    def write(self, name: str, value: object) -> None:
        self.values[name] = value


def evaluate(text: str, **values: object) -> tuple[object, dict[str, object]]:
    env = Env(**values)
    return run(compile_script(text), env), env.values


@pytest.mark.parametrize(("text", "expected"), [
    ("1 + 2 * 3", 7), ("(1 + 2) * 3", 9), ("10 - 3 - 2", 5), ("8 / 4 / 2", 1.0),
    ("5 / 2", 2.5), ("-3 + 1", -2), ("0x10", 16), ("2.5e1", 25.0), ("!true", False),
    ("true || false && false", True), ("1 < 2 && 2 <= 2", True), ("'3' == 3", True),
    ("'ab' + 'cd'", "abcd"), ("'x' .. 'y'", "xy"), ("1 == 1 ? 'yes' : 'no'", "yes"),
    ("(5 & 3) | 8", 9), ("5 ^ 3", 6), ("~0", -1), ("RED + BLUE", 3), ("'b' > 'a'", True),
])
def test_expressions(text: str, expected: object) -> None:
    assert evaluate(text)[0] == expected


def test_assignments() -> None:
    _, values = evaluate("x := 1; x += 2; y := x; x *= 3; x -= 1; x /= 2")
    assert values == {"x": 4.0, "y": 3}


def test_an_entry_keeps_its_type() -> None:
    assert evaluate("x := 3; x /= 3")[1] == {"x": 1} and isinstance(
        evaluate("x := 3; x /= 3")[1]["x"], int)
    with pytest.raises(ScriptRuntimeError, match="'x' holds an integer and 1.5 is not whole"):
        evaluate("x := 3; x /= 2")
    with pytest.raises(ScriptRuntimeError, match="holds an integer"):
        evaluate("x := 3; x := 0.5")
    assert evaluate("x := 3.5; x = 2")[1] == {"x": 2}  # a float entry takes integers
    with pytest.raises(ScriptRuntimeError, match="'s' holds a string and 1 is not one"):
        evaluate("s := 'a'; s = 1")
    with pytest.raises(ScriptRuntimeError, match="holds a number and 'z' does not spell one"):
        evaluate("x := 1; x = 'z'")
    assert evaluate("x := 1; x = '5'")[1] == {"x": 5.0}  # as BT.CPP, the number, a double
    # ':=' still overwrites an entry scripts cannot read (here an array)
    assert evaluate("pose := 1", pose=[0.0, 1.0])[1] == {"pose": 1}


def test_equals_needs_an_existing_entry() -> None:
    with pytest.raises(ScriptRuntimeError, match="needs an existing entry"):
        evaluate("z = 1")
    with pytest.raises(ScriptRuntimeError, match="variable 'missing' is not on the blackboard"):
        evaluate("z := missing + 1")


def test_enums_cannot_be_assigned() -> None:
    with pytest.raises(ScriptRuntimeError, match="enum value"):
        evaluate("RED := 3")


@pytest.mark.parametrize(("text", "message", "offset"), [
    ("__import__('os')", "function calls are not part of the script language", 0),
    ("x := os.system", "attribute access is not part of the script language", 7),
    ("print(1)", "function calls", 0),
    ("x := [1]", "unexpected character '['", 5),
    ("x := 1 %% 2", "unexpected character '%'", 7),
    ("x := 'open", "unterminated string", 5),
    ("1 + ", "expected a value", 4),
    ("(1 + 2", "expected ')'", 6),
    ("3 := 4", "needs a blackboard key on its left", 0),
    ("a b", "expected ';'", 2),
])
def test_syntax_errors_name_the_offset(text: str, message: str, offset: int) -> None:
    with pytest.raises(ScriptError, match=re.escape(message)) as info:
        compile_script(text)
    assert info.value.offset == offset


def test_deep_nesting_is_refused_without_recursion_errors() -> None:
    for text in ("(" * 10_000 + "1" + ")" * 10_000, "-" * 10_000 + "1", "!" * 10_000 + "x",
                 "a := " * 10_000 + "1", "1 ? " * 2_000 + "1" + " : 2" * 2_000):
        with pytest.raises(ScriptError, match=f"nested deeper than {MAX_DEPTH} levels"):
            compile_script(text)


def test_a_megabyte_script_is_refused_before_it_is_read() -> None:
    with pytest.raises(ScriptError, match=f"the limit is {MAX_SCRIPT_CHARS}"):
        compile_script("x := 1;" * (1 << 20 // 7 + 1) + "1" * (1 << 20))


# --- at load: file:line, column, and nothing evaluated ----------------------------------------
def tree_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "scripts.xml"
    path.write_text(f'<root BTCPP_format="4">\n  <BehaviorTree ID="Main">\n{body}\n'
                    "  </BehaviorTree>\n</root>\n")
    return path


@contextlib.contextmanager
def tripwires() -> Iterator[None]:
    """Python's evaluators raise while a tree loads and runs."""
    saved = {name: getattr(builtins, name) for name in ("eval", "exec", "compile")}

    def refuse(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("a script reached Python's evaluator")

    for name in saved:
        setattr(builtins, name, refuse)
    try:
        yield
    finally:
        for name, function in saved.items():
            setattr(builtins, name, function)


HOSTILE = {
    "__import__('os').system('touch /tmp/pwned')": "column 1: '__import__(': function calls",
    "x := ''.__class__": "column 8: '.': attribute access",
    "x := open('/etc/passwd')": "column 6: 'open(': function calls",
    "x := " + "(" * 10_000 + "1" + ")" * 10_000: "nested deeper than 64 levels",
    "x := 1;" * 150_000: "the limit is 65536",
}


@pytest.mark.parametrize("script", list(HOSTILE), ids=["import", "attribute", "call",
                                                        "deep_parentheses", "megabyte"])
def test_hostile_scripts_are_refused_at_load(tmp_path: Path, script: str) -> None:
    path = tree_file(tmp_path, f'    <Sequence>\n      <AlwaysSuccess/>\n'
                               f'      <Script name="evil" code="{script}"/>\n    </Sequence>')
    with pytest.raises(TreeError) as info, tripwires():
        load_tree(path, palette={})
    problem = info.value.problems[0]
    assert (problem.file, problem.line) == (str(path), 5)
    assert "node 'evil' (Script) port 'code': script error" in problem.message
    assert HOSTILE[script] in problem.message


def test_a_script_error_on_a_later_line_of_the_script(tmp_path: Path) -> None:
    path = tree_file(tmp_path, '    <Script code="x := 1;&#10;y := x +"/>')
    with pytest.raises(TreeError) as info:
        load_tree(path, palette={})
    assert str(info.value) == (f"{path}:4: node 'Script' (Script) port 'code': script error at "
                               "column 9: expected a value, found the end of the script "
                               "(in 'x := 1; y := x +')")


def test_scripts_run_on_the_blackboard_without_python(tmp_path: Path) -> None:
    blackboard.reset()
    path = tree_file(tmp_path, """
    <Sequence>
      <Script code="count := 0; label := 'ok'"/>
      <Repeat num_cycles="3"><Script code="count += 1"/></Repeat>
      <ScriptCondition code="count == 3 &amp;&amp; label == 'ok'"/>
      <AlwaysSuccess _onSuccess="done := true" _skipIf="count &gt; 3"/>
    </Sequence>""")
    with tripwires():
        tree = load_tree(path, palette={})
        tick_once(tree.root)
    assert tree.root.status is py_trees.common.Status.SUCCESS
    assert py_trees.blackboard.Blackboard.get("/count") == 3
    assert py_trees.blackboard.Blackboard.get("/done") is True


def test_a_run_time_script_error_is_a_failure_with_a_reason(tmp_path: Path) -> None:
    blackboard.reset()
    path = tree_file(tmp_path, '    <Script name="s" code="y := missing * 2"/>')
    tree = load_tree(path, palette={})
    list(tree.root.tick())
    assert tree.root.status is py_trees.common.Status.FAILURE
    assert blackboard.failure_reason() == ("s: script 'y := missing * 2': variable 'missing' is "
                                           "not on the blackboard (column 6)")


def test_script_names_resolve_in_the_subtree_scope(tmp_path: Path) -> None:
    blackboard.reset()
    path = tmp_path / "scoped.xml"
    path.write_text("""<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence>
      <Script code="goal := 1"/>
      <SubTree ID="Inner" name="inner" target="{goal}"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Inner">
    <Script code="target += 41; local := 2"/>
  </BehaviorTree>
</root>
""")
    tree = load_tree(path, palette={})
    list(tree.root.tick())
    assert py_trees.blackboard.Blackboard.get("/goal") == 42
    assert py_trees.blackboard.Blackboard.get("/inner/local") == 2


def test_pre_conditions_on_a_subtree_instance_see_the_outer_scope(tmp_path: Path) -> None:
    blackboard.reset()
    path = tmp_path / "guarded.xml"
    path.write_text("""<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence>
      <Script code="skip := true"/>
      <SubTree ID="Inner" name="inner" _skipIf="skip" _description="guarded"/>
      <SubTree ID="Inner" name="other" _skipIf="!skip"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Inner"><Script code="ran := 1"/></BehaviorTree>
</root>
""")
    tree = load_tree(path, palette={})
    tick_once(tree.root)
    assert not py_trees.blackboard.Blackboard.exists("/inner/ran")
    assert py_trees.blackboard.Blackboard.get("/other/ran") == 1
