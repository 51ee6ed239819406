"""Oracle placing success over the paper's protocol: 2 objects x 5 arm poses x 4 angles.

    .venv/bin/python tools/oracle_success.py [--workers 2]

Each trial is a full `placing-bt run trees/place_object.xml` with --set overrides.
"""

from __future__ import annotations

import argparse
import itertools
import json
import tempfile
import time
from multiprocessing import Pool
from pathlib import Path

TREE = Path(__file__).resolve().parents[1] / "trees" / "place_object.xml"
ANGLES = (-45.0, -15.0, 15.0, 45.0)


def trial(spec: tuple[str, int, float]) -> dict:
    from placing_bt.commands.cli import main

    name, pose, angle = spec
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "r.json"
        main(["run", str(TREE), "--set", f"object={name}", "--set", f"arm_pose={pose}",
              "--set", f"in_hand_deg={angle}", "--set", "method=oracle", "--quiet", "--json",
              str(out)])
        result = json.loads(out.read_text())
    return {"object": name, "pose": pose, "angle": angle, "success": result["success"],
            "reason": result["failure_reason"], "tilt": result["final_tilt_rad"]}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    specs = list(itertools.product(("cylinder", "cuboid"), range(5), ANGLES))
    started = time.perf_counter()
    with Pool(args.workers) as pool:
        rows = pool.map(trial, specs)
    wins = sum(r["success"] for r in rows)
    for r in rows:
        if not r["success"]:
            print(f"FAILED {r['object']} pose {r['pose']} {r['angle']:+.0f} deg: {r['reason']}")
    print(f"oracle success: {wins}/{len(rows)} = {100 * wins / len(rows):.1f}% "
          f"({time.perf_counter() - started:.0f} s wall, {args.workers} workers)")


if __name__ == "__main__":
    main()
