"""The placing skill's blackboard schema: every well-known key, its type and who writes it.

Importing this module adds the types to the engine's checked writes
(``py_trees_btcpp.blackboard.add_key_types``), so a NaN estimate or a wrongly shaped matrix
fails at the node that wrote it, not three phases later. Keys not listed here are free-form
(user trees may add them). ``placing_bt.behaviours`` imports it before any node.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from py_trees_btcpp.blackboard import KeyType, add_key_types


@dataclass(frozen=True)
class KeySpec:
    kind: str  # "matrix3" | "vector3" | "vector" | "float" | "bool" | "str" | "dict"
    description: str
    writer: str


_BACKEND_CHECK = "the robot backend's check (sim_world.behaviours.CheckPlacement)"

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
    "placement_success": KeySpec("bool", "ground-truth placement success", _BACKEND_CHECK),
    "final_tilt_rad": KeySpec("float", "placing normal's angle to world up after release",
                              _BACKEND_CHECK),
    "angular_error_rad": KeySpec("float", "estimated vs true placing normal at estimation",
                                 "EstimatePlacingNormal"),
}


def type_problem(kind: str, value: Any) -> str:
    """What is wrong with ``value`` as a value of ``kind`` ("" when nothing is)."""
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


add_key_types({key: KeyType(kind=spec.kind, check=partial(type_problem, spec.kind))
               for key, spec in SCHEMA.items()})
