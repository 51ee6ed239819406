"""The ``placing-bt train`` command (torch is imported only when it runs)."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from placing_bt import inputs
from py_trees_btcpp.ports import Range

if TYPE_CHECKING:
    from placing_bt.estimation.dataset import Dataset


def add_subcommand(sub: Any) -> None:
    """``placing-bt train --data DIR --modality M --epochs 40 --seed S --out models/NAME.pt``."""
    parser = sub.add_parser("train", help="train a PlaceNet on a collected dataset")
    parser.add_argument("--data", type=Path, required=True, action="append",
                        help="dataset directory (v1, or shards); repeat to train on several, "
                             "merged in the order given")
    parser.add_argument("--modality", required=True, choices=("tactile", "tactile-ft", "ft"))
    parser.add_argument("--epochs", type=inputs.ranged(int, Range(1, 10_000)), default=40)
    parser.add_argument("--seed", type=inputs.seed, default=0)
    parser.add_argument("--batch-size", type=inputs.ranged(int, Range(1, 65_536)), default=48)
    parser.add_argument("--lr", type=inputs.ranged(float, Range(0.0, 1.0, low_open=True)),
                        default=1e-3)
    parser.add_argument("--augment", action="store_true",
                        help="sensor-level augmentation (per-pad brightness, per-taxel gain, "
                             "noise) of the tactile input while training")
    parser.add_argument("--out", type=Path, required=True, help="weights file, e.g. models/X.pt")
    parser.set_defaults(func=_cmd_train)


def _training_data(folders: list[Path]) -> Dataset:
    """The one dataset, or several merged in the order given (the card lists them)."""
    from placing_bt.estimation.dataset import DatasetError, merge_datasets, read_dataset

    if len({folder.resolve() for folder in folders}) != len(folders):
        raise DatasetError("--data: the same dataset is given twice")
    if len(folders) == 1:
        return read_dataset(folders[0])
    return merge_datasets([read_dataset(folder) for folder in folders],
                          created_by="placing-bt train (merge of --data)")


def _cmd_train(args: Any) -> int:
    from placing_bt.estimation.dataset import DatasetError
    from placing_bt.estimation.interface import EstimatorError
    from placing_bt.estimation.train import train_placenet

    started = time.perf_counter()
    try:
        outputs = {"--out": args.out, "--out (model card)": Path(args.out).with_suffix(".md")}
        inputs.check_outputs(outputs, inputs=args.data)
        data = _training_data(args.data)
        result = train_placenet(data, args.modality, epochs=args.epochs, seed=args.seed,
                                batch_size=args.batch_size, lr=args.lr, out_path=args.out,
                                augment=args.augment)
    except (DatasetError, EstimatorError, ValueError, inputs.InputError) as error:
        print(f"placing-bt train: {error}", file=sys.stderr)
        return 2
    # The README's training time: reading the data, every epoch and saving, on this machine.
    wall = time.perf_counter() - started
    print(f"placenet-{args.modality}: best test loss {result.best_test_loss_rad:.4f} rad at "
          f"epoch {result.best_epoch}/{args.epochs}, {result.parameter_count} parameters, "
          f"{result.n_train} train / {result.n_test} test samples -> {args.out} "
          f"(trained in {wall:.1f} s)")
    return 0


def add_score_subcommand(sub: Any) -> None:
    """``placing-bt score --data DIR``: every estimator on a held-out dataset, per object."""
    parser = sub.add_parser("score", help="angular error and latency of estimators on a dataset")
    parser.add_argument("--data", type=Path, required=True, help="held-out dataset (v1)")
    parser.add_argument("--methods", default="pca,hough,structure-tensor,placenet-tactile,"
                        "placenet-tactile-ft,placenet-ft")
    parser.add_argument("--models", type=Path, default=None,
                        help="folder of placenet-*.pt to score instead of the shipped models/")
    parser.set_defaults(func=_cmd_score)


def _cmd_score(args: Any) -> int:
    import numpy as np

    from placing_bt.estimation import EstimatorError, make_estimator
    from placing_bt.estimation.dataset import DatasetError, read_dataset
    from placing_bt.estimation.train import evaluate_estimator

    try:
        data = read_dataset(args.data)
        methods = [m for m in args.methods.split(",") if m]
        estimators = {m: make_estimator(m, _weights(args.models, m)) for m in methods}
    except (DatasetError, EstimatorError) as error:
        print(f"placing-bt score: {error}", file=sys.stderr)
        return 2
    objects = data.objects
    print(f"{len(data)} samples of {', '.join(objects)} from {args.data}")
    print("| method | " + " | ".join(f"{o} mean ± sd (rad)" for o in objects)
          + " | invalid | p50 latency (ms) |")
    print("|---" * (len(objects) + 3) + "|")
    for name, estimator in estimators.items():
        errors = evaluate_estimator(estimator, data)
        cells = []
        for obj in objects:
            e = errors[data["object"] == obj]
            e = e[np.isfinite(e)]
            cells.append(f"{e.mean():.3f} ± {e.std():.3f}" if len(e) else "-")
        latencies = []
        for i in range(min(200, len(data))):
            started = time.perf_counter()
            estimator.estimate(data["tactile"][i], data["wrench"][i], data["R_world_gripper"][i])
            latencies.append(time.perf_counter() - started)
        invalid = int(np.isnan(errors).sum())
        print(f"| {name} | " + " | ".join(cells)
              + f" | {invalid} | {1000 * float(np.median(latencies)):.3f} |")
    return 0


def _weights(folder: Path | None, method: str) -> Path | None:
    return folder / f"{method}.pt" if folder is not None and method.startswith("placenet") \
        else None
