"""The ``placing-bt`` command: run a tree file, list the node palette, benchmark.

    placing-bt run TREE [--tree ID] [--set PORT=VALUE | NODE.PORT=VALUE ...] [--seed S]
                        [--record FILE.rrd] [--json FILE] [--max-sim-time S] [--robot NAME]
    placing-bt nodes [--groot FILE [TREE ...]] [--robot NAME]
    placing-bt trees                  the shipped trees: TREE may be one of their names
    placing-bt bench world|episode|trees|campaign|ros2 [--against REV [--physics NAME]]
    placing-bt serve-ros2 [--robot-config FILE] [--fault KIND] [--report FILE]
    placing-bt collect --objects cylinder,cuboid --samples-per-object 800 --seed S --out DIR
    placing-bt calibrate [--sensor realistic|ideal] [--grasps N]
    placing-bt train --data DIR --modality tactile|tactile-ft|ft --epochs 40 --out FILE.pt

Exit codes of ``run``: 0 the tree succeeded, 1 it failed, 2 bad input (unreadable or invalid
tree file, unknown port in --set, bad value, missing or corrupt weights, unknown --robot).

``--robot NAME`` picks the robot backend (default ``sim``, the PyBullet world); backends are
entry points of the ``placing_bt.robots`` group (docs/ROBOT.md).
"""

from __future__ import annotations

import sys

from placing_bt import interrupts

interrupts.hold_from_start_up(sys.argv[0])  # before the heavy imports below

import argparse  # noqa: E402
import os  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from pathlib import Path  # noqa: E402

from placing_bt import backends, faults, inputs, shipped  # noqa: E402
from placing_bt.commands import evaluation, inject, train  # noqa: E402
from placing_bt.commands.evaluation import compare  # noqa: E402
from placing_bt.groot2 import options as groot2_options  # noqa: E402
from placing_bt.output_files import no_space, write_atomically  # noqa: E402
from py_trees_btcpp.diagnostics import BadInput  # noqa: E402

EXIT_SUCCESS, EXIT_FAILURE, EXIT_BAD_INPUT = 0, 1, 2


def _palette(robot: str = backends.DEFAULT) -> dict[str, type]:
    from placing_bt.commands.trial import palette

    return palette(robot)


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

    from placing_bt.commands.trial import TrialSpec, interrupted_trial, run_trial, trial_inputs

    spec: TrialSpec | None = None
    watch = None
    try:
        ports, nodes = parse_sets(args.set)
        read = trial_inputs(args.tree, tree_path=tuple(args.tree_path), ports=ports,
                            nodes=nodes)
        inputs.check_outputs({"--record": args.record, "--json": args.json,
                              "--btlog": args.btlog},
                             inputs=[*read, args.faults])
        _configure_backend(args.robot, args.robot_config)
        spec = TrialSpec(tree=args.tree, ports=ports, nodes=nodes, seed=args.seed,
                         record=Path(args.record) if args.record else None,
                         max_sim_time=args.max_sim_time, tree_path=tuple(args.tree_path),
                         tree_id=args.tree_id, robot=args.robot)
        interrupts.release()  # held since start-up: an interrupt until now is raised here
        hooks = [faults.plan_hook(args.faults)] if args.faults else []
        watch = groot2_session(args)
        trial = run_trial(spec, hooks=[*hooks, *([watch] if watch else [])])
    except (BadInput, inputs.InputError, ValueError) as error:
        if watch is not None:
            watch.discard()
        print(f"placing-bt: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:  # before the trial began
        if spec is None:  # the outputs were not checked yet: write nothing
            print("placing-bt: interrupted", file=sys.stderr)
            return EXIT_FAILURE
        trial = interrupted_trial(spec)
    result = trial.result
    with interrupts.deferred():
        if watch is not None:
            watch.close()  # a complete .btlog, whatever ended the run
        if not args.quiet:
            if trial.tree is not None:
                print(py_trees.display.unicode_tree(trial.tree.root, show_status=True))
            print(_summary(result))
        if args.json:
            try:
                result.write(args.json)
            except OSError as error:  # NoSpaceError names the file and says "no space left"
                print(f"placing-bt: --json: {error}", file=sys.stderr)
                return EXIT_FAILURE
    if result.recording_error:
        print(f"placing-bt: {result.recording_error}", file=sys.stderr)
        return EXIT_FAILURE
    return EXIT_SUCCESS if result.success else EXIT_FAILURE


def _configure_backend(robot: str, path: Path | None) -> None:
    """``--robot-config FILE``: the backend's own configuration (e.g. the ros2 topic names)."""
    if path is None:
        return
    from placing_bt.commands.trial import backend

    configure = getattr(backend(robot), "configure", None)
    if configure is None:
        raise BadInput(f"--robot-config {path}: the backend '{robot}' takes no configuration "
                       "file")
    configure(path)


def groot2_session(args: argparse.Namespace) -> object | None:
    """The ``--groot``/``--btlog`` hook of a run (None without them; BadInput if bad)."""
    if args.groot is None and args.btlog is None:
        return None
    from placing_bt.groot2.session import Session

    return Session(port=args.groot, btlog=groot2_options.check_btlog(args.btlog),
                   palette=_palette(args.robot),
                   search_path=tuple(args.tree_path))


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
    from py_trees_btcpp.palette import describe_palette, groot_model_xml

    try:
        palette = _palette(args.robot)
    except BadInput as error:
        print(f"placing-bt: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.groot:
        from placing_bt.tree_files import load_tree, tree_inputs
        from py_trees_btcpp.trees import TreeError

        try:
            read = [file for path in args.trees for file in tree_inputs(path)]
            inputs.check_outputs({"--groot": args.groot}, inputs=read)
            trees = [load_tree(path, palette=palette) for path in args.trees]
        except (inputs.InputError, TreeError, OSError) as error:
            print(f"placing-bt: {error}", file=sys.stderr)
            return EXIT_BAD_INPUT
        write_atomically(Path(args.groot), groot_model_xml(palette, trees))
        print(f"wrote {args.groot}")
        return EXIT_SUCCESS
    if args.trees:
        print("placing-bt: tree files are read only with --groot", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(describe_palette(palette))
    return EXIT_SUCCESS


def cmd_trees(args: argparse.Namespace) -> int:
    """The shipped trees: a name runs as ``placing-bt run NAME`` unless a file of that name is
    in the working folder."""
    found = shipped.trees()
    width = max(len(name) for name in found)
    for name, path in found.items():
        print(f"{name:<{width}}  {shipped.shown(path)}")
    return EXIT_SUCCESS


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("placing-bt")
    except metadata.PackageNotFoundError:  # a checkout on the path, not installed
        return "(not installed)"


def cmd_bench(args: argparse.Namespace) -> int:
    from placing_bt.commands import bench

    if args.what == "ros2":
        from placing_ros2 import bench as ros2_bench

        return ros2_bench.main()
    if args.compare_physics and args.what not in ("world", "episode"):
        print(f"placing-bt bench: --compare-physics is for world and episode, not {args.what}",
              file=sys.stderr)
        return 2
    if args.compare_physics is not None:
        from sim_world.physics_settings import BASELINE_PHYSICS, physics_problem

        problem = physics_problem(args.compare_physics)
        if problem is None and args.compare_physics == BASELINE_PHYSICS:
            problem = "it is what the other settings are compared with; choose another"
        if problem is not None:
            print(f"placing-bt bench: --compare-physics {args.compare_physics}: {problem}",
                  file=sys.stderr)
            return 2
    if args.against is not None and args.what not in ("trees", "episode", "world"):
        print(f"placing-bt bench: --against is for trees, episode and world, not {args.what}",
              file=sys.stderr)
        return 2
    if args.physics is not None:
        from sim_world.physics_settings import physics_problem

        problem = physics_problem(args.physics)
        if problem is None and (args.against is None or args.what == "trees"):
            problem = "it sets this source's physics in world or episode --against REV"
        if problem is not None:
            print(f"placing-bt bench: --physics {args.physics}: {problem}", file=sys.stderr)
            return 2
    if args.against is not None and args.compare_physics:
        print("placing-bt bench: --against and --compare-physics are two comparisons; "
              "choose one", file=sys.stderr)
        return 2
    if args.against is not None:
        from placing_bt.commands.bench_against import check_revision

        try:
            check_revision(args.against)
        except BadInput as error:
            print(f"placing-bt bench: {error}", file=sys.stderr)
            return 2
    return bench.main(args.what, seconds=args.seconds, pairs=args.pairs,
                      against=args.against, compare_physics=args.compare_physics,
                      physics=args.physics)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="placing-bt", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"placing-bt {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a tree file against the simulated TIAGo")
    run.add_argument("tree", type=shipped.tree_argument,
                     help="tree file, or the name of a shipped tree (placing-bt trees)")
    run.add_argument("--tree", dest="tree_id", metavar="ID", default=None,
                     help="the <BehaviorTree ID> to run (default: main_tree_to_execute, or "
                          "the file's only tree)")
    run.add_argument("--set", action="append", default=[], metavar="PORT=VALUE",
                     help="override a tree port (or NODE.PORT=VALUE for one node's port)")
    run.add_argument("--seed", type=inputs.seed, default=None,
                     help="world and sensor-noise seed, 0..2^32-1")
    run.add_argument("--record", metavar="FILE.rrd", help="write a Rerun recording")
    run.add_argument("--json", metavar="FILE", help="write the JSON result")
    run.add_argument("--max-sim-time", type=inputs.sim_seconds, default=60.0,
                     help="sim-time limit, s, in (0, 3600]")
    run.add_argument("--tree-path", action="append", type=Path, default=[], metavar="DIR",
                     help="a further folder <include> paths may lead into (repeatable)")
    run.add_argument("--quiet", action="store_true", help="no tree display")
    run.add_argument("--faults", metavar="PLAN", type=Path,
                     help="inject the faults of a fault plan (docs/FAULTS.md)")
    groot2_options.add_options(run)
    backends.add_robot_option(run)
    run.add_argument("--robot-config", type=Path, metavar="FILE", default=None,
                     help="the backend's configuration file (ros2: docs/ROS2.md)")
    run.set_defaults(func=cmd_run)
    nodes = sub.add_parser("nodes", help="list the node palette with ports and types")
    nodes.add_argument("--groot", metavar="FILE", help="write a Groot2 <TreeNodesModel> file")
    nodes.add_argument("trees", nargs="*", type=shipped.tree_argument, metavar="TREE",
                       help="with --groot: also write the SubTree models of these tree files")
    backends.add_robot_option(nodes)
    nodes.set_defaults(func=cmd_nodes)
    listing = sub.add_parser("trees", help="list the shipped trees, which run by name")
    listing.set_defaults(func=cmd_trees)
    bench = sub.add_parser("bench", help="benchmarks, as ratios against a same-run baseline")
    bench.add_argument("what", choices=("world", "episode", "trees", "campaign", "ros2"))
    bench.add_argument("--seconds", type=inputs.sim_seconds, default=10.0,
                       help="world: simulated seconds of each measurement, in (0, 3600]")
    bench.add_argument("--pairs", type=inputs.count, default=3,
                       help="episode: plain/recorded episode pairs (best of them counts)")
    bench.add_argument("--against", metavar="REV",
                       help="trees, episode, world: also time this git revision's source, "
                            "alternately in child processes")
    bench.add_argument("--physics", metavar="NAME",
                       help="world, episode --against REV: this source's physics settings "
                            "(REV runs its own default)")
    bench.add_argument("--compare-physics", nargs="?", const="fast", metavar="NAME",
                       help="world, episode: the physics settings NAME (default fast) against "
                            "the reference ones, alternately in one run; --pairs repeats")
    bench.set_defaults(func=cmd_bench)
    # Feature commands register themselves here, one line each: module.add_subcommand(sub)
    inject.add_subcommand(sub)
    _add_simulator_commands(sub)
    _add_ros2_commands(sub)
    evaluation.add_subcommand(sub)
    compare.add_subcommand(sub)
    train.add_subcommand(sub)
    train.add_score_subcommand(sub)
    return parser


def _add_simulator_commands(sub: argparse._SubParsersAction) -> None:
    """``collect`` and ``calibrate`` drive the simulator themselves: there only when sim_world
    imports."""
    try:
        from placing_bt.commands import calibrate, collect
    except ImportError:
        return
    collect.add_subcommand(sub)
    calibrate.add_subcommand(sub)


def _add_ros2_commands(sub: argparse._SubParsersAction) -> None:
    """``serve-ros2``: there when the ros2 backend's package is (it imports rclpy only when
    it runs)."""
    try:
        from placing_ros2 import server
    except ImportError:
        return
    server.add_subcommand(sub)


def main(argv: Sequence[str] | None = None) -> int:
    if not interrupts.holding():  # called as a function, not as the script
        interrupts.install()  # SIGINT/SIGTERM from here on: INTERRUPTED, with complete files
        interrupts.hold()
    try:
        args = build_parser().parse_args(argv)
        if args.func is not cmd_run:  # run releases once its outputs are known
            interrupts.release()
        return args.func(args)
    except KeyboardInterrupt:  # outside a run (argument parsing, another command)
        print("placing-bt: interrupted", file=sys.stderr)
        return EXIT_FAILURE
    except BrokenPipeError:  # the reader went away (``placing-bt trees | head``): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_SUCCESS
    except OSError as error:  # any command's output on a full disk; its partials are gone
        if not no_space(error):
            raise
        print(f"placing-bt: {error}", file=sys.stderr)
        return EXIT_FAILURE
    finally:
        interrupts.uninstall()


if __name__ == "__main__":
    sys.exit(main())
