"""Checks before any trial runs: objects, methods, poses, angles, and the weights in use."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Sequence
from pathlib import Path

from placing_bt.backends import DEFAULT_SENSOR_PROFILE
from placing_bt.commands.evaluation.protocol import CampaignConfig, CampaignError, Cell, format_deg


def preflight(config: CampaignConfig, cells: Sequence[Cell]) -> dict[str, dict[str, str]]:
    """Check everything a trial would reject, before any trial runs; the weights in use.

    Returns {method: {"path", "sha256"}} for the placenet-* methods, so that a resume can tell
    whether the model changed under it.
    """
    from placing_bt.estimation import METHODS
    from sim_world.objects import load_catalogue
    from sim_world.world import MAX_IN_HAND_DEG
    from sim_world.world_config import load_placing_poses

    catalogue = load_catalogue()
    for obj in sorted({cell.object for cell in cells}):
        try:
            catalogue.get_object(obj)
        except KeyError as error:
            raise CampaignError(str(error.args[0])) from None
    unknown = sorted({c.method for c in cells} - set(METHODS))
    if unknown:
        raise CampaignError(f"unknown method(s) {', '.join(unknown)}; known: "
                            f"{', '.join(METHODS)}")
    poses = len(load_placing_poses())
    if not 1 <= config.arm_poses <= poses:
        raise CampaignError(f"--arm-poses {config.arm_poses}: the world has {poses} placing "
                            f"poses (indices 0..{poses - 1}); give 1..{poses}")
    bad = [d for d in config.in_hand_deg if not abs(d) <= MAX_IN_HAND_DEG]
    if bad or not config.in_hand_deg:
        raise CampaignError(f"--in-hand-angles: need angles in -{MAX_IN_HAND_DEG:.0f}.."
                            f"{MAX_IN_HAND_DEG:.0f} deg (got {list(config.in_hand_deg)})")
    if len(set(map(format_deg, config.in_hand_deg))) != len(config.in_hand_deg):
        raise CampaignError(f"--in-hand-angles: repeated angle in {list(config.in_hand_deg)}")
    if config.trials_per_cell < 1:
        raise CampaignError("--trials-per-cell must be >= 1")
    from sim_world.physics_settings import physics_problem
    from sim_world.sensor_profiles import UnknownProfile, sensor_profile

    try:
        sensor_profile(config.sensor)
    except UnknownProfile as error:
        raise CampaignError(f"--sensor {config.sensor}: {error}") from None
    if physics_problem(config.physics) is not None:
        raise CampaignError(f"--physics {config.physics}: {physics_problem(config.physics)}")
    return _check_weights(sorted({c.method for c in cells if c.method.startswith("placenet-")}),
                          sensor=config.sensor)


def _check_weights(methods: Iterable[str], *, sensor: str = DEFAULT_SENSOR_PROFILE
                   ) -> dict[str, dict[str, str]]:
    """Load each placenet's default weights once here: a missing file stops the campaign."""
    from placing_bt.estimation import EstimatorError, default_weights, make_estimator

    weights: dict[str, dict[str, str]] = {}
    for method in methods:
        path = default_weights(method, sensor=sensor)
        if not path.is_file():
            raise CampaignError(
                f"method {method} needs its weights {path}, which do not exist yet (train them "
                f"with `placing-bt train`, or leave the method out with --methods)")
        try:
            make_estimator(method, weights=path)
        except EstimatorError as error:
            raise CampaignError(f"method {method}: {error}") from None
        weights[method] = {"path": str(path), "sha256": file_sha256(path)}
    return weights


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


