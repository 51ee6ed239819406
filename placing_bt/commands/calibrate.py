"""``placing-bt calibrate``: the simulated pads' image statistics beside the real Myrmex's.

For N simulated grasps per training object (a handover at a random in-hand angle and arm pose,
as in the paper's data) it computes the statistics the real pads' published plots give
(docs/SENSOR_MODEL.md, "Calibration targets") and prints them beside the real ranges:

- share of the mean activation in the 6 most active adjacent rows (cuboid, cylinder),
- contact stripe width of single cylinder frames (taxels across the stripe),
- pad-to-pad difference of the sums (|left - right| / mean),
- total activation over both pads (p units),
- isolated hot rim taxels in the mean image (share of the 120 rim taxels),
- mean change at table contact: sign and size, 0.3 s after the object meets the table while
  the torso keeps descending at the placing speed (the real traces' end).

These are targets of the sensor model, never of any method's success.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from dataclasses import dataclass

import numpy as np

from placing_bt.backends import DEFAULT_SENSOR_PROFILE
from sim_world.myrmex import COLS, ROWS
from sim_world.physics_settings import DEFAULT_PHYSICS, PHYSICS, physics_problem
from sim_world.sensor_profiles import PROFILES, UnknownProfile, sensor_profile
from sim_world.world import HandoverError, HandoverSpec, SimWorld
from sim_world.world_config import WorldConfig

# Real ranges read off the authors' plots (docs/SENSOR_MODEL.md): (low, high).
REAL_RANGES: dict[str, tuple[float, float]] = {
    "cuboid_rows6_share": (0.70, 0.92),
    "cylinder_rows6_share": (0.45, 0.80),
    "stripe_width": (1.5, 3.5),
    "pad_difference": (0.10, 0.60),
    "total_activation": (13.0, 27.0),
    "hot_rim_rate": (0.005, 0.08),
    "contact_change": (-0.10, -0.005),
}
REAL_VALUES: dict[str, str] = {
    "cuboid_rows6_share": "0.89 / 0.72 (left / right pad)",
    "cylinder_rows6_share": "spread over rows 0-10",
    "stripe_width": "2-3 taxels",
    "pad_difference": "sums 13 vs 20 in one grasp",
    "total_activation": "~19.5 (the controller's target)",
    "hot_rim_rate": "a few isolated hot rim taxels (~0.2)",
    "contact_change": "-0.03 mean, down to -0.1, few rise (<= +0.01)",
}
TRAINING_OBJECTS = ("cuboid", "cylinder")
CONTACT_WINDOW = 0.3  # s after first table contact (the real traces' last ~30 samples)


@dataclass
class Grasp:
    object: str
    frame: np.ndarray  # (2, 16, 16) settled frame
    contact_change: float | None  # mean change 0.3 s after table contact (None: no contact)


def grasp_seed(seed: int, name: str, index: int) -> int:
    digest = hashlib.sha256(f"calibrate/{seed}/{name}/{index}".encode()).digest()
    return int.from_bytes(digest[:4], "little")


def simulate_grasp(*, name: str, index: int, seed: int, sensor: str,
                   contact: bool = True, physics: str = DEFAULT_PHYSICS) -> Grasp:
    """One handover (random angle +-40 deg, random pose) in a world with the physics
    settings ``physics``, settle, then optionally descend onto the table as the placing skill
    does and record the mean change."""
    grasp = grasp_seed(seed, name, index)
    rng = np.random.default_rng(grasp)
    for _ in range(10):
        world = SimWorld(seed=grasp, config=WorldConfig(physics=physics))
        try:
            pose = int(rng.integers(len(world.poses)))
            spec = HandoverSpec(object=name, in_hand_deg=float(rng.uniform(-40, 40)),
                                arm_pose=pose, seed=grasp, sensor=sensor)
            world.handover(spec)
            world.advance(0.3)
            frame = world.tactile().pressure.copy()
            change = _contact_change(world) if contact else None
            return Grasp(object=name, frame=frame, contact_change=change)
        except HandoverError:
            continue
        finally:
            world.close()
    raise RuntimeError(f"no valid handover of '{name}' (grasp {index})")


def _contact_change(world: SimWorld, speed: float = 0.029) -> float | None:
    """Descend at ``speed``: mean pad activation 0.3 s after first contact minus the mean
    over the 0.1 s before the descent reached the table (the reference)."""
    reference = []
    for _ in range(10):
        world.advance(0.01)
        reference.append(float(np.mean(world.tactile().pressure)))
    target = world.torso_position()
    touched_at = None
    while world.time() < 30.0:
        target -= speed * 0.01
        world.command_torso(target)
        world.advance(0.01)
        if touched_at is None and world.object_table_contact():
            touched_at = world.time()
        if touched_at is not None and world.time() - touched_at >= CONTACT_WINDOW:
            return float(np.mean(world.tactile().pressure)) - float(np.mean(reference))
        if world.torso_position() <= world.torso_limits[0] + 1e-3:
            return None
    return None


def rows6_share(mean_image: np.ndarray) -> float:
    """Share of the activation in the 6 adjacent rows holding the most (per pad, averaged)."""
    shares = []
    for pad in mean_image:
        rows = np.clip(pad, 0.0, None).sum(axis=1)
        windows = np.convolve(rows, np.ones(6), mode="valid")
        shares.append(float(windows.max() / max(rows.sum(), 1e-9)))
    return float(np.mean(shares))


def stripe_width(frame: np.ndarray, level: float = 0.5) -> float:
    """Median over rows of the taxels above ``level`` x the row's peak (rows with a peak
    > 0.05), both pads; across a cylinder's stripe that is its width."""
    widths = []
    for pad in frame:
        for row in pad:
            peak = row.max()
            if peak > 0.05:
                widths.append(int((row >= level * peak).sum()))
    return float(np.median(widths)) if widths else float("nan")


def pad_difference(frame: np.ndarray) -> float:
    left, right = (float(np.clip(p, 0, None).sum()) for p in frame)
    return abs(left - right) / max((left + right) / 2, 1e-9)


def hot_rim_rate(mean_image: np.ndarray, level: float = 0.1) -> float:
    """Share of rim taxels that are bright (> level) while all their neighbours are dark
    (< level / 2) in the mean image: isolated hot rim taxels."""
    hot, rim = 0, 0
    for pad in mean_image:
        padded = np.pad(pad, 1)
        for r in range(ROWS):
            for c in range(COLS):
                if r not in (0, ROWS - 1) and c not in (0, COLS - 1):
                    continue
                rim += 1
                around = padded[r:r + 3, c:c + 3].copy()
                around[1, 1] = 0.0
                if pad[r, c] > level and around.max() < level / 2:
                    hot += 1
    return hot / rim


def statistics(grasps: list[Grasp]) -> dict[str, float]:
    by = {name: [g for g in grasps if g.object == name] for name in TRAINING_OBJECTS}
    mean = {name: np.mean([g.frame for g in rows], axis=0) for name, rows in by.items() if rows}
    stats: dict[str, float] = {}
    if "cuboid" in mean:
        stats["cuboid_rows6_share"] = rows6_share(mean["cuboid"])
    if "cylinder" in mean:
        stats["cylinder_rows6_share"] = rows6_share(mean["cylinder"])
        stats["stripe_width"] = float(np.median([stripe_width(g.frame) for g in by["cylinder"]]))
    stats["pad_difference"] = float(np.median([pad_difference(g.frame) for g in grasps]))
    stats["total_activation"] = float(np.median([np.clip(g.frame, 0, None).sum()
                                                 for g in grasps]))
    stats["hot_rim_rate"] = float(np.mean([hot_rim_rate(m) for m in mean.values()]))
    changes = [g.contact_change for g in grasps if g.contact_change is not None]
    if changes:
        stats["contact_change"] = float(np.mean(changes))
        stats["contact_drop_share"] = float(np.mean([c < 0 for c in changes]))
    return stats


def calibrate(*, sensor: str, grasps_per_object: int, seed: int = 0,
              contact: bool = True, physics: str = DEFAULT_PHYSICS) -> dict[str, float]:
    grasps = [simulate_grasp(name=name, index=index, seed=seed, sensor=sensor, contact=contact,
                             physics=physics)
              for name in TRAINING_OBJECTS for index in range(grasps_per_object)]
    return statistics(grasps)


def within(stats: dict[str, float]) -> dict[str, bool]:
    return {key: REAL_RANGES[key][0] <= value <= REAL_RANGES[key][1]
            for key, value in stats.items() if key in REAL_RANGES}


def render(stats: dict[str, float], *, sensor: str, grasps_per_object: int,
           physics: str = DEFAULT_PHYSICS) -> str:
    ok = within(stats)
    lines = [f"sensor profile: {sensor}, physics: {physics}, {grasps_per_object} grasps per "
             "training object",
             f"{'statistic':<22} {'simulated':>10}  {'real range':>14}  in?  real (plots)"]
    for key, (low, high) in REAL_RANGES.items():
        if key not in stats:
            continue
        lines.append(f"{key:<22} {stats[key]:>10.3f}  {low:>6.3f}..{high:<6.3f}  "
                     f"{'yes' if ok[key] else 'NO ':<4} {REAL_VALUES[key]}")
    if "contact_drop_share" in stats:
        lines.append(f"{'contact_drop_share':<22} {stats['contact_drop_share']:>10.2f}  "
                     f"{'(most drop)':>14}")
    return "\n".join(lines)


def add_subcommand(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("calibrate", help="simulated pad image statistics beside the "
                                              "real Myrmex's (docs/SENSOR_MODEL.md)")
    parser.add_argument("--sensor", default=DEFAULT_SENSOR_PROFILE,
                        help=f"sensor profile: {', '.join(PROFILES)}")
    parser.add_argument("--physics", default=DEFAULT_PHYSICS,
                        help=f"physics settings: {', '.join(PHYSICS)} (default "
                             f"{DEFAULT_PHYSICS}; docs/SIMULATION.md)")
    parser.add_argument("--grasps", type=int, default=20, help="grasps per training object")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-contact", action="store_true",
                        help="skip the table-contact descents (faster)")
    parser.set_defaults(func=_cmd_calibrate)


def _cmd_calibrate(args: argparse.Namespace) -> int:
    try:
        sensor_profile(args.sensor)
    except UnknownProfile as error:
        print(f"placing-bt calibrate: {error}", file=sys.stderr)
        return 2
    if physics_problem(args.physics) is not None:
        print(f"placing-bt calibrate: --physics: {physics_problem(args.physics)}",
              file=sys.stderr)
        return 2
    if args.grasps < 1:
        print("placing-bt calibrate: --grasps must be >= 1", file=sys.stderr)
        return 2
    stats = calibrate(sensor=args.sensor, grasps_per_object=args.grasps, seed=args.seed,
                      contact=not args.no_contact, physics=args.physics)
    print(render(stats, sensor=args.sensor, grasps_per_object=args.grasps,
                 physics=args.physics))
    return 0 if all(within(stats).values()) else 1
