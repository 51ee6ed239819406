"""Search placing arm configurations with a large reorientation range; write placing_poses.toml.

A placing pose holds the grasp frame at z = 0.86 m (torso 0.30 m) with the approach axis
straight down (x_G = -z_W) and the pad normal horizontal at some yaw. Before the descent the
executive rotates the grasp frame about its own pad normal y_G by the estimated in-hand angle
while keeping the grasp point (placing_bt.kinematics.ReorientationIK). A good pose admits that
correction over a wide range in both directions; the prototype's poses A (-40..+30 deg) and
F (+-30 deg) do not, B (+-60 deg) does.

Search:
1. For every pad-normal yaw (15 deg grid) and grasp point (5 cm grid over x 0.45..0.65,
   y -0.25..0.15), single-seed IK from random arm configurations finds the redundant solutions
   (elbow / wrist branches); near-duplicates and solutions near joint limits are dropped.
2. Each solution is screened with a +-45 deg correction; the survivors are measured at 5 deg
   steps outwards until the first failure (strict IK: rotation < 1e-3 rad, grasp point < 5 mm,
   grasp frame 3 cm below the wrist, joints 0.05 rad inside their limits). Beyond ~80 deg the
   below-wrist margin itself ends the range (the wrist is ~0.22 m above the grasp point).
3. Per yaw the best candidate is kept (the smaller side of its range >= --min-range, then the
   larger total range, then a grasp point near the workspace centre) whose arm PyBullet (source
   URDF collision meshes) shows clear of the robot's body at the pose and along its range. The
   largest set of these yaws pairwise >= 30 deg apart that contains prototype B is chosen.
4. The ranges are re-measured with the final set as the IK's named seeds, as the executive
   will use them.

Run (about 2 min on one core):
    PYTHONPATH=. python tools/find_placing_poses.py [--out sim_world/placing_poses.toml]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from types import ModuleType

import numpy as np

from placing_bt.kinematics import IKOptions, ReorientationIK
from sim_world.tiago import robot_urdf, source_urdf

TORSO = 0.30  # m
GRASP_Z = 0.86  # m
X_RANGE = (0.45, 0.65)
Y_RANGE = (-0.25, 0.15)
# Grasp points near here are preferred: well inside the table (its edge is at x 0.45 m, and
# objects that topple must not fall off) and in the middle of the reachable y band.
PREFERRED_XY = (0.55, -0.05)
YAW_STEP_DEG = 15
XY_STEP = 0.05  # m
STEP_DEG = 5
MAX_DEG = 90
SCREEN_DEG = 45
POSE_LIMIT_MARGIN = 0.15  # rad: a placing pose itself keeps this far from every arm limit
DUPLICATE_DISTANCE = 0.15  # rad: solutions closer than this in joint space are the same pose
MIN_YAW_SEPARATION_DEG = 30
BODY_CLEARANCE = 0.03  # m between the arm and the robot's body (convex hulls: conservative)
CLEARANCE_STEP_DEG = 15
MAX_CLEARANCE_TRIALS = 20  # candidates per yaw checked in PyBullet, best score first

PROTOTYPE_B = np.array([0.30, 2.407, 0.774, 1.183, 1.917, -0.707, 1.056, -0.728])
CONFIG_JOINTS = ("torso_lift_joint", *(f"arm_{i}_joint" for i in range(1, 8)))
ARM_LINKS = ("arm_3_link", "arm_4_link", "arm_5_link", "arm_6_link", "arm_tool_link",
             "wrist_ft_link", "wrist_ft_tool_link")
BODY_LINKS = ("base_link", "torso_fixed_link", "torso_fixed_column_link", "torso_lift_link",
              "head_1_link", "head_2_link", "base_antenna_left_link", "base_antenna_right_link")


@dataclass(frozen=True)
class Candidate:
    q: np.ndarray
    yaw_deg: float  # of the pad normal y_G in the world xy plane, from +x
    grasp: np.ndarray
    correction_range: tuple[int, int] = (0, 0)

    @property
    def score(self) -> tuple[float, float, float]:
        low, high = self.correction_range
        offset = np.hypot(self.grasp[0] - PREFERRED_XY[0], self.grasp[1] - PREFERRED_XY[1])
        return (min(-low, high), high - low, -float(offset))


def Ry(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def placing_rotation(yaw: float) -> np.ndarray:
    """Gripper rotation with the approach straight down and the pad normal at ``yaw``."""
    x_axis = np.array([0.0, 0.0, -1.0])
    y_axis = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    return np.column_stack([x_axis, y_axis, np.cross(x_axis, y_axis)])


def yaw_of(R: np.ndarray) -> float:
    return float(np.degrees(np.arctan2(R[1, 1], R[0, 1])))


def yaw_gap(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


# --- correction range -------------------------------------------------------------------------
def correct(ik: ReorientationIK, q: np.ndarray, angle_deg: float) -> np.ndarray | None:
    """Strict IK solution rotating pose ``q`` by ``angle_deg`` about its pad normal, or None."""
    p, R, _ = ik.forward(q)
    result = ik.solve(q, R @ Ry(np.radians(angle_deg)), p)
    return result.q if result.success and not result.fallback_used else None


def correction_range(ik: ReorientationIK, q: np.ndarray) -> tuple[int, int]:
    """Contiguous strict correction range (deg) at STEP_DEG steps, capped at +-MAX_DEG."""
    bounds = []
    for sign in (-1, 1):
        reached = 0
        for angle in range(STEP_DEG, MAX_DEG + 1, STEP_DEG):
            if correct(ik, q, sign * angle) is None:
                break
            reached = angle
        bounds.append(sign * reached)
    return bounds[0], bounds[1]


# --- step 1 and 2: candidates -----------------------------------------------------------------
def far_from_limits(ik: ReorientationIK, q: np.ndarray) -> bool:
    # ik.lower/upper already exclude the IK's own margin; add the rest of the pose margin.
    extra = POSE_LIMIT_MARGIN - ik.options.limit_margin
    return bool(np.all(q[1:] >= ik.lower[1:] + extra) and np.all(q[1:] <= ik.upper[1:] - extra))


def distinct(qs: Iterable[np.ndarray]) -> list[np.ndarray]:
    kept: list[np.ndarray] = []
    for q in qs:
        if all(np.linalg.norm(q[1:] - k[1:]) > DUPLICATE_DISTANCE for k in kept):
            kept.append(q)
    return kept


def pose_solutions(single: ReorientationIK, R: np.ndarray, p: np.ndarray,
                   starts: np.ndarray) -> list[np.ndarray]:
    """Strict single-seed IK solutions for (R, p), one attempt per start configuration."""
    found = []
    for start in starts:
        result = single.solve(start, R, p)
        if result.success and not result.fallback_used and far_from_limits(single, result.q):
            found.append(result.q)
    return distinct(found)


def random_starts(ik: ReorientationIK, rng: np.random.Generator, count: int) -> np.ndarray:
    starts = rng.uniform(ik.lower, ik.upper, size=(count, len(CONFIG_JOINTS)))
    starts[:, 0] = TORSO
    return starts


def search(urdf: Path, *, n_starts: int, rng_seed: int) -> list[Candidate]:
    """All candidates that pass the +-SCREEN_DEG screen, with measured ranges."""
    single = ReorientationIK(urdf=urdf, seeds={},
                             options=IKOptions(n_seeds=1, fallback=False, max_iterations=40))
    measurer = ReorientationIK(urdf=urdf, seeds={}, options=IKOptions(fallback=False))
    rng = np.random.default_rng(rng_seed)
    xs = np.round(np.arange(X_RANGE[0], X_RANGE[1] + 1e-9, XY_STEP), 3)
    ys = np.round(np.arange(Y_RANGE[0], Y_RANGE[1] + 1e-9, XY_STEP), 3)
    candidates = []
    for yaw_deg in range(-180, 180, YAW_STEP_DEG):
        R = placing_rotation(np.radians(yaw_deg))
        found = [Candidate(q=q, yaw_deg=float(yaw_deg), grasp=np.array([x, y, GRASP_Z]))
                 for x in xs for y in ys
                 for q in pose_solutions(single, R, np.array([x, y, GRASP_Z]),
                                         random_starts(single, rng, n_starts))]
        passed = [c for c in found if correct(measurer, c.q, SCREEN_DEG) is not None
                  and correct(measurer, c.q, -SCREEN_DEG) is not None]
        measured = [replace(c, correction_range=correction_range(measurer, c.q)) for c in passed]
        candidates += measured
        best = max(measured, key=lambda c: c.score, default=None)
        summary = f"best {best.correction_range} at {best.grasp[:2]}" if best else "-"
        print(f"yaw {yaw_deg:5d}: {len(found):3d} solutions, {len(passed):3d} pass "
              f"+-{SCREEN_DEG}, {summary}", flush=True)
    return candidates


# --- step 3: selection with the PyBullet body-clearance check -----------------------------------
class BodyClearance:
    """Distance between the arm and the robot's body in PyBullet (source URDF meshes)."""

    def __init__(self, pb: ModuleType) -> None:
        self._pb = pb
        self._client = pb.connect(pb.DIRECT)
        self._body = pb.loadURDF(str(source_urdf()), useFixedBase=True,
                                 physicsClientId=self._client)
        self._joints, self._links = {}, {}
        for index in range(pb.getNumJoints(self._body, physicsClientId=self._client)):
            info = pb.getJointInfo(self._body, index, physicsClientId=self._client)
            self._joints[info[1].decode()] = index
            self._links[info[12].decode()] = index

    def close(self) -> None:
        self._pb.disconnect(self._client)

    def __call__(self, q: np.ndarray) -> float:
        pb, client = self._pb, self._client
        for name, value in zip(CONFIG_JOINTS, q, strict=True):
            pb.resetJointState(self._body, self._joints[name], float(value),
                               physicsClientId=client)
        distances = [1.0]
        for arm in ARM_LINKS:
            for other in BODY_LINKS:
                points = pb.getClosestPoints(self._body, self._body, 0.2,
                                             linkIndexA=self._links[arm],
                                             linkIndexB=self._links[other],
                                             physicsClientId=client)
                distances += [point[8] for point in points]
        return float(min(distances))


def range_clearance(clearance: BodyClearance, ik: ReorientationIK, c: Candidate) -> float:
    """Smallest arm-body distance at the pose and at its corrections (15 deg steps + ends)."""
    low, high = c.correction_range
    angles = sorted(set(range(low, high + 1, CLEARANCE_STEP_DEG)) | {low, high})
    solutions = [correct(ik, c.q, angle) for angle in angles]
    return min(clearance(q) for q in solutions if q is not None)


def best_clear(candidates: Sequence[Candidate], *, min_range: int, clearance: BodyClearance,
               ik: ReorientationIK) -> dict[int, Candidate]:
    """Per yaw-grid index, the best-scoring candidate whose arm stays clear of the body."""
    by_yaw: dict[int, list[Candidate]] = {}
    for c in sorted(candidates, key=lambda c: c.score, reverse=True):
        if c.score[0] >= min_range:
            by_yaw.setdefault(yaw_index(c.yaw_deg), []).append(c)
    best = {}
    for index, group in sorted(by_yaw.items()):
        clear = next((c for c in group[:MAX_CLEARANCE_TRIALS]
                      if range_clearance(clearance, ik, c) > BODY_CLEARANCE), None)
        if clear is not None:
            best[index] = clear
    return best


def yaw_index(yaw_deg: float) -> int:
    return round((yaw_deg + 180.0) / YAW_STEP_DEG) % (360 // YAW_STEP_DEG)


def spaced_subsets(indices: Sequence[int], *, first: int, gap: int, size: int
                   ) -> Iterable[tuple[int, ...]]:
    """Subsets of a circular grid that contain ``first``, pairwise >= ``gap`` steps apart."""
    n = 360 // YAW_STEP_DEG
    ordered = sorted((i - first) % n for i in indices if (i - first) % n >= gap)

    def extend(chosen: tuple[int, ...], start: int) -> Iterable[tuple[int, ...]]:
        yield chosen
        if len(chosen) == size:
            return
        for position, offset in enumerate(ordered[start:], start=start):
            if offset - chosen[-1] >= gap and n - offset >= gap:
                yield from extend((*chosen, offset), position + 1)

    for subset in extend((0,), 0):
        yield tuple((first + offset) % n for offset in subset)


def select(candidates: Sequence[Candidate], first: Candidate, *, count: int, min_range: int,
           clearance: BodyClearance, ik: ReorientationIK) -> list[Candidate]:
    """The most poses (up to ``count``) pairwise >= MIN_YAW_SEPARATION_DEG apart in yaw.

    Exhaustive over the yaw grid (a few ten thousand subsets); among equally large sets the one
    with the largest summed ranges wins.
    """
    best = best_clear(candidates, min_range=min_range, clearance=clearance, ik=ik)
    first_index = yaw_index(first.yaw_deg)
    best[first_index] = first
    gap = int(np.ceil(MIN_YAW_SEPARATION_DEG / YAW_STEP_DEG))

    def value(subset: tuple[int, ...]) -> tuple[int, float, float]:
        scores = [best[i].score for i in subset]
        return (len(subset), sum(s[0] for s in scores), sum(s[1] for s in scores))

    subsets = spaced_subsets(list(best), first=first_index, gap=gap, size=count)
    return [best[i] for i in max(subsets, key=value)]


def name_poses(poses: Sequence[Candidate]) -> dict[str, Candidate]:
    """Prototype B keeps its name; the others get A, C, D, ... in yaw order."""
    others = sorted(poses[1:], key=lambda c: c.yaw_deg)
    letters = [chr(ord("A") + i) for i in range(len(poses) + 1) if chr(ord("A") + i) != "B"]
    named = {"B": poses[0]}
    named.update(zip(letters, others, strict=False))
    return dict(sorted(named.items()))


# --- step 4 and output ---------------------------------------------------------------------------
def remeasure(urdf: Path, poses: Mapping[str, Candidate]) -> dict[str, Candidate]:
    """Round q as stored, then measure with the final set as named seeds."""
    seeds = {name: np.round(c.q, 4) for name, c in poses.items()}
    ik = ReorientationIK(urdf=urdf, seeds=seeds, options=IKOptions(fallback=False))
    result = {}
    for name, c in poses.items():
        p, R, _ = ik.forward(seeds[name])
        result[name] = replace(c, q=seeds[name], grasp=p, yaw_deg=yaw_of(R),
                               correction_range=correction_range(ik, seeds[name]))
    return result


def fk_agreement(pb: ModuleType, urdf: Path, poses: Mapping[str, Candidate]) -> float:
    """Largest grasp-frame distance between placo and PyBullet forward kinematics (m)."""
    client = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(urdf), useFixedBase=True, physicsClientId=client)
        joints, links = {}, {}
        for index in range(pb.getNumJoints(body, physicsClientId=client)):
            info = pb.getJointInfo(body, index, physicsClientId=client)
            joints[info[1].decode()] = index
            links[info[12].decode()] = index
        errors = []
        for c in poses.values():
            for name, value in zip(CONFIG_JOINTS, c.q, strict=True):
                pb.resetJointState(body, joints[name], float(value), physicsClientId=client)
            state = pb.getLinkState(body, links["gripper_grasping_frame"],
                                    computeForwardKinematics=True, physicsClientId=client)
            errors.append(float(np.linalg.norm(np.array(state[4]) - c.grasp)))
        return max(errors)
    finally:
        pb.disconnect(client)


def _vector(values: Iterable[float]) -> str:
    return "[" + ", ".join(f"{round(v, 4) + 0.0:.4f}" for v in values) + "]"  # no "-0.0000"


def toml_text(ik: ReorientationIK, poses: Mapping[str, Candidate], *, command: str,
              notes: Sequence[str]) -> str:
    lines = [
        "# Placing arm configurations for the TIAGo + Myrmex gripper (sim_world/tiago.py).",
        f"# Generated by: {command}",
        "# (tools/find_placing_poses.py docstring: search method.) Torso 0.30 m, grasp frame",
        "# (gripper_grasping_frame) at z 0.86 m, approach axis straight down.",
        "# q = [torso, arm_1..arm_7]; correction_range_deg = contiguous range of strict",
        "# ReorientationIK rotations of the grasp frame about its own pad normal (grasp point",
        f"# kept), {STEP_DEG} deg steps, capped at +-{MAX_DEG}, default IKOptions, this set as the",
        "# named seeds. The 3 cm below-wrist margin ends every range at +-80 deg at the latest.",
        *(f"# {note}" for note in notes),
    ]
    for name, c in poses.items():
        _, R, _ = ik.forward(c.q)
        lines += [
            "",
            "[[pose]]",
            f'name = "{name}"',
            f"q = {_vector(c.q)}",
            f"grasp_xyz = {_vector(c.grasp)}",
            f"pad_normal_world = {_vector(R[:, 1])}",
            f"approach_world = {_vector(R[:, 0])}",
            f"correction_range_deg = [{c.correction_range[0]}, {c.correction_range[1]}]",
        ]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("sim_world/placing_poses.toml"))
    parser.add_argument("--count", type=int, default=8, help="poses to keep, B included")
    parser.add_argument("--min-range", type=int, default=60,
                        help="smallest acceptable one-sided correction (deg)")
    parser.add_argument("--starts", type=int, default=12, help="random IK starts per target")
    parser.add_argument("--rng-seed", type=int, default=0)
    args = parser.parse_args(argv)
    import pybullet as pb  # only for the final checks (body clearance, FK agreement)

    started = time.perf_counter()
    urdf = robot_urdf()
    candidates = search(urdf, n_starts=args.starts, rng_seed=args.rng_seed)
    ik = ReorientationIK(urdf=urdf, seeds={}, options=IKOptions(fallback=False))
    p_b, R_b, _ = ik.forward(PROTOTYPE_B)
    first = Candidate(q=PROTOTYPE_B, yaw_deg=yaw_of(R_b), grasp=p_b,
                      correction_range=correction_range(ik, PROTOTYPE_B))
    clearance = BodyClearance(pb)
    try:
        chosen = select(candidates, first, count=args.count, min_range=args.min_range,
                        clearance=clearance, ik=ik)
        poses = remeasure(urdf, name_poses(chosen))
        final_ik = ReorientationIK(urdf=urdf, seeds={n: c.q for n, c in poses.items()},
                                   options=IKOptions(fallback=False))
        clearances = {n: range_clearance(clearance, final_ik, c) for n, c in poses.items()}
    finally:
        clearance.close()
    fk_error = fk_agreement(pb, urdf, poses)
    notes = [f"PyBullet: placo/PyBullet grasp-frame FK agree within {fk_error * 1e3:.3f} mm;",
             "arm-to-body clearance (convex hulls) at the pose and along the range, every "
             f"{CLEARANCE_STEP_DEG} deg:",
             "  " + ", ".join(f"{n} {d * 100:.1f} cm" for n, d in clearances.items())]
    for name, c in poses.items():
        print(f"{name}: yaw {c.yaw_deg:7.1f}  grasp {np.round(c.grasp, 3)}  range "
              f"{c.correction_range}  clearance {clearances[name] * 100:.1f} cm  "
              f"q {np.round(c.q, 4)}")
    given = list(sys.argv[1:] if argv is None else argv)
    command = " ".join(["PYTHONPATH=. python tools/find_placing_poses.py", *given])
    args.out.write_text(toml_text(ik, poses, command=command, notes=notes))
    print(f"wrote {len(poses)} poses to {args.out} in {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
