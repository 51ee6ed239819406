"""Fault plans: inject faults into a running tree, check the expected outcome, measure coverage.

A fault plan is a TOML file (format: docs/FAULTS.md), read with ``tomllib`` and never
evaluated: it names targets by node-path glob, a trigger, an injection, and the expected outcome.
``placing-bt run TREE --faults PLAN`` runs a tree with a plan's faults;
``placing-bt inject TREE PLAN`` runs it and checks the expectation (exit 0 held, 1 not held,
2 bad input); ``placing-bt inject --coverage`` runs the whole suite (``faults/``) and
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
- ``ik_no_solution``: a SolveReorientationIK's result says no seed converged (through the
  node's ``solve_filters`` seam; the solver is not touched).

Sensor and actuator faults act on any Robot: the injector gives the nodes a ``FaultyRobot``
(``proxy``) in front of the backend's robot, sensor faults filter what it reads (``sensor``),
actuator faults eat its commands (``actuator``). Only what needs a simulator (the table moved
or removed, an impulse on the object) comes from the robot backend (``sim_world.faults``,
through ``placing_bt.backends``): this package never imports the simulator. The safety watch
(``safety``) judges from the protocol plus the optional ground truth (``placing_bt.scene``).

Triggers: ``tick = N`` fires inside the Nth tick of a target node, before the node runs;
``time = T`` (robot clock, s) and ``when = "{key} OP literal"`` are checked before every tree
tick (by the root's probe: the runner ticks the root itself, without py_trees' handlers).
A fault fires once; ``ticks = N`` ends it after N ticks (of the node for behaviour faults, of
the tree for world faults), otherwise it lasts to the end of the run.

Where it lives
--------------
``errors`` (PlanError, the injected exception), ``conditions`` (the ``{key} OP literal``
grammar), ``globs`` (node-path globs), ``registry`` (Param, Injection, the registry),
``behaviour`` (the behaviour-level injections), ``proxy`` (FaultyRobot), ``sensor`` and
``actuator`` (their injections), ``safety`` (SafetyWatch), ``plan`` (a plan as data),
``reader`` (the TOML reader), ``injector`` (probes and the Injector), ``checks`` (Outcome
and the checks) and ``node_coverage``. Running a plan end to end and the fault suite are an
application (``placing_bt.commands.fault_suite``; ``placing-bt inject`` is
``placing_bt.commands.inject``). This package re-exports what the rest of the project uses.
"""

from __future__ import annotations

from placing_bt.faults import actuator, sensor  # noqa: F401 - register their injections
from placing_bt.faults.behaviour import BehaviourFault, Delay, ForceStatus, IKNoSolution, Raise
from placing_bt.faults.checks import Check, Outcome, check_expectation, check_safety
from placing_bt.faults.conditions import Condition, lookup, parse_condition
from placing_bt.faults.errors import InjectedFault, PlanError, PlanProblem
from placing_bt.faults.globs import NodeGlob
from placing_bt.faults.injector import FAULT_LOG_KEY, Injector, NodeRecord, plan_hook
from placing_bt.faults.node_coverage import (
    CoverageNode,
    coverage,
    coverage_json,
    coverage_summary,
    coverage_text,
)
from placing_bt.faults.plan import (
    FINAL_STATUSES,
    SAFETY_CONDITIONS,
    Expectation,
    FaultSpec,
    Plan,
    Trigger,
)
from placing_bt.faults.proxy import FaultyRobot
from placing_bt.faults.reader import load_plan
from placing_bt.faults.registry import (
    REQUIRED,
    STATUSES,
    Injection,
    Param,
    WorldFault,
    injections,
    register_injection,
)
from placing_bt.faults.safety import SafetyWatch

__all__ = [
    "FAULT_LOG_KEY", "FINAL_STATUSES", "REQUIRED", "SAFETY_CONDITIONS", "STATUSES",
    "BehaviourFault", "Check", "Condition", "CoverageNode", "Delay", "Expectation",
    "FaultSpec", "FaultyRobot", "ForceStatus", "IKNoSolution", "InjectedFault", "Injection",
    "Injector",
    "NodeGlob", "NodeRecord", "Outcome", "Param", "Plan", "PlanError", "PlanProblem", "Raise",
    "SafetyWatch", "Trigger", "WorldFault", "check_expectation", "check_safety", "coverage",
    "coverage_json", "coverage_summary", "coverage_text", "injections", "load_plan", "lookup",
    "parse_condition", "plan_hook", "register_injection",
]
