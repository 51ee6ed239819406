"""The typed blackboard schema: every well-known key, its type and who writes it.

Nodes write through their output ports; every write is checked against the bounds of a value
(``value_bounds``: 64-bit integers, strings of at most 1 MiB), and a write to a key named here
against its type (shape, finiteness), so a NaN estimate or a wrongly shaped matrix fails at the
node that wrote it, not three phases later. Keys not listed here are free-form (user trees may
add them).

Two keys live at the root of the blackboard, outside every subtree scope:
``/failure_reason`` (the last failure: "node/path: why") and ``/failures`` (all of them, in order).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import py_trees

from placing_bt import value_bounds

FAILURE_REASON = "/failure_reason"
FAILURES = "/failures"


class BlackboardTypeError(TypeError):
    """A value written to a schema key does not have the key's type."""


@dataclass(frozen=True)
class KeySpec:
    kind: str  # "matrix3" | "vector3" | "vector" | "float" | "bool" | "str" | "dict"
    description: str
    writer: str


SCHEMA: dict[str, KeySpec] = {
    "R_gripper_placing": KeySpec("matrix3", "estimated placing frame in the gripper frame",
                                 "EstimatePlacingNormal"),
    "placing_normal_gripper": KeySpec("vector3", "estimated placing normal, gripper frame",
                                      "EstimatePlacingNormal"),
    "placing_normal_world": KeySpec("vector3", "estimated placing normal, world frame",
                                    "EstimatePlacingNormal"),
    "estimate_valid": KeySpec("bool", "whether the estimator produced an estimate",
                              "EstimatePlacingNormal"),
    "correction_axis": KeySpec("vector3", "corrective rotation axis a = z_p x z_s (gripper)",
                               "ComputeCorrection"),
    "correction_angle": KeySpec("float", "corrective rotation angle acos(z_p . z_s), rad",
                                "ComputeCorrection"),
    "R_world_gripper_target": KeySpec("matrix3", "gripper orientation after the correction",
                                      "ComputeCorrection"),
    "ik_solution": KeySpec("vector", "torso + 7 arm joints of the chosen IK solution",
                           "SolveReorientationIK"),
    "ik_report": KeySpec("dict", "per-seed IK errors, the chosen seed, fallback use",
                         "SolveReorientationIK"),
    "contact_reference": KeySpec("dict", "calibrated tactile / F/T reference",
                                 "CalibrateContact"),
    "contact_time": KeySpec("float", "robot time at which contact was detected",
                            "DescendUntilContact"),
    "placement_success": KeySpec("bool", "ground-truth placement success", "CheckPlacement"),
    "final_tilt_rad": KeySpec("float", "placing normal's angle to world up after release",
                              "CheckPlacement"),
    "angular_error_rad": KeySpec("float", "estimated vs true placing normal at estimation",
                                 "CheckPlacement"),
}


def leaf_name(key: str) -> str:
    return key.rsplit("/", 1)[-1]


def validate(key: str, value: Any) -> Any:
    """Check ``value`` against the bounds of every value (64-bit integers, strings of at most
    ``value_bounds.MAX_STRING_CHARS`` characters) and against the schema entry of ``key`` (by
    its leaf name); return it."""
    out_of_bounds = value_bounds.problem(value)
    if out_of_bounds:
        raise BlackboardTypeError(f"blackboard key '{key}': {out_of_bounds}")
    spec = SCHEMA.get(leaf_name(key))
    if spec is None or value is None:
        return value
    problem = _problem(spec.kind, value)
    if problem:
        raise BlackboardTypeError(f"blackboard key '{key}' ({spec.kind}): {problem}")
    return value


def _problem(kind: str, value: Any) -> str:
    if kind in ("matrix3", "vector3", "vector"):
        array = np.asarray(value)
        shape = {"matrix3": (3, 3), "vector3": (3,)}.get(kind)
        if shape and array.shape != shape:
            return f"expected shape {shape}, got {array.shape}"
        if not np.issubdtype(array.dtype, np.number) or not np.all(np.isfinite(array)):
            return "values must be finite numbers"
        return ""
    python_type = {"float": (float, int), "bool": (bool, np.bool_), "str": (str,),
                   "dict": (dict,)}[kind]
    if not isinstance(value, python_type):
        return f"expected {kind}, got {type(value).__name__}"
    if kind == "float" and not np.isfinite(value):
        return "value must be finite"
    return ""


# How often each key was written (BT.CPP's entry sequence_id), for SkipUnlessUpdated & co.
_SEQUENCE: dict[str, int] = {}


def mark_written(key: str) -> None:
    """Note a write of ``key`` (every port write and script assignment calls this)."""
    _SEQUENCE[key] = _SEQUENCE.get(key, 0) + 1


def sequence_id(key: str) -> int:
    """How often ``key`` was written since the last reset; 0 when it does not exist."""
    if not py_trees.blackboard.Blackboard.exists(key):
        return 0
    return _SEQUENCE.get(key, 1)


def unset(key: str) -> None:
    """Remove ``key`` (BT.CPP UnsetBlackboard); nothing happens if it does not exist."""
    py_trees.blackboard.Blackboard.unset(key)
    _SEQUENCE.pop(key, None)


def reset() -> None:
    """Forget every key (py_trees keeps one store per process)."""
    py_trees.blackboard.Blackboard.clear()
    _SEQUENCE.clear()
    py_trees.blackboard.Blackboard.set(FAILURES, [])


def record_failure(reason: str) -> None:
    py_trees.blackboard.Blackboard.set(FAILURE_REASON, reason)
    failures = _get(FAILURES) or []
    py_trees.blackboard.Blackboard.set(FAILURES, [*failures, reason])


def failure_reason() -> str | None:
    return _get(FAILURE_REASON)


def _get(key: str) -> Any:
    try:
        return py_trees.blackboard.Blackboard.get(key)
    except KeyError:
        return None
