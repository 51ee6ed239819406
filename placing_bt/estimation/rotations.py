"""Rotation helpers shared by the estimators, in numpy and (for PlaceNet) torch.

Frames follow docs/CONVENTIONS.md: the in-hand angle theta is a rotation about the pad normal
(gripper +y), and at theta = 0 an upright object's placing frame in the gripper frame is
``R0 = [[0, 0, -1], [0, 1, 0], [1, 0, 0]]`` (placing normal z_p^G = (-1, 0, 0)). In general
``R_gripper_placing(theta) = Ry(theta) @ R0`` and ``z_p^G = (-cos theta, 0, sin theta)``.

numpy functions take and return float64 arrays; angles are radians. torch is imported only by
the torch functions, so importing this module stays cheap.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # torch is imported lazily: the classical estimators must not pay for it
    import torch

# Reference held pose (theta = 0), CONVENTIONS.md. Note R0 == Ry(-pi/2).
R0_GRIPPER_PLACING: np.ndarray = np.array(
    [[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]], dtype=np.float64
)
R0_GRIPPER_PLACING.setflags(write=False)

# Below this norm a cross product is treated as zero (parallel / antiparallel vectors).
_PARALLEL_EPS = 1e-9


def Ry(theta: float) -> np.ndarray:
    """Rotation by ``theta`` (rad) about the y axis."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], dtype=np.float64)


def R_gripper_placing_from_in_hand_angle(theta: float) -> np.ndarray:
    """Placing frame in the gripper frame for in-hand angle ``theta`` (rad): Ry(theta) @ R0."""
    return Ry(theta) @ R0_GRIPPER_PLACING


def in_hand_angle_from_R(R: np.ndarray) -> float:
    """In-hand angle (rad, in (-pi, pi]) of a placing frame, from its normal's x/z components.

    Only the placing normal is used (z_p^G = (-cos theta, 0, sin theta)); an out-of-plane
    component (along y) is ignored, so this is the projection onto the pad plane.
    """
    z_p = np.asarray(R, dtype=np.float64)[:, 2]
    return float(np.arctan2(z_p[2], -z_p[0]))


def wrap_half_turn(angle: float) -> float:
    """Wrap a line angle (rad; lines are undirected) to (-pi/2, pi/2]."""
    wrapped = (angle + np.pi / 2.0) % np.pi - np.pi / 2.0  # in [-pi/2, pi/2)
    if wrapped <= -np.pi / 2.0 + 1e-12:
        wrapped += np.pi
    return float(wrapped)


def normalize(v: np.ndarray) -> np.ndarray:
    """``v`` scaled to unit length; raises ValueError for a (near) zero or non-finite vector."""
    v = np.asarray(v, dtype=np.float64)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < _PARALLEL_EPS:
        raise ValueError(f"cannot normalise vector {v!r} (norm {n})")
    return v / n


def axis_angle_to_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' formula: rotation by ``angle`` (rad) about ``axis`` (normalised here)."""
    k = normalize(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def angle_between(u: np.ndarray, v: np.ndarray) -> float:
    """Angle (rad, in [0, pi]) between two vectors.

    atan2(|u x v|, u . v) keeps full precision near 0 and pi, where acos of a clipped dot
    product loses digits; the result is clipped to [0, pi] anyway.
    """
    a, b = normalize(u), normalize(v)
    angle = np.arctan2(np.linalg.norm(np.cross(a, b)), float(np.dot(a, b)))
    return float(np.clip(angle, 0.0, np.pi))


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation R with R @ a ∥ b (axis a x b, angle acos(a . b); paper eq. 2 ff.).

    Parallel vectors give the identity; antiparallel ones a half turn about an axis
    perpendicular to ``a`` (any such axis is a smallest rotation).
    """
    a_n, b_n = normalize(a), normalize(b)
    axis = np.cross(a_n, b_n)
    angle = angle_between(a_n, b_n)
    if np.linalg.norm(axis) > 1e-12 and angle < np.pi - 1e-9:
        return axis_angle_to_matrix(axis, angle)
    if angle < np.pi / 2.0:
        return np.eye(3)
    # Antiparallel: pick the coordinate axis least aligned with a to build a perpendicular.
    helper = np.eye(3)[int(np.argmin(np.abs(a_n)))]
    return axis_angle_to_matrix(np.cross(a_n, helper), np.pi)


def is_rotation(R: np.ndarray, *, atol: float = 1e-4) -> bool:
    """Whether ``R`` is a finite (3, 3) orthonormal matrix with det +1 (within ``atol``).

    Plain Python arithmetic on the 9 entries: this runs on every estimate, and numpy's
    per-call overhead (allclose, det) would cost several times more for a 3x3 matrix.
    """
    a = np.asarray(R)
    if a.shape != (3, 3) or a.dtype.kind not in "fiu":
        return False
    rows = a.tolist()
    if not all(math.isfinite(x) for row in rows for x in row):
        return False
    cols = list(zip(*rows, strict=True))
    for i in range(3):
        for j in range(i, 3):
            dot = cols[i][0] * cols[j][0] + cols[i][1] * cols[j][1] + cols[i][2] * cols[j][2]
            if abs(dot - (1.0 if i == j else 0.0)) > atol:
                return False
    return abs(_det3(rows) - 1.0) <= atol


def _det3(m: list[list[float]]) -> float:
    return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))


def rot6d_to_matrix_np(x: np.ndarray) -> np.ndarray:
    """One 6D vector -> (3, 3) rotation, the same Gram-Schmidt as ``rot6d_to_matrix``.

    For the batch-1 estimator: on 6 numbers plain Python is ~10x faster than the torch ops.
    Raises ValueError for degenerate input (zero or parallel halves).
    """
    a1, a2 = [float(v) for v in x[:3]], [float(v) for v in x[3:6]]
    n1 = math.sqrt(a1[0] ** 2 + a1[1] ** 2 + a1[2] ** 2)
    if not n1 > _PARALLEL_EPS:
        raise ValueError(f"degenerate 6D rotation {list(x)!r}")
    b1 = [v / n1 for v in a1]
    d = b1[0] * a2[0] + b1[1] * a2[1] + b1[2] * a2[2]
    u = [a2[i] - d * b1[i] for i in range(3)]
    n2 = math.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)
    if not n2 > _PARALLEL_EPS:
        raise ValueError(f"degenerate 6D rotation {list(x)!r}")
    b2 = [v / n2 for v in u]
    b3 = [b1[1] * b2[2] - b1[2] * b2[1], b1[2] * b2[0] - b1[0] * b2[2],
          b1[0] * b2[1] - b1[1] * b2[0]]
    return np.array([b1, b2, b3], dtype=np.float64).T  # rows b1, b2, b3 -> columns


# --- torch: the 6D rotation representation of Zhou et al. 2019 -------------------------------


def rot6d_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """(B, 6) -> (B, 3, 3) rotation matrices by Gram-Schmidt (Zhou et al. 2019).

    ``x[:, :3]`` and ``x[:, 3:]`` are the (unnormalised) first two columns of R, as in the
    paper; the third column is their cross product, so det R = +1 by construction.
    """
    import torch

    a1, a2 = x[..., 0:3], x[..., 3:6]
    b1 = torch.nn.functional.normalize(a1, dim=-1)
    b2 = torch.nn.functional.normalize(a2 - (b1 * a2).sum(dim=-1, keepdim=True) * b1, dim=-1)
    b3 = torch.linalg.cross(b1, b2, dim=-1)
    return torch.stack((b1, b2, b3), dim=-1)  # stacked as columns


def matrix_to_rot6d(R: torch.Tensor) -> torch.Tensor:
    """(B, 3, 3) -> (B, 6): the first two columns of R, concatenated (inverse of the above)."""
    import torch

    return torch.cat((R[..., :, 0], R[..., :, 1]), dim=-1)
