"""Training PlaceNet on a dataset, and evaluating any estimator on held-out data.

``train_placenet`` follows the paper and the authors' code (github.com/llach/learn_placing;
docs/SIMULATION.md): 80/20 random split, Adam (lr 1e-3), batch 48, the test split evaluated
after every epoch and the checkpoint with the lowest test loss kept. It is deterministic for a
given seed (numpy RNG for the split, torch seed for initialisation, dropout and batch order). It
writes the weights file with its model card and a human-readable ``NAME.md`` card next to it.

Note: as in the paper, the test split also selects the checkpoint, so the reported test loss is
optimistic; ``evaluate_estimator`` on a separately collected dataset gives the unbiased number.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from placing_bt.estimation.dataset import Dataset, read_dataset
from placing_bt.estimation.interface import Estimator, EstimatorError
from placing_bt.estimation.placenet import (
    ARCHITECTURE_TEXT,
    PlaceNet,
    PlaceNetEstimator,
    check_modality,
    parameter_count,
    placing_normal_errors,
    placing_normal_loss,
    save_placenet,
)
from placing_bt.estimation.rotations import angle_between

TEST_FRACTION = 0.2
_MIN_SAMPLES = 5  # at least one test sample and a few to train on


@dataclass(frozen=True, eq=False)
class TrainResult:
    """What a training run produced. Losses are mean placing-normal angles in rad, per epoch."""

    estimator: PlaceNetEstimator
    modality: str
    best_epoch: int  # 1-based
    best_test_loss_rad: float
    train_loss_rad: list[float]
    test_loss_rad: list[float]
    n_train: int
    n_test: int
    parameter_count: int
    out_path: Path | None
    card: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class _Tensors:
    tactile: torch.Tensor
    wrench: torch.Tensor
    R: torch.Tensor

    def __len__(self) -> int:
        return int(self.tactile.shape[0])


def _tensors(dataset: Dataset, idx: np.ndarray) -> _Tensors:
    return _Tensors(
        tactile=torch.from_numpy(np.ascontiguousarray(dataset["tactile"][idx], np.float32)),
        wrench=torch.from_numpy(np.ascontiguousarray(dataset["wrench"][idx], np.float32)),
        R=torch.from_numpy(np.ascontiguousarray(dataset["R_gripper_placing"][idx], np.float32)),
    )


def split_indices(n: int, *, seed: int, test_fraction: float = TEST_FRACTION
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Deterministic random (train, test) index split."""
    perm = np.random.default_rng(seed).permutation(n)
    n_test = min(max(1, round(test_fraction * n)), n - 1)
    return np.sort(perm[n_test:]), np.sort(perm[:n_test])


def wrench_scale_from(wrench: np.ndarray) -> list[float]:
    """Per-channel RMS of the training wrenches (1.0 for an all-zero channel): puts forces
    (N) and torques (N m) on comparable scales for the MLP."""
    rms = np.sqrt(np.mean(np.asarray(wrench, np.float64) ** 2, axis=0))
    return [float(r) if r > 1e-6 else 1.0 for r in rms]


AUGMENT_PAD_GAIN_SD = 0.25  # log-normal brightness per pad: objects and grips differ
AUGMENT_TAXEL_GAIN_SD = 0.1  # log-normal per-taxel sensitivity
AUGMENT_NOISE_SD = 0.01  # as the sensor's own noise


def augment_tactile(tactile: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """Sensor-level augmentation of a (B, 2, 16, 16) batch: per-pad brightness, per-taxel
    gain and noise, clipped to [0, 1]. The label is unchanged: none of these move the object."""
    batch = tactile.shape[0]
    pad_gain = torch.exp(AUGMENT_PAD_GAIN_SD * torch.randn(batch, 2, 1, 1, generator=generator))
    taxel_gain = torch.exp(AUGMENT_TAXEL_GAIN_SD * torch.randn(tactile.shape,
                                                               generator=generator))
    noise = AUGMENT_NOISE_SD * torch.randn(tactile.shape, generator=generator)
    return (tactile * pad_gain * taxel_gain + noise).clamp(0.0, 1.0)


def _train_epoch(model: PlaceNet, data: _Tensors, optimiser: torch.optim.Optimizer, *,
                 batch_size: int, generator: torch.Generator, augment: bool = False) -> float:
    model.train()
    order = torch.randperm(len(data), generator=generator)
    total = 0.0
    for start in range(0, len(data), batch_size):
        idx = order[start:start + batch_size]
        tactile = data.tactile[idx]
        if augment:
            tactile = augment_tactile(tactile, generator)
        loss = placing_normal_loss(model(tactile, data.wrench[idx]), data.R[idx])
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        total += float(loss.detach()) * len(idx)
    return total / len(data)


def _test_loss(model: PlaceNet, data: _Tensors) -> float:
    model.eval()
    with torch.inference_mode():
        return float(placing_normal_errors(model(data.tactile, data.wrench), data.R).mean())


def _as_dataset(dataset: Dataset | str | Path) -> Dataset:
    return dataset if isinstance(dataset, Dataset) else read_dataset(dataset)


def _check_args(n: int, *, epochs: int, batch_size: int, lr: float) -> None:
    if n < _MIN_SAMPLES:
        raise EstimatorError(f"cannot train on {n} samples (need at least {_MIN_SAMPLES})")
    if epochs < 1 or batch_size < 1 or not (lr > 0.0 and math.isfinite(lr)):
        raise EstimatorError(f"bad training settings: epochs={epochs}, batch_size={batch_size}, "
                             f"lr={lr}")


def train_placenet(dataset: Dataset | str | Path, modality: str, *, epochs: int = 40,
                   seed: int = 0, batch_size: int = 48, lr: float = 1e-3,
                   out_path: str | Path | None = None, progress: bool = True,
                   augment: bool = False) -> TrainResult:
    """Train a PlaceNet of ``modality`` and (if ``out_path``) write its weights + model card."""
    check_modality(modality)
    data = _as_dataset(dataset)
    _check_args(len(data), epochs=epochs, batch_size=batch_size, lr=lr)
    train_idx, test_idx = split_indices(len(data), seed=seed)
    train, test = _tensors(data, train_idx), _tensors(data, test_idx)

    torch.manual_seed(seed)
    model = PlaceNet(modality=modality)
    model.set_wrench_scale(wrench_scale_from(data["wrench"][train_idx]))
    optimiser = torch.optim.Adam(model.parameters(), lr=lr)
    generator = torch.Generator().manual_seed(seed)

    train_curve: list[float] = []
    test_curve: list[float] = []
    best_state: dict[str, torch.Tensor] = {}
    best_epoch = 0
    bar = tqdm(range(1, epochs + 1), desc=f"placenet-{modality}", unit="epoch",
               disable=not progress)
    for epoch in bar:
        train_curve.append(_train_epoch(model, train, optimiser, batch_size=batch_size,
                                        generator=generator, augment=augment))
        test_curve.append(_test_loss(model, test))
        if not best_state or test_curve[-1] < test_curve[best_epoch - 1]:
            best_epoch = epoch
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        bar.set_postfix(train=f"{train_curve[-1]:.3f}", test=f"{test_curve[-1]:.3f}",
                        best=f"{test_curve[best_epoch - 1]:.3f}@{best_epoch}")
    bar.close()
    model.load_state_dict(best_state)

    card = _model_card(data, modality=modality, seed=seed, epochs=epochs, batch_size=batch_size,
                       lr=lr, best_epoch=best_epoch, train_curve=train_curve,
                       test_curve=test_curve, n_train=len(train), n_test=len(test),
                       params=parameter_count(model))
    card["augment"] = (f"pad gain sd {AUGMENT_PAD_GAIN_SD}, taxel gain sd "
                       f"{AUGMENT_TAXEL_GAIN_SD}, noise sd {AUGMENT_NOISE_SD}"
                       if augment else "none")
    path = Path(out_path) if out_path is not None else None
    if path is not None:
        save_placenet(path, model, card=card)
        path.with_suffix(".md").write_text(model_card_markdown(card, weights=path),
                                           encoding="utf-8")
    return TrainResult(estimator=PlaceNetEstimator(model, source=path, card=card),
                       modality=modality, best_epoch=best_epoch,
                       best_test_loss_rad=test_curve[best_epoch - 1], train_loss_rad=train_curve,
                       test_loss_rad=test_curve, n_train=len(train), n_test=len(test),
                       parameter_count=parameter_count(model), out_path=path, card=card)


def _model_card(data: Dataset, *, modality: str, seed: int, epochs: int, batch_size: int,
                lr: float, best_epoch: int, train_curve: list[float], test_curve: list[float],
                n_train: int, n_test: int, params: int) -> dict[str, Any]:
    """The card stored in the weights file: only str/int/float/list/dict/None, so that it
    loads under torch.load(weights_only=True)."""
    return {
        "method": f"placenet-{modality}",
        "modality": modality,
        "data_dir": str(data.path) if data.path is not None else " + ".join(
            str(source["path"]) for source in data.meta.get("sources", [])) or None,
        "data_created_by": data.meta.get("created_by"),
        "sensor": data.meta.get("sensor", "ideal"),
        "size_scale": data.meta.get("size_scale", 1.0),
        "dynamics": _dynamics_text(data.meta),
        "objects": data.objects,
        "n_samples": len(data),
        "n_train": n_train,
        "n_test": n_test,
        "split": f"random {1 - TEST_FRACTION:.0%}/{TEST_FRACTION:.0%}, numpy seed {seed}",
        "seed": seed,
        "epochs": epochs,
        "best_epoch": best_epoch,
        "test_loss_rad": test_curve[best_epoch - 1],
        "train_loss_rad": train_curve[best_epoch - 1],
        "test_loss_curve_rad": test_curve,
        "train_loss_curve_rad": train_curve,
        "selection": "checkpoint with the lowest test loss (the test split also selects, so "
                     "the test loss is optimistic)",
        "loss": "mean acos(<z_p predicted, z_p true>) (paper eq. 3, gripper frame)",
        "optimiser": f"Adam lr {lr:g}, batch {batch_size}",
        "parameter_count": params,
        "architecture": ARCHITECTURE_TEXT,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "torch_version": str(torch.__version__),
    }


def _size_text(scale: float | str) -> str:
    if isinstance(scale, str):  # a merge of parts that differ: "mixed: 1.0, 2.5"
        return (f"{scale} (parts of the data as catalogued or varied per sample by "
                "`collect --size-scale`)")
    if scale == 1.0:
        return "as catalogued"
    return (f"each dimension per sample times a log-uniform factor in [1/{scale:g}, {scale:g}] "
            "(`collect --size-scale`)")


def _dynamics_text(meta: Mapping[str, Any]) -> str:
    """Mass, friction and centre-of-mass variation of the data (``collect --mass-scale``,
    ``--friction-scale``, ``--com-shift``), as one line for the card."""
    parts = []
    for key, label, default in (("mass_scale", "mass", 1.0),
                                ("friction_scale", "friction", 1.0),
                                ("com_shift_m", "centre-of-mass shift (m)", 0.0)):
        value = meta.get(key, default)
        if value != default:
            parts.append(f"{label} {value}")
    return "; ".join(parts) if parts else "as catalogued"


def model_card_markdown(card: Mapping[str, Any], *, weights: Path) -> str:
    """The human-readable model card written as ``NAME.md`` next to the weights file."""
    deg = math.degrees
    lines = [
        f"# Model card: {weights.name}",
        "",
        (f"- method: `{card['method']}` (load with `make_estimator({card['method']!r}, "
         "weights=...)`)"),
        (f"- data: `{card['data_dir']}` ({card['n_samples']} samples; objects: "
         f"{', '.join(card['objects'])}; produced by {card['data_created_by']})"),
        f"- simulated sensor profile of the data: `{card.get('sensor', 'ideal')}`",
        f"- object sizes: {_size_text(card.get('size_scale', 1.0))}",
        f"- object mass, friction, centre of mass: {card.get('dynamics', 'as catalogued')}",
        f"- augmentation: {card.get('augment', 'none')}",
        f"- split: {card['split']} -> {card['n_train']} train / {card['n_test']} test",
        f"- training: {card['epochs']} epochs, {card['optimiser']}, seed {card['seed']}",
        (f"- best epoch: {card['best_epoch']} — test loss {card['test_loss_rad']:.4f} rad "
         f"({deg(card['test_loss_rad']):.2f} deg), train loss "
         f"{card['train_loss_rad']:.4f} rad (with dropout)"),
        f"- selection: {card['selection']}",
        f"- loss: {card['loss']}",
        f"- parameters: {card['parameter_count']}",
        f"- created: {card['created']} with torch {card['torch_version']}",
        "",
        "## Architecture",
        "",
        str(card["architecture"]),
        "",
        "## Test loss per epoch (rad)",
        "",
        ", ".join(f"{x:.4f}" for x in card["test_loss_curve_rad"]),
        "",
    ]
    return "\n".join(lines)


def evaluate_estimator(estimator: Estimator, dataset: Dataset | str | Path) -> np.ndarray:
    """Per-sample angle (rad) between the estimated and true placing normals, NaN where the
    estimator returned an invalid estimate (count those as failures, do not drop them)."""
    data = _as_dataset(dataset)
    errors = np.full(len(data), np.nan)
    for i in range(len(data)):
        est = estimator.estimate(data["tactile"][i], data["wrench"][i],
                                 data["R_world_gripper"][i])
        if est.valid:
            errors[i] = angle_between(est.R_gripper_placing[:, 2],
                                      data["R_gripper_placing"][i][:, 2])
    return errors

