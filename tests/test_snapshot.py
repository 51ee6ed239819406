"""`python -m sim_world.snapshot`: the contract used to check the simulated world."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sim_world.snapshot import main


def test_snapshot_writes_a_settled_grasp(tmp_path: Path) -> None:
    out = tmp_path / "grasp.npz"
    assert main(["--object", "cylinder", "--in-hand-deg", "20", "--arm-pose", "1",
                 "--seed", "3", "--out", str(out)]) == 0
    data = np.load(out, allow_pickle=False)
    assert data["tactile"].shape == (2, 16, 16) and data["tactile"].dtype == np.float32
    assert data["raw"].dtype == np.uint16 and data["wrench"].shape == (6,)
    assert data["tactile"].min() >= 0.0 and data["tactile"].max() <= 1.0
    R = data["R_gripper_placing"]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-6)
    theta = np.radians(20.0)
    np.testing.assert_allclose(R[:, 2], [-np.cos(theta), 0.0, np.sin(theta)], atol=0.02)
    np.testing.assert_allclose(data["placing_normal_world"], data["R_world_gripper"] @ R[:, 2],
                               atol=1e-6)
    meta = json.loads(str(data["meta"]))
    assert meta["object"] == "cylinder" and meta["seed"] == 3 and "fliplr" in meta[
        "image_convention"]
    assert meta["sensor"] == "realistic"


def test_snapshot_takes_the_sensor_profile(tmp_path: Path) -> None:
    """The ideal pads are rigid and noiseless: another image of the same grasp."""
    images = {}
    for profile in ("realistic", "ideal"):
        out = tmp_path / f"{profile}.npz"
        assert main(["--object", "cuboid", "--in-hand-deg", "15", "--seed", "2",
                     "--sensor", profile, "--out", str(out)]) == 0
        data = np.load(out, allow_pickle=False)
        assert json.loads(str(data["meta"]))["sensor"] == profile
        images[profile] = data["tactile"]
    assert not np.allclose(images["realistic"], images["ideal"], atol=1e-3)


@pytest.mark.parametrize("args,message", [
    (["--object", "teapot"], "unknown object 'teapot'"),
    (["--object", "cuboid", "--in-hand-deg", "95"], "outside"),
    (["--object", "cuboid", "--arm-pose", "17"], "out of range"),
    (["--object", "cuboid", "--sensor", "fancy"], "'fancy' is not a sensor profile; allowed: "
                                                  "realistic, ideal"),
])
def test_bad_requests_exit_non_zero_with_one_line(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str],
                                                  args: list[str], message: str) -> None:
    assert main([*args, "--out", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
