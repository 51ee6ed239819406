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
complete shards. ``read_sharded`` (and so ``read_dataset``, ``train --data``, ``score
--data``) refuses a folder with a missing shard and says how to finish it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from placing_bt.estimation.dataset import (
    META_FILE,
    Dataset,
    DatasetError,
    merge_datasets,
    read_dataset,
    write_dataset,
)

SHARDS_FORMAT = "placing_bt.shards"
SHARDS_VERSION = 1
SHARDS_FILE = "shards.json"


def shard_dir(folder: Path, index: int) -> Path:
    return folder / f"shard-{index:05d}"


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
    manifest = {"format": SHARDS_FORMAT, "version": SHARDS_VERSION, "shard_size": shard_size,
                "shards": len(shard_ranges(count, shard_size)), "count": count,
                "plan": dict(plan), **dict(meta)}
    path = folder / SHARDS_FILE
    if path.exists():
        old = _read_manifest(path)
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


def _read_manifest(path: Path) -> dict[str, Any]:
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as error:
        raise DatasetError(f"{path}: not a readable JSON manifest: {error}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != SHARDS_FORMAT:
        raise DatasetError(f"{path}: format is not {SHARDS_FORMAT!r}")
    if manifest.get("version") != SHARDS_VERSION:
        raise DatasetError(f"{path}: version {manifest.get('version')!r} is not supported "
                           f"(this code reads version {SHARDS_VERSION})")
    shards = manifest.get("shards")
    if not isinstance(shards, int) or isinstance(shards, bool) or shards < 1:
        raise DatasetError(f"{path}: 'shards' must be a positive integer, got {shards!r}")
    return manifest


def read_sharded(folder: str | Path) -> Dataset:
    """Every shard of ``folder``, in index order, as one dataset."""
    folder = Path(folder)
    manifest = _read_manifest(folder / SHARDS_FILE)
    missing = [i for i in range(manifest["shards"])
               if not (shard_dir(folder, i) / META_FILE).exists()]
    if missing:
        raise DatasetError(f"{folder}: {len(missing)} of {manifest['shards']} shards are not "
                           f"complete (first: {shard_dir(folder, missing[0]).name}); run the "
                           f"same `placing-bt collect` command again to finish them")
    merged = merge_datasets([read_dataset(shard_dir(folder, i))
                             for i in range(manifest["shards"])],
                            created_by=str(manifest.get("created_by", "sharded collection")))
    lost = [entry for source in range(manifest["shards"])
            for entry in _shard_meta(folder, source).get("lost", [])]
    meta = {**merged.meta, "seed": manifest.get("seed"), "shards": manifest["shards"],
            "lost": lost}
    return Dataset(samples=merged.samples, meta=meta, path=folder)


def _shard_meta(folder: Path, index: int) -> dict[str, Any]:
    return json.loads((shard_dir(folder, index) / META_FILE).read_text(encoding="utf-8"))
