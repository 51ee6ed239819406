"""The simulated world's 100 Hz sensor sample: what one instant captures, and the tactile frame
and the wrist wrench computed from it when they are first read.

Rules:
- at each sample instant the world captures the gripper's contact points, the pads' and the
  grasp frame's link states, the held object's pose, and every random draw the frame and the
  wrench take (the pads' noise and loading clocks, ``MyrmexPads.draw``; the F/T noise), in the
  order of the instants;
- the frame and the wrench are computed from the capture when first read, then kept; an
  unread one is never computed;
- so a frame or a wrench is the same, bit for bit, whenever it is read and whichever of the
  others were read.

A campaign's trial reads about a third of its frames (the estimator's window, the contact
detector's descent); a recording reads every one.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet

from placing_bt.robot import Pose, TactileFrame
from sim_world.contact_loads import gripper_wrench, pad_forces
from sim_world.myrmex import DistanceFn, FrameDraws, MyrmexPads, PadState
from sim_world.object_bodies import OBJECT_GROUP
from sim_world.objects import ObjectSpec


def pad_states(contacts: list[tuple], links: Sequence[tuple], *, pad_links: Sequence[int],
               object_id: int | None) -> tuple[PadState, PadState]:
    """Both pads' poses (``links``: their ``getLinkStates`` rows, in ``pad_links``' order) and
    their loads from the ``getContactPoints`` rows ``contacts`` (the object's, ``object_id``;
    anything else pressing a pad is an edge contact)."""
    states = []
    for link, state in zip(pad_links, links, strict=True):
        rotation = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        normal, tangential, shear = pad_forces(contacts, link, object_id)
        edge = tuple((np.asarray(p[5]), p[9]) for p in contacts
                     if p[3] == link and p[2] != object_id and p[9] > 0.0)
        states.append(PadState(np.array(state[4]), rotation, normal, tangential, shear, edge))
    return tuple(states)  # type: ignore[return-value]


def pad_normal_forces(contacts: list[tuple], *, pad_links: Sequence[int],
                      object_id: int | None) -> tuple[float, float]:
    """Each pad's normal force from the object, N: ``pad_states``' ``normal_force``, summed
    in the same order (the same bits), without the rest of the pads' states."""
    return tuple(sum(p[9] for p in contacts if p[3] == link and p[2] == object_id)
                 for link in pad_links)  # type: ignore[return-value]


def object_distance(bullet: Any, object_id: int | None,
                    spec: ObjectSpec | None) -> DistanceFn:
    """The pads' ``DistanceFn`` against the object ``object_id`` (of ``spec``) where it is at
    this instant: its pose is taken now, so the function may be called later. A mesh object's
    distances are rays cast against the live world, so they must be taken at once."""
    if object_id is None or spec is None:
        return _no_object
    if spec.shape == "mesh":
        return functools.partial(_ray_distance, bullet, object_id)
    position, orientation = bullet.getBasePositionAndOrientation(object_id)

    def distance(points: np.ndarray, _inward: np.ndarray) -> np.ndarray:
        # The object's frame from the pose taken above, worked out only if called.
        rotation = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        origin = np.asarray(position) - rotation @ np.asarray(spec.com_offset)
        return spec.signed_distance((points - origin) @ rotation)

    return distance


def _no_object(points: np.ndarray, _inward: np.ndarray) -> np.ndarray:
    """The ``DistanceFn`` with nothing in the hand: every taxel infinitely far."""
    return np.full(len(points), np.inf)


def _ray_distance(bullet: Any, object_id: int, points: np.ndarray,
                  inward: np.ndarray) -> np.ndarray:
    """Mesh objects: rays from 1 mm behind the pad face to 6 mm in front of it."""
    behind, reach = 0.001, 0.006
    inward = np.repeat(inward, len(points) // len(inward), axis=0)  # one normal per pad
    starts = points - behind * inward
    ends = points + reach * inward
    hits = bullet.rayTestBatch(starts.tolist(), ends.tolist(), collisionFilterMask=OBJECT_GROUP)
    distance = np.full(len(points), np.inf)
    for index, hit in enumerate(hits):
        if hit[0] == object_id:
            distance[index] = hit[2] * (behind + reach) - behind
    return distance


def link_pose(state: tuple) -> Pose:
    """The link frame of a ``getLinkState(s)`` row (world)."""
    rotation = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
    return Pose(np.array(state[4]), rotation)


@dataclass
class Sample:
    """One sample instant's capture; ``frame()`` and ``wrench()`` compute on first read.

    ``links`` are the ``getLinkStates`` rows of both pads then the grasp frame;
    ``wrench_noise`` the F/T noise drawn at the instant (None without); ``tare`` what the
    wrench subtracts."""

    stamp: float
    contacts: list[tuple]
    links: Sequence[tuple]
    pad_links: tuple[int, int]
    object_id: int | None
    model: MyrmexPads
    draws: FrameDraws
    distance: DistanceFn
    wrench_noise: np.ndarray | None
    tare: np.ndarray
    _frame: TactileFrame | None = None
    _wrench: np.ndarray | None = None

    def pads(self) -> tuple[PadState, PadState]:
        return pad_states(self.contacts, self.links[:2], pad_links=self.pad_links,
                          object_id=self.object_id)

    @property
    def frame_computed(self) -> bool:
        return self._frame is not None

    def frame(self) -> TactileFrame:
        if self._frame is None:
            output = self.model.render(self.pads(), self.distance, self.draws)
            self._frame = TactileFrame(stamp=self.stamp, pressure=output.pressure,
                                       raw=output.raw)
        return self._frame

    def keep_frame(self, frame: TactileFrame) -> None:
        """Read ``frame`` from now on (a sensor hook's)."""
        self._frame = frame

    def keep_wrench(self, wrench: np.ndarray) -> None:
        """Read ``wrench`` from now on (a wrench hook's, or the zeros of a fresh tare)."""
        self._wrench = wrench

    def wrench(self) -> np.ndarray:
        if self._wrench is None:
            wrench = gripper_wrench(self.contacts, link_pose(self.links[2]))
            if self.wrench_noise is not None:
                wrench = wrench + self.wrench_noise
            self._wrench = wrench - self.tare
        return self._wrench
