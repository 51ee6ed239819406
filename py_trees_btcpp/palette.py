"""The node palette: every node type a tree file may name, by its tag, described.

A palette is a mapping tag -> node class (``registry.PALETTE``, or one of your own). This
module describes one: as plain text (``describe_palette``) and as the BehaviorTree.CPP v4
``<TreeNodesModel>`` that Groot2 reads (``groot_model_xml``).
"""

from __future__ import annotations

import inspect
from collections.abc import Iterable, Mapping
from typing import Any, Protocol
from xml.sax.saxutils import escape, quoteattr

from py_trees_btcpp.ports import Direction, Port
from py_trees_btcpp.registry import qualified_name


class LoadedTree(Protocol):
    """What the Groot2 model needs of a loaded tree (``py_trees_btcpp.trees.LoadedTree``)."""

    subtree_ports: Mapping[str, tuple[Port, ...]]

# BT.CPP's own node models (Groot2 knows them): never written into a <TreeNodesModel>.
_BUILTIN_ATTRIBUTE = "BUILTIN"


def is_builtin(cls: type) -> bool:
    """Whether ``cls`` stands for a standard BehaviorTree.CPP node (Groot2 has its model)."""
    return bool(getattr(cls, _BUILTIN_ATTRIBUTE, False))


def category(cls: type) -> str:
    """Action | Condition | Decorator | Control."""
    return str(getattr(cls, "CATEGORY", "Action"))


def ports_of(cls: type) -> tuple[Port, ...]:
    return tuple(getattr(cls, "PORTS", ()))


# --- text listing ---------------------------------------------------------------------------
def describe_palette(palette: Mapping[str, type]) -> str:
    """A plain-text listing: each node, its category, summary and ports."""
    blocks = [_describe_node(tag, cls) for tag, cls in sorted(palette.items(), key=_sort_key)]
    return "\n\n".join(blocks) + "\n"


def _sort_key(item: tuple[str, type]) -> tuple[bool, str, str]:
    tag, cls = item
    return (is_builtin(cls), category(cls), tag)


def _describe_node(tag: str, cls: type) -> str:
    origin = "built-in" if is_builtin(cls) else qualified_name(cls)
    lines = [f"{tag}  [{category(cls)}]  ({origin})"]
    summary = _summary(cls)
    if summary:
        lines.append(f"    {summary}")
    ports = ports_of(cls)
    if not ports:
        lines.append("    (no ports)")
    width = max((len(port.name) for port in ports), default=0)
    for port in ports:
        lines.append(f"    {_port_line(port, width)}")
    return "\n".join(lines)


def _summary(cls: type) -> str:
    doc = inspect.getdoc(cls) or ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


def _port_line(port: Port, width: int) -> str:
    direction = {"input": "in ", "output": "out", "inout": "i/o"}[port.direction.value]
    text = f"{direction} {port.name.ljust(width)} : {port.type_name}"
    if port.default is not None:
        text += f" = {format_literal(port.default) or chr(34) * 2}"  # show '' as ""
    elif port.required:
        text += " (required)"
    if port.choices:
        text += f"  one of {{{', '.join(port.choices)}}}"
    if port.range is not None:
        text += f"  in {port.range}"
    if port.description:
        text += f"  - {port.description}"
    return text


def format_literal(value: Any) -> str:
    """A value written back as a tree-file literal (the inverse of ports.convert_literal)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return ";".join(format_literal(v) for v in value)
    return str(value)


# --- Groot2 model -----------------------------------------------------------------------------
def groot_model_xml(palette: Mapping[str, type], trees: Iterable[LoadedTree] = ()) -> str:
    """A BT.CPP v4 file with a ``<TreeNodesModel>`` of our nodes (and the trees' SubTrees).

    Standard BT.CPP nodes are left out: Groot2 has their models and would flag a redefinition.
    """
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', '<root BTCPP_format="4">',
             "  <TreeNodesModel>"]
    for tag, cls in sorted(palette.items()):
        if not is_builtin(cls):
            lines += _model_element(category(cls), tag, ports_of(cls))
    for subtree_id, ports in sorted(_subtree_models(trees).items()):
        lines += _model_element("SubTree", subtree_id, ports)
    lines += ["  </TreeNodesModel>", "</root>"]
    return "\n".join(lines) + "\n"


def _subtree_models(trees: Iterable[LoadedTree]) -> dict[str, tuple[Port, ...]]:
    models: dict[str, tuple[Port, ...]] = {}
    for tree in trees:
        models.update(tree.subtree_ports)
    return models


def _model_element(kind: str, node_id: str, ports: Iterable[Port]) -> list[str]:
    ports = tuple(ports)
    if not ports:
        return [f"    <{kind} ID={quoteattr(node_id)}/>"]
    lines = [f"    <{kind} ID={quoteattr(node_id)}>"]
    lines += [f"      {_port_element(port)}" for port in ports]
    lines.append(f"    </{kind}>")
    return lines


_PORT_TAG: dict[Direction, str] = {Direction.INPUT: "input_port",
                                   Direction.OUTPUT: "output_port",
                                   Direction.INOUT: "inout_port"}


# Our type names -> BT.CPP's (what Groot2 shows and BT.CPP's own models use).
BTCPP_TYPE_NAMES: dict[str, str] = {
    "str": "std::string", "float": "double", "int": "int", "bool": "bool",
    "list[float]": "std::vector<double>", "any": "BT::AnyTypeAllowed", "script": "std::string",
}


def btcpp_type_name(port: Port) -> str:
    return BTCPP_TYPE_NAMES.get(port.type_name, port.type_name)


def _port_element(port: Port) -> str:
    tag = _PORT_TAG[port.direction]
    attributes = f"name={quoteattr(port.name)} type={quoteattr(btcpp_type_name(port))}"
    if port.default is not None:
        attributes += f" default={quoteattr(format_literal(port.default))}"
    elif port.direction is Direction.OUTPUT:
        # BT.CPP counts a model port without a default as mandatory; an output writes its
        # own key unless an instance remaps it.
        attributes += f" default={quoteattr('{' + port.name + '}')}"
    description = port.description
    if port.choices:
        description = f"{description} (one of {', '.join(port.choices)})".strip()
    return f"<{tag} {attributes}>{escape(description)}</{tag}>"

