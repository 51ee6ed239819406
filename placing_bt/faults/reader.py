"""Reading a fault plan file: TOML parsed with ``tomllib`` (never evaluated), checked, and every
problem reported as ``file:line: message``."""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from placing_bt.faults.conditions import Condition, parse_condition
from placing_bt.faults.errors import PlanError, PlanProblem, hint
from placing_bt.faults.globs import NodeGlob
from placing_bt.faults.plan import (
    FINAL_STATUSES,
    SAFETY_CONDITIONS,
    Expectation,
    FaultSpec,
    Plan,
    Trigger,
)
from placing_bt.faults.registry import REQUIRED, Injection, Param, as_str, injections
from placing_bt.inputs import plain_name_problem
from py_trees_btcpp.files import read_regular_file

_TICKS = Param("ticks", "int", None, "how many ticks of the node it lasts", minimum=1)


class _Locator:
    """Lines of tables and keys in a TOML text (tomllib keeps none for valid documents)."""

    _HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\"'-]+)\s*\]\]?\s*(#.*)?$")

    def __init__(self, text: str) -> None:
        self.lines = text.splitlines()
        self.tables: list[tuple[str, int, int]] = []  # (name, occurrence, first line)
        seen: dict[str, int] = {}
        for number, line in enumerate(self.lines, start=1):
            match = self._HEADER.match(line)
            if match:
                name = match[2].strip("\"'")
                self.tables.append((name, seen.get(name, 0), number))
                seen[name] = seen.get(name, 0) + 1

    def table(self, name: str, index: int = 0) -> int:
        for table, occurrence, line in self.tables:
            if table == name and occurrence == index:
                return line
        return 1

    def _span(self, name: str | None, index: int) -> tuple[int, int]:
        starts = [line for _, _, line in self.tables]
        if name is None:
            return 1, (starts[0] - 1 if starts else len(self.lines))
        first = self.table(name, index)
        later = [line for line in starts if line > first]
        return first, (later[0] - 1 if later else len(self.lines))

    def key(self, table: str | None, index: int, key: str, value: str | None = None) -> int:
        """The line of ``key`` in the table (of ``value`` in it, for multi-line arrays)."""
        first, last = self._span(table, index)
        pattern = re.compile(rf"^\s*[\"']?{re.escape(key)}[\"']?\s*=")
        for number in range(first, last + 1):
            if pattern.match(self.lines[number - 1]):
                return self._value_line(number, last, value) if value else number
        for number in range(first, last + 1):  # an inline table: key = { ... }
            if re.search(rf"[{{,]\s*[\"']?{re.escape(key)}[\"']?\s*=", self.lines[number - 1]):
                return number
        return first

    def _value_line(self, start: int, last: int, value: str) -> int:
        for number in range(start, last + 1):
            if value in self.lines[number - 1]:
                return number
        return start


_TOP_LEVEL = ("plan", "fault", "expect")
_PLAN_KEYS = ("name", "description", "tree", "seed", "max_sim_time", "set")
_FAULT_KEYS = ("target", "inject", "tick", "time", "when", "ticks")
_EXPECT_LISTS = ("ran", "not_ran", "succeeded", "failed", "halted")
_EXPECT_KEYS = ("status", *_EXPECT_LISTS, "blackboard", "safety")


class _PlanReader:
    """Turns a parsed TOML document into a Plan, collecting every problem with its line."""

    def __init__(self, path: Path, text: str) -> None:
        self.path = path
        self.file = str(path)
        self.where = _Locator(text)
        self.problems: list[PlanProblem] = []

    def error(self, line: int, message: str) -> None:
        self.problems.append(PlanProblem(self.file, line, message))

    def read(self, data: dict[str, Any]) -> Plan:
        headers = {name for name, _, _ in self.where.tables}
        for key in data:
            if key not in _TOP_LEVEL:
                self.error(self.where.table(key) if key in headers else
                           self.where.key(None, 0, key),
                           f"unknown table '{key}'{hint(key, _TOP_LEVEL)}; a plan has "
                           "[plan], [[fault]] and [expect]")
        settings = self.table(data, "plan")
        faults = self.faults(data.get("fault"))
        expect = self.expectation(self.table(data, "expect"))
        plan = self.plan(settings, faults, expect)
        if self.problems:
            raise PlanError(self.problems)
        return plan

    def table(self, data: dict[str, Any], name: str) -> dict[str, Any]:
        value = data.get(name, {})
        if not isinstance(value, dict):
            self.error(self.where.key(None, 0, name), f"'{name}' must be a table: [{name}]")
            return {}
        return value

    def unknown_keys(self, table: dict[str, Any], allowed: Sequence[str], name: str,
                     index: int, what: str) -> None:
        for key in table:
            if key not in allowed:
                self.error(self.where.key(name, index, key),
                           f"unknown key '{key}' in {what}{hint(key, allowed)}; "
                           f"allowed: {', '.join(allowed)}")

    # ---------------------------------------------------------------- [plan]
    def plan(self, settings: dict[str, Any], faults: tuple[FaultSpec, ...],
             expect: Expectation) -> Plan:
        self.unknown_keys(settings, _PLAN_KEYS, "plan", 0, "[plan]")
        tree = settings.get("tree")
        seed = self.typed(settings, "seed", Param("seed", "int", None, minimum=0), "plan")
        limit = self.typed(settings, "max_sim_time",
                           Param("max_sim_time", "float", 60.0, minimum=0.1), "plan")
        if tree is not None and not isinstance(tree, str):
            self.error(self.where.key("plan", 0, "tree"), "'tree' must be a path string")
            tree = None
        ports, nodes = self.port_overrides(settings.get("set", {}))
        name = settings.get("name", self.path.stem)  # the stem is a file name already
        problem = plain_name_problem(name) if "name" in settings else None
        if problem:  # the name becomes NAME.json and NAME.rrd in --out
            self.error(self.where.key("plan", 0, "name"), f"'name': {problem}")
            name = "plan"
        return Plan(path=self.path, name=str(name),
                    description=str(settings.get("description", "")),
                    tree=(self.path.parent / tree) if tree else None, seed=seed,
                    max_sim_time=limit, ports=ports, nodes=nodes, faults=faults, expect=expect,
                    origins=self.set_origins(settings.get("set", {})))

    def typed(self, table: dict[str, Any], key: str, param: Param, name: str,
              index: int = 0) -> Any:
        if key not in table:
            return None if param.default is REQUIRED else param.default
        try:
            return param.convert(table[key])
        except ValueError as problem:
            self.error(self.where.key(name, index, key), f"'{key}': {problem}")
            return None if param.default is REQUIRED else param.default

    def port_overrides(self, values: Any) -> tuple[dict[str, str], dict[str, dict[str, str]]]:
        ports: dict[str, str] = {}
        nodes: dict[str, dict[str, str]] = {}
        if not isinstance(values, dict):
            self.error(self.where.key("plan", 0, "set"),
                       "'set' must be a table of PORT = value or \"NODE.PORT\" = value")
            return ports, nodes
        for key, value in values.items():
            if isinstance(value, (dict, list)):
                self.error(self.where.key("plan", 0, "set"),
                           f"set.{key}: a port value is a string, number or boolean")
                continue
            problem = _number_problem(value)
            if problem:  # blamed here, at the plan's line, not later on the tree's port
                self.error(self.set_line(key), f"set.{key}: {problem}")
                continue
            text = ("true" if value else "false") if isinstance(value, bool) else str(value)
            node, dot, port = key.rpartition(".")
            if dot:
                nodes.setdefault(node, {})[port] = text
            else:
                ports[key] = text
        return ports, nodes

    def set_origins(self, values: Any) -> dict[str, str]:
        """Where each key of the ``set`` table is: the tree loader reports a bad value there."""
        keys = values if isinstance(values, dict) else {}
        return {key: f"{self.path}:{self.set_line(key)}" for key in keys}

    def set_line(self, key: str) -> int:
        """The line of ``key`` in a ``[plan.set]`` table, or of the ``set = {...}`` key."""
        if any(name == "plan.set" for name, _, _ in self.where.tables):
            return self.where.key("plan.set", 0, key)
        return self.where.key("plan", 0, "set")

    # ---------------------------------------------------------------- [[fault]]
    def faults(self, value: Any) -> tuple[FaultSpec, ...]:
        if value is None:
            self.error(1, "a fault plan needs at least one [[fault]] table")
            return ()
        if not isinstance(value, list):
            self.error(self.where.key(None, 0, "fault"), "'fault' must be an array of tables: "
                       "write [[fault]]")
            return ()
        specs = (self.fault(index, table) for index, table in enumerate(value))
        return tuple(spec for spec in specs if spec is not None)

    def fault(self, index: int, table: dict[str, Any]) -> FaultSpec | None:
        line = self.where.table("fault", index)
        kind = self.injection(table, index, line)
        if kind is None:
            return None
        self.unknown_keys(table, (*_FAULT_KEYS, *(p.name for p in kind.params)), "fault", index,
                          f"a '{kind.name}' fault")
        targets = self.globs(table, "target", "fault", index)
        if kind.on_nodes and not targets:
            self.error(line, f"a '{kind.name}' fault needs a target (a node path glob)")
        trigger = self.trigger(table, index, line, targets, quiet=kind.on_nodes)
        ticks = self.typed(table, "ticks", _TICKS, "fault", index) if "ticks" in table else (
            kind.default_ticks)
        if kind.name in ("delay",) and "ticks" not in table:
            self.error(line, "a 'delay' fault needs ticks = N (how many ticks late)")
        if kind.name == "force_status" and table.get("status") == "RUNNING" and (
                "ticks" not in table):
            self.error(line, "force_status RUNNING needs ticks = N (how long it hangs)")
        params = {p.name: self.typed(table, p.name, p, "fault", index) for p in kind.params}
        for param in kind.params:
            if param.default is REQUIRED and param.name not in table:
                self.error(line, f"a '{kind.name}' fault needs '{param.name}' "
                                 f"({param.description})")
        return FaultSpec(index=index, line=line, inject=kind.name, targets=targets,
                         trigger=trigger, ticks=ticks, params=params)

    def injection(self, table: dict[str, Any], index: int, line: int) -> Injection | None:
        name = table.get("inject")
        known = injections()
        if name is None:
            self.error(line, f"a [[fault]] needs inject = one of: {', '.join(sorted(known))}")
            return None
        if name not in known:
            self.error(self.where.key("fault", index, "inject"),
                       f"unknown injection '{name}'{hint(str(name), known)}; known: "
                       f"{', '.join(sorted(known))}")
            return None
        return known[name]

    def trigger(self, table: dict[str, Any], index: int, line: int,
                targets: tuple[NodeGlob, ...], *, quiet: bool) -> Trigger:
        """The fault's trigger (``quiet``: a missing target was reported already)."""
        given = [key for key in ("tick", "time", "when") if key in table]
        if len(given) > 1:
            self.error(self.where.key("fault", index, given[1]),
                       f"one trigger per fault: {' and '.join(given)} given")
        kind = given[0] if given else "tick"
        if kind == "tick":
            if not targets and not quiet:
                self.error(line, "the tick trigger counts a target's ticks: give a target, or "
                                 "trigger by time = T or when = \"{key} OP literal\"")
            tick = self.typed(table, "tick", Param("tick", "int", 1, minimum=1), "fault", index)
            return Trigger("tick", tick=tick)
        if kind == "time":
            time = self.typed(table, "time", Param("time", "float", 0.0, minimum=0.0), "fault",
                              index)
            return Trigger("time", time=time)
        try:
            return Trigger("when", condition=parse_condition(as_str(table["when"])))
        except ValueError as problem:
            self.error(self.where.key("fault", index, "when"), f"'when': {problem}")
            return Trigger("time", time=math.inf)

    def globs(self, table: dict[str, Any], key: str, name: str,
              index: int) -> tuple[NodeGlob, ...]:
        value = table.get(key, [])
        items = [value] if isinstance(value, str) else value
        if not isinstance(items, list) or not all(isinstance(i, str) and i for i in items):
            self.error(self.where.key(name, index, key),
                       f"'{key}' must be a node path glob or a list of them")
            return ()
        return tuple(NodeGlob(item, self.where.key(name, index, key, item)) for item in items)

    # ---------------------------------------------------------------- [expect]
    def expectation(self, table: dict[str, Any]) -> Expectation:
        self.unknown_keys(table, _EXPECT_KEYS, "expect", 0, "[expect]")
        status = table.get("status")
        if status is not None and status not in FINAL_STATUSES:
            self.error(self.where.key("expect", 0, "status"),
                       f"status must be one of {', '.join(FINAL_STATUSES)}, got {status!r}")
            status = None
        lists = {key: self.globs(table, key, "expect", 0) for key in _EXPECT_LISTS}
        return Expectation(status=status, blackboard=self.conditions(table),
                           safety=self.safety(table), **lists)

    def conditions(self, table: dict[str, Any]) -> tuple[Condition, ...]:
        items = table.get("blackboard", [])
        if not isinstance(items, list) or not all(isinstance(i, str) for i in items):
            self.error(self.where.key("expect", 0, "blackboard"),
                       "'blackboard' must be a list of \"{key} OP literal\" strings")
            return ()
        conditions = []
        for item in items:
            try:
                conditions.append(parse_condition(item))
            except ValueError as problem:
                self.error(self.where.key("expect", 0, "blackboard", item.split("}")[0]),
                           str(problem))
        return tuple(conditions)

    def safety(self, table: dict[str, Any]) -> tuple[str, ...]:
        items = table.get("safety", list(SAFETY_CONDITIONS))
        if not isinstance(items, list):
            self.error(self.where.key("expect", 0, "safety"), "'safety' must be a list")
            return tuple(SAFETY_CONDITIONS)
        for item in items:
            if item not in SAFETY_CONDITIONS:
                self.error(self.where.key("expect", 0, "safety", str(item)),
                           f"unknown safety condition {item!r}"
                           f"{hint(str(item), SAFETY_CONDITIONS)}; known: "
                           f"{', '.join(SAFETY_CONDITIONS)}")
        return tuple(item for item in items if item in SAFETY_CONDITIONS)


_TOML_WHERE = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")


PLAN_FILE_MAX_BYTES = 1024 * 1024  # the suite's plans are < 2 kB


def _number_problem(value: Any) -> str | None:
    """Why a number of a plan's ``set`` table can be no port's value, or None."""
    if isinstance(value, float) and not math.isfinite(value):
        return f"{value} is not a finite number; port values must be finite"
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 2**63:
        return "an integer beyond 64 bits; no port takes it"
    return None


def load_plan(path: str | Path) -> Plan:
    """Read and check a plan file (everything but the node globs, which need the tree)."""
    path = Path(path)
    try:
        text = read_regular_file(path, limit=PLAN_FILE_MAX_BYTES,
                                 what="fault plan").decode("utf-8")
    except (OSError, ValueError) as error:
        message = error.strerror if isinstance(error, OSError) and error.strerror else error
        raise PlanError([PlanProblem(str(path), 0, f"cannot read fault plan: {message}")]
                        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        message = str(error)
        where = _TOML_WHERE.search(message)
        line = int(where[1]) if where else 1
        column = f" (column {where[2]})" if where else ""
        message = _TOML_WHERE.sub("", message)
        raise PlanError([PlanProblem(str(path), line, f"TOML syntax error: {message}{column}")]
                        ) from None
    except RecursionError:  # arrays in arrays thousands deep: no plan needs more than two
        raise PlanError([PlanProblem(str(path), 1, "values are nested too deeply to read "
                                     "(arrays or tables inside each other hundreds of levels "
                                     "deep)")]) from None
    return _PlanReader(path, text).read(data)
