"""The Myrmex tactile pad model: 16x16 taxels at 5 mm pitch on a 6 mm foam pad.

Pure numpy; the world hands it pad poses, the object's pose and shape, and the pad's contact
forces from the simulator. Per pad and frame (docs/CONVENTIONS.md fixes the image layout):

1. Indentation: each taxel point on the pad's contact face is moved by the foam's shear
   displacement (tangential load / shear stiffness: the foam surface travels with the object)
   and its distance to the object is taken from the object's analytic signed distance (box,
   cylinder) or from rays (meshes). indentation = max(0, engagement - distance).
2. Pressure: the indentation field is scaled so that the pad sums to what the foam reports:
   the normal force plus a shear-to-normal crosstalk share of the tangential load. A resistive
   foam sensor reads shear too: when the table takes over the object's weight, the grasp's
   tangential load changes sign and grows to the slip limit, which shows on the pads as a spike
   (the paper's contact cue). Rigid indentation alone is blind to it (facts/prototype.md).
3. Foam crosstalk (3x3 blur), per-start bias, Gaussian noise, dead taxels, saturation at 1,
   12-bit inverted quantisation (raw 4095 = no force) and ``p = 1 - raw / 4095``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

ROWS = COLS = 16
PITCH = 0.005  # m
RAW_MAX = 4095


@dataclass(frozen=True)
class MyrmexConfig:
    """Every tactile parameter in one place, with plausible Myrmex defaults."""

    engagement: float = 0.0015  # m: how far from its surface the foam still feels an object
    saturation_force: float = 1.0  # N per taxel that reads 1.0
    shear_crosstalk: float = 0.6  # share of the tangential load read as pressure
    shear_stiffness: float = 4000.0  # N/m: lateral foam stiffness (shift = F_t / k)
    max_shear_shift: float = 0.004  # m: the foam tears loose beyond this (slip)
    edge_spread: float = 0.005  # m: how far a load on the pad's rim spreads through the foam
    blur_edge: float = 0.12  # crosstalk weight of each 4-neighbour
    blur_corner: float = 0.04  # crosstalk weight of each diagonal neighbour
    noise_sd: float = 0.01  # Gaussian noise on [0, 1] per taxel and frame
    bias_sd: float = 0.003  # per-taxel offset drawn once per start
    dead_taxels: tuple[tuple[int, int, int], ...] = ()  # (pad, row, col) that always read 0
    gain: tuple[float, float] = (1.0, 1.0)  # per-pad sensitivity


@dataclass(frozen=True)
class PadState:
    """One pad at one instant, everything in the world frame."""

    position: np.ndarray  # (3,) pad link origin (centre of the foam block)
    rotation: np.ndarray  # (3, 3) pad link orientation (= gripper axes)
    normal_force: float  # N, summed over the pad's contacts with the object
    tangential_force: np.ndarray  # (3,) N, net friction force the object exerts on the pad
    shear_load: float = 0.0  # N, sum of the contacts' friction force magnitudes (>= net)
    # (point (3,) world, normal force N) where something else (the table) presses the pad,
    # typically on its rim, outside the taxel grid
    edge_contacts: tuple[tuple[np.ndarray, float], ...] = ()


@dataclass
class TactileOutput:
    pressure: np.ndarray  # (2, 16, 16) float32 in [0, 1]
    raw: np.ndarray  # (2, 16, 16) uint16


def taxel_points(pad_thickness: float) -> np.ndarray:
    """(2, 256, 3) taxel positions in each pad link frame, on the face towards the object.

    Row r lies along +x (towards the fingertips). The left pad (index 0, at +y) faces -y and
    its columns run along +z; the right pad faces +y and is mirrored (columns along -z).
    """
    offsets = (np.arange(ROWS) - (ROWS - 1) / 2) * PITCH
    rows, cols = np.meshgrid(offsets, offsets, indexing="ij")
    face = pad_thickness / 2
    left = np.stack([rows.ravel(), np.full(rows.size, -face), cols.ravel()], axis=1)
    right = np.stack([rows.ravel(), np.full(rows.size, face), -cols.ravel()], axis=1)
    return np.stack([left, right])


DistanceFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(points (2 * 256, 3) world, each pad's inward normal (2, 3) world) -> distance to the
object (m, < 0 inside): the signed distance, or for meshes the distance along the normal."""


@dataclass
class MyrmexPads:
    """Both pads of the gripper: turns simulator state into tactile frames."""

    pad_thickness: float
    config: MyrmexConfig = field(default_factory=MyrmexConfig)
    seed: int = 0

    def __post_init__(self) -> None:
        self._points = taxel_points(self.pad_thickness)  # (2, 256, 3)
        # The crosstalk blur as one (256, 256) matrix: a matmul is 4x cheaper than 9 slices.
        self._blur_matrix = blur_matrix(self.config.blur_edge, self.config.blur_corner)
        self._inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])  # towards the object
        self.reset(self.seed)

    def reset(self, seed: int) -> None:
        """New start: new per-taxel bias, new noise stream."""
        self._rng = np.random.default_rng(seed)
        self._bias = self._rng.normal(0.0, self.config.bias_sd, size=(2, ROWS, COLS))
        self._dead = np.zeros((2, ROWS, COLS), dtype=bool)
        for pad, row, col in self.config.dead_taxels:
            self._dead[pad, row, col] = True

    def frame(self, pads: tuple[PadState, PadState], distance: DistanceFn) -> TactileOutput:
        force = self.pressure_field(pads, distance)
        return self.read_out(force)

    def pressure_field(self, pads: tuple[PadState, PadState],
                       distance: DistanceFn) -> np.ndarray:
        """Noise-free taxel forces (2, 16, 16) in N before the foam's blur."""
        cfg = self.config
        if all(pad.normal_force <= 0.0 and not pad.edge_contacts for pad in pads):
            return np.zeros((2, ROWS, COLS))  # nothing touches the pads: skip the geometry
        points, normals, shifts = [], [], []
        for index, pad in enumerate(pads):
            points.append(pad.position + self._points[index] @ pad.rotation.T)
            normals.append(pad.rotation @ self._inward[index])
            shift = pad.tangential_force / cfg.shear_stiffness
            norm = math.sqrt(float(shift @ shift))
            if norm > cfg.max_shear_shift:
                shift = shift * (cfg.max_shear_shift / norm)
            shifts.append(shift)
        # The foam surface (and the imprint on it) moves with the object by the shear shift, so
        # a taxel reads the undeformed field at its own position minus the shift.
        sample = np.concatenate([p - s for p, s in zip(points, shifts, strict=False)])
        gap = distance(sample, np.stack(normals)).reshape(2, ROWS * COLS)
        indentation = np.clip(cfg.engagement - gap, 0.0, None)
        forces = np.zeros((2, ROWS * COLS))
        for index, pad in enumerate(pads):
            total = indentation[index].sum()
            if total <= 0.0 or pad.normal_force <= 0.0:
                continue
            # Shear is felt locally: a twisting load whose friction forces cancel in the net
            # force still strains the foam, so the crosstalk uses the summed magnitudes.
            net = pad.tangential_force
            shear = max(pad.shear_load, math.sqrt(float(net @ net)))
            reported = pad.normal_force + cfg.shear_crosstalk * shear
            forces[index] = cfg.gain[index] * reported * indentation[index] / total
        for index, pad in enumerate(pads):
            if pad.edge_contacts:
                forces[index] += cfg.gain[index] * self._edge_load(points[index], pad)
        return forces.reshape(2, ROWS, COLS)

    def _edge_load(self, points: np.ndarray, pad: PadState) -> np.ndarray:
        """A table pressing the pad's rim compresses the foam there: the load reaches the
        nearest taxels, decaying with distance (the rim lies 7.5 mm outside the grid)."""
        load = np.zeros(len(points))
        for where, force in pad.edge_contacts:
            distance = np.sqrt(((points - where) ** 2).sum(axis=1))
            weights = np.exp(-distance / self.config.edge_spread)
            load += force * weights / max(weights.sum(), 1e-12)
        return load

    def read_out(self, force: np.ndarray) -> TactileOutput:
        """Foam blur, bias, noise, dead taxels, saturation and 12-bit quantisation."""
        cfg = self.config
        flat = force.reshape(2, ROWS * COLS) / cfg.saturation_force
        value = (flat @ self._blur_matrix.T).reshape(2, ROWS, COLS)
        value = value + self._bias + self._rng.normal(0.0, cfg.noise_sd, size=value.shape)
        value[self._dead] = 0.0
        raw = np.rint((1.0 - np.clip(value, 0.0, 1.0)) * RAW_MAX).astype(np.uint16)
        pressure = (1.0 - raw.astype(np.float32) / RAW_MAX).astype(np.float32)
        return TactileOutput(pressure=pressure, raw=raw)


def blur_matrix(edge: float, corner: float) -> np.ndarray:
    """(256, 256) matrix M with ``(M @ image.ravel())`` = ``_blur(image)`` for one pad."""
    columns = np.eye(ROWS * COLS).reshape(ROWS * COLS, ROWS, COLS)
    return _blur(columns, edge, corner).reshape(ROWS * COLS, ROWS * COLS).T


def _blur(image: np.ndarray, edge: float, corner: float) -> np.ndarray:
    """3x3 crosstalk kernel that keeps the total (zero padding loses what leaves the pad)."""
    centre = 1.0 - 4 * edge - 4 * corner
    padded = np.pad(image, ((0, 0), (1, 1), (1, 1)))
    out = centre * image
    out = out + edge * (padded[:, :-2, 1:-1] + padded[:, 2:, 1:-1]
                        + padded[:, 1:-1, :-2] + padded[:, 1:-1, 2:])
    out = out + corner * (padded[:, :-2, :-2] + padded[:, :-2, 2:]
                          + padded[:, 2:, :-2] + padded[:, 2:, 2:])
    return out
