"""The ``sim`` robot backend: a fresh PyBullet ``SimWorld`` per trial (the default ``--robot``).

Declared in pyproject's ``placing_bt.robots`` entry-point group. The world is the Robot, its own
ground truth (``placing_bt.scene.Scene``) and, for the sim-only nodes (the handover, the
placement check), the ``world`` setup argument. Imports of PyBullet happen on ``connect``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from placing_bt.backends import Connection


class SimBackend:
    name = "sim"
    summary = "PyBullet TIAGo with two Myrmex pads, a table and the object catalogue"

    def connect(self, *, seed: int, physics: str | None = None) -> Connection:
        """A fresh world; built with the physics settings ``physics`` if it names some (an
        unknown name builds the default world, and the handover that asks for it says why)."""
        from sim_world.physics_settings import physics_problem
        from sim_world.world import SimWorld
        from sim_world.world_config import WorldConfig

        known = physics is not None and physics_problem(physics) is None
        world = SimWorld(seed=seed, config=WorldConfig(physics=physics) if known else None)
        return Connection(robot=world, scene=world, setup_kwargs={"world": world},
                          close=world.close)

    def register_nodes(self) -> None:
        import sim_world.behaviours  # noqa: F401 - registers the sim-only nodes

    def injections(self) -> Sequence[Any]:
        from sim_world.faults import WORLD_INJECTIONS

        return WORLD_INJECTIONS


BACKEND = SimBackend()
