"""py_trees_btcpp: a BehaviorTree.CPP v4 runtime for py_trees.

It loads BT.CPP v4 XML tree files into py_trees behaviours (``load_tree``), with the 42
standard BT.CPP nodes (``py_trees_btcpp.nodes``), the BT.CPP script language
(``py_trees_btcpp.scripting``), typed ports and pre/post conditions, and checks every file
strictly (every problem as "file:line: message"). Your own behaviours take part by
subclassing ``PortedBehaviour`` and registering with ``@register``. It depends on the standard
library, py_trees and lxml only. docs/ENGINE.md shows its use; docs/trees.md its semantics and
conformance to BT.CPP.
"""

from py_trees_btcpp.diagnostics import Problem
from py_trees_btcpp.nodes.base import (
           Binding,
           Clock,
           Literal,
           NodeFailure,
           PortedBehaviour,
           Reference,
)
from py_trees_btcpp.nodes.control_base import tick_once
from py_trees_btcpp.ports import Direction, Port, input_port, output_port
from py_trees_btcpp.registry import PALETTE, register
from py_trees_btcpp.trees import LoadedTree, TreeError, load_tree

__all__ = ["PALETTE", "Binding", "Clock", "Direction", "Literal", "LoadedTree", "NodeFailure",
           "Port", "PortedBehaviour", "Problem", "Reference", "TreeError", "input_port",
           "load_tree", "output_port", "register", "tick_once"]
