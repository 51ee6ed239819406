"""Fault plans at the boundary: names that would be paths, values outside physical ranges,
files that are not plans, and an exception the runner caught counting against no_exception."""

from __future__ import annotations

from pathlib import Path

import pytest

from placing_bt.commands.cli import main
from placing_bt.faults import PlanError, load_plan

TREES = Path(__file__).resolve().parents[1] / "trees"
CYLINDER = TREES / "place_cylinder.xml"


def plan_file(folder: Path, body: str, name: str = "plan.toml") -> Path:
    path = folder / name
    path.write_text(body)
    return path


SLIP = """[plan]
{name}
[[fault]]
target = "descend_until_contact"
inject = "object_slip"
impulse = {impulse}
"""


@pytest.mark.parametrize("name", ['"../x"', '"/tmp/placing_bt_escape"', '"a/b"', '".hidden"',
                                  '".."'])
def test_plan_name_that_is_not_a_plain_file_name_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str) -> None:
    plans, out = tmp_path / "plans", tmp_path / "out"
    plans.mkdir()
    plan = plan_file(plans, SLIP.format(name=f"name = {name}", impulse="[0.0, 0.0, 0.1]"))
    code = main(["inject", str(CYLINDER), str(plan), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "plan.toml:2" in err and "not a plain file name" in err
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["plan.toml", "plans"]
    assert not Path("/tmp/placing_bt_escape.json").exists()


def test_impulse_outside_the_physical_range_is_refused(tmp_path: Path) -> None:
    plan = plan_file(tmp_path, SLIP.format(name="", impulse="[1e308, 0.0, 0.0]"))
    with pytest.raises(PlanError) as error:
        load_plan(plan)
    assert "plan.toml:6" in str(error.value)
    assert "longer than the allowed 10 N s" in str(error.value)


def test_table_shift_outside_the_physical_range_is_refused(tmp_path: Path) -> None:
    plan = plan_file(tmp_path, '[[fault]]\ntarget = "descend_until_contact"\n'
                               'inject = "table_moved"\ndx = 1e9\n')
    with pytest.raises(PlanError, match=r"plan.toml:4: 'dx': must be <= 3 m"):
        load_plan(plan)


def test_a_device_is_not_a_plan(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["inject", str(CYLINDER), "/dev/zero", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and "not a regular file" in err


def test_inject_json_over_the_plan_is_refused(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    plan = plan_file(tmp_path, SLIP.format(name="", impulse="[0.0, 0.0, 0.1]"))
    text = plan.read_text()
    code = main(["inject", str(CYLINDER), str(plan), "--json", str(plan), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "is an input of this command" in err
    assert plan.read_text() == text


def test_an_exception_the_runner_caught_fails_no_exception(tmp_path: Path) -> None:
    """The physics raising under the runner (as 1e308 N s did: a zero-norm quaternion) is
    caught by the runner, status ERROR: the safety check must count it as one that escaped."""
    from placing_bt.commands.fault_suite import _run
    from placing_bt.commands.trial import TrialSpec
    from placing_bt.faults.injector import Injector

    plan = load_plan(plan_file(tmp_path, '[[fault]]\ntarget = "descend_until_contact"\n'
                                         'inject = "torso_stall"\n\n[expect]\n'
                                         'safety = ["no_exception"]\n'))
    holder: dict = {}

    def hook(loaded, world, runner) -> None:
        holder["injector"] = Injector(plan, loaded, world, runner, watch=True)
        physics = world.advance

        def advance_once_broken(period: float) -> None:
            world.advance = physics  # the safety probe after the run steps normally
            raise ValueError("quaternion has zero norm")

        world.advance = advance_once_broken

    outcome = _run(TrialSpec(tree=CYLINDER), hook, holder, plan, str(CYLINDER),
                   tmp_path / "r.json")
    assert outcome.status == "ERROR"
    (check,) = check_safety_of(outcome, tmp_path)
    assert not check.passed and "zero norm" in check.detail


def check_safety_of(outcome, folder: Path) -> list:
    from placing_bt.faults.checks import check_safety

    return check_safety(["no_exception"], outcome, folder / "r.json", folder / "r.rrd",
                        verify=False)
