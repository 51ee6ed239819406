"""The ground-truth placement check: placed = on the table, out of the gripper, upright.

Each rule from both sides on synthetic inputs (sim_world.behaviours.placement_verdict), then the
node in the real world for the case a trial reaches without a fault: an object still held.
"""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest

from placing_bt.runner import Runner
from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.base import Literal
from sim_world.behaviours import (
    MAX_RELEASE_HEIGHT,
    CheckPlacement,
    PlacementVerdict,
    SimHandover,
    placement_verdict,
    tilt_from_normal,
)
from sim_world.world import SimWorld

UPRIGHT = dict(on_table=True, held=False, max_tilt_deg=10.0)


def test_an_upright_released_object_on_the_table_is_placed() -> None:
    verdict = placement_verdict(tilt_rad=math.radians(2.0), **UPRIGHT)
    assert verdict.placed is True and verdict.outcome == "placed"
    assert "2.0 deg" in verdict.reason


@pytest.mark.parametrize("tilt_deg,placed", [(0.0, True), (9.0, True), (9.99, True),
                                             (10.0, True), (10.01, False), (11.0, False),
                                             (90.0, False)])
def test_the_tilt_limit_is_10_degrees_inclusive(tilt_deg: float, placed: bool) -> None:
    verdict = placement_verdict(tilt_rad=math.radians(tilt_deg), **UPRIGHT)
    assert verdict.placed is placed
    assert verdict.outcome == ("placed" if placed else "toppled")


def test_a_toppled_reason_names_the_tilt_and_the_limit() -> None:
    verdict = placement_verdict(tilt_rad=math.radians(11.0), **UPRIGHT)
    assert verdict.reason == "object toppled: tilt 11.0 deg > 10 deg"


def test_the_tilt_limit_is_the_port_not_a_constant() -> None:
    assert placement_verdict(tilt_rad=math.radians(15.0), on_table=True, held=False,
                             max_tilt_deg=20.0).placed
    assert not placement_verdict(tilt_rad=math.radians(5.0), on_table=True, held=False,
                                 max_tilt_deg=4.0).placed


def test_a_held_object_is_not_placed_even_upright_on_the_table() -> None:
    verdict = placement_verdict(on_table=True, held=True, tilt_rad=0.0, max_tilt_deg=10.0)
    assert verdict.placed is False and verdict.outcome == "held"
    assert verdict.reason == "object still touches the gripper (tilt 0.0 deg)"


def test_an_object_off_the_table_is_not_placed_even_upright() -> None:
    verdict = placement_verdict(on_table=False, held=False, tilt_rad=0.0, max_tilt_deg=10.0)
    assert verdict.placed is False and verdict.outcome == "off_table"
    assert verdict.reason == "object is not on the table (dropped beside it?)"


def test_held_is_reported_before_off_table_and_toppled() -> None:
    verdict = placement_verdict(on_table=False, held=True, tilt_rad=math.radians(45.0),
                                max_tilt_deg=10.0)
    assert verdict.outcome == "held"
    verdict = placement_verdict(on_table=False, held=False, tilt_rad=math.radians(45.0),
                                max_tilt_deg=10.0)
    assert verdict.outcome == "off_table"


@pytest.mark.parametrize("height_m,placed", [(None, True), (0.0, True), (0.005, True),
                                              (0.010, True), (0.0101, False), (0.05, False)])
def test_a_release_above_10_mm_is_a_drop(height_m: float | None, placed: bool) -> None:
    verdict = placement_verdict(tilt_rad=0.0, release_height=height_m, **UPRIGHT)
    assert verdict.placed is placed
    assert verdict.outcome == ("placed" if placed else "dropped")


def test_a_drop_is_reported_first_with_its_height() -> None:
    verdict = placement_verdict(on_table=False, held=True, tilt_rad=1.0, max_tilt_deg=10.0,
                                release_height=0.05)
    assert verdict == PlacementVerdict(False, "dropped", "object dropped: released 50 mm above "
                                       "the table (a placement releases at most 10 mm above it)")
    assert placement_verdict(tilt_rad=0.0, release_height=0.02, max_release_height=0.03,
                             **UPRIGHT).placed is True
    custom = placement_verdict(tilt_rad=0.0, release_height=0.0145, max_release_height=0.0125,
                               **UPRIGHT)
    assert custom.reason == ("object dropped: released 14 mm above the table (a placement "
                             "releases at most 12 mm above it)")  # mm, rounded
    assert CheckPlacement.MAX_RELEASE_HEIGHT == MAX_RELEASE_HEIGHT == 0.010


@pytest.mark.parametrize("normal,deg", [((0.0, 0.0, 1.0), 0.0), ((1.0, 0.0, 0.0), 90.0),
                                        ((0.0, 0.0, -1.0), 180.0),
                                        ((0.0, math.sin(0.2), math.cos(0.2)), math.degrees(0.2)),
                                        # rounding past +-1 is clipped, not NaN:
                                        ((0.0, 0.0, 1.0 + 1e-12), 0.0),
                                        ((0.0, 0.0, -1.0 - 1e-12), 180.0)])
def test_tilt_is_the_angle_of_the_placing_normal_to_world_up(normal: tuple[float, ...],
                                                            deg: float) -> None:
    assert math.degrees(tilt_from_normal(np.asarray(normal))) == pytest.approx(deg, abs=1e-6)


def test_a_still_held_object_fails_the_check_in_the_real_world(world: SimWorld) -> None:
    """Handover, then the check without a release: upright above the table, in the gripper."""
    blackboard.reset()
    root = py_trees.composites.Sequence(name="trial", memory=True)
    root.add_children([
        SimHandover(name="handover", bindings={"object": Literal("cylinder")}),
        CheckPlacement(name="check", bindings={"settle": Literal(0.1)}),
    ])
    runner = Runner(root=root, robot=world, setup_kwargs={"world": world}, max_sim_time=5.0)
    runner.setup()
    result = runner.run()
    assert result.status == "FAILURE"
    assert "trial/check" in result.failure_reason
    assert "still touches the gripper" in result.failure_reason
    assert py_trees.blackboard.Blackboard.get("/placement_success") is False
