"""results.csv (read, atomically rewritten, appended row by row) and the campaign.json manifest."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

from placing_bt import shipped
from placing_bt.backends import DEFAULT_SENSOR_PROFILE
from placing_bt.commands.evaluation.preflight import file_sha256
from placing_bt.commands.evaluation.protocol import (
    TREE_FILES,
    CampaignError,
    RowKey,
    TrialKey,
)
from placing_bt.output_files import NoSpaceError, no_space, write_atomically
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
    text = _text(path)
    if text and not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]  # killed mid-write: that trial runs again
    reader = csv.reader(text.splitlines())
    try:
        header = next(reader, None)
        if header is None:
            return []
        if tuple(header) != COLUMNS:
            raise CampaignError(f"{path}: columns {header} are not {list(COLUMNS)}; is this a "
                                f"results.csv of another version? use a new --out")
        rows, lines = [], {}
        for values in reader:
            if len(values) != len(COLUMNS) or values[6] not in ("True", "False"):
                continue
            row = dict(zip(COLUMNS, values, strict=True))
            _refuse_a_second_row(path, row, lines, line=reader.line_num)
            rows.append(row)
    except csv.Error as error:  # a NUL byte, a broken quote
        raise CampaignError(f"{path}:{reader.line_num}: not a CSV row ({error}); is the file "
                            "damaged? restore it or use a new --out") from None
    return rows


def _text(path: Path) -> str:
    """The file as text: UTF-8 and no NUL (what a damaged or foreign file has)."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise CampaignError(f"{path}: byte {error.start} is not UTF-8 text; a campaign file "
                            "holds text only: restore it or use a new --out") from None
    if "\0" in text:
        line = text.count("\n", 0, text.index("\0")) + 1
        raise CampaignError(f"{path}:{line}: a NUL byte; a campaign file holds text only: "
                            "restore it or use a new --out")
    return text


def _refuse_a_second_row(path: Path, row: Row, lines: dict[RowKey, int], *, line: int) -> None:
    """Two rows of one trial (a copied or merged file) would leave its outcome to chance."""
    key = tuple(row[c] for c in KEY_COLUMNS)
    if key in lines:
        named = ", ".join(f"{c}={v}" for c, v in zip(KEY_COLUMNS, key, strict=True))
        raise CampaignError(f"{path}: lines {lines[key]} and {line} are both the trial "
                            f"{named}; a trial has one row: delete one of them")
    lines[key] = line


def write_rows(path: Path, rows: Iterable[Row]) -> None:
    """Atomically replace ``path`` with ``rows`` (the canonical file)."""
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_atomically(path, text.getvalue())  # a full disk leaves no partial behind


class RowAppender:
    """Appends one row per finished trial and flushes it, so a kill loses at most that row."""

    def __init__(self, path: Path) -> None:
        self._path = path
        self._handle: TextIO = path.open("a", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._handle, fieldnames=COLUMNS, lineterminator="\n")

    def append(self, row: Row) -> None:
        try:
            self._writer.writerow(row)
            self._handle.flush()
        except OSError as error:  # a torn last line is dropped by the next read_rows
            if no_space(error):
                raise NoSpaceError(error.errno, f"{self._path}: no space left on device") \
                    from None
            raise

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
        by_key.setdefault(key, row)  # read_rows refused a file with two rows of a trial
    return sorted(by_key.values(), key=lambda r: index[tuple(r[c] for c in KEY_COLUMNS)])


# --------------------------------------------------------------------------- the manifest
def check_manifest(path: Path, *, seed: int, weights: Mapping[str, Mapping[str, str]],
                   sensor: str = DEFAULT_SENSOR_PROFILE,
                   physics: str = DEFAULT_PHYSICS) -> dict[str, Any]:
    """What the rows in DIR were produced with must match what this run would use (a
    campaign.json without ``physics`` was run on the reference physics)."""
    trees = {shipped.shown(p): file_sha256(p) for p in TREE_FILES}
    manifest = {"seed": seed, "sensor": sensor, "physics": physics, "trees": trees,
                "weights": dict(weights)}
    if not path.exists():
        return manifest
    old = _read_manifest(path)
    if old.get("physics", DEFAULT_PHYSICS) != physics:
        raise CampaignError(f"{path.parent} holds a campaign on physics "
                            f"{old.get('physics', DEFAULT_PHYSICS)!r}, not {physics!r}: use a "
                            "new --out")
    if old.get("sensor", DEFAULT_SENSOR_PROFILE) != sensor:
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




def _read_manifest(path: Path) -> dict[str, Any]:
    """campaign.json as a JSON object; CampaignError naming the file if it is anything else."""
    why = None
    try:
        old = json.loads(_text(path))
    except json.JSONDecodeError as error:
        why = f"not JSON (line {error.lineno}, column {error.colno}: {error.msg})"
    except RecursionError:
        why = "nested too deeply to be a campaign file"
    else:
        if not isinstance(old, dict):
            why = f"a JSON {type(old).__name__}, not an object"
        elif not isinstance(old.get("weights", {}), dict) or not all(
                isinstance(entry, dict) and isinstance(entry.get("sha256"), str)
                for entry in old.get("weights", {}).values()):
            why = "'weights' is not a table of {path, sha256} entries"
        elif not isinstance(old.get("invocations", []), list):
            why = "'invocations' is not a list"
    if why is not None:
        raise CampaignError(f"{path}: {why}; it records the campaign's seed, trees and "
                            "history: restore it or use a new --out")
    return old
