"""Fault injection against the real world: every plan of the shipped suite, bad plans, the CLI.

Each plan of the suite runs once per test run (``outcome_of`` caches it) and is asserted by
its own parametrized test; the suite-wide tests (phases, safe failure, coverage of
``trees/lib/place.xml``) reuse those outcomes. The watch that judges safety is itself tested
on faults that really drop the object (the plain skill) and on an exception that really
escapes the tree, so that "safe" is never vacuous.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from py_trees.behaviour import Behaviour

from placing_bt import faults
from placing_bt.commands import fault_suite
from placing_bt.commands.cli import main

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "faults"
PLANS = sorted(SUITE.glob("*.toml"))
TREES = ROOT / "trees"
PLAIN = TREES / "place_cylinder.xml"
SAFE = TREES / "place_with_recovery.xml"
PHASES = {"handover", "estimation", "reorientation", "descent", "release", "check"}
_OUTCOMES: dict[Path, faults.Outcome] = {}


def outcome_of(path: Path) -> faults.Outcome:
    """The plan's outcome, run once per test run (the world is real: ~1 s per plan)."""
    if path not in _OUTCOMES:
        _OUTCOMES[path] = fault_suite.run_plan(faults.load_plan(path))
    return _OUTCOMES[path]


def write_plan(tmp_path: Path, text: str, name: str = "plan.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ============================================================================ the suite
@pytest.mark.parametrize("path", PLANS, ids=lambda path: path.stem)
def test_plan_holds(path: Path) -> None:
    outcome = outcome_of(path)
    assert outcome.passed, outcome.report()


def test_the_suite_has_the_readmes_40_plans_covering_every_phase() -> None:
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    promised = re.search(r"The (\d+) plans in `(?:tests/)?faults/`", readme)
    assert promised is not None, "the README states how many plans the suite has"
    assert len(PLANS) == int(promised.group(1)) == 40
    struck = {phase for path in PLANS for phase in outcome_of(path).fault_phases}
    assert PHASES <= struck, f"no fault strikes {sorted(PHASES - struck)}"


def test_every_fault_fails_safely() -> None:
    numbers = fault_suite.SuiteReport([outcome_of(path) for path in PLANS]).numbers()
    assert numbers["survived"] == numbers["faults_tried"] == len(PLANS), numbers
    assert numbers["dropped_from_height"] == 0 and numbers["exceptions_escaped"] == 0, numbers


def test_the_suite_covers_the_plain_skill() -> None:
    files = faults.coverage([outcome_of(path) for path in PLANS],
                            only=TREES / "lib" / "place.xml")
    (nodes,) = files.values()
    assert len(nodes) == 13 and all(node.ticked for node in nodes.values())
    leaves = [n for n in nodes.values() if n.kind not in ("Sequence", "Fallback")]
    uncovered = [n.name for n in leaves if not {"SUCCESS", "FAILURE"} <= n.statuses]
    assert not uncovered, f"leaves not driven to both SUCCESS and FAILURE: {uncovered}"
    summary = faults.coverage_summary(nodes)
    assert summary["halted"] >= 6, faults.coverage_text(files)


# ============================================================================ the watch
_DRIFT = """
[plan]
description = "bias drift from the start of the descent"

[[fault]]
target = "descend_until_contact"
tick = 1
inject = "tactile_bias_drift"
rate = 0.01

[expect]
status = "SUCCESS"
"""


def test_the_watch_sees_the_plain_skill_drop_what_the_recovery_places(tmp_path: Path) -> None:
    plan = faults.load_plan(write_plan(tmp_path, _DRIFT))
    plain = fault_suite.run_plan(plan, tree=PLAIN)
    # The plain skill takes the drift for contact and opens in the air. The object still lands
    # upright, but a release that high is a drop: the watch and CheckPlacement both say so.
    assert plain.status == "FAILURE" and plain.safety["dropped_from_height"], plain.report()
    assert "object dropped: released" in plain.failure_reason
    assert plain.safety["release"]["height_m"] > 0.01
    assert not plain.safe and "above the table" in plain.safety["grip_detail"]
    recovering = fault_suite.run_plan(plan, tree=SAFE)
    assert recovering.passed and not recovering.safety["dropped_from_height"], (
        recovering.report())


class _Escape(faults.BehaviourFault):
    """A bug outside every guard: the exception comes out of the node's tick itself."""

    def __init__(self, params: object) -> None:
        pass

    def tick(self, probe: object, armed: object) -> Iterator[Behaviour]:
        raise RuntimeError("a bug in a composite")
        yield  # pragma: no cover


def test_an_exception_raised_above_every_guard_is_reported(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(faults.injections(), "escape", faults.Injection(
        "escape", "behaviour", "test only", (), _Escape, on_nodes=True))
    # The root Sequence has no node guard above it: the runner catches what it raises, halts
    # the tree and reports ERROR with the exception; the result is valid. Caught is not
    # handled: no_exception fails, as for an exception that escaped.
    path = write_plan(tmp_path, '[[fault]]\ntarget = "trial"\ntick = 300\ninject = "escape"\n')
    outcome = fault_suite.run_plan(faults.load_plan(path), tree=PLAIN, out_dir=tmp_path / "out")
    assert outcome.status == "ERROR" and "a bug in a composite" in outcome.exception
    assert "a bug in a composite" in outcome.failure_reason
    checks = {check.what: check.passed for check in outcome.checks}
    assert checks == {"safety no_exception": False, "safety torso_stopped": True,
                      "safety gripper_holds": True, "safety result_valid": True,
                      "safety recording_valid": True}


# ============================================================================ bad plans
def test_malformed_file_names_file_and_line(tmp_path: Path) -> None:
    path = write_plan(tmp_path, '[plan]\ndescription = "x"\n[[fault]\ninject = "tactile_nan"\n')
    with pytest.raises(faults.PlanError) as error:
        faults.load_plan(path)
    assert f"{path}:3: TOML syntax error" in str(error.value)


def test_unknown_injection_names_the_line_and_a_guess(tmp_path: Path) -> None:
    path = write_plan(tmp_path, '[[fault]]\ntarget = "handover"\n\ninject = "tactile_dropuot"\n')
    with pytest.raises(faults.PlanError) as error:
        faults.load_plan(path)
    message = str(error.value)
    assert f"{path}:4: unknown injection 'tactile_dropuot'" in message
    assert "did you mean 'tactile_dropout'" in message


def test_every_problem_of_a_plan_comes_at_once_with_its_line(tmp_path: Path) -> None:
    path = write_plan(tmp_path, "\n".join([
        "[plan]",
        "seed = -1",                                          # 2
        "[[fault]]",
        'inject = "force_status"',                            # [[fault]] 3: no target/status
        "[[fault]]",
        'target = "descend_until_contact"',
        'inject = "delay"',
        'ticks = "3"',                                        # 8
        "tick = 2",
        "time = 1.0",                                         # 10: two triggers
        "[[fault]]",
        "when = \"{estimate_valid} == __import__('os')\"",    # 12: never evaluated
        'inject = "table_removed"',
        "dz = 1",                                             # 14: not a table_removed key
        "[expect]",
        'statis = "FAILURE"',                                 # 16
        'safety = ["torso_stoped"]',                          # 17
        "",
    ]))
    with pytest.raises(faults.PlanError) as error:
        faults.load_plan(path)
    lines: dict[int, str] = {}
    for problem in error.value.problems:
        lines[problem.line] = lines.get(problem.line, "") + problem.message + "\n"
    assert "must be >= 0" in lines[2]
    assert "needs a target" in lines[3] and "needs 'status'" in lines[3]
    assert "'ticks': expected an integer" in lines[8]
    assert "one trigger per fault" in lines[10]
    assert "must be a number, true/false, none or a quoted string" in lines[12]
    assert "unknown key 'dz' in a 'table_removed' fault" in lines[14]
    assert "did you mean 'status'" in lines[16]
    assert "did you mean 'torso_stopped'" in lines[17]


def test_a_glob_that_matches_no_node_is_bad_input(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    path = write_plan(tmp_path, "\n".join([
        "[[fault]]",
        'target = "trial/place/phases/desend/*"',
        'inject = "table_removed"',
        "[expect]",
        "ran = [",
        '    "trial/handover",',
        '    "check_placment",',
        "]",
    ]))
    code = main(["inject", str(PLAIN), str(path)])
    err = capsys.readouterr().err
    assert code == 2
    assert f"{path}:2: node glob 'trial/place/phases/desend/*' matches no node" in err
    assert f"{path}:7: node glob 'check_placment' matches no node" in err
    # The suggestion is on the misspelt glob's own line, and names the node it meant.
    line_7 = next(line for line in err.splitlines() if line.startswith(f"{path}:7:"))
    assert "(did you mean 'trial/check_placement'?)" in line_7


def test_run_with_a_bad_plan_exits_2_before_the_world_moves(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]
                                                            ) -> None:
    path = write_plan(tmp_path, '[[fault]]\ninject = "tactile_nan"\ntick = 0\n'
                                'target = "handover"\n')
    code = main(["run", str(PLAIN), "--faults", str(path), "--quiet"])
    assert code == 2 and f"{path}:3: 'tick': must be >= 1" in capsys.readouterr().err


# ============================================================================ the CLI
def test_run_with_faults_fails_and_says_what_was_injected(tmp_path: Path) -> None:
    out = tmp_path / "run.json"
    code = main(["run", str(SAFE), "--faults", str(SUITE / "estimate_nan_aborts.toml"),
                 "--json", str(out), "--record", str(tmp_path / "run.rrd"), "--quiet"])
    result = json.loads(out.read_text())
    assert code == 1 and result["status"] == "FAILURE"
    assert "abort_no_valid_estimate" in result["failure_reason"]
    assert "tactile_nan" in result["blackboard"][faults.FAULT_LOG_KEY]
    from placing_bt.rerun_files import verify_recording

    verify_recording(tmp_path / "run.rrd")


def test_inject_exits_0_when_the_expectation_holds_and_1_when_not(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plan = SUITE / "reorient_ik_no_solution_aborts.toml"
    report = tmp_path / "report.json"
    assert main(["inject", str(SAFE), str(plan), "--json", str(report),
                 "--out", str(tmp_path / "out")]) == 0
    data = json.loads(report.read_text())
    assert data["passed"] and data["safe"] and data["exit_code"] == 1
    assert (tmp_path / "out" / "reorient_ik_no_solution_aborts.rrd").exists()
    wrong = write_plan(tmp_path, plan.read_text().replace('status = "FAILURE"',
                                                          'status = "SUCCESS"'))
    capsys.readouterr()
    assert main(["inject", str(SAFE), str(wrong)]) == 1
    assert "FAIL status SUCCESS: got FAILURE" in capsys.readouterr().out


def test_coverage_reports_text_and_json(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "coverage.json"
    code = main(["inject", "--coverage", str(TREES / "lib" / "place.xml"),
                 "--suite", str(SUITE / "plain_ik_no_solution.toml"),
                 "--suite", str(SUITE / "plain_calibrate_nan.toml"), "--json", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    assert "trees/lib/place.xml: 13 nodes" in text and "solve_ik" in text
    data = json.loads(out.read_text())
    assert data["numbers"]["faults_tried"] == 2 and data["numbers"]["survived"] == 2
    (file,) = data["coverage"]
    nodes = {node["name"]: node for node in data["coverage"][file]["nodes"]}
    assert nodes["solve_ik"]["success"] and nodes["solve_ik"]["failure"]
    assert not nodes["open_gripper"]["ticked"]


def test_coverage_refuses_two_plans_of_one_name_before_any_runs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Their result files would overwrite each other in --out: nothing may be lost."""
    original = SUITE / "plain_ik_no_solution.toml"
    copy = tmp_path / "other" / original.name  # a plan is named after its file's stem
    copy.parent.mkdir()
    tree = (SUITE / "../trees/place_cylinder.xml").resolve()
    copy.write_text(original.read_text().replace('"../trees/place_cylinder.xml"',
                                                 f'"{tree}"'))
    out = tmp_path / "out"
    code = main(["inject", "--coverage", "--suite", str(original), "--suite", str(copy),
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert "are both named 'plain_ik_no_solution'" in err and str(copy) in err
    assert not out.exists() or not any(out.iterdir()), "nothing ran"


# ============================================================================ pieces
@pytest.mark.parametrize("text,values,holds", [
    ('{failure_reason} contains "no table"', {"/failure_reason": "x: no table contact"}, True),
    ("{failures} contains 'stuck'", {"/failures": ["a", "gripper stuck"]}, True),
    ("{estimate_valid} == false", {"/place/estimate_valid": False}, True),
    ("{estimate_valid} == 0", {"/place/estimate_valid": False}, False),  # a bool is no number
    ("{/place/angle} <= 0.5", {"/place/angle": 0.25}, True),
    ("{angle} > -1e-3", {"/place/angle": 0.0}, True),
    ("{angle} != 3", {"/a/angle": 3.0, "/b/angle": 1.0}, False),  # ambiguous: write the key
    ("{missing} == none", {}, False),
    ("{name} !contains 'x'", {"/name": "abc"}, True),
    ("{name} < 3", {"/name": "abc"}, False),  # a type mismatch never holds
])
def test_conditions(text: str, values: dict[str, object], holds: bool) -> None:
    assert faults.parse_condition(text).holds(values)[0] is holds


@pytest.mark.parametrize("text", [
    "estimate_valid == true", "{x} = 1", "{x} == True or 1", "{x} == __import__('os')",
    "{x} contains \"a\"b\"", "{x} ~ 1",
])
def test_conditions_that_do_not_parse(text: str) -> None:
    with pytest.raises(ValueError):
        faults.parse_condition(text)


@pytest.mark.parametrize("glob,path,matches", [
    ("trial/place/phases/descend/*", "trial/place/phases/descend/calibrate_contact", True),
    ("trial/place/phases/descend/*", "trial/place/phases/descend/a/b", False),
    ("trial/place/**", "trial/place/phases/descend/a/b", True),
    ("trial/place/**", "trial/place", False),
    ("descend_until_contact", "trial/place/phases/descend/descend_until_contact", True),
    ("solve_ik*", "trial/place/ik/solve_ik_more_seeds", True),
    ("trial/?andover", "trial/handover", True),
    ("trial/[!h]andover", "trial/handover", False),
])
def test_node_globs(glob: str, path: str, matches: bool) -> None:
    assert faults.NodeGlob(glob, 1).matches(path) is matches


def test_the_plan_format_documents_every_injection() -> None:
    doc = (ROOT / "docs" / "FAULTS.md").read_text()
    missing = [name for name in faults.injections() if f"`{name}`" not in doc]
    assert not missing, f"docs/FAULTS.md does not describe {missing}"
