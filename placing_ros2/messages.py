"""Conversions between ROS 2 messages and the project's arrays (docs/CONVENTIONS.md).

The pad adapter (tactile_msgs is not available as a wheel): each Myrmex pad is one
``sensor_msgs/Image``, 16 x 16, encoding ``mono16``, little-endian, ``step`` = 32 bytes,
pixel (row r, column c) = the pad's raw 12-bit count of taxel (r, c) in the layout of
CONVENTIONS.md (rows towards the fingertips; each pad seen from its own contact face), 4095 =
no force. ``header.stamp`` is the sample's ROS time; ``header.frame_id`` the pad's link.
Decoding gives ``pressure = 1 - raw / 4095``, exactly as the simulated pads compute it.

Only rclpy's message classes are imported here, lazily, inside the functions.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from placing_bt.robot import TACTILE_RAW_MAX

PAD_SHAPE = (16, 16)
PAD_ENCODING = "mono16"


class BadMessage(ValueError):
    """A message that cannot be read as what its topic carries (the reason names it)."""


def stamp_seconds(stamp: Any) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def to_stamp(seconds: float) -> Any:
    from builtin_interfaces.msg import Time

    nanos = int(round(seconds * 1e9))
    return Time(sec=nanos // 1_000_000_000, nanosec=nanos % 1_000_000_000)


def pad_image(*, raw: np.ndarray, stamp: float, frame_id: str) -> Any:
    from sensor_msgs.msg import Image

    image = Image()
    image.header.stamp = to_stamp(stamp)
    image.header.frame_id = frame_id
    image.height, image.width = PAD_SHAPE
    image.encoding = PAD_ENCODING
    image.is_bigendian = 0
    image.step = PAD_SHAPE[1] * 2
    image.data = np.ascontiguousarray(raw, dtype="<u2").tobytes()
    return image


def pad_raw(image: Any) -> np.ndarray:
    """The (16, 16) uint16 counts of one pad image; BadMessage for another layout."""
    if (image.height, image.width) != PAD_SHAPE or image.encoding != PAD_ENCODING:
        raise BadMessage(f"pad image is {image.height}x{image.width} {image.encoding!r}; "
                         f"expected {PAD_SHAPE[0]}x{PAD_SHAPE[1]} {PAD_ENCODING!r}")
    dtype = ">u2" if image.is_bigendian else "<u2"
    rows = np.frombuffer(bytes(image.data), dtype=np.uint8).reshape(image.height, image.step)
    raw = rows[:, :PAD_SHAPE[1] * 2].copy().view(dtype).astype(np.uint16)
    if np.any(raw > TACTILE_RAW_MAX):
        raise BadMessage(f"pad image holds counts above {TACTILE_RAW_MAX} (12-bit)")
    return raw


def pressure_from_raw(raw: np.ndarray) -> np.ndarray:
    return (1.0 - raw.astype(np.float32) / np.float32(TACTILE_RAW_MAX)).astype(np.float32)


def quaternion_from_matrix(R: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat()
    return float(x), float(y), float(z), float(w)


def matrix_from_quaternion(x: float, y: float, z: float, w: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    norm = float(np.sqrt(x * x + y * y + z * z + w * w))
    if not np.isfinite(norm) or abs(norm - 1.0) > 1e-3:
        raise BadMessage(f"orientation is not a unit quaternion (norm {norm})")
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def wrench_array(message: Any) -> np.ndarray:
    f, t = message.wrench.force, message.wrench.torque
    return np.array([f.x, f.y, f.z, t.x, t.y, t.z], dtype=float)


def wrench_message(*, wrench: np.ndarray, stamp: float, frame_id: str) -> Any:
    from geometry_msgs.msg import WrenchStamped

    message = WrenchStamped()
    message.header.stamp = to_stamp(stamp)
    message.header.frame_id = frame_id
    f, t = message.wrench.force, message.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = (float(v) for v in wrench)
    return message


def transform_wrench(wrench: np.ndarray, *, rotation: np.ndarray,
                     origin: np.ndarray) -> np.ndarray:
    """A wrench measured in frame S, expressed in frame G about G's origin; ``rotation`` is
    R^G_S and ``origin`` S's origin in G."""
    force = rotation @ wrench[:3]
    torque = rotation @ wrench[3:] + np.cross(origin, force)
    return np.concatenate([force, torque])


def pose_message(*, position: np.ndarray, rotation: np.ndarray, stamp: float,
                 frame_id: str) -> Any:
    from geometry_msgs.msg import PoseStamped

    message = PoseStamped()
    message.header.stamp = to_stamp(stamp)
    message.header.frame_id = frame_id
    p, q = message.pose.position, message.pose.orientation
    p.x, p.y, p.z = (float(v) for v in position)
    q.x, q.y, q.z, q.w = quaternion_from_matrix(rotation)
    return message


def pose_rotation(message: Any) -> np.ndarray:
    q = message.pose.orientation
    return matrix_from_quaternion(q.x, q.y, q.z, q.w)


def trajectory(*, joints: list[str], positions: list[float], horizon: float,
               effort: float | None = None) -> Any:
    """A one-point JointTrajectory: reach ``positions`` ``horizon`` s from now. ``effort``
    (the gripper's force limit, N) goes into the point's effort field."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    point = JointTrajectoryPoint()
    point.positions = [float(v) for v in positions]
    if effort is not None:
        point.effort = [float(effort)] * len(joints)
    nanos = int(round(horizon * 1e9))
    point.time_from_start.sec, point.time_from_start.nanosec = divmod(nanos, 1_000_000_000)
    message = JointTrajectory()
    message.joint_names = list(joints)
    message.points = [point]
    return message


def joint_state(*, positions: dict[str, float], stamp: float) -> Any:
    from sensor_msgs.msg import JointState

    message = JointState()
    message.header.stamp = to_stamp(stamp)
    message.name = list(positions)
    message.position = [float(v) for v in positions.values()]
    return message
