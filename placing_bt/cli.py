"""The ``placing-bt`` command: run a tree file, list the node palette, benchmark.

    placing-bt run TREE [--set PORT=VALUE | NODE.PORT=VALUE ...] [--seed S]
                        [--record FILE.rrd] [--json FILE] [--max-sim-time S]
    placing-bt nodes [--groot FILE]
    placing-bt bench world|episode

Exit codes of ``run``: 0 the tree succeeded, 1 it failed, 2 bad input (unreadable or invalid
tree file, unknown port in --set, bad value, missing or corrupt weights).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

EXIT_SUCCESS, EXIT_FAILURE, EXIT_BAD_INPUT = 0, 1, 2


def _palette() -> dict[str, type]:
    import sim_world.behaviours  # noqa: F401 - registers the sim-only nodes
    from placing_bt.palette import default_palette

    return default_palette()


def parse_sets(items: Sequence[str]) -> tuple[dict[str, str], dict[str, dict[str, str]]]:
    """``--set`` items -> (root port overrides, {node: {port: value}})."""
    ports: dict[str, str] = {}
    nodes: dict[str, dict[str, str]] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set {item!r}: expected PORT=VALUE or NODE.PORT=VALUE")
        node, dot, port = key.rpartition(".")
        if dot:
            nodes.setdefault(node, {})[port] = value
        else:
            ports[key] = value
    return ports, nodes


def cmd_run(args: argparse.Namespace) -> int:
    import py_trees

    from placing_bt import blackboard
    from placing_bt.behaviours.estimate import SetupError
    from placing_bt.runner import Runner, RunResult
    from placing_bt.trees import TreeError, load_tree
    from sim_world.world import SimWorld

    palette = _palette()
    try:
        ports, nodes = parse_sets(args.set)
        if args.seed is not None:
            ports.setdefault("seed", str(args.seed))
        blackboard.reset()
        loaded = load_tree(args.tree, overrides=ports, node_overrides=nodes, palette=palette)
    except (TreeError, ValueError, OSError) as error:
        print(f"placing-bt: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    world = SimWorld(seed=args.seed or 0)
    runner = Runner(root=loaded.root, robot=world, setup_kwargs={"world": world},
                    max_sim_time=args.max_sim_time, name=str(args.tree))
    recorder = None
    result: RunResult | None = None
    try:
        try:
            runner.setup()
        except SetupError as error:
            print(f"placing-bt: {error}", file=sys.stderr)
            return EXIT_BAD_INPUT
        if args.record:
            from placing_bt.recording import Recorder

            recorder = Recorder(Path(args.record), world=world, tree_root=loaded.root)
            runner.observers.append(recorder)
        result = runner.run()
        if recorder is not None:
            result.recording = str(args.record)
    finally:
        if recorder is not None:
            recorder.close(result)
        world.close()
    if not args.quiet:
        print(py_trees.display.unicode_tree(loaded.root, show_status=True))
        print(_summary(result))
    if args.json:
        result.write(args.json)
    return EXIT_SUCCESS if result.success else EXIT_FAILURE


def _summary(result: object) -> str:
    r = result
    lines = [f"status: {r.status}  sim {r.sim_time_s:.2f} s  wall {r.wall_time_s:.2f} s  "
             f"ticks {r.ticks}"]
    if r.angular_error_rad is not None:
        lines.append(f"angular error: {r.angular_error_rad:.3f} rad")
    if r.final_tilt_rad is not None:
        lines.append(f"final tilt: {r.final_tilt_rad:.3f} rad")
    if r.failure_reason:
        lines.append(f"failure: {r.failure_reason}")
    phases = ", ".join(f"{k} {v:.2f} s" for k, v in r.phase_durations.items())
    lines.append(f"phases: {phases}")
    return "\n".join(lines)


def cmd_nodes(args: argparse.Namespace) -> int:
    from placing_bt.palette import describe_palette, groot_model_xml

    palette = _palette()
    if args.groot:
        Path(args.groot).write_text(groot_model_xml(palette))
        print(f"wrote {args.groot}")
        return EXIT_SUCCESS
    print(describe_palette(palette))
    return EXIT_SUCCESS


def cmd_bench(args: argparse.Namespace) -> int:
    from placing_bt import bench

    return bench.main(args.what, seconds=args.seconds)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="placing-bt", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a tree file against the simulated TIAGo")
    run.add_argument("tree", type=Path)
    run.add_argument("--set", action="append", default=[], metavar="PORT=VALUE",
                     help="override a tree port (or NODE.PORT=VALUE for one node's port)")
    run.add_argument("--seed", type=int, default=None, help="world and sensor-noise seed")
    run.add_argument("--record", metavar="FILE.rrd", help="write a Rerun recording")
    run.add_argument("--json", metavar="FILE", help="write the JSON result")
    run.add_argument("--max-sim-time", type=float, default=60.0, help="sim-time limit, s")
    run.add_argument("--quiet", action="store_true", help="no tree display")
    run.set_defaults(func=cmd_run)
    nodes = sub.add_parser("nodes", help="list the node palette with ports and types")
    nodes.add_argument("--groot", metavar="FILE", help="write a Groot2 <TreeNodesModel> file")
    nodes.set_defaults(func=cmd_nodes)
    bench = sub.add_parser("bench", help="benchmarks, as ratios against a same-run baseline")
    bench.add_argument("what", choices=("world", "episode"))
    bench.add_argument("--seconds", type=float, default=10.0, help="simulated seconds")
    bench.set_defaults(func=cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
