"""The standard BehaviorTree.CPP v4 nodes, as py_trees behaviours, and their base classes.

``base`` (PortedBehaviour: ports, lifecycle, failure reasons), ``lazy`` (behaviours that build
their py_trees parts on first use), ``control_base`` (what composites and decorators share),
``composites``, ``decorators``, ``actions``, ``scripts`` (Script, ScriptCondition),
``prepost`` (pre/post conditions), ``control`` (all of them by BT.CPP tag, ``CONTROL_NODES``).
Importing this package imports no node module, so it registers nothing.
"""
