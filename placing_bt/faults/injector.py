"""The injector: attaches a plan's faults to a loaded tree, its robot and its runner.

Each node's ``tick`` and ``stop`` are wrapped by a ``_NodeProbe`` that counts ticks, records
statuses and halts, and applies the behaviour faults armed on it."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from placing_bt.faults.behaviour import BehaviourFault
from placing_bt.faults.errors import PlanError, PlanProblem, hint
from placing_bt.faults.globs import NodeGlob
from placing_bt.faults.plan import FaultSpec, Plan, Trigger
from placing_bt.faults.proxy import FaultyRobot
from placing_bt.faults.reader import load_plan
from placing_bt.faults.registry import Injection, WorldFault, injections
from placing_bt.faults.safety import SafetyWatch
from placing_bt.robot import Robot
from placing_bt.runner import Runner
from placing_bt.scene import Scene, scene_of
from py_trees_btcpp.diagnostics import describe_exception
from py_trees_btcpp.nodes.base import node_path

_FROM_ROBOT = object()  # the default scene: the robot itself, if it is one
FAULT_LOG_KEY = "/fault_log"  # what the injector did, one line per activation (in the JSON)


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
    """Attaches a plan's faults to a loaded tree, its robot and its runner (a trial hook,
    called before the runner sets the nodes up).

    The nodes get a ``FaultyRobot`` in front of ``robot``: sensor and actuator faults act on
    it, so they work on any backend; "world" faults start on ``robot`` itself (a simulator).
    ``watch``: measure the safety conditions (``SafetyWatch``) from the proxy and the ground
    truth (``scene``; default: ``robot`` if it implements ``placing_bt.scene.Scene``).
    """

    def __init__(self, plan: Plan, loaded: Any, robot: Robot, runner: Runner, *,
                 watch: bool = False, scene: Scene | None | object = _FROM_ROBOT) -> None:
        self.plan = plan
        self.world = robot
        self.robot = FaultyRobot(robot)
        self.scene = scene_of(robot) if scene is _FROM_ROBOT else scene
        runner.use_robot(self.robot)
        self.runner = runner
        self.watch = SafetyWatch(self.robot, self.scene) if watch else None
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
                                            f"tree{hint(glob.text, self.probes)}"))
            found.extend(probe for probe in matched if probe not in found)
        return found

    def _attach(self, runner: Any) -> None:
        runner.observe(self._after_tick)
        original = runner.run

        def run() -> Any:
            try:
                return original()
            except Exception as error:
                self.exception = describe_exception(error)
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
            return float(self.robot.time()) >= trigger.time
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
            fault.start(self._target(state.kind))
            where = "the world" if state.kind.level == "world" else "the robot"
        phase = self._phase(probes)
        self.phases.append(phase)
        self._note(f"t={self.robot.time():.2f} s, tree tick {self.tree_ticks}, {phase}: "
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
            state.world_fault.stop(self._target(state.kind))
            state.stopped = True
            self._note(f"t={self.robot.time():.2f} s: {state.spec.label} ended")

    def _target(self, kind: Injection) -> Any:
        """World faults act on the backend's world; sensor and actuator faults on the proxy."""
        return self.world if kind.level == "world" else self.robot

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
            self.watch.problem = f"the safety probe failed: {describe_exception(error)}"

    def records(self) -> dict[str, NodeRecord]:
        return {path: probe.record for path, probe in self.probes.items()}


def plan_hook(path: str | Path) -> Callable[[Any, Any, Any], None]:
    """A ``run_trial`` hook that injects the faults of the plan at ``path`` (for ``run``).

    The plan is read now (a bad plan raises PlanError before the world exists); its node globs
    are checked against the tree when the hook is called.
    """
    plan = load_plan(path)

    def hook(loaded: Any, robot: Any, runner: Any) -> None:
        Injector(plan, loaded, robot, runner)

    return hook
