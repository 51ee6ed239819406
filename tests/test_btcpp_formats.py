"""What BT.CPP and Groot2 write is accepted: anonymous trees, a choice of tree, ``_`` metadata,
``description=`` on model ports, BT.CPP type names, extra ``<root>`` attributes; and what we
write for Groot2 uses BT.CPP's type names."""

from __future__ import annotations

from pathlib import Path

import pytest

from placing_bt.commands.trial import palette as trial_palette
from placing_bt.tree_files import load_tree
from py_trees_btcpp.palette import groot_model_xml
from py_trees_btcpp.trees import TreeError


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "tree.xml"
    path.write_text(text)
    return path


def test_a_single_anonymous_tree_is_the_main_tree(tmp_path: Path) -> None:
    path = write(tmp_path, '<root BTCPP_format="4" project_path="x.btproj">\n'
                           "  <BehaviorTree _description='from Groot2'>\n"
                           "    <AlwaysSuccess _description='a leaf' _uid='7'/>\n"
                           "  </BehaviorTree>\n</root>\n")
    tree = load_tree(path, palette={})
    assert tree.tree_id == "BehaviorTree_0"  # BT.CPP's name for it
    assert tree.root.name == "AlwaysSuccess"


TWO_TREES = """<root BTCPP_format="4">
  <BehaviorTree ID="First"><AlwaysSuccess/></BehaviorTree>
  <BehaviorTree ID="Second"><AlwaysFailure/></BehaviorTree>
</root>
"""


def test_without_main_tree_to_execute_the_tree_is_chosen(tmp_path: Path) -> None:
    path = write(tmp_path, TWO_TREES)
    assert load_tree(path, palette={}, tree_id="Second").root.name == "AlwaysFailure"
    with pytest.raises(TreeError, match="choose one with --tree ID"):
        load_tree(path, palette={})
    with pytest.raises(TreeError, match="--tree Secnd: no such tree \\(did you mean 'Second'"):
        load_tree(path, palette={}, tree_id="Secnd")


def test_btcpp_type_names_and_descriptions_in_models(tmp_path: Path) -> None:
    path = write(tmp_path, """<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main"><Sleep msec="{wait}"/></BehaviorTree>
  <TreeNodesModel>
    <SubTree ID="Main">
      <input_port name="wait" type="unsigned int" default="0" description="ms"/>
      <input_port name="label" type="std::string" default="x"/>
      <input_port name="gains" type="std::vector&lt;double&gt;" default="1;2"/>
      <input_port name="scale" type="double" default="0.5"/>
      <input_port name="blob" type="BT::AnyTypeAllowed" default="y"/>
      <output_port name="out" type="bool" default="{out}"/>
    </SubTree>
  </TreeNodesModel>
</root>
""")
    tree = load_tree(path, palette={})
    assert tree.ports["gains"][1] == [1.0, 2.0]
    assert tree.ports["scale"][1] == 0.5
    assert tree.ports["wait"][0].description == "ms"


def test_a_misspelt_pre_condition_is_not_taken_for_metadata(tmp_path: Path) -> None:
    path = write(tmp_path, '<root BTCPP_format="4"><BehaviorTree ID="M">'
                           '<AlwaysSuccess _skipif="true"/></BehaviorTree></root>')
    with pytest.raises(TreeError, match="unknown attribute '_skipif' \\(did you mean '_skipIf'"):
        load_tree(path, palette={})


def test_a_v3_node_is_refused_with_what_to_use(tmp_path: Path) -> None:
    path = write(tmp_path, '<root BTCPP_format="4"><BehaviorTree ID="M">'
                           '<BlackboardCheckInt value_A="1" value_B="2" '
                           'return_on_mismatch="FAILURE">'
                           "<AlwaysSuccess/></BlackboardCheckInt></BehaviorTree></root>")
    with pytest.raises(TreeError, match="BT.CPP v3\\) is not a v4 node: use <ScriptCondition"):
        load_tree(path, palette={})


def test_groot_export_uses_btcpp_type_names_and_subtree_models() -> None:
    repo = Path(__file__).resolve().parents[1]
    palette = trial_palette()
    text = groot_model_xml(palette, [load_tree(repo / "trees" / "place_with_recovery.xml",
                                               palette=palette)])
    assert 'type="double"' in text and 'type="std::string"' in text
    assert 'type="float"' not in text and 'type="str"' not in text
    assert '<SubTree ID="PlaceSafe">' in text
    assert '<output_port name="contact_time" type="double" default="{contact_time}">' in text
