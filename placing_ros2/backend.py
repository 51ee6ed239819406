"""The ``ros2`` robot backend: ``placing-bt run TREE --robot ros2 [--robot-config FILE]``.

Declared in pyproject's ``placing_bt.robots`` entry-point group. ``connect`` joins the ROS 2
graph (``placing_ros2.robot.Ros2Robot``) and hands the sim-only nodes a ``RemoteWorld`` (the
ground truth of ``placing-bt serve-ros2``), so that trees written for the simulator run
unchanged. ``configure(path)`` takes ``--robot-config``. rclpy is imported on ``connect``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from placing_bt.backends import Connection
from placing_ros2.config import Ros2Config, load_config


class Ros2Backend:
    name = "ros2"
    summary = "a TIAGo with Myrmex pads over ROS 2 (or placing-bt serve-ros2), docs/ROS2.md"

    def __init__(self) -> None:
        self._config: Ros2Config | None = None

    def configure(self, path: Path | None) -> None:
        """Use the names of ``path`` (``--robot-config``); BadInput for a bad file."""
        self._config = load_config(path)

    def config(self) -> Ros2Config:
        if self._config is None:
            self._config = load_config(None)
        return self._config

    def connect(self, *, seed: int) -> Connection:
        from placing_ros2.remote_world import RemoteWorld
        from placing_ros2.robot import Ros2Robot

        robot = Ros2Robot(config=self.config())
        setup = {"world": RemoteWorld(robot)} if robot.config.lockstep else {}
        return Connection(robot=robot, scene=None, setup_kwargs=setup, close=robot.shutdown)

    def register_nodes(self) -> None:
        import sim_world.behaviours  # noqa: F401 - SimHandover, CheckPlacement over RemoteWorld

    def injections(self) -> Sequence[Any]:
        return ()


BACKEND = Ros2Backend()
