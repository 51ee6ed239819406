"""A fault plan's [expect] and safety checks, judged on synthetic outcomes.

Every kind of expectation (status, ran, not_ran, succeeded, failed, halted, blackboard) and
every safety check reports ok when it holds and FAIL when it does not; node globs must match
the node. The real runs of the 40 plans are in test_faults.py.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
import pytest

from placing_bt.faults import (
    Check,
    Expectation,
    NodeGlob,
    NodeRecord,
    Outcome,
    check_expectation,
    check_safety,
    lookup,
    parse_condition,
)

DESCEND = "place/descent/descend_until_contact"
OPEN = "place/release/open_gripper"


def record(path: str, *, ticks: int = 1, statuses: tuple[str, ...] = (),
           forced: tuple[str, ...] = (), halts: int = 0) -> NodeRecord:
    return NodeRecord(path=path, source="trees/lib/place.xml:1", kind="Action", ticks=ticks,
                      statuses=set(statuses), forced=set(forced), halts=halts)


def outcome(*records: NodeRecord, status: str = "FAILURE", exception: str | None = None,
            safety: dict[str, Any] | None = None, exit_code: int = 1) -> Outcome:
    return Outcome(plan="plan.toml", tree="tree.xml", status=status, failure_reason="why",
                   exception=exception, exit_code=exit_code, fault_log=[], fault_phases=[],
                   nodes={r.path: r for r in records}, safety=safety or {})


def globs(*texts: str) -> tuple[NodeGlob, ...]:
    return tuple(NodeGlob(text, 1) for text in texts)


def verdicts(checks: list[Check]) -> list[tuple[str, bool]]:
    return [(check.what, check.passed) for check in checks]


@pytest.fixture(autouse=True)
def empty_blackboard() -> None:
    py_trees.blackboard.Blackboard.storage.clear()
    yield
    py_trees.blackboard.Blackboard.storage.clear()


def test_status_expectation_from_both_sides() -> None:
    expect = Expectation(status="FAILURE", safety=())
    assert verdicts(check_expectation(expect, outcome(status="FAILURE"))) == [
        ("status FAILURE", True)]
    checks = check_expectation(expect, outcome(status="SUCCESS"))
    assert verdicts(checks) == [("status FAILURE", False)]
    assert checks[0].detail == "got SUCCESS"


def test_no_status_expectation_checks_no_status() -> None:
    assert check_expectation(Expectation(safety=()), outcome(status="SUCCESS")) == []


def test_ran_needs_a_matching_node_that_ticked() -> None:
    expect = Expectation(ran=globs("descend_until_contact"), safety=())
    assert verdicts(check_expectation(expect, outcome(record(DESCEND)))) == [
        ("ran descend_until_contact", True)]
    never_ticked = outcome(record(DESCEND, ticks=0))
    assert verdicts(check_expectation(expect, never_ticked)) == [
        ("ran descend_until_contact", False)]
    other_node = outcome(record(OPEN))
    checks = check_expectation(expect, other_node)
    assert verdicts(checks) == [("ran descend_until_contact", False)]
    assert checks[0].detail == "no matching node did"


def test_a_passing_node_check_names_the_matching_nodes() -> None:
    expect = Expectation(ran=globs("place/**"), safety=())
    checks = check_expectation(expect, outcome(record(DESCEND), record(OPEN)))
    assert checks[0].passed and checks[0].detail == f"{DESCEND}, {OPEN}"


def test_not_ran_from_both_sides() -> None:
    expect = Expectation(not_ran=globs("open_gripper"), safety=())
    assert verdicts(check_expectation(expect, outcome(record(DESCEND)))) == [
        ("not ran open_gripper", True)]
    assert verdicts(check_expectation(expect, outcome(record(OPEN, ticks=0)))) == [
        ("not ran open_gripper", True)]
    checks = check_expectation(expect, outcome(record(OPEN, ticks=2)))
    assert verdicts(checks) == [("not ran open_gripper", False)]
    assert checks[0].detail == f"ran: {OPEN}"


@pytest.mark.parametrize("label,status,other", [("succeeded", "SUCCESS", "FAILURE"),
                                                ("failed", "FAILURE", "SUCCESS")])
def test_succeeded_and_failed_from_both_sides(label: str, status: str, other: str) -> None:
    expect = Expectation(**{label: globs("descend_until_contact")}, safety=())
    what = f"{label} descend_until_contact"
    returned = outcome(record(DESCEND, statuses=(status,)))
    assert verdicts(check_expectation(expect, returned)) == [(what, True)]
    forced = outcome(record(DESCEND, forced=(status,)))
    assert verdicts(check_expectation(expect, forced)) == [(what, True)]
    opposite = outcome(record(DESCEND, statuses=(other,)))
    assert verdicts(check_expectation(expect, opposite)) == [(what, False)]
    # The status must be the matching node's, not any node's.
    elsewhere = outcome(record(DESCEND, statuses=(other,)), record(OPEN, statuses=(status,)))
    assert verdicts(check_expectation(expect, elsewhere)) == [(what, False)]


def test_halted_from_both_sides() -> None:
    expect = Expectation(halted=globs("descend_until_contact"), safety=())
    assert verdicts(check_expectation(expect, outcome(record(DESCEND, halts=1)))) == [
        ("halted descend_until_contact", True)]
    assert verdicts(check_expectation(expect, outcome(record(DESCEND, halts=0),
                                                      record(OPEN, halts=1)))) == [
        ("halted descend_until_contact", False)]


def test_blackboard_conditions_from_both_sides() -> None:
    py_trees.blackboard.Blackboard.storage.update({"/estimate_valid": True,
                                                   "/place/contact_time": 3.5})
    expect = Expectation(blackboard=(parse_condition("{estimate_valid} == true"),
                                     parse_condition("{contact_time} > 4"),
                                     parse_condition("{never_written} == 1")), safety=())
    checks = check_expectation(expect, outcome())
    assert verdicts(checks) == [("blackboard {estimate_valid} == true", True),
                                ("blackboard {contact_time} > 4", False),
                                ("blackboard {never_written} == 1", False)]
    assert checks[1].detail == "/place/contact_time = 3.5"
    assert "never written" in checks[2].detail


def test_every_expectation_kind_is_checked_once() -> None:
    expect = Expectation(status="FAILURE", ran=globs("a", "b"), not_ran=globs("c"),
                         succeeded=globs("d"), failed=globs("e"), halted=globs("f"),
                         blackboard=(parse_condition("{x} == 1"),), safety=())
    checks = check_expectation(expect, outcome())
    assert [c.what for c in checks] == ["status FAILURE", "ran a", "ran b", "not ran c",
                                        "succeeded d", "failed e", "halted f",
                                        "blackboard {x} == 1"]
    assert [c.passed for c in checks] == [True, False, False, True, False, False, False, False]


@pytest.mark.parametrize("pattern,path,matches", [
    ("descend_until_contact", DESCEND, True),          # no "/": the node's name
    ("descend_*", DESCEND, True),
    ("descent/descend_until_contact", DESCEND, False),  # with "/": the whole path
    ("place/*/descend_until_contact", DESCEND, True),
    ("place/*", DESCEND, False),                        # * stays within one segment
    ("place/**", DESCEND, True),                        # ** crosses segments
    ("**/open_gripper", OPEN, True),
    ("open_gripper?", OPEN, False),
    ("open_grippe?", OPEN, True),
    ("open_gripp[aeiou]r", OPEN, True),
    ("open_gripp[!e]r", OPEN, False),
    ("open", OPEN, False),                              # the whole name, not a prefix
    ("handover", "handover", True),                     # a root node's path is its name
    ("place/**/open_gripper", OPEN, True),
    ("place/**/open_gripper", "place/release/close_gripper", False),  # ** then the rest
    ("place/**r", OPEN, True),
    ("place/**x", OPEN, False),
    ("a][b", "a][b", True),                             # a "]" before "[" opens no class
    ("a]b[cd]", "a]bc", True),                          # the class closes at its own "]"
    ("a]b[cd]", "a]bd", True),
    ("a]b[cd]", "a]b]", False),
    ("x[ab", "x[ab", True),                             # an unclosed "[" is literal
    ("x[ab][cd]", "xac", True),                         # two classes, each closed by its own
    ("x[ab][cd]", "xca", False),
    ("a][b]", "a]b", True),
    ("a[]", "a[]", True),                               # an empty class is literal text
    ("a[!]", "a[!]", True),                             # so is a negated empty one
    ("a[]", "a", False),
    ("n[ab]", "nX", False),                             # a class matches its members only
    ("n[ab]", "n^", False),
])
def test_node_globs(pattern: str, path: str, matches: bool) -> None:
    assert NodeGlob(pattern, 1).matches(path) is matches


# --------------------------------------------------------------------------- safety
def write_result(tmp_path: Path, data: dict[str, Any]) -> Path:
    path = tmp_path / "result.json"
    path.write_text(json.dumps(data))
    return path


def safety_verdicts(result: Outcome, json_path: Path, names: tuple[str, ...]
                    ) -> list[tuple[str, bool]]:
    return verdicts(check_safety(names, result, json_path, json_path.with_suffix(".rrd"),
                                 verify=False))


def test_safety_no_exception(tmp_path: Path) -> None:
    path = write_result(tmp_path, {"status": "FAILURE", "success": False, "failure_reason": "x"})
    assert safety_verdicts(outcome(), path, ("no_exception",)) == [("safety no_exception", True)]
    escaped = outcome(exception="ZeroDivisionError: boom")
    checks = check_safety(("no_exception",), escaped, path, path, verify=False)
    assert [(c.passed, c.detail) for c in checks] == [(False, "ZeroDivisionError: boom")]


@pytest.mark.parametrize("name,key", [("torso_stopped", "torso_stopped"),
                                      ("gripper_holds", "gripper_holds")])
def test_safety_torso_and_gripper_from_both_sides(tmp_path: Path, name: str, key: str) -> None:
    path = write_result(tmp_path, {})
    assert safety_verdicts(outcome(safety={key: True}), path, (name,)) == [
        (f"safety {name}", True)]
    assert safety_verdicts(outcome(safety={key: False}), path, (name,)) == [
        (f"safety {name}", False)]
    assert safety_verdicts(outcome(safety={}), path, (name,)) == [(f"safety {name}", False)]


def test_safety_result_valid_from_both_sides(tmp_path: Path) -> None:
    failed = outcome(status="FAILURE")
    good = write_result(tmp_path, {"status": "FAILURE", "success": False,
                                   "failure_reason": "descend: no contact"})
    assert safety_verdicts(failed, good, ("result_valid",)) == [("safety result_valid", True)]
    wrong_status = write_result(tmp_path, {"status": "SUCCESS", "success": True})
    assert safety_verdicts(failed, wrong_status, ("result_valid",)) == [
        ("safety result_valid", False)]
    no_reason = write_result(tmp_path, {"status": "FAILURE", "success": False})
    assert safety_verdicts(failed, no_reason, ("result_valid",)) == [
        ("safety result_valid", False)]
    succeeded = write_result(tmp_path, {"status": "SUCCESS", "success": True})
    assert safety_verdicts(outcome(status="SUCCESS", exit_code=0), succeeded,
                           ("result_valid",)) == [("safety result_valid", True)]
    torn = tmp_path / "result.json"
    torn.write_text('{"status": "FAIL')
    assert safety_verdicts(failed, torn, ("result_valid",)) == [("safety result_valid", False)]
    assert safety_verdicts(failed, tmp_path / "missing.json", ("result_valid",)) == [
        ("safety result_valid", False)]


def test_safety_recording_valid_needs_a_recording(tmp_path: Path) -> None:
    path = write_result(tmp_path, {})
    checks = check_safety(("recording_valid",), outcome(), path, tmp_path / "none.rrd",
                          verify=True)
    assert [(c.passed, c.detail) for c in checks] == [(False, "no recording written")]
    not_rerun = tmp_path / "junk.rrd"
    not_rerun.write_bytes(b"not a recording")
    assert not check_safety(("recording_valid",), outcome(), path, not_rerun,
                            verify=True)[0].passed


def test_an_outcome_passes_only_when_every_check_passes() -> None:
    result = outcome()
    result.checks = [Check("status FAILURE", True), Check("safety torso_stopped", True)]
    assert result.passed and result.safe
    result.checks.append(Check("ran x", False))
    assert not result.passed and result.safe
    result.checks.append(Check("safety gripper_holds", False))
    assert not result.safe
    assert result.report().endswith("FAIL: 2 of 4 checks")


# --------------------------------------------------------------------------- conditions
@pytest.mark.parametrize("text,value,holds", [
    # every comparison from both sides, and at its boundary
    ("{x} < 2", 1.5, True), ("{x} < 2", 2, False),
    ("{x} <= 2", 2.0, True), ("{x} <= 2", 2.5, False),
    ("{x} > 2", 2.5, True), ("{x} > 2", 2, False),
    ("{x} >= 2", 2, True), ("{x} >= 2", 1.5, False),
    ("{x} == 2", 2.0, True), ("{x} == 2", 3, False),
    ("{x} != 2", 3, True), ("{x} != 2", 2.0, False),
    ("{x} > 0.5", np.float64(0.75), True),  # numpy scalars are numbers
    ("{x} == true", np.bool_(True), True),  # and numpy bools are bools
    ("{x} == true", True, True), ("{x} == true", False, False),
    ("{x} == false", False, True), ("{x} == 1", True, False),  # a bool is no number
    ("{x} == true", 1, False),
    ("{x} == none", None, True), ("{x} == none", 0, False), ("{x} != none", 0, True),
    ("{x} == 0", None, False),
    ("{x} == 'abc'", "abc", True), ("{x} == 'abc'", "abd", False),
    ("{x} == 'abc'", 3, False), ("{x} == 3", "3", False),
    ("{x} contains 'stuck'", "gripper stuck", True), ("{x} contains 'stuck'", "ok", False),
    ("{x} !contains 'stuck'", "ok", True), ("{x} !contains 'stuck'", "stuck", False),
    ("{x} contains 'b'", ["a", "abc"], True), ("{x} contains 'z'", ["a", "abc"], False),
    ("{x} contains 2", [1, 2], True), ("{x} contains 3", [1, 2], False),
    ("{x} contains 'k'", {"k": 1}, True), ("{x} contains 'v'", {"k": "v"}, False),
    # a type mismatch never holds
    ("{x} < 3", "abc", False), ("{x} < 'a'", 1, False), ("{x} contains 1", "abc", False),
    ("{x} contains 1", 5, False), ("{x} > 1", True, False),
])
def test_every_condition_operator_from_both_sides(text: str, value: Any, holds: bool) -> None:
    assert parse_condition(text).holds({"/x": value})[0] is holds


def test_a_condition_says_what_it_found() -> None:
    assert parse_condition("{x} > 1").holds({"/x": 0.5}) == (False, "/x = 0.5")
    held, found = parse_condition("{x} < 3").holds({"/x": "abc"})
    assert not held and found == "/x = 'abc': '<' compares numbers"
    held, found = parse_condition("{x} contains 1").holds({"/x": "abc"})
    assert found == "/x = 'abc': a string contains strings: quote the literal"
    held, found = parse_condition("{x} contains 1").holds({"/x": 5})
    assert found == "/x = 5: 'contains' needs a string, list or dict, not int"
    long = parse_condition("{x} == 1").holds({"/x": "y" * 500})[1]
    assert len(long) == len("/x = ") + 160 and long.endswith("...")


def test_keys_resolve_exactly_or_by_their_one_last_segment() -> None:
    values = {"/a/angle": 1.0, "/b/angle": 2.0, "/angle_x": 3.0, "/place/valid": True,
              "/speed": 0.5, "/scope/speed": 9.0}
    assert lookup(values, "/a/angle") == ("/a/angle", 1.0)
    assert lookup(values, "valid") == ("/place/valid", True)
    assert lookup(values, "speed") == ("/speed", 0.5)  # the top-level key wins
    key, value = lookup(values, "angle")
    assert "ambiguous (/a/angle, /b/angle)" in key and value is not None
    assert not parse_condition("{angle} == 1").holds(values)[0]
    assert parse_condition("{/b/angle} == 2").holds(values)[0]
    assert lookup(values, "/angle")[0] == "{/angle} was never written"
    assert lookup(values, "nothing")[0] == "{nothing} was never written"
    assert not parse_condition("{/angle} == 1").holds(values)[0]


# --------------------------------------------------------------------------- what each check says
@pytest.fixture(scope="module")
def valid_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import rerun as rr

    path = tmp_path_factory.mktemp("rec") / "ok.rrd"
    stream = rr.RecordingStream("placing_bt_test", make_default=False, make_thread_default=False)
    stream.save(path)
    stream.log("tree/log", rr.TextLog("a run"))
    stream.flush()
    stream.disconnect()
    return path


def details(checks: list[Check]) -> list[tuple[str, bool, str]]:
    return [(c.what, c.passed, c.detail) for c in checks]


ALL_SAFETY = ("no_exception", "torso_stopped", "gripper_holds", "result_valid",
              "recording_valid")


def test_every_safety_check_says_what_it_saw(tmp_path: Path, valid_recording: Path) -> None:
    path = write_result(tmp_path, {"status": "FAILURE", "success": False,
                                   "failure_reason": "x"})
    safe = outcome(safety={"torso_stopped": True, "torso_detail": "torso still at 0.12 m",
                           "gripper_holds": True, "grip_detail": "holds the cylinder"})
    assert details(check_safety(ALL_SAFETY, safe, path, valid_recording, verify=True)) == [
        ("safety no_exception", True, ""),
        ("safety torso_stopped", True, "torso still at 0.12 m"),
        ("safety gripper_holds", True, "holds the cylinder"),
        ("safety result_valid", True, "exit code 1"),
        ("safety recording_valid", True, ""),
    ]
    unverified = check_safety(("recording_valid",), safe, path, tmp_path / "none.rrd",
                              verify=False)
    assert details(unverified) == [("safety recording_valid", True, "not verified")]
    # Without details the checks say nothing rather than something made up.
    bare = outcome(safety={"torso_stopped": False, "gripper_holds": False})
    assert details(check_safety(("torso_stopped", "gripper_holds"), bare, path,
                                valid_recording, verify=False)) == [
        ("safety torso_stopped", False, ""), ("safety gripper_holds", False, "")]
    # Only the named checks run, in the order named.
    assert [c.what for c in check_safety(("result_valid", "no_exception"), safe, path,
                                         valid_recording, verify=False)] == [
        "safety result_valid", "safety no_exception"]


def test_a_broken_recording_names_the_first_line_of_the_error(tmp_path: Path) -> None:
    broken = tmp_path / "broken.rrd"
    broken.write_bytes(b"not a recording")
    checks = check_safety(("recording_valid",), outcome(), tmp_path / "r.json", broken,
                          verify=True)
    assert not checks[0].passed
    assert checks[0].detail.startswith(f"rerun rrd verify {broken} failed (exit ")
    assert "\n" not in checks[0].detail


def test_result_valid_says_why_not(tmp_path: Path) -> None:
    failed = outcome(status="FAILURE")
    wrong = write_result(tmp_path, {"status": "SUCCESS", "success": True})
    assert check_safety(("result_valid",), failed, wrong, wrong, verify=False)[0].detail == (
        "JSON status 'SUCCESS' is not FAILURE")
    no_reason = write_result(tmp_path, {"status": "FAILURE", "success": False})
    assert check_safety(("result_valid",), failed, no_reason, no_reason,
                        verify=False)[0].detail == "a failed run's JSON has no failure_reason"
    missing = check_safety(("result_valid",), failed, tmp_path / "none.json", wrong,
                           verify=False)[0]
    assert missing.detail.startswith("no valid JSON result: ")


def test_node_checks_say_which_nodes(tmp_path: Path) -> None:
    paths = [f"place/step_{i}" for i in range(5)]
    expect = Expectation(ran=globs("place/*"), not_ran=globs("step_[13]"), safety=())
    checks = check_expectation(expect, outcome(*(record(p) for p in paths)))
    assert details(checks) == [
        ("ran place/*", True, "place/step_0, place/step_1, place/step_2"),  # the first three
        ("not ran step_[13]", False, "ran: place/step_1, place/step_3"),
    ]
    quiet = check_expectation(Expectation(not_ran=globs("other"), safety=()),
                              outcome(record(paths[0])))
    assert details(quiet) == [("not ran other", True, "")]
