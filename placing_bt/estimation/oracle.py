"""The oracle estimator: the robot's motion capture (the paper's OptiTrack), optionally noisy.

It reads ``Robot.mocap_R_gripper_placing()`` instead of the tactile pads, so it gives the
upper bound every tactile estimator is compared against. Noise tilts the placing normal by a
Gaussian angle (``noise_deg`` standard deviation) about a random axis, seeded.
"""

from __future__ import annotations

import numpy as np

from placing_bt.estimation.interface import Estimate
from placing_bt.estimation.rotations import axis_angle_to_matrix
from placing_bt.robot import Robot


class OracleEstimator:
    name = "oracle"

    def __init__(self, *, robot: Robot, noise_deg: float = 0.0, seed: int = 0) -> None:
        self.robot = robot
        self.noise_deg = noise_deg
        self._rng = np.random.default_rng(seed)

    def estimate(self, tactile: np.ndarray, wrench: np.ndarray,
                 R_world_gripper: np.ndarray) -> Estimate:
        truth = self.robot.mocap_R_gripper_placing()
        if truth is None:
            return Estimate.invalid("the robot has no motion capture (mocap) for the oracle")
        if not np.all(np.isfinite(truth)):
            return Estimate.invalid("motion capture lost the object (non-finite pose)")
        if self.noise_deg <= 0:
            return Estimate.ok(truth)
        axis = self._rng.normal(size=3)
        angle = np.radians(self._rng.normal(0.0, self.noise_deg))
        return Estimate.ok(axis_angle_to_matrix(axis / np.linalg.norm(axis), angle) @ truth)
