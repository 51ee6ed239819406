"""results.csv (read, atomically rewritten, appended row by row) and the campaign.json manifest."""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

from placing_bt.commands.evaluation.preflight import _sha256
from placing_bt.commands.evaluation.protocol import (
    REPO,
    TREE_FILES,
    CampaignError,
    RowKey,
    TrialKey,
)
from placing_bt.estimation import DEFAULT_SENSOR
from sim_world.physics_settings import DEFAULT_PHYSICS

COLUMNS: tuple[str, ...] = ("object", "method", "arm_pose", "in_hand_deg", "repeat", "seed",
                            "success", "angular_error_rad", "failure_reason", "sim_time_s",
                            "wall_time_s", "sensor")
KEY_COLUMNS: tuple[str, ...] = COLUMNS[:6]
WALL_COLUMNS: tuple[str, ...] = ("wall_time_s",)  # the only columns a re-run may change

Row = dict[str, str]


def read_rows(path: Path) -> list[Row]:
    """The complete rows of a results.csv; a last line cut off by a crash is dropped."""
    if not path.exists():
        return []
    text = path.read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]  # killed mid-write: that trial runs again
    reader = csv.reader(text.splitlines())
    header = next(reader, None)
    if header is None:
        return []
    if tuple(header) != COLUMNS:
        raise CampaignError(f"{path}: columns {header} are not {list(COLUMNS)}; is this a "
                            f"results.csv of another version? use a new --out")
    return [dict(zip(COLUMNS, values, strict=True)) for values in reader
            if len(values) == len(COLUMNS) and values[6] in ("True", "False")]


def write_rows(path: Path, rows: Iterable[Row]) -> None:
    """Atomically replace ``path`` with ``rows`` (the canonical file)."""
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, path)


class RowAppender:
    """Appends one row per finished trial and flushes it, so a kill loses at most that row."""

    def __init__(self, path: Path) -> None:
        self._handle: TextIO = path.open("a", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._handle, fieldnames=COLUMNS, lineterminator="\n")

    def append(self, row: Row) -> None:
        self._writer.writerow(row)
        self._handle.flush()

    def close(self) -> None:
        self._handle.close()


def order_rows(rows: Iterable[Row], plan: Sequence[TrialKey]) -> list[Row]:
    """Rows in plan order; a row that is not a trial of this plan is an error."""
    index = {key.row_key: i for i, key in enumerate(plan)}
    by_key: dict[RowKey, Row] = {}
    for row in rows:
        key = tuple(row[c] for c in KEY_COLUMNS)
        if key not in index:
            named = ", ".join(f"{c}={v}" for c, v in zip(KEY_COLUMNS, key, strict=True))
            raise CampaignError(
                f"results.csv holds a trial that is not in this campaign ({named}): a "
                f"different --seed or a smaller protocol? use the same options or a new --out")
        by_key.setdefault(key, row)  # a duplicate (two runs on one folder): keep the first
    return sorted(by_key.values(), key=lambda r: index[tuple(r[c] for c in KEY_COLUMNS)])


# --------------------------------------------------------------------------- the manifest
def check_manifest(path: Path, *, seed: int, weights: Mapping[str, Mapping[str, str]],
                   sensor: str = DEFAULT_SENSOR,
                   physics: str = DEFAULT_PHYSICS) -> dict[str, Any]:
    """What the rows in DIR were produced with must match what this run would use (a
    campaign.json without ``physics`` was run on the reference physics)."""
    trees = {str(p.relative_to(REPO)): _sha256(p) for p in TREE_FILES}
    manifest = {"seed": seed, "sensor": sensor, "physics": physics, "trees": trees,
                "weights": dict(weights)}
    if not path.exists():
        return manifest
    old = json.loads(path.read_text())
    if old.get("physics", DEFAULT_PHYSICS) != physics:
        raise CampaignError(f"{path.parent} holds a campaign on physics "
                            f"{old.get('physics', DEFAULT_PHYSICS)!r}, not {physics!r}: use a "
                            "new --out")
    if old.get("sensor", DEFAULT_SENSOR) != sensor:
        raise CampaignError(f"{path.parent} holds a campaign on sensor profile "
                            f"{old.get('sensor')!r}, not {sensor!r}: use a new --out")
    if old.get("seed") != seed:
        raise CampaignError(f"{path.parent} holds a campaign with --seed {old.get('seed')}, "
                            f"not {seed}: use the same seed or a new --out")
    if old.get("trees") != trees:
        raise CampaignError(f"the tree files changed since {path.parent}'s trials ran; finish "
                            f"it with the old trees or start a new --out")
    for method, entry in weights.items():
        previous = old.get("weights", {}).get(method)
        if previous and previous["sha256"] != entry["sha256"]:
            raise CampaignError(
                f"{entry['path']} changed since {path.parent}'s {method} trials ran; delete "
                f"their rows from results.csv or start a new --out")
    return {**manifest, "weights": {**old.get("weights", {}), **manifest["weights"]},
            "invocations": old.get("invocations", [])}


