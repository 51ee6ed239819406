"""The evaluation campaign: the paper's Tables 1 and 2 as simulated placing trials.

    placing-bt evaluate [--tables 1,2] [--objects ...] [--methods ...] [--arm-poses N]
                        [--in-hand-angles DEG ...] [--trials-per-cell K] [--workers N]
                        [--seed S] [--max-trials N] --out DIR

Protocol (the paper, section 4): every method places every object from 5 arm poses (indices
0..4 of ``sim_world/placing_poses.toml``) x 4 in-hand angles (-40, -15, 15, 40 deg about the
pad normal, two tilts each way like the variations of the paper's Fig. 2b), 20 trials per object
and method. Table 1: oracle ("OptiTrack"), the three PlaceNets, PCA, Hough and the structure
tensor on the training cylinder and cuboid; Table 2: the two tactile PlaceNets and the three
line fitters on the seven household objects.

Every trial is ``run_trial`` on ``trees/place_object.xml`` with port overrides (object,
method, arm_pose, in_hand_deg, seed), i.e. exactly what ``placing-bt run`` does. Its seed comes
from a SHA-256 of (campaign seed, object, method, pose, angle, repeat), so a campaign is the
same whatever the number of workers or the order the trials finish in.

Writes to DIR: ``results.csv`` (one row per trial, appended and flushed as trials finish, then
rewritten in the canonical plan order), ``campaign.json`` (what a resume must match),
``summary.json``, ``table1.md`` / ``table2.md`` and PNG plots. A re-run of the same command
skips the trials already in ``results.csv``: an interrupted campaign resumes, and a campaign
with more methods (e.g. once PlaceNet weights exist) only runs the new trials.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import os
import re
import signal
import statistics
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TextIO

REPO = Path(__file__).resolve().parents[1]
TREE = REPO / "trees" / "place_object.xml"
TREE_FILES = (TREE, REPO / "trees" / "lib" / "place.xml")

DEFAULT_ARM_POSES = 5
DEFAULT_IN_HAND_DEG: tuple[float, ...] = (-40.0, -15.0, 15.0, 40.0)
TRAINING_OBJECTS: tuple[str, ...] = ("cylinder", "cuboid")
HOUSEHOLD_OBJECTS: tuple[str, ...] = ("pringles", "glue_bottle", "tabasco", "mallow_pop",
                                      "cheez_it", "shampoo", "lipstick")
Z_95 = 1.959963984540054  # two-sided 95% standard normal quantile

EXIT_OK, EXIT_INCOMPLETE, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


@dataclass(frozen=True)
class TableSpec:
    number: int
    title: str
    objects: tuple[str, ...]
    methods: tuple[str, ...]


TABLES: dict[int, TableSpec] = {
    1: TableSpec(1, "the two training objects",
                 TRAINING_OBJECTS,
                 ("oracle", "placenet-tactile", "placenet-tactile-ft", "placenet-ft", "pca",
                  "hough", "structure-tensor")),
    2: TableSpec(2, "seven unseen household objects",
                 HOUSEHOLD_OBJECTS,
                 ("placenet-tactile", "placenet-tactile-ft", "pca", "hough",
                  "structure-tensor")),
}

METHOD_LABELS: dict[str, str] = {
    "oracle": "OptiTrack (oracle)", "placenet-tactile": "Tactile PlaceNet",
    "placenet-tactile-ft": "Tactile + F/T PlaceNet", "placenet-ft": "F/T PlaceNet",
    "pca": "PCA (Tactile)", "hough": "Hough (Tactile)",
    "structure-tensor": "Structure tensor (Tactile)",
}
OBJECT_LABELS: dict[str, str] = {
    "cylinder": "Cylinder", "cuboid": "Cuboid", "pringles": "Pringles",
    "glue_bottle": "Glue Bottle", "tabasco": "Tabasco", "mallow_pop": "Mallow Pop",
    "cheez_it": "Cheez It", "shampoo": "Shampoo", "lipstick": "Lipstick",
}

# The paper's numbers (real TIAGo), cell = (success, angular error) as printed; None = blank.
PaperCell = tuple[str, str | None]
PAPER: dict[int, dict[str, dict[str, PaperCell]]] = {
    1: {
        "oracle": {"cylinder": ("90%", None), "cuboid": ("95%", None),
                   "average": ("92.5%", None)},
        "placenet-tactile": {"cylinder": ("95%", "0.06 ± 0.03"),
                             "cuboid": ("85%", "0.17 ± 0.12"),
                             "average": ("90.0%", "0.11 ± 0.08")},
        "placenet-tactile-ft": {"cylinder": ("90%", "0.08 ± 0.04"),
                                "cuboid": ("85%", "0.16 ± 0.19"),
                                "average": ("87.5%", "0.12 ± 0.08")},
        "placenet-ft": {"cylinder": ("15%", "0.38 ± 0.26"), "cuboid": ("25%", "0.39 ± 0.32"),
                        "average": ("20.0%", "0.38 ± 0.29")},
        "pca": {"cylinder": ("90%", "0.07 ± 0.02"), "cuboid": ("10%", "0.83 ± 0.42"),
                "average": ("50%", "0.45 ± 0.22")},
        "hough": {"cylinder": ("80%", "0.09 ± 0.04"), "cuboid": ("10%", "0.76 ± 0.37"),
                  "average": ("45%", "0.42 ± 0.21")},
    },
    2: {
        "placenet-tactile": {
            "pringles": ("90%", "0.07 ± 0.03"), "glue_bottle": ("85%", "0.08 ± 0.04"),
            "tabasco": ("85%", "0.10 ± 0.13"), "mallow_pop": ("80%", "0.16 ± 0.10"),
            "cheez_it": ("80%", "0.10 ± 0.06"), "shampoo": ("85%", "0.06 ± 0.03"),
            "lipstick": ("90%", None), "average": ("85%", "0.09 ± 0.07")},
        "placenet-tactile-ft": {
            "pringles": ("85%", "0.13 ± 0.20"), "glue_bottle": ("80%", "0.09 ± 0.04"),
            "tabasco": ("70%", "0.16 ± 0.10"), "mallow_pop": ("70%", "0.14 ± 0.10"),
            "cheez_it": ("85%", "0.05 ± 0.06"), "shampoo": ("75%", "0.10 ± 0.06"),
            "lipstick": ("80%", None), "average": ("77%", "0.12 ± 0.10")},
        "pca": {
            "pringles": ("90%", "0.08 ± 0.06"), "glue_bottle": ("90%", "0.07 ± 0.03"),
            "tabasco": ("15%", "0.79 ± 0.61"), "mallow_pop": ("20%", "0.70 ± 0.45"),
            "cheez_it": ("80%", "0.09 ± 0.05"), "shampoo": ("75%", "0.08 ± 0.0"),
            "lipstick": ("85%", None), "average": ("65%", "0.30 ± 0.24")},
        "hough": {
            "pringles": ("85%", "0.11 ± 0.06"), "glue_bottle": ("80%", "0.10 ± 0.03"),
            "tabasco": ("60%", "0.20 ± 0.30"), "mallow_pop": ("50%", "0.35 ± 0.37"),
            "cheez_it": ("70%", "0.12 ± 0.08"), "shampoo": ("70%", "0.16 ± 0.32"),
            "lipstick": ("80%", None), "average": ("70%", "0.17 ± 0.17")},
    },
}

COLUMNS: tuple[str, ...] = ("object", "method", "arm_pose", "in_hand_deg", "repeat", "seed",
                            "success", "angular_error_rad", "failure_reason", "sim_time_s",
                            "wall_time_s")
KEY_COLUMNS: tuple[str, ...] = COLUMNS[:6]
WALL_COLUMNS: tuple[str, ...] = ("wall_time_s",)  # the only columns a re-run may change

Row = dict[str, str]
RowKey = tuple[str, ...]


class CampaignError(ValueError):
    """The campaign cannot start: the message names what is wrong."""


# --------------------------------------------------------------------------- the plan
@dataclass(frozen=True)
class CampaignConfig:
    """What to run; ``objects`` / ``methods`` None = each table's own set."""

    tables: tuple[int, ...] = (1, 2)
    objects: tuple[str, ...] | None = None
    methods: tuple[str, ...] | None = None
    arm_poses: int = DEFAULT_ARM_POSES
    in_hand_deg: tuple[float, ...] = DEFAULT_IN_HAND_DEG
    trials_per_cell: int = 1
    seed: int = 0


@dataclass(frozen=True)
class Cell:
    """One table cell: a method on an object."""

    table: int
    object: str
    method: str


@dataclass(frozen=True)
class TrialKey:
    """One trial of the plan; ``row_key`` is how results.csv names it."""

    object: str
    method: str
    arm_pose: int
    in_hand_deg: float
    repeat: int
    seed: int

    @property
    def row_key(self) -> RowKey:
        return (self.object, self.method, str(self.arm_pose), format_deg(self.in_hand_deg),
                str(self.repeat), str(self.seed))


def format_deg(deg: float) -> str:
    """One spelling per angle ("-40", "12.5"), used in the CSV, the key and the port."""
    return format(float(deg), "g")


def trial_seed(*, campaign_seed: int, object: str, method: str, arm_pose: int,
               in_hand_deg: float, repeat: int) -> int:
    """A stable 31-bit seed per trial (SHA-256, not Python's per-process salted hash())."""
    text = f"{campaign_seed}/{object}/{method}/{arm_pose}/{format_deg(in_hand_deg)}/{repeat}"
    digest = hashlib.sha256(text.encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


def table_of(obj: str) -> int:
    """Training objects belong to Table 1, every other catalogue object to Table 2 (unseen)."""
    return 1 if obj in TRAINING_OBJECTS else 2


def plan_cells(config: CampaignConfig) -> list[Cell]:
    """The table cells, in table order: each table's objects x methods (or the overrides)."""
    cells: list[Cell] = []
    for number in config.tables:
        if number not in TABLES:
            raise CampaignError(f"unknown table {number}; known: {', '.join(map(str, TABLES))}")
        table = TABLES[number]
        objects = table.objects if config.objects is None else tuple(
            o for o in config.objects if table_of(o) == number)
        methods = table.methods if config.methods is None else config.methods
        cells += [Cell(number, obj, method) for obj in objects for method in methods]
    if config.objects is not None:
        stray = [o for o in config.objects if table_of(o) not in config.tables]
        if stray:
            raise CampaignError(
                f"object(s) {', '.join(stray)} belong to no selected table (--tables "
                f"{','.join(map(str, config.tables))}); training objects "
                f"({', '.join(TRAINING_OBJECTS)}) are Table 1, all others Table 2")
    if not cells:
        raise CampaignError("the campaign has no trials: check --tables, --objects, --methods")
    return cells


def plan_trials(config: CampaignConfig, cells: Sequence[Cell]) -> list[TrialKey]:
    """Every trial in the canonical order: cell, arm pose, in-hand angle, repeat."""
    return [TrialKey(object=cell.object, method=cell.method, arm_pose=pose, in_hand_deg=deg,
                     repeat=repeat,
                     seed=trial_seed(campaign_seed=config.seed, object=cell.object,
                                     method=cell.method, arm_pose=pose, in_hand_deg=deg,
                                     repeat=repeat))
            for cell in cells
            for pose in range(config.arm_poses)
            for deg in config.in_hand_deg
            for repeat in range(config.trials_per_cell)]


# --------------------------------------------------------------------------- preflight
def preflight(config: CampaignConfig, cells: Sequence[Cell]) -> dict[str, dict[str, str]]:
    """Check everything a trial would reject, before any trial runs; the weights in use.

    Returns {method: {"path", "sha256"}} for the placenet-* methods, so that a resume can tell
    whether the model changed under it.
    """
    from placing_bt.estimation import METHODS
    from sim_world.objects import load_catalogue
    from sim_world.world import MAX_IN_HAND_DEG, load_placing_poses

    catalogue = load_catalogue()
    for obj in sorted({cell.object for cell in cells}):
        try:
            catalogue.get_object(obj)
        except KeyError as error:
            raise CampaignError(str(error.args[0])) from None
    unknown = sorted({c.method for c in cells} - set(METHODS))
    if unknown:
        raise CampaignError(f"unknown method(s) {', '.join(unknown)}; known: "
                            f"{', '.join(METHODS)}")
    poses = len(load_placing_poses())
    if not 1 <= config.arm_poses <= poses:
        raise CampaignError(f"--arm-poses {config.arm_poses}: the world has {poses} placing "
                            f"poses (indices 0..{poses - 1}); give 1..{poses}")
    bad = [d for d in config.in_hand_deg if not abs(d) <= MAX_IN_HAND_DEG]
    if bad or not config.in_hand_deg:
        raise CampaignError(f"--in-hand-angles: need angles in -{MAX_IN_HAND_DEG:.0f}.."
                            f"{MAX_IN_HAND_DEG:.0f} deg (got {list(config.in_hand_deg)})")
    if len(set(map(format_deg, config.in_hand_deg))) != len(config.in_hand_deg):
        raise CampaignError(f"--in-hand-angles: repeated angle in {list(config.in_hand_deg)}")
    if config.trials_per_cell < 1:
        raise CampaignError("--trials-per-cell must be >= 1")
    return _check_weights(sorted({c.method for c in cells if c.method.startswith("placenet-")}))


def _check_weights(methods: Iterable[str]) -> dict[str, dict[str, str]]:
    """Load each placenet's default weights once here: a missing file stops the campaign."""
    from placing_bt.estimation import EstimatorError, default_weights, make_estimator

    weights: dict[str, dict[str, str]] = {}
    for method in methods:
        path = default_weights(method)
        if not path.is_file():
            raise CampaignError(
                f"method {method} needs its weights {path}, which do not exist yet (train them "
                f"with `placing-bt train`, or leave the method out with --methods)")
        try:
            make_estimator(method)
        except EstimatorError as error:
            raise CampaignError(f"method {method}: {error}") from None
        weights[method] = {"path": str(path), "sha256": _sha256(path)}
    return weights


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# --------------------------------------------------------------------------- one trial
def _init_worker(log_path: str, uses_torch: bool) -> None:
    """Runs once per worker process: imports, single-threaded torch, quiet C libraries."""
    # Ctrl-C goes to the whole process group; only the parent handles it. A worker that saw
    # it would let the Runner turn the trial into an INTERRUPTED result.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # PyBullet prints on every connect straight to fd 1/2; keep it out of the progress bar.
    log = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.close(log)
    import placing_bt.trial  # noqa: F401 - import once per worker, reused by every trial
    import sim_world.world  # noqa: F401

    if uses_torch:
        import torch

        # Two workers on two cores: intra-op threads would only fight each other, and one
        # thread keeps the float results independent of the machine's core count.
        torch.set_num_threads(1)


def run_one(key: TrialKey) -> Row | None:
    """Run one trial through the real tree file; its CSV row (None if it was interrupted)."""
    from placing_bt.trial import TrialSpec, run_trial

    ports = {"object": key.object, "method": key.method, "arm_pose": str(key.arm_pose),
             "in_hand_deg": format_deg(key.in_hand_deg), "seed": str(key.seed)}
    started = time.perf_counter()
    result = run_trial(TrialSpec(tree=TREE, ports=ports, seed=key.seed)).result
    wall = time.perf_counter() - started  # tree load + world build + run
    if result.status == "INTERRUPTED":
        return None
    error = result.angular_error_rad
    reason = (result.failure_reason or "").replace("\r", " ").replace("\n", " ")
    return dict(zip(COLUMNS, (*key.row_key, str(bool(result.success)),
                              "" if error is None else repr(float(error)),
                              "" if result.success else reason,
                              repr(float(result.sim_time_s)), f"{wall:.3f}"), strict=True))


# --------------------------------------------------------------------------- results.csv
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
def check_manifest(path: Path, *, seed: int, weights: Mapping[str, Mapping[str, str]]
                   ) -> dict[str, Any]:
    """What the rows in DIR were produced with must match what this run would use."""
    trees = {str(p.relative_to(REPO)): _sha256(p) for p in TREE_FILES}
    manifest = {"seed": seed, "trees": trees, "weights": dict(weights)}
    if not path.exists():
        return manifest
    old = json.loads(path.read_text())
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


# --------------------------------------------------------------------------- the campaign
@dataclass
class Outcome:
    """What one invocation did."""

    total: int
    done: int
    ran: int
    complete: bool
    interrupted: bool
    wall_s: float


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def run_campaign(config: CampaignConfig, *, out: Path, workers: int | None = None,
                 limit: int | None = None, progress: bool = True) -> Outcome:
    """Run (or resume) the campaign into ``out``; the report files once it is complete."""
    started = time.perf_counter()
    cells = plan_cells(config)
    plan = plan_trials(config, cells)
    weights = preflight(config, cells)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "results.csv"
    manifest_path = out / "campaign.json"
    manifest = check_manifest(manifest_path, seed=config.seed, weights=weights)
    rows = order_rows(read_rows(csv_path), plan)
    write_rows(csv_path, rows)  # canonical, and any torn last line gone before appending
    manifest_path.write_text(json.dumps(manifest, indent=2) + "\n")
    done = {tuple(r[c] for c in KEY_COLUMNS) for r in rows}
    todo = [key for key in plan if key.row_key not in done]
    if limit is not None:
        todo = todo[:max(0, limit)]
    outcome = Outcome(total=len(plan), done=len(rows), ran=0, complete=False,
                      interrupted=False, wall_s=0.0)
    try:
        for row in _execute(todo, workers=workers or default_workers(), out=out,
                            uses_torch=bool(weights), progress=progress, initial=len(rows),
                            total=len(plan)):
            rows.append(row)
            outcome.ran += 1
    except KeyboardInterrupt:
        outcome.interrupted = True
    finally:
        rows = order_rows(rows, plan)
        write_rows(csv_path, rows)
    outcome.done = len(rows)
    outcome.complete = len(rows) == len(plan)
    outcome.wall_s = time.perf_counter() - started
    if outcome.ran:
        # The campaign's time is the sum over the invocations that ran its trials.
        manifest.setdefault("invocations", []).append(
            {"trials": outcome.ran, "wall_s": round(outcome.wall_s, 1),
             "workers": workers or default_workers(), "interrupted": outcome.interrupted,
             "git": _git_revision()})
        manifest_path.write_text(json.dumps(manifest, indent=2) + "\n")
    if outcome.complete:
        write_reports(out=out, config=config, cells=cells, rows=rows, weights=weights,
                      invocations=manifest.get("invocations", []))
    return outcome


def _execute(todo: Sequence[TrialKey], *, workers: int, out: Path, uses_torch: bool,
             progress: bool, initial: int, total: int) -> Iterator[Row]:
    """Run ``todo`` in a spawn pool, appending each finished row to results.csv."""
    if not todo:
        return
    import multiprocessing

    from tqdm import tqdm

    appender = RowAppender(out / "results.csv")
    # spawn, not fork: the parent may hold torch and PyBullet state a fork would duplicate.
    context = multiprocessing.get_context("spawn")
    bar = tqdm(total=total, initial=initial, unit="trial", disable=not progress,
               dynamic_ncols=True, desc="evaluate", smoothing=0.05)
    successes = 0
    try:
        with context.Pool(processes=max(1, min(workers, len(todo))), initializer=_init_worker,
                          initargs=(str(out / "workers.log"), uses_torch)) as pool:
            for row in pool.imap_unordered(run_one, todo, chunksize=1):
                if row is None:
                    continue  # interrupted in the worker: not a result, it runs again
                appender.append(row)
                successes += row["success"] == "True"
                bar.update(1)
                bar.set_postfix_str(f"{row['object']} {row['method']}, "
                                    f"{successes} placed this run")
                yield row
    finally:
        bar.close()
        appender.close()


# --------------------------------------------------------------------------- statistics
def wilson_interval(successes: int, n: int, *, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95% by default); (0, 1) for n = 0."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    # Pin the ends against float error: k = 0 gives exactly 0, k = n exactly 1.
    lower = max(0.0, centre - half) if successes > 0 else 0.0
    upper = min(1.0, centre + half) if successes < n else 1.0
    return lower, upper


def _mean_std(values: Sequence[float]) -> tuple[float | None, float | None]:
    if not values:
        return None, None
    # Sample std (n-1), as a real-robot table would report; a single value has std 0.
    return statistics.fmean(values), statistics.stdev(values) if len(values) > 1 else 0.0


def _reason_class(reason: str) -> str:
    """Failure reasons without their numbers, so that they count together."""
    return re.sub(r"-?\d+(\.\d+)?", "#", reason)


def cell_stats(rows: Sequence[Row]) -> dict[str, Any]:
    """n, successes, rate, Wilson 95%, angular error (valid estimates), failure classes."""
    n = len(rows)
    k = sum(r["success"] == "True" for r in rows)
    errors = [float(r["angular_error_rad"]) for r in rows if r["angular_error_rad"]]
    mean, std = _mean_std(errors)
    lo, hi = wilson_interval(k, n)
    failures = Counter(_reason_class(r["failure_reason"]) for r in rows if r["success"] != "True")
    return {"n": n, "successes": k, "success_rate": k / n if n else None, "wilson95": [lo, hi],
            "angular_error": {"n": len(errors), "mean": mean, "std": std},
            "failures": dict(sorted(failures.items()))}


def average_stats(per_object: Sequence[Mapping[str, Any]], rows: Sequence[Row]
                  ) -> dict[str, Any]:
    """The Average column as the paper computes it, plus the pooled figures.

    Success: pooled over the objects (= the mean of the object rates for equal n), with its
    Wilson interval. Angular error: mean of the per-object means +- mean of the per-object
    stds (the paper's Average; e.g. Table 1, PCA: 0.07 +- 0.02 and 0.83 +- 0.42 -> 0.45 +-
    0.22), and the pooled mean and std over every trial under "pooled".
    """
    stats = cell_stats(rows)
    means = [s["angular_error"]["mean"] for s in per_object if s["angular_error"]["n"]]
    stds = [s["angular_error"]["std"] for s in per_object if s["angular_error"]["n"]]
    stats["pooled_angular_error"] = stats["angular_error"]
    stats["angular_error"] = {"n": stats["pooled_angular_error"]["n"],
                              "mean": statistics.fmean(means) if means else None,
                              "std": statistics.fmean(stds) if stds else None}
    return stats


def summarize(cells: Sequence[Cell], rows: Sequence[Row]) -> dict[str, Any]:
    """{table: {"objects", "methods", "cells": {method: {object | "average": stats}}}}."""
    by_cell: dict[tuple[str, str], list[Row]] = {}
    for row in rows:
        by_cell.setdefault((row["object"], row["method"]), []).append(row)
    tables: dict[str, Any] = {}
    for number in dict.fromkeys(c.table for c in cells):
        mine = [c for c in cells if c.table == number]
        objects = list(dict.fromkeys(c.object for c in mine))
        methods = list(dict.fromkeys(c.method for c in mine))
        table: dict[str, Any] = {}
        for method in methods:
            per_object = {o: cell_stats(by_cell.get((o, method), [])) for o in objects}
            pooled = [r for o in objects for r in by_cell.get((o, method), [])]
            table[method] = {**per_object,
                             "average": average_stats(list(per_object.values()), pooled)}
        tables[str(number)] = {"title": TABLES[number].title, "objects": objects,
                               "methods": methods, "cells": table}
    return tables


# --------------------------------------------------------------------------- tables
def _percent(rate: float) -> str:
    text = f"{100 * rate:.1f}"
    return (text[:-2] if text.endswith(".0") else text) + "%"


def format_success(stats: Mapping[str, Any]) -> str:
    if not stats["n"]:
        return "—"
    lo, hi = stats["wilson95"]
    return f"{_percent(stats['success_rate'])} [{100 * lo:.0f}–{100 * hi:.0f}]"


def format_error(stats: Mapping[str, Any]) -> str:
    error = stats["angular_error"]
    if not error["n"]:
        return "—"
    text = f"{error['mean']:.2f} ± {error['std']:.2f}"
    # Errors exist only where the estimator gave an estimate: say so when some did not.
    return text if error["n"] == stats["n"] else f"{text} (n={error['n']})"


def render_table(number: int, table: Mapping[str, Any], *, trials_per_object: int) -> str:
    """Markdown like the paper's table: per method a "% Suc." and an "Ang.Err." row."""
    objects, methods = table["objects"], table["methods"]
    header = ["Method", "Metric", *(OBJECT_LABELS.get(o, o) for o in objects), "Average"]
    lines = [f"## Table {number}, simulated: placing methods on {table['title']}", "",
             f"{trials_per_object} trials per object and method. % Suc.: placing success "
             f"[Wilson 95% interval, %]. Ang.Err.: angle between the estimated and the true "
             f"placing normal, rad, mean ± sample std over the trials with a valid estimate "
             f"(n shown when fewer). Average: pooled success; mean of the per-object means ± "
             f"mean of the per-object stds, as in the paper (objects without any valid "
             f"estimate left out).", "",
             _md_row(header), _md_row(["---"] * len(header))]
    for method in methods:
        cells = [table["cells"][method][o] for o in [*objects, "average"]]
        label = METHOD_LABELS.get(method, method)
        lines.append(_md_row([label, "% Suc.", *map(format_success, cells)]))
        lines.append(_md_row(["", "Ang.Err.", *map(format_error, cells)]))
    return "\n".join(lines) + "\n"


def render_comparison_table(number: int, table: Mapping[str, Any]) -> str:
    """The same rows and columns, each cell "simulated / paper" (— where the paper has none)."""
    objects, methods = table["objects"], table["methods"]
    header = ["Method", "Metric", *(OBJECT_LABELS.get(o, o) for o in objects), "Average"]
    lines = [f"## Table {number}: simulated / the paper (real TIAGo, 20 trials per cell)", "",
             _md_row(header), _md_row(["---"] * len(header))]
    for method in methods:
        paper = PAPER.get(number, {}).get(method, {})
        columns = [*objects, "average"]
        ours = [table["cells"][method][o] for o in columns]
        theirs = [paper.get(o, ("—", None)) for o in columns]
        label = METHOD_LABELS.get(method, method)
        lines.append(_md_row([label, "% Suc.", *(
            f"{_percent(s['success_rate']) if s['n'] else '—'} / {p[0]}"
            for s, p in zip(ours, theirs, strict=True))]))
        lines.append(_md_row(["", "Ang.Err.", *(
            f"{_plain_error(s)} / {p[1] or '—'}" for s, p in zip(ours, theirs, strict=True))]))
    return "\n".join(lines) + "\n"


def _plain_error(stats: Mapping[str, Any]) -> str:
    error = stats["angular_error"]
    return f"{error['mean']:.2f} ± {error['std']:.2f}" if error["n"] else "—"


def _md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


# --------------------------------------------------------------------------- reports
def write_reports(*, out: Path, config: CampaignConfig, cells: Sequence[Cell],
                  rows: Sequence[Row], weights: Mapping[str, Any],
                  invocations: Sequence[Mapping[str, Any]]) -> None:
    """summary.json, tableN.md and the plots, from the complete results."""
    tables = summarize(cells, rows)
    per_object = config.arm_poses * len(config.in_hand_deg) * config.trials_per_cell
    for number, table in tables.items():
        text = render_table(int(number), table, trials_per_object=per_object)
        text += "\n" + render_comparison_table(int(number), table)
        (out / f"table{number}.md").write_text(text)
    summary = {
        "protocol": {**asdict(config), "tree": str(TREE.relative_to(REPO)),
                     "arm_pose_indices": list(range(config.arm_poses)),
                     "trials_per_object_and_method": per_object, "trials": len(rows),
                     "success": "CheckPlacement: upright within 10 deg, on the table, released"},
        "weights": dict(weights),
        "tables": tables,
        # Everything that may differ between two runs with the same seed lives here.
        "timing": {"campaign_wall_s": round(sum(i["wall_s"] for i in invocations), 1),
                   "invocations": list(invocations),
                   "trial_wall_mean_s": _rounded_mean([float(r["wall_time_s"]) for r in rows]),
                   "trial_wall_sum_s": round(sum(float(r["wall_time_s"]) for r in rows), 1),
                   "git": _git_revision()},
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    write_plots(out=out, tables=tables, rows=rows, in_hand_deg=config.in_hand_deg)


def _rounded_mean(values: Sequence[float]) -> float | None:
    return round(statistics.fmean(values), 3) if values else None


def _git_revision() -> str | None:
    try:
        head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+uncommitted" if dirty else "")


def write_plots(*, out: Path, tables: Mapping[str, Any], rows: Sequence[Row],
                in_hand_deg: Sequence[float]) -> None:
    """Per table: success per method and object, error distributions, error vs angle."""
    import matplotlib

    matplotlib.use("Agg")  # files only: no display on a campaign machine
    import matplotlib.pyplot as plt

    for number, table in tables.items():
        mine = [r for r in rows if r["method"] in table["methods"]
                and r["object"] in table["objects"]]
        for name, draw in (("success", _plot_success), ("angular_error", _plot_errors),
                           ("error_vs_in_hand_angle", _plot_error_vs_angle)):
            figure = draw(plt, table=table, rows=mine, in_hand_deg=in_hand_deg)
            figure.suptitle(f"Table {number}, simulated: {table['title']}", fontsize=10)
            figure.savefig(out / f"{name}_table{number}.png", dpi=110, bbox_inches="tight")
            plt.close(figure)


def _plot_success(plt: Any, *, table: Mapping[str, Any], rows: Sequence[Row],
                  in_hand_deg: Sequence[float]) -> Any:
    columns = [*table["objects"], "average"]
    methods = table["methods"]
    figure, axes = plt.subplots(figsize=(max(6.0, 1.3 * len(columns) + 2), 4))
    width = 0.8 / len(methods)
    for i, method in enumerate(methods):
        stats = [table["cells"][method][c] for c in columns]
        rates = [100 * (s["success_rate"] or 0.0) for s in stats]
        below = [r - 100 * s["wilson95"][0] for r, s in zip(rates, stats, strict=True)]
        above = [100 * s["wilson95"][1] - r for r, s in zip(rates, stats, strict=True)]
        x = [j + (i - (len(methods) - 1) / 2) * width for j in range(len(columns))]
        axes.bar(x, rates, width, yerr=[below, above], capsize=2,
                 label=METHOD_LABELS.get(method, method))
    axes.set_xticks(range(len(columns)), [OBJECT_LABELS.get(c, c.title()) for c in columns],
                    rotation=20)
    axes.set_ylabel("placing success, % (Wilson 95%)")
    axes.set_ylim(0, 105)
    axes.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return figure


def _plot_errors(plt: Any, *, table: Mapping[str, Any], rows: Sequence[Row],
                 in_hand_deg: Sequence[float]) -> Any:
    methods = table["methods"]
    figure, axes = plt.subplots(figsize=(max(6.0, 1.1 * len(methods) + 2), 4))
    data = [[float(r["angular_error_rad"]) for r in rows
             if r["method"] == m and r["angular_error_rad"]] for m in methods]
    axes.boxplot([d or [math.nan] for d in data], showfliers=False)
    for i, values in enumerate(data, start=1):
        # Every trial as a dot, beside the box, with a deterministic jitter.
        jitter = [i + 0.25 + 0.1 * ((j * 0.618) % 1 - 0.5) for j in range(len(values))]
        axes.plot(jitter, values, ".", markersize=3, alpha=0.5, color="tab:gray")
    axes.set_xticks(range(1, len(methods) + 1),
                    [METHOD_LABELS.get(m, m) for m in methods], rotation=20, fontsize=8)
    axes.set_ylabel("angular error, rad (all objects)")
    return figure


def _plot_error_vs_angle(plt: Any, *, table: Mapping[str, Any], rows: Sequence[Row],
                         in_hand_deg: Sequence[float]) -> Any:
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(6.5, 6), sharex=True)
    angles = sorted(in_hand_deg)
    for method in table["methods"]:
        mine = [r for r in rows if r["method"] == method]
        means, stds, rates = [], [], []
        for angle in angles:
            at = [r for r in mine if float(r["in_hand_deg"]) == angle]
            mean, std = _mean_std([float(r["angular_error_rad"]) for r in at
                                   if r["angular_error_rad"]])
            means.append(math.nan if mean is None else mean)
            stds.append(math.nan if std is None else std)
            rates.append(100 * sum(r["success"] == "True" for r in at) / max(1, len(at)))
        label = METHOD_LABELS.get(method, method)
        top.errorbar(angles, means, yerr=stds, marker="o", capsize=2, label=label)
        bottom.plot(angles, rates, marker="o", label=label)
    top.set_ylabel("angular error, rad\n(mean ± std)")
    bottom.set_ylabel("placing success, %")
    bottom.set_xlabel("in-hand angle about the pad normal, deg")
    bottom.set_ylim(-5, 105)
    top.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return figure


# --------------------------------------------------------------------------- the command
def _split(values: Sequence[str] | None) -> tuple[str, ...] | None:
    """nargs lists that may also be comma-separated: "a b", "a,b" or "a, b"."""
    if values is None:
        return None
    return tuple(item.strip() for value in values for item in value.split(",") if item.strip())


def add_subcommand(sub: argparse._SubParsersAction) -> None:
    """Register ``placing-bt evaluate``."""
    parser = sub.add_parser(
        "evaluate", help="the paper's Tables 1 and 2 as simulated placing trials",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tables", default="1,2",
                        help="tables to run: 1 (training objects), 2 (household); default 1,2")
    parser.add_argument("--objects", nargs="+", metavar="OBJECT",
                        help="only these objects (each goes to its table)")
    parser.add_argument("--methods", nargs="+", metavar="METHOD",
                        help="these methods instead of each table's own")
    parser.add_argument("--arm-poses", type=int, default=DEFAULT_ARM_POSES, metavar="N",
                        help="arm poses 0..N-1 of sim_world/placing_poses.toml (default 5)")
    parser.add_argument("--in-hand-angles", nargs="+", metavar="DEG",
                        default=[format_deg(d) for d in DEFAULT_IN_HAND_DEG],
                        help="in-hand angles about the pad normal, deg (default -40 -15 15 40)")
    parser.add_argument("--trials-per-cell", type=int, default=1, metavar="K",
                        help="repeats of each (object, method, pose, angle) with own seeds")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="parallel processes (default: all cores)")
    parser.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    parser.add_argument("--max-trials", type=int, default=None, metavar="N",
                        help="run at most N new trials now; the same command resumes")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="results folder (outside the repository)")
    parser.set_defaults(func=cmd_evaluate)


def config_from_args(args: argparse.Namespace) -> CampaignConfig:
    try:
        tables = tuple(int(t) for t in _split([args.tables]) or ())
        angles = tuple(float(a) for a in _split(args.in_hand_angles) or ())
    except ValueError as error:
        raise CampaignError(f"--tables / --in-hand-angles: {error}") from None
    return CampaignConfig(tables=tables, objects=_split(args.objects),
                          methods=_split(args.methods), arm_poses=args.arm_poses,
                          in_hand_deg=angles, trials_per_cell=args.trials_per_cell,
                          seed=args.seed)


def cmd_evaluate(args: argparse.Namespace) -> int:
    try:
        config = config_from_args(args)
        outcome = run_campaign(config, out=args.out, workers=args.workers,
                               limit=args.max_trials, progress=not args.quiet)
    except CampaignError as error:
        print(f"placing-bt evaluate: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{outcome.done}/{outcome.total} trials in {args.out / 'results.csv'} "
          f"({outcome.ran} run now, {outcome.wall_s:.0f} s wall)", file=sys.stderr)
    if outcome.interrupted:
        print("interrupted: run the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not outcome.complete:
        print("stopped before the end (--max-trials): run the same command to go on",
              file=sys.stderr)
        return EXIT_INCOMPLETE
    print(f"tables, plots and summary.json in {args.out}", file=sys.stderr)
    return EXIT_OK
