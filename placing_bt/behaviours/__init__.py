"""The executive's behaviours, one module per phase of the paper (plus control nodes).

Importing this package registers every node in ``placing_bt.palette.PALETTE``:
``estimate`` (phase 1), ``reorient`` (phase 2), ``descend`` (phase 3), ``release`` (phase 4),
``move`` (the pre-place move above a table location) and ``control`` (BT.CPP control and
decorator nodes on the robot's clock).
"""

from placing_bt.behaviours import control, descend, estimate, move, release, reorient

__all__ = ["control", "descend", "estimate", "move", "release", "reorient"]
