"""The executive's behaviours, one module per phase of the paper.

Importing this package adds the skill's blackboard schema (``placing_bt.blackboard_schema``)
and registers every node in ``py_trees_btcpp.registry.PALETTE``:
``estimate`` (phase 1), ``reorient`` (phase 2), ``descend`` (phase 3), ``release`` (phase 4),
and ``move`` (the pre-place move above a table location). The BT.CPP control and decorator
nodes are the engine's (``py_trees_btcpp.nodes``); ``placing_bt.tree_files.default_palette``
offers both.
"""

from placing_bt import blackboard_schema  # noqa: F401  (first: the nodes write its keys)
from placing_bt.behaviours import descend, estimate, move, release, reorient

__all__ = ["descend", "estimate", "move", "release", "reorient"]
