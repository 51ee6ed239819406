"""What a simulated world is built from: the table, the world's settings (time step, sensor
profile, physics settings, grip force, actuator limits) and the named placing poses."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from placing_bt.scene import TableBox
from sim_world.myrmex import MyrmexConfig
from sim_world.physics_settings import DEFAULT_PHYSICS
from sim_world.sensor_profiles import DEFAULT_PROFILE

POSES_FILE = Path(__file__).with_name("placing_poses.toml")
TABLE_HEIGHT = 0.72


@dataclass(frozen=True)
class TableConfig:
    """A table top (a fixed box); x/y ranges keep every grasp point >= 15 cm from an edge."""

    height: float = TABLE_HEIGHT
    x_range: tuple[float, float] = (0.30, 1.00)
    y_range: tuple[float, float] = (-0.55, 0.45)
    thickness: float = 0.04
    present: bool = True

    def box(self) -> TableBox:
        """The table top as built: its top face at ``height``."""
        return TableBox(
            centre=((self.x_range[0] + self.x_range[1]) / 2,
                    (self.y_range[0] + self.y_range[1]) / 2, self.height - self.thickness / 2),
            half_size=((self.x_range[1] - self.x_range[0]) / 2,
                       (self.y_range[1] - self.y_range[0]) / 2, self.thickness / 2))


@dataclass(frozen=True)
class WorldConfig:
    dt: float = 1.0 / 200.0
    sample_period: float = 0.01  # pads and F/T at 100 Hz
    # Named physics settings (sim_world/physics_settings.py): the body Bullet simulates and
    # its solver; "reference" is what every published table used.
    physics: str = DEFAULT_PHYSICS
    grip_force: float = 20.0  # N per finger
    table: TableConfig = field(default_factory=TableConfig)
    sensor: str = DEFAULT_PROFILE  # sensor-and-grasp profile (sim_world/sensor_profiles.py)
    myrmex: MyrmexConfig | None = None  # None: the profile's pads; set: these pads instead
    wrench_noise_sd: float = 0.0  # N (torques get a tenth of it, in N·m)
    arm_max_force: float = 150.0
    torso_max_velocity: float = 0.07
    finger_max_velocity: float = 0.1



def load_placing_poses(path: Path = POSES_FILE) -> dict[str, np.ndarray]:
    """Named placing configurations (torso + 7 arm joints), from ``placing_poses.toml``."""
    data = tomllib.loads(path.read_text())
    return {entry["name"]: np.asarray(entry["q"], dtype=float) for entry in data["pose"]}
