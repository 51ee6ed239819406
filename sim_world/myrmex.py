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
   (the paper's contact cue). Rigid indentation alone is blind to it (docs/SIMULATION.md).
3. Foam crosstalk (3x3 blur), per-start bias, Gaussian noise, dead taxels, saturation at 1,
   12-bit inverted quantisation (raw 4095 = no force) and ``p = 1 - raw / 4095``.

That is the ``ideal`` profile (``contact_model="rigid"``). The ``realistic`` profile
(sim_world/sensor_profiles.py, docs/SENSOR_MODEL.md) switches on, per mechanism:

- ``contact_model="winkler"``: the foam is a thin layer on a rigid backing, each taxel's
  pressure follows its own compression, ``p = (E / h) * c``; the rigid penetration ``delta``
  is solved so that the pad's total equals the simulator's contact force, and the pad face is
  misaligned per grasp (toe and roll angles), so compression varies over the pad;
- a signed shear-normal coupling along the pad's long axis (the hanging load compresses,
  a reversed traction as the table pushes the object up unloads);
- a hyperbolic (voltage-divider) read-out ``f / (f + f0)``, a per-taxel gain spread, hot and
  dead border taxels, and logarithmic foam creep since the pad was loaded.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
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
    # --- realistic mechanisms (defaults: off, i.e. the ideal model) ---
    contact_model: str = "rigid"  # "rigid" (engagement band) or "winkler" (thin foam layer)
    foam_modulus: float = 2.0e5  # Pa, Young's modulus of the sensing foam (winkler)
    foam_thickness: float = 0.003  # m, thickness of the compressible layer (winkler)
    toe_mean: float = 0.0  # rad, systematic tilt of the pad face about its across axis
    toe_sd: float = 0.0  # rad, per-grasp, per-pad spread of that tilt
    roll_sd: float = 0.0  # rad, per-grasp, per-pad tilt about the pad's long axis
    axial_shear_coupling: float = 0.0  # N read per N of traction along the pad's long axis
    response_force: float = 0.0  # N, f0 of the read-out f / (f + f0); 0 = linear
    gain_sd: float = 0.0  # per-taxel log-normal sensitivity spread (fixed per device)
    hot_border: int = 0  # hot rim taxels per pad (fixed per device)
    hot_level: tuple[float, float] = (0.1, 0.3)  # what a hot taxel reads while the pad is loaded
    dead_border: int = 0  # dead rim taxels per pad (fixed per device)
    creep: float = 0.0  # beta of the creep factor 1 + beta * ln(1 + t / tau)
    creep_tau: float = 0.1  # s
    device_seed: int = 12  # the physical pads: gains, hot and dead taxels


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


@dataclass(frozen=True)
class FrameDraws:
    """What one frame takes from the pads' state at its instant (``MyrmexPads.draw``): the
    noise (2, 16, 16) on [0, 1], and with the realistic read-out each pad's creep factor (2,)
    and loaded flag (2,)."""

    noise: np.ndarray
    creep: np.ndarray | None = None
    loaded: np.ndarray | None = None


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
        # The crosstalk blur's zero-padded image, kept between frames (its border stays 0).
        self._blur_padded = np.zeros((2, ROWS + 2, COLS + 2))
        self._inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])  # towards the object
        self.reset(self.seed)

    def reset(self, seed: int) -> None:
        """New start (a new grasp): new per-taxel bias, pad misalignment, noise stream."""
        cfg = self.config
        self._rng = np.random.default_rng(seed)
        self._bias = self._rng.normal(0.0, cfg.bias_sd, size=(2, ROWS, COLS))
        self._dead = np.zeros((2, ROWS, COLS), dtype=bool)
        for pad, row, col in cfg.dead_taxels:
            self._dead[pad, row, col] = True
        self._device()
        # The pad face's misalignment for this grasp, as a gap offset per taxel (small angles:
        # a face tilted by toe about the across axis is nearer by toe * x at row offset x).
        toe = cfg.toe_mean + self._rng.normal(0.0, cfg.toe_sd, size=2) if cfg.toe_sd or \
            cfg.toe_mean else np.zeros(2)
        roll = self._rng.normal(0.0, cfg.roll_sd, size=2) if cfg.roll_sd else np.zeros(2)
        offsets = (np.arange(ROWS) - (ROWS - 1) / 2) * PITCH
        rows, cols = np.meshgrid(offsets, offsets, indexing="ij")
        self._face_gap = np.stack([-toe[i] * rows.ravel() - roll[i] * cols.ravel()
                                   for i in range(2)])
        self.misalignment = (toe.copy(), roll.copy())
        self._loaded_since: list[float | None] = [None, None]

    def _device(self) -> None:
        """The physical pads' fixed defects: per-taxel gain, hot and dead rim taxels."""
        cfg = self.config
        device = np.random.default_rng(cfg.device_seed)
        self._gain_map = np.exp(device.normal(0.0, cfg.gain_sd, size=(2, ROWS, COLS))) \
            if cfg.gain_sd else np.ones((2, ROWS, COLS))
        rim = [(r, c) for r in range(ROWS) for c in range(COLS)
               if r in (0, ROWS - 1) or c in (0, COLS - 1)]
        self._hot = np.zeros((2, ROWS, COLS))
        for pad in range(2):
            chosen = device.permutation(len(rim))[:cfg.hot_border + cfg.dead_border]
            for n, index in enumerate(chosen):
                r, c = rim[index]
                if n < cfg.hot_border:
                    self._hot[pad, r, c] = device.uniform(*cfg.hot_level)
                else:
                    self._dead[pad, r, c] = True

    def frame(self, pads: tuple[PadState, PadState], distance: DistanceFn,
              stamp: float = 0.0) -> TactileOutput:
        """The frame of ``pads`` at ``stamp``: ``render(pads, distance, draw(loads, stamp))``
        with the pads' normal forces as ``loads``."""
        return self.render(pads, distance, self.draw(_loads(pads), stamp))

    def draw(self, loads: Sequence[float], stamp: float) -> FrameDraws:
        """What the frame at ``stamp`` takes from the pads' state, in frame order: its noise
        (the next draw of the noise stream) and, for the realistic read-out, the creep clocks
        (``loads``: each pad's normal force from the object, N).

        Every frame must be drawn, in order, whether or not it is rendered: then a rendered
        frame is the same whichever of the others were rendered (``SimWorld`` renders a
        frame only when it is read)."""
        noise = self._noise()
        if self.config.contact_model == "rigid":
            return FrameDraws(noise=noise)
        factors, loaded = self._creep(loads, stamp)
        return FrameDraws(noise=noise, creep=factors, loaded=loaded)

    def _noise(self) -> np.ndarray:
        """The next frame's noise (2, 16, 16): standard_normal * sd draws exactly what
        normal(0, sd) draws, at less cost."""
        noise = self._rng.standard_normal((2, ROWS, COLS))
        noise *= self.config.noise_sd
        return noise

    def render(self, pads: tuple[PadState, PadState], distance: DistanceFn,
               draws: FrameDraws) -> TactileOutput:
        """The frame of ``pads`` with ``draws`` (``draw``'s for the same instant)."""
        return self.read_out(self.pressure_field(pads, distance), draws=draws)

    def pressure_field(self, pads: tuple[PadState, PadState],
                       distance: DistanceFn) -> np.ndarray:
        """Noise-free taxel forces (2, 16, 16) in N before the foam's blur."""
        cfg = self.config
        if all(pad.normal_force <= 0.0 and not pad.edge_contacts for pad in pads):
            return np.zeros((2, ROWS, COLS))  # nothing touches the pads: skip the geometry
        rotations = np.array([pad.rotation for pad in pads])  # (2, 3, 3)
        positions = np.array([pad.position for pad in pads])
        # Both pads' taxels in the world at once: points @ R.T per pad, as one batched product.
        points = np.matmul(self._points, rotations.transpose(0, 2, 1))
        points += positions[:, None, :]
        normals = rotations[:, :, 1] * self._inward[:, 1:2]  # R @ (0, -+1, 0): -+ R's y column
        shifts = np.array([pad.tangential_force for pad in pads]) / cfg.shear_stiffness
        for index in range(2):
            norm = math.sqrt(float(shifts[index] @ shifts[index]))
            if norm > cfg.max_shear_shift:
                shifts[index] *= cfg.max_shear_shift / norm
        # The foam surface (and the imprint on it) moves with the object by the shear shift, so
        # a taxel reads the undeformed field at its own position minus the shift.
        sample = (points - shifts[:, None, :]).reshape(2 * ROWS * COLS, 3)
        gap = distance(sample, normals).reshape(2, ROWS * COLS)
        if cfg.contact_model == "winkler":
            forces = self._winkler_forces(pads, gap + self._face_gap)
        else:
            forces = self._rigid_forces(pads, gap)
        for index, pad in enumerate(pads):
            if pad.edge_contacts:
                forces[index] += cfg.gain[index] * self._edge_load(points[index], pad)
        return forces.reshape(2, ROWS, COLS)

    def _winkler_forces(self, pads: tuple[PadState, PadState], gap: np.ndarray) -> np.ndarray:
        """Thin-layer (Winkler) foam: taxel force = k * A * max(0, delta - gap), k = E / h,
        with the penetration ``delta`` solved so that the pad's total is what it reports."""
        cfg = self.config
        stiffness = cfg.foam_modulus / cfg.foam_thickness * PITCH * PITCH  # N/m per taxel
        volume = np.zeros(2)
        for index, pad in enumerate(pads):
            # Traction along the pad's long axis (+x: towards the fingertips, the way a hanging
            # object pulls) adds to the compression; reversed (the table pushes up) it unloads.
            axial = float(pad.tangential_force @ pad.rotation[:, 0])
            reported = pad.normal_force + cfg.axial_shear_coupling * axial
            if reported > 0.0 and pad.normal_force > 0.0:
                volume[index] = cfg.gain[index] * reported / stiffness
        return stiffness * winkler_compression(gap, volume)

    def _rigid_forces(self, pads: tuple[PadState, PadState], gap: np.ndarray) -> np.ndarray:
        cfg = self.config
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
        return forces

    def _edge_load(self, points: np.ndarray, pad: PadState) -> np.ndarray:
        """A table pressing the pad's rim compresses the foam there: the load reaches the
        nearest taxels, decaying with distance (the rim lies 7.5 mm outside the grid)."""
        load = np.zeros(len(points))
        for where, force in pad.edge_contacts:
            distance = np.sqrt(((points - where) ** 2).sum(axis=1))
            weights = np.exp(-distance / self.config.edge_spread)
            load += force * weights / max(weights.sum(), 1e-12)
        return load

    def read_out(self, force: np.ndarray, *, pads: tuple[PadState, PadState] | None = None,
                 stamp: float = 0.0, draws: FrameDraws | None = None) -> TactileOutput:
        """Foam blur, (realistic: read-out curve, gains, creep, hot rim taxels), bias, noise,
        dead taxels, saturation and 12-bit quantisation. ``draws``: the frame's ``draw``;
        without it, drawn here from ``pads`` (None: no realistic response) and ``stamp``."""
        cfg = self.config
        if draws is None:
            draws = (self.draw(_loads(pads), stamp) if pads is not None
                     else FrameDraws(noise=self._noise()))
        value = blur_into(self._blur_padded, force.reshape(2, ROWS, COLS) / cfg.saturation_force,
                          edge=cfg.blur_edge, corner=cfg.blur_corner)
        if draws.creep is not None:
            value = self._realistic_response(value, draws)
        value = value + self._bias
        value += draws.noise
        value[self._dead] = 0.0
        np.maximum(value, 0.0, out=value)  # saturate to [0, 1]; cheaper than np.clip
        np.minimum(value, 1.0, out=value)
        raw = np.rint((1.0 - value) * RAW_MAX).astype(np.uint16)
        pressure = 1.0 - raw.astype(np.float32) / np.float32(RAW_MAX)
        return TactileOutput(pressure=pressure, raw=raw)

    def _creep(self, loads: Sequence[float],
               stamp: float) -> tuple[np.ndarray, np.ndarray]:
        """Each pad's creep factor since it was loaded (1 when unloaded) and whether it is
        loaded, at ``stamp`` (``loads``: each pad's normal force, N); advances the loading
        clocks."""
        cfg = self.config
        factors, loaded = np.ones(2), np.zeros(2)
        for index, load in enumerate(loads):
            if not load > LOADED_FORCE:
                self._loaded_since[index] = None
                continue
            if self._loaded_since[index] is None:
                self._loaded_since[index] = stamp
            loaded[index] = 1.0
            if cfg.creep:
                held = stamp - self._loaded_since[index]
                factors[index] = 1.0 + cfg.creep * math.log1p(held / cfg.creep_tau)
        return factors, loaded

    def _realistic_response(self, force: np.ndarray, draws: FrameDraws) -> np.ndarray:
        """Voltage-divider read-out f / (f + f0), per-taxel gain, creep since loading, and
        rim taxels that read high while the squeezed foam touches the pad's edge."""
        cfg = self.config
        value = force / (force + cfg.response_force) if cfg.response_force > 0 else force
        value = value * self._gain_map
        # Per pad: times its creep factor (1 when unloaded), plus its hot rim while loaded.
        value *= draws.creep[:, None, None]
        value += self._hot * draws.loaded[:, None, None]
        return value


LOADED_FORCE = 0.5  # N: a pad squeezed at least this hard counts as loaded (creep, rim)


def _loads(pads: tuple[PadState, PadState]) -> tuple[float, float]:
    return pads[0].normal_force, pads[1].normal_force


NO_OBJECT_GAP = 1.0  # m: a taxel with nothing in front of it (an infinite gap)


def winkler_compression(gap: np.ndarray, volume: np.ndarray | float) -> np.ndarray:
    """Compressions ``max(0, delta - gap)`` whose sum is ``volume`` (m), per row of ``gap``
    (one row per pad, or a single pad): the rigid face's penetration ``delta`` into a Winkler
    layer, solved exactly (sorted water filling). A zero volume compresses nothing."""
    gaps = np.minimum(gap, NO_OBJECT_GAP)
    if gaps.ndim == 1:
        gaps = gaps[None, :]
    volumes = np.empty(gaps.shape[0])
    volumes[:] = volume  # a scalar or one volume per row
    ordered = np.sort(gaps, axis=1)
    sums = np.cumsum(ordered, axis=1)
    sums += volumes[:, None]
    deltas = sums / _counts(gaps.shape[1])
    # The compressed taxels are a prefix of the sorted gaps: the m whose delta exceeds gap m.
    last = (deltas > ordered).sum(axis=1) - 1
    delta = deltas[np.arange(gaps.shape[0]), last]
    delta[~(volumes > 0.0)] = -np.inf  # no (or no valid) volume: nothing compressed
    # np.maximum, not np.clip: the same values at a third of the cost on 512 taxels.
    return np.maximum(delta[:, None] - gaps, 0.0).reshape(np.shape(gap))


@functools.cache
def _counts(n: int) -> np.ndarray:
    """1, 2, ..., n: the number of taxels in each sorted prefix (shared: read-only)."""
    counts = np.arange(1, n + 1, dtype=float)
    counts.setflags(write=False)
    return counts


def blur_matrix(edge: float, corner: float) -> np.ndarray:
    """(256, 256) matrix M with ``(M @ image.ravel())`` = ``_blur(image)`` for one pad."""
    columns = np.eye(ROWS * COLS).reshape(ROWS * COLS, ROWS, COLS)
    return _blur(columns, edge, corner).reshape(ROWS * COLS, ROWS * COLS).T


def blur_into(padded: np.ndarray, image: np.ndarray, *, edge: float,
              corner: float) -> np.ndarray:
    """``_blur(image)`` through ``padded``, a zero-bordered (n, ROWS + 2, COLS + 2) buffer
    reused between frames: the 3x3 stencil as a few whole-image sums, about three times
    cheaper than the dense (256, 256) ``blur_matrix`` product (which equals it to rounding,
    ~1e-16) and than ``_blur``'s padding copies."""
    padded[:, 1:-1, 1:-1] = image
    across = padded[:, :, :-2] + padded[:, :, 2:]  # each taxel's left + right neighbour
    edges = padded[:, :-2, 1:-1] + padded[:, 2:, 1:-1]
    edges += across[:, 1:-1]
    corners = across[:, :-2] + across[:, 2:]
    out = (1.0 - 4 * edge - 4 * corner) * image
    edges *= edge
    corners *= corner
    out += edges
    out += corners
    return out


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
