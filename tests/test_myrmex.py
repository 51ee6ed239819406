"""The ideal profile's Myrmex model against the real PyBullet world: images follow the grasp.
(The realistic profile: tests/test_sensor_model.py.)"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import principal_angle, wrap_half_turn

from placing_bt.behaviours.descend import descent_offset
from sim_world.myrmex import blur_into, blur_matrix
from sim_world.objects import ObjectSpec, load_catalogue, write_box_mesh
from sim_world.world import HandoverSpec, SimWorld
from sim_world.world_config import WorldConfig

NOISE_SD = 0.01
BIAS_SD = 0.003  # MyrmexConfig.bias_sd


def merged(pressure: np.ndarray) -> np.ndarray:
    return (pressure[0] + np.fliplr(pressure[1])) / 2


def mean_frames(world: SimWorld, count: int = 10) -> np.ndarray:
    frames = []
    for _ in range(count):
        world.advance(0.01)
        frames.append(world.tactile().pressure)
    return np.mean(frames, axis=0)


@pytest.mark.parametrize("angle", [-45.0, -20.0, 0.0, 25.0, 50.0])
def test_cylinder_band_follows_in_hand_angle(world: SimWorld, angle: float) -> None:
    world.handover(HandoverSpec(sensor="ideal", object="cylinder", in_hand_deg=angle,
                                arm_pose=0, seed=1))
    image = merged(mean_frames(world))
    image = np.where(image > 0.05, image, 0.0)
    measured = np.degrees(principal_angle(image))
    # CONVENTIONS.md: the image angle is minus the in-hand angle.
    error = np.degrees(wrap_half_turn(np.radians(measured + angle)))
    assert abs(error) < 3.0, f"band at {measured:.1f} deg for in-hand {angle} deg"
    # A 30 mm cylinder presses a stripe about 4 taxels wide across the 16-taxel pad.
    assert 40 <= (image > 0.05).sum() <= 110


@pytest.mark.parametrize("angle", [0.0, 30.0])
def test_small_cuboid_face_gives_filled_rotated_rectangle(angle: float) -> None:
    block = ObjectSpec(name="block", shape="box", size=(0.04, 0.04, 0.06), mass=0.1,
                       friction=1.0)
    catalogue = load_catalogue()
    catalogue["block"] = block
    world = SimWorld(seed=3, catalogue=catalogue)
    world.handover(HandoverSpec(sensor="ideal", object="block", in_hand_deg=angle, arm_pose=0))
    image = merged(mean_frames(world))
    inside = image > 0.05
    area_taxels = inside.sum()
    expected = (40 * 60) / 25  # the 40 x 60 mm face in 5 mm taxels
    assert 0.7 * expected <= area_taxels <= 1.4 * expected
    rows, cols = np.nonzero(inside)
    assert rows.min() > 0 and rows.max() < 15, "a face smaller than the pad is not clipped"
    assert image[inside].std() < 0.5 * image[inside].mean(), "the rectangle is filled evenly"
    measured = np.degrees(principal_angle(image * inside))
    assert abs(np.degrees(wrap_half_turn(np.radians(measured + angle)))) < 6.0
    world.close()


def test_no_contact_gives_noise_only(world: SimWorld) -> None:
    """Without contact a taxel reads max(0, bias + noise): the Gaussian's sd is measured, not
    only bounded. Rectified at 0, half the readings are exactly 0 and E[p^2] = sd^2 / 2 with
    sd = sqrt(noise_sd^2 + bias_sd^2) = 0.0104 (noise 0.01, bias 0.003)."""
    world.remove_object()
    world.advance(0.05)
    frames = []
    for _ in range(20):
        world.advance(0.01)
        frames.append(world.tactile().pressure)
    p = np.asarray(frames, dtype=float)
    assert p.max() < 6 * NOISE_SD
    sd = float(np.sqrt(2.0 * np.mean(p ** 2)))
    expected = float(np.hypot(NOISE_SD, BIAS_SD))
    assert abs(sd - expected) < 0.1 * expected, f"noise sd {sd:.4f}, expected {expected:.4f}"
    assert 0.45 < float(np.mean(p == 0.0)) < 0.55, "zero-mean noise: half the readings clip"


def test_values_stay_in_unit_range_and_raw_is_inverted_12_bit(world: SimWorld) -> None:
    world.handover(HandoverSpec(sensor="ideal", object="lipstick", in_hand_deg=0.0, arm_pose=0))
    frame = world.tactile()
    assert frame.pressure.dtype == np.float32 and frame.raw.dtype == np.uint16
    assert frame.pressure.min() >= 0.0 and frame.pressure.max() <= 1.0
    assert frame.raw.max() <= 4095
    np.testing.assert_allclose(frame.pressure, 1.0 - frame.raw / 4095.0, atol=1e-6)
    assert frame.pressure.max() > 0.5, "a thin lipstick concentrates the 20 N grip"


def test_summed_activation_grows_with_grip_force() -> None:
    sums = []
    for force in (10.0, 20.0, 35.0):
        world = SimWorld(seed=2, config=WorldConfig(grip_force=force))
        world.handover(HandoverSpec(sensor="ideal", object="cuboid", in_hand_deg=10.0, arm_pose=0))
        sums.append(mean_frames(world).sum())
        world.close()
    assert sums[0] < sums[1] < sums[2]
    assert sums[2] / sums[0] > 2.0


def test_frames_are_sampled_at_100_hz_of_sim_time(world: SimWorld) -> None:
    stamps = []
    for _ in range(5):
        world.advance(0.01)
        stamps.append(world.tactile().stamp)
    np.testing.assert_allclose(np.diff(stamps), 0.01, atol=1e-9)


@pytest.mark.parametrize("name,angle", [("cylinder", 0.0), ("cuboid", 20.0),
                                        ("pringles", 0.0), ("cheez_it", -15.0),
                                        ("lipstick", 0.0)])
def test_table_contact_changes_the_images_well_over_the_noise(world: SimWorld, name: str,
                                                              angle: float) -> None:
    world.handover(HandoverSpec(sensor="ideal", object=name, in_hand_deg=angle, arm_pose=0, seed=4))
    before = mean_frames(world, count=20).mean(axis=(1, 2))
    z0 = world.torso_position()
    t0 = world.time()
    contact_at = None
    while world.time() - t0 < 6.0:
        world.command_torso(z0 - descent_offset(world.time() - t0, speed=0.029, ramp=0.3))
        world.advance(0.01)
        if world.object_table_contact():
            contact_at = world.time()
            break
    assert contact_at is not None, "the descent reaches the table"
    changes = []
    for _ in range(3):  # the 30 ms after the first true contact
        changes.append(np.abs(world.tactile().pressure.mean(axis=(1, 2)) - before).max())
        world.advance(0.01)
    world.command_torso(world.torso_position())
    change = max(changes)
    # The seed's detector threshold (0.01 on a pad's mean) is 16 noise sds of that mean.
    print(f"{name}: table contact changes a pad's mean by {change:.4f} "
          f"({change / (NOISE_SD / 16):.0f} noise sd of the mean)")
    assert change > 0.01


@pytest.mark.parametrize("physics", ["reference", "kinematic-arm"])
def test_mesh_object_cast_rays_give_the_analytic_image(tmp_path, physics: str) -> None:
    """A mesh box (rays per taxel) presses the same image as the analytic box (signed distance)."""
    write_box_mesh(tmp_path / "box.obj", (0.05, 0.05, 0.15))
    (tmp_path / "mesh.toml").write_text(
        '[[object]]\nname = "mesh_cuboid"\nshape = "mesh"\nmesh = "box.obj"\n'
        "size = [0.05, 0.05, 0.15]\nmass = 0.25\nfriction = 1.0\n")
    catalogue = load_catalogue([tmp_path / "mesh.toml"])
    images = {}
    for name in ("cuboid", "mesh_cuboid"):
        world = SimWorld(seed=5, catalogue=catalogue, config=WorldConfig(physics=physics))
        world.handover(HandoverSpec(sensor="ideal", object=name, in_hand_deg=20.0,
                                    arm_pose=0, seed=5))
        images[name] = merged(mean_frames(world))
        world.close()
    analytic, meshed = images["cuboid"], images["mesh_cuboid"]
    assert meshed.sum() == pytest.approx(analytic.sum(), rel=0.1)
    assert np.abs(meshed - analytic).mean() < 0.2 * analytic.mean()


@pytest.mark.parametrize(("edge", "corner"), [(0.12, 0.04), (0.2, 0.0), (0.05, 0.1)])
def test_the_stencil_blur_is_the_blur_matrix_product(edge: float, corner: float) -> None:
    """The read-out's 3x3 stencil on a reused zero-bordered buffer equals the dense
    (256, 256) crosstalk matrix to rounding, frame after frame (the border stays zero)."""
    rng = np.random.default_rng(5)
    matrix = blur_matrix(edge, corner)
    padded = np.zeros((2, 18, 18))
    for _ in range(4):
        image = rng.uniform(0.0, 2.0, size=(2, 16, 16))
        image[:, rng.integers(0, 16, size=6)] = 0.0  # untouched rows, as on a partly loaded pad
        expected = (image.reshape(2, 256) @ matrix.T).reshape(2, 16, 16)
        blurred = blur_into(padded, image, edge=edge, corner=corner)
        np.testing.assert_allclose(blurred, expected, rtol=0.0, atol=1e-15)
        assert blurred.sum() == pytest.approx(image.sum() - _lost_at_the_border(image, edge,
                                                                                 corner))
        assert not padded[:, 0].any() and not padded[:, -1].any()
        assert not padded[:, :, 0].any() and not padded[:, :, -1].any()


def _lost_at_the_border(image: np.ndarray, edge: float, corner: float) -> float:
    """What zero padding drops: each taxel's weight on neighbours outside the pad."""
    outside = np.zeros_like(image)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr == dc == 0:
                continue
            weight = edge if 0 in (dr, dc) else corner
            rows, cols = np.meshgrid(np.arange(16) + dr, np.arange(16) + dc, indexing="ij")
            outside += weight * ((rows < 0) | (rows > 15) | (cols < 0) | (cols > 15))
    return float((image * outside).sum())
