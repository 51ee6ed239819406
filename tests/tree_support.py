"""Shared by the tree-loader tests: a test palette of its own, a fake clock for the timed
decorators, and helpers that write tree files and read their problems."""


from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any, ClassVar

import py_trees
import pytest
from py_trees.common import Status

from placing_bt.tree_files import load_tree
from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.base import PortedBehaviour
from py_trees_btcpp.ports import input_port, output_port
from py_trees_btcpp.registry import register
from py_trees_btcpp.trees import LoadedTree, TreeError

PALETTE: dict[str, type] = {}


@register(into=PALETTE)
class DescendUntilContact(PortedBehaviour):
    """Test action: succeeds at once."""

    PORTS = (
        input_port("speed", float, description="m/s"),
        input_port("method", str, default="oracle", choices=("oracle", "pca")),
        input_port("target", list[float], default=[0.0, 0.0]),
        input_port("limit", int, default=3),
    )

    def step(self) -> Status:
        return Status.SUCCESS


@register(into=PALETTE)
class WriteValue(PortedBehaviour):
    """Test action: copies ``value`` to the output ``out``."""

    PORTS = (input_port("value", float), output_port("out", float))

    def step(self) -> Status:
        self.set("out", self.get("value"))
        return Status.SUCCESS


@register(into=PALETTE)
class ReadValue(PortedBehaviour):
    """Test action: reads ``value`` (fails if nothing wrote it) and remembers it by path."""

    PORTS = (input_port("value", float),)
    seen: ClassVar[dict[str, Any]] = {}

    def step(self) -> Status:
        ReadValue.seen[self.path] = self.get("value")
        return Status.SUCCESS


@register(into=PALETTE)
class ReadText(PortedBehaviour):
    """Test action: reads a str port."""

    PORTS = (input_port("text", str),)

    def step(self) -> Status:
        return Status.SUCCESS


@register(into=PALETTE)
class IsReady(PortedBehaviour):
    """Test condition: always true."""

    CATEGORY = "Condition"

    def step(self) -> Status:
        return Status.SUCCESS


@register(into=PALETTE)
class Busy(PortedBehaviour):
    """Test action: RUNNING forever; counts halts."""

    halts: ClassVar[int] = 0

    def step(self) -> Status:
        return Status.RUNNING

    def halt(self) -> None:
        Busy.halts += 1


@register(into=PALETTE)
class FailTimes(PortedBehaviour):
    """Test action: fails on its first ``times`` runs, then succeeds."""

    PORTS = (input_port("times", int),)
    runs: ClassVar[int] = 0

    def step(self) -> Status:
        FailTimes.runs += 1
        return self.fail("not yet") if FailTimes.runs <= self.get("times") else Status.SUCCESS


class FakeClock:
    """Stands in for the robot: only its clock."""

    def __init__(self) -> None:
        self.now = 0.0

    def time(self) -> float:
        return self.now


@pytest.fixture(autouse=True)
def _fresh_state() -> None:
    blackboard.reset()
    ReadValue.seen.clear()
    Busy.halts = 0
    FailTimes.runs = 0


# --- helpers ----------------------------------------------------------------------------------
def write(directory: Path, name: str, xml: str) -> Path:
    path = directory / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(xml).lstrip())
    return path


def line_of(path: Path, marker: str, occurrence: int = 1) -> int:
    """The line of ``path`` holding the ``occurrence``-th ``marker``."""
    hits = [n for n, line in enumerate(path.read_text().splitlines(), 1) if marker in line]
    return hits[occurrence - 1]


def load(path: Path, **kwargs: Any) -> LoadedTree:
    return load_tree(path, palette=PALETTE, **kwargs)


def error_of(path: Path, **kwargs: Any) -> TreeError:
    with pytest.raises(TreeError) as caught:
        load(path, **kwargs)
    return caught.value


def tick(tree: LoadedTree, times: int = 1, clock: FakeClock | None = None,
         dt: float = 0.01) -> Status:
    runner = py_trees.trees.BehaviourTree(tree.root)
    runner.setup(robot=clock or FakeClock())
    for _ in range(times):
        runner.tick()
        if clock is not None:
            clock.now += dt
    return tree.root.status


def tree_file(tmp_path: Path, body: str, name: str = "file.xml", extra: str = "") -> Path:
    """A one-tree file whose main tree's root is ``body``."""
    return write(tmp_path, name, f"""
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main">
        {textwrap.indent(textwrap.dedent(body).strip(), "    ")}
          </BehaviorTree>
        {extra}
        </root>
    """)


def bb(key: str) -> Any:
    return py_trees.blackboard.Blackboard.get(key)


STAGE_TREE = """
  <BehaviorTree ID="Stage">
    <Sequence name="steps">
      <ForceSuccess name="guard"><ReadValue name="peek" value="{tmp}"/></ForceSuccess>
      <WriteValue name="make" value="{v}" out="{tmp}"/>
      <ReadValue name="check" value="{tmp}"/>
      <WriteValue name="export" value="{tmp}" out="{result}"/>
    </Sequence>
  </BehaviorTree>
"""
STAGE_MODEL = """
    <SubTree ID="Stage">
      <input_port name="v" type="float" default="9.5">value to pass through</input_port>
      <output_port name="result" type="float">the value, exported</output_port>
    </SubTree>
"""
STAGE = f"{STAGE_TREE}  <TreeNodesModel>{STAGE_MODEL}  </TreeNodesModel>\n"

MAIN_TREE = """
  <BehaviorTree ID="Main">
    <Sequence name="main">
      <SubTree ID="Stage" name="a" v="1.5" result="{ra}"/>
      <SubTree ID="Stage" name="b" v="{vb}" result="{rb}"/>
    </Sequence>
  </BehaviorTree>
"""
MAIN_MODEL = """
    <SubTree ID="Main">
      <input_port name="vb" type="float" default="2.5">value for stage b</input_port>
      <input_port name="label" type="str" default="x">unused</input_port>
    </SubTree>
"""
MAIN_WITH_STAGES = f"{MAIN_TREE}  <TreeNodesModel>{MAIN_MODEL}  </TreeNodesModel>\n"


def stages_file(tmp_path: Path) -> Path:
    # One <TreeNodesModel> per file: BT.CPP refuses a second one.
    return write(tmp_path, "file.xml", f"""
        <root BTCPP_format="4" main_tree_to_execute="Main">
        {MAIN_TREE}
        {STAGE_TREE}
          <TreeNodesModel>{MAIN_MODEL}{STAGE_MODEL}</TreeNodesModel>
        </root>
    """)


def assert_problem(error: TreeError, path: Path, line: int, *words: str) -> None:
    text = str(error)
    assert f"file.xml:{line}:" in text, text
    for word in words:
        assert word in text, text


def assert_warning(tree: LoadedTree, path: Path, line: int, *words: str) -> None:
    """``tree`` loaded with a warning at ``path:line`` that says every one of ``words``."""
    texts = [str(warning) for warning in tree.warnings]
    matching = [text for text in texts if text.startswith(f"{path}:{line}: ")
                and all(word in text for word in words)]
    assert matching, texts
