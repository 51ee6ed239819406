"""The stricter placement rule: a release more than 10 mm above the table is a drop.

``CheckPlacement`` reports ``release_height_m``, the held object's lowest point above the table
top when the gripper was first commanded open, and fails a release from higher up whatever the
object did next. The campaign's success is the tree's, so it follows the same rule.
"""

from __future__ import annotations

import json
from pathlib import Path

from placing_bt.commands.cli import main

TREES = Path(__file__).resolve().parents[1] / "trees"

DROP_TREE = """<root BTCPP_format="4" main_tree_to_execute="Drop">
  <BehaviorTree ID="Drop">
    <Sequence name="trial">
      <SimHandover name="handover" object="cylinder" in_hand_deg="0"/>
      <OpenGripper name="open"/>
      <CheckPlacement name="check" settle="1.5"/>
    </Sequence>
  </BehaviorTree>
</root>
"""


def run(tmp_path: Path, tree: Path, *args: str) -> tuple[int, dict]:
    out = tmp_path / "r.json"
    code = main(["run", str(tree), *args, "--json", str(out), "--quiet"])
    return code, json.loads(out.read_text())


def test_opening_in_the_air_is_a_drop_whatever_the_object_did(tmp_path: Path) -> None:
    tree = tmp_path / "drop.xml"
    tree.write_text(DROP_TREE)
    code, result = run(tmp_path, tree)
    assert code == 1 and result["status"] == "FAILURE"
    height = result["blackboard"]["/release_height_m"]
    assert height > 0.010
    assert "object dropped: released" in result["failure_reason"]
    assert f"{height * 1000:.0f} mm above the table" in result["failure_reason"]


def test_a_placement_releases_at_the_table(tmp_path: Path) -> None:
    code, result = run(tmp_path, TREES / "place_cylinder.xml", "--set", "in_hand_deg=20",
                       "--set", "method=oracle")
    assert code == 0, result["failure_reason"]
    height = result["blackboard"]["/release_height_m"]
    assert -0.005 <= height <= 0.010
    assert result["blackboard"]["/placement_success"] is True
