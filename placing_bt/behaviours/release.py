"""Phase 4, release: open the gripper, then drive the torso up again to retract.

"Finally, we open the gripper and drive the torso up again to retract." The authors' code opens
to 0.045 m in 1.5 s and raises the torso in 2 s.
"""

from __future__ import annotations

from py_trees.common import Status

from py_trees_btcpp.nodes.base import PortedBehaviour
from py_trees_btcpp.ports import Range, input_port, positive
from py_trees_btcpp.registry import register


class _Ramp(PortedBehaviour):
    """Shared shape of the release moves: interpolate a set-point, then wait to arrive."""

    PHASE = "release"

    def begin(self, *, start: float, goal: float, duration: float, grace: float) -> None:
        self._from, self._goal = start, goal
        self._t0 = self.require_robot().time()
        self._duration, self._grace = max(duration, 1e-6), grace

    def progress(self) -> float:
        return min(1.0, (self.require_robot().time() - self._t0) / self._duration)

    def set_point(self) -> float:
        return self._from + self.progress() * (self._goal - self._from)

    def overdue(self) -> bool:
        return self.require_robot().time() - self._t0 > self._duration + self._grace


@register
class OpenGripper(_Ramp):
    """Open both fingers to ``opening`` over ``duration`` s.

    - RUNNING while opening.
    - SUCCESS once the fingers are within 2 mm of ``opening``; or, 0.5 s after ``duration``,
      when they stopped short (a finger against the table) but opened at least ``clearance``
      beyond where they held the object: it is released (the feedback says so).
    - FAILURE when they opened less than that (a stuck gripper: the object is still held).
    """

    PORTS = (
        input_port("opening", float, 0.045, "finger opening, m per finger",
                   range=positive("m", 0.045)),
        input_port("duration", float, 1.5, "opening time, s", range=positive("s", 60.0)),
        input_port("clearance", float, 0.005, "opening beyond the grasp that frees the object, m",
                   range=Range(0.0, 0.045, "m")),
    )

    def start(self) -> None:
        robot = self.require_robot()
        self.begin(start=robot.finger_opening(), goal=self.get("opening"),
                   duration=self.get("duration"), grace=0.5)

    def step(self) -> Status:
        robot = self.require_robot()
        robot.command_gripper(self.set_point(), force=40.0)
        if self.progress() >= 1.0 and abs(robot.finger_opening() - self._goal) < 0.002:
            return Status.SUCCESS
        if self.overdue():
            opened = robot.finger_opening() - self._from
            if opened >= self.get("clearance"):
                self.feedback_message = (f"fingers stopped at {robot.finger_opening() * 1000:.1f}"
                                         f" mm, {opened * 1000:.1f} mm beyond the grasp: released")
                return Status.SUCCESS
            return self.fail(f"gripper stuck: opening {robot.finger_opening() * 1000:.1f} mm, "
                             f"commanded {self._goal * 1000:.1f} mm")
        return Status.RUNNING


@register
class RetractTorso(_Ramp):
    """Raise the torso by ``distance`` over ``duration`` s (clipped to its upper limit).

    - RUNNING while rising.
    - SUCCESS once the torso is within 3 mm of the goal.
    - FAILURE when it is not 1 s after ``duration`` (a stalled torso).
    - Halted: the torso stops where it is.
    """

    PORTS = (
        input_port("distance", float, 0.1, "how far to go up, m", range=Range(0.0, 0.35, "m")),
        input_port("duration", float, 2.0, "retract time, s", range=positive("s", 60.0)),
    )

    def start(self) -> None:
        robot = self.require_robot()
        z = robot.torso_position()
        goal = min(robot.torso_limits[1], z + self.get("distance"))
        self.begin(start=z, goal=goal, duration=self.get("duration"), grace=1.0)

    def step(self) -> Status:
        robot = self.require_robot()
        robot.command_torso(self.set_point())
        if self.progress() >= 1.0 and abs(robot.torso_position() - self._goal) < 0.003:
            return Status.SUCCESS
        if self.overdue():
            return self.fail(f"torso stalled at {robot.torso_position():.3f} m, "
                             f"goal {self._goal:.3f} m")
        return Status.RUNNING

    def halt(self) -> None:
        robot = self.require_robot()
        robot.command_torso(robot.torso_position())
