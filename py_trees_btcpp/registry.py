"""Node registration: the registry of node classes by tag, below every node module.

A node module registers its classes with ``@register`` when it is imported; the loader reads
the registry (``PALETTE``) when no palette is given. Nothing here imports a node module, so
registering never imports upward.
"""

from __future__ import annotations

from typing import Any, TypeVar

NodeClass = TypeVar("NodeClass", bound=type)

PALETTE: dict[str, type] = {}


def register(cls: NodeClass | None = None, *, tag: str | None = None,
             into: dict[str, type] | None = None) -> Any:
    """Register a node class under ``tag`` (default: its class name); usable as a decorator.

    ``@register``, ``@register(tag="X")`` and ``register(cls, tag=...)`` all work. ``into``
    selects another registry than ``PALETTE`` (tests use their own). Registering a different
    class under a tag already taken raises ValueError; re-registering the same class is a no-op
    (modules may be imported twice, e.g. by pytest).
    """
    registry = PALETTE if into is None else into

    def add(node_class: NodeClass) -> NodeClass:
        name = tag or node_class.__name__
        existing = registry.get(name)
        if existing is not None and not same_class(existing, node_class):
            raise ValueError(f"node tag '{name}' is already registered by "
                             f"{qualified_name(existing)}; cannot register "
                             f"{qualified_name(node_class)}")
        registry[name] = node_class
        return node_class

    return add if cls is None else add(cls)


def same_class(a: type, b: type) -> bool:
    """Whether two classes are one: a module re-imported under the same name defines an equal
    but distinct class."""
    return a is b or (a.__module__ == b.__module__ and a.__qualname__ == b.__qualname__)


def qualified_name(cls: type) -> str:
    """``module.QualName`` of a class (how a palette listing names a node's origin)."""
    return f"{cls.__module__}.{cls.__qualname__}"
