"""Robot backends: where a trial's Robot comes from, found by name through entry points.

A backend is an object (or a module) with

- ``name`` and ``summary`` (one line for ``--robot`` listings);
- ``connect(seed=..., physics=None) -> Connection``: a fresh robot for one trial (``seed``
  drives whatever randomness the backend has; a real robot may ignore it; ``physics``, when
  given, names the simulated physics settings the trial asks for, so that a simulator builds
  its world with them once; a backend without the keyword is called without it, see
  ``connect``); ``check_connection`` refuses one whose robot (or scene) lacks a member of its
  protocol, naming the members;
- ``register_nodes()``: import the backend's own nodes so that they join the palette
  (the simulator's handover and ground-truth check); may do nothing;
- ``injections()``: the backend's own fault kinds (``placing_bt.faults.Injection``; the
  simulator's table and object faults); may return none.

Backends are declared in the ``placing_bt.robots`` entry-point group of any installed
distribution, so a driver package adds one without touching this project::

    [project.entry-points."placing_bt.robots"]
    tiago_ros2 = "tiago_myrmex_driver.backend:BACKEND"

This project declares ``sim`` (``sim_world.backend:BACKEND``), the default. docs/ROBOT.md says
what the Robot must provide.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, Protocol

from placing_bt.robot import Robot
from placing_bt.scene import Scene

GROUP = "placing_bt.robots"
DEFAULT = "sim"
# The simulated sensor-and-grasp profile a trial runs with unless told otherwise, and the one
# the shipped weights in models/ were trained on (the profiles: sim_world/sensor_profiles.py).
DEFAULT_SENSOR_PROFILE = "realistic"


@dataclass
class Connection:
    """One trial's robot: ``robot`` for the nodes, ``scene`` (ground truth) if the backend has
    one, extra ``setup_kwargs`` for the nodes' ``setup()``, and ``close()`` when done."""

    robot: Robot
    scene: Scene | None = None
    setup_kwargs: dict[str, Any] = field(default_factory=dict)
    close: Callable[[], None] = lambda: None


class Backend(Protocol):
    name: str
    summary: str

    def connect(self, *, seed: int, physics: str | None = None) -> Connection: ...

    def register_nodes(self) -> None: ...

    def injections(self) -> Sequence[Any]: ...


def connect(backend: Backend, *, seed: int, physics: str | None = None) -> Connection:
    """``backend.connect``: with ``physics`` if given and its ``connect`` takes the keyword
    (one written without it still connects, and a simulator that has it then builds its
    world once, with the physics the trial's tree would otherwise switch to at the
    handover)."""
    if physics is not None and "physics" in inspect.signature(backend.connect).parameters:
        return backend.connect(seed=seed, physics=physics)
    return backend.connect(seed=seed)


class UnknownBackend(ValueError):
    """``--robot NAME`` names no installed backend (the message lists the known ones)."""


class IncompleteBackend(ValueError):
    """A backend's robot or scene lacks members of its protocol (the message names them)."""


def protocol_members(protocol: type) -> list[str]:
    """The public members a ``typing.Protocol`` declares: methods, properties, attributes."""
    declared = {name for name in vars(protocol) if not name.startswith("_")}
    return sorted(declared | set(getattr(protocol, "__annotations__", {})))


def missing_members(instance: object, protocol: type) -> list[str]:
    """The members of ``protocol`` that ``instance`` does not have."""
    return [name for name in protocol_members(protocol) if not hasattr(instance, name)]


def check_connection(connection: Connection, *, backend: str) -> Connection:
    """``connection`` if its robot is a whole Robot and its scene (if any) a whole Scene;
    else IncompleteBackend naming the backend, the object and what it lacks."""
    problems = [f"its {role} ({type(part).__name__}) lacks {', '.join(missing)}"
                for role, part, protocol in (("robot", connection.robot, Robot),
                                             ("scene", connection.scene, Scene))
                if part is not None and (missing := missing_members(part, protocol))]
    if problems:
        raise IncompleteBackend(f"robot backend '{backend}': {'; '.join(problems)} (every "
                                "member of placing_bt.robot.Robot and placing_bt.scene.Scene "
                                "is required, see docs/ROBOT.md)")
    return connection


# This project's own backend, by name, for a checkout whose installed metadata predates the
# entry point (an editable install made earlier, or PYTHONPATH): a reference, not an import.
_BUILT_IN = {"sim": "sim_world.backend:BACKEND", "ros2": "placing_ros2.backend:BACKEND"}


def _declared() -> dict[str, str]:
    return dict(_declared_on(tuple(sys.path)))


@functools.lru_cache(maxsize=8)
def _declared_on(path: tuple[str, ...]) -> dict[str, str]:
    """The backends declared by the distributions found on ``path`` (``sys.path``): reading
    every distribution's metadata costs tens of milliseconds, and a campaign's worker looks
    its backend up for each trial, on a path that does not change."""
    declared = dict(_BUILT_IN)
    declared.update({point.name: point.value for point in entry_points(group=GROUP)})
    return declared


def names() -> list[str]:
    """Every installed backend's name, sorted."""
    return sorted(_declared())


def load(name: str = DEFAULT) -> Backend:
    """The backend called ``name``; raise UnknownBackend listing the known ones."""
    target = _declared().get(name)
    if target is None:
        raise UnknownBackend(f"unknown robot backend '{name}'; known: {', '.join(names())} (a "
                             f"backend is an entry point of the group '{GROUP}', see "
                             "docs/ROBOT.md)")
    module, _, attribute = target.partition(":")
    loaded = importlib.import_module(module)
    return getattr(loaded, attribute) if attribute else loaded


_UNAVAILABLE: dict[str, str] = {}  # backends whose module failed to import, and why


def all_injections() -> list[Any]:
    """The fault kinds of every installed backend that imports (the others are remembered:
    ``unavailable()`` says why, so an unknown injection's message can name them)."""
    kinds: list[Any] = []
    for name in names():
        try:
            kinds.extend(load(name).injections())
        except ImportError as error:  # e.g. its simulator or driver is not installed
            _UNAVAILABLE[name] = f"{type(error).__name__}: {error}"
    return kinds


def unavailable() -> dict[str, str]:
    return dict(_UNAVAILABLE)


def add_robot_option(parser: Any) -> None:
    """``--robot NAME`` on an argparse parser: the backend, default ``sim``."""
    parser.add_argument("--robot", default=DEFAULT, metavar="NAME",
                        help=f"robot backend (default {DEFAULT}; installed: "
                             f"{', '.join(names()) or 'none'})")
