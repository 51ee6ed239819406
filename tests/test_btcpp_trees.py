"""Every tree file under ``trees/`` loads in BehaviorTree.CPP itself (through behaviortreepy).

Our palette's nodes are registered in BT.CPP by name (as actions, conditions or decorators).
behaviortreepy's Python leaves cannot declare ports, so the attributes of *our* nodes are taken
out of the copy given to BT.CPP; our own loader checks those against the palette's ports. Every
BT.CPP built-in keeps all its attributes, and SubTree instances, models and includes are as in
the file: that is what BT.CPP judges. Each ``<BehaviorTree>`` of each file is built by its ID.
"""

from __future__ import annotations

import importlib
import shutil
from pathlib import Path

import pytest
from btcpp_oracle import btcpp_available
from lxml import etree

from placing_bt.tree_files import default_palette
from py_trees_btcpp.palette import category, is_builtin

REPO = Path(__file__).resolve().parents[1]
TREE_FILES = sorted((REPO / "trees").rglob("*.xml"))

pytestmark = pytest.mark.skipif(not btcpp_available(),
                                reason="behaviortreepy (the BT.CPP oracle) is not installed")


def _ours() -> dict[str, type]:
    importlib.import_module("sim_world.behaviours")  # the simulator's nodes (SimHandover...)
    return {tag: cls for tag, cls in default_palette().items() if not is_builtin(cls)}


def _strip_our_ports(path: Path, ours: dict[str, type]) -> None:
    tree = etree.parse(str(path))
    for element in tree.iter():
        if not isinstance(element.tag, str):
            continue
        tag = element.get("ID") if element.tag in ("Action", "Condition", "Decorator") \
            else element.tag
        if tag in ours and element.getparent() is not None and \
                element.getparent().tag != "TreeNodesModel":
            for attribute in list(element.attrib):
                if attribute not in ("name", "ID") and not attribute.startswith("_"):
                    del element.attrib[attribute]
    tree.write(str(path))


def _register(bt: object, factory: object, ours: dict[str, type]) -> None:
    success = bt.NodeStatus.SUCCESS  # type: ignore[attr-defined]
    for tag, cls in ours.items():
        kind = category(cls)
        if kind == "Condition":
            factory.register_simple_condition(tag, lambda _node: success)  # type: ignore
        elif kind == "Decorator":
            factory.register_simple_decorator(tag, lambda _node, _child=None: success)  # type: ignore
        else:
            factory.register_simple_action(tag, lambda _node: success)  # type: ignore


@pytest.fixture(scope="module")
def stripped(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("trees") / "trees"
    shutil.copytree(REPO / "trees", folder)
    ours = _ours()
    for path in folder.rglob("*.xml"):
        _strip_our_ports(path, ours)
    return folder


def test_there_are_trees() -> None:
    assert len(TREE_FILES) >= 8


@pytest.mark.parametrize("path", TREE_FILES, ids=lambda p: str(p.relative_to(REPO / "trees")))
def test_tree_file_loads_in_btcpp(path: Path, stripped: Path,
                                  monkeypatch: pytest.MonkeyPatch) -> None:
    import behaviortreepy as bt  # noqa: PLC0415

    copy = stripped / path.relative_to(REPO / "trees")
    tree_ids = [element.get("ID") for element in etree.parse(str(path)).getroot()
                if element.tag == "BehaviorTree"]
    assert tree_ids
    # behaviortreepy cannot pass a path (std::filesystem::path has no binding): give the text,
    # from the file's folder, where BT.CPP resolves <include path=...> then.
    monkeypatch.chdir(copy.parent)
    for tree_id in tree_ids:
        factory = bt.BehaviorTreeFactory()
        _register(bt, factory, _ours())
        factory.register_behavior_tree_from_text(copy.read_text())
        factory.create_tree(tree_id)  # raises (with BT.CPP's message) if BT.CPP refuses it
