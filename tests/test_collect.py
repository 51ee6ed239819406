"""Data collection: real settled grasps, labels that match the handover, seed-stable output."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from placing_bt.commands.cli import main
from placing_bt.commands.collect import CollectionPlan, collect
from placing_bt.estimation.dataset import read_dataset


def test_collection_is_the_same_for_a_seed_whatever_the_workers() -> None:
    plan = CollectionPlan(objects=("cylinder", "cuboid"), samples_per_object=2, seed=11)
    one = collect(plan, workers=1, progress=False)
    two = collect(plan, workers=2, progress=False)
    for key in one:
        np.testing.assert_array_equal(one[key], two[key])


def test_collected_labels_match_the_in_hand_angle(tmp_path: Path) -> None:
    out = tmp_path / "data"
    assert main(["collect", "--objects", "cylinder,cuboid", "--samples-per-object", "3",
                 "--seed", "4", "--out", str(out)]) == 0
    data = read_dataset(out)
    assert len(data) == 6 and data.objects == ["cuboid", "cylinder"]
    theta = np.radians(data["in_hand_deg"])
    expected = np.stack([-np.cos(theta), np.zeros_like(theta), np.sin(theta)], axis=1)
    # The label is measured after settling: it may differ from the requested angle a little.
    assert np.abs(data["R_gripper_placing"][:, :, 2] - expected).max() < 0.05
    assert np.all(np.abs(data["in_hand_deg"]) <= 60.0)
    assert data["tactile"].max(axis=(1, 2, 3)).min() > 0.1, "every sample is a real grasp"
    weight = np.linalg.norm(data["wrench"][:, :3], axis=1)
    assert np.all((weight > 1.5) & (weight < 3.0)), "the F/T carries the 0.2-0.25 kg objects"


def test_unknown_object_is_refused(tmp_path: Path, capsys) -> None:
    assert main(["collect", "--objects", "cylnder", "--out", str(tmp_path / "x")]) == 2
    assert "did you mean 'cylinder'" in capsys.readouterr().err
