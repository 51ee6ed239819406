"""The campaign's protocol and plan: tables, objects, methods, the trial keys and their seeds."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

from placing_bt import shipped
from placing_bt.backends import DEFAULT_SENSOR_PROFILE
from sim_world.physics_settings import DEFAULT_PHYSICS

TREE = shipped.folder("trees") / "place_object.xml"
TREE_FILES = (TREE, shipped.folder("trees") / "lib" / "place.xml")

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
RowKey = tuple[str, ...]  # how results.csv names a trial (its key columns)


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
    sensor: str = DEFAULT_SENSOR_PROFILE  # the simulated sensor-and-grasp profile
    physics: str = DEFAULT_PHYSICS  # the simulated physics settings (sim_world/physics_settings)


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
    sensor: str = DEFAULT_SENSOR_PROFILE
    physics: str = DEFAULT_PHYSICS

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
                                     repeat=repeat), sensor=config.sensor,
                     physics=config.physics)
            for cell in cells
            for pose in range(config.arm_poses)
            for deg in config.in_hand_deg
            for repeat in range(config.trials_per_cell)]


