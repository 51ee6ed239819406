"""The tree as BT.CPP numbers and writes it: uids, full paths, subtrees, the FULLTREE XML.

BT.CPP gives every node of the expanded tree a uid from 1 in creation order: depth first, a
SubTree's nodes right after the SubTree node. ``tree.subtrees`` lists the main tree first, then
each SubTree instance as it is met; the status buffer holds each subtree's nodes in turn.
A node's name is its ``name`` attribute or else its node ID; its full path is the subtree's
instance path, "/", the name, and "::uid" when the name is the node ID.

``TreeLayout`` pairs each py_trees behaviour of a loaded tree with its element of the tree
file (the loader builds one behaviour per element, SubTrees as a ``SubTreeNode`` over the
subtree's root), so that the XML shows the attributes as written, like BT.CPP's.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree
from py_trees.behaviour import Behaviour

from py_trees_btcpp.nodes.decorators import SubTreeNode
from py_trees_btcpp.palette import format_literal, groot_model_xml, ports_of
from py_trees_btcpp.ports import Direction
from py_trees_btcpp.trees import LoadedTree

_GENERIC_TAGS = ("Action", "Condition", "Decorator", "Control")
_PARSER = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False,
                          remove_comments=True, remove_pis=True)
_CONDITION_ATTRIBUTES = ("_failureIf", "_successIf", "_skipIf", "_while", "_onSuccess",
                         "_onFailure", "_post", "_onHalted")


@dataclass
class LayoutNode:
    uid: int
    behaviour: Behaviour
    element: etree._Element
    node_id: str  # the registration ID (tag)
    name: str  # BT.CPP's name: the name attribute, else the node ID
    path: str  # BT.CPP's full path
    subtree: int  # index into TreeLayout.subtrees


@dataclass
class Subtree:
    tree_id: str
    instance: str  # the instance path ("" for the main tree)
    scope: str  # our blackboard scope ("/" for the main tree)
    nodes: list[LayoutNode] = field(default_factory=list)


class TreeLayout:
    """uids, paths and XML of a loaded tree; ``palette`` gives the TreeNodesModel."""

    def __init__(self, loaded: LoadedTree, *, palette: Mapping[str, type],
                 search_path: tuple[Path, ...] = ()) -> None:
        self.loaded = loaded
        self.palette = palette
        self.classes = {cls: tag for tag, cls in palette.items()}
        self.definitions, self.subtree_defaults = _definitions(Path(loaded.file), search_path)
        self.nodes: list[LayoutNode] = []
        self.subtrees: list[Subtree] = []
        self.by_behaviour: dict[int, LayoutNode] = {}
        main = Subtree(loaded.tree_id, "", "/")
        self.subtrees.append(main)
        self._walk(loaded.root, self._root_element(loaded.tree_id), 0, "")
        self.by_uid = {node.uid: node for node in self.nodes}

    # --- numbering ---------------------------------------------------------------------------
    def _root_element(self, tree_id: str) -> etree._Element:
        definition = self.definitions.get(tree_id)
        if definition is None:
            raise ValueError(f"no <BehaviorTree ID=\"{tree_id}\"> in {self.loaded.file}")
        children = _elements(definition)
        if len(children) != 1:
            raise ValueError(f"<BehaviorTree ID=\"{tree_id}\"> needs exactly one root node")
        return children[0]

    def _walk(self, behaviour: Behaviour, element: etree._Element, subtree: int,
              prefix: str) -> None:
        uid = len(self.nodes) + 1
        node_id = _node_id(element)
        name = element.get("name") or node_id
        path = prefix + name + (f"::{uid}" if name == node_id else "")
        node = LayoutNode(uid, behaviour, element, node_id, name, path, subtree)
        self.nodes.append(node)
        self.subtrees[subtree].nodes.append(node)
        self.by_behaviour[id(behaviour)] = node
        if isinstance(behaviour, SubTreeNode):
            self._walk_subtree(node, behaviour, subtree)
            return
        children = _elements(element)
        if len(children) != len(behaviour.children):
            raise ValueError(f"node '{path}' has {len(behaviour.children)} children in the "
                             f"tree but {len(children)} in {self.loaded.file}")
        for child, child_element in zip(behaviour.children, children, strict=True):
            self._walk(child, child_element, subtree, prefix)

    def _walk_subtree(self, node: LayoutNode, behaviour: SubTreeNode, parent: int) -> None:
        outer = self.subtrees[parent].instance
        own = node.element.get("name") or f"{node.node_id}::{node.uid}"
        instance = f"{outer}/{own}" if outer else own
        node.path = instance
        self.subtrees.append(Subtree(node.node_id, instance, behaviour.scope))
        self._walk(behaviour.decorated, self._root_element(node.node_id),
                   len(self.subtrees) - 1, instance + "/")

    # --- what BT.CPP serves ------------------------------------------------------------------
    def status_order(self) -> Iterator[LayoutNode]:
        """The nodes in the status buffer's order: subtree by subtree."""
        for subtree in self.subtrees:
            yield from subtree.nodes

    def node_of(self, behaviour: Behaviour) -> LayoutNode | None:
        return self.by_behaviour.get(id(behaviour))

    def xml(self) -> str:
        """WriteTreeToXML(tree, add_metadata=true): each subtree's nodes with _uid/_fullpath,
        and the palette's TreeNodesModel."""
        root = etree.Element("root", BTCPP_format="4")
        for subtree in self.subtrees:
            element = etree.SubElement(root, "BehaviorTree", ID=subtree.tree_id,
                                       _fullpath=subtree.instance)
            self._write(subtree.nodes[0], element)
        models = etree.SubElement(root, "TreeNodesModel")
        palette_doc = etree.fromstring(groot_model_xml(self.palette).encode(), _PARSER)
        for model in palette_doc.findall("TreeNodesModel/*"):
            models.append(model)
        etree.indent(root, space="    ")
        return etree.tostring(root, encoding="unicode")

    def _write(self, node: LayoutNode, parent: etree._Element) -> None:
        subtree = isinstance(node.behaviour, SubTreeNode)
        element = etree.SubElement(parent, "SubTree" if subtree else node.node_id)
        if subtree:
            element.set("ID", node.node_id)
            element.set("_fullpath", node.path)
        else:
            element.set("name", node.name)
        element.set("_uid", str(node.uid))
        for key, value in self._port_attributes(node).items():
            element.set(key, value)
        for key in _CONDITION_ATTRIBUTES:
            if node.element.get(key) is not None:
                element.set(key, node.element.get(key))
        if isinstance(node.behaviour, SubTreeNode):
            return
        for child in node.behaviour.children:
            self._write(self.by_behaviour[id(child)], element)

    def _port_attributes(self, node: LayoutNode) -> dict[str, str]:
        """The written ports, then BT.CPP's defaults for unwritten ones (as it stores them)."""
        written = {key: value for key, value in node.element.attrib.items()
                   if _is_port_name(key)}
        if isinstance(node.behaviour, SubTreeNode):
            return written
        for port in ports_of(type(node.behaviour)):
            if port.name in written or port.default is None:
                continue
            text = format_literal(port.default)
            if port.direction is not Direction.OUTPUT or _is_reference(text):
                written[port.name] = text
        return written


def _is_port_name(key: str) -> bool:
    return key not in ("name", "ID") and not key.startswith("_")


def _is_reference(text: str) -> bool:
    return len(text) >= 3 and text.startswith("{") and text.endswith("}")


def _node_id(element: etree._Element) -> str:
    if element.tag in (*_GENERIC_TAGS, "SubTree"):
        return str(element.get("ID"))
    return str(element.tag)


def _elements(element: etree._Element) -> list[etree._Element]:
    return [child for child in element if isinstance(child.tag, str)]


def _definitions(path: Path, search_path: tuple[Path, ...]
                 ) -> tuple[dict[str, etree._Element], dict[str, dict[str, str]]]:
    """Every <BehaviorTree> of ``path`` and the files it includes, by ID, and the input-port
    defaults of each <TreeNodesModel> SubTree model (the loader has already checked them: this
    only finds them again)."""
    found: dict[str, etree._Element] = {}
    defaults: dict[str, dict[str, str]] = {}
    pending, seen = [path.resolve()], set()
    while pending:
        current = pending.pop()
        if current in seen:
            continue
        seen.add(current)
        document = etree.parse(str(current), _PARSER).getroot()
        for child in _elements(document):
            if child.tag == "BehaviorTree" and child.get("ID"):
                found.setdefault(str(child.get("ID")), child)
            elif child.tag == "include" and child.get("path"):
                pending.append(_include(current, str(child.get("path")), search_path))
            elif child.tag == "TreeNodesModel":
                for model in child.findall("SubTree"):
                    defaults.setdefault(str(model.get("ID")), {
                        str(port.get("name")): str(port.get("default"))
                        for port in model.findall("input_port")
                        if port.get("default") is not None})
    return found, defaults


def _include(current: Path, text: str, search_path: tuple[Path, ...]) -> Path:
    candidate = Path(text)
    if candidate.is_absolute():
        return candidate
    for folder in (current.parent, *search_path):
        if (folder / candidate).is_file():
            return (folder / candidate).resolve()
    return (current.parent / candidate).resolve()
