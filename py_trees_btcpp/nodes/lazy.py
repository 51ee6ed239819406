"""LazyBehaviour: py_trees' Behaviour whose uuid and logger are made on first use.

``py_trees.behaviour.Behaviour.__init__`` draws a ``uuid4`` (an ``os.urandom`` call) and builds a
logger for every node. For a tree file of thousands of nodes that was most of the load time,
yet most nodes never need either: the id serves display and child removal, the logger the first
tick. Every node class of ours derives from LazyBehaviour (leaves directly; decorators and
composites through py_trees' Decorator and Composite, whose ``super().__init__`` lands here by
the method resolution order), so a node pays for them only when something asks.

The fields are py_trees 2.6's, one for one; ``tests/test_lazy_behaviour.py`` compares them with a
plain Behaviour's, so a py_trees upgrade that adds one fails there, not in a tree.
"""

from __future__ import annotations

import functools
import uuid

from py_trees import common, logging
from py_trees.behaviour import Behaviour


class LazyBehaviour(Behaviour):
    """A py_trees Behaviour, constructed without its two costly fields (see the module doc)."""

    def __init__(self, name: str) -> None:  # not Behaviour.__init__: see the module doc
        if not isinstance(name, str):
            raise TypeError(f"a behaviour name should be a string, but you passed in {type(name)}")
        self.name = name
        self.blackboards = []
        self.qualified_name = f"{self.__class__.__qualname__}/{name}"
        self.status = common.Status.INVALID
        self.iterator = self.tick()
        self.parent = None
        self.children = []
        self.feedback_message = ""
        self.blackbox_level = common.BlackBoxLevel.NOT_A_BLACKBOX

    # cached_property, not property: after the first use the value sits in the instance's
    # __dict__ and is read as a plain attribute (the logger is read on every tick), and an
    # assignment (``node.id = ...``) simply replaces it, as with py_trees' own attributes.
    @functools.cached_property
    def id(self) -> uuid.UUID:  # type: ignore[override]  # py_trees names it so
        return uuid.uuid4()

    @functools.cached_property
    def logger(self) -> logging.Logger:  # type: ignore[override]
        return logging.Logger(self.name)
