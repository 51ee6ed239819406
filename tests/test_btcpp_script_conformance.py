"""The script language against BehaviorTree.CPP: precedence, chained comparisons, float
equality, ``..`` with numbers, strings in arithmetic, casts to bool, bounds, deep chains.

Where BT.CPP 4.8.2 (behaviortreepy, the oracle) and 4.10 agree, a case runs in both
executives and the traces must match. Where 4.10 changed the language, the case asserts the
4.10 value, cites the 4.10 source or test that gives it, and shows the 4.8.2 value beside it.
BT.CPP throws out of the tick on a script error; here the node fails with the reason.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import escape

import py_trees
import pytest
from btcpp_oracle import Case, btcpp_available, compare, run_btcpp, run_ours

from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.control import tick_once
from py_trees_btcpp.scripting import (
    MAX_DEPTH,
    MAX_STRING_CHARS,
    ScriptError,
    ScriptRuntimeError,
    compile_script,
    run,
    to_bool,
)
from py_trees_btcpp.trees import TreeError, load_tree

oracle = pytest.mark.skipif(not btcpp_available(),
                            reason="behaviortreepy (the BT.CPP oracle) is not installed")


def _case(name: str, body: str) -> Case:
    return Case(name, f"<Sequence>{body}<A/></Sequence>", {"A": "S"}, 1)


def _btcpp_error(case: Case) -> str | None:
    """BT.CPP's exception out of the tick (its way of failing a script), or None."""
    try:
        run_btcpp(case)
    except RuntimeError as error:
        return str(error)
    return None


def _entry(name: str) -> object:
    return py_trees.blackboard.Blackboard.get(f"/{name}")


# --- cases on which both BT.CPP versions agree: the same trace in both executives ------------
AGREED = [
    # 27.2: '&' binds tighter than '|' (as in C); arithmetic tighter than both
    _case("bitwise_and_before_or", '<ScriptCondition code="(1 | 2 &amp; 0) == 1"/>'
          '<ScriptCondition code="(6 | 3 &amp; 5) == 7"/>'),
    # 27.3: a < b < c means a < b and b < c (BT.CPP's ExprComparison), not (a < b) < c
    _case("chained_comparison", '<Inverter><ScriptCondition code="3 &lt; 2 &lt; 1"/></Inverter>'
          '<Inverter><ScriptCondition code="1 &lt; 2 &gt; 3"/></Inverter>'
          '<Inverter><ScriptCondition code="1 &lt; 2 == 1"/></Inverter>'
          '<ScriptCondition code="1 &lt; 2 &lt; 3"/><ScriptCondition code="5 == 5 == 5"/>'),
    # 27.4: == and != compare doubles within float epsilon (operators.hpp IsSame)
    _case("float_equality_epsilon", '<ScriptCondition code="0.1 + 0.2 == 0.3"/>'
          '<Inverter><ScriptCondition code="0.1 + 0.2 != 0.3"/></Inverter>'
          '<ScriptCondition code="1 + 1e-8 == 1"/>'
          '<Inverter><ScriptCondition code="1 + 1e-6 == 1"/></Inverter>'),
    # 27.5: '..' joins a string with a number (std::to_string: integers plain, doubles %f)
    _case("concat_with_numbers", "<Script code=\"s := 'n=' .. 3; t := 'x=' .. 2.5; "
          "u := 7 .. '!'; w := 'v' .. (1 + 2)\"/>"
          "<ScriptCondition code=\"s == 'n=3' &amp;&amp; t == 'x=2.500000'\"/>"
          "<ScriptCondition code=\"u == '7!' &amp;&amp; w == 'v3.000000'\"/>"),
    # 27.7's other side: a double is cast to bool C-style (any non-zero is true)
    _case("condition_of_doubles", '<ScriptCondition code="2.0"/><ScriptCondition code="1 + 1"/>'
          '<ScriptCondition code="0.5"/><Inverter><ScriptCondition code="0.0"/></Inverter>'),
    # 22.F8: the largest 64-bit integer is a valid literal
    _case("int64_bounds_literal",
          '<Script code="x := 9223372036854775807; y := 0x7fffffffffffffff"/>'),
]


@oracle
@pytest.mark.parametrize("case", AGREED, ids=lambda case: case.name)
def test_same_as_btcpp(case: Case) -> None:
    btcpp, ours = compare(case)
    assert btcpp.statuses == ["SUCCESS"], f"BT.CPP {btcpp}"
    assert ours.statuses == btcpp.statuses, f"BT.CPP {btcpp}\nours   {ours}"
    assert ours.counts == btcpp.counts


def _btcpp_entry(tree: object, key: str, like: object) -> object:
    """An entry of BT.CPP's root blackboard, read as the type ours holds."""
    board = tree.root_blackboard()  # type: ignore[attr-defined]
    return board.get_string(key) if isinstance(like, str) else board.get_double(key)


@oracle
@pytest.mark.parametrize("code", [
    "x := 1; x = '2.5'", "x := 1 + 2 * 3 - 4 / 2", "x := 5 & 3 | 8", "x := 6 | 3 & 5",
    "s := 'n=' .. 3 .. 'm'", "s := 'x' .. 1.25", "x := 7; x /= 7", "a := 1; b := a; b += 1",
    "x := 1 == 1 == 1 == 0", "x := 0x10 + 0X1f", "x := ~5", "b := false; b = 1",
    "x := 0.1 + 0.2 == 0.3", "x := 3 < 2 < 1", "x := 1.5; x = 2",
])
def test_the_final_blackboard_is_btcpps(code: str) -> None:
    """Every entry the script leaves, compared with BT.CPP's (numbers as doubles)."""
    import behaviortreepy as bt  # noqa: PLC0415 - only where the oracle is installed

    script = f'<Script code="{escape(code)}"/>'
    tree = bt.BehaviorTreeFactory().create_tree_from_text(
        f'<root BTCPP_format="4"><BehaviorTree ID="Main">{script}</BehaviorTree></root>')
    tree.tick_once()
    assert run_ours(Case("values", script, ticks=1)).statuses == ["SUCCESS"]
    keys = sorted(tree.root_blackboard().get_keys())
    assert keys == sorted(compile_script(code).variables())
    for key in keys:
        ours = _entry(key)
        theirs = _btcpp_entry(tree, key, ours)
        assert (ours == theirs if isinstance(ours, str) else float(ours) == theirs), (  # type: ignore[arg-type]
            key, ours, theirs)


# --- scripts BT.CPP throws on: here the node fails, with the reason ---------------------------
THROWS = [
    # 27.6: arithmetic needs numbers; a string entry that spells one is still a string
    ("string_entry_plus_number", "<Script code=\"a := '12'; c := a + 1\"/>",
     "Operation not permitted", "'+' needs two numbers"),
    ("set_blackboard_string_plus_number",
     '<SetBlackboard value="12" output_key="a"/><Script code="c := a + 1"/>',
     "Operation not permitted", "'+' needs two numbers"),
    ("string_times_number", "<Script code=\"a := '12'; c := a * 2\"/>",
     "Operation not permitted", "'*' needs two numbers"),
    ("minus_string", "<Script code=\"a := '12'; c := -a\"/>", "Invalid operator for std::string",
     "'-' needs a number"),
    ("string_entry_plus_equals", "<Script code=\"a := '12'; a += 1\"/>",
     "non-numeric type", "'+' needs two numbers"),
    ("string_and_bitwise", "<Script code=\"c := '3' &amp; 1\"/>", "Operation not permitted",
     "'&' needs two numbers"),
    ("number_concat_number", '<Script code="c := 1 .. 2"/>', "not initialized",
     "'..' joins a string"),
    # 27.7: an integer other than 0 or 1 is not a boolean, nor is a string
    ("condition_of_integer_2", '<ScriptCondition code="2"/>',
     "Implicit casting to bool is not allowed", "Implicit casting to bool is not allowed"),
    ("condition_of_string", "<ScriptCondition code=\"'true'\"/>", "[std::string] and [bool]",
     "a string is not a boolean"),
    ("skip_if_integer_2", '<Sequence _skipIf="2"><A/></Sequence>',
     "Implicit casting to bool is not allowed", "Implicit casting to bool is not allowed"),
    ("logic_of_integer_2", '<Script code="c := 2 &amp;&amp; true"/>', "castable to bool",
     "Implicit casting to bool is not allowed"),
    ("not_of_string", "<Script code=\"c := !'x'\"/>", "Invalid operator for std::string",
     "'!' needs a number"),
    # both sides of && and || are evaluated, as in BT.CPP (no short circuit)
    ("logic_evaluates_both_sides", '<Script code="c := false &amp;&amp; missing"/>',
     "Variable not found: missing", "variable 'missing' is not on the blackboard"),
    # 22.F8: an integer entry holds 64 bits; a double beyond them is not whole-convertible
    ("integer_entry_takes_no_huge_double", '<Script code="x := 1; x = 1e300"/>',
     "can't be converted", "outside the 64-bit integer range"),
    ("large_integer_to_double", '<Script code="x := 0x7fffffffffffffff; y := x + 1"/>',
     "Loss of precision", "loses precision as a double"),
]


@oracle
@pytest.mark.parametrize(("body", "btcpp_says", "we_say"), [row[1:] for row in THROWS],
                         ids=[row[0] for row in THROWS])
def test_btcpp_throws_and_the_node_fails_with_the_reason(body: str, btcpp_says: str,
                                                         we_say: str) -> None:
    case = _case("throws", body)
    error = _btcpp_error(case)
    assert error is not None and btcpp_says in error, error
    ours = run_ours(case)
    assert ours.statuses == ["FAILURE"]
    assert ours.counts["A"] == (0, 0, 0)
    reason = blackboard.failure_reason()
    assert reason is not None and we_say in reason, reason
    assert not py_trees.blackboard.Blackboard.exists("/c")


# --- 4.10 only ---------------------------------------------------------------------------------
@oracle
def test_logical_and_binds_tighter_than_or_as_in_btcpp_4_10() -> None:
    """4.10: '||' has binding power 6 and '&&' 8 (src/script_parser.cpp:112-116), and
    tests/script_parser_test.cpp:595-596 expects `false || true && true` to be 1. 4.8.2 reads
    `&&` and `||` at one level, left to right: `true || false && false` is false there."""
    case = _case("logic_precedence", '<ScriptCondition code="true || false &amp;&amp; false"/>'
                 '<ScriptCondition code="false || true &amp;&amp; true"/>'
                 '<ScriptCondition code="false &amp;&amp; true || true"/>'
                 '<Inverter><ScriptCondition code="!(true || false &amp;&amp; false)"/>'
                 "</Inverter>")
    assert run_ours(case).statuses == ["SUCCESS"]
    assert run_btcpp(case).statuses == ["FAILURE"]  # 4.8.2


@oracle
def test_a_boolean_entry_takes_a_double_as_in_btcpp_4_10() -> None:
    """4.10: the literal `true` is the double 1.0 (src/script_parser.cpp:203), so `b := true`
    makes a double entry and `b = 0.5` is a plain double assignment. 4.8.2 made an integer
    entry and refuses the fraction."""
    case = _case("bool_takes_double", '<Script code="b := true; b = 0.5"/>'
                 '<ScriptCondition code="b == 0.5"/>')
    assert run_ours(case).statuses == ["SUCCESS"]
    assert _entry("b") == 0.5
    error = _btcpp_error(case)
    assert error is not None and "can't be converted" in error  # 4.8.2


def test_concat_sits_with_plus_as_in_btcpp_4_10() -> None:
    """4.10: '..' has the binding power of '+' and '-' (src/script_parser.cpp:132-136), left
    to right: `'a' .. 1 + 2` is `('a' .. 1) + 2`, a string plus a number, an error; and
    `1 + 2 .. 'b'` is `3.000000b` (1 + 2 is a double)."""
    env = _Env()
    assert run(compile_script("x := 1 + 2 .. 'b'"), env) == "3.000000b"
    with pytest.raises(ScriptRuntimeError, match="'\\+' needs two numbers"):
        run(compile_script("x := 'a' .. 1 + 2"), env)


def test_an_enum_name_is_a_double_as_in_btcpp_4_10() -> None:
    """4.10 reads an enum name as a double (operators.hpp, ExprName::evaluate: `Any(double(
    enum_ptr->second))`), so an enum of value 2 is a true condition, where the integer 2 is not
    a boolean."""
    env = _Env()
    env.enums = {"RED": 1, "BLUE": 2}
    assert to_bool(run(compile_script("BLUE"), env)) is True
    assert run(compile_script("x := BLUE; x = 0.5"), env) == 0.5
    with pytest.raises(ScriptRuntimeError, match="Implicit casting to bool is not allowed"):
        to_bool(run(compile_script("2"), env))


# --- 22.F8/F9: bounds -------------------------------------------------------------------------
def _tree(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "bounds.xml"
    path.write_text(f'<root BTCPP_format="4">\n  <BehaviorTree ID="Main">\n{body}\n'
                    "  </BehaviorTree>\n</root>\n")
    return path


@pytest.mark.parametrize("literal", ["0x" + "f" * 3700, "9223372036854775808", "1" * 5000])
def test_an_integer_literal_beyond_64_bits_is_refused_at_load(tmp_path: Path,
                                                              literal: str) -> None:
    path = _tree(tmp_path, f'    <Sequence>\n      <Script name="big" code="x := {literal}"/>\n'
                           "    </Sequence>")
    with pytest.raises(TreeError) as info:
        load_tree(path, palette={})
    problem = info.value.problems[0]
    assert (problem.file, problem.line) == (str(path), 4)
    assert "node 'big' (Script) port 'code'" in problem.message
    assert "64-bit" in problem.message


@oracle
def test_btcpp_also_refuses_a_literal_beyond_64_bits_at_load() -> None:
    case = _case("int64_overflow", '<Script code="x := 9223372036854775808"/>')
    with pytest.raises(RuntimeError):
        run_btcpp(case)


def test_a_string_beyond_the_bound_fails_the_script_node(tmp_path: Path) -> None:
    blackboard.reset()
    doublings = 25  # 2 ** 21 characters > 1 MiB
    path = _tree(tmp_path, '    <Sequence>\n      <Script code="s := \'ab\'"/>\n'
                 f'      <Repeat num_cycles="{doublings}"><Script name="grow" code="s := s .. s"/>'
                 "</Repeat>\n    </Sequence>")
    tree = load_tree(path, palette={})
    tick_once(tree.root)
    assert tree.root.status is py_trees.common.Status.FAILURE
    reason = blackboard.failure_reason()
    assert reason is not None and "grow" in reason
    assert f"the limit is {MAX_STRING_CHARS} characters" in reason
    assert len(_entry("s")) <= MAX_STRING_CHARS  # type: ignore[arg-type]


@pytest.mark.parametrize(("value", "why"), [
    (2 ** 63, "64-bit"), (-(2 ** 63) - 1, "64-bit"), ("x" * (MAX_STRING_CHARS + 1), "limit"),
])
def test_the_blackboard_refuses_values_beyond_the_bounds(value: object, why: str) -> None:
    with pytest.raises(blackboard.BlackboardTypeError, match=why):
        blackboard.validate("/anything", value)
    assert blackboard.validate("/anything", 2 ** 63 - 1) == 2 ** 63 - 1
    assert blackboard.validate("/anything", "x" * MAX_STRING_CHARS) == "x" * MAX_STRING_CHARS


# --- 22.F17a: long left-associative chains ----------------------------------------------------
class _Env:
    enums: dict[str, int] = {}

    def __init__(self) -> None:
        self.values: dict[str, object] = {}

    def exists(self, name: str) -> bool:
        return name in self.values

    def read(self, name: str) -> object:
        return self.values[name]

    def write(self, name: str, value: object) -> None:
        self.values[name] = value


@pytest.mark.parametrize(("text", "expected"), [
    ("1" + " + 1" * 5000, 5001), ("100000" + " - 1" * 5000, 95000), ("1" + " * 1" * 5000, 1),
    ("'a'" + " .. 'a'" * 5000, "a" * 5001), ("true" + " && true" * 5000, True),
    ("false" + " || false" * 5000, False), ("1" + " < 2" * 5000, False),
    ("1" + " | 1" * 5000, 1), ("2" + " & 3" * 5000, 2),
])
def test_long_chains_run_without_recursion(text: str, expected: object) -> None:
    env = _Env()
    assert run(compile_script(f"x := {text}"), env) == expected


def test_a_script_of_a_thousand_terms_runs_in_a_tree(tmp_path: Path) -> None:
    blackboard.reset()
    path = _tree(tmp_path, f'    <Script code="x := {"+".join(["1"] * 3000)}"/>')
    tree = load_tree(path, palette={})
    tick_once(tree.root)
    assert tree.root.status is py_trees.common.Status.SUCCESS
    assert _entry("x") == 3000


def test_deep_nesting_is_still_refused_at_load(tmp_path: Path) -> None:
    with pytest.raises(ScriptError, match=f"nested deeper than {MAX_DEPTH} levels"):
        compile_script("x := " + "(1 + " * 1000 + "1" + ")" * 1000)
    path = _tree(tmp_path, '    <Sequence>\n      <Script name="deep" code="x := '
                 + "-(" * 500 + "1" + ")" * 500 + '"/>\n    </Sequence>')
    with pytest.raises(TreeError) as info:
        load_tree(path, palette={})
    assert (info.value.problems[0].file, info.value.problems[0].line) == (str(path), 4)
