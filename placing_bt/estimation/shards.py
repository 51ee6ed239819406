"""Sharded datasets: one collection written as several v1 datasets, read back as one.

A large collection (``placing-bt collect --shard-size K``) writes, into its folder::

    shards.json        the manifest: format tag, version, shard size, shard count, sample
                       count of the plan, the collection plan (what a resume must match)
    shard-00000/       a complete v1 dataset (docs/DATASET.md) of plan positions 0..K-1
    shard-00001/       positions K..2K-1, ...

Shard i holds the samples of plan positions ``[i*K, min((i+1)*K, count))`` in plan order,
so reading the shards in index order gives exactly the samples, in exactly the order, of an
unsharded collection of the same plan, whatever executor or worker finished them. A shard is
complete when its ``dataset.json`` exists (``write_dataset`` writes it last); a re-run skips
complete shards. Reading them back is ``placing_bt.estimation.dataset``'s (``read_sharded``, and so
``read_dataset``, ``train --data``, ``score --data``): it refuses a folder with a missing shard
and says how to finish it. This module writes them.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from placing_bt.estimation.dataset import (
    META_FILE,
    SHARDS_FILE,
    SHARDS_FORMAT,
    DatasetError,
    read_manifest,
    shard_dir,
    write_dataset,
)


def shard_ranges(count: int, shard_size: int) -> list[tuple[int, int]]:
    """[lo, hi) plan positions of every shard."""
    if shard_size < 1:
        raise DatasetError(f"shard size {shard_size}: need at least 1")
    return [(lo, min(lo + shard_size, count)) for lo in range(0, count, shard_size)]


def prepare_shards(folder: Path, *, plan: Mapping[str, Any], shard_size: int, count: int,
                   meta: Mapping[str, Any]) -> set[int]:
    """Write (or check) the manifest; the indices of the shards already complete."""
    folder = Path(folder)
    if (folder / META_FILE).exists():
        raise DatasetError(f"{folder} holds an unsharded dataset ({META_FILE}); use a new --out")
    manifest = {**SHARDS_FORMAT.header(), "shard_size": shard_size,
                "shards": len(shard_ranges(count, shard_size)), "count": count,
                "plan": dict(plan), **dict(meta)}
    path = folder / SHARDS_FILE
    if path.exists():
        old = read_manifest(path)
        for key in ("shard_size", "count", "plan"):
            if old.get(key) != json.loads(json.dumps(manifest[key])):
                raise DatasetError(f"{path}: this folder holds a collection with another "
                                   f"{key} ({old.get(key)!r}); run the same command as before "
                                   f"or use a new --out")
    else:
        folder.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(manifest, indent=2) + "\n")
    return {i for i in range(manifest["shards"]) if (shard_dir(folder, i) / META_FILE).exists()}


def write_shard(directory: Path, samples: Mapping[str, Any], meta: Mapping[str, Any]) -> Path:
    """One shard: a v1 dataset (a torn earlier attempt, without dataset.json, is replaced)."""
    return write_dataset(directory, samples, meta, overwrite=True)
