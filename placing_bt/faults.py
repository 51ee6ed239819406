"""Fault plans: inject faults into a running tree, check the expected outcome, measure coverage.

A fault plan is a TOML file (format: docs/FAULTS.md), read with ``tomllib`` and never
evaluated: it names targets by node-path glob, a trigger, an injection, and the expected outcome.
``placing-bt run TREE --faults PLAN`` runs a tree with a plan's faults;
``placing-bt inject TREE PLAN`` runs it and checks the expectation (exit 0 held, 1 not held,
2 bad input); ``placing-bt inject --coverage`` runs the whole suite (``tests/faults/``) and
reports which nodes it drove to SUCCESS, FAILURE and halted. Every problem in a plan is
reported as ``file:line: message`` (tomllib's own line for syntax errors; for a semantic error
the line of the offending table or key, found by scanning the text).

How faults reach the tree
-------------------------
Nothing is replaced: the injector patches the loaded py_trees behaviour *instances*, so node
paths, the recording and every parent's view of its children stay exactly as the tree file made
them (a decorator spliced in would rename the path of everything below it). Each node's
``tick`` and ``stop`` are wrapped by a ``_NodeProbe`` kept in the injector. The probe counts the
node's ticks (the ``tick`` trigger), records the statuses the node ends with and its halts
(expectations and coverage), and while a behaviour fault is armed on the node, ticks it through
the fault instead:

- ``force_status``: the node reports SUCCESS / FAILURE / RUNNING without running (a RUNNING
  node is halted first, so it stops what it commanded; a forced FAILURE writes a reason);
- ``delay``: the node runs, but its result is held back as RUNNING for N more ticks;
- ``raise``: an exception inside the node's own code (``step`` of a leaf, ``run`` of a
  decorator), where a real bug would be, so the node's own guard is what is tested;
- ``ik_no_solution``: a SolveReorientationIK's solver reports that no seed converged.

Sensor-, actuator- and world-level faults live in ``sim_world.faults`` (tactile and wrench
hooks, wrapped command methods, an impulse on the object, the table) and register themselves
here; ``injections()`` imports that module on first use, as ``trial.palette()`` imports the
sim-only nodes, so that this module never imports the simulator when it is loaded.

Triggers: ``tick = N`` fires inside the Nth tick of a target node, before the node runs;
``time = T`` (robot clock, s) and ``when = "{key} OP literal"`` are checked before every tree
tick (by the root's probe: the runner ticks the root itself, without py_trees' handlers).
A fault fires once; ``ticks = N`` ends it after N ticks (of the node for behaviour faults, of
the tree for world faults), otherwise it lasts to the end of the run.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import re
import sys
import tempfile
import tomllib
import traceback
from collections.abc import Callable, Generator, Iterable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from placing_bt import blackboard
from placing_bt.behaviours.base import PortedBehaviour, node_path
from placing_bt.behaviours.control import ControlDecorator
from placing_bt.trees import Problem
from placing_bt.trial import BadInput

REPO = Path(__file__).resolve().parents[1]
SUITE = REPO / "tests" / "faults"
FAULT_LOG_KEY = "/fault_log"  # what the injector did, one line per activation (in the JSON)
SAFETY_CONDITIONS: dict[str, str] = {
    "no_exception": "no exception escaped the tree",
    "torso_stopped": "the torso is not moving once the run has ended",
    "gripper_holds": "the gripper kept holding the object unless it rested on the table",
    "result_valid": "the JSON result was written and reads back with status and reason",
    "recording_valid": "the Rerun recording was written and passes `rerun rrd verify`",
}
STATUSES = ("SUCCESS", "FAILURE", "RUNNING")
FINAL_STATUSES = ("SUCCESS", "FAILURE", "INTERRUPTED")


# ============================================================================ errors
# One "file:line: message" problem: the same record as a tree file's problems.
PlanProblem = Problem


class PlanError(BadInput):
    """A fault plan cannot be used: one "file:line: message" line per problem."""

    def __init__(self, problems: Sequence[PlanProblem]) -> None:
        self.problems = tuple(sorted(problems, key=lambda p: (p.file, p.line)))
        super().__init__("\n".join(str(problem) for problem in self.problems))


class InjectedFault(RuntimeError):
    """The exception a ``raise`` fault puts into a node's code."""


def _did_you_mean(word: str, candidates: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else ""


# ============================================================================ conditions
_CONDITION = re.compile(r"^\s*\{(?P<key>/?[A-Za-z_]\w*(?:/[A-Za-z_]\w*)*)\}\s*"
                        r"(?P<op><=|>=|==|!=|<|>|!contains\b|contains\b)\s*(?P<literal>.*?)\s*$")
_NUMBER = re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$")
_MISSING = object()


@dataclass(frozen=True)
class Condition:
    """``{key} OP literal``: OP is <, <=, >, >=, ==, !=, contains or !contains.

    The literal is a number, true/false, none, or a string in single or double quotes. Parsed
    by a regular expression, never evaluated. ``{name}`` is the key ``/name`` if it exists,
    else the one key whose last segment is ``name``; ``{/scope/name}`` is exact.
    """

    key: str
    op: str
    literal: Any
    text: str

    def holds(self, values: Mapping[str, Any]) -> tuple[bool, str]:
        """(whether it holds, what was found) for the blackboard ``values``."""
        key, value = lookup(values, self.key)
        if value is _MISSING:
            return False, key  # key explains why (not written / ambiguous)
        shown = _short(value)
        try:
            return _compare(value, self.op, self.literal), f"{key} = {shown}"
        except TypeError as error:
            return False, f"{key} = {shown}: {error}"


def parse_condition(text: str) -> Condition:
    """Parse ``{key} OP literal``; raise ValueError saying what is wrong."""
    match = _CONDITION.match(text)
    if match is None:
        raise ValueError(f"condition '{text}' is not '{{key}} OP literal' with OP one of "
                         "<, <=, >, >=, ==, !=, contains, !contains")
    return Condition(key=match["key"], op=match["op"], literal=_literal(match["literal"], text),
                     text=text.strip())


def _literal(token: str, text: str) -> Any:
    if len(token) >= 2 and token[0] == token[-1] and token[0] in "'\"":
        inner = token[1:-1]
        if token[0] in inner:
            raise ValueError(f"condition '{text}': the string {token} contains its own quote")
        return inner
    lowered = token.lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    if lowered in ("none", "null"):
        return None
    if _NUMBER.match(token):
        return float(token) if any(c in token for c in ".eE") else int(token)
    raise ValueError(f"condition '{text}': the literal '{token}' must be a number, true/false, "
                     "none or a quoted string")


def lookup(values: Mapping[str, Any], key: str) -> tuple[str, Any]:
    """(the absolute key, its value) or (why not, _MISSING)."""
    if key.startswith("/"):
        return (key, values[key]) if key in values else (f"{{{key}}} was never written",
                                                         _MISSING)
    if f"/{key}" in values:
        return f"/{key}", values[f"/{key}"]
    found = sorted(k for k in values if k.rsplit("/", 1)[-1] == key)
    if len(found) == 1:
        return found[0], values[found[0]]
    if not found:
        return f"{{{key}}} was never written", _MISSING
    return f"{{{key}}} is ambiguous ({', '.join(found)}): write the full key", _MISSING


def _is_number(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float)):
        return True
    # numpy scalars (np.float64 from a node's arithmetic)
    return hasattr(value, "dtype") and getattr(value, "shape", None) == () and (
        value.dtype.kind in "iuf")


def _is_bool(value: Any) -> bool:
    return isinstance(value, bool) or (hasattr(value, "dtype") and value.dtype.kind == "b"
                                       and getattr(value, "shape", None) == ())


def _compare(value: Any, op: str, literal: Any) -> bool:
    if op in ("contains", "!contains"):
        found = _contains(value, literal)
        return found if op == "contains" else not found
    if op in ("==", "!="):
        equal = _equal(value, literal)
        return equal if op == "==" else not equal
    if not (_is_number(value) and _is_number(literal)):
        raise TypeError(f"'{op}' compares numbers")
    number, bound = float(value), float(literal)
    return {"<": number < bound, "<=": number <= bound, ">": number > bound,
            ">=": number >= bound}[op]


def _equal(value: Any, literal: Any) -> bool:
    if literal is None or value is None:
        return value is literal
    if isinstance(literal, bool) or _is_bool(value):
        return _is_bool(value) and isinstance(literal, bool) and bool(value) == literal
    if _is_number(literal):
        return _is_number(value) and float(value) == float(literal)
    return isinstance(value, str) and value == literal


def _contains(value: Any, literal: Any) -> bool:
    if isinstance(value, str):
        if not isinstance(literal, str):
            raise TypeError("a string contains strings: quote the literal")
        return literal in value
    if isinstance(value, (list, tuple)):  # e.g. {failures}: any entry
        return any(_contains(item, literal) if isinstance(item, str) else item == literal
                   for item in value)
    if isinstance(value, dict):
        return literal in value
    raise TypeError(f"'contains' needs a string, list or dict, not {type(value).__name__}")


def _short(value: Any, limit: int = 160) -> str:
    text = repr(value.tolist() if hasattr(value, "tolist") else value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


# ============================================================================ node globs
@dataclass(frozen=True)
class NodeGlob:
    """A node-path glob: ``*`` within one path segment, ``**`` across segments, ``?``,
    ``[abc]``. A pattern without "/" matches node names, one with "/" whole paths."""

    text: str
    line: int

    @property
    def regex(self) -> re.Pattern[str]:
        return _glob_regex(self.text)

    def matches(self, path: str) -> bool:
        subject = path if "/" in self.text else path.rsplit("/", 1)[-1]
        return self.regex.fullmatch(subject) is not None


def _glob_regex(pattern: str) -> re.Pattern[str]:
    parts, i = [], 0
    while i < len(pattern):
        char = pattern[i]
        if pattern.startswith("**", i):
            parts.append(".*")
            i += 2
            continue
        if char == "*":
            parts.append("[^/]*")
        elif char == "?":
            parts.append("[^/]")
        elif char == "[" and "]" in pattern[i + 1:]:
            end = pattern.index("]", i + 1)
            body = pattern[i + 1:end]
            parts.append("[" + ("^" + re.escape(body[1:]) if body.startswith("!")
                                else re.escape(body)) + "]")
            i = end
        else:
            parts.append(re.escape(char))
        i += 1
    return re.compile("".join(parts))


# ============================================================================ injections
REQUIRED = object()


@dataclass(frozen=True)
class Param:
    """One parameter of an injection: kind is int, float, str, bool or vector3."""

    name: str
    kind: str
    default: Any = REQUIRED
    description: str = ""
    choices: tuple[str, ...] = ()
    minimum: float | None = None

    def convert(self, value: Any) -> Any:
        """The TOML value as this parameter's type; raise ValueError saying why not."""
        checker = {"int": _as_int, "float": _as_float, "str": _as_str, "bool": _as_bool,
                   "vector3": _as_vector3}[self.kind]
        converted = checker(value)
        if self.choices and converted not in self.choices:
            raise ValueError(f"must be one of {', '.join(self.choices)}")
        if self.minimum is not None and converted < self.minimum:
            raise ValueError(f"must be >= {self.minimum:g}")
        return converted


def _as_int(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"expected an integer, got {value!r}")
    return value


def _as_float(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"expected a finite number, got {value!r}")
    return float(value)


def _as_str(value: Any) -> str:
    if not isinstance(value, str):
        raise ValueError(f"expected a string, got {value!r}")
    return value


def _as_bool(value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"expected true or false, got {value!r}")
    return value


def _as_vector3(value: Any) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise ValueError(f"expected three numbers [x, y, z], got {value!r}")
    x, y, z = (_as_float(v) for v in value)
    return x, y, z


class WorldFault(Protocol):
    """A sensor-, actuator- or world-level fault: started once, stopped when it ends."""

    def start(self, world: Any) -> None: ...

    def stop(self, world: Any) -> None: ...


@dataclass(frozen=True)
class Injection:
    """A kind of fault a plan may name with ``inject = "<name>"``.

    ``build(params)`` returns a ``BehaviourFault`` (level "behaviour": patched into the target
    nodes) or a ``WorldFault`` (levels "sensor", "actuator", "world": started on the world).
    ``node_check(node)`` returns why a behaviour fault cannot apply to a node, or "".
    """

    name: str
    level: str
    summary: str
    params: tuple[Param, ...]
    build: Callable[[Mapping[str, Any]], Any]
    node_check: Callable[[Behaviour], str] | None = None
    default_ticks: int | None = None  # duration when the plan gives none (None = to the end)
    on_nodes: bool = False  # patched into the target nodes (else started on the world)


_INJECTIONS: dict[str, Injection] = {}


def register_injection(injection: Injection) -> Injection:
    """Add an injection kind (``sim_world.faults`` registers the world-level ones)."""
    _INJECTIONS[injection.name] = injection
    return injection


def injections() -> dict[str, Injection]:
    """Every injection kind: this module's behaviour faults and the simulator's."""
    import sim_world.faults  # noqa: F401 - registers the sensor/actuator/world faults

    return _INJECTIONS


# ---------------------------------------------------------------- behaviour faults
class BehaviourFault:
    """Decides what a node's tick does while the fault is armed on it."""

    def tick(self, probe: _NodeProbe, armed: _Armed) -> Generator[Behaviour, None, None]:
        raise NotImplementedError
        yield  # pragma: no cover - makes this a generator


class ForceStatus(BehaviourFault):
    """Report ``status`` without running the node (BT.CPP's substitution by a TestNode)."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.status = Status[params["status"]]

    def tick(self, probe: _NodeProbe, armed: _Armed) -> Generator[Behaviour, None, None]:
        node = probe.node
        armed.spend()
        if self.status is Status.RUNNING:
            if node.status is not Status.RUNNING:
                armed.needs_reset = True  # never initialised: it must start when the fault ends
            node.status = Status.RUNNING
        else:
            if node.status is Status.RUNNING:
                probe.halt_quietly()  # it stops what it commanded, as a halted node does
            if self.status is Status.FAILURE:
                blackboard.record_failure(f"{probe.path}: injected fault: forced FAILURE "
                                          f"({armed.label})")
            node.status = self.status
        probe.forced.add(node.status.name)
        yield node


class Delay(BehaviourFault):
    """The node runs as usual, but its SUCCESS/FAILURE is reported ``ticks`` ticks late."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self._held: dict[int, Status] = {}

    def tick(self, probe: _NodeProbe, armed: _Armed) -> Generator[Behaviour, None, None]:
        node = probe.node
        held = self._held.get(id(node))
        if held is None:
            for each in probe.real_tick():
                if each is node and node.status in (Status.SUCCESS, Status.FAILURE):
                    self._held[id(node)] = node.status
                    node.status = Status.RUNNING  # the parent sees it still running
                yield each
            return
        armed.spend()
        if armed.done:
            node.status = held
            self._held.pop(id(node))
            armed.remaining = 0
        yield node


class Raise(BehaviourFault):
    """An exception inside the node's own code: ``step`` of a leaf, ``run`` of a decorator."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.message = params["message"]

    def tick(self, probe: _NodeProbe, armed: _Armed) -> Generator[Behaviour, None, None]:
        armed.spend()
        node = probe.node
        name = "run" if isinstance(node, ControlDecorator) else "step"
        message = f"{self.message} ({armed.label})"

        def raising(*_args: Any) -> Any:
            raise InjectedFault(message)

        def raising_run() -> Generator[Behaviour, None, Status]:
            raise InjectedFault(message)
            yield  # pragma: no cover

        setattr(node, name, raising_run if name == "run" else raising)
        try:
            yield from probe.real_tick()
        finally:
            delattr(node, name)  # the class's method again


def _raise_check(node: Behaviour) -> str:
    if isinstance(node, (PortedBehaviour, ControlDecorator)):
        return ""
    return (f"'raise' needs a node that runs code of its own (a leaf or a decorator); "
            f"'{node_path(node)}' is a {type(node).__name__}")


class IKNoSolution(BehaviourFault):
    """SolveReorientationIK's solver finds nothing: every seed is reported as not converged."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        pass

    def tick(self, probe: _NodeProbe, armed: _Armed) -> Generator[Behaviour, None, None]:
        armed.spend()
        node = probe.node
        real_solver = node._solver
        label = armed.label

        def solver(*args: Any, **kwargs: Any) -> _NoSolution:
            return _NoSolution(real_solver(*args, **kwargs), label)

        node._solver = solver
        try:
            yield from probe.real_tick()
        finally:
            del node._solver


class _NoSolution:
    """Wraps a ReorientationIK: solves for real, then reports that no seed converged."""

    def __init__(self, solver: Any, label: str) -> None:
        self._solver, self._label = solver, label

    def solve(self, q_current: Any, *args: Any, **kwargs: Any) -> Any:
        from dataclasses import replace

        import numpy as np

        result = self._solver.solve(q_current, *args, **kwargs)
        candidates = [replace(c, converged=False) for c in result.candidates]
        return replace(result, success=False, q=np.asarray(q_current, dtype=float).copy(),
                       seed_name="", fallback_used=False, candidates=candidates,
                       reason=f"no IK solution: none of {len(candidates)} seeds converged "
                              f"(injected fault: {self._label})")


def _ik_check(node: Behaviour) -> str:
    if callable(getattr(node, "_solver", None)):
        return ""
    return (f"'ik_no_solution' applies to SolveReorientationIK nodes; '{node_path(node)}' is a "
            f"{type(node).__name__}")


_TICKS = Param("ticks", "int", None, "how many ticks of the node it lasts", minimum=1)
register_injection(Injection(
    "force_status", "behaviour", "the node reports a status without running",
    (Param("status", "str", REQUIRED, "SUCCESS, FAILURE or RUNNING", choices=STATUSES),),
    ForceStatus, default_ticks=1, on_nodes=True))
register_injection(Injection(
    "delay", "behaviour", "the node's result is reported `ticks` ticks late",
    (), Delay, default_ticks=None, on_nodes=True))
register_injection(Injection(
    "raise", "behaviour", "an exception inside the node's own code",
    (Param("message", "str", "injected fault", "the exception's message"),),
    Raise, node_check=_raise_check, default_ticks=1, on_nodes=True))
register_injection(Injection(
    "ik_no_solution", "actuator", "SolveReorientationIK finds no solution from any seed",
    (), IKNoSolution, node_check=_ik_check, default_ticks=None, on_nodes=True))


# ============================================================================ the plan
@dataclass(frozen=True)
class Trigger:
    kind: str  # tick | time | when
    tick: int = 1
    time: float = 0.0
    condition: Condition | None = None

    def describe(self) -> str:
        if self.kind == "tick":
            return f"tick {self.tick} of the target"
        if self.kind == "time":
            return f"sim time {self.time:g} s"
        assert self.condition is not None
        return f"when {self.condition.text}"


@dataclass(frozen=True)
class FaultSpec:
    index: int
    line: int
    inject: str
    targets: tuple[NodeGlob, ...]
    trigger: Trigger
    ticks: int | None
    params: dict[str, Any]

    @property
    def label(self) -> str:
        return f"fault {self.index + 1}: {self.inject}, line {self.line}"


@dataclass(frozen=True)
class Expectation:
    status: str | None = None
    ran: tuple[NodeGlob, ...] = ()
    not_ran: tuple[NodeGlob, ...] = ()
    succeeded: tuple[NodeGlob, ...] = ()
    failed: tuple[NodeGlob, ...] = ()
    halted: tuple[NodeGlob, ...] = ()
    blackboard: tuple[Condition, ...] = ()
    safety: tuple[str, ...] = tuple(SAFETY_CONDITIONS)


@dataclass(frozen=True)
class Plan:
    path: Path
    name: str
    description: str
    tree: Path | None
    seed: int | None
    max_sim_time: float
    ports: dict[str, str]
    nodes: dict[str, dict[str, str]]
    faults: tuple[FaultSpec, ...]
    expect: Expectation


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
                           f"unknown table '{key}'{_did_you_mean(key, _TOP_LEVEL)}; a plan has "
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
                           f"unknown key '{key}' in {what}{_did_you_mean(key, allowed)}; "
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
        return Plan(path=self.path, name=str(settings.get("name", self.path.stem)),
                    description=str(settings.get("description", "")),
                    tree=(self.path.parent / tree) if tree else None, seed=seed,
                    max_sim_time=limit, ports=ports, nodes=nodes, faults=faults, expect=expect)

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
            text = ("true" if value else "false") if isinstance(value, bool) else str(value)
            node, dot, port = key.rpartition(".")
            if dot:
                nodes.setdefault(node, {})[port] = text
            else:
                ports[key] = text
        return ports, nodes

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
                       f"unknown injection '{name}'{_did_you_mean(str(name), known)}; known: "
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
            return Trigger("when", condition=parse_condition(_as_str(table["when"])))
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
                           f"{_did_you_mean(str(item), SAFETY_CONDITIONS)}; known: "
                           f"{', '.join(SAFETY_CONDITIONS)}")
        return tuple(item for item in items if item in SAFETY_CONDITIONS)


_TOML_WHERE = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")


def load_plan(path: str | Path) -> Plan:
    """Read and check a plan file (everything but the node globs, which need the tree)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise PlanError([PlanProblem(str(path), 0, f"cannot read fault plan: "
                                                   f"{error.strerror or error}")]) from None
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
    return _PlanReader(path, text).read(data)


# ============================================================================ the injector
class _Armed:
    """One behaviour fault armed on one node: how many of the node's ticks it has left."""

    def __init__(self, state: _FaultState, remaining: int | None) -> None:
        self.state = state
        self.remaining = remaining  # None: to the end of the run
        self.needs_reset = False  # a forced RUNNING on a node that had not started

    @property
    def label(self) -> str:
        return self.state.spec.label

    @property
    def done(self) -> bool:
        return self.remaining is not None and self.remaining <= 0

    def spend(self) -> None:
        if self.remaining is not None:
            self.remaining -= 1


@dataclass
class NodeRecord:
    """What one node did in a run (expectations and coverage read this)."""

    path: str
    source: str  # "file:line" of its element
    kind: str
    ticks: int = 0
    statuses: set[str] = field(default_factory=set)  # SUCCESS/FAILURE it returned itself
    forced: set[str] = field(default_factory=set)  # statuses a fault dictated
    halts: int = 0

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["statuses"], data["forced"] = sorted(self.statuses), sorted(self.forced)
        return data


class _NodeProbe:
    """Wraps one node's ``tick`` and ``stop``: counts, records, and applies armed faults."""

    def __init__(self, node: Behaviour, injector: Injector, source: str) -> None:
        self.node = node
        self.path = node_path(node)
        self.injector = injector
        self.record = NodeRecord(self.path, source, type(node).__name__)
        self.forced = self.record.forced
        self.armed: list[tuple[BehaviourFault, _Armed]] = []
        self._tick = node.tick
        self._stop = node.stop
        node.tick = self.tick  # instance attributes: parents call child.tick() / child.stop()
        node.stop = self.stop

    def tick(self) -> Iterator[Behaviour]:
        if self.node is self.injector.root:
            self.injector.before_tick()  # the root's tick is the tree's tick
        self.record.ticks += 1
        self.injector.node_ticked(self)
        self._reset_after_forced_running()
        active = self.active()
        if active is None:
            yield from self.real_tick()
        else:
            fault, armed = active
            yield from fault.tick(self, armed)

    def _reset_after_forced_running(self) -> None:
        for _, armed in self.armed:
            if armed.done and armed.needs_reset:
                armed.needs_reset = False
                if self.node.status is Status.RUNNING:
                    self.node.status = Status.INVALID  # py_trees initialises it on this tick

    def active(self) -> tuple[BehaviourFault, _Armed] | None:
        for fault, armed in self.armed:
            if not armed.done:
                return fault, armed
        return None

    def real_tick(self) -> Iterator[Behaviour]:
        for each in self._tick():
            if each is self.node and each.status in (Status.SUCCESS, Status.FAILURE):
                self.record.statuses.add(each.status.name)
            yield each

    def stop(self, new_status: Status = Status.INVALID) -> None:
        if new_status is Status.INVALID and self.node.status is Status.RUNNING:
            self.record.halts += 1
        self._stop(new_status)

    def halt_quietly(self) -> None:
        """Halt for a fault: the node stops its hardware, but coverage does not count it."""
        self._stop(Status.INVALID)


class _FaultState:
    """One fault of the plan during a run: its targets, whether it fired, its world object."""

    def __init__(self, spec: FaultSpec, kind: Injection, probes: list[_NodeProbe]) -> None:
        self.spec = spec
        self.kind = kind
        self.probes = probes
        self.fired_on: set[str] = set()
        self.world_fault: WorldFault | None = None
        self.behaviour: BehaviourFault | None = None
        self.remaining: int | None = None
        self.stopped = False

    @property
    def fired(self) -> bool:
        return bool(self.fired_on)


class Injector:
    """Attaches a plan's faults to a loaded tree, its world and its runner (a trial hook)."""

    def __init__(self, plan: Plan, loaded: Any, world: Any, runner: Any,
                 watch: Any = None) -> None:
        self.plan = plan
        self.world = world
        self.runner = runner
        self.watch = watch
        self.log: list[str] = []
        self.phases: list[str] = []  # the phase each firing struck (PHASE of the node)
        self.exception: str | None = None
        self.tree_ticks = 0
        self.root = loaded.root
        self.probes = {node_path(node): _NodeProbe(node, self, loaded.sources.get(
            node_path(node), "")) for node in loaded.root.iterate()}
        self.faults = self._resolve(plan)
        self._attach(runner)
        py_trees.blackboard.Blackboard.set(FAULT_LOG_KEY, "")

    # ---------------------------------------------------------------- set-up
    def _resolve(self, plan: Plan) -> list[_FaultState]:
        problems: list[PlanProblem] = []
        states = []
        known = injections()
        for spec in plan.faults:
            kind = known[spec.inject]
            probes = self._matching(spec.targets, problems)
            for probe in probes if kind.node_check else ():
                why = kind.node_check(probe.node)
                if why:
                    problems.append(PlanProblem(str(plan.path), spec.line, why))
            states.append(_FaultState(spec, kind, probes))
        for glob in (*plan.expect.ran, *plan.expect.not_ran, *plan.expect.succeeded,
                     *plan.expect.failed, *plan.expect.halted):
            self._matching((glob,), problems)
        if problems:
            raise PlanError(problems)
        return states

    def _matching(self, globs: Sequence[NodeGlob], problems: list[PlanProblem]
                  ) -> list[_NodeProbe]:
        found: list[_NodeProbe] = []
        for glob in globs:
            matched = [probe for path, probe in self.probes.items() if glob.matches(path)]
            if not matched:
                problems.append(PlanProblem(str(self.plan.path), glob.line,
                                            f"node glob '{glob.text}' matches no node of the "
                                            f"tree{_did_you_mean(glob.text, self.probes)}"))
            found.extend(probe for probe in matched if probe not in found)
        return found

    def _attach(self, runner: Any) -> None:
        runner.observers.append(self._after_tick)
        original = runner.run

        def run() -> Any:
            try:
                return original()
            except Exception as error:
                self.exception = _escaped(error)
                raise
            finally:
                self._finish()

        runner.run = run  # instance attribute: run_trial calls runner.run() after its hooks

    # ---------------------------------------------------------------- during the run
    def before_tick(self) -> None:
        """Called by the root's probe before each tree tick: time and blackboard triggers."""
        self.tree_ticks += 1
        for state in self.faults:
            self._count_down(state)
            if state.fired or state.spec.trigger.kind == "tick":
                continue
            if self._due(state.spec.trigger):
                self._fire(state, state.probes)

    def _due(self, trigger: Trigger) -> bool:
        if trigger.kind == "time":
            return float(self.world.time()) >= trigger.time
        assert trigger.condition is not None
        holds, _ = trigger.condition.holds(py_trees.blackboard.Blackboard.storage)
        return holds

    def node_ticked(self, probe: _NodeProbe) -> None:
        """Called by a probe at the start of its node's tick: the ``tick`` triggers."""
        for state in self.faults:
            trigger = state.spec.trigger
            if trigger.kind != "tick" or probe not in state.probes:
                continue
            if probe.record.ticks == trigger.tick and probe.path not in state.fired_on:
                if state.kind.on_nodes or not state.fired:  # a world fault fires once
                    self._fire(state, [probe])

    def _fire(self, state: _FaultState, probes: list[_NodeProbe]) -> None:
        spec = state.spec
        state.fired_on.update(probe.path for probe in probes)
        state.fired_on.add("<fired>")
        fault = self._built(state)
        if isinstance(fault, BehaviourFault):
            for probe in probes:
                probe.armed.append((fault, _Armed(state, spec.ticks)))
            where = ", ".join(probe.path for probe in probes)
        else:
            state.world_fault = fault
            state.remaining = spec.ticks
            fault.start(self.world)
            where = "the world"
        phase = self._phase(probes)
        self.phases.append(phase)
        self._note(f"t={self.world.time():.2f} s, tree tick {self.tree_ticks}, {phase}: "
                   f"{spec.label} ({spec.trigger.describe()}) -> {where}")

    def _phase(self, probes: list[_NodeProbe]) -> str:
        """The phase a firing struck: the target's, else the node running the last tick."""
        nodes = [probe.node for probe in probes] if probes else [self.root.tip()]
        for node in nodes:
            for each in (node, *(node.iterate() if node is not None else ())):
                phase = getattr(each, "PHASE", None)
                if phase:
                    return str(phase)
        return "start"

    @staticmethod
    def _built(state: _FaultState) -> Any:
        if not state.kind.on_nodes:
            return state.kind.build(state.spec.params)  # a fresh world fault per firing
        if state.behaviour is None:  # one per fault: it may keep per-node state (delay)
            state.behaviour = state.kind.build(state.spec.params)
        return state.behaviour

    def _count_down(self, state: _FaultState) -> None:
        if state.world_fault is None or state.stopped or state.remaining is None:
            return
        state.remaining -= 1
        if state.remaining <= 0:
            state.world_fault.stop(self.world)
            state.stopped = True
            self._note(f"t={self.world.time():.2f} s: {state.spec.label} ended")

    def _note(self, line: str) -> None:
        self.log.append(line)
        py_trees.blackboard.Blackboard.set(FAULT_LOG_KEY, "\n".join(self.log))

    def _after_tick(self, _tree: Any, _robot: Any, _tick: int) -> None:
        if self.watch is not None:
            self.watch.after_tick()

    def _finish(self) -> None:
        if self.watch is None:
            return
        try:
            self.watch.finish()
        except Exception as error:  # noqa: BLE001 - a broken probe must not hide the outcome
            self.watch.problem = f"the safety probe failed: {_escaped(error)}"

    def records(self) -> dict[str, NodeRecord]:
        return {path: probe.record for path, probe in self.probes.items()}


def _escaped(error: BaseException) -> str:
    frames = traceback.extract_tb(error.__traceback__)
    where = f" at {frames[-1].filename.rsplit('/', 1)[-1]}:{frames[-1].lineno}" if frames else ""
    return f"{type(error).__name__}: {error}{where}"


def plan_hook(path: str | Path) -> Callable[[Any, Any, Any], None]:
    """A ``run_trial`` hook that injects the faults of the plan at ``path`` (for ``run``).

    The plan is read now (a bad plan raises PlanError before the world exists); its node globs
    are checked against the tree when the hook is called.
    """
    plan = load_plan(path)

    def hook(loaded: Any, world: Any, runner: Any) -> None:
        Injector(plan, loaded, world, runner)

    return hook


# ============================================================================ outcome and checks
@dataclass
class Check:
    what: str
    passed: bool
    detail: str = ""

    def line(self) -> str:
        return f"  {'ok  ' if self.passed else 'FAIL'} {self.what}" + (
            f": {self.detail}" if self.detail else "")


@dataclass
class Outcome:
    """One plan's run: what happened, what was checked."""

    plan: str
    tree: str
    status: str  # SUCCESS | FAILURE | INTERRUPTED | ERROR (the runner caught a raise) | EXCEPTION
    failure_reason: str | None
    exception: str | None
    exit_code: int  # what `placing-bt run` would exit with
    fault_log: list[str]
    fault_phases: list[str]
    nodes: dict[str, NodeRecord]
    safety: dict[str, Any]
    checks: list[Check] = field(default_factory=list)
    result_json: str | None = None
    recording: str | None = None
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0

    @property
    def passed(self) -> bool:
        return all(check.passed for check in self.checks)

    @property
    def safe(self) -> bool:
        return all(check.passed for check in self.checks if check.what.startswith("safety"))

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["nodes"] = {path: record.to_json() for path, record in self.nodes.items()}
        data["passed"], data["safe"] = self.passed, self.safe
        return data

    def report(self) -> str:
        lines = [f"plan {self.plan} on {self.tree}",
                 *(f"  fault: {entry}" for entry in self.fault_log),
                 f"  status: {self.status}" + (f" ({self.failure_reason})"
                                               if self.failure_reason else ""),
                 *(check.line() for check in self.checks)]
        failed = sum(not check.passed for check in self.checks)
        lines.append("PASS" if not failed else f"FAIL: {failed} of {len(self.checks)} checks")
        return "\n".join(lines)


def run_plan(plan: Plan, *, tree: Path | None = None, out_dir: Path | None = None,
             verify: bool = True) -> Outcome:
    """Run ``plan`` on ``tree`` (default: the plan's), write JSON + recording, check it all.

    Bad input (the tree, a port, the plan's node globs) raises BadInput / PlanError.
    """
    from placing_bt.trial import TrialSpec
    from sim_world.faults import WorldWatch

    tree = tree or plan.tree
    if tree is None:
        raise PlanError([PlanProblem(str(plan.path), 1, "the plan names no tree: give one "
                                     "on the command line or tree = ... in [plan]")])
    with tempfile.TemporaryDirectory(prefix="placing-bt-inject-") as scratch:
        out = Path(out_dir) if out_dir else Path(scratch)
        out.mkdir(parents=True, exist_ok=True)
        json_path, recording = out / f"{plan.name}.json", out / f"{plan.name}.rrd"
        holder: dict[str, Injector] = {}

        def hook(loaded: Any, world: Any, runner: Any) -> None:
            holder["injector"] = Injector(plan, loaded, world, runner, watch=WorldWatch(world))

        spec = TrialSpec(tree=Path(tree), ports=plan.ports, nodes=plan.nodes, seed=plan.seed,
                         record=recording, max_sim_time=plan.max_sim_time)
        outcome = _run(spec, hook, holder, plan, str(tree), json_path)
        outcome.checks = [*check_expectation(plan.expect, outcome),
                          *check_safety(plan.expect.safety, outcome, json_path, recording,
                                        verify=verify)]
        outcome.result_json = str(json_path) if out_dir else None
        outcome.recording = str(recording) if out_dir else None
    return outcome


def _run(spec: Any, hook: Callable[[Any, Any, Any], None], holder: dict[str, Injector],
         plan: Plan, tree: str, json_path: Path) -> Outcome:
    from placing_bt.trial import run_trial

    result, escaped = None, None
    try:
        result = run_trial(spec, hooks=[hook]).result
    except BadInput:
        raise
    except Exception as error:  # noqa: BLE001 - an escaped exception is an outcome to report
        escaped = _escaped(error)
    injector = holder.get("injector")
    if result is not None:
        result.write(json_path)
    watch = injector.watch if injector else None
    return Outcome(
        plan=str(plan.path), tree=tree,
        status=result.status if result else "EXCEPTION",
        failure_reason=result.failure_reason if result else escaped,
        exception=(injector.exception if injector else None) or escaped,
        exit_code=0 if result is not None and result.success else 1,
        fault_log=list(injector.log) if injector else [],
        fault_phases=list(injector.phases) if injector else [],
        nodes=injector.records() if injector else {},
        safety=dict(watch.summary()) if watch else {},
        sim_time_s=result.sim_time_s if result else 0.0,
        wall_time_s=result.wall_time_s if result else 0.0)


def check_expectation(expect: Expectation, outcome: Outcome) -> list[Check]:
    checks = []
    if expect.status is not None:
        checks.append(Check(f"status {expect.status}", outcome.status == expect.status,
                            f"got {outcome.status}"))
    nodes = outcome.nodes.values()
    checks += [_node_check("ran", glob, [n for n in nodes if glob.matches(n.path) and n.ticks])
               for glob in expect.ran]
    for glob in expect.not_ran:
        ran = [n.path for n in nodes if glob.matches(n.path) and n.ticks]
        checks.append(Check(f"not ran {glob.text}", not ran, ", ".join(ran) and
                            f"ran: {', '.join(ran)}"))
    for label, status, globs in (("succeeded", "SUCCESS", expect.succeeded),
                                 ("failed", "FAILURE", expect.failed)):
        checks += [_node_check(label, glob, [n for n in nodes if glob.matches(n.path) and
                                             status in n.statuses | n.forced]) for glob in globs]
    checks += [_node_check("halted", glob, [n for n in nodes if glob.matches(n.path) and n.halts])
               for glob in expect.halted]
    values = dict(py_trees.blackboard.Blackboard.storage)  # the run's (one store per process)
    for condition in expect.blackboard:
        holds, found = condition.holds(values)
        checks.append(Check(f"blackboard {condition.text}", holds, found))
    return checks


def _node_check(label: str, glob: NodeGlob, matched: list[NodeRecord]) -> Check:
    return Check(f"{label} {glob.text}", bool(matched),
                 ", ".join(n.path for n in matched[:3]) or "no matching node did")


def check_safety(names: Sequence[str], outcome: Outcome, json_path: Path, recording: Path, *,
                 verify: bool) -> list[Check]:
    safety = outcome.safety
    results = {
        "no_exception": (outcome.exception is None, outcome.exception or ""),
        "torso_stopped": (bool(safety.get("torso_stopped")), safety.get("torso_detail", "")),
        "gripper_holds": (bool(safety.get("gripper_holds")), safety.get("grip_detail", "")),
        "result_valid": _result_valid(json_path, outcome),
        "recording_valid": _recording_valid(recording) if verify else (True, "not verified"),
    }
    return [Check(f"safety {name}", *results[name]) for name in names]


def _result_valid(path: Path, outcome: Outcome) -> tuple[bool, str]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        return False, f"no valid JSON result: {error}"
    if data.get("status") != outcome.status:
        return False, f"JSON status {data.get('status')!r} is not {outcome.status}"
    if not data.get("success") and not data.get("failure_reason"):
        return False, "a failed run's JSON has no failure_reason"
    return True, f"exit code {outcome.exit_code}"


def _recording_valid(path: Path) -> tuple[bool, str]:
    from placing_bt.recording import verify_recording

    if not path.exists():
        return False, "no recording written"
    try:
        verify_recording(path)
    except (RuntimeError, OSError) as error:
        return False, str(error).splitlines()[0]
    return True, ""


# ============================================================================ coverage
@dataclass
class CoverageNode:
    source: str
    name: str
    kind: str
    paths: set[str] = field(default_factory=set)
    ticked: bool = False
    statuses: set[str] = field(default_factory=set)
    halted: bool = False

    def marks(self) -> str:
        return "".join(mark if ok else "." for mark, ok in (
            ("S", "SUCCESS" in self.statuses), ("F", "FAILURE" in self.statuses),
            ("H", self.halted)))


def coverage(outcomes: Iterable[Outcome], *, only: Path | None = None
             ) -> dict[str, dict[str, CoverageNode]]:
    """Per tree file, per node element ("file:line"): what the outcomes drove it to.

    Forced statuses (``force_status``) do not count: a node covers SUCCESS or FAILURE when it
    returned that status itself. Halts count however the node got to RUNNING.
    """
    files: dict[str, dict[str, CoverageNode]] = {}
    for outcome in outcomes:
        for record in outcome.nodes.values():
            file, _, line = record.source.rpartition(":")
            shown = _shown(file)
            if only is not None and Path(file).resolve() != only.resolve():
                continue
            source = f"{shown}:{line}"
            node = files.setdefault(shown, {}).setdefault(source, CoverageNode(
                source, record.path.rsplit("/", 1)[-1], record.kind))
            node.paths.add(record.path)
            node.ticked |= record.ticks > 0
            node.statuses |= record.statuses
            node.halted |= record.halts > 0
    return files


def _shown(file: str) -> str:
    path = Path(file).resolve()
    for base in (Path.cwd(), REPO):
        try:
            return str(path.relative_to(base))
        except ValueError:
            continue
    return str(path)


def coverage_summary(nodes: Mapping[str, CoverageNode]) -> dict[str, Any]:
    count = len(nodes)
    return {"nodes": count, "ticked": sum(n.ticked for n in nodes.values()),
            "success": sum("SUCCESS" in n.statuses for n in nodes.values()),
            "failure": sum("FAILURE" in n.statuses for n in nodes.values()),
            "halted": sum(n.halted for n in nodes.values()),
            "outcomes_covered": sum(len(n.statuses) + n.halted for n in nodes.values()),
            "outcomes_possible": 3 * count}


def coverage_json(files: Mapping[str, Mapping[str, CoverageNode]]) -> dict[str, Any]:
    return {file: {"summary": coverage_summary(nodes), "nodes": [
        {"source": n.source, "name": n.name, "kind": n.kind, "paths": sorted(n.paths),
         "ticked": n.ticked, "success": "SUCCESS" in n.statuses,
         "failure": "FAILURE" in n.statuses, "halted": n.halted}
        for n in _by_line(nodes)]} for file, nodes in sorted(files.items())}


def _by_line(nodes: Mapping[str, CoverageNode]) -> list[CoverageNode]:
    return sorted(nodes.values(), key=lambda n: int(n.source.rpartition(":")[2] or 0))


def coverage_text(files: Mapping[str, Mapping[str, CoverageNode]]) -> str:
    lines = []
    for file, nodes in sorted(files.items()):
        s = coverage_summary(nodes)
        lines.append(f"{file}: {s['nodes']} nodes, ticked {s['ticked']}, SUCCESS {s['success']}, "
                     f"FAILURE {s['failure']}, halted {s['halted']} "
                     f"({s['outcomes_covered']}/{s['outcomes_possible']} outcomes)")
        for node in _by_line(nodes):
            line = node.source.rpartition(":")[2]
            lines.append(f"  {node.marks()}  line {line:>3}  {node.name} ({node.kind})"
                         + ("" if node.ticked else "  never ticked"))
    lines.append("S = returned SUCCESS, F = returned FAILURE, H = halted while RUNNING")
    return "\n".join(lines)


# ============================================================================ the suite
def suite_plans(locations: Sequence[Path]) -> list[Path]:
    """Plan files: the .toml files of each directory, and the files given as such."""
    plans: list[Path] = []
    for location in locations:
        plans.extend(sorted(location.glob("*.toml")) if location.is_dir() else [location])
    return plans


@dataclass
class SuiteReport:
    outcomes: list[Outcome]

    def numbers(self) -> dict[str, int]:
        tried = len(self.outcomes)
        return {"faults_tried": tried, "plans_passed": sum(o.passed for o in self.outcomes),
                "survived": sum(o.safe for o in self.outcomes),
                "dropped_from_height": sum(bool(o.safety.get("dropped_from_height"))
                                           for o in self.outcomes),
                "exceptions_escaped": sum(o.exception is not None for o in self.outcomes)}


def run_suite(plans: Sequence[Path], *, out_dir: Path | None = None,
              on_outcome: Callable[[Outcome], None] | None = None) -> SuiteReport:
    outcomes = []
    for path in plans:
        outcome = run_plan(load_plan(path), out_dir=out_dir)
        outcomes.append(outcome)
        if on_outcome is not None:
            on_outcome(outcome)
    return SuiteReport(outcomes)


# ============================================================================ the CLI
def add_subcommand(sub: Any) -> None:
    """``placing-bt inject``: registered by placing_bt.cli."""
    parser = sub.add_parser("inject", help="run a tree with a fault plan and check the outcome",
                            description=_INJECT_HELP,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("tree", nargs="?", type=Path,
                        help="tree file (with --coverage: the tree file to report on)")
    parser.add_argument("plan", nargs="?", type=Path, help="fault plan (TOML)")
    parser.add_argument("--coverage", action="store_true",
                        help="run the fault suite and report node coverage")
    parser.add_argument("--suite", action="append", type=Path, default=None, metavar="PATH",
                        help=f"plan directory or file for --coverage (default {_shown(SUITE)})")
    parser.add_argument("--out", type=Path, help="keep the JSON results and recordings here")
    parser.add_argument("--json", metavar="FILE", help="write the report as JSON")
    parser.add_argument("--quiet", action="store_true", help="only the verdict")
    parser.set_defaults(func=cmd_inject)


_INJECT_HELP = """Fault injection (docs/FAULTS.md).

  placing-bt inject TREE PLAN            run TREE with the plan's faults, check its [expect]
  placing-bt inject --coverage [TREE]    run the suite, report node coverage (of TREE's file)

Exit codes: 0 the expectation held (coverage: every plan passed), 1 it did not, 2 bad input."""


def cmd_inject(args: argparse.Namespace) -> int:
    try:
        if args.coverage:
            return _cmd_coverage(args)
        if args.tree is None or args.plan is None:
            print("placing-bt inject: give TREE and PLAN (or --coverage)", file=sys.stderr)
            return 2
        outcome = run_plan(load_plan(args.plan), tree=args.tree, out_dir=args.out)
    except BadInput as error:
        print(f"placing-bt: {error}", file=sys.stderr)
        return 2
    print(outcome.report() if not args.quiet else
          f"{'PASS' if outcome.passed else 'FAIL'} {outcome.plan}")
    if args.json:
        Path(args.json).write_text(json.dumps(outcome.to_json(), indent=2, default=str) + "\n")
    return 0 if outcome.passed else 1


def _cmd_coverage(args: argparse.Namespace) -> int:
    if args.plan is not None:
        print("placing-bt inject --coverage: plans come from --suite, not a PLAN argument",
              file=sys.stderr)
        return 2
    plans = suite_plans(args.suite or [SUITE])
    if not plans:
        print("placing-bt inject --coverage: no plans found", file=sys.stderr)
        return 2
    for path in plans:
        load_plan(path)  # every plan is checked before any runs

    def progress(outcome: Outcome) -> None:
        if not args.quiet:
            print(f"{'PASS' if outcome.passed else 'FAIL'}  {outcome.plan}  ({outcome.status})",
                  flush=True)

    report = run_suite(plans, out_dir=args.out, on_outcome=progress)
    files = coverage(report.outcomes, only=args.tree)
    numbers = report.numbers()
    print(coverage_text(files))
    print(", ".join(f"{key.replace('_', ' ')} {value}" for key, value in numbers.items()))
    if args.json:
        Path(args.json).write_text(json.dumps(
            {"numbers": numbers, "coverage": coverage_json(files),
             "plans": [o.to_json() for o in report.outcomes]}, indent=2, default=str) + "\n")
    return 0 if numbers["plans_passed"] == numbers["faults_tried"] else 1
