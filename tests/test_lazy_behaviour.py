"""LazyBehaviour: the fields of a py_trees Behaviour, with the uuid and logger made on first use,
and the loader's pause of the cyclic garbage collector."""

from __future__ import annotations

import gc
import uuid
from pathlib import Path

import py_trees
import pytest
from tree_support import _fresh_state, write  # noqa: F401 - _fresh_state is the autouse fixture

from placing_bt.tree_files import load_tree
from py_trees_btcpp.nodes.control import AlwaysFailure, AlwaysSuccess, Inverter, Sequence
from py_trees_btcpp.trees import TreeError


def _fields(node: py_trees.behaviour.Behaviour) -> set[str]:
    return set(vars(node)) | {"id", "logger"}


def test_a_lazy_node_has_every_field_of_a_py_trees_behaviour() -> None:
    plain = py_trees.behaviours.Success(name="plain")
    for node in (AlwaysSuccess(name="leaf"), Inverter(name="dec", child=AlwaysSuccess(name="c")),
                 Sequence(name="seq", children=[AlwaysSuccess(name="c")])):
        missing = set(vars(plain)) - _fields(node)
        assert not missing, f"{type(node).__name__} lacks py_trees fields {missing}"
        assert node.status is py_trees.common.Status.INVALID
        assert node.qualified_name == f"{type(node).__qualname__}/{node.name}"
        assert node.blackbox_level is py_trees.common.BlackBoxLevel.NOT_A_BLACKBOX


def test_the_uuid_is_drawn_on_first_use_and_then_stays() -> None:
    first, second = AlwaysSuccess(name="a"), AlwaysSuccess(name="b")
    assert "id" not in vars(first)  # construction did not pay for it
    assert isinstance(first.id, uuid.UUID)
    assert first.id == first.id
    assert first.id != second.id
    replacement = uuid.uuid4()
    first.id = replacement
    assert first.id == replacement


def test_the_logger_is_made_on_first_use_with_py_trees_prefix() -> None:
    node = AlwaysSuccess(name="lazy logger")
    assert "logger" not in vars(node)
    assert node.logger.prefix == py_trees.logging.Logger("lazy logger").prefix


def test_composites_adopt_children_without_drawing_their_uuids() -> None:
    children = [AlwaysSuccess(name="a"), AlwaysFailure(name="b")]
    sequence = Sequence(name="seq", children=children)
    assert sequence.children == children
    assert all(child.parent is sequence for child in children)
    assert all("id" not in vars(child) for child in children)
    extra = AlwaysSuccess(name="c")
    assert sequence.add_child(extra) == extra.id  # py_trees' API: the child's id
    assert extra.parent is sequence


def test_py_trees_tools_that_use_ids_work_on_a_loaded_tree(tmp_path: Path) -> None:
    path = write(tmp_path, "t.xml", """
        <root BTCPP_format="4"><BehaviorTree ID="Main">
          <Sequence><AlwaysSuccess name="one"/><AlwaysSuccess name="two"/></Sequence>
        </BehaviorTree></root>""")
    root = load_tree(path).root
    snapshot = py_trees.visitors.SnapshotVisitor()
    tree = py_trees.trees.BehaviourTree(root)
    tree.visitors.append(snapshot)
    tree.tick()
    assert set(snapshot.visited) == {node.id for node in root.iterate()}
    assert "one" in py_trees.display.unicode_tree(root, show_status=True)
    tree.prune_subtree(root.children[1].id)
    assert [child.name for child in root.children] == ["one"]


@pytest.mark.parametrize("xml", [
    '<root BTCPP_format="4"><BehaviorTree ID="M"><AlwaysSuccess/></BehaviorTree></root>',
    '<root BTCPP_format="4"><BehaviorTree ID="M"><NoSuchNode/></BehaviorTree></root>',
])
def test_loading_leaves_the_garbage_collector_as_it_found_it(tmp_path: Path, xml: str) -> None:
    path = write(tmp_path, "t.xml", xml)
    for enabled in (True, False):
        (gc.enable if enabled else gc.disable)()
        try:
            try:
                load_tree(path)
            except TreeError:
                pass
            assert gc.isenabled() is enabled
        finally:
            gc.enable()
