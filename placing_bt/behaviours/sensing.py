"""Sensor checks every phase shares: a frame no node may use, and a sensor that went stale.

A NaN, wrongly shaped or frozen tactile stream is a sensor fault: the node that reads it
fails with that reason instead of estimating or detecting from it (never a silent wrong value).
"""

from __future__ import annotations

import numpy as np

from placing_bt.robot import Robot, TactileFrame
from py_trees_btcpp.nodes.base import NodeFailure

STALE_TICKS = 5  # identical stamps in a row before the sensor counts as stale


def checked_frame(frame: TactileFrame) -> TactileFrame:
    """Refuse a frame that no estimator or detector may use (never a silent wrong value)."""
    if frame.pressure.shape != (2, 16, 16):
        raise NodeFailure(f"tactile frame has shape {frame.pressure.shape}, expected (2, 16, 16)")
    if not np.all(np.isfinite(frame.pressure)):
        raise NodeFailure("tactile frame contains NaN/inf values (sensor fault)")
    return frame


class StaleWatch:
    """Counts ticks on which the sensor stamp did not advance."""

    def __init__(self) -> None:
        self.last: float | None = None
        self.repeats = 0

    def check(self, stamp: float) -> None:
        self.repeats = self.repeats + 1 if stamp == self.last else 0
        self.last = stamp
        if self.repeats >= STALE_TICKS:
            raise NodeFailure(f"tactile frames are stale: stamp {stamp:.3f} s repeated "
                              f"{self.repeats} ticks (sensor fault)")


class FrameCollector:
    """Collects fresh, vetted tactile frames (and the wrench read with each) tick by tick:
    a repeated stamp is not counted twice, a NaN or stale stream raises NodeFailure."""

    def __init__(self) -> None:
        self.frames: list[np.ndarray] = []
        self.wrenches: list[np.ndarray] = []
        self._stale = StaleWatch()

    def collect(self, robot: Robot) -> int:
        """Take this tick's sample if it is new; returns how many frames are collected."""
        frame = checked_frame(robot.tactile())
        self._stale.check(frame.stamp)
        if self._stale.repeats == 0:
            self.frames.append(frame.pressure)
            self.wrenches.append(np.asarray(robot.wrench(), dtype=float))
        return len(self.frames)
