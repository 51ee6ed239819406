"""The torso and arm of the simulated TIAGo, as Bullet simulates them or as they are driven.

The world reads the torso and the seven arm joints, commands them and reads the wrist through
one of these two; the fingers, pads and gripper links are Bullet links of ``SimWorld.robot_id``
either way.

- ``SimulatedArm`` (physics ``reference`` and ``fast``): the joints are Bullet joints of the
  robot, held by force-limited position motors.
- ``KinematicArm`` (physics ``kinematic-arm``): the joints are not simulated. Each step they move
  as Bullet's position motor moves a joint that reaches its target velocity (a stiff arm), and
  the hand (``tiago.hand_urdf``: the wrist link and all it carries) is a free Bullet body driven
  along their forward kinematics:

  - before each step the hand's base is given the velocity that takes it from where it is to
    the wrist pose of the joints' next positions, and its weight is carried by an upward force;
    within the step it moves as a free body of ``HAND_MASS``, so what it touches yields it by
    a fraction of a millimetre and the next step pulls it back (a stiff position-controlled
    arm);
  - the forward kinematics come from a second, kinematics-only Bullet client holding the
    merged TIAGo (nothing there is simulated), one per thread, shared by its worlds.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet

from placing_bt.robot import ARM_JOINTS, TORSO_JOINT, JointLimits, Pose
from sim_world import tiago
from sim_world.physics_client import PhysicsClient

ARM_POSITION_GAIN = 0.3
TORSO_POSITION_GAIN = 0.5
TORSO_FORCE = 2000.0  # N: the torso motor of SimulatedArm
# A kinematic joint this close to its target (rad or m) is there: the motor law only approaches
# a target, and the hand's pose would be recomputed every step for motions far below Bullet's
# single-precision link poses (~1e-7 m).
ARRIVED = 1e-9
# The mass the hand's contacts push against within a step (its own inertia scaled to it). A
# hand of infinite mass (a fixed base moved along the kinematics) let light objects wedged
# between a pad and the table blow up the solver; heavier hands blunt the lightest object's
# table-contact cue, which 10 kg keeps as on reference (docs/SIMULATION.md, "The hand alone").
HAND_MASS = 10.0  # kg
GRAVITY = 9.81


def _pose(position: Any, orientation: Any, bullet: Any) -> Pose:
    rotation = np.array(bullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    return Pose(np.array(position, dtype=float), rotation)


def _rotation_vector(goal: Any, start: Any) -> list[float]:
    """The world-frame rotation vector (axis * angle, |angle| <= pi) taking the orientation
    ``start`` to ``goal`` (quaternions x, y, z, w): of goal * start^-1."""
    gx, gy, gz, gw = goal
    sx, sy, sz, sw = -start[0], -start[1], -start[2], start[3]  # the conjugate
    x = gw * sx + gx * sw + gy * sz - gz * sy
    y = gw * sy - gx * sz + gy * sw + gz * sx
    z = gw * sz + gx * sy - gy * sx + gz * sw
    w = gw * sw - gx * sx - gy * sy - gz * sz
    if w < 0.0:  # the shorter way round
        x, y, z, w = -x, -y, -z, -w
    sine = math.sqrt(x * x + y * y + z * z)
    # Small angles: angle ~ 2 sin(angle / 2).
    scale = 2.0 if sine < 1e-12 else 2.0 * math.atan2(sine, w) / sine
    return [scale * x, scale * y, scale * z]


def _joint_indices(bullet: Any, body: int) -> dict[str, int]:
    return {bullet.getJointInfo(body, i)[1].decode(): i for i in range(bullet.getNumJoints(body))}


def _limits(bullet: Any, body: int, joints: dict[str, int]) -> tuple[JointLimits,
                                                                     tuple[float, float]]:
    arm = [bullet.getJointInfo(body, joints[name]) for name in ARM_JOINTS]
    torso = bullet.getJointInfo(body, joints[TORSO_JOINT])
    return (JointLimits(np.array([i[8] for i in arm]), np.array([i[9] for i in arm])),
            (torso[8], torso[9]))


@dataclass(frozen=True)
class _Kinematics:
    """A kinematics-only Bullet client holding the merged TIAGo: its torso and arm joints (in
    the world's configuration order), the wrist joint and the limits."""

    client: PhysicsClient
    robot: int
    joints: list[int]
    wrist: int
    arm_limits: JointLimits
    torso_limits: tuple[float, float]


_THREAD = threading.local()


def _kinematics() -> _Kinematics:
    """This thread's ``_Kinematics``, made on first use: every ``KinematicArm`` of the thread
    shares it (each query sets all its joints first), since connecting a client and loading
    the model cost more than a short trial's physics; one per thread, as a Bullet client is
    not thread-safe."""
    found = getattr(_THREAD, "kinematics", None)
    if found is None:
        client = PhysicsClient(connection_mode=pybullet.DIRECT)
        robot = client.loadURDF(str(tiago.robot_urdf(physics=True, visuals=False)),
                                useFixedBase=True)
        joints = _joint_indices(client, robot)
        arm_limits, torso_limits = _limits(client, robot, joints)
        found = _THREAD.kinematics = _Kinematics(
            client=client, robot=robot,
            joints=[joints[TORSO_JOINT], *(joints[name] for name in ARM_JOINTS)],
            wrist=joints["arm_7_joint"], arm_limits=arm_limits, torso_limits=torso_limits)
    return found


class SimulatedArm:
    """Torso and arm as Bullet joints of the robot body, under position motors."""

    def __init__(self, *, bullet: PhysicsClient, robot: int, arm_max_force: float,
                 torso_max_velocity: float) -> None:
        self._bullet, self._robot = bullet, robot
        joints = _joint_indices(bullet, robot)
        self._arm = [joints[name] for name in ARM_JOINTS]
        self._torso = joints[TORSO_JOINT]
        self._wrist = joints["arm_7_joint"]  # arm_7_link is that joint's child link
        self._arm_max_force, self._torso_max_velocity = arm_max_force, torso_max_velocity
        self.arm_limits, self.torso_limits = _limits(bullet, robot, joints)

    def before_step(self) -> None:
        """Bullet moves these joints itself."""

    def arm_positions(self) -> np.ndarray:
        return np.array([s[0] for s in self._bullet.getJointStates(self._robot, self._arm)])

    def torso_position(self) -> float:
        return float(self._bullet.getJointState(self._robot, self._torso)[0])

    def wrist_pose(self) -> Pose:
        state = self._bullet.getLinkState(self._robot, self._wrist, computeForwardKinematics=True)
        return _pose(state[4], state[5], self._bullet)

    def reset(self, q: np.ndarray) -> None:
        self._bullet.resetJointState(self._robot, self._torso, q[0])
        for index, value in zip(self._arm, q[1:], strict=True):
            self._bullet.resetJointState(self._robot, index, value)

    def command_arm(self, positions: np.ndarray) -> None:
        self._bullet.setJointMotorControlArray(
            self._robot, self._arm, pybullet.POSITION_CONTROL, targetPositions=list(positions),
            forces=[self._arm_max_force] * 7, positionGains=[ARM_POSITION_GAIN] * 7,
            velocityGains=[1.0] * 7)

    def command_torso(self, position: float) -> None:
        self._bullet.setJointMotorControl2(self._robot, self._torso, pybullet.POSITION_CONTROL,
                                           targetPosition=position, force=TORSO_FORCE,
                                           maxVelocity=self._torso_max_velocity,
                                           positionGain=TORSO_POSITION_GAIN, velocityGain=1.0)


class KinematicArm:
    """Torso and arm that follow their position controllers exactly, carrying the hand body.

    Rules:
    - a joint's next position is ``q + gain * (target - q)`` (Bullet's position motor with
      velocity gain 1, which reaches the velocity it asks for); the torso's step is capped at
      ``torso_max_velocity * dt``; positions stay inside the joint limits; every joint within
      ``ARRIVED`` of its target is put there;
    - before each step the hand's base is given the velocity that takes it, in that step, from
      where it is to the wrist pose of the joints' next positions, and an upward force equal to
      the hand's weight (the arm carries it);
    - within the step, what the hand touches moves it as a body of ``HAND_MASS`` (the arm does
      not yield beyond that: a 100 N push deflects the hand by 0.25 mm);
    - ``reset`` puts the joints and the hand there at rest.
    """

    def __init__(self, *, bullet: PhysicsClient, hand: int, dt: float,
                 torso_max_velocity: float) -> None:
        self._bullet, self._hand, self._rate = bullet, hand, 1.0 / dt
        self._torso_step = torso_max_velocity * dt
        kinematics = _kinematics()
        self._fk, self._fk_robot = kinematics.client, kinematics.robot
        self._fk_joints, self._fk_wrist = kinematics.joints, kinematics.wrist
        self.arm_limits, self.torso_limits = kinematics.arm_limits, kinematics.torso_limits
        self._lower = [self.torso_limits[0], *self.arm_limits.lower.tolist()]
        self._upper = [self.torso_limits[1], *self.arm_limits.upper.tolist()]
        mass, _, inertia, position, orientation = bullet.getDynamicsInfo(hand, -1)[:5]
        self._inertial = (list(position), list(orientation))
        scale = HAND_MASS / mass  # the inertia scaled with the mass: the same radii of gyration
        bullet.changeDynamics(hand, -1, mass=HAND_MASS,
                              localInertiaDiagonal=[scale * value for value in inertia])
        fingers = sum(bullet.getDynamicsInfo(hand, link)[0]
                      for link in range(bullet.getNumJoints(hand)))
        self._weight = [0.0, 0.0, GRAVITY * (HAND_MASS + fingers)]
        # Plain float lists, torso first: eight values a step, where numpy costs more than it
        # saves (the same IEEE operations either way).
        self._q = [0.0] * 8
        self._target = [0.0] * 8
        self._goal = self._base_pose(self._q)

    # ------------------------------------------------------------------ the joints
    def arm_positions(self) -> np.ndarray:
        return np.array(self._q[1:])

    def torso_position(self) -> float:
        return self._q[0]

    def command_arm(self, positions: np.ndarray) -> None:
        self._target[1:] = [float(value) for value in positions]

    def command_torso(self, position: float) -> None:
        self._target[0] = float(position)

    def reset(self, q: np.ndarray) -> None:
        self._q = np.clip(np.asarray(q, dtype=float), self._lower, self._upper).tolist()
        self._target = list(self._q)
        self._goal = self._base_pose(self._q)
        self._bullet.resetBasePositionAndOrientation(self._hand, *self._goal)
        self._bullet.resetBaseVelocity(self._hand, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    def before_step(self) -> None:
        self._move_joints()
        bullet, hand = self._bullet, self._hand
        position, orientation = bullet.getBasePositionAndOrientation(hand)
        goal, goal_orientation = self._goal
        rate = self._rate
        linear = [(g - p) * rate for g, p in zip(goal, position, strict=True)]
        angular = [v * rate for v in _rotation_vector(goal_orientation, orientation)]
        bullet.resetBaseVelocity(hand, linear, angular)
        bullet.applyExternalForce(hand, -1, self._weight, position, pybullet.WORLD_FRAME)

    def _move_joints(self) -> None:
        """The joints' next positions, and the hand's goal pose when they moved."""
        current, target = self._q, self._target
        error = [goal - now for goal, now in zip(target, current, strict=True)]
        if max(abs(value) for value in error) < ARRIVED:  # there: nothing moves
            self._q = list(target)
            return
        torso = min(max(TORSO_POSITION_GAIN * error[0], -self._torso_step), self._torso_step)
        steps = [torso, *(ARM_POSITION_GAIN * value for value in error[1:])]
        q = [min(max(now + step, low), high) for now, step, low, high
             in zip(current, steps, self._lower, self._upper, strict=True)]
        if q != current:  # not held at a limit
            self._q = q
            self._goal = self._base_pose(q)

    # ------------------------------------------------------------------ the wrist
    def wrist_pose(self) -> Pose:
        position, orientation = self._bullet.getBasePositionAndOrientation(self._hand)
        inverse = self._bullet.invertTransform(*self._inertial)
        frame = self._bullet.multiplyTransforms(position, orientation, *inverse)
        return _pose(frame[0], frame[1], self._bullet)

    def _base_pose(self, q: list[float]) -> tuple[list[float], list[float]]:
        """The hand base's (inertial frame's) world pose for joint positions ``q`` (8)."""
        self._fk.resetJointStatesMultiDof(self._fk_robot, self._fk_joints,
                                          [[value] for value in q])
        state = self._fk.getLinkState(self._fk_robot, self._fk_wrist,
                                      computeForwardKinematics=True)
        position, orientation = self._fk.multiplyTransforms(state[4], state[5], *self._inertial)
        return list(position), list(orientation)
