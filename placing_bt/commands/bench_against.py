"""``placing-bt bench trees|episode|world --against REV``: one measurement on this source and on
the source of git revision REV, alternately, each in a child interpreter of its own (with
``--physics NAME``, this source's on those physics settings).

REV's files (``git archive``) are unpacked into a temporary folder; a child with that folder
first on its path measures and prints its figure as one JSON line, then a child with this
checkout's source does the same, and so on, so that the machine's load hits both alike. The
fastest measurement of each counts (load only ever adds time), and beside it the median of
the rounds' ratios (each round's two measurements are neighbours in time). The children use
only what every revision of the project has: ``placing_bt.commands.trial``'s ``palette``,
``load_tree`` and ``run_trial``, the shipped ``trees/place_cylinder.xml`` of their own
source, and ``sim_world.world``'s ``SimWorld``, ``WorldConfig`` and ``HandoverSpec``; a
loader that moved between packages is found wherever the revision has it.
"""

from __future__ import annotations

import io
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from placing_bt import shipped
from py_trees_btcpp.diagnostics import BadInput

# A child's tree-load measurement: the best of ``repeats`` loads of the file argv[1].
_LOAD_TREE = """
import gc, json, sys, time
from placing_bt.commands.trial import load_tree, palette
nodes, path, best = palette(), sys.argv[1], float("inf")
for _ in range(int(sys.argv[2])):
    gc.collect()
    started = time.perf_counter()
    load_tree(path, palette=nodes)
    best = min(best, time.perf_counter() - started)
print(json.dumps({"seconds": best}))
"""

# A child's episode: what `placing-bt run trees/place_cylinder.xml --set in_hand_deg=30` does
# (with --set physics=argv[2] if given), once to warm up (imports, the IK model) and once
# measured; the run's own wall and sim time.
_EPISODE = """
import json, sys
from pathlib import Path
from placing_bt.commands.trial import TrialSpec, run_trial
ports = {"in_hand_deg": "30", **({"physics": sys.argv[2]} if len(sys.argv) > 2 else {})}
spec = TrialSpec(tree=Path(sys.argv[1]) / "trees" / "place_cylinder.xml", ports=ports)
run_trial(spec)
result = run_trial(spec).result
print(json.dumps({"status": result.status, "wall_time_s": result.wall_time_s,
                  "sim_time_s": result.sim_time_s, "ticks": result.ticks,
                  "tick_wall_time_s": result.tick_wall_time_s}))
"""

# A child's world figures, as ``bench world``'s (a cylinder held at 20 deg, arm pose 0), from
# what every revision's world has (SimWorld, WorldConfig, HandoverSpec, step, tactile): the
# real-time factors of argv[1] simulated seconds of the physics alone (no sample), of the
# physics with every 100 Hz frame read, and of the placing-like motion with every frame read,
# each by this process's CPU time; on the physics settings argv[2] if given.
_WORLD = """
import dataclasses, json, sys, time
import numpy as np
from sim_world.world import HandoverSpec, SimWorld, WorldConfig
seconds = float(sys.argv[1])
physics = {"physics": sys.argv[2]} if len(sys.argv) > 2 else {}
def world(**changes):
    made = SimWorld(seed=0, config=dataclasses.replace(WorldConfig(), **physics, **changes))
    made.handover(HandoverSpec(object="cylinder", in_hand_deg=20.0, arm_pose=0))
    return made
def steps(made, count):
    for _ in range(count):
        made.step()
        made.tactile()
def motion(made):
    q0, z0, t0 = made.arm_positions(), made.torso_position(), made.time()
    while made.time() - t0 < seconds:
        s = (made.time() - t0) / seconds
        made.command_arm(q0 + 0.4 * np.sin(np.pi * s) * np.array([0, 0, 0, 0, 0, 0.5, 1.0]))
        made.command_torso(z0 - 0.02 * np.sin(np.pi * s))
        steps(made, round(0.01 / made.config.dt))
def rtf(made, run):
    started = time.process_time()
    run(made)
    factor = seconds / (time.process_time() - started)
    made.close()
    return factor
count = round(seconds / WorldConfig().dt)
print(json.dumps({"physics": rtf(world(sample_period=1e9), lambda w: steps(w, count)),
                  "pads": rtf(world(), lambda w: steps(w, count)),
                  "motion": rtf(world(), motion)}))
"""


def this_source() -> Path:
    """The folder holding this checkout's packages (placing_bt, py_trees_btcpp, sim_world)."""
    root = shipped.checkout()
    if root is None:
        raise BadInput("--against needs a source checkout (git), not an installed package")
    return root


def check_revision(revision: str) -> str:
    """``revision`` if it names a commit of this checkout; else BadInput saying so."""
    root = this_source()
    found = subprocess.run(["git", "-C", str(root), "rev-parse", "--verify", "--quiet",
                            f"{revision}^{{commit}}"], capture_output=True, text=True,
                           check=False)
    if found.returncode != 0:
        raise BadInput(f"--against {revision}: names no commit of the checkout {root} "
                       "(a branch, a tag or a commit, e.g. main or HEAD~3)")
    return revision


@contextmanager
def revision_source(revision: str) -> Iterator[Path]:
    """The files of git ``revision`` of this checkout, unpacked into a temporary folder."""
    root = this_source()
    archive = subprocess.run(["git", "-C", str(root), "archive", "--format=tar",
                              check_revision(revision)], capture_output=True, check=True)
    with tempfile.TemporaryDirectory(prefix="placing_bt_against_") as name:
        with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
            tar.extractall(name, filter="data")
        yield Path(name)


def measure(source: Path, script: str, *arguments: str) -> dict:
    """Run ``script`` in a child interpreter with ``source`` first on its path: its JSON."""
    env = {**os.environ, "PYTHONPATH": str(source), "PYTHONDONTWRITEBYTECODE": "1"}
    child = subprocess.run([sys.executable, "-c", script, *arguments], cwd=source, env=env,
                           capture_output=True, text=True, check=False)
    if child.returncode != 0:
        raise RuntimeError(f"the measurement on {source} failed:\n{child.stderr[-3000:]}")
    return json.loads(child.stdout.strip().splitlines()[-1])


def alternate(revision: str, script: str, arguments: list[str], *, rounds: int,
              per_source: bool = False, ours_only: tuple[str, ...] = ()
              ) -> tuple[list[dict], list[dict]]:
    """``rounds`` measurements on this source and on ``revision``'s, alternately: (ours,
    theirs). ``per_source``: the first argument is each side's own source folder;
    ``ours_only``: arguments after the others for this source's child alone."""
    ours: list[dict] = []
    theirs: list[dict] = []
    here = this_source()
    with revision_source(revision) as there:
        for _ in range(rounds):
            for source, figures in ((there, theirs), (here, ours)):
                given = [str(source), *arguments] if per_source else list(arguments)
                if source == here:
                    given += ours_only
                figures.append(measure(source, script, *given))
    return ours, theirs


def _on(physics: str | None) -> str:
    return f" on the '{physics}' physics" if physics else ""


def tree_load_against(revision: str, path: Path, *, rounds: int = 3) -> None:
    """Print the load time of the tree file ``path`` here and at ``revision``, and the ratio."""
    ours, theirs = alternate(revision, _LOAD_TREE, [str(path), "3"], rounds=rounds)
    mine = min(figure["seconds"] for figure in ours)
    old = min(figure["seconds"] for figure in theirs)
    print(f"tree load against '{revision}' (best of {rounds} x 3 loads each, alternating child "
          f"processes): this source {mine:.4f} s, '{revision}' {old:.4f} s = {mine / old:.3f} x")


def episode_against(revision: str, *, rounds: int = 3, physics: str | None = None) -> None:
    """Print the episode's wall time here (on the physics settings ``physics`` if given) and
    at ``revision`` (each on its own source's trees/place_cylinder.xml), the ratio, and
    whether both simulated the same."""
    ours, theirs = alternate(revision, _EPISODE, [], rounds=rounds, per_source=True,
                             ours_only=(physics,) if physics else ())
    mine = min(ours, key=lambda figure: figure["wall_time_s"])
    old = min(theirs, key=lambda figure: figure["wall_time_s"])
    same = {(f["status"], f["sim_time_s"], f["ticks"]) for f in ours + theirs}
    paired = _median_ratio(ours, theirs, "wall_time_s")
    print(f"episode against '{revision}' (best of {rounds} each, alternating child processes): "
          f"this source{_on(physics)} {mine['wall_time_s']:.2f} s wall, '{revision}' "
          f"{old['wall_time_s']:.2f} s = {mine['wall_time_s'] / old['wall_time_s']:.3f} x "
          f"(median of the {rounds} rounds' ratios {paired:.3f} x); executive overhead "
          f"{mine['tick_wall_time_s']:.3f} s vs {old['tick_wall_time_s']:.3f} s")
    print("  both simulated the same: " + ("yes, " if len(same) == 1 else "NO: ")
          + "; ".join(f"{status}, {sim:.2f} s, {ticks} ticks" for status, sim, ticks in
                      sorted(same)))


def world_against(revision: str, *, rounds: int = 3, seconds: float = 3.0,
                  physics: str | None = None) -> None:
    """Print ``bench world``'s three real-time factors (by CPU time) here (on the physics
    settings ``physics`` if given) and at ``revision``, and each ratio (this source's over
    the revision's: of the best of ``rounds`` of each, and the median of the rounds')."""
    ours, theirs = alternate(revision, _WORLD, [str(seconds)], rounds=rounds,
                             ours_only=(physics,) if physics else ())
    print(f"world against '{revision}' (best of {rounds} x {seconds:g} s simulated each, "
          f"alternating child processes, real-time factors by CPU time; this "
          f"source{_on(physics)}):")
    labels = {"physics": "physics only", "pads": "with pads at 100 Hz",
              "motion": "placing-like motion"}
    for key, label in labels.items():
        mine = max(figure[key] for figure in ours)
        old = max(figure[key] for figure in theirs)
        print(f"{label + ':':<22} {mine:6.2f} against {old:6.2f} = {mine / old:.2f} x (median "
              f"of the rounds' ratios {_median_ratio(ours, theirs, key):.2f} x)")


def _median_ratio(ours: list[dict], theirs: list[dict], key: str) -> float:
    """The median over the rounds of this source's figure ``key`` over the revision's in the
    same round: on a machine whose speed drifts, neighbours in time compare best."""
    return statistics.median(mine[key] / old[key] for mine, old in zip(ours, theirs,
                                                                        strict=True))
