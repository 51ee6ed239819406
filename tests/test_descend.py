"""Phase 3 against the real world: the descent stops at the table, or fails with a reason."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from placing_bt.behaviours.descend import CalibrateContact, DescendUntilContact
from placing_bt.runner import Runner
from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.base import Literal
from sim_world.behaviours import SimHandover
from sim_world.world import SimWorld
from sim_world.world_config import TableConfig, WorldConfig


def descent_tree(*, name: str, angle: float, pose: int, detector: str,
                 timeout: float = 15.0) -> py_trees.behaviour.Behaviour:
    blackboard.reset()
    root = py_trees.composites.Sequence(name="trial", memory=True)
    root.add_children([
        SimHandover(name="handover", bindings={"object": Literal(name),
                                               "in_hand_deg": Literal(angle),
                                               "arm_pose": Literal(str(pose))}),
        CalibrateContact(name="calibrate"),
        DescendUntilContact(name="descend", bindings={"detector": Literal(detector),
                                                      "timeout": Literal(timeout)}),
    ])
    return root


class FirstContact:
    """Observer: the torso height at the first true object-table contact."""

    def __init__(self) -> None:
        self.torso: float | None = None
        self.time: float | None = None

    def __call__(self, tree: object, robot: SimWorld, tick: int) -> None:
        if self.torso is None and robot.object_table_contact():
            self.torso, self.time = robot.torso_position(), robot.time()


@pytest.mark.parametrize("detector", ["tactile", "ft"])
@pytest.mark.parametrize("name,pose", [("cylinder", 0), ("cuboid", 2), ("tabasco", 4),
                                       ("pringles", 1)])
def test_descent_stops_within_5_mm_of_first_contact(world: SimWorld, detector: str,
                                                    name: str, pose: int) -> None:
    root = descent_tree(name=name, angle=0.0, pose=pose, detector=detector)
    contact = FirstContact()
    runner = Runner(root=root, robot=world, setup_kwargs={"world": world},
                    observers=[contact], max_sim_time=20.0)
    runner.setup()
    result = runner.run()
    assert result.status == "SUCCESS", result.failure_reason
    assert contact.torso is not None, "the object touched the table"
    # The observer sees contact after the tick that read the sample; the detector fires on
    # the first sample taken after it: lag = detection tick - first contact tick.
    lag = py_trees.blackboard.Blackboard.get("/contact_time") - contact.time
    assert -1e-9 <= lag <= (0.030 if detector == "tactile" else 0.010) + 1e-9, f"lag {lag:.3f} s"
    world.advance(0.3)  # the stop command must hold: the torso does not creep on
    assert abs(world.torso_position() - contact.torso) < 0.005


def test_descent_without_table_fails_at_the_lower_limit() -> None:
    world = SimWorld(seed=1, config=WorldConfig(table=TableConfig(present=False)))
    root = descent_tree(name="cuboid", angle=0.0, pose=0, detector="tactile", timeout=30.0)
    runner = Runner(root=root, robot=world, setup_kwargs={"world": world}, max_sim_time=40.0)
    runner.setup()
    result = runner.run()
    assert result.status == "FAILURE"
    assert "trial/descend" in result.failure_reason
    assert "no table contact" in result.failure_reason and "lower limit" in result.failure_reason
    assert world.torso_position() < 0.01
    assert world.object_gripper_contact(), "the gripper keeps holding the object"
    world.close()


def test_descent_timeout_is_a_failure_and_stops_the_torso(world: SimWorld) -> None:
    root = descent_tree(name="cylinder", angle=0.0, pose=0, detector="tactile", timeout=0.5)
    runner = Runner(root=root, robot=world, setup_kwargs={"world": world})
    runner.setup()
    result = runner.run()
    assert result.status == "FAILURE" and "timeout" in result.failure_reason
    z = world.torso_position()
    world.advance(0.5)
    assert abs(world.torso_position() - z) < 0.002


def test_nan_tactile_frames_fail_the_descent_with_a_reason(world: SimWorld) -> None:
    def nan_after_calibration(sim: SimWorld, frame):  # a sensor fault mid-descent
        if sim.time() > start + 1.4:
            return type(frame)(frame.stamp, np.full_like(frame.pressure, np.nan), frame.raw)
        return frame

    start = world.time()
    world.sensor_hooks.append(nan_after_calibration)
    try:
        root = descent_tree(name="cylinder", angle=0.0, pose=0, detector="tactile")
        runner = Runner(root=root, robot=world, setup_kwargs={"world": world})
        runner.setup()
        result = runner.run()
    finally:
        world.sensor_hooks.clear()
    assert result.status == "FAILURE"
    assert "NaN" in result.failure_reason and "sensor fault" in result.failure_reason
    assert root.children[-1].status is Status.FAILURE
