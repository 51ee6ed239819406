"""The tree-file loader: BT.CPP v4 XML -> py_trees: what valid files build, and the palette
export. Malformed files: tests/test_tree_problems.py; shared helpers: tests/tree_support.py.
"""

from __future__ import annotations

from pathlib import Path

from lxml import etree
from py_trees.common import Status
from tree_support import (  # noqa: F401 - _fresh_state is the autouse fixture
    MAIN_WITH_STAGES,
    PALETTE,
    STAGE,
    Busy,
    DescendUntilContact,
    FailTimes,
    FakeClock,
    IsReady,
    ReadText,
    ReadValue,
    WriteValue,
    _fresh_state,
    assert_problem,
    bb,
    error_of,
    line_of,
    load,
    stages_file,
    tick,
    tree_file,
    write,
)

from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.base import Literal, PortedBehaviour, Reference
from py_trees_btcpp.palette import describe_palette, groot_model_xml
from py_trees_btcpp.ports import input_port
from py_trees_btcpp.registry import register


# --- positive cases ---------------------------------------------------------------------------
def test_subtree_instances_have_their_own_scopes(tmp_path: Path) -> None:
    tree = load(stages_file(tmp_path))
    assert tick(tree) is Status.SUCCESS
    assert (bb("/a/tmp"), bb("/b/tmp")) == (1.5, 2.5)
    assert (bb("/ra"), bb("/rb")) == (1.5, 2.5)  # outputs remapped to the outer scope
    # b's peek ran after a had written its tmp, and still found nothing: scopes are separate.
    assert "main/a/steps/guard/peek" not in ReadValue.seen
    assert "main/b/steps/guard/peek" not in ReadValue.seen
    assert any(f.startswith("main/b/steps/guard/peek: port 'value' reads {tmp} but no node")
               for f in bb(blackboard.FAILURES))
    assert ReadValue.seen["main/b/steps/check"] == 2.5


def test_sources_paths_and_leaves(tmp_path: Path) -> None:
    path = stages_file(tmp_path)
    tree = load(path)
    assert tree.tree_id == "Main"
    assert tree.sources["main/a"] == f"{path}:{line_of(path, 'name=' + chr(34) + 'a')}"
    assert tree.sources["main/b/steps/make"] == f"{path}:{line_of(path, 'make')}"
    assert list(tree.sources)[:3] == ["main", "main/a", "main/a/steps"]
    assert [leaf.path for leaf in tree.leaves][:2] == ["main/a/steps/guard/peek",
                                                       "main/a/steps/make"]
    assert tree.node("main/b/steps/check").name == "check"


def test_main_tree_ports_and_set_overrides(tmp_path: Path) -> None:
    tree = load(stages_file(tmp_path), overrides={"vb": "4"})
    port, value = tree.ports["vb"]
    assert (port.type, value) == (float, 4.0)
    assert tree.ports["label"][1] == "x"
    tick(tree)
    assert bb("/rb") == 4.0


def test_subtree_port_default_applies_when_unbound(tmp_path: Path) -> None:
    path = write(tmp_path, "file.xml", f"""
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main">
            <SubTree ID="Stage" name="only" result="{{r}}"/>
          </BehaviorTree>
        {STAGE}
        </root>
    """)
    tree = load(path)
    tick(tree)
    assert bb("/r") == 9.5  # v unbound: its default 9.5


def test_node_overrides_by_name_and_by_path(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <Sequence name="root">
          <DescendUntilContact name="descend" speed="0.02"/>
          <DescendUntilContact name="other" speed="0.02"/>
        </Sequence>
    """)
    tree = load(path, node_overrides={"descend": {"speed": "0.05", "method": "pca"},
                                      "root/other": {"target": "1;2;3"}})
    assert tree.node("root/descend").binding("speed") == Literal(0.05)
    assert tree.node("root/descend").binding("method") == Literal("pca")
    assert tree.node("root/other").binding("target") == Literal([1.0, 2.0, 3.0])


def test_include_is_relative_to_the_including_file(tmp_path: Path) -> None:
    write(tmp_path, "lib/stage.xml", f'<root BTCPP_format="4">{STAGE}</root>')
    path = write(tmp_path, "file.xml", """
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <include path="lib/stage.xml"/>
          <BehaviorTree ID="Main">
            <SubTree ID="Stage" name="s" v="3.0" result="{out}"/>
          </BehaviorTree>
        </root>
    """)
    tree = load(path)
    make_line = line_of(tmp_path / "lib/stage.xml", "make")
    assert tree.sources["s/steps/make"] == f"{tmp_path}/lib/stage.xml:{make_line}"
    tick(tree)
    assert bb("/out") == 3.0


def test_autoremap_and_root_keys(tmp_path: Path) -> None:
    path = write(tmp_path, "file.xml", """
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main">
            <Sequence name="main">
              <WriteValue name="seed" value="7" out="{shared}"/>
              <SubTree ID="Inner" name="auto" _autoremap="true"/>
              <SubTree ID="Inner" name="closed"/>
            </Sequence>
          </BehaviorTree>
          <BehaviorTree ID="Inner">
            <Sequence name="body">
              <ForceSuccess><ReadValue name="read" value="{shared}"/></ForceSuccess>
              <WriteValue name="up" value="1" out="{@glob}"/>
            </Sequence>
          </BehaviorTree>
        </root>
    """)
    tree = load(path)
    tick(tree)
    assert ReadValue.seen == {"main/auto/body/ForceSuccess/read": 7.0}  # closed: no {shared}
    assert bb("/glob") == 1.0
    assert tree.node("main/closed/body/ForceSuccess/read").binding("value") == \
        Reference("/closed/shared")


def test_default_names_are_unique_among_siblings(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <Sequence>
          <IsReady/>
          <IsReady/>
          <Condition ID="IsReady"/>
        </Sequence>
    """)
    tree = load(path)
    assert [child.name for child in tree.root.children] == ["IsReady", "IsReady_2", "IsReady_3"]


def test_timeout_on_the_robot_clock_halts_its_child(tmp_path: Path) -> None:
    path = tree_file(tmp_path, '<Timeout name="limit" msec="50"><Busy name="work"/></Timeout>')
    tree = load(path)
    clock = FakeClock()
    assert tick(tree, times=5, clock=clock) is Status.RUNNING
    assert tick(tree, times=1, clock=clock) is Status.FAILURE
    assert Busy.halts == 1
    assert blackboard.failure_reason() == "limit: timed out after 0.05 s"


def test_retry_in_a_tree(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <RetryUntilSuccessful name="retry" num_attempts="3">
          <FailTimes name="flaky" times="2"/>
        </RetryUntilSuccessful>
    """)
    tree = load(path)
    assert tick(tree, times=3) is Status.SUCCESS
    assert FailTimes.runs == 3


def test_parallel_counts_in_a_tree(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <Parallel name="par" success_count="2" failure_count="1">
          <IsReady name="a"/>
          <Busy name="b"/>
          <IsReady name="c"/>
        </Parallel>
    """)
    tree = load(path)
    assert tick(tree) is Status.SUCCESS
    assert Busy.halts == 1


def test_set_blackboard_value_is_typed_by_its_readers(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <Sequence name="root">
          <SetBlackboard name="set" value="0.25" output_key="speed"/>
          <ReadValue name="read" value="{speed}"/>
          <SetBlackboard name="label" value="hello" output_key="label"/>
        </Sequence>
    """)
    tick(load(path))
    assert bb("/speed") == 0.25
    assert bb("/label") == "hello"


def test_reference_defaults_follow_the_scope(tmp_path: Path) -> None:
    @register(into=PALETTE, tag="ReadDefault")
    class ReadDefault(PortedBehaviour):
        """Test action whose input defaults to a key."""

        PORTS = (input_port("value", "any", default="{shared}"),)

        def step(self) -> Status:
            return Status.SUCCESS

    path = write(tmp_path, "file.xml", """
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main"><SubTree ID="Inner" name="in" shared="{outer}"/></BehaviorTree>
          <BehaviorTree ID="Inner"><ReadDefault name="r"/></BehaviorTree>
        </root>
    """)
    assert load(path).node("in/r").binding("value") == Reference("/outer")


def test_same_name_reference(tmp_path: Path) -> None:
    path = tree_file(tmp_path, '<WriteValue name="w" value="2" out="{=}"/>')
    assert load(path).node("w").binding("out") == Reference("/out")


def test_a_main_port_without_default_must_be_set(tmp_path: Path) -> None:
    model = """
      <TreeNodesModel><SubTree ID="Main">
        <input_port name="speed" type="float">required</input_port>
      </SubTree></TreeNodesModel>"""
    path = tree_file(tmp_path, '<DescendUntilContact name="d" speed="{speed}"/>', extra=model)
    assert_problem(error_of(path), path, line_of(path, 'name="speed"'),
                   "main tree port 'speed' (float) has no default: set it with --set speed=")
    tree = load(path, overrides={"speed": "0.2"})
    assert tree.node("d").binding("speed") == Literal(0.2)


# --- palette export ---------------------------------------------------------------------------
def test_describe_palette_lists_ports() -> None:
    text = describe_palette(PALETTE)
    assert "DescendUntilContact  [Action]" in text
    assert "in  method : str = oracle  one of {oracle, pca}" in text
    assert "in  speed  : float (required)  - m/s" in text
    assert "IsReady  [Condition]" in text


def test_groot_model_xml(tmp_path: Path) -> None:
    tree = load(stages_file(tmp_path))
    xml = groot_model_xml(PALETTE, [tree])
    model = etree.fromstring(xml.encode())
    assert model.get("BTCPP_format") == "4"
    descend = model.find("TreeNodesModel/Action[@ID='DescendUntilContact']")
    assert descend is not None
    speed = descend.find("input_port[@name='speed']")
    assert speed.get("type") == "double" and speed.text == "m/s"  # BT.CPP's type names
    assert descend.find("input_port[@name='target']").get("default") == "0.0;0.0"
    assert model.find("TreeNodesModel/Condition[@ID='IsReady']") is not None
    stage = model.find("TreeNodesModel/SubTree[@ID='Stage']")
    result = stage.find("output_port[@name='result']")
    assert result.get("type") == "double" and result.get("default") == "{result}"
    assert model.find("TreeNodesModel/Control[@ID='Sequence']") is None  # Groot2 knows those
