"""Pre-place move: carry the held object above a chosen table location before placing.

The placing skill (``trees/lib/place.xml``) places wherever the gripper is when it starts; a
household tree that wants an object at a chosen spot first moves the grasp point above it.
``MoveAbove`` keeps the gripper's orientation (so the object's in-hand pose, the approach axis
and everything the estimator will see are unchanged) and the torso (it drives the descent), and
solves placo IK (``placing_bt.kinematics.ReorientationIK``: orientation task, position task,
20 seeds, object below the wrist) for the grasp frame at waypoints along the straight line to
the goal. It then moves through those configurations by linear interpolation in joint space:
between close waypoints that keeps the object level and on the line, where a single joint-space
interpolation to the goal would swing it a few centimetres off the line and tilt it.

Uses numpy and placo only (no simulator): a real TIAGo driver runs the same node.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from py_trees.common import Status

from placing_bt.kinematics import IKOptions, IKResult, ReorientationIK
from placing_bt.robot import Robot
from py_trees_btcpp.nodes.base import NodeFailure, PortedBehaviour
from py_trees_btcpp.ports import Range, at_least, input_port, output_port, positive
from py_trees_btcpp.registry import register

# A pure position move has no reason to accept the reorientation's position-relaxed fallback:
# a grasp point 3 cm off would put the object 3 cm beside the chosen spot.
MOVE_IK_OPTIONS = IKOptions(fallback=False)
_IK_CACHE: dict[tuple, ReorientationIK] = {}


def interpolate_path(path: np.ndarray, progress: float) -> np.ndarray:
    """The configuration at ``progress`` in [0, 1] of a piecewise-linear joint path (n, 8),
    each segment taking the same time."""
    segments = len(path) - 1
    if segments <= 0:
        return path[-1].copy()
    position = min(max(progress, 0.0), 1.0) * segments
    index = min(int(position), segments - 1)
    fraction = position - index
    return path[index] + fraction * (path[index + 1] - path[index])


@register
class MoveAbove(PortedBehaviour):
    """Carry the held object above the table location ``target`` (x;y, world, m).

    The grasp point (``gripper_grasping_frame``) goes to (x, y, z + ``height_offset``), z being
    its current height; the gripper keeps its orientation and the torso its height.
    - Start: IK at ``waypoints`` points along the straight line (each solved from the one
      before, so consecutive solutions are close).
    - RUNNING while the arm moves through them (``duration`` s of robot time, linear
      interpolation in joint space) and until the joints settle within ``tolerance`` rad.
    - SUCCESS when they have; writes ``move_goal`` (the grasp point's goal, world).
    - FAILURE with a reason when the target is not x;y, or unreachable with this orientation
      (no IK solution for a waypoint: the reason names it and the IK's numbers), or when the
      joints have not settled ``settle_timeout`` s after the motion's end.
    - Halted: holds the current configuration.

    The placed object's centre lands near, not exactly at, (x, y): the skill's correction turns
    the object about the grasp point, which moves its centre by the in-hand offset.
    """

    PHASE = "move"
    PORTS = (
        input_port("target", list[float], description="table location x;y in the world, m"),
        input_port("height_offset", float, 0.0, range=Range(-0.5, 0.5, "m"), description=
                   "change of the grasp point's height, m (0 = keep the current height)"),
        input_port("duration", float, 2.0, "motion time, s", range=positive("s", 60.0)),
        input_port("waypoints", int, 5, "IK solutions along the straight line (1 = goal only)",
                   range=at_least(1, high=100)),
        input_port("tolerance", float, 0.01, "joint error accepted at the end, rad",
                   range=positive("rad", 1.0)),
        input_port("settle_timeout", float, 1.0, "time allowed after the end to settle, s",
                   range=Range(0.0, 60.0, "s")),
        output_port("move_goal", "any", "the grasp point's goal (3,), world"),
    )

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        # Load the kinematic model now (~0.4 s), not inside the first tick that needs it.
        self._solver()

    def _solver(self) -> ReorientationIK:
        robot = self.require_robot()
        urdf, seeds = robot.kinematics_urdf(), robot.placing_configurations()
        key = (str(urdf), tuple(seeds))
        if key not in _IK_CACHE:  # one model per robot description, shared by every instance
            _IK_CACHE[key] = ReorientationIK(urdf=urdf, seeds=seeds, options=MOVE_IK_OPTIONS)
        return _IK_CACHE[key]

    def start(self) -> None:
        robot = self.require_robot()
        goal = self._goal(robot)
        q_start = np.concatenate([[robot.torso_position()], robot.arm_positions()])
        self._path = self._plan(q_start, robot.gripper_pose().rotation,
                                robot.gripper_pose().position, goal)
        self._t0 = robot.time()
        self._duration = max(self.get("duration"), 1e-6)
        self.set("move_goal", goal)
        self.feedback_message = f"above ({goal[0]:.3f}, {goal[1]:.3f}) at z {goal[2]:.3f} m"

    def _goal(self, robot: Robot) -> np.ndarray:
        target = np.asarray(self.get("target"), dtype=float)
        if target.shape != (2,) or not np.all(np.isfinite(target)):
            raise NodeFailure(f"target must be a table location x;y (2 finite values), got "
                              f"{target.tolist()}")
        height = robot.gripper_pose().position[2] + self.get("height_offset")
        return np.array([target[0], target[1], height])

    def _plan(self, q_start: np.ndarray, R_keep: np.ndarray, p_start: np.ndarray,
              goal: np.ndarray) -> np.ndarray:
        """Joint configurations (n + 1, 8) from the current one through every waypoint."""
        count = self.get("waypoints")
        if count < 1:
            raise NodeFailure(f"waypoints must be >= 1, got {count}")
        solver = self._solver()
        path = [q_start]
        for k in range(1, count + 1):
            point = p_start + (k / count) * (goal - p_start)
            result = solver.solve(path[-1], R_keep, point)
            if not result.success:
                raise NodeFailure(_unreachable(goal, point, k, count, result))
            path.append(np.asarray(result.q, dtype=float))
        return np.asarray(path)

    def step(self) -> Status:
        robot = self.require_robot()
        progress = min(1.0, (robot.time() - self._t0) / self._duration)
        q = interpolate_path(self._path, progress)
        robot.command_torso(float(q[0]))
        robot.command_arm(q[1:])
        if progress < 1.0:
            return Status.RUNNING
        error = float(np.max(np.abs(robot.arm_positions() - self._path[-1][1:])))
        if error <= self.get("tolerance"):
            return Status.SUCCESS
        if robot.time() - self._t0 > self._duration + self.get("settle_timeout"):
            return self.fail(f"arm did not reach the pre-place pose: joint error {error:.3f} rad")
        return Status.RUNNING

    def halt(self) -> None:
        robot = self.require_robot()
        robot.command_arm(robot.arm_positions())
        robot.command_torso(robot.torso_position())


def _unreachable(goal: np.ndarray, point: np.ndarray, k: int, count: int,
                 result: IKResult) -> str:
    where = f"waypoint {k}/{count} ({point[0]:.3f}, {point[1]:.3f}, {point[2]:.3f})"
    return (f"table location ({goal[0]:.3f}, {goal[1]:.3f}) is unreachable at height "
            f"{goal[2]:.3f} m with the gripper's orientation: {where}: {result.reason}")
