"""Differential conformance: each case is ticked in BehaviorTree.CPP (behaviortreepy) and here.

For every case the per-tick root status and every scripted leaf's (starts, ticks, halts) must be
equal. How time is made fair: see ``tests/btcpp_oracle.py`` (timed cases tick on a fixed
wall-clock schedule in BT.CPP and on the robot clock here; durations sit half a period from any
tick). TryCatch is newer than the BT.CPP in behaviortreepy: it is checked against BT.CPP's
documented semantics in ``test_trycatch_documented_semantics`` instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest
from btcpp_oracle import PERIOD_S, Case, btcpp_available, compare, run_btcpp, run_ours

from py_trees_btcpp.nodes.base import PortedBehaviour
from py_trees_btcpp.nodes.control import BTCPP_BUILTINS

pytestmark = pytest.mark.skipif(not btcpp_available(),
                                reason="behaviortreepy (the BT.CPP oracle) is not installed")

HALF = int(PERIOD_S * 1000 / 2)  # ms
def _ms(periods: float) -> int:
    return int(periods * PERIOD_S * 1000)


CASES: list[Case] = [
    # --- Sequence family -------------------------------------------------------------------
    Case("sequence_resumes", "<Sequence><A/><B/><C/></Sequence>",
         {"A": "S", "B": "R,S", "C": "F,S"}, 4, nodes=("Sequence",)),
    Case("sequence_failure_restarts", "<Sequence><A/><B/></Sequence>",
         {"A": "S", "B": "F,S"}, 3, nodes=("Sequence",)),
    Case("async_sequence_yields", "<AsyncSequence><A/><B/><C/></AsyncSequence>",
         {"A": "S", "B": "S", "C": "F,S"}, 5, nodes=("AsyncSequence",)),
    Case("sequence_with_memory_failure", "<SequenceWithMemory><A/><B/><C/></SequenceWithMemory>",
         {"A": "S", "B": "F,S", "C": "R,S"}, 5, nodes=("SequenceWithMemory",)),
    Case("reactive_sequence_halts_later",
         "<ReactiveSequence><A/><B/></ReactiveSequence>",
         {"A": "S,S,F,S", "B": "R"}, 5, nodes=("ReactiveSequence",)),
    Case("reactive_sequence_success", "<ReactiveSequence><A/><B/></ReactiveSequence>",
         {"A": "S", "B": "R,S"}, 3, nodes=("ReactiveSequence",)),
    # --- Fallback family -------------------------------------------------------------------
    Case("fallback_resumes", "<Fallback><A/><B/><C/></Fallback>",
         {"A": "F", "B": "R,F", "C": "S,F"}, 4, nodes=("Fallback",)),
    Case("async_fallback_yields", "<AsyncFallback><A/><B/><C/></AsyncFallback>",
         {"A": "F", "B": "F", "C": "S"}, 4, nodes=("AsyncFallback",)),
    Case("reactive_fallback_preempts", "<ReactiveFallback><A/><B/></ReactiveFallback>",
         {"A": "F,F,S,F", "B": "R"}, 5, nodes=("ReactiveFallback",)),
    # --- Parallel --------------------------------------------------------------------------
    Case("parallel_all_succeed", "<Parallel><A/><B/><C/></Parallel>",
         {"A": "S", "B": "R,S", "C": "R,R,S"}, 4, nodes=("Parallel",)),
    Case("parallel_counts", '<Parallel success_count="1" failure_count="2"><A/><B/><C/></Parallel>',
         {"A": "R,R,F", "B": "F", "C": "R"}, 4, nodes=("Parallel",)),
    Case("parallel_success_count", '<Parallel success_count="2"><A/><B/><C/></Parallel>',
         {"A": "R,S", "B": "R", "C": "S"}, 3, nodes=("Parallel",)),
    Case("parallel_all", '<ParallelAll max_failures="2"><A/><B/><C/></ParallelAll>',
         {"A": "F", "B": "R,F", "C": "R,R,S"}, 4, nodes=("ParallelAll",)),
    Case("parallel_all_success", "<ParallelAll><A/><B/></ParallelAll>",
         {"A": "S", "B": "R,S"}, 3, nodes=("ParallelAll",)),
    # --- IfThenElse / WhileDoElse / Switch -------------------------------------------------
    Case("if_then_else", "<IfThenElse><A/><B/><C/></IfThenElse>",
         {"A": "R,S,F", "B": "R,S", "C": "S"}, 5, nodes=("IfThenElse",)),
    # A condition (BT.CPP ticks a condition afresh each time): with a stateful action as the
    # condition BT.CPP does not reset it after FAILURE, so it stays FAILURE for good; we reset
    # it (test_if_then_else_resets_a_failed_condition).
    Case("if_then_no_else", "<IfThenElse><A/><B/></IfThenElse>",
         {"A": "F,S", "B": "S"}, 3, nodes=("IfThenElse",), sync=("A",)),
    Case("while_do_else", "<WhileDoElse><A/><B/><C/></WhileDoElse>",
         {"A": "S,S,F,F,S", "B": "R", "C": "R,S"}, 6, nodes=("WhileDoElse",), sync=("A",)),
    *(Case(f"switch{n}", (f'<Sequence><Script code="v:=\'{n}\'"/><Switch{n} variable="{{v}}" '
                          + " ".join(f'case_{i}="{i}"' for i in range(1, n + 1)) + ">"
                          + "".join(f"<L{i}/>" for i in range(1, n + 2))
                          + f"</Switch{n}></Sequence>"),
           {f"L{i}": ("R,S" if i == n else "S") for i in range(1, n + 2)}, 3,
           nodes=(f"Switch{n}",)) for n in range(2, 7)),
    Case("switch_default_and_numbers",
         '<Sequence><Script code="v:=2.0"/><Switch3 variable="{v}" case_1="1" case_2="2" '
         'case_3="3"><A/><B/><C/><D/></Switch3><Script code="v:=9"/>'
         '<Switch2 variable="{v}" case_1="1" case_2="2"><A/><B/><C/></Switch2></Sequence>',
         {"A": "S", "B": "S", "C": "S", "D": "S"}, 2, nodes=("Switch2", "Switch3")),
    # --- decorators ------------------------------------------------------------------------
    Case("inverter", "<Sequence><Inverter><A/></Inverter><Inverter><B/></Inverter></Sequence>",
         {"A": "R,F", "B": "F,S"}, 4, nodes=("Inverter",)),
    Case("force_success_failure",
         "<Sequence><ForceSuccess><A/></ForceSuccess><ForceFailure><B/></ForceFailure></Sequence>",
         {"A": "F", "B": "R,S"}, 3, nodes=("ForceSuccess", "ForceFailure")),
    Case("keep_running", "<KeepRunningUntilFailure><A/></KeepRunningUntilFailure>",
         {"A": "S,R,S,F"}, 4, nodes=("KeepRunningUntilFailure",)),
    Case("repeat_instant", '<Repeat num_cycles="3"><A/></Repeat>', {"A": "S"}, 3,
         nodes=("Repeat",)),
    Case("repeat_running_child", '<Repeat num_cycles="3"><A/></Repeat>',
         {"A": "R,S,R,S,R,S"}, 5, nodes=("Repeat",)),
    Case("repeat_failure", '<Repeat num_cycles="5"><A/></Repeat>', {"A": "S,S,F"}, 3,
         nodes=("Repeat",)),
    Case("repeat_zero", '<Sequence><Repeat num_cycles="0"><A/></Repeat><B/></Sequence>',
         {"A": "S", "B": "S"}, 2, nodes=("Repeat",)),
    Case("retry_instant", '<RetryUntilSuccessful num_attempts="3"><A/></RetryUntilSuccessful>',
         {"A": "F,F,S,F,F,F"}, 3, nodes=("RetryUntilSuccessful",)),
    Case("retry_running", '<RetryUntilSuccessful num_attempts="2"><A/></RetryUntilSuccessful>',
         {"A": "R,F,R,F,S"}, 5, nodes=("RetryUntilSuccessful",)),
    Case("retry_zero", '<Fallback><RetryUntilSuccessful num_attempts="0"><A/>'
         "</RetryUntilSuccessful><B/></Fallback>", {"A": "S", "B": "S"}, 1,
         nodes=("RetryUntilSuccessful",)),
    Case("run_once_skips", "<Sequence><RunOnce><A/></RunOnce><B/></Sequence>",
         {"A": "R,F", "B": "S"}, 4, nodes=("RunOnce",)),
    Case("run_once_then_repeat", '<RunOnce then_skip="false"><A/></RunOnce>',
         {"A": "R,F"}, 4, nodes=("RunOnce",)),
    Case("run_once_alone", "<RunOnce><A/></RunOnce>", {"A": "S"}, 3, nodes=("RunOnce",)),
    Case("precondition", '<Sequence><Script code="n:=0"/>'
         '<Precondition if="n &lt; 1" else="SUCCESS">'
         '<Sequence><A/><Script code="n+=1"/></Sequence></Precondition><B/></Sequence>',
         {"A": "R,S", "B": "S"}, 4, nodes=("Precondition",)),
    Case("precondition_running_child",
         '<ReactiveSequence><Script code="go:=false"/><Precondition if="go" else="FAILURE">'
         "<A/></Precondition></ReactiveSequence>", {"A": "S"}, 2, nodes=("Precondition",)),
    Case("precondition_else_running",
         '<Precondition if="false" else="RUNNING"><A/></Precondition>', {"A": "S"}, 2,
         nodes=("Precondition",)),
    Case("loop_int", '<LoopInt queue="1;2;3" value="{v}"><A/></LoopInt>', {"A": "S,R,S,S"}, 6,
         nodes=("LoopInt",)),
    Case("loop_double_failure", '<LoopDouble queue="0.5;1.5" value="{v}"><A/></LoopDouble>',
         {"A": "S,F,S"}, 3, nodes=("LoopDouble",)),
    Case("loop_string_empty", '<LoopString queue="a;b" if_empty="FAILURE" value="{v}"><A/>'
         "</LoopString>", {"A": "S"}, 3, nodes=("LoopString",)),
    Case("loop_bool_value", '<Sequence><LoopBool queue="true;false" value="{v}">'
         '<ScriptCondition code="v == true"/></LoopBool><A/></Sequence>', {"A": "S"}, 3,
         nodes=("LoopBool", "ScriptCondition")),
    Case("skip_unless_updated",
         '<Sequence><SkipUnlessUpdated entry="x"><A/></SkipUnlessUpdated>'
         '<Script code="x:=1"/><SkipUnlessUpdated entry="{x}"><B/></SkipUnlessUpdated>'
         '<SkipUnlessUpdated entry="{x}"><C/></SkipUnlessUpdated></Sequence>',
         {"A": "S", "B": "R,S", "C": "S"}, 3, nodes=("SkipUnlessUpdated",)),
    Case("wait_value_update",
         '<ReactiveFallback><WaitValueUpdate entry="{x}"><A/></WaitValueUpdate>'
         "<Sequence><B/><Script code=\"x:=1\"/></Sequence></ReactiveFallback>",
         {"A": "F", "B": "F,F,S,F"}, 5, nodes=("WaitValueUpdate",)),
    Case("was_entry_updated",
         '<Sequence><ForceSuccess><WasEntryUpdated entry="x"/></ForceSuccess>'
         '<Script code="x:=1"/><WasEntryUpdated entry="{x}"/><A/>'
         '<Inverter><WasEntryUpdated entry="x"/></Inverter></Sequence>',
         {"A": "S"}, 2, nodes=("WasEntryUpdated",)),
    # --- leaves ----------------------------------------------------------------------------
    Case("always", "<Fallback><AlwaysFailure/><Sequence><AlwaysSuccess/><A/></Sequence>"
         "</Fallback>", {"A": "S"}, 1, nodes=("AlwaysSuccess", "AlwaysFailure")),
    Case("set_blackboard",
         '<Sequence><SetBlackboard value="42" output_key="k"/>'
         '<ScriptCondition code="k == 42"/><Script code="name:=\'k\'"/>'
         '<SetBlackboard value="7" output_key="{name}"/><ScriptCondition code="k == 7"/>'
         "<A/></Sequence>", {"A": "S"}, 1, nodes=("SetBlackboard", "Script")),
    Case("unset_blackboard",
         '<Sequence><Script code="x:=1"/><UnsetBlackboard key="x"/>'
         '<SkipUnlessUpdated entry="x"><A/></SkipUnlessUpdated><B/></Sequence>',
         {"A": "S", "B": "S"}, 1, nodes=("UnsetBlackboard",)),
    Case("subtree", "<Sequence><SubTree ID=\"Inner\" _autoremap=\"true\"/><A/></Sequence>"
         "</BehaviorTree><BehaviorTree ID=\"Inner\"><Sequence><B/>"
         "<Script code=\"x:=3\"/></Sequence>", {"A": "S", "B": "R,S"}, 3, nodes=("SubTree",)),
    # --- timed (wall clock there, robot clock here) ----------------------------------------
    Case("timeout_fires", f'<Timeout msec="{_ms(2) + HALF}"><A/></Timeout>', {"A": "R"}, 5,
         timed=True, nodes=("Timeout",)),
    Case("timeout_zero_never", '<Timeout msec="0"><A/></Timeout>', {"A": "R,R,R,S"}, 4,
         nodes=("Timeout",)),
    Case("timeout_child_done", f'<Timeout msec="{_ms(3) + HALF}"><A/></Timeout>',
         {"A": "R,S"}, 3, timed=True, nodes=("Timeout",)),
    Case("delay", f'<Delay delay_msec="{_ms(1) + HALF}"><A/></Delay>', {"A": "R,S"}, 5,
         timed=True, nodes=("Delay",)),
    Case("sleep", f'<Sequence><Sleep msec="{_ms(1) + HALF}"/><A/></Sequence>', {"A": "S"}, 4,
         timed=True, nodes=("Sleep",)),
    Case("sleep_zero", '<Sequence><Sleep msec="0"/><A/></Sequence>', {"A": "S"}, 1,
         nodes=("Sleep",)),
]

# --- the script language and the eight pre/post attributes ----------------------------------
SCRIPT_CASES: list[Case] = [
    Case("script_arithmetic",
         '<Sequence><Script code="a:=5/2; b:=1+2*3; c:=(10-3)-2; d:=-3; e:=0x10; f:=2.5e1"/>'
         '<ScriptCondition code="a==2.5 &amp;&amp; b==7 &amp;&amp; c==5 &amp;&amp; d==-3"/>'
         '<ScriptCondition code="e==16 &amp;&amp; f==25"/><A/></Sequence>', {"A": "S"}, 1),
    # && over || (4.10's precedence, where 4.8.2 differs): test_btcpp_script_conformance.py
    Case("script_comparisons",
         '<Sequence><ScriptCondition code="1 &lt; 2 &amp;&amp; 2 &lt;= 2 &amp;&amp; 3 &gt; 2 '
         '&amp;&amp; 3 &gt;= 3 &amp;&amp; 1 != 2"/><ScriptCondition code="\'3\' == 3"/>'
         "<A/></Sequence>", {"A": "S"}, 1),
    Case("script_strings_ternary",
         '<Sequence><Script code="s:=\'ab\' + \'cd\'; t:=\'x\' .. \'y\'; '
         'u:= (s==\'abcd\') ? 1 : 2"/><ScriptCondition code="t==\'xy\' &amp;&amp; u==1"/>'
         "<A/></Sequence>", {"A": "S"}, 1),
    Case("script_compound",
         '<Sequence><Script code="x:=1"/><Script code="x+=2; y:=x; x*=3; x-=1; x/=2"/>'
         '<ScriptCondition code="x==4 &amp;&amp; y==3"/><A/></Sequence>', {"A": "S"}, 1),
    Case("script_bitwise",
         '<Sequence><ScriptCondition code="(5 &amp; 3) == 1 &amp;&amp; (5 | 3) == 7 '
         '&amp;&amp; (5 ^ 3) == 6"/><A/></Sequence>', {"A": "S"}, 1),
    Case("script_condition_false", '<Fallback><ScriptCondition code="1 &gt; 2"/><A/></Fallback>',
         {"A": "S"}, 1),
    Case("pre_failure_success_if",
         '<Sequence><Script code="f:=true; s:=false"/><Fallback><A _failureIf="f"/>'
         '<B _successIf="!s"/></Fallback><C/></Sequence>', {"A": "S", "B": "F", "C": "S"}, 2),
    Case("pre_skip_if", '<Sequence><Script code="c:=true"/><A _skipIf="c"/><B/></Sequence>',
         {"A": "S", "B": "S"}, 2),
    Case("pre_all_skipped", "<Sequence><A _skipIf=\"true\"/><B _skipIf=\"true\"/></Sequence>",
         {"A": "S", "B": "S"}, 2),
    Case("pre_while_halts",
         '<Sequence><Script code="c:=true"/><Sequence _while="c"><A/><Script code="c:=false"/>'
         "<B/></Sequence></Sequence>", {"A": "R,S", "B": "R"}, 4),
    Case("post_on_success_failure",
         '<Sequence><Script code="n:=0; m:=0"/><ForceSuccess><A _onFailure="m:=1" '
         '_post="n+=1"/></ForceSuccess><B _onSuccess="n+=10" _post="n+=1"/>'
         '<ScriptCondition code="n==12 &amp;&amp; m==1"/><C/></Sequence>',
         {"A": "R,F", "B": "R,S", "C": "S"}, 4),
    Case("post_on_halted",
         '<Sequence><Script code="h:=0"/><ReactiveSequence><Inverter><D/></Inverter>'
         '<A _onHalted="h:=1"/></ReactiveSequence></Sequence><B _skipIf="h != 1"/>',
         {"A": "R", "B": "S", "D": "F,F,S"}, 3),
]


def _wrap_onhalted(case: Case) -> Case:
    # post_on_halted needs two roots under a Sequence
    if case.name != "post_on_halted":
        return case
    xml = ('<Sequence><Script code="h:=0"/><Fallback><ReactiveSequence><Inverter><D/></Inverter>'
           '<A _onHalted="h:=1"/></ReactiveSequence><B _skipIf="h != 1"/></Fallback></Sequence>')
    return Case(case.name, xml, case.leaves, case.ticks)


SCRIPT_CASES = [_wrap_onhalted(case) for case in SCRIPT_CASES]


@pytest.mark.parametrize("case", CASES + SCRIPT_CASES, ids=lambda case: case.name)
def test_same_as_btcpp(case: Case) -> None:
    btcpp, ours = compare(case)
    assert ours.statuses == btcpp.statuses, f"BT.CPP {btcpp}\nours   {ours}"
    assert ours.counts == btcpp.counts, f"BT.CPP {btcpp}\nours   {ours}"


def test_every_builtin_is_covered() -> None:
    covered = {node for case in CASES for node in case.nodes} | {"TryCatch"}
    assert sorted(set(BTCPP_BUILTINS) - covered) == []
    assert len(BTCPP_BUILTINS) == 42


def test_arithmetic_is_left_associative_as_fixed_in_btcpp() -> None:
    """behaviortreepy's BT.CPP reads 10-3-2 as 10-(3-2) = 9 (BT.CPP issue #1029, fixed by PR
    #1069 to left-to-right). We follow the fix: the one script difference, shown here."""
    case = Case("associativity", '<Sequence><Script code="x:=10-3-2; y:=8/4/2"/>'
                '<ScriptCondition code="x==5 &amp;&amp; y==1"/><A/></Sequence>', {"A": "S"}, 1)
    btcpp, ours = compare(case)
    assert ours.statuses == ["SUCCESS"]
    assert btcpp.statuses == ["FAILURE"]  # 9 and 4 there: update this test when BT.CPP is


@pytest.mark.parametrize(("code", "refused"), [
    ("x:=3; x/=2", True), ("x:=3; x+=0.5", True), ("x:=3; x=0.5", True), ("x:=3; x:=0.5", True),
    ("x:=3; x/=3", False), ("x:=3; x+=1.0", False), ("x:=3; x=2.0", False),
    ("x:=3.5; x=2", False), ("x:=3.5; x/=2", False),
    ("s:='a'; s=1", True), ("s:='a'; s:=2", True), ("s:='a'; s=true", True),
    ("s:='a'; s='b'", False), ("x:=1; x='a'", True), ("x:=1; x='5'", False),
    ("y:=1.5; y='z'", True), ("b:=true; b=0", False),  # b=0.5: 4.10, script conformance
    ("y:=1.5; y=true", False),
])
def test_an_entry_keeps_its_type_as_in_btcpp(code: str, refused: bool) -> None:
    """BT.CPP fixes an entry's type at its first write: a fraction into an integer entry, a
    number into a string entry, a non-number into a number entry are errors there (an
    exception out of the tick) and here (the Script node fails)."""
    case = Case("int_entry", f'<Sequence><Script code="{code}"/><A/></Sequence>', {"A": "S"}, 1)
    try:
        btcpp_refused = run_btcpp(case).statuses != ["SUCCESS"]
    except RuntimeError:
        btcpp_refused = True
    assert btcpp_refused is refused
    assert (run_ours(case).statuses == ["FAILURE"]) is refused


def test_if_then_else_resets_a_failed_condition() -> None:
    """With two children and a failing *stateful* condition, BT.CPP's IfThenElse returns FAILURE
    without resetting the condition, which then answers FAILURE forever without running. We
    reset it: the condition runs again on the next tick (as a BT.CPP condition node would)."""
    case = Case("if_stateful", "<IfThenElse><A/><B/></IfThenElse>", {"A": "F,S", "B": "S"}, 3)
    btcpp, ours = compare(case)
    assert btcpp.statuses == ["FAILURE", "FAILURE", "FAILURE"]
    assert btcpp.counts["A"] == (1, 1, 0)
    assert ours.statuses == ["FAILURE", "SUCCESS", "SUCCESS"]
    assert ours.counts["A"] == (3, 3, 0)


def test_trycatch_documented_semantics() -> None:
    """BT.CPP 4.9's TryCatch (newer than behaviortreepy's BT.CPP), by its documented rules:
    the try children run as a Sequence; a failure halts them and runs the catch child; the node
    then returns FAILURE whatever the catch returned; all try children succeed -> SUCCESS."""
    trace = run_ours(Case("trycatch", "<TryCatch><A/><B/><C/></TryCatch>",
                          {"A": "S", "B": "R,F,S", "C": "R,S"}, 5))
    assert trace.statuses == ["RUNNING", "RUNNING", "FAILURE", "SUCCESS", "SUCCESS"]
    assert trace.counts == {"A": (3, 3, 0), "B": (3, 4, 0), "C": (1, 2, 0)}


def _result(case: Case, run: object) -> list[str] | str:
    """A run's statuses, or "error" when it raised (BT.CPP throws where we fail a node)."""
    try:
        statuses = run(case).statuses  # type: ignore[operator]
    except RuntimeError:
        return "error"
    return statuses if statuses != ["FAILURE"] else "error"


# --- subtrees: _autoremap never remaps a private key (one starting with '_') ----------------
_INNER = '</BehaviorTree><BehaviorTree ID="Inner">'


def test_autoremap_keeps_a_subtree_private_key_inside() -> None:
    """The subtree's ``_p := 1`` stays in the subtree: the parent's ``_p`` is still 0, while
    the public ``q`` reaches the parent (BT.CPP src/blackboard.cpp: IsPrivateKey)."""
    case = Case("autoremap_private_write",
                '<Sequence><Script code="_p:=0; q:=0"/><SubTree ID="Inner" _autoremap="true"/>'
                '<ScriptCondition code="_p == 0 &amp;&amp; q == 1"/><A/></Sequence>'
                + _INNER + '<Script code="_p:=1; q:=1"/>', {"A": "S"}, 1)
    btcpp, ours = compare(case)
    assert btcpp.statuses == ["SUCCESS"]
    assert ours.statuses == btcpp.statuses and ours.counts == btcpp.counts


def test_autoremap_does_not_show_a_parent_private_key() -> None:
    """Reading the parent's ``_h`` from an autoremapped subtree fails there (BT.CPP throws:
    no such entry), while reading the public ``h`` works."""
    def case(key: str) -> Case:
        return Case(f"autoremap_read_{key}",
                    f'<Sequence><Script code="{key}:=5"/><SubTree ID="Inner" _autoremap="true"/>'
                    f'<A/></Sequence>{_INNER}<ScriptCondition code="{key} == 5"/>',
                    {"A": "S"}, 1)
    assert _result(case("_h"), run_btcpp) == "error"
    assert _result(case("_h"), run_ours) == "error"
    assert _result(case("h"), run_btcpp) == _result(case("h"), run_ours) == ["SUCCESS"]


# --- Switch: cases as written, numbers as std::from_chars reads them, scripting enums ---------
@pytest.mark.parametrize(("variable", "case", "matches", "same_in_482"), [
    ("b", " b", False, True), ("b", "b ", False, True), (" b", " b", True, True),
    ("5", "5.0", True, True), ("-7", "-7.0", True, True), ("0.1", "0.10000001", True, True),
    ("1e2", "100", True, True), ("x", "y", False, True),
    # 4.8.2 read numbers with std::stoi/stod, which skip spaces and stop at junk; 4.10 does not
    ("5", "+5", False, False), ("5", " 5", False, False), ("5abc", "5", False, False),
])
def test_switch_compares_cases_as_btcpp(variable: str, case: str, matches: bool,
                                        same_in_482: bool) -> None:
    """BT.CPP 4.10 compares text exactly (no trimming), then as numbers read by
    std::from_chars over the whole text (src/controls/switch_node.cpp; tests/gtest_switch.cpp
    RejectsTrailingCharacters: "5 " and "5abc" do not match "5"). Where behaviortreepy's 4.8.2
    agrees, the whole trace is compared with it too."""
    xml = (f'<Sequence><Script code="v:=\'{variable}\'"/>'
           f'<Switch2 variable="{{v}}" case_1="{case}" case_2="zzz"><A/><B/><C/></Switch2>'
           "</Sequence>")
    btcpp, ours = compare(Case("switch_text", xml, {"A": "S", "B": "S", "C": "S"}, 1))
    assert ours.counts["A"] == ((1, 1, 0) if matches else (0, 0, 0))
    assert (ours.counts == btcpp.counts) is same_in_482, f"BT.CPP {btcpp}\nours   {ours}"


def test_switch_matches_a_scripting_enum(tmp_path: Path) -> None:
    """BT.CPP 4.10's Switch reads a registered enum name as its number on either side
    (details::CheckStringEquality looks the text up in the enums first), so case_2="GREEN"
    matches a variable 2 and a variable "GREEN". behaviortreepy cannot register enums."""
    from py_trees_btcpp import blackboard  # noqa: PLC0415
    from py_trees_btcpp.nodes.control_base import outcome_of, tick_once  # noqa: PLC0415
    from py_trees_btcpp.trees import load_tree  # noqa: PLC0415

    for value in ("2", "'GREEN'"):
        blackboard.reset()
        path = tmp_path / "enum_switch.xml"
        path.write_text(Case("enum_switch", (
            f'<Sequence><Script code="v:={value}"/><Switch2 variable="{{v}}" case_1="RED" '
            'case_2="GREEN"><AlwaysFailure/><AlwaysSuccess/><AlwaysFailure/></Switch2>'
            "</Sequence>")).document())
        tree = load_tree(path, enums={"RED": 1, "GREEN": 2})
        tick_once(tree.root)
        assert outcome_of(tree.root).name == "SUCCESS", value


# --- LoopInt/LoopDouble/LoopString over a text entry ------------------------------------------
@pytest.mark.parametrize(("tag", "text", "last"), [
    ("LoopInt", "4;5;6", "6"), ("LoopDouble", "0.5;1.5;2.5", "2.5"),
    ("LoopString", "a;b;c", "'c'"),
])
def test_a_loop_over_a_text_entry_leaves_it_whole(tag: str, text: str, last: str) -> None:
    """BT.CPP 4.10 parses a text entry into a private queue each time the loop starts
    (include/behaviortree_cpp/decorators/loop_node.h, "Accept string values", BT.CPP issue #1065):
    the entry stays the text, so a second loop over it iterates again. behaviortreepy's 4.8.2
    predates this and runs these loops otherwise."""
    xml = (f'<Sequence><Script code="q:=\'{text}\'"/>'
           f'<{tag} queue="{{q}}" value="{{v}}"><A/></{tag}>'
           f'<{tag} queue="{{q}}" value="{{v}}"><Sequence><B/>'
           f'<Script code="last:=v"/></Sequence></{tag}>'
           f'<ScriptCondition code="q == \'{text}\' &amp;&amp; last == {last}"/><C/>'
           "</Sequence>")
    trace = run_ours(Case("loop_text_entry", xml, {"A": "S", "B": "S", "C": "S"}, 7))
    assert trace.counts == {"A": (3, 3, 0), "B": (3, 3, 0), "C": (1, 1, 0)}
    assert trace.statuses == ["RUNNING"] * 6 + ["SUCCESS"]


# --- trees BT.CPP accepts that strict XML or a strict reader would not ------------------------
@dataclass(frozen=True)
class RawCase(Case):
    """A case whose whole file is ``xml`` (for what lies outside ``<BehaviorTree>``)."""

    warns: bool = True  # loads here with a warning (lenient input), not silently

    def document(self) -> str:
        return self.xml


def _main(body: str, extra: str = "", root: str = 'BTCPP_format="4" ') -> str:
    return (f'<root {root}main_tree_to_execute="Main">\n<BehaviorTree ID="Main">\n{body}\n'
            f"</BehaviorTree>\n{extra}</root>\n")


_SUB = '<BehaviorTree ID="Sub"><Sequence><B/><Script code="r:=69; state:=1"/></Sequence>' \
       "</BehaviorTree>\n"
LENIENT_CASES: list[RawCase] = [
    # BT.CPP's tutorial t09 writes scripts with a bare && and <
    RawCase("bare_ampersand_and_less_than", _main(
        '<Sequence><Script code="n:=1; ok:= n<2 && n>0"/><ScriptCondition code="ok && n<2"/>'
        "<A/></Sequence>"), {"A": "S"}, 1),
    RawCase("text_in_tree_and_before_root", "exported by a tool\n" + _main(
        "a note & more <Sequence><A/></Sequence>"), {"A": "S"}, 1),
    RawCase("no_format", _main("<A/>", root=""), {"A": "R,S"}, 2),
    RawCase("subtree_attribute_never_used", _main(
        '<Sequence><SubTree ID="Sub" unused="1"/><A/></Sequence>', _SUB), {"A": "S", "B": "S"},
        1),
    # BT.CPP's tutorial t14: an output's model default is the key an instance writes
    RawCase("subtree_model_output_default", _main(
        '<Sequence><SubTree ID="Sub" state="{s}"/><ScriptCondition code="o == 69 &amp;&amp; '
        's == 1"/><A/></Sequence>', _SUB + '<TreeNodesModel><SubTree ID="Sub">'
        '<output_port name="r" default="{o}"/><output_port name="state"/></SubTree>'
        "</TreeNodesModel>\n"), {"A": "S", "B": "S"}, 1, warns=False),
    RawCase("twin_names_and_slash", _main(
        '<Sequence><A name="x"/><B name="x"/><AlwaysSuccess name="a/b"/></Sequence>'),
        {"A": "S", "B": "R,S"}, 2),
    RawCase("exported_model_types_and_unknown_node_model", _main(
        "<A/>", '<TreeNodesModel><Action ID="NotRegistered"><input_port name="g" '
        'type="std::vector&lt;double, std::allocator&lt;double&gt; &gt;"/></Action>'
        '<SubTree ID="Main"><input_port name="s" type="BT::NodeStatus" default="SUCCESS"/>'
        "</SubTree></TreeNodesModel>\n"), {"A": "S"}, 1),
]


@pytest.mark.parametrize("case", LENIENT_CASES, ids=lambda case: case.name)
def test_what_btcpp_accepts_loads_with_a_warning_and_runs_the_same(case: RawCase,
                                                                   tmp_path: Path) -> None:
    from py_trees_btcpp.trees import load_tree  # noqa: PLC0415

    btcpp, ours = compare(case)
    assert ours.statuses == btcpp.statuses, f"BT.CPP {btcpp}\nours   {ours}"
    assert ours.counts == btcpp.counts, f"BT.CPP {btcpp}\nours   {ours}"
    path = tmp_path / "case.xml"
    path.write_text(case.document())
    palette = {tag: type(tag, (PortedBehaviour,), {}) for tag in case.leaves}
    assert bool(load_tree(path, palette=palette).warnings) is case.warns


REFUSED_CASES: list[RawCase] = [
    RawCase("two_async_children_of_a_reactive_sequence", _main(
        "<ReactiveSequence><AsyncSequence><A/><B/></AsyncSequence>"
        "<AsyncSequence><A/><B/></AsyncSequence></ReactiveSequence>"), {"A": "S", "B": "S"}),
    RawCase("two_tree_node_models", _main("<A/>", "<TreeNodesModel/><TreeNodesModel/>\n"),
            {"A": "S"}),
    RawCase("model_output_without_default", _main(
        '<SubTree ID="Sub"/>', _SUB + '<TreeNodesModel><SubTree ID="Sub">'
        '<output_port name="r"/></SubTree></TreeNodesModel>\n'), {"B": "S"}),
    RawCase("text_after_root", _main("<A/>") + "trailer\n", {"A": "S"}),
]


@pytest.mark.parametrize("case", REFUSED_CASES, ids=lambda case: case.name)
def test_what_btcpp_refuses_is_refused(case: RawCase) -> None:
    from py_trees_btcpp.trees import TreeError  # noqa: PLC0415

    with pytest.raises(RuntimeError):
        run_btcpp(case)
    with pytest.raises(TreeError):
        run_ours(case)


# --- the built-ins' corners: RUNNING children, halts mid-run, SKIPPED children ---------------
# Each wrapper holds "{c}" where the child under test goes; composites have a second child D.
_DECORATORS: dict[str, str] = {
    "Inverter": "<Inverter>{c}</Inverter>",
    "ForceSuccess": "<ForceSuccess>{c}</ForceSuccess>",
    "ForceFailure": "<ForceFailure>{c}</ForceFailure>",
    "KeepRunningUntilFailure": "<KeepRunningUntilFailure>{c}</KeepRunningUntilFailure>",
    "Repeat": '<Repeat num_cycles="2">{c}</Repeat>',
    "RetryUntilSuccessful": '<RetryUntilSuccessful num_attempts="2">{c}</RetryUntilSuccessful>',
    "RunOnce": "<RunOnce>{c}</RunOnce>",
    "Precondition": '<Precondition if="true" else="FAILURE">{c}</Precondition>',
    "Timeout": '<Timeout msec="100000">{c}</Timeout>',  # never fires within the case
    "LoopInt": '<LoopInt queue="1;2" value="{{v}}">{c}</LoopInt>',
    "SkipUnlessUpdated": '<Sequence><Script code="x:=1"/>'
                         '<SkipUnlessUpdated entry="x">{c}</SkipUnlessUpdated></Sequence>',
}
_COMPOSITES: dict[str, str] = {
    **{tag: f"<{tag}>{{c}}<D/></{tag}>" for tag in (
        "Sequence", "AsyncSequence", "SequenceWithMemory", "Fallback", "AsyncFallback",
        "ReactiveSequence", "ReactiveFallback", "Parallel", "ParallelAll")},
    "IfThenElse": "<IfThenElse><AlwaysSuccess/>{c}<D/></IfThenElse>",
    "WhileDoElse": "<WhileDoElse><AlwaysSuccess/>{c}<D/></WhileDoElse>",
    "Switch2": '<Switch2 variable="1" case_1="1" case_2="2">{c}<D/><D/></Switch2>',
}
_SKIPPED_CHILD = '<A _skipIf="true"/>'
CORNER_CASES: list[Case] = [
    # a child that runs, succeeds, runs again and fails, under every decorator
    *(Case(f"{tag}_running_child", wrapper.format(c="<A/>"), {"A": "R,R,S,R,F"}, 6,
           nodes=(tag,)) for tag, wrapper in _DECORATORS.items()),
    # halted mid-run: a reactive parent's condition C fails while the node under test runs
    *(Case(f"{tag}_halted_mid_run", "<ReactiveSequence><C/>" + wrapper.format(c="<A/>")
           + "</ReactiveSequence>", {"A": "R", "C": "S,S,F,S", "D": "R"}, 4, nodes=(tag,),
           sync=("C",))
      for tag, wrapper in {**_DECORATORS, **_COMPOSITES}.items()
      if tag != "SkipUnlessUpdated"),  # 4.8.2 does not halt its child: see the test below
    # a SKIPPED child under every decorator and composite
    *(Case(f"{tag}_skipped_child", "<Sequence>" + wrapper.format(c=_SKIPPED_CHILD)
           + "<B/></Sequence>", {"A": "S", "B": "S", "D": "S"}, 2, nodes=(tag,))
      for tag, wrapper in {**_DECORATORS, **_COMPOSITES}.items()),
    # every child of a composite SKIPPED: the composite is SKIPPED, and its parent moves on
    *(Case(f"{tag}_all_skipped", "<Fallback>" + wrapper.format(c=_SKIPPED_CHILD)
           .replace("<D/>", '<D _skipIf="true"/>') + "<B/></Fallback>",
           {"A": "S", "B": "F", "D": "S"}, 2, nodes=(tag,))
      for tag, wrapper in _COMPOSITES.items()),
]


@pytest.mark.parametrize("case", CORNER_CASES, ids=lambda case: case.name)
def test_corners_same_as_btcpp(case: Case) -> None:
    btcpp, ours = compare(case)
    assert ours.statuses == btcpp.statuses, f"BT.CPP {btcpp}\nours   {ours}"
    assert ours.counts == btcpp.counts, f"BT.CPP {btcpp}\nours   {ours}"


def test_skip_unless_updated_halts_its_running_child() -> None:
    """BT.CPP 4.10's EntryUpdatedDecorator::halt() halts its child (src/decorators/
    updated_decorator.cpp, fixed by PR #1112); behaviortreepy's 4.8.2 leaves it running, so its
    next tick resumes the child without a start. We follow 4.10."""
    case = Case("skip_unless_updated_halted", "<ReactiveSequence><C/><Sequence>"
                '<Script code="x:=1"/><SkipUnlessUpdated entry="x"><A/></SkipUnlessUpdated>'
                "</Sequence></ReactiveSequence>", {"A": "R", "C": "S,S,F,S"}, 4, sync=("C",))
    btcpp, ours = compare(case)
    assert btcpp.counts["A"] == (1, 3, 0)
    assert ours.counts["A"] == (2, 3, 1)
    assert ours.statuses == btcpp.statuses == ["RUNNING", "RUNNING", "FAILURE", "RUNNING"]
