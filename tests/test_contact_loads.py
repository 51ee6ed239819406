"""The loads on the gripper from contact points: per-pad forces and the wrist wrench, checked
against the textbook sums (F = sum of normal + friction forces, tau = sum of r x F)."""

from __future__ import annotations

import numpy as np

from placing_bt.robot import Pose
from sim_world.contact_loads import gripper_wrench, pad_forces

OBJECT, TABLE, LEFT_PAD, RIGHT_PAD = 3, 1, 37, 39


def random_contacts(rng: np.random.Generator, count: int) -> list[tuple]:
    """Contact tuples in getContactPoints' layout (only the fields the loads read)."""
    contacts = []
    for _ in range(count):
        link = int(rng.choice([LEFT_PAD, RIGHT_PAD, 34]))
        body = int(rng.choice([OBJECT, TABLE]))
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        contacts.append((0, 0, body, link, -1, tuple(rng.normal(size=3)), (0, 0, 0),
                         tuple(normal), 0.0, float(rng.uniform(0, 10)),
                         float(rng.normal()), tuple(rng.normal(size=3)),
                         float(rng.normal()), tuple(rng.normal(size=3))))
    return contacts


def friction(point: tuple) -> np.ndarray:
    return point[10] * np.asarray(point[11]) + point[12] * np.asarray(point[13])


def test_the_wrench_is_the_sum_of_forces_and_moments_in_the_gripper_frame() -> None:
    rng = np.random.default_rng(0)
    axis = rng.normal(size=3)
    angle = 0.7
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    k /= np.linalg.norm(axis)
    rotation = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    gripper = Pose(rng.normal(size=3), rotation)
    for count in (1, 3, 9):
        contacts = random_contacts(rng, count)
        forces = [p[9] * np.asarray(p[7]) + friction(p) for p in contacts]
        force = np.sum(forces, axis=0)
        torque = np.sum([np.cross(np.asarray(p[5]) - gripper.position, f)
                         for p, f in zip(contacts, forces, strict=True)], axis=0)
        np.testing.assert_allclose(gripper_wrench(contacts, gripper),
                                   np.concatenate([rotation.T @ force, rotation.T @ torque]),
                                   rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(gripper_wrench([], gripper), np.zeros(6))


def test_a_pad_reads_only_its_own_contacts_with_the_object() -> None:
    rng = np.random.default_rng(1)
    contacts = random_contacts(rng, 12)
    mine = [p for p in contacts if p[3] == LEFT_PAD and p[2] == OBJECT]
    assert mine and len(mine) < len(contacts), "the draw mixes pads, links and bodies"
    normal, tangential, shear = pad_forces(contacts, LEFT_PAD, OBJECT)
    assert normal == sum(p[9] for p in mine)
    np.testing.assert_allclose(tangential, np.sum([friction(p) for p in mine], axis=0),
                               rtol=1e-12, atol=1e-12)
    assert np.isclose(shear, sum(float(np.linalg.norm(friction(p))) for p in mine),
                      rtol=1e-12)
    assert shear >= float(np.linalg.norm(tangential)) - 1e-12, "magnitudes sum to >= the net"
    nothing = pad_forces(contacts, LEFT_PAD, None)  # no object held: no object contacts
    assert nothing[0] == 0.0 and nothing[2] == 0.0
    np.testing.assert_array_equal(nothing[1], np.zeros(3))
