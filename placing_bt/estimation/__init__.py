"""Placing-frame estimators (phase 1 of the paper): R_gripper_placing from the tactile pads.

One interface (``interface.Estimator``) and a factory, ``make_estimator(method)``, for every
method but "oracle" (which reads the robot's motion capture and is built by the behaviours).
Line-fitting baselines live in ``classical``, PlaceNet in ``placenet``, the dataset format in
``dataset`` and training / held-out evaluation in ``train``. Frames: docs/CONVENTIONS.md.
torch is only imported when a PlaceNet is built.
"""

from __future__ import annotations

from pathlib import Path

from placing_bt import shipped
from placing_bt.backends import DEFAULT_SENSOR_PROFILE
from placing_bt.estimation.interface import (
    Estimate,
    Estimator,
    EstimatorError,
    placing_normal_world,
)
from py_trees_btcpp.diagnostics import closest

__all__ = ["METHODS", "Estimate", "Estimator", "EstimatorError", "default_weights",
           "make_estimator", "placing_normal_world"]

METHODS: tuple[str, ...] = ("oracle", "pca", "hough", "hough-strip", "structure-tensor",
                            "placenet-tactile", "placenet-tactile-ft", "placenet-ft")
_PLACENET_PREFIX = "placenet-"
MODELS_DIR = shipped.folder("models")


def _check_method(method: str) -> str:
    if method in METHODS:
        return method
    lowered = {m.lower(): m for m in METHODS}
    close = closest(str(method).lower(), lowered, cutoff=0.5)
    hint = f"did you mean {lowered[close]!r}? " if close else ""
    raise EstimatorError(f"unknown estimation method {method!r}; {hint}"
                         f"known methods: {', '.join(METHODS)}")


def default_weights(method: str, *, sensor: str = DEFAULT_SENSOR_PROFILE) -> Path:
    """Where a placenet-* method's weights live by default: the shipped
    models/placenet-<modality>.pt for the default sensor profile,
    models/<sensor>/placenet-<modality>.pt otherwise."""
    if not _check_method(method).startswith(_PLACENET_PREFIX):
        raise EstimatorError(f"method {method!r} has no weights (only placenet-* methods do)")
    if sensor == DEFAULT_SENSOR_PROFILE:
        return MODELS_DIR / f"{method}.pt"
    if not sensor.replace("-", "").replace("_", "").isalnum():
        raise EstimatorError(f"sensor profile {sensor!r} is not a plain name")
    return MODELS_DIR / sensor / f"{method}.pt"


def make_estimator(method: str, weights: str | Path | None = None) -> Estimator:
    """Build the estimator for ``method`` (any of METHODS except "oracle").

    placenet-* methods load their weights here (``weights`` or ``default_weights(method)``), so
    a missing or bad file fails when the tree is built, not in the middle of a run.
    """
    _check_method(method)
    if method == "oracle":
        raise EstimatorError("method 'oracle' reads the ground truth from the robot's mocap "
                             "(Robot.mocap_R_gripper_placing), so it is built by the estimation "
                             "behaviour with the robot, not by make_estimator")
    if method.startswith(_PLACENET_PREFIX):
        from placing_bt.estimation.placenet import load_placenet  # imports torch

        path = Path(weights) if weights is not None else default_weights(method)
        return load_placenet(path, expected_modality=method[len(_PLACENET_PREFIX):])
    if weights is not None:
        raise EstimatorError(f"method {method!r} takes no weights (got {str(weights)!r})")
    from placing_bt.estimation.classical import (
        HoughEstimator,
        PCAEstimator,
        StripHoughEstimator,
        StructureTensorEstimator,
    )

    classes = {"pca": PCAEstimator, "hough": HoughEstimator, "hough-strip": StripHoughEstimator,
               "structure-tensor": StructureTensorEstimator}
    return classes[method]()
