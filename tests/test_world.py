"""The simulated world: handover, grasp stability, F/T, ground truth, determinism."""

from __future__ import annotations

import hashlib

import numpy as np
import pybullet
import pytest

from sim_world import tiago
from sim_world import world as world_module
from sim_world.physics_client import PhysicsClient
from sim_world.physics_settings import DEFAULT_PHYSICS, PHYSICS, UnknownPhysics
from sim_world.world import HandoverError, HandoverSpec, SimWorld
from sim_world.world_config import WorldConfig


def in_hand(world: SimWorld) -> tuple[np.ndarray, np.ndarray]:
    pose = world.object_in_gripper()
    return pose.position, pose.rotation


def rotation_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(a.T @ b) - 1) / 2, -1, 1))))


GRASP_HOLDS = [("cylinder", -40.0, 0), ("cylinder", 40.0, 1), ("cuboid", 30.0, 2),
               ("cuboid", -60.0, 0), ("pringles", 20.0, 3), ("tabasco", -30.0, 4),
               ("glue_bottle", 30.0, 1), ("mallow_pop", 20.0, 1), ("cheez_it", 25.0, 0),
               ("shampoo", -35.0, 3), ("lipstick", 40.0, 4), ("tabasco", 45.0, 2)]


@pytest.fixture(scope="module")
def kinematic_world() -> SimWorld:
    sim = SimWorld(seed=0, config=WorldConfig(physics="kinematic-arm"))
    yield sim
    sim.close()


@pytest.mark.parametrize("name,angle,pose", GRASP_HOLDS)
def test_grasp_holds_during_placing_motions(world: SimWorld, name: str, angle: float,
                                            pose: int) -> None:
    _placing_motions_hold(world, name, angle, pose)


@pytest.mark.parametrize("name,angle,pose", GRASP_HOLDS)
def test_grasp_holds_during_placing_motions_on_the_kinematic_arm(
        kinematic_world: SimWorld, name: str, angle: float, pose: int) -> None:
    _placing_motions_hold(kinematic_world, name, angle, pose)


def _placing_motions_hold(world: SimWorld, name: str, angle: float, pose: int) -> None:
    world.handover(HandoverSpec(object=name, in_hand_deg=angle, arm_pose=pose))
    p0, R0 = in_hand(world)
    q0 = world.arm_positions()
    z0 = world.torso_position()
    t0 = world.time()
    # 2 s of wrist correction (0.6 rad on arm_7, 0.3 on arm_6), then 3 s of torso motion at
    # the descent speed: 5 s at the speeds the placing phases use.
    while world.time() - t0 < 2.0:
        s = (world.time() - t0) / 2.0
        world.command_arm(q0 + s * np.array([0, 0, 0, 0, 0, 0.3, 0.6]))
        world.advance(0.01)
        assert not world.object_table_contact()
    t1 = world.time()
    while world.time() - t1 < 3.0:  # down 1 cm and back up at 2.9 cm/s, clear of the table
        phase = ((world.time() - t1) * 0.029 / 0.01) % 2.0
        world.command_torso(z0 - 0.01 * (phase if phase < 1.0 else 2.0 - phase))
        world.advance(0.01)
        assert not world.object_table_contact()
    p1, R1 = in_hand(world)
    assert np.linalg.norm(p1 - p0) < 0.002
    assert rotation_deg(R0, R1) < 1.0


def test_handover_matches_requested_in_hand_pose(world: SimWorld) -> None:
    # ideal: the handover is exactly the commanded one (realistic adds small tilts)
    world.handover(HandoverSpec(object="cuboid", in_hand_deg=35.0, arm_pose=0, sensor="ideal"))
    z_p = world.true_R_gripper_placing()[:, 2]
    theta = np.radians(35.0)
    np.testing.assert_allclose(z_p, [-np.cos(theta), 0.0, np.sin(theta)], atol=0.02)
    normal_world = world.true_placing_normal_world()
    np.testing.assert_allclose(normal_world, world.gripper_pose().rotation @ z_p, atol=1e-6)


def test_wrench_at_rest_is_the_held_weight(world: SimWorld) -> None:
    world.handover(HandoverSpec(object="cylinder", in_hand_deg=0.0, arm_pose=0))  # 200 g
    world.advance(0.2)
    force = np.linalg.norm(world.wrench()[:3])
    assert abs(force - 0.2 * 9.81) < 0.1 * 0.2 * 9.81


def test_table_clears_every_placing_pose_by_15_cm(world: SimWorld) -> None:
    table = world.config.table
    for name in world.poses:
        world.reset_configuration(world.poses[name], opening=0.045)
        x, y, _ = world.gripper_pose().position
        margin = min(x - table.x_range[0], table.x_range[1] - x, y - table.y_range[0],
                     table.y_range[1] - y)
        assert margin >= 0.15, f"pose {name}: grasp point {margin * 100:.0f} cm from an edge"


def test_bad_handover_requests_are_refused(world: SimWorld) -> None:
    with pytest.raises(HandoverError, match="did you mean 'cylinder'"):
        world.start_handover(HandoverSpec(object="cylindr"))
    with pytest.raises(HandoverError, match="outside"):
        world.start_handover(HandoverSpec(object="cuboid", in_hand_deg=120.0))
    with pytest.raises(HandoverError, match="unknown arm pose"):
        world.start_handover(HandoverSpec(object="cuboid", arm_pose="nowhere"))
    with pytest.raises(HandoverError, match="palm"):
        world.start_handover(HandoverSpec(object="pringles", offset=-0.02))


def test_same_seed_same_images_and_outcome() -> None:
    images = []
    for _ in range(2):
        world = SimWorld(seed=7)
        world.handover(HandoverSpec(object="cuboid", in_hand_deg=12.0, arm_pose=1, seed=5))
        world.advance(0.3)
        images.append((world.tactile().raw.copy(), world.object_pose().position))
        world.close()
    np.testing.assert_array_equal(images[0][0], images[1][0])
    np.testing.assert_array_equal(images[0][1], images[1][1])


def _frames_while_lowering(*, read_late_every: int | None) -> tuple[dict[float, np.ndarray],
                                                                       float]:
    """Raw frames by stamp while the torso lowers the held cuboid, and how far the object
    moved, m. ``read_late_every``: only each n-th frame, read one physics step after its
    instant (the object has moved on by then); None: every frame, read at its instant."""
    world = SimWorld(seed=3)
    world.handover(HandoverSpec(object="cuboid", in_hand_deg=15.0, arm_pose=1, seed=2))
    world.command_torso(world.torso_position() - 0.05)
    start = world.object_pose().position
    frames = {}

    def read() -> None:
        frame = world.tactile()
        frames[frame.stamp] = frame.raw.copy()

    for sample in range(40):
        world.step()
        if read_late_every and sample > 0 and sample % read_late_every == 0:
            read()  # the previous instant's frame, rendered now
        for _ in range(round(world.config.sample_period / world.config.dt) - 1):
            world.step()
        if read_late_every is None:
            read()
    moved = float(np.linalg.norm(world.object_pose().position - start))
    world.close()
    return frames, moved


def test_a_frame_is_the_same_whenever_it_is_read_and_whichever_frames_were_read() -> None:
    """Frames render when first read, from what their instant captured: one in three read a
    step late equals the same instant's frame in a run that read every frame at once."""
    every, moved = _frames_while_lowering(read_late_every=None)
    some, _ = _frames_while_lowering(read_late_every=3)
    assert moved > 0.005
    assert len(some) == 13 and set(some) <= set(every)
    for stamp, raw in some.items():
        assert (raw < 4000).any(), "the pads see the held object"
        np.testing.assert_array_equal(raw, every[stamp], err_msg=f"frame at {stamp} s")


def test_a_contact_carrying_force_is_table_contact_at_a_positive_distance() -> None:
    """The table gives way by 0.1 mm under an object standing on it: for the next step the
    contact points lie above the table (distance > 0) but still carry the object's weight."""
    world = SimWorld(seed=0)
    try:
        world.put_on_table("cuboid", (0.55, 0.0))
        world.advance(0.5)
        (standing,) = world.object_states()
        assert standing.on_table
        world.move_table(-1e-4)
        world.step()
        (body,) = [kept.body for kept in world.kept_objects]
        points = world.bullet.getContactPoints(body, world.table_id)
        assert points and all(p[8] > 0.0 for p in points)  # no point touches...
        assert sum(p[9] for p in points) > 0.5  # ...but they push, N
        (pressing,) = world.object_states()
        assert pressing.on_table
    finally:
        world.close()


class _PreviousCallsClient(PhysicsClient):
    """The Bullet client as the world used it before named physics settings existed: the
    engine parameters set without a residual threshold or friction mode (Bullet's own)."""

    def setPhysicsEngineParameter(self, **kwargs: object) -> None:  # noqa: N802 - Bullet's name
        kwargs.pop("solverResidualThreshold", None)
        kwargs.pop("enableConeFriction", None)
        super().__getattr__("setPhysicsEngineParameter")(**kwargs)


def _run_digest(config: WorldConfig | None = None, *, spec_physics: str | None = None) -> str:
    """SHA-256 of a handover and 1.5 s of descent: both pads, the F/T and the object pose at
    every 10 ms tick, bit for bit."""
    world = SimWorld(seed=3, config=config)
    try:
        world.handover(HandoverSpec(object="cylinder", in_hand_deg=20.0, seed=4,
                                    physics=spec_physics))
        digest = hashlib.sha256()
        for _ in range(150):
            world.command_torso(world.torso_position() - 0.0005)
            world.advance(0.01)
            for values in (world.tactile().raw, world.wrench(), world.object_pose().position):
                digest.update(np.ascontiguousarray(values, dtype=float).tobytes())
        return digest.hexdigest()
    finally:
        world.close()


def test_default_physics_is_bitwise_the_reference_and_fast_differs(
        monkeypatch: pytest.MonkeyPatch) -> None:
    default = _run_digest()
    assert SimWorld(seed=0).physics == DEFAULT_PHYSICS == "reference"
    assert _run_digest(WorldConfig(physics="reference")) == default
    fast = _run_digest(WorldConfig(physics="fast"))
    assert fast != default
    # A world whose engine parameters leave the residual and the friction mode to Bullet (as
    # before the settings were named) runs the same bits: reference states Bullet's defaults.
    monkeypatch.setattr(world_module, "PhysicsClient", _PreviousCallsClient)
    assert _run_digest() == default


def test_reference_simulates_the_full_urdf_and_fast_the_merged_one() -> None:
    worlds = {name: SimWorld(seed=0, config=WorldConfig(physics=name)) for name in PHYSICS}
    try:
        joints = {name: w.bullet.getNumJoints(w.robot_id) for name, w in worlds.items()}
        full = pybullet.connect(pybullet.DIRECT)
        try:
            body = pybullet.loadURDF(str(tiago.robot_urdf()), useFixedBase=True,
                                     physicsClientId=full)
            assert joints["reference"] == pybullet.getNumJoints(body, physicsClientId=full)
        finally:
            pybullet.disconnect(full)
        assert joints["fast"] < joints["reference"]
    finally:
        for world in worlds.values():
            world.close()


def test_a_handover_asking_for_other_physics_rebuilds_the_world() -> None:
    world = SimWorld(seed=3)
    try:
        full = world.bullet.getNumJoints(world.robot_id)
        world.handover(HandoverSpec(object="cylinder", in_hand_deg=20.0, seed=4, physics="fast"))
        assert world.physics == "fast"
        assert world.handover_state == "held"
        assert world.bullet.getNumJoints(world.robot_id) < full
    finally:
        world.close()
    # Deterministic: the same request gives the same bits, and a run that starts on the
    # reference physics and asks for it at the handover is the default run.
    assert _run_digest(spec_physics="fast") == _run_digest(spec_physics="fast")
    assert _run_digest(spec_physics="reference") == _run_digest()


def test_bad_physics_requests_are_refused() -> None:
    with pytest.raises(UnknownPhysics, match="unknown physics 'bogus'; allowed: reference, fast"):
        SimWorld(seed=0, config=WorldConfig(physics="bogus"))
    world = SimWorld(seed=0)
    try:
        with pytest.raises(HandoverError, match="allowed: reference, fast"):
            world.start_handover(HandoverSpec(object="cylinder", physics="bogus"))
        world.put_on_table("cuboid", (0.6, 0.2))
        with pytest.raises(HandoverError, match="physics is chosen before the first object"):
            world.start_handover(HandoverSpec(object="cylinder", physics="fast"))
        assert world.physics == "reference" and len(world.kept_objects) == 1
    finally:
        world.close()
