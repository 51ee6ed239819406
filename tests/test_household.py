"""Household task trees against the real world: the placing skill composed into bigger trees.

trees/household/tidy_table.xml places three objects at three spots through the same
trees/lib/place.xml subtree; tidy_if_free.xml chooses each spot from the world. Checked here:
the end-to-end runs with a result per object (JSON and recording), the pre-place move, port
remapping and scope isolation between subtree instances, and that halting the household tree
mid-descent leaves the robot safe.

These tests are about composition (remapping, scopes, halting, decisions from the world), not
about how well an estimator reads the pads, so every handover runs on the ``ideal`` sensor
profile (``ideal()``): their outcomes then depend on the tree logic alone. The campaign
(``placing-bt evaluate``) is where estimators are compared, on ``realistic``.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
import pytest
from py_trees.common import Status
from rerun.chunk import RrdReader

import sim_world.behaviours  # noqa: F401 - registers the sim-only nodes in the palette
from placing_bt.behaviours.descend import DescendUntilContact
from placing_bt.behaviours.estimate import EstimatePlacingNormal
from placing_bt.behaviours.move import MoveAbove
from placing_bt.commands.trial import Trial, TrialSpec, load, palette, run_trial
from placing_bt.kinematics import rotation_angle
from placing_bt.rerun_files import verify_recording
from placing_bt.runner import Runner, RunResult
from placing_bt.tree_files import load_tree
from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.base import Literal, Reference, node_path
from py_trees_btcpp.trees import LoadedTree
from sim_world.behaviours import SimHandover, SpotIsFree
from sim_world.world import SimWorld

TREES = Path(__file__).resolve().parents[1] / "trees"
MODELS = TREES.parent / "models"
TIDY = TREES / "household" / "tidy_table.xml"
TIDY_IF_FREE = TREES / "household" / "tidy_if_free.xml"
@functools.cache
def ideal(tree: Path) -> dict[str, dict[str, str]]:
    """``sensor=ideal`` on every handover node of ``tree``, in every subtree instance (by
    path: the name alone names several nodes, which the loader refuses)."""
    loaded = load(TrialSpec(tree=tree))
    overrides = {node_path(node): {"sensor": "ideal"} for node in loaded.root.iterate()
                 if isinstance(node, SimHandover)}
    for node in loaded.root.iterate():  # and each PlaceNet the weights trained on ideal pads
        method = node.binding("method") if isinstance(node, EstimatePlacingNormal) else None
        if isinstance(method, Literal) and str(method.value).startswith("placenet-"):
            overrides[node_path(node)] = {"weights": str(MODELS / "ideal" /
                                                         f"{method.value}.pt")}
    return overrides


# The spots of both trees (their defaults), x;y in m.
SPOTS = {"cylinder": (0.64, -0.21), "cuboid": (0.73, -0.05), "tabasco": (0.64, 0.11)}
FREE_SPOTS = {"spot_1": (0.64, -0.21), "spot_2": (0.73, -0.05), "spot_3": (0.64, 0.11)}


@dataclass
class TidyRun:
    trial: Trial
    json: dict[str, Any]
    storage: dict[str, Any]  # the py_trees blackboard right after the run
    recording: Path


@pytest.fixture(scope="module")
def tidy(tmp_path_factory: pytest.TempPathFactory) -> TidyRun:
    recording = tmp_path_factory.mktemp("tidy") / "tidy.rrd"
    trial = run_trial(TrialSpec(tree=TIDY, nodes=ideal(TIDY), record=recording))
    storage = dict(py_trees.blackboard.Blackboard.storage)
    return TidyRun(trial, json.loads(trial.result.to_json()), storage, recording)


def per_object(result: dict[str, Any], name: str) -> dict[str, Any]:
    """The keys of one object's subtree instance that sit right in its scope."""
    prefix = f"/{name}/"
    return {key[len(prefix):]: value for key, value in result["blackboard"].items()
            if key.startswith(prefix) and "/" not in key[len(prefix):]}


def run_tree(root: py_trees.behaviour.Behaviour, world: SimWorld, *,
             observers: list | None = None, max_sim_time: float = 20.0) -> RunResult:
    runner = Runner(root=root, robot=world, setup_kwargs={"world": world},
                    observers=observers, max_sim_time=max_sim_time)
    runner.setup()
    return runner.run()


# ---------------------------------------------------------------------- tidy_table end to end
def test_tidy_table_places_three_objects_with_a_result_each(tidy: TidyRun) -> None:
    result = tidy.json
    assert result["status"] == "SUCCESS", result["failure_reason"]
    for name, spot in SPOTS.items():
        record = per_object(result, name)
        assert record["placed"] is True, (name, record)
        assert record["outcome"] == "placed"
        assert record["xy_error_m"] < 0.02, (name, spot, record["xy_error_m"])
        assert record["tilt_rad"] < np.radians(5)
    assert result["blackboard"]["/objects_upright"] == 3


def test_tidy_table_recording_holds_each_objects_result(tidy: TidyRun) -> None:
    verify_recording(tidy.recording)
    log = []
    entities = set()
    for chunk in RrdReader(tidy.recording).stream():
        entities.add(chunk.entity_path.lstrip("/"))
        batch = chunk.to_record_batch()
        if chunk.entity_path.lstrip("/") == "tree/log" and "TextLog:text" in batch.schema.names:
            log += [text for row in batch.column("TextLog:text").to_pylist() if row
                    for text in row]
    for name, (x, y) in SPOTS.items():
        line = f"'{name}' at ({x:.2f}, {y:.2f}): placed"
        assert any(f"/{name}/place_at/record:" in text and line in text for text in log), name
    assert any("check_table" in text and "3 objects upright" in text for text in log)
    assert any(text.startswith("result: SUCCESS") for text in log)
    # The placed objects stay in the 3D view after the next handover.
    assert {f"world/kept/{i}_{name}" for i, name in enumerate(SPOTS)} <= entities


def test_each_object_was_placed_at_the_first_attempt(tidy: TidyRun) -> None:
    # One IK solution per object, all from the "first" attempts: no retry was needed, and no
    # placing instance wrote outside its own scope.
    assert [key for key in tidy.storage if key.endswith("/ik_solution")] == [
        f"/{name}/first/place/ik_solution" for name in SPOTS]


# ---------------------------------------------------------------------- remapping and scopes
def node(loaded: LoadedTree, suffix: str) -> Any:
    matches = [n for n in loaded.root.iterate() if node_path(n).endswith(suffix)]
    assert len(matches) == 1, (suffix, [node_path(n) for n in matches])
    return matches[0]


ESTIMATE = "place/phases/estimate/estimate_placing_normal"


def test_ports_are_remapped_per_object_instance() -> None:
    loaded = load(TrialSpec(tree=TIDY, ports={"cuboid_method": "pca"}, nodes=ideal(TIDY)))
    methods = {name: node(loaded, f"/{name}/place_at/try/attempts/first/attempt/{ESTIMATE}")
               .binding("method") for name in SPOTS}
    assert methods == {"cylinder": Literal("pca"), "cuboid": Literal("pca"),
                       "tabasco": Literal("hough-strip")}
    retry = node(loaded, f"/cuboid/place_at/try/attempts/retry/again/attempt/{ESTIMATE}")
    assert retry.binding("method") == Literal("placenet-tactile-ft")
    for name, spot in SPOTS.items():
        move = node(loaded, f"/{name}/place_at/try/attempts/first/attempt/move_above")
        assert move.binding("target") == Literal(list(spot))
        record = node(loaded, f"/{name}/place_at/record")
        assert record.binding("placed") == Reference(f"/{name}/placed")  # the declared output


def test_each_placing_instance_writes_only_its_own_scope(tidy: TidyRun) -> None:
    loaded = tidy.trial.tree
    estimates = {name: node(loaded, f"/{name}/place_at/try/attempts/first/attempt/{ESTIMATE}")
                 for name in SPOTS}
    for name, estimate in estimates.items():
        assert estimate.binding("R_gripper_placing") == Reference(
            f"/{name}/first/place/R_gripper_placing")
    frames = sorted(key for key in tidy.storage if key.endswith("/R_gripper_placing"))
    assert frames == sorted(f"/{name}/first/place/R_gripper_placing" for name in SPOTS)
    # Three in-hand angles, three estimates: each instance kept its own value.
    normals = [tidy.storage[key][:, 2] for key in frames]
    assert min(np.linalg.norm(a - b) for i, a in enumerate(normals)
               for b in normals[i + 1:]) > 0.1
    assert not any(key.startswith("/place/") or key == "/R_gripper_placing"
                   for key in tidy.storage)


CELLS = """<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Cell">
    <Fallback>
      <SetBlackboard name="read" value="{note}" output_key="seen"/>
      <SetBlackboard name="write" value="{label}" output_key="note"/>
    </Fallback>
  </BehaviorTree>
  <BehaviorTree ID="Main">
    <Sequence name="main">
      <SubTree ID="Cell" name="a" label="from a"/>
      <SubTree ID="Cell" name="b" label="from b"/>
      <SubTree ID="Cell" name="c" label="from c" note="{shared}"/>
      <SubTree ID="Cell" name="d" label="from d" note="{shared}"/>
    </Sequence>
  </BehaviorTree>
</root>
"""


def test_a_key_written_in_one_instance_is_invisible_to_another(tmp_path: Path) -> None:
    path = tmp_path / "cells.xml"
    path.write_text(CELLS)
    blackboard.reset()
    tree = py_trees.trees.BehaviourTree(load_tree(path, palette=palette()).root)
    tree.tick()
    assert tree.root.status is Status.SUCCESS
    storage = py_trees.blackboard.Blackboard.storage
    # a wrote /a/note; b's {note} is /b/note, which nobody had written: b read nothing.
    assert storage["/a/note"] == "from a" and storage["/b/note"] == "from b"
    assert "/a/seen" not in storage and "/b/seen" not in storage
    assert any(reason.startswith("main/b/Fallback/read: port 'value' reads {note} but no node")
               for reason in storage["/failures"])
    # Remapped to one outer key, c's write is what d reads.
    assert storage["/shared"] == "from c" and storage["/d/seen"] == "from c"
    assert "/c/note" not in storage and "/d/note" not in storage


# ---------------------------------------------------------------------- halting mid-descent
class InterruptMidDescent:
    """Observer: Ctrl-C once the cuboid's descent has lowered the torso by ``depth``."""

    def __init__(self, loaded: LoadedTree, *, depth: float = 0.01) -> None:
        self.descent = next(n for n in loaded.root.iterate() if isinstance(n, DescendUntilContact)
                            and "/cuboid/" in node_path(n))
        self.depth = depth
        self.torso_start: float | None = None

    def __call__(self, tree: object, robot: SimWorld, tick: int) -> None:
        if self.descent.status is not Status.RUNNING:
            return
        if self.torso_start is None:
            self.torso_start = robot.torso_position()
        if self.torso_start - robot.torso_position() >= self.depth:
            raise KeyboardInterrupt


def test_halting_the_household_tree_mid_descent_leaves_the_robot_safe() -> None:
    loaded = load(TrialSpec(tree=TIDY, nodes=ideal(TIDY)))
    world = SimWorld(seed=0)
    try:
        interrupt = InterruptMidDescent(loaded)
        result = run_tree(loaded.root, world, observers=[interrupt], max_sim_time=60.0)
        assert result.status == "INTERRUPTED"
        assert interrupt.torso_start is not None  # it was the cuboid's descent, 1 cm down
        assert "interrupted by the user" in result.failure_reason
        assert all(n.status is Status.INVALID for n in loaded.root.iterate())  # all halted
        assert world.object_spec is not None and world.object_spec.name == "cuboid"
        torso, arm = world.torso_position(), world.arm_positions()
        world.advance(1.0)
        assert abs(world.torso_position() - torso) < 0.002  # the torso stopped where it was
        assert np.max(np.abs(world.arm_positions() - arm)) < 0.01  # the arm holds
        assert world.object_gripper_contact() and not world.object_table_contact()
        assert world.tactile().pressure.mean(axis=(1, 2)).min() > 0.05  # still gripped
        placed = world.object_states()
        assert [s.name for s in placed] == ["cylinder"] and placed[0].tilt_rad < 0.1
    finally:
        world.close()


# ---------------------------------------------------------------------- deciding from the world
def test_tidy_if_free_takes_the_first_free_spot_and_retries_a_toppled_object() -> None:
    trial = run_trial(TrialSpec(tree=TIDY_IF_FREE, nodes=ideal(TIDY_IF_FREE)))
    result = json.loads(trial.result.to_json())
    assert result["status"] == "SUCCESS", result["failure_reason"]
    chosen = {name: per_object(result, name)
              for name in ("glue_bottle", "shampoo", "mallow_pop")}
    assert {name: r["spot_name"] for name, r in chosen.items()} == {
        "glue_bottle": "spot_1", "shampoo": "spot_2", "mallow_pop": "spot_3"}
    assert all(r["placed"] is True for r in chosen.values())
    failures = result["failures"]
    assert any("/shampoo/" in f and "spot_1/is_free" in f and "'glue_bottle'" in f
               for f in failures)
    # The F/T-only PlaceNet of the first attempt topples the shampoo; the retry places it.
    assert any("/shampoo/" in f and "/first/attempt/check_placement: object toppled" in f
               for f in failures)


def test_tidy_if_free_skips_an_object_when_no_spot_is_free() -> None:
    def clutter(loaded: LoadedTree, world: SimWorld, runner: Runner) -> None:
        world.put_on_table("cheez_it", FREE_SPOTS["spot_2"])

    trial = run_trial(TrialSpec(tree=TIDY_IF_FREE, nodes=ideal(TIDY_IF_FREE)), hooks=[clutter])
    result = json.loads(trial.result.to_json())
    assert result["status"] == "SUCCESS", result["failure_reason"]
    records = {name: per_object(result, name)
               for name in ("glue_bottle", "shampoo", "mallow_pop")}
    assert records["glue_bottle"]["spot_name"] == "spot_1"
    assert records["shampoo"]["spot_name"] == "spot_3"  # spot_2 holds the Cheez-It box
    assert records["mallow_pop"]["outcome"] == "skipped"
    assert "placed" not in records["mallow_pop"]
    assert result["blackboard"]["/objects_upright"] == 3  # two placed + the Cheez-It box


# ---------------------------------------------------------------------- the pre-place move
def move_tree(target: list[float], *, height_offset: float = 0.0) -> py_trees.behaviour.Behaviour:
    blackboard.reset()
    root = py_trees.composites.Sequence(name="trial", memory=True)
    root.add_children([
        SimHandover(name="handover", bindings={"object": Literal("cylinder"),
                                               "in_hand_deg": Literal(20.0),
                                               "arm_pose": Literal("D")}),
        MoveAbove(name="move", bindings={"target": Literal(target),
                                         "height_offset": Literal(height_offset)}),
    ])
    return root


class GraspPath:
    """Observer: the grasp point while the move runs."""

    def __init__(self, root: py_trees.behaviour.Behaviour) -> None:
        self.move = root.children[1]
        self.points: list[np.ndarray] = []

    def __call__(self, tree: object, robot: SimWorld, tick: int) -> None:
        if self.move.status is Status.RUNNING:
            self.points.append(robot.gripper_pose().position)


def test_move_above_carries_the_object_level_along_the_line(world: SimWorld) -> None:
    root = move_tree([0.70, 0.10], height_offset=0.03)
    path = GraspPath(root)
    start: dict[str, Any] = {}

    def at_start(tree: object, robot: SimWorld, tick: int) -> None:
        if not start and root.children[0].status is Status.SUCCESS:
            start.update(pose=robot.gripper_pose(), torso=robot.torso_position(),
                         in_hand=robot.object_in_gripper())

    result = run_tree(root, world, observers=[at_start, path])
    assert result.status == "SUCCESS", result.failure_reason
    pose = world.gripper_pose()
    goal = np.array([0.70, 0.10, start["pose"].position[2] + 0.03])
    assert np.linalg.norm(pose.position - goal) < 0.005
    assert np.degrees(rotation_angle(pose.rotation, start["pose"].rotation)) < 1.0
    assert abs(world.torso_position() - start["torso"]) < 0.001
    in_hand = world.object_in_gripper()
    assert np.linalg.norm(in_hand.position - start["in_hand"].position) < 0.003  # not slipped
    # Waypoint IK: the grasp point stays on the straight line to the goal (one joint-space
    # interpolation straight to the goal strays 13 mm from it on this move).
    assert len(path.points) > 100
    line = goal - start["pose"].position
    offsets = [p - start["pose"].position for p in path.points]
    off_line = [np.linalg.norm(o - (o @ line) / (line @ line) * line) for o in offsets]
    assert max(off_line) < 0.005


def test_move_above_an_unreachable_spot_fails_with_a_reason(world: SimWorld) -> None:
    result = run_tree(move_tree([1.60, 0.0]), world)
    assert result.status == "FAILURE"
    assert "trial/move: table location (1.600, 0.000) is unreachable" in result.failure_reason
    assert "no IK solution" in result.failure_reason
    assert world.object_gripper_contact()  # nothing moved: the object is still held


def test_move_above_refuses_a_target_that_is_not_x_y(world: SimWorld) -> None:
    result = run_tree(move_tree([0.6, 0.1, 0.9]), world)
    assert result.status == "FAILURE"
    assert "target must be a table location x;y" in result.failure_reason


def test_spot_is_free_sees_objects_left_on_the_table() -> None:
    world = SimWorld(seed=0)
    try:
        world.put_on_table("cuboid", (0.70, 0.20))
        world.advance(0.5)
        assert [s.name for s in world.object_states()] == ["cuboid"]
        assert world.object_states()[0].on_table and world.object_states()[0].tilt_rad < 0.01
        blackboard.reset()
        taken = SpotIsFree(name="taken", bindings={"target": Literal([0.75, 0.20])})
        free = SpotIsFree(name="free", bindings={"target": Literal([0.70, -0.10])})
        for spot in (taken, free):
            spot.setup(robot=world, world=world)
            spot.tick_once()
        assert free.status is Status.SUCCESS
        assert taken.status is Status.FAILURE
        assert "occupied: 'cuboid' is 2.5 cm from it" in blackboard.failure_reason()
    finally:
        world.close()
