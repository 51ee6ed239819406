"""Shared fixtures: the real PyBullet world (no mocks), one per test module."""

from __future__ import annotations

import numpy as np
import pytest

from sim_world.world import SimWorld


@pytest.fixture(scope="module")
def world() -> SimWorld:
    sim = SimWorld(seed=0)
    yield sim
    sim.close()


def principal_angle(image: np.ndarray) -> float:
    """Angle (rad, from the row axis towards +column) of an image's force-weighted main axis."""
    rows, cols = np.indices(image.shape)
    weights = np.clip(image, 0.0, None)
    total = weights.sum()
    r0, c0 = (weights * rows).sum() / total, (weights * cols).sum() / total
    cov = np.cov(np.stack([rows.ravel() - r0, cols.ravel() - c0]), aweights=weights.ravel())
    values, vectors = np.linalg.eigh(cov)
    main = vectors[:, np.argmax(values)]
    return float(np.arctan2(main[1], main[0]))


def wrap_half_turn(angle: float) -> float:
    """Line angles are defined modulo pi: wrap into (-pi/2, pi/2]."""
    return float((angle + np.pi / 2) % np.pi - np.pi / 2)
