"""One trial: a tree file run against a fresh simulated world, with overrides and a recording.

``run_trial`` is what ``placing-bt run`` does, as a function the evaluation campaign and the
fault injector call too, so that every trial goes through the real tree file. Bad input
(invalid tree file, unknown port, bad value, missing weights) raises ``BadInput`` before the
world moves; any other outcome is a ``RunResult`` (and, with ``record``, a complete file).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from placing_bt import blackboard
from placing_bt.runner import Runner, RunResult
from placing_bt.trees import LoadedTree, TreeError, load_tree


class BadInput(ValueError):
    """The trial cannot start: the message names what is wrong and where."""


@dataclass
class TrialSpec:
    tree: Path
    ports: Mapping[str, str] = field(default_factory=dict)  # --set PORT=VALUE
    nodes: Mapping[str, Mapping[str, str]] = field(default_factory=dict)  # NODE.PORT=VALUE
    seed: int | None = None
    record: Path | None = None
    max_sim_time: float = 60.0


Hook = Callable[[LoadedTree, object, Runner], None]
"""Called after setup, before the first tick: (tree, world, runner); faults attach here."""


@dataclass
class Trial:
    result: RunResult
    tree: LoadedTree


def palette() -> dict[str, type]:
    import sim_world.behaviours  # noqa: F401 - registers the sim-only nodes
    from placing_bt.palette import default_palette

    return default_palette()


def load(spec: TrialSpec) -> LoadedTree:
    ports = dict(spec.ports)
    if spec.seed is not None:
        ports.setdefault("seed", str(spec.seed))
    blackboard.reset()
    try:
        return load_tree(spec.tree, overrides=ports, node_overrides=spec.nodes,
                         palette=palette())
    except (TreeError, ValueError, OSError) as error:
        raise BadInput(str(error)) from None


def run_trial(spec: TrialSpec, *, hooks: list[Hook] | None = None) -> Trial:
    from placing_bt.behaviours.estimate import SetupError
    from sim_world.world import SimWorld

    loaded = load(spec)
    world = SimWorld(seed=spec.seed or 0)
    runner = Runner(root=loaded.root, robot=world, setup_kwargs={"world": world},
                    max_sim_time=spec.max_sim_time, name=str(spec.tree))
    recorder = None
    result: RunResult | None = None
    try:
        try:
            runner.setup()
        except SetupError as error:
            raise BadInput(str(error)) from None
        for hook in hooks or []:
            hook(loaded, world, runner)
        if spec.record:
            from placing_bt.recording import Recorder

            recorder = Recorder(Path(spec.record), world=world, tree_root=loaded.root)
            runner.observers.append(recorder)
        result = runner.run()
        if recorder is not None:
            result.recording = str(spec.record)
    finally:
        if recorder is not None:
            recorder.close(result)
        world.close()
    return Trial(result=result, tree=loaded)
