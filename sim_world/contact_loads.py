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
    normal, tangential, shear = 0.0, np.zeros(3), 0.0
    for point in contacts:
        if point[3] != link or point[2] != object_id:
            continue
        normal += point[9]
        friction = point[10] * np.asarray(point[11]) + point[12] * np.asarray(point[13])
        tangential += friction
        shear += math.sqrt(float(friction @ friction))  # np.linalg.norm costs 4x more here
    return normal, tangential, shear


def gripper_wrench(contacts: list[tuple], gripper: Pose) -> np.ndarray:
    """(fx, fy, fz, tx, ty, tz) of every contact load on the gripper, in the gripper frame,
    about its origin; zeros without contacts."""
    force, torque = np.zeros(3), np.zeros(3)
    if contacts:
        rows = np.array([[p[9], *p[7], p[10], *p[11], p[12], *p[13], *p[5]] for p in contacts])
        # contactNormalOnB points from B (object or table) to A (the gripper).
        forces = (rows[:, :1] * rows[:, 1:4] + rows[:, 4:5] * rows[:, 5:8]
                  + rows[:, 8:9] * rows[:, 9:12])
        force = forces.sum(axis=0)
        torque = _cross_rows(rows[:, 12:15] - gripper.position, forces).sum(axis=0)
    return np.concatenate([gripper.rotation.T @ force, gripper.rotation.T @ torque])


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) arrays; np.cross is slow for a handful of rows."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
                     a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)
