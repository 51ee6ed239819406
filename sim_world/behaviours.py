"""Sim-only tree nodes: the handover that starts a trial and the ground-truth placement check.

They need the simulated world itself (``setup(world=...)``), not just the Robot protocol, and
register into the same palette as the executive's behaviours.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from py_trees.common import Status

from placing_bt.behaviours.base import NodeFailure, PortedBehaviour
from placing_bt.palette import register
from placing_bt.ports import input_port, output_port
from sim_world.world import HandoverError, HandoverSpec, SimWorld


class _SimNode(PortedBehaviour):
    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.world: SimWorld | None = kwargs.get("world", getattr(self, "world", None))

    def require_world(self) -> SimWorld:
        if self.world is None:
            raise NodeFailure("sim-only node: call tree.setup(world=SimWorld(...))")
        return self.world


@register
class SimHandover(_SimNode):
    """A person hands the object over: arm to ``arm_pose``, object in the open hand at
    ``in_hand_deg`` about the pad normal and ``offset`` along the approach axis, fingers close
    under force control, the object settles.

    - RUNNING while the fingers close and the object settles (~0.75 s).
    - SUCCESS once it is held between both pads.
    - FAILURE for an unknown object or pose, an angle out of range, an object that would hit
      the palm, or a drop.
    """

    PHASE = "handover"
    PORTS = (
        input_port("object", str, "cylinder", "catalogue name of the object"),
        input_port("in_hand_deg", float, 0.0, "in-hand rotation about the pad normal, deg"),
        input_port("arm_pose", str, "0", "placing pose name or index"),
        input_port("offset", float, 999.0, "offset along the approach axis, m (999 = default)"),
        input_port("seed", int, 0, "seed of the sensor noise for this trial"),
    )

    def start(self) -> None:
        offset = self.get("offset")
        spec = HandoverSpec(object=self.get("object"), in_hand_deg=self.get("in_hand_deg"),
                            offset=None if offset == 999.0 else offset,
                            arm_pose=self.get("arm_pose"), seed=self.get("seed"))
        try:
            self.require_world().start_handover(spec)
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
    """Judge the trial from ground truth once the object has settled (DESIGN.md decision 6).

    - RUNNING for ``settle`` s.
    - SUCCESS when the object rests on the table, out of the gripper, its placing normal
      within ``max_tilt_deg`` of world up.
    - FAILURE otherwise, with the reason (toppled, still held, fell off the table).
    - Writes ``placement_success`` and ``final_tilt_rad`` either way.
    """

    PHASE = "check"
    PORTS = (
        input_port("settle", float, 1.0, "settling time before judging, s"),
        input_port("max_tilt_deg", float, 10.0, "largest tilt counted as upright, deg"),
        output_port("placement_success", bool, "ground-truth success"),
        output_port("final_tilt_rad", float, "placing normal vs world up after settling"),
    )

    def start(self) -> None:
        self._t0 = self.require_world().time()

    def step(self) -> Status:
        world = self.require_world()
        if world.time() - self._t0 < self.get("settle"):
            return Status.RUNNING
        if world.object_id is None:
            return self.fail("no object in the world")
        normal = world.true_placing_normal_world()
        tilt = float(np.arccos(np.clip(normal[2], -1.0, 1.0)))
        self.set("final_tilt_rad", tilt)
        on_table = world.object_table_contact()
        held = world.object_gripper_contact()
        upright = tilt <= np.radians(self.get("max_tilt_deg"))
        success = on_table and upright and not held
        self.set("placement_success", bool(success))
        if success:
            self.feedback_message = f"upright, tilt {np.degrees(tilt):.1f} deg"
            return Status.SUCCESS
        if held:
            return self.fail(f"object still touches the gripper (tilt {np.degrees(tilt):.1f} "
                             "deg)")
        if not on_table:
            return self.fail("object is not on the table (dropped beside it?)")
        return self.fail(f"object toppled: tilt {np.degrees(tilt):.1f} deg > "
                         f"{self.get('max_tilt_deg'):.0f} deg")
