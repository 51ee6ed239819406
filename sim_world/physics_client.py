"""The PyBullet connection of one world: ``pybullet_utils``' client with its functions cached.

``BulletClient`` builds a new ``functools.partial`` (with an ``inspect`` check) on every
attribute access, so each Bullet call costs a few microseconds before it starts; the 100 Hz
tactile sample makes about ten of them and the physics loop two per step. ``PhysicsClient``
keeps each bound function after its first use, so later calls are a plain attribute read. The
client id never changes while connected; ``disconnect`` is never cached (it ends the client).

PyBullet's C code prints a banner when it is imported ("pybullet build time") and when a
client connects ("argv[0]="); ``silenced_output`` sends both to /dev/null, so every command's
output is its own. ``sim_world/__init__.py`` imports this module first.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def silenced_output() -> Iterator[None]:
    """File descriptors 1 and 2 point at /dev/null inside: what C code prints there is dropped
    (Python's exceptions still reach the caller, and are printed after)."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = [os.dup(1), os.dup(2)]
    except (OSError, ValueError, AttributeError):  # no usable stdout: nothing to silence
        yield
        return
    libc = ctypes.CDLL(None)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        libc.fflush(None)  # C's buffered lines go to /dev/null, not to the restored outputs
        for fd, copy in zip((1, 2), saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(null)


with silenced_output():
    import pybullet  # noqa: F401 - the banner is printed on the first import
    from pybullet_utils import bullet_client


class PhysicsClient(bullet_client.BulletClient):
    """A ``BulletClient`` whose bound Bullet functions are looked up once."""

    def __init__(self, *args: Any, **options: Any) -> None:
        with silenced_output():  # the "argv[0]=" line of a new connection
            super().__init__(*args, **options)

    def __getattr__(self, name: str) -> Any:
        attribute = super().__getattr__(name)
        if name != "disconnect" and not name.startswith("_"):
            self.__dict__[name] = attribute  # found before __getattr__ from now on
        return attribute
