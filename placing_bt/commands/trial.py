"""One trial: a tree file run against a fresh robot from a backend, with overrides and a recording.

``run_trial`` is what ``placing-bt run`` does, as a function the evaluation campaign and the
fault injector call too, so that every trial goes through the real tree file. The robot comes
from the backend named by ``TrialSpec.robot`` (``placing_bt.backends``; default ``sim``, the
PyBullet world). Bad input (invalid tree file, unknown port, bad value, missing weights,
unknown backend) raises ``BadInput`` before the robot moves; any other outcome is a
``PlacingResult`` (``placing_bt.outcome``: the runner's result with the skill's outcome; and,
with ``record``, a complete file).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import py_trees

from placing_bt import backends, interrupts
from placing_bt.estimation import EstimatorError
from placing_bt.outcome import PhaseClock, PlacingResult, placing_result
from placing_bt.output_files import no_space
from placing_bt.runner import Runner
from placing_bt.tree_files import load_tree, tree_inputs
from py_trees_btcpp import blackboard
from py_trees_btcpp.diagnostics import BadInput
from py_trees_btcpp.trees import LoadedTree, TreeError


@dataclass
class TrialSpec:
    tree: Path
    ports: Mapping[str, str] = field(default_factory=dict)  # --set PORT=VALUE
    nodes: Mapping[str, Mapping[str, str]] = field(default_factory=dict)  # NODE.PORT=VALUE
    seed: int | None = None
    record: Path | None = None
    max_sim_time: float = 60.0
    tree_path: tuple[Path, ...] = ()  # --tree-path: further folders includes may come from
    tree_id: str | None = None  # --tree ID: which <BehaviorTree> of the file runs
    robot: str = backends.DEFAULT  # --robot: the backend's name
    # PORT or NODE.PORT -> "file:line" of a value that came from a file (a fault plan's set
    # table), where the loader reports a problem with it instead of blaming --set.
    origins: Mapping[str, str] = field(default_factory=dict)


Hook = Callable[[LoadedTree, object, Runner], None]
"""Called before the nodes are set up: (tree, the backend's robot, runner); faults attach
here (``runner.use_robot`` puts a proxy in front of the robot)."""


@dataclass
class Trial:
    result: PlacingResult
    tree: LoadedTree | None  # None when interrupted before the tree was built


def trial_inputs(tree: Path, *, tree_path: tuple[Path, ...] = (),
                 ports: Mapping[str, str] | None = None,
                 nodes: Mapping[str, Mapping[str, str]] | None = None) -> list[Path]:
    """The files a trial of ``tree`` reads, besides the shipped data: the tree, its includes,
    and the weights files named in it or by the ``--set`` values ``ports`` / ``nodes``."""
    files = tree_inputs(tree, search_path=tree_path)
    named = [(ports or {}).get("weights"),
             *(node_ports.get("weights") for node_ports in (nodes or {}).values())]
    return files + [Path(value) for value in named
                    if value and value != "shipped" and not value.startswith("{")]


def backend(name: str = backends.DEFAULT) -> backends.Backend:
    """The robot backend called ``name``; BadInput (listing the known ones) if there is none."""
    try:
        return backends.load(name)
    except backends.UnknownBackend as error:
        raise BadInput(str(error)) from None


def palette(robot: str = backends.DEFAULT) -> dict[str, type]:
    """The node palette: the executive's nodes and those of the backend ``robot``."""
    from placing_bt.tree_files import default_palette

    backend(robot).register_nodes()
    return default_palette()


def load(spec: TrialSpec) -> LoadedTree:
    from placing_bt.behaviours.estimate import weights_for  # the nodes: imported on first use

    ports = dict(spec.ports)
    if spec.seed is not None:
        ports.setdefault("seed", str(spec.seed))
    nodes = palette(spec.robot)
    method = ports.get("method", "")
    if method.startswith("placenet-") and "sensor" in ports and not ports.get("weights"):
        # A PlaceNet's default weights are those trained on the run's sensor profile; with
        # --set sensor they are known now, so a missing file stops the run before it starts
        # (otherwise EstimatePlacingNormal picks them by the robot's profile).
        try:
            ports["weights"] = weights_for(method, None, ports["sensor"])
        except EstimatorError as error:
            raise BadInput(str(error)) from None
    blackboard.reset()
    try:
        return load_tree(spec.tree, overrides=ports, node_overrides=spec.nodes,
                         palette=nodes, search_path=spec.tree_path, tree_id=spec.tree_id,
                         override_origins=spec.origins)
    except (TreeError, ValueError, OSError) as error:
        raise BadInput(str(error)) from None


def run_trial(spec: TrialSpec, *, hooks: list[Hook] | None = None) -> Trial:
    """Load, connect the robot, set up, run; always a result, and with ``record`` a whole file.

    An interrupt (SIGINT/SIGTERM through ``placing_bt.interrupts``) at any moment ends the
    trial as INTERRUPTED: the result is complete and so is the recording. Bad input raises
    ``BadInput`` and leaves no file.
    """
    from placing_bt.behaviours.estimate import SetupError
    from placing_bt.recording import Recorder

    started = time.perf_counter()
    loaded: LoadedTree | None = None
    connection: backends.Connection | None = None
    runner: Runner | None = None
    recorder: Recorder | None = None
    result: PlacingResult | None = None
    phases: PhaseClock | None = None
    recording_error: str | None = None
    try:
        loaded = load(spec)
        source = backend(spec.robot)
        with interrupts.deferred():  # a robot or a recording is never left half-made
            connection = backends.connect(source, seed=spec.seed or 0,
                                          physics=spec.ports.get("physics"))
            try:
                backends.check_connection(connection, backend=spec.robot)
            except backends.IncompleteBackend as error:
                raise BadInput(str(error)) from None
            runner = Runner(root=loaded.root, robot=connection.robot,
                            setup_kwargs=connection.setup_kwargs,
                            max_sim_time=spec.max_sim_time, name=str(spec.tree))
            phases = PhaseClock(runner)
            runner.observe(phases)  # first: the phases of every tick, whatever comes after
            if spec.record:
                # Each tick it samples the robot the runner hands it: what the nodes talk to
                # (a fault proxy, if a hook puts one in front of the backend's robot).
                try:
                    recorder = Recorder(Path(spec.record), robot=connection.robot,
                                        scene=connection.scene, tree_root=loaded.root)
                except OSError as error:  # the run goes on; its result says why
                    recording_error = _recording_problem(spec, error)
                else:
                    runner.observe(recorder)
        for hook in hooks or []:
            hook(loaded, connection.robot, runner)
        try:
            runner.setup()
        except SetupError as error:
            raise BadInput(str(error)) from None
        result = placing_result(runner.run(), phases)
    except BadInput:
        with interrupts.deferred():
            if recorder is not None:
                recorder.discard()
            if connection is not None:
                connection.close()
        raise
    except Exception:  # an escaped exception: still a whole recording (UNFINISHED), and raise
        with interrupts.deferred():
            if recorder is not None:
                recorder.close(None)
            if connection is not None:
                connection.close()
        raise
    except KeyboardInterrupt:
        blackboard.record_failure(f"{spec.tree}: interrupted by the user")
        if runner is not None:
            runner.halt_quietly()
        result = interrupted_result(spec, runner, time.perf_counter() - started, phases=phases)
    result.recording_error = recording_error
    return _finish(spec, result, loaded=loaded, connection=connection, recorder=recorder)


def interrupted_trial(spec: TrialSpec) -> Trial:
    """An INTERRUPTED trial for an interrupt that came before ``run_trial`` began."""
    blackboard.record_failure(f"{spec.tree}: interrupted by the user")
    return _finish(spec, interrupted_result(spec, None, 0.0), loaded=None, connection=None,
                   recorder=None)


def _finish(spec: TrialSpec, result: PlacingResult, *, loaded: LoadedTree | None,
            connection: backends.Connection | None, recorder: object | None) -> Trial:
    """Complete the recording (a whole file even when the run never started) and close."""
    from placing_bt.recording import Recorder

    with interrupts.deferred():  # the files are written whatever arrives now
        if connection is not None and connection.scene is not None:
            # A simulating backend's profile and physics; a remote or real robot names none.
            result.sensor = connection.robot.sensor
            result.physics = connection.scene.physics
        if spec.record and result.recording_error is None:
            result.recording = str(spec.record)
            try:
                if recorder is None:
                    connection = connection or backends.connect(
                        backend(spec.robot), seed=spec.seed or 0,
                        physics=spec.ports.get("physics"))
                    recorder = Recorder(Path(spec.record), robot=connection.robot,
                                        scene=connection.scene,
                                        tree_root=loaded.root if loaded else _placeholder(spec))
                recorder.close(result)
            except OSError as error:  # the recording is lost, the result is not
                result.recording_error = _recording_problem(spec, error)
        if result.recording_error is not None:
            result.recording = None
            result.failures.append(result.recording_error)
            if recorder is not None:
                recorder.discard()  # its hidden partial goes too
        if connection is not None:
            connection.close()
    return Trial(result=result, tree=loaded)


def _recording_problem(spec: TrialSpec, error: OSError) -> str:
    reason = "no space left on device" if no_space(error) else (error.strerror or str(error))
    return f"--record {spec.record}: not written: {reason}"


def interrupted_result(spec: TrialSpec, runner: Runner | None, wall: float, *,
                       phases: PhaseClock | None = None) -> PlacingResult:
    """The result of a trial interrupted before or while its tree ran."""
    if runner is not None:
        return placing_result(runner.result("INTERRUPTED", wall), phases)
    return PlacingResult(status="INTERRUPTED", success=False,
                         failure_reason=blackboard.failure_reason() or "interrupted by the user",
                         sim_time_s=0.0, wall_time_s=round(wall, 3), tick_wall_time_s=0.0,
                         ticks=0, tree=str(spec.tree),
                         failures=[f"{spec.tree}: interrupted by the user"])


def _placeholder(spec: TrialSpec) -> py_trees.behaviour.Behaviour:
    """The recording's tree when the interrupt came before the tree was built."""
    return py_trees.composites.Sequence(name=Path(spec.tree).stem, memory=True, children=[])
