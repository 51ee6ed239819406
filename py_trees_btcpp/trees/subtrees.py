"""SubTree instances: scopes, port remapping, models' defaults."""

from __future__ import annotations

from lxml import etree
from py_trees.behaviour import Behaviour

from py_trees_btcpp.diagnostics import did_you_mean as _did_you_mean
from py_trees_btcpp.nodes.base import Reference, scoped_key
from py_trees_btcpp.nodes.control import SubTreeNode
from py_trees_btcpp.nodes.prepost import ATTRIBUTES as PREPOST_ATTRIBUTES
from py_trees_btcpp.palette import format_literal
from py_trees_btcpp.ports import (
    Direction,
    Port,
    PortTypeError,
    check_value,
    convert_literal,
)
from py_trees_btcpp.trees.format import (
    INVALID_VALUE,
    child_elements,
    is_reference_default,
    join_path,
    keys_in,
    script_names,
)
from py_trees_btcpp.trees.records import (
    Attribute,
    Bound,
    Document,
    KeyUse,
    Scope,
    Text,
    TreeDef,
    TreeModel,
)


class SubTrees:
    """Loader methods: SubTree instances: scopes, port remapping, models' defaults."""

    # --- SubTree instances -------------------------------------------------------------------
    def build_subtree(self, doc: Document, element: etree._Element, scope: Scope,
                      parent_path: str, name: str, stack: tuple[str, ...]) -> Behaviour | None:
        where = doc.where(element)
        tree_id = element.get("ID")
        path = join_path(parent_path, name)
        if not tree_id:
            self.error(where, "<SubTree> needs ID=\"TreeID\"")
            return None
        if child_elements(element):
            self.error(where, f"SubTree '{name}' takes no child elements (its tree is "
                              f"<BehaviorTree ID=\"{tree_id}\">)")
        definition = self.trees.get(tree_id)
        if definition is None:
            self.error(doc.where(element, "ID"), f"unknown SubTree ID '{tree_id}'"
                                                 f"{_did_you_mean(tree_id, self.trees)}")
            return None
        if tree_id in stack:
            cycle = " -> ".join((*stack, tree_id))
            self.error(where, f"recursive SubTree '{tree_id}': {cycle}")
            return None
        self.sources[path] = where
        prefix = scoped_key(scope.prefix, name)
        if not self.claim_scope(prefix, where, name):
            return None
        inner = self.subtree_scope(doc, element, definition, scope, prefix, path, name)
        if inner is None:
            return None
        child = self.build_tree(definition, inner, path, (*stack, tree_id))
        if child is None:
            return None
        node = SubTreeNode(name=name, child=child, tree_id=tree_id, scope=prefix)
        if not self.attach_conditions(doc, element, node, scope, f"SubTree '{name}' ({tree_id})"):
            return None
        return node

    def claim_scope(self, prefix: str, where: str, name: str) -> bool:
        if prefix in self.scopes:
            self.error(where, f"SubTree instance name '{name}' is used twice in one scope "
                              f"(also at {self.scopes[prefix]}): each instance gets its own "
                              f"blackboard scope ({prefix}), so give each a unique name")
            return False
        self.scopes[prefix] = where
        return True

    def subtree_scope(self, doc: Document, element: etree._Element, definition: TreeDef,
                      outer: Scope, prefix: str, path: str, name: str) -> Scope | None:
        tree_id = definition.tree_id
        label = f"SubTree '{name}' ({tree_id})"
        autoremap = self.autoremap(doc, element, label)
        model = self.models.get(tree_id)
        bindings: dict[str, Bound] = {}
        ok = autoremap is not None
        attributes = self.attributes(doc, element, path, name, ("ID", "name", "_autoremap"),
                                     label)
        for attribute in attributes:
            port = self.subtree_port(attribute, model, definition)
            bound = self.bind_subtree_port(attribute, port, outer, path) if port else None
            if bound is None:
                ok = False
            else:
                bindings[attribute.name] = bound
        if model is not None and not autoremap:
            ok = self.unbound_subtree_ports(model, bindings, outer, path, doc.where(element),
                                            label) and ok
        if not ok:
            return None
        return Scope(prefix, tree_id, bindings, bool(autoremap), outer)

    def autoremap(self, doc: Document, element: etree._Element, label: str) -> bool | None:
        text = element.get("_autoremap", "false")
        try:
            return bool(convert_literal(Port("_autoremap", Direction.INPUT, bool), text))
        except PortTypeError as error:
            self.error(doc.where(element, "_autoremap"), f"{label}: _autoremap: {error}")
            return None

    def subtree_port(self, attribute: Attribute, model: TreeModel | None,
                     definition: TreeDef) -> Port | None:
        """The declared port an instance attribute binds (an untyped one if nothing is declared)."""
        if model is not None:
            port = model.ports.get(attribute.name)
            if port is None:
                self.error(attribute.where, f"{attribute.label} has no port '{attribute.name}'"
                           f"{_did_you_mean(attribute.name, model.ports)}; declared ports: "
                           f"{', '.join(model.ports) or 'none'} (at {model.where})")
            return port
        used = self.keys_used(definition.element)
        if used is not None and attribute.name not in used:
            # BT.CPP remaps it all the same (nothing reads it): a typo or a leftover.
            self.warn(attribute.where, f"{attribute.label}: its tree never uses "
                      f"{{{attribute.name}}}{_did_you_mean(attribute.name, used)}, so "
                      f"{attribute.name}=\"{attribute.text}\" has no effect")
        return Port(attribute.name, Direction.INOUT, "any")

    def bind_subtree_port(self, attribute: Attribute, port: Port, outer: Scope,
                          path: str) -> Bound | None:
        try:
            bound = self.reference(attribute.text, port.name, outer)
        except ValueError as error:
            self.error(attribute.where, f"{attribute.label}: port '{port.name}': {error}")
            return None
        if bound is None:
            if port.direction is Direction.OUTPUT:
                self.error(attribute.where, f"{attribute.label}: output port '{port.name}' needs "
                           f"a blackboard key like {{{port.name}}}, got '{attribute.text}'")
                return None
            value = self.typed_text(port, attribute.text, attribute.where,
                                    f"{attribute.label}: port '{port.name}'")
            if value is INVALID_VALUE:
                return None
            return Text(attribute.text, value, port.type != "any", attribute.where)
        if isinstance(bound, Reference):
            if port.type != "any":
                self.key_uses.append((KeyUse(bound.key, port, path, attribute.where),
                                      port.direction))
            return bound
        return self.forward_literal(attribute, port, bound)

    def forward_literal(self, attribute: Attribute, port: Port, bound: Text) -> Bound | None:
        """An outer literal passed on to an inner port (``inner="{outer_port}"``)."""
        if port.direction is Direction.OUTPUT:
            self.error(attribute.where, f"{attribute.label}: output port '{port.name}' is "
                       f"bound to {attribute.text} = '{bound.text}' (set at {bound.where}), a "
                       "literal: an output needs a blackboard key")
            return None
        if port.type == "any" or not bound.typed:
            value = self.typed_text(port, bound.text, attribute.where,
                                    f"{attribute.label}: port '{port.name}'")
            if value is INVALID_VALUE:
                return None
            return Text(bound.text, value, port.type != "any", bound.where)
        try:
            return Text(bound.text, check_value(port, bound.value), True, bound.where)
        except PortTypeError as error:
            self.error(attribute.where, f"{attribute.label}: port '{port.name}': {error}")
            return None

    def unbound_subtree_ports(self, model: TreeModel, bindings: dict[str, Bound], outer: Scope,
                              path: str, where: str, label: str) -> bool:
        """A declared port the instance does not remap takes its default; one without a
        default is an error, whatever its direction (BT.CPP 4.10, src/xml_parsing.cpp: "is
        defining a mandatory port called [...], but you are not remapping it")."""
        ok = True
        for port in model.ports.values():
            if port.name in bindings:
                continue
            port_where = model.port_lines[port.name]
            if port.default is None:
                self.error(where, f"{label}: missing required port '{port.name}' "
                                  f"({port.type_name}; declared at {port_where} without a "
                                  "default): remap it on the instance, or give the model a "
                                  "default")
                ok = False
            elif port.direction is not Direction.INPUT:
                if port.default == f"{{{port.name}}}":
                    # Its own name: the instance's own key here (the shipped household trees
                    # keep one result per object so). BT.CPP writes the parent's key of that
                    # name instead; docs/trees.md lists this difference.
                    continue
                # "{key}": as if the instance had written port="{key}"
                default = Attribute(port.name, str(port.default), port_where, label)
                bound = self.bind_subtree_port(default, port, outer, path)
                if bound is None:
                    ok = False
                else:
                    bindings[port.name] = bound
            else:
                bindings[port.name] = Text(format_literal(port.default), port.default,
                                            port.type != "any", port_where)
        return ok

    def keys_used(self, tree: etree._Element) -> set[str] | None:
        """Keys a tree names as ``{key}``, in attributes or port defaults (None when a nested
        _autoremap makes that unknowable)."""
        used: set[str] = set()
        for element in tree.iter():
            if not isinstance(element.tag, str):
                continue
            if element.tag == "SubTree" and element.get("_autoremap", "").lower() in ("true",
                                                                                       "1"):
                return None
            for attribute, text in element.attrib.items():
                used |= keys_in(attribute, text)
                if attribute in PREPOST_ATTRIBUTES or attribute in ("code", "if"):
                    used |= script_names(text)
            cls = self.palette.get(self.default_name(element))
            for port in getattr(cls, "PORTS", ()):
                if port.name not in element.attrib and is_reference_default(port):
                    used |= keys_in(port.name, port.default)
        return used

