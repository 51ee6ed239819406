"""The ``placing-bt train`` command (torch is imported only when it runs)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any


def add_subcommand(sub: Any) -> None:
    """``placing-bt train --data DIR --modality M --epochs 40 --seed S --out models/NAME.pt``."""
    parser = sub.add_parser("train", help="train a PlaceNet on a collected dataset")
    parser.add_argument("--data", type=Path, required=True, help="dataset directory (v1)")
    parser.add_argument("--modality", required=True, choices=("tactile", "tactile-ft", "ft"))
    parser.add_argument("--epochs", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch-size", type=int, default=48)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--out", type=Path, required=True, help="weights file, e.g. models/X.pt")
    parser.set_defaults(func=_cmd_train)


def _cmd_train(args: Any) -> int:
    from placing_bt.estimation.dataset import DatasetError
    from placing_bt.estimation.interface import EstimatorError
    from placing_bt.estimation.train import train_placenet

    try:
        result = train_placenet(args.data, args.modality, epochs=args.epochs, seed=args.seed,
                                batch_size=args.batch_size, lr=args.lr, out_path=args.out)
    except (DatasetError, EstimatorError, ValueError) as error:
        print(f"placing-bt train: {error}", file=sys.stderr)
        return 2
    print(f"placenet-{args.modality}: best test loss {result.best_test_loss_rad:.4f} rad at "
          f"epoch {result.best_epoch}/{args.epochs}, {result.parameter_count} parameters, "
          f"{result.n_train} train / {result.n_test} test samples -> {args.out}")
    return 0
