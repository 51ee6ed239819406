"""The ros2 backend's configuration: every topic, controller, joint and frame name, from one
TOML file (``tiago.toml`` beside this module holds TIAGo's defaults).

``load_config(path)`` reads a file over the defaults (a table left out keeps its defaults);
an unknown table or key, or a value of the wrong type, raises ``BadInput`` naming the file,
the key and what is allowed.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from py_trees_btcpp.diagnostics import BadInput

DEFAULT_FILE = Path(__file__).with_name("tiago.toml")
RELIABILITIES = ("reliable", "best_effort")


@dataclass(frozen=True)
class TopicQos:
    reliability: str
    depth: int


@dataclass(frozen=True)
class Ros2Config:
    """The parsed file: ``values`` by table, each a dict (checked against the defaults)."""

    source: Path
    values: dict[str, dict[str, Any]]

    def node(self, key: str) -> Any:
        return self.values["node"][key]

    def topic(self, key: str) -> str:
        return self.values["topics"][key]

    def qos(self, key: str) -> TopicQos:
        entry = self.values["qos"][key]
        return TopicQos(reliability=entry["reliability"], depth=int(entry["depth"]))

    def controller_topic(self, part: str) -> str:
        return f"/{self.values['controllers'][part]}/joint_trajectory"

    def joints(self, part: str) -> Any:
        return self.values["joints"][part]

    def frame(self, key: str) -> Any:
        return self.values["frames"][key]

    @property
    def lockstep(self) -> bool:
        return bool(self.values["sim"]["enabled"])

    def sim(self, key: str) -> Any:
        return self.values["sim"][key]

    def required_topics(self) -> dict[str, str]:
        """Topics that must deliver at start and stay fresh: {role: topic}."""
        roles = ("clock", "joint_states", "wrench", "tactile_left", "tactile_right")
        return {role: self.topic(role) for role in roles
                if role != "clock" or self.node("use_sim_time")}


def _read(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text())
    except OSError as error:
        raise BadInput(f"--robot-config {path}: cannot read it ({error.strerror})") from None
    except tomllib.TOMLDecodeError as error:
        raise BadInput(f"--robot-config {path}: not valid TOML: {error}") from None


def _same_kind(default: Any, value: Any) -> bool:
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(default, bool) and isinstance(value, bool)
    if isinstance(default, float):
        return isinstance(value, (int, float))
    return isinstance(value, type(default))


def _check_value(path: Path, where: str, default: Any, value: Any) -> None:
    if not _same_kind(default, value):
        raise BadInput(f"--robot-config {path}: {where} must be a {type(default).__name__} "
                       f"like {default!r}, got {value!r}")
    if isinstance(default, dict):
        for key, item in value.items():
            if key not in default:
                raise BadInput(f"--robot-config {path}: unknown key {where}.{key}; allowed: "
                               f"{', '.join(default)}")
            _check_value(path, f"{where}.{key}", default[key], item)
    if isinstance(default, list) and len(value) != len(default):
        raise BadInput(f"--robot-config {path}: {where} must have {len(default)} entries, got "
                       f"{len(value)}")
    if where.startswith("qos.") and where.endswith(".reliability") and \
            value not in RELIABILITIES:
        raise BadInput(f"--robot-config {path}: {where} must be one of "
                       f"{', '.join(RELIABILITIES)}, got {value!r}")


def load_config(path: Path | None = None) -> Ros2Config:
    """The defaults, overridden by ``path`` (None: the defaults alone)."""
    values = _read(DEFAULT_FILE)
    if path is None:
        return Ros2Config(source=DEFAULT_FILE, values=values)
    override = _read(path)
    for table, entries in override.items():
        if table not in values:
            raise BadInput(f"--robot-config {path}: unknown table [{table}]; allowed: "
                           f"{', '.join(values)}")
        if not isinstance(entries, dict):
            raise BadInput(f"--robot-config {path}: [{table}] must be a table")
        for key, value in entries.items():
            if key not in values[table]:
                raise BadInput(f"--robot-config {path}: unknown key {table}.{key}; allowed: "
                               f"{', '.join(values[table])}")
            default = values[table][key]
            _check_value(path, f"{table}.{key}", default, value)
            values[table][key] = {**default, **value} if isinstance(default, dict) else value
    for key in ("startup_timeout", "response_timeout", "stale_after", "stall_after",
                "command_horizon"):
        if not values["node"][key] > 0:
            raise BadInput(f"--robot-config {path}: node.{key} must be > 0 s, got "
                           f"{values['node'][key]}")
    return Ros2Config(source=path, values=values)
