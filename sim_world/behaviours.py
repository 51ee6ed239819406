"""Sim-only tree nodes: the handover that starts a trial, the ground-truth placement check and,
for household tasks, the spot check (SpotIsFree), per-object records and the table check.

They need the simulated world itself (``setup(world=...)``), not just the Robot protocol, and
register into the same palette as the executive's behaviours.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from py_trees.common import Status

from py_trees_btcpp.nodes.base import NodeFailure, PortedBehaviour
from py_trees_btcpp.ports import SEED_RANGE, Range, at_least, input_port, output_port, positive
from py_trees_btcpp.registry import register
from sim_world.physics_settings import DEFAULT_PHYSICS, PHYSICS
from sim_world.sensor_profiles import DEFAULT_PROFILE, PROFILES
from sim_world.world import (
    MAX_IN_HAND_DEG,
    HandoverError,
    HandoverSpec,
    SimWorld,
    load_placing_poses,
)

MAX_RELEASE_HEIGHT = 0.010  # m: a release from higher up is a drop, not a placement


@dataclass(frozen=True)
class PlacementVerdict:
    """The ground-truth judgement of one placement: ``outcome`` is placed, dropped, held,
    off_table or toppled; ``reason`` says it in words."""

    placed: bool
    outcome: str
    reason: str


def tilt_from_normal(normal: np.ndarray) -> float:
    """Angle (rad) between a unit placing normal in the world frame and world up."""
    return float(np.arccos(np.clip(normal[2], -1.0, 1.0)))


def placement_verdict(*, on_table: bool, held: bool, tilt_rad: float, max_tilt_deg: float,
                      release_height: float | None = None,
                      max_release_height: float = MAX_RELEASE_HEIGHT) -> PlacementVerdict:
    """Placed = released at most ``max_release_height`` above the table (None: not judged),
    on the table, out of the gripper and tilted at most ``max_tilt_deg``.

    The first failing rule names the outcome, in this order: dropped from higher up, still
    held (an object in the gripper is never placed, even upright on the table), not on the
    table, toppled.
    """
    deg = float(np.degrees(tilt_rad))
    if release_height is not None and release_height > max_release_height:
        return PlacementVerdict(False, "dropped", f"object dropped: released "
                                f"{release_height * 1000:.0f} mm above the table (a placement "
                                f"releases at most {max_release_height * 1000:.0f} mm above it)")
    if held:
        return PlacementVerdict(False, "held", f"object still touches the gripper (tilt "
                                f"{deg:.1f} deg)")
    if not on_table:
        return PlacementVerdict(False, "off_table",
                                "object is not on the table (dropped beside it?)")
    if tilt_rad > np.radians(max_tilt_deg):
        return PlacementVerdict(False, "toppled", f"object toppled: tilt {deg:.1f} deg > "
                                f"{max_tilt_deg:.0f} deg")
    return PlacementVerdict(True, "placed", f"upright, tilt {deg:.1f} deg")


class _SimNode(PortedBehaviour):
    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.world: SimWorld | None = kwargs.get("world", getattr(self, "world", None))

    def require_world(self) -> SimWorld:
        if self.world is None:
            raise NodeFailure("sim-only node: call tree.setup(world=SimWorld(...))")
        return self.world


@functools.cache
def _catalogue_names() -> tuple[str, ...]:
    from sim_world.objects import load_catalogue

    return tuple(sorted(load_catalogue()))


@functools.cache
def _pose_names() -> tuple[str, ...]:
    return tuple(load_placing_poses())


def _catalogue_problem(name: str) -> str | None:
    names = _catalogue_names()
    return None if name in names else (f"unknown object {name!r}; the catalogue has "
                                       f"{', '.join(names)}")


def _pose_problem(pose: str) -> str | None:
    names = _pose_names()
    if pose in names or (pose.isdigit() and int(pose) < len(names)):
        return None
    return (f"unknown placing pose {pose!r}: a name ({', '.join(names)}) or an index "
            f"0..{len(names) - 1}")


MAX_OFFSET = 0.1  # m along the approach axis: beyond it the object misses the pads


def _offset_problem(offset: float) -> str | None:
    if offset == 999.0 or abs(offset) <= MAX_OFFSET:
        return None
    return f"{offset:g} m is outside the allowed range [-{MAX_OFFSET}, {MAX_OFFSET}] m (or 999)"


@register
class SimHandover(_SimNode):
    """A person hands the object over: arm to ``arm_pose``, object in the open hand at
    ``in_hand_deg`` about the pad normal and ``offset`` along the approach axis, fingers close
    under force control, the object settles. ``sensor`` picks the sensor-and-grasp profile
    (docs/SENSOR_MODEL.md): how the pads read and how the person's handover varies; ``physics``
    the physics settings (sim_world/physics_settings.py; a change rebuilds the world first).

    - RUNNING while the fingers close and the object settles (~0.75 s).
    - SUCCESS once it is held between both pads.
    - FAILURE for an unknown object or pose, an angle out of range, an object that would hit
      the palm, or a drop.
    """

    PHASE = "handover"
    PORTS = (
        input_port("object", str, "cylinder", "catalogue name of the object",
                   check=_catalogue_problem),
        input_port("in_hand_deg", float, 0.0, "in-hand rotation about the pad normal, deg",
                   range=Range(-MAX_IN_HAND_DEG, MAX_IN_HAND_DEG, "deg")),
        input_port("arm_pose", str, "0", "placing pose name or index", check=_pose_problem),
        input_port("offset", float, 999.0, "offset along the approach axis, m (999 = default)",
                   check=_offset_problem),
        input_port("seed", int, 0, "seed of the sensor noise for this trial", range=SEED_RANGE),
        input_port("sensor", str, DEFAULT_PROFILE, "sensor-and-grasp profile",
                   choices=tuple(PROFILES)),
        input_port("physics", str, DEFAULT_PHYSICS, "physics settings (reference: the "
                   "published tables'; fast: opt-in)", choices=tuple(PHYSICS)),
    )

    def start(self) -> None:
        offset = self.get("offset")
        spec = HandoverSpec(object=self.get("object"), in_hand_deg=self.get("in_hand_deg"),
                            offset=None if offset == 999.0 else offset,
                            arm_pose=self.get("arm_pose"), seed=self.get("seed"),
                            sensor=self.get("sensor"), physics=self.get("physics"))
        try:
            self.require_world().start_handover(spec, gripper=self.robot)
        except HandoverError as error:
            raise NodeFailure(str(error)) from None

    def step(self) -> Status:
        state = self.require_world().handover_state
        if state == "held":
            return Status.SUCCESS
        if state == "dropped":
            return self.fail(self.require_world().handover_failure)
        return Status.RUNNING


@register
class CheckPlacement(_SimNode):
    """Judge the trial from ground truth once the object has settled (docs/SIMULATION.md).

    - RUNNING for ``settle`` s.
    - SUCCESS when the gripper let go of the object at most ``MAX_RELEASE_HEIGHT`` (10 mm)
      above the table top, and it rests on the table, out of the gripper, its placing normal
      within ``max_tilt_deg`` of world up.
    - FAILURE otherwise, with the reason: dropped (released higher, whatever the object did
      next: landing upright from 5 cm is luck, not placing), still held, toppled, fell off.
    - Writes ``placement_success``, ``final_tilt_rad`` and ``release_height_m`` (the object's
      lowest point above the table top when the gripper was first commanded open; None if it
      never was).
    """

    PHASE = "check"
    MAX_RELEASE_HEIGHT = MAX_RELEASE_HEIGHT
    PORTS = (
        input_port("settle", float, 1.0, "settling time before judging, s",
                   range=Range(0.0, 60.0, "s")),
        input_port("max_tilt_deg", float, 10.0, "largest tilt counted as upright, deg",
                   range=Range(0.0, 90.0, "deg")),
        output_port("placement_success", bool, "ground-truth success"),
        output_port("final_tilt_rad", float, "placing normal vs world up after settling"),
        output_port("release_height_m", "any", "height above the table at the release, m"),
    )

    def start(self) -> None:
        self._t0 = self.require_world().time()

    def step(self) -> Status:
        world = self.require_world()
        if world.time() - self._t0 < self.get("settle"):
            return Status.RUNNING
        if world.object_id is None:
            return self.fail("no object in the world")
        tilt = tilt_from_normal(world.true_placing_normal_world())
        self.set("final_tilt_rad", tilt)
        height = world.release_height
        self.set("release_height_m", None if height is None else round(height, 4))
        verdict = placement_verdict(on_table=world.object_table_contact(),
                                    held=world.object_gripper_contact(), tilt_rad=tilt,
                                    max_tilt_deg=self.get("max_tilt_deg"),
                                    release_height=height,
                                    max_release_height=self.MAX_RELEASE_HEIGHT)
        self.set("placement_success", verdict.placed)
        if verdict.placed:
            self.feedback_message = verdict.reason
            return Status.SUCCESS
        return self.fail(verdict.reason)


# --- household tasks: several objects on one table ---------------------------------------------
def _xy(value: list[float], port: str) -> tuple[float, float]:
    target = np.asarray(value, dtype=float)
    if target.shape != (2,) or not np.all(np.isfinite(target)):
        raise NodeFailure(f"{port} must be a table location x;y (2 finite values), got "
                          f"{target.tolist()}")
    return float(target[0]), float(target[1])


@register
class SpotIsFree(_SimNode):
    """Whether a table location is free, from ground truth: nothing stands within ``radius``.

    - SUCCESS at once when no object outside the gripper (objects left on the table, or a
      released one) has its footprint (bounding box) within ``radius`` of ``target``.
    - FAILURE naming the nearest such object and its distance; FAILURE for a bad target.
    """

    PHASE = "check"
    CATEGORY = "Condition"
    PORTS = (
        input_port("target", list[float], description="table location x;y in the world, m"),
        input_port("radius", float, 0.07, "free radius around it, m", range=positive("m", 2.0)),
    )

    def step(self) -> Status:
        x, y = _xy(self.get("target"), "target")
        near = self.require_world().objects_near((x, y), self.get("radius"))
        if not near:
            self.feedback_message = f"({x:.2f}, {y:.2f}) is free"
            return Status.SUCCESS
        name, distance = near[0]
        return self.fail(f"spot ({x:.2f}, {y:.2f}) is occupied: '{name}' is "
                         f"{distance * 100:.1f} cm from it (free radius "
                         f"{self.get('radius') * 100:.0f} cm)")


@register
class RecordPlacement(_SimNode):
    """Record one object's placement from ground truth, and leave a placed object there.

    - SUCCESS at once when the current object rests on the table, out of the gripper, its
      placing normal within ``max_tilt_deg`` of world up and its frame within ``tolerance``
      of ``target``: the object is kept (``SimWorld.keep_object``), so the next handover brings
      a new object and this one stays simulated where it is.
    - FAILURE otherwise, with the reason (no object, still held, off the table, toppled, beside
      the spot). The object is not kept: the next handover removes it, as a person would take
      it back.
    - Writes ``placed``, ``outcome`` (placed | held | off_table | toppled | off_spot |
      no_object) and, when there is an object, ``xy_error_m`` and ``tilt_rad``.

    It judges at once: put it after ``CheckPlacement``, which lets the object settle.
    """

    PHASE = "check"
    PORTS = (
        input_port("target", list[float], description="the spot x;y the object belongs at, m"),
        input_port("tolerance", float, 0.04, "largest distance from the spot counted at it, m",
                   range=positive("m", 2.0)),
        input_port("max_tilt_deg", float, 10.0, "largest tilt counted as upright, deg",
                   range=Range(0.0, 90.0, "deg")),
        output_port("placed", bool, "the object stands upright at its spot"),
        output_port("outcome", str, "placed, held, off_table, toppled, off_spot, no_object"),
        output_port("xy_error_m", float, "object frame to the spot, horizontally, m"),
        output_port("tilt_rad", float, "placing normal vs world up"),
    )

    def step(self) -> Status:
        world = self.require_world()
        x, y = _xy(self.get("target"), "target")
        if world.object_id is None or world.object_spec is None:
            return self._record(False, "no_object", "no object to record")
        name = world.object_spec.name
        pose = world.object_pose()
        error = float(np.hypot(pose.position[0] - x, pose.position[1] - y))
        tilt = tilt_from_normal(world.true_placing_normal_world())
        self.set("xy_error_m", error)
        self.set("tilt_rad", tilt)
        where = f"'{name}' at ({x:.2f}, {y:.2f})"
        verdict = placement_verdict(on_table=world.object_table_contact(),
                                    held=world.object_gripper_contact(), tilt_rad=tilt,
                                    max_tilt_deg=self.get("max_tilt_deg"))
        if not verdict.placed:
            return self._record(False, verdict.outcome, f"{where}: {verdict.reason}")
        if error > self.get("tolerance"):
            return self._record(False, "off_spot", f"{where}: stands {error * 100:.1f} cm "
                                f"from the spot (tolerance {self.get('tolerance') * 100:.0f} cm)")
        world.keep_object()
        return self._record(True, "placed", f"{where}: placed, {error * 1000:.0f} mm from the "
                            f"spot, tilt {np.degrees(tilt):.1f} deg")

    def _record(self, placed: bool, outcome: str, why: str) -> Status:
        self.set("placed", placed)
        self.set("outcome", outcome)
        if placed:
            self.feedback_message = why
            return Status.SUCCESS
        return self.fail(why)


@register
class CheckTableObjects(_SimNode):
    """Judge the table at the end of a household task, from ground truth.

    - RUNNING for ``settle`` s.
    - SUCCESS when every object outside the gripper (those left on the table by
      ``RecordPlacement``, scenery, a released one) rests on the table upright (placing normal
      within ``max_tilt_deg``) and there are ``count`` of them (-1: any number): a later
      placement did not knock an earlier one over, a failed one does not lie there.
    - FAILURE naming the objects that toppled or left the table, or the count.
    - Writes ``objects_upright`` (upright on the table) either way.
    """

    PHASE = "check"
    PORTS = (
        input_port("count", int, -1, "objects expected on the table (-1 = any number)",
                   range=at_least(-1)),
        input_port("max_tilt_deg", float, 10.0, "largest tilt counted as upright, deg",
                   range=Range(0.0, 90.0, "deg")),
        input_port("settle", float, 0.0, "settling time before judging, s",
                   range=Range(0.0, 60.0, "s")),
        output_port("objects_upright", int, "objects standing upright on the table"),
    )

    def start(self) -> None:
        self._t0 = self.require_world().time()

    def step(self) -> Status:
        world = self.require_world()
        if world.time() - self._t0 < self.get("settle"):
            return Status.RUNNING
        limit = np.radians(self.get("max_tilt_deg"))
        states = world.object_states()
        wrong = [f"'{s.name}' " + ("is not on the table" if not s.on_table else
                                   f"toppled ({np.degrees(s.tilt_rad):.0f} deg)")
                 for s in states if not s.on_table or s.tilt_rad > limit]
        self.set("objects_upright", len(states) - len(wrong))
        if wrong:
            return self.fail(f"{len(wrong)} of {len(states)} objects outside the gripper are "
                             f"not upright on the table: {', '.join(wrong)}")
        count = self.get("count")
        if count != -1 and len(states) != count:
            return self.fail(f"{len(states)} objects stand on the table, expected {count}")
        self.feedback_message = f"{len(states)} objects upright on the table"
        return Status.SUCCESS
