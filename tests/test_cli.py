"""`placing-bt run` end to end: exit codes, the JSON result, errors that name what and where."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from placing_bt.commands.cli import main
from py_trees_btcpp.value_bounds import MAX_STRING_CHARS

TREES = Path(__file__).resolve().parents[1] / "trees"


def run(tmp_path: Path, *args: str) -> tuple[int, dict | None]:
    out = tmp_path / "result.json"
    code = main(["run", *args, "--json", str(out), "--quiet"])
    return code, json.loads(out.read_text()) if out.exists() else None


def test_oracle_placement_succeeds_and_reports(tmp_path: Path) -> None:
    code, result = run(tmp_path, str(TREES / "place_cuboid.xml"), "--set", "in_hand_deg=25",
                       "--set", "arm_pose=1", "--set", "method=oracle")
    assert code == 0, result
    assert result["status"] == "SUCCESS" and result["success"] is True
    assert result["failure_reason"] is None
    assert result["angular_error_rad"] < 1e-3 and result["final_tilt_rad"] < 0.05
    phases = result["phase_durations"]
    assert set(phases) >= {"handover", "estimation", "reorientation", "descent", "release"}
    assert 1.9 <= phases["reorientation"] <= 2.2 and 3.4 <= phases["release"] <= 3.7
    assert result["ticks"] == round(result["sim_time_s"] / 0.01) + 1


def test_failed_run_exits_1_with_the_node_path_and_reason(tmp_path: Path) -> None:
    code, result = run(tmp_path, str(TREES / "place_cylinder.xml"),
                       "--set", "descend_until_contact.timeout=0.3")
    assert code == 1
    assert result["status"] == "FAILURE"
    assert "place/phases/descend/descend_until_contact" in result["failure_reason"]
    assert "timeout" in result["failure_reason"]


@pytest.mark.parametrize("args,expected", [
    (["--set", "metod=pca"], "did you mean 'method'"),
    (["--set", "in_hand_deg=thirty"], "in_hand_deg"),
    (["--set", "method=placenet-tactile", "--set", "weights=/nonexistent/w.pt"],
     "/nonexistent/w.pt"),
    (["--set", "descend_until_contct.speed=0.01"], "descend_until_contact"),
    (["--tree", "Plcae"], "--tree Plcae: no such tree (did you mean 'Place'?)"),
])
def test_bad_input_exits_2_naming_what(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                       args: list[str], expected: str) -> None:
    code, result = run(tmp_path, str(TREES / "place_cylinder.xml"), *args)
    assert code == 2 and result is None
    assert expected in capsys.readouterr().err


def test_malformed_tree_file_exits_2_with_file_and_line(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    tree = tmp_path / "bad.xml"
    tree.write_text('<root BTCPP_format="4" main_tree_to_execute="T">\n'
                    '  <BehaviorTree ID="T">\n'
                    '    <DescendUntilContct name="d"/>\n'
                    "  </BehaviorTree>\n</root>\n")
    code, _ = run(tmp_path, str(tree))
    assert code == 2
    err = capsys.readouterr().err
    assert "bad.xml:3" in err and "did you mean 'DescendUntilContact'" in err


def test_nodes_groot_writes_the_subtree_models_of_given_trees(tmp_path: Path) -> None:
    out = tmp_path / "groot.xml"
    assert main(["nodes", "--groot", str(out), str(TREES / "place_cylinder.xml")]) == 0
    text = out.read_text()
    assert '<SubTree ID="Place">' in text and 'type="std::string"' in text
    assert main(["nodes", "--groot", str(out), str(tmp_path / "missing.xml")]) == 2



def test_the_fast_physics_places_and_the_run_json_names_it(tmp_path: Path) -> None:
    code, result = run(tmp_path, str(TREES / "place_cylinder.xml"), "--set", "in_hand_deg=30",
                       "--set", "physics=fast")
    assert code == 0, result
    assert result["physics"] == "fast" and result["sensor"] == "realistic"


@pytest.mark.parametrize("chosen", [[], ["--set", "physics=reference"]])
def test_the_run_json_names_the_default_physics(tmp_path: Path, chosen: list[str]) -> None:
    # Past the handover (about 0.75 s), where the physics is chosen; the run ends unfinished.
    _, result = run(tmp_path, str(TREES / "place_cylinder.xml"), "--max-sim-time", "1",
                    *chosen)
    assert result["physics"] == "reference"


def test_unknown_physics_exits_2_naming_the_allowed_ones(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, result = run(tmp_path, str(TREES / "place_object.xml"), "--set", "physics=bogus")
    assert code == 2 and result is None
    assert "'bogus' is not one of reference, fast" in capsys.readouterr().err
    for command in (["collect", "--physics", "bogus", "--out", str(tmp_path / "data")],
                    ["evaluate", "--physics", "bogus", "--methods", "pca",
                     "--out", str(tmp_path / "campaign")],
                    ["calibrate", "--physics", "bogus"]):
        assert main(command) == 2, command
        assert "unknown physics 'bogus'; allowed: reference, fast" in capsys.readouterr().err
    assert not (tmp_path / "data").exists() and not (tmp_path / "campaign").exists()


# --- bounds of values: a run refuses them or reports them (the engine's own: script conformance)
def _bounds_tree(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "bounds.xml"
    path.write_text(f'<root BTCPP_format="4">\n  <BehaviorTree ID="Main">\n{body}\n'
                    "  </BehaviorTree>\n</root>\n")
    return path


def test_a_literal_beyond_64_bits_is_exit_2_before_the_run(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]
                                                           ) -> None:
    path = _bounds_tree(tmp_path, f'    <Script name="big" code="x := 0x{"f" * 3700}"/>')
    out = tmp_path / "result.json"
    assert main(["run", str(path), "--json", str(out), "--quiet"]) == 2
    assert not out.exists()
    assert f"{path}:3: node 'big' (Script)" in capsys.readouterr().err


def test_a_run_whose_string_overflows_still_writes_its_json(tmp_path: Path) -> None:
    path = tmp_path / "grow.xml"
    path.write_text('<root BTCPP_format="4" main_tree_to_execute="Main">\n'
                    '  <BehaviorTree ID="Main">\n    <Sequence>\n'
                    "      <Script code=\"s := 'ab'\"/>\n"
                    '      <Repeat num_cycles="60"><Script name="grow" code="s := s .. s"/>'
                    "</Repeat>\n    </Sequence>\n  </BehaviorTree>\n</root>\n")
    out = tmp_path / "result.json"
    code = main(["run", str(path), "--json", str(out), "--quiet"])
    assert code == 1
    result = json.loads(out.read_text())
    assert result["status"] == "FAILURE"
    assert "grow" in result["failure_reason"]
    assert f"the limit is {MAX_STRING_CHARS} characters" in result["failure_reason"]
    assert out.stat().st_size < 4 * MAX_STRING_CHARS
