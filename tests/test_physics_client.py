"""The world's Bullet connection: bound functions cached after first use, disconnect never."""

from __future__ import annotations

import pybullet
import pytest

from sim_world.physics_client import PhysicsClient


def test_a_bound_function_is_looked_up_once_and_keeps_the_client() -> None:
    first, second = PhysicsClient(pybullet.DIRECT), PhysicsClient(pybullet.DIRECT)
    try:
        assert "getNumBodies" not in vars(first)
        body = first.createMultiBody(baseMass=0)
        assert first.getNumBodies() == 1 and second.getNumBodies() == 0, "each its own world"
        assert vars(first)["getNumBodies"] is first.getNumBodies, "cached after first use"
        assert body == 0
    finally:
        first.disconnect()
        second.disconnect()
    assert "disconnect" not in vars(first)
    with pytest.raises(pybullet.error):
        first.getNumBodies()  # the cached call still names the ended client: Bullet refuses
