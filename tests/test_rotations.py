"""Rotation helpers: conventions (CONVENTIONS.md), Rodrigues, rotation_between, 6D mapping."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from placing_bt.estimation.rotations import (
    R0_GRIPPER_PLACING,
    R_gripper_placing_from_in_hand_angle,
    Ry,
    angle_between,
    axis_angle_to_matrix,
    in_hand_angle_from_R,
    is_rotation,
    matrix_to_rot6d,
    rot6d_to_matrix,
    rot6d_to_matrix_np,
    rotation_between,
    wrap_half_turn,
)


def random_rotations(n: int, *, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.stack([axis_angle_to_matrix(rng.normal(size=3), rng.uniform(0.0, np.pi))
                     for _ in range(n)])


def test_reference_pose_matches_conventions() -> None:
    # object x = gripper z, object y = gripper y, object z (placing normal) = -gripper x
    np.testing.assert_allclose(R0_GRIPPER_PLACING[:, 0], [0, 0, 1])
    np.testing.assert_allclose(R0_GRIPPER_PLACING[:, 1], [0, 1, 0])
    np.testing.assert_allclose(R0_GRIPPER_PLACING[:, 2], [-1, 0, 0])
    np.testing.assert_allclose(R0_GRIPPER_PLACING, Ry(-np.pi / 2), atol=1e-12)
    assert is_rotation(R0_GRIPPER_PLACING)


@pytest.mark.parametrize("theta_deg", [-170.0, -60.0, -20.0, 0.0, 15.0, 45.0, 90.0, 179.0])
def test_in_hand_angle_round_trip_and_normal(theta_deg: float) -> None:
    theta = np.deg2rad(theta_deg)
    R = R_gripper_placing_from_in_hand_angle(theta)
    assert is_rotation(R)
    np.testing.assert_allclose(R[:, 2], [-np.cos(theta), 0.0, np.sin(theta)], atol=1e-12)
    assert in_hand_angle_from_R(R) == pytest.approx(theta, abs=1e-12)


def test_ry_is_rodrigues_about_y() -> None:
    for theta in np.linspace(-3, 3, 7):
        np.testing.assert_allclose(Ry(theta), axis_angle_to_matrix(np.array([0, 2.0, 0]), theta),
                                   atol=1e-12)


def test_axis_angle_rotates_about_axis() -> None:
    axis = np.array([1.0, 2.0, -0.5])
    R = axis_angle_to_matrix(axis, 0.7)
    assert is_rotation(R)
    np.testing.assert_allclose(R @ axis, axis, atol=1e-12)  # the axis is fixed
    v = np.cross(axis, [0, 0, 1.0])
    assert angle_between(R @ v, v) == pytest.approx(0.7, abs=1e-12)


def test_rotation_between_random_pairs() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        a, b = rng.normal(size=3), rng.normal(size=3)
        R = rotation_between(a, b)
        assert is_rotation(R)
        np.testing.assert_allclose(R @ (a / np.linalg.norm(a)), b / np.linalg.norm(b),
                                   atol=1e-10)
        # smallest rotation: its angle is the angle between the vectors
        angle = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
        assert angle == pytest.approx(angle_between(a, b), abs=1e-9)


def test_rotation_between_parallel_and_antiparallel() -> None:
    a = np.array([0.0, 0.0, 2.0])
    np.testing.assert_allclose(rotation_between(a, 3 * a), np.eye(3), atol=1e-12)
    for v in (a, np.array([1.0, 0, 0]), np.array([0.3, -0.4, 0.5])):
        R = rotation_between(v, -v)
        assert is_rotation(R)
        np.testing.assert_allclose(R @ v, -v, atol=1e-10)


def test_angle_between_is_robust() -> None:
    v = np.array([0.3, -0.2, 0.9])
    assert angle_between(v, v * (1 + 1e-15)) < 1e-12  # no NaN from a dot product > 1
    assert angle_between(v, -v) == pytest.approx(np.pi)
    tiny = 1e-9  # acos(dot) cannot resolve this; atan2 can
    w = axis_angle_to_matrix(np.cross(v, [1.0, 0, 0]), tiny) @ v
    assert angle_between(v, w) == pytest.approx(tiny, rel=1e-5)
    with pytest.raises(ValueError):
        angle_between(np.zeros(3), v)


def test_wrap_half_turn() -> None:
    for angle, expected in [(0.0, 0.0), (np.pi / 2, np.pi / 2), (-np.pi / 2, np.pi / 2),
                            (np.pi, 0.0), (0.75 * np.pi, -0.25 * np.pi), (-2.0, np.pi - 2.0)]:
        assert wrap_half_turn(angle) == pytest.approx(expected, abs=1e-12)


def test_rot6d_gives_rotations_for_random_inputs() -> None:
    x = torch.randn(1000, 6, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    R = rot6d_to_matrix(x)
    assert R.shape == (1000, 3, 3)
    eye = torch.eye(3, dtype=torch.float64).expand(1000, 3, 3)
    torch.testing.assert_close(R.transpose(1, 2) @ R, eye, atol=1e-10, rtol=0)
    torch.testing.assert_close(torch.linalg.det(R), torch.ones(1000, dtype=torch.float64))
    # first column is the normalised first half (the paper's 6D = first two columns)
    torch.testing.assert_close(R[:, :, 0], x[:, :3] / x[:, :3].norm(dim=1, keepdim=True))


def test_rot6d_round_trip_and_numpy_twin() -> None:
    Rs = torch.from_numpy(random_rotations(20, seed=1))
    six = matrix_to_rot6d(Rs)
    assert six.shape == (20, 6)
    torch.testing.assert_close(rot6d_to_matrix(six), Rs, atol=1e-12, rtol=0)
    x = torch.randn(20, 6, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    for xi, Ri in zip(x, rot6d_to_matrix(x), strict=True):
        np.testing.assert_allclose(rot6d_to_matrix_np(xi.numpy()), Ri.numpy(), atol=1e-12)
    with pytest.raises(ValueError):
        rot6d_to_matrix_np(np.array([1.0, 0, 0, 2.0, 0, 0]))  # parallel halves


def test_is_rotation_rejects() -> None:
    assert not is_rotation(np.diag([1.0, 1.0, -1.0]))  # reflection
    assert not is_rotation(2 * np.eye(3))
    assert not is_rotation(np.full((3, 3), np.nan))
    assert not is_rotation(np.eye(4))
