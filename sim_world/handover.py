"""The handover: a person puts the object in the open hand, the fingers close, it settles.

``HandoverSpec`` is what was asked for (object, in-hand angle, offset, arm pose, profile,
physics);
``handover_placement`` is where the person actually put it (the profile's offsets and tilts);
``HandoverProcess`` runs the handover as a small state machine on the world's steps (its
``world`` is a ``sim_world.world.SimWorld``, untyped here so the two modules do not import
each other). Also the geometry that keeps the object clear of the palm and the table.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet

from placing_bt.robot import Pose, Robot
from sim_world import tiago
from sim_world.objects import ObjectSpec
from sim_world.sensor_profiles import SensorProfile

MAX_IN_HAND_DEG = 75.0

R_GRIPPER_OBJECT_UPRIGHT = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class HandoverSpec:
    """What the person handing the object over did: which object, how it sits in the hand."""

    object: str
    in_hand_deg: float = 0.0  # rotation about the pad normal
    offset: float | None = None  # along the approach axis, m (None: the object's default)
    arm_pose: str | int = 0  # a placing pose name or index
    seed: int = 0
    sensor: str | None = None  # sensor-and-grasp profile (None: the world's)
    physics: str | None = None  # physics settings (None: the world's; sim_world/physics_settings)


class HandoverError(RuntimeError):
    """The handover could not be done (unknown object or pose, an angle out of range, a drop)."""




def quaternion_xyzw(rotation: np.ndarray) -> list[float]:
    """Rotation matrix -> (x, y, z, w)."""
    m = rotation
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 0.5 / np.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) * s, (m[0, 2] - m[2, 0]) * s, (m[1, 0] - m[0, 1]) * s, 0.25 / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    norm = np.linalg.norm(q)
    return [float(v / norm) for v in q]


PALM_DISTANCE = tiago.PAD_CENTRE_X - tiago.PALM_DEPTH  # grasp frame to palm face, m
HANDOVER_CLEARANCE = 0.05  # m between the object's lowest point and the table at handover


def _extent_along(obj: ObjectSpec, R_gripper_object: np.ndarray, offset: float,
                  direction: np.ndarray) -> float:
    """How far the object reaches from the grasp frame along ``direction`` (gripper frame)."""
    d = R_gripper_object.T @ direction  # the direction in the object frame
    half = np.asarray(obj.size) / 2
    return float(offset * direction[0] + np.abs(d) @ half)


def check_palm_clearance(obj: ObjectSpec, R_gripper_object: np.ndarray, offset: float) -> None:
    reach = _extent_along(obj, R_gripper_object, offset, np.array([-1.0, 0.0, 0.0]))
    if reach > PALM_DISTANCE - 0.002:
        raise HandoverError(
            f"'{obj.name}' held with offset {offset * 1000:.0f} mm would reach "
            f"{reach * 1000:.0f} mm towards the palm (at most {PALM_DISTANCE * 1000 - 2:.0f}): "
            "hold it lower (a larger offset) or at a smaller angle")


def handover_lift(obj: ObjectSpec, R_gripper_object: np.ndarray, offset: float,
                  gripper: Pose, table_height: float) -> float:
    """Torso lift (m) needed so that the object clears the table now and once upright."""
    down = gripper.rotation.T @ np.array([0.0, 0.0, -1.0])
    upright = _extent_along(obj, R_GRIPPER_OBJECT_UPRIGHT, offset, np.array([1.0, 0.0, 0.0]))
    lowest = max(_extent_along(obj, R_gripper_object, offset, down), upright)
    return max(0.0, table_height + HANDOVER_CLEARANCE - (gripper.position[2] - lowest))


def ry(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rx(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rz(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class HandoverPlacement:
    """Where the person actually put the object: offset along the approach axis and its
    orientation in the gripper (the in-hand angle plus the profile's small tilts)."""

    offset: float
    R_gripper_object: np.ndarray


def handover_placement(spec: HandoverSpec, obj: ObjectSpec, profile: SensorProfile,
                       rng: np.random.Generator) -> HandoverPlacement:
    """The commanded handover, varied as the profile says (a default offset drawn from its
    range, tilts about the approach axis (x) and the pad's across axis (z)); seeded."""
    grasp = profile.grasp
    offset = obj.grasp_offset if spec.offset is None else spec.offset
    tilt_x = tilt_z = 0.0
    if grasp.varies:
        drawn = float(rng.uniform(*grasp.offset_range))
        tilt_x, tilt_z = (float(v) for v in rng.normal(0.0, grasp.tilt_sd, size=2))
        if spec.offset is None:
            offset += drawn
    rotation = rx(tilt_x) @ rz(tilt_z) @ ry(np.radians(spec.in_hand_deg)) \
        @ R_GRIPPER_OBJECT_UPRIGHT
    return HandoverPlacement(offset=offset, R_gripper_object=rotation)


@dataclass
class HandoverProcess:
    """The handover as a little state machine advanced by the world's steps (never blocks)."""

    spec: HandoverSpec
    obj: ObjectSpec
    q: np.ndarray
    start: float
    placement: HandoverPlacement
    state: str = "closing"
    failure: str = ""
    _hold: int | None = None
    _phase_start: float = 0.0
    _tared: bool = False

    TARE_TIME = 0.03  # s: the arm has settled, the fingers have not reached the object yet
    CLOSE_TIME = 0.35  # s, fingers at 0.1 m/s need <= 0.3 s from fully open
    SETTLE_TIME = 0.4  # s after letting go of the object

    def begin(self, world: Any, *, fingers: Robot) -> None:
        world.remove_object()
        R_gripper_object = self.placement.R_gripper_object
        offset = self.placement.offset
        check_palm_clearance(self.obj, R_gripper_object, offset)
        world.reset_configuration(self.q, opening=tiago.FINGER_TRAVEL)
        lift = handover_lift(self.obj, R_gripper_object, offset, world.gripper_pose(),
                             table_height=world.config.table.height)
        if lift > 0.0:
            # A person hands a long object over higher up: raise the torso so that neither the
            # held object nor its upright correction starts below the table clearance.
            q = self.q.copy()
            q[0] = min(world.torso_limits[1], q[0] + lift)
            world.reset_configuration(q, opening=tiago.FINGER_TRAVEL)
        gripper = world.gripper_pose()
        position = gripper.position + gripper.rotation @ np.array([offset, 0.0, 0.0])
        world.spawn_object(self.obj, position, gripper.rotation @ R_gripper_object)
        # Held in the air by a person's hand (a fixed constraint) while the fingers close.
        self._hold = world.bullet.createConstraint(
            world.object_id, -1, -1, -1, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
            list(position + gripper.rotation @ R_gripper_object @ np.asarray(self.obj.com_offset)),
            childFrameOrientation=quaternion_xyzw(gripper.rotation @ R_gripper_object))
        fingers.command_gripper(0.0)  # target inside the object: the steady squeeze is the force
        self._phase_start = world.time()
        self.state = "closing"

    def before_step(self, world: Any) -> None:
        if self.state in ("held", "dropped"):
            return
        elapsed = world.time() - self._phase_start
        if self.state == "closing" and not self._tared and elapsed >= self.TARE_TIME:
            # The fingers are still short of the object: the F/T sees the gripper alone, so
            # what it reads from now on is the object's load and its contacts.
            world.tare_wrench()
            self._tared = True
        if self.state == "closing" and elapsed >= self.CLOSE_TIME:
            world.bullet.removeConstraint(self._hold)
            self._hold = None
            self._phase_start = world.time()
            self.state = "settling"
        elif self.state == "settling" and elapsed >= self.SETTLE_TIME:
            both = all(world._pad_contact_forces(link)[0] > 0.5 * world.config.grip_force
                       for link in world._pad_links)
            if both:
                self.state = "held"
            else:
                self.state = "dropped"
                self.failure = (f"handover of '{self.obj.name}' failed: the object is not "
                                "between both pads after settling")
