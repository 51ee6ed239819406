"""``python -m sim_world.snapshot``: one settled grasp written to an .npz file.

    python -m sim_world.snapshot --object cylinder --in-hand-deg 20 --arm-pose 0 --seed 1 \
        [--sensor realistic|ideal] --out grasp.npz

Arrays: tactile (2,16,16) float32 in [0,1], raw (2,16,16) uint16, wrench (6,),
R_gripper_placing (3,3), R_world_gripper (3,3), placing_normal_world (3,), and meta (a JSON
string: object, angle, arm pose, seed, sensor profile, image convention). Bad input exits with
status 2 and a one-line message.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim_world.objects import ObjectFileError, load_catalogue
from sim_world.sensor_profiles import DEFAULT_PROFILE, PROFILES
from sim_world.world import MAX_IN_HAND_DEG, HandoverError, HandoverSpec, SimWorld

IMAGE_CONVENTION = (
    "tactile[0] = left pad (gripper +y), tactile[1] = right pad (gripper -y); rows run towards "
    "the fingertips (gripper +x); left columns along gripper +z, right columns along -z "
    "(mirrored: fliplr(right) overlays left); value = 1 - raw/4095 (docs/CONVENTIONS.md)")


@dataclass
class Snapshot:
    tactile: np.ndarray
    raw: np.ndarray
    wrench: np.ndarray
    R_gripper_placing: np.ndarray
    R_world_gripper: np.ndarray
    placing_normal_world: np.ndarray
    meta: dict

    def save(self, path: Path | str) -> None:
        np.savez(path, tactile=self.tactile, raw=self.raw, wrench=self.wrench,
                 R_gripper_placing=self.R_gripper_placing, R_world_gripper=self.R_world_gripper,
                 placing_normal_world=self.placing_normal_world, meta=json.dumps(self.meta))


def take_snapshot(world: SimWorld, spec: HandoverSpec, *, settle: float = 0.3) -> Snapshot:
    """Hand ``spec`` over, let it settle, and read every sensor and the ground truth."""
    world.handover(spec)
    world.advance(settle)
    frame = world.tactile()
    pose_name, _ = world.pose_configuration(spec.arm_pose)
    return Snapshot(
        tactile=frame.pressure.astype(np.float32), raw=frame.raw.astype(np.uint16),
        wrench=np.asarray(world.wrench(), dtype=np.float64),
        R_gripper_placing=world.true_R_gripper_placing(),
        R_world_gripper=world.gripper_pose().rotation,
        placing_normal_world=world.true_placing_normal_world(),
        meta={"object": spec.object, "in_hand_deg": spec.in_hand_deg, "arm_pose": pose_name,
              "offset": spec.offset, "seed": spec.seed, "sensor": world.sensor,
              "sim_time": world.time(),
              "image_convention": IMAGE_CONVENTION})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim_world.snapshot", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--object", required=True)
    parser.add_argument("--in-hand-deg", type=float, default=0.0)
    parser.add_argument("--offset", type=float, default=None, help="m along the approach axis")
    parser.add_argument("--arm-pose", default="0", help="pose name or index")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sensor", default=DEFAULT_PROFILE,
                        help=f"sensor-and-grasp profile: {', '.join(PROFILES)} "
                             f"(default {DEFAULT_PROFILE}; docs/SENSOR_MODEL.md)")
    parser.add_argument("--objects-file", action="append", default=[])
    parser.add_argument("--out", required=True, type=Path)
    args = parser.parse_args(argv)
    try:
        catalogue = load_catalogue(args.objects_file)
        catalogue.get_object(args.object)
        if not abs(args.in_hand_deg) <= MAX_IN_HAND_DEG:
            raise HandoverError(f"--in-hand-deg {args.in_hand_deg} is outside "
                                f"-{MAX_IN_HAND_DEG:.0f}..{MAX_IN_HAND_DEG:.0f}")
        if args.sensor not in PROFILES:
            raise HandoverError(f"--sensor {args.sensor!r} is not a sensor profile; "
                                f"allowed: {', '.join(PROFILES)}")
        world = SimWorld(seed=args.seed, catalogue=catalogue)
        spec = HandoverSpec(object=args.object, in_hand_deg=args.in_hand_deg,
                            offset=args.offset, arm_pose=args.arm_pose, seed=args.seed,
                            sensor=args.sensor)
        snapshot = take_snapshot(world, spec)
    except (KeyError, HandoverError, ObjectFileError) as error:
        message = error.args[0] if isinstance(error, KeyError) else str(error)
        print(f"snapshot: {message}", file=sys.stderr)
        return 2
    snapshot.save(args.out)
    print(f"wrote {args.out}: {args.object} at {args.in_hand_deg:+.1f} deg, pose "
          f"{snapshot.meta['arm_pose']}, |F| = {np.linalg.norm(snapshot.wrench[:3]):.2f} N")
    return 0


if __name__ == "__main__":
    sys.exit(main())
