"""The torso and arm of the simulated TIAGo (sim_world/arm.py): the kinematic arm against the
simulated one, and the hand it carries."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pybullet
import pytest

from placing_bt.kinematics import rotation_angle
from sim_world import tiago
from sim_world.arm import ARM_POSITION_GAIN, TORSO_POSITION_GAIN, KinematicArm
from sim_world.world import HandoverSpec, SimWorld
from sim_world.world_config import WorldConfig

KINEMATIC = "kinematic-arm"
MakeWorld = Callable[..., SimWorld]
# The same motion on both arms (unloaded): the joints measured 8e-6 rad apart at most, the
# grasp frames 2e-5 m (the hand follows its goal pose a step behind while it accelerates).
TRACKING_RAD = 1e-4
TRACKING_M = 1e-4
HELD_M = 2e-4  # a hand holding an object, at rest, from its joints' pose: measured 5e-5 m


@pytest.fixture
def make_world() -> Iterator[MakeWorld]:
    """Worlds for one test (kinematic-arm and seed 0 unless asked), all closed after it."""
    made: list[SimWorld] = []

    def make(physics: str = KINEMATIC, seed: int = 0) -> SimWorld:
        made.append(SimWorld(seed=seed, config=WorldConfig(physics=physics)))
        return made[-1]

    yield make
    for world in made:
        world.close()


def both_arms(make_world: MakeWorld) -> dict[str, SimWorld]:
    return {name: make_world(name) for name in ("reference", KINEMATIC)}


def wave(world: SimWorld, q0: np.ndarray, s: float) -> None:
    """A placing-like motion of every arm joint that moves the wrist, and of the torso."""
    world.command_arm(q0[1:] + 0.4 * np.sin(np.pi * s) * np.array([0.2, 0.1, 0, 0.3, 0, 0.5, 1]))
    world.command_torso(q0[0] - 0.05 * np.sin(np.pi * s))


def test_a_push_on_the_hand_yields_it_by_a_fraction_of_a_millimetre(make_world: MakeWorld) -> None:
    """The arm is stiff, not rigid: 100 N down on the grasp frame moves it by less than 0.5 mm,
    and it returns when the push ends."""
    world = make_world()
    world.advance(0.2)
    start = world.gripper_pose().position
    for _ in range(100):
        world.bullet.applyExternalForce(world.robot_id, world._grasp_link, [0, 0, -100.0],
                                        list(world.gripper_pose().position),
                                        pybullet.WORLD_FRAME)
        world.step()
    pushed = world.gripper_pose().position
    assert 0.0 < start[2] - pushed[2] < 5e-4
    world.advance(0.2)
    assert np.abs(world.gripper_pose().position - start).max() < 1e-6


def test_the_kinematic_world_simulates_the_hand_alone(make_world: MakeWorld) -> None:
    world = make_world()
    assert isinstance(world.arm, KinematicArm)
    bullet = world.bullet
    names = [bullet.getJointInfo(world.robot_id, i)[1].decode()
             for i in range(bullet.getNumJoints(world.robot_id))]
    movable = [name for i, name in enumerate(names)
               if bullet.getJointInfo(world.robot_id, i)[2] != 4]  # 4: JOINT_FIXED
    assert movable == list(tiago.FINGER_JOINTS)
    assert not any(name.startswith(("arm_", "torso", "wheel", "head")) for name in names)


def test_every_placing_pose_puts_the_hand_where_the_full_robot_puts_it(
        make_world: MakeWorld) -> None:
    both = both_arms(make_world)
    for q in both["reference"].placing_configurations().values():
        for world in both.values():
            world.reset_configuration(q, opening=0.02)
        reference, kinematic = both["reference"], both[KINEMATIC]
        np.testing.assert_allclose(kinematic.configuration(), reference.configuration())
        for pose in ("gripper_pose", "wrist_pose"):
            a, b = getattr(reference, pose)(), getattr(kinematic, pose)()
            np.testing.assert_allclose(b.position, a.position, atol=1e-6)
            assert rotation_angle(a.rotation, b.rotation) < 1e-6
        for ref_link, kin_link in zip(reference._pad_links, kinematic._pad_links,
                                      strict=True):
            np.testing.assert_allclose(kinematic.link_pose(kin_link).position,
                                       reference.link_pose(ref_link).position, atol=1e-6)


def test_the_kinematic_joints_follow_the_position_motor_law(make_world: MakeWorld) -> None:
    world = make_world()
    q0 = world.configuration()
    target = q0.copy()
    target[1:] += 0.1
    target[0] -= 0.05
    world.command_arm(target[1:])
    world.command_torso(target[0])
    world.step()
    np.testing.assert_allclose(world.arm_positions(),
                               q0[1:] + ARM_POSITION_GAIN * (target[1:] - q0[1:]))
    cap = world.config.torso_max_velocity * world.config.dt
    assert TORSO_POSITION_GAIN * 0.05 > cap  # the torso's step is the capped one
    assert world.torso_position() == pytest.approx(q0[0] - cap, abs=1e-12)
    world.command_arm(world.arm_limits.upper + 1.0)  # beyond the limits: held at them
    world.advance(0.5)
    np.testing.assert_allclose(world.arm_positions(), world.arm_limits.upper)


def test_the_kinematic_arm_moves_as_the_simulated_one(make_world: MakeWorld) -> None:
    both = both_arms(make_world)
    q0 = {name: world.configuration() for name, world in both.items()}
    for k in range(300):
        for name, world in both.items():
            wave(world, q0[name], k / 300)
            world.advance(0.01)
        reference, kinematic = both["reference"], both[KINEMATIC]
        assert np.abs(kinematic.configuration() - reference.configuration()).max() < \
            TRACKING_RAD, k
        assert np.abs(kinematic.gripper_pose().position
                      - reference.gripper_pose().position).max() < TRACKING_M, k


def test_the_moving_hand_carries_its_object_and_stays_on_its_joints(make_world: MakeWorld) -> None:
    world = make_world()
    world.handover(HandoverSpec(object="cylinder", in_hand_deg=20.0, arm_pose=1))
    start = world.object_in_gripper()
    q0 = world.configuration()
    # At the placing phases' speeds: the wrist correction in 2 s, then 3 cm down at 2.9 cm/s.
    for k in range(200):
        world.command_arm(q0[1:] + (k + 1) / 200 * np.array([0, 0, 0, 0, 0, 0.3, 0.6]))
        world.advance(0.01)
    world.command_torso(q0[0] - 0.03)
    world.advance(1.5)
    held = world.object_in_gripper()
    assert np.linalg.norm(held.position - start.position) < 1e-3
    assert np.degrees(rotation_angle(start.rotation, held.rotation)) < 1.0
    assert world.torso_position() == pytest.approx(q0[0] - 0.03, abs=1e-4)
    # After the motion the hand is where the joints put it.
    reference = SimWorld(seed=0)
    reference.reset_configuration(world.configuration(), opening=0.02)
    np.testing.assert_allclose(world.gripper_pose().position,
                               reference.gripper_pose().position, atol=HELD_M)


def test_same_seed_same_kinematic_run(make_world: MakeWorld) -> None:
    """Deterministic: two kinematic-arm worlds of one seed give the same frames, wrenches
    and hand poses through a handover and a motion, to the bit."""
    runs = []
    for _ in range(2):
        world = make_world(seed=3)
        world.handover(HandoverSpec(object="cuboid", in_hand_deg=-20.0, arm_pose=2, seed=3))
        q0, trace = world.configuration(), []
        for k in range(100):
            wave(world, q0, k / 300)
            world.advance(0.01)
            trace.append(np.concatenate([world.tactile().raw.ravel(), world.wrench(),
                                         world.gripper_pose().position]))
        runs.append(np.array(trace))
    assert np.array_equal(runs[0], runs[1])
