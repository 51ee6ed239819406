"""Loads on the gripper from PyBullet contact points: per-pad forces and the wrist wrench.

A contact point is the tuple of ``getContactPoints`` (index 2 body B, 3 link A, 5 position on
A, 7 normal on B, 9 normal force, 10-13 the two lateral friction forces and directions). The
pads read their normal and friction loads (``pad_forces``); the simulated F/T sensor sums every
contact load on the gripper about its origin (``gripper_wrench``).
"""

from __future__ import annotations

import math

import numpy as np

from placing_bt.robot import Pose


def pad_forces(contacts: list[tuple], link: int,
               object_id: int | None) -> tuple[float, np.ndarray, float]:
    """Normal force, net friction force (world) and summed friction magnitudes on one pad
    from the object (friction forces act on body A, the pad, along the lateral directions)."""
    # Plain floats: a pad has a handful of contacts, and numpy costs more than it saves on
    # 3-vectors.
    normal, shear = 0.0, 0.0
    tx = ty = tz = 0.0
    for point in contacts:
        if point[3] != link or point[2] != object_id:
            continue
        normal += point[9]
        fx, fy, fz = _friction(point)
        tx, ty, tz = tx + fx, ty + fy, tz + fz
        shear += math.sqrt(fx * fx + fy * fy + fz * fz)
    return normal, np.array([tx, ty, tz]), shear


def gripper_wrench(contacts: list[tuple], gripper: Pose) -> np.ndarray:
    """(fx, fy, fz, tx, ty, tz) of every contact load on the gripper, in the gripper frame,
    about its origin; zeros without contacts."""
    ox, oy, oz = (float(v) for v in gripper.position)
    force = [0.0, 0.0, 0.0]
    torque = [0.0, 0.0, 0.0]
    for point in contacts:
        # contactNormalOnB points from B (object or table) to A (the gripper).
        n, (nx, ny, nz) = point[9], point[7]
        f1, (d1x, d1y, d1z), f2, (d2x, d2y, d2z) = point[10], point[11], point[12], point[13]
        fx, fy, fz = n * nx + f1 * d1x + f2 * d2x, n * ny + f1 * d1y + f2 * d2y, \
            n * nz + f1 * d1z + f2 * d2z
        px, py, pz = point[5]
        rx, ry, rz = px - ox, py - oy, pz - oz
        force[0] += fx
        force[1] += fy
        force[2] += fz
        torque[0] += ry * fz - rz * fy
        torque[1] += rz * fx - rx * fz
        torque[2] += rx * fy - ry * fx
    inverse = gripper.rotation.T
    return np.concatenate([inverse @ force, inverse @ torque])


def _friction(point: tuple) -> tuple[float, float, float]:
    """The contact's friction force on A: both lateral forces along their directions."""
    f1, (d1x, d1y, d1z), f2, (d2x, d2y, d2z) = point[10], point[11], point[12], point[13]
    return f1 * d1x + f2 * d2x, f1 * d1y + f2 * d2y, f1 * d1z + f2 * d2z
