"""PlaceNet (torch): the network, its loss, its weights file and its estimator.

Architecture, as the paper's text describes it (Sec. 3 and appendix), with the authors' stride:
- tactile branch: the two pads stacked as 2 input channels (left, right; the right pad is NOT
  flipped, as in the authors' code), Conv 3x3 -> 16, ReLU, Conv 3x3 -> 32, ReLU, flatten;
  stride 2 in both convolutions as in the authors' code (github.com/llach/learn_placing;
  docs/SIMULATION.md): 16 -> 7 -> 3, so 288 features. With stride 1 the first linear layer
  alone would hold 4608 x 128 weights (~600k) for 1600 training samples.
- MLP: [tactile features (288) and/or F/T (6, divided by ``wrench_scale``)] -> 128, ReLU ->
  128, ReLU -> dropout 0.2 -> 6 (the paper text's two hidden layers of 128; the authors' final
  code used 128 -> 64 -> 32 instead).
- output: 6D rotation representation -> SO(3) by Gram-Schmidt (Zhou et al. 2019).
Modalities: "tactile", "tactile-ft" (F/T concatenated to the tactile features) and "ft" (MLP
only).

Weights file (``torch.save`` of a plain dict, read only with ``torch.load(weights_only=True)``):
``{"format": "placing_bt.placenet", "version": 1, "modality": str, "state_dict": {...},
"wrench_scale": [6 floats], "card": {...}}``. ``card`` is the model card (data, seed, epochs,
losses, parameter count, architecture); ``placing_bt.estimation.train`` writes it.
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from placing_bt.estimation.interface import Estimate, EstimatorError, check_inputs
from placing_bt.estimation.rotations import (
    in_hand_angle_from_R,
    rot6d_to_matrix,
    rot6d_to_matrix_np,
)
from placing_bt.file_headers import VersionedFormat
from placing_bt.output_files import partial_path

MODALITIES: tuple[str, ...] = ("tactile", "tactile-ft", "ft")
PLACENET_FORMAT = VersionedFormat("placing_bt.placenet", 1, tag_label="format tag")
HIDDEN = 128
DROPOUT = 0.2
CONV_FEATURES = 32 * 3 * 3  # 16x16 -> 7x7 -> 3x3 with 3x3 kernels, stride 2, no padding
LOSS_EPS = 1e-6  # keeps acos' gradient finite at perfectly (anti)aligned normals

ARCHITECTURE_TEXT = (
    "PlaceNet as the paper text describes it: Conv(2->16, 3x3) ReLU, Conv(16->32, 3x3) ReLU "
    "over the two pads stacked as channels (right pad not flipped), flatten, [optional 6 F/T "
    "values / wrench_scale concatenated], Linear->128 ReLU, Linear 128->128 ReLU, Dropout 0.2, "
    "Linear 128->6, 6D -> SO(3) by Gram-Schmidt (Zhou et al. 2019). Both convolutions use "
    "stride 2 as in the authors' code (the paper does not give a stride): 16->7->3, 288 "
    "features, which keeps the model at ~60k parameters; stride 1 would put ~600k weights in "
    "the first linear layer for a dataset of ~1600 samples. F/T-only variant: the MLP alone."
)


def check_modality(modality: str) -> str:
    """``modality`` if known, else EstimatorError listing the known ones."""
    if modality not in MODALITIES:
        raise EstimatorError(f"unknown PlaceNet modality {modality!r}; known: "
                             f"{', '.join(MODALITIES)}")
    return modality


class PlaceNet(nn.Module):
    """The network: (tactile (B,2,16,16), wrench (B,6)) -> R_gripper_placing (B,3,3).

    Both inputs are always passed; a modality ignores what it does not use. The wrench is
    divided by the ``wrench_scale`` buffer inside ``forward`` so that training and inference
    cannot normalise differently.
    """

    def __init__(self, *, modality: str) -> None:
        super().__init__()
        self.modality = check_modality(modality)
        self.uses_tactile = modality in ("tactile", "tactile-ft")
        self.uses_wrench = modality in ("tactile-ft", "ft")
        # Not in the state_dict: the weights file stores it as a plain list next to it.
        self.register_buffer("wrench_scale", torch.ones(6), persistent=False)
        if self.uses_tactile:
            self.conv = nn.Sequential(
                nn.Conv2d(2, 16, kernel_size=3, stride=2), nn.ReLU(),
                nn.Conv2d(16, 32, kernel_size=3, stride=2), nn.ReLU(),
                nn.Flatten(),
            )
        in_features = CONV_FEATURES * self.uses_tactile + 6 * self.uses_wrench
        self.mlp = nn.Sequential(
            nn.Linear(in_features, HIDDEN), nn.ReLU(),
            nn.Linear(HIDDEN, HIDDEN), nn.ReLU(),
            nn.Dropout(DROPOUT),
            nn.Linear(HIDDEN, 6),
        )

    def set_wrench_scale(self, scale: Sequence[float]) -> None:
        """Per-channel divisor of the wrench input (6 positive finite values)."""
        t = torch.as_tensor(np.asarray(scale, dtype=np.float32))
        if t.shape != (6,) or not bool(torch.all(torch.isfinite(t) & (t > 0))):
            raise ValueError(f"wrench_scale must be 6 positive finite values, got {scale!r}")
        self.wrench_scale.copy_(t)

    def forward_6d(self, tactile: torch.Tensor, wrench: torch.Tensor) -> torch.Tensor:
        """The raw (B, 6) output: the two unnormalised first columns of R."""
        parts = []
        if self.uses_tactile:
            parts.append(self.conv(tactile))
        if self.uses_wrench:
            parts.append(wrench / self.wrench_scale)
        features = parts[0] if len(parts) == 1 else torch.cat(parts, dim=1)
        return self.mlp(features)

    def forward(self, tactile: torch.Tensor, wrench: torch.Tensor) -> torch.Tensor:
        return rot6d_to_matrix(self.forward_6d(tactile, wrench))


def parameter_count(model: nn.Module) -> int:
    """Number of parameters (all of them are trained; frozen ones at inference count too)."""
    return sum(p.numel() for p in model.parameters())


def placing_normal_errors(R_pred: torch.Tensor, R_true: torch.Tensor, *, eps: float = LOSS_EPS
                          ) -> torch.Tensor:
    """Per-sample angle (rad) between predicted and true placing normals (third columns)."""
    cos = (R_pred[:, :, 2] * R_true[:, :, 2]).sum(dim=-1)
    return torch.acos(torch.clamp(cos, -1.0 + eps, 1.0 - eps))


def placing_normal_loss(R_pred: torch.Tensor, R_true: torch.Tensor, *, eps: float = LOSS_EPS
                        ) -> torch.Tensor:
    """The paper's eq. 3: mean acos(<z_p predicted, z_p true>), invariant to rotations about
    the placing normal.

    The paper compares normals in the world (R_world_gripper @ R z vs the mocap normal); we
    compare them in the gripper frame. That is the same number because R_world_gripper is a
    rotation and preserves dot products, and it needs no gripper pose in the training loop.
    """
    return placing_normal_errors(R_pred, R_true, eps=eps).mean()


# --- weights file -----------------------------------------------------------------------------


def save_placenet(path: str | Path, model: PlaceNet, *, card: Mapping[str, Any]) -> Path:
    """Write ``model`` as a v1 weights file, atomically (a crash leaves no half file)."""
    path = Path(path)
    try:
        # Plain JSON types only, so that the card loads under weights_only=True (which refuses
        # e.g. numpy scalars or torch's TorchVersion str subclass).
        plain_card = json.loads(json.dumps(dict(card)))
    except (TypeError, ValueError) as exc:
        raise EstimatorError(f"model card for {path} is not JSON-serialisable: {exc}") from exc
    payload = {
        **PLACENET_FORMAT.header(),
        "modality": model.modality,
        "state_dict": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
        "wrench_scale": [float(x) for x in model.wrench_scale.tolist()],
        "card": plain_card,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    # mkstemp creates with O_EXCL; the name stays within 255 bytes for a long target name
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=partial_path(path, reserve=13).name + ".",
                               suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(payload, f)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _train_hint(path: Path, modality: str | None) -> str:
    mod = modality or "<tactile|tactile-ft|ft>"
    return (f"train one with `placing-bt train --modality {mod} --data <dataset dir> "
            f"--out {path}` (see `placing-bt train --help`)")


def _short_error(exc: BaseException) -> str:
    """The informative line of a torch.load error (its messages run to a dozen lines)."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    detail = next((line for line in lines if "WeightsUnpickler error" in line),
                  lines[0] if lines else "")
    return f"{type(exc).__name__}: {detail}"


# Read weights files, per process: a long-lived campaign worker (pool process or Ray actor)
# builds an estimator every trial but reads each file once. The key holds the file's mtime
# inode, mtime and size, so a retrained or replaced file is read again.
_PAYLOADS: dict[str, tuple[tuple[int, ...], dict[str, Any]]] = {}  # path -> (stamp, payload)


def _read_payload(path: Path, expected_modality: str | None) -> dict[str, Any]:
    if not path.is_file():
        what = "is a directory, not a file" if path.is_dir() else "does not exist"
        raise EstimatorError(f"PlaceNet weights {path} {what}; "
                             f"{_train_hint(path, expected_modality)}")
    stat = path.stat()
    name, stamp = str(path.resolve()), (stat.st_ino, stat.st_mtime_ns, stat.st_size)
    cached = _PAYLOADS.get(name)
    if cached is None or cached[0] != stamp:
        cached = _PAYLOADS[name] = (stamp, _load_payload(path))
    return cached[1]


def _load_payload(path: Path) -> dict[str, Any]:
    try:
        with warnings.catch_warnings():
            # foreign pickles warn about their protocol before failing; the error says enough
            warnings.simplefilter("ignore", UserWarning)
            # weights_only: a weights file must never be able to run code when loaded.
            payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for truncated / corrupt / foreign files
        raise EstimatorError(f"PlaceNet weights {path} cannot be read (not a torch weights "
                             f"file, truncated or corrupt): {_short_error(exc)}") from exc
    if not isinstance(payload, dict):
        raise EstimatorError(f"PlaceNet weights {path}: top level is a "
                             f"{type(payload).__name__}, expected a dict with format "
                             f"{PLACENET_FORMAT.tag!r}")
    return payload


def _check_header(path: Path, payload: dict[str, Any], expected_modality: str | None) -> str:
    wrong_header = PLACENET_FORMAT.problem(payload)
    if wrong_header:
        raise EstimatorError(f"PlaceNet weights {path}: {wrong_header}")
    modality = payload.get("modality")
    if modality not in MODALITIES:
        raise EstimatorError(f"PlaceNet weights {path}: modality {modality!r} is not one of "
                             f"{', '.join(MODALITIES)}")
    if expected_modality is not None and modality != expected_modality:
        raise EstimatorError(f"PlaceNet weights {path} hold a {modality!r} network but method "
                             f"'placenet-{expected_modality}' needs a {expected_modality!r} one")
    for key in ("state_dict", "card"):
        if not isinstance(payload.get(key), dict):
            raise EstimatorError(f"PlaceNet weights {path}: {key!r} is missing or not a dict")
    return str(modality)


def _build_model(path: Path, payload: dict[str, Any], modality: str) -> PlaceNet:
    model = PlaceNet(modality=modality)
    _check_dtypes(path, payload["state_dict"], expected=model.state_dict())
    try:
        model.load_state_dict(payload["state_dict"], strict=True)
    except (RuntimeError, TypeError, ValueError, KeyError) as exc:
        raise EstimatorError(f"PlaceNet weights {path}: state_dict does not match "
                             f"PlaceNet(modality={modality!r}): {exc}") from exc
    if not all(bool(torch.all(torch.isfinite(p))) for p in model.parameters()):
        raise EstimatorError(f"PlaceNet weights {path}: state_dict holds NaN/inf weights")
    try:
        model.set_wrench_scale(payload.get("wrench_scale"))
    except (ValueError, TypeError, RuntimeError) as exc:
        raise EstimatorError(f"PlaceNet weights {path}: bad 'wrench_scale': {exc}") from exc
    return model


def _check_dtypes(path: Path, given: dict[Any, Any], *, expected: dict[str, Any]) -> None:
    """Every tensor of the file has the dtype of the model's own: ``load_state_dict`` would
    copy int64 weights into the float ones, silently truncated to whole numbers."""
    for name, reference in expected.items():
        tensor = given.get(name)
        if isinstance(tensor, torch.Tensor) and tensor.dtype != reference.dtype:
            raise EstimatorError(f"PlaceNet weights {path}: tensor {name!r} is "
                                 f"{str(tensor.dtype).removeprefix('torch.')}, the network's is "
                                 f"{str(reference.dtype).removeprefix('torch.')}")


def load_placenet(path: str | Path, *, expected_modality: str | None = None
                  ) -> PlaceNetEstimator:
    """Read a weights file into a ready estimator; EstimatorError naming ``path`` and what is
    wrong otherwise (missing, unreadable, wrong format tag or version, wrong modality,
    state_dict mismatch, non-finite weights)."""
    path = Path(path)
    if expected_modality is not None:
        check_modality(expected_modality)
    payload = _read_payload(path, expected_modality)
    modality = _check_header(path, payload, expected_modality)
    model = _build_model(path, payload, modality)
    return PlaceNetEstimator(model, source=path, card=payload["card"])


# --- estimator --------------------------------------------------------------------------------


class PlaceNetEstimator:
    """A trained PlaceNet behind the Estimator interface (eval mode, batch 1, CPU).

    Input buffers are allocated once and reused, so an instance is not thread-safe: give
    each thread its own.
    """

    def __init__(self, model: PlaceNet, *, source: Path | None = None,
                 card: Mapping[str, Any] | None = None) -> None:
        self.model = model.eval()
        for p in self.model.parameters():
            p.requires_grad_(False)
        self.modality = model.modality
        self.name = f"placenet-{model.modality}"
        self.source = source
        self.card: dict[str, Any] = dict(card or {})
        self._tactile = torch.zeros((1, 2, 16, 16), dtype=torch.float32)
        self._wrench = torch.zeros((1, 6), dtype=torch.float32)
        # numpy views of the same memory: writing into them casts and copies in one step.
        self._tactile_np = self._tactile.numpy()
        self._wrench_np = self._wrench.numpy()

    def estimate(self, tactile: np.ndarray, wrench: np.ndarray, R_world_gripper: np.ndarray
                 ) -> Estimate:
        checked, reason = check_inputs(tactile, wrench, R_world_gripper)
        if checked is None:
            return Estimate.invalid(reason)
        self._tactile_np[0] = checked
        self._wrench_np[0] = wrench
        out = self._forward_single_thread()
        try:
            # Gram-Schmidt in Python: ~10x cheaper than the torch ops at batch 1.
            R = rot6d_to_matrix_np(out)
        except ValueError:
            return Estimate.invalid(f"{self.name} produced a degenerate 6D output {out}")
        if not np.all(np.isfinite(R)):
            return Estimate.invalid(f"{self.name} produced a non-finite rotation")
        overlay = {"in_hand_rad": in_hand_angle_from_R(R),
                   "normal_gripper": tuple(float(x) for x in R[:, 2])}
        return Estimate.ok(R, overlay=overlay)

    def _forward_single_thread(self) -> list[float]:
        """The raw 6D output for the buffered inputs, on one intra-op thread.

        A batch-1 forward of this net gains nothing from intra-op threads, and when the
        physics competes for the cores the OpenMP workers wait to be scheduled: measured on
        2 loaded cores, p50 28 ms with 2 threads vs 0.13 ms with 1. The thread count is
        restored afterwards (setting it costs < 1 us), so training elsewhere keeps its threads.
        """
        threads = torch.get_num_threads()
        if threads != 1:
            torch.set_num_threads(1)
        try:
            with torch.inference_mode():
                return self.model.forward_6d(self._tactile, self._wrench)[0].tolist()
        finally:
            if threads != 1:
                torch.set_num_threads(threads)

    def __repr__(self) -> str:
        return f"PlaceNetEstimator({self.name}, source={str(self.source)!r})"
