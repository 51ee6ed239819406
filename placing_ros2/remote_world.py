"""``RemoteWorld``: the simulated world's ground truth, as ``placing-bt serve-ros2`` reports it.

The sim-only nodes (``SimHandover``, ``CheckPlacement`` of sim_world.behaviours) take a
``world`` at setup; over ROS 2 they get this stand-in instead, so that trees such as
trees/place_cylinder.xml run unchanged with ``--robot ros2``. A handover is sent with the next
step request (``Ros2Robot.queue_handover``); everything else is read from the server's latest
state message (``[sim] state``, std_msgs/String holding JSON: see docs/ROS2.md). Once the robot
is lost every member raises ``RobotFault``: no verdict is made from old ground truth.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from placing_ros2.robot import RobotFault, Ros2Robot


class RemoteWorld:
    """What ``SimHandover`` and ``CheckPlacement`` ask of a world, answered by the server."""

    def __init__(self, robot: Ros2Robot) -> None:
        self._robot = robot

    def _state(self) -> dict[str, Any]:
        if self._robot.lost is not None:
            raise RobotFault(f"{self._robot.lost}: no ground truth")
        return self._robot.sim_state

    def time(self) -> float:
        return self._robot.time()

    # ---------------------------------------------------------------- handover
    def start_handover(self, spec: Any, *, gripper: Any = None) -> None:
        """Ask the server to hand ``spec`` over (its fingers close under force control)."""
        self._state()
        self._robot.queue_handover(asdict(spec))

    def _handover_pending(self) -> bool:
        return self._state().get("handovers", 0) < self._robot.handovers_sent

    @property
    def handover_state(self) -> str:
        if self._handover_pending():
            return "closing"
        return str(self._state().get("handover_state", "none"))

    @property
    def handover_failure(self) -> str:
        return str(self._state().get("handover_failure", ""))

    # ---------------------------------------------------------------- placement check
    @property
    def object_id(self) -> int | None:
        return 1 if self._state().get("object") else None

    @property
    def release_height(self) -> float | None:
        return self._state().get("release_height")

    def true_placing_normal_world(self) -> np.ndarray:
        return np.asarray(self._state()["placing_normal_world"], dtype=float)

    def object_table_contact(self) -> bool:
        return bool(self._state().get("table_contact"))

    def object_gripper_contact(self) -> bool:
        return bool(self._state().get("gripper_contact"))
