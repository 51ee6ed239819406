"""The realistic sensor-and-grasp profile: its mechanisms on synthetic inputs, its calibration
statistics on a few simulated grasps, profile selection and determinism."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from placing_bt.commands import calibrate as calibration
from placing_bt.commands.cli import main as cli_main
from sim_world.myrmex import MyrmexConfig, MyrmexPads, PadState, winkler_compression
from sim_world.sensor_profiles import PROFILES, UnknownProfile, sensor_profile
from sim_world.world import HandoverError, HandoverSpec, SimWorld

REPO = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- mechanisms
def test_winkler_penetration_conserves_the_force_volume() -> None:
    rng = np.random.default_rng(0)
    gap = rng.uniform(-1e-4, 1e-3, size=256)
    gap[:10] = np.inf  # no object in front of these taxels
    compression = winkler_compression(gap, 2e-4)
    assert compression.sum() == pytest.approx(2e-4)
    assert np.all(compression[:10] == 0.0)
    touched = compression > 0
    # one rigid face: every compressed taxel sits at the same depth delta = gap + compression
    depth = gap[touched] + compression[touched]
    assert np.ptp(depth) < 1e-12
    assert np.all(gap[~touched & np.isfinite(gap)] >= depth[0] - 1e-12)


def _flat_face(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """A rigid wall exactly at the pads' faces (the gap is 0 everywhere)."""
    return np.zeros(len(points))


def _pads(axial_traction: float = 0.0, normal: float = 20.0) -> tuple[PadState, PadState]:
    rotation = np.eye(3)
    traction = axial_traction * rotation[:, 0]
    return tuple(PadState(np.zeros(3), rotation, normal, traction) for _ in range(2))


def test_pad_toe_in_concentrates_pressure_at_one_end_and_keeps_the_total() -> None:
    aligned = MyrmexConfig(contact_model="winkler")
    toed = MyrmexConfig(contact_model="winkler", toe_mean=0.02)
    flat = MyrmexPads(pad_thickness=0.006, config=aligned).pressure_field(_pads(), _flat_face)
    wedge = MyrmexPads(pad_thickness=0.006, config=toed).pressure_field(_pads(), _flat_face)
    for field in (flat, wedge):
        np.testing.assert_allclose(field.sum(axis=(1, 2)), [20.0, 20.0], rtol=1e-9)
    assert np.ptp(flat) < 1e-9  # parallel faces: a uniform field
    rows = wedge[0].sum(axis=1)
    assert rows[-1] > rows[0] and rows[:4].sum() == 0.0  # the fingertip end carries it
    # and the wedge's loaded length follows k = E / h: a stiffer foam loads fewer rows
    stiff = MyrmexPads(pad_thickness=0.006, config=MyrmexConfig(
        contact_model="winkler", toe_mean=0.02, foam_modulus=2e6)).pressure_field(
        _pads(), _flat_face)
    assert (stiff[0].sum(axis=1) > 0).sum() < (rows > 0).sum()


def test_reversed_axial_traction_unloads_the_reading() -> None:
    config = sensor_profile("realistic").myrmex
    pads = MyrmexPads(pad_thickness=0.006, config=config, seed=1)
    hanging = pads.pressure_field(_pads(axial_traction=1.2), _flat_face).sum()
    pushed_up = pads.pressure_field(_pads(axial_traction=-15.0), _flat_face).sum()
    assert pushed_up < 0.7 * hanging


def test_read_out_is_a_voltage_divider_with_hot_rim_taxels_and_creep() -> None:
    config = sensor_profile("realistic").myrmex
    pads = MyrmexPads(pad_thickness=0.006, config=replace_noise(config), seed=3)
    force = np.zeros((2, 16, 16))
    force[:, 5:9, 5:9] = 1.8  # f = f0 reads 0.5 x gain
    early = pads.read_out(force, pads=_pads(), stamp=0.0).pressure
    late = pads.read_out(force, pads=_pads(), stamp=60.0).pressure
    assert 0.2 < np.median(early[:, 6:8, 6:8]) < 0.6
    creep = late[:, 6:8, 6:8].sum() / early[:, 6:8, 6:8].sum() - 1.0
    assert 0.05 < creep < 0.2  # about 12 % in 60 s
    rim = np.zeros((16, 16), dtype=bool)
    rim[[0, -1], :] = rim[:, [0, -1]] = True
    hot = early[:, rim] > 0.05
    assert 1 <= hot.sum() <= 2 * (config.hot_border + 1)  # isolated, per-device rim taxels


def replace_noise(config: MyrmexConfig) -> MyrmexConfig:
    from dataclasses import replace

    return replace(config, noise_sd=0.0, bias_sd=0.0)


# --------------------------------------------------------------------------- statistics
def test_statistics_on_synthetic_images() -> None:
    image = np.zeros((2, 16, 16))
    image[:, 10:16, 3:9] = 0.3
    assert calibration.rows6_share(image) == pytest.approx(1.0)
    stripe = np.zeros((2, 16, 16))
    stripe[:, :, 6:9] = 0.4
    assert calibration.stripe_width(stripe) == 3
    stripe[1] *= 0.5
    assert calibration.pad_difference(stripe) == pytest.approx(0.5 / 0.75)
    lone = np.zeros((2, 16, 16))
    lone[0, 0, 7] = 0.2
    assert calibration.hot_rim_rate(lone) == pytest.approx(1 / 120)


@pytest.mark.parametrize(("seed", "count", "physics"),
                         [(0, 3, "reference"), (17, 6, "fast"), (23, 6, "fast"),
                          (17, 6, "kinematic-arm"), (23, 6, "kinematic-arm")])
def test_realistic_profile_lands_in_the_real_ranges(seed: int, count: int, physics: str) -> None:
    """A few simulated grasps per training object (lean): every image statistic of
    real-myrmex inside the real range, and the reading drops at table contact. Seeds 17 and
    23 are the ones the other physics settings are checked at (docs/SIMULATION.md, 20 grasps
    each); here 6 grasps each, as 3 at seed 17 put the cuboid's row share at the range's edge."""
    grasps = [calibration.simulate_grasp(name=name, index=index, seed=seed, sensor="realistic",
                                         contact=index == 0, physics=physics)
              for name in calibration.TRAINING_OBJECTS for index in range(count)]
    stats = calibration.statistics(grasps)
    inside = calibration.within(stats)
    assert set(inside) == set(calibration.REAL_RANGES)
    assert all(inside.values()), calibration.render(stats, sensor="realistic",
                                                    grasps_per_object=count)
    assert stats["contact_drop_share"] == 1.0


def test_ideal_profile_is_outside_the_real_ranges() -> None:
    """The idealised model lies outside the real ranges: full-pad bands, too bright."""
    grasps = [calibration.simulate_grasp(name="cuboid", index=0, seed=0, sensor="ideal",
                                         contact=False)]
    stats = calibration.statistics(grasps)
    assert stats["cuboid_rows6_share"] < calibration.REAL_RANGES["cuboid_rows6_share"][0]
    assert stats["total_activation"] > calibration.REAL_RANGES["total_activation"][1]


# --------------------------------------------------------------------------- selection
def test_unknown_profile_is_refused_with_the_allowed_ones(capsys) -> None:
    with pytest.raises(UnknownProfile, match="allowed: realistic, ideal"):
        sensor_profile("fancy")
    world = SimWorld(seed=0)
    try:
        with pytest.raises(HandoverError, match="allowed: realistic, ideal"):
            world.start_handover(HandoverSpec(object="cylinder", sensor="fancy"))
    finally:
        world.close()
    tree = str(REPO / "trees" / "place_object.xml")
    assert cli_main(["run", tree, "--set", "sensor=fancy", "--quiet"]) == 2
    # refused at load by the handover's port, with the file:line of the node
    assert "'fancy' is not one of realistic, ideal" in capsys.readouterr().err
    assert cli_main(["collect", "--sensor", "fancy", "--out", "/nonexistent/x"]) == 2
    assert cli_main(["evaluate", "--sensor", "fancy", "--methods", "pca",
                     "--out", "/nonexistent/y"]) == 2
    assert cli_main(["calibrate", "--sensor", "fancy"]) == 2


def test_profiles_are_named_and_the_default_is_realistic() -> None:
    assert set(PROFILES) == {"realistic", "ideal"}
    world = SimWorld(seed=0)
    try:
        assert world.sensor == "realistic"
        world.use_sensor("ideal")
        assert world.sensor == "ideal" and world.pads.config.contact_model == "rigid"
    finally:
        world.close()


# --------------------------------------------------------------------------- determinism
def _grasp(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    world = SimWorld(seed=seed)
    try:
        world.handover(HandoverSpec(object="cuboid", in_hand_deg=15.0, seed=seed))
        world.advance(0.1)
        pose = world.object_in_gripper()
        return world.tactile().pressure.copy(), pose.position, pose.rotation
    finally:
        world.close()


def test_same_seed_same_grasp_and_image() -> None:
    a, b, c = _grasp(4), _grasp(4), _grasp(5)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])
    assert not np.allclose(a[1], c[1], atol=1e-4)  # another handover offset


def test_run_json_names_the_profile(tmp_path: Path) -> None:
    tree = str(REPO / "trees" / "place_cylinder.xml")
    out = tmp_path / "r.json"
    cli_main(["run", tree, "--set", "sensor=ideal", "--quiet", "--json", str(out),
              "--max-sim-time", "0.5"])
    assert json.loads(out.read_text())["sensor"] == "ideal"


def test_a_campaign_folder_keeps_its_profile(tmp_path: Path) -> None:
    from placing_bt.commands.evaluation.protocol import (
        CampaignConfig,
        CampaignError,
        plan_cells,
        plan_trials,
    )
    from placing_bt.commands.evaluation.storage import COLUMNS, check_manifest

    assert COLUMNS[-1] == "sensor"
    config = CampaignConfig(tables=(1,), objects=("cuboid",), methods=("pca",), arm_poses=1,
                            sensor="ideal")
    assert {key.sensor for key in plan_trials(config, plan_cells(config))} == {"ideal"}
    path = tmp_path / "campaign.json"
    path.write_text(json.dumps(check_manifest(path, seed=0, weights={}, sensor="ideal")))
    with pytest.raises(CampaignError, match="sensor profile 'ideal', not 'realistic'"):
        check_manifest(path, seed=0, weights={}, sensor="realistic")
