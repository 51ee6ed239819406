"""The PyBullet connection of one world: ``pybullet_utils``' client with its functions cached.

``BulletClient`` builds a new ``functools.partial`` (with an ``inspect`` check) on every
attribute access, so each Bullet call costs a few microseconds before it starts; the 100 Hz
tactile sample makes about ten of them and the physics loop two per step. ``PhysicsClient``
keeps each bound function after its first use, so later calls are a plain attribute read. The
client id never changes while connected; ``disconnect`` is never cached (it ends the client).
"""

from __future__ import annotations

from typing import Any

from pybullet_utils import bullet_client


class PhysicsClient(bullet_client.BulletClient):
    """A ``BulletClient`` whose bound Bullet functions are looked up once."""

    def __getattr__(self, name: str) -> Any:
        attribute = super().__getattr__(name)
        if name != "disconnect" and not name.startswith("_"):
            self.__dict__[name] = attribute  # found before __getattr__ from now on
        return attribute
