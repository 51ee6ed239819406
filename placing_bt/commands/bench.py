"""``placing-bt bench world|episode|trees|campaign``: speed figures, ratios to same-run baselines.

world:   physics-only steps/s; steps/s with both pads sampled at 100 Hz, every frame read; one
         tactile frame pair against a bare ``rayTestBatch`` of the same 512 rays, on the
         default (realistic) and the ideal sensor profile, for a cylinder and a box; real-time
         factor of placing-like motion (arm + torso) with every tactile frame read.
         ``--compare-physics [NAME]``: instead, the physics alone, with the pads and the
         placing-like motion, each on the physics settings NAME (default ``fast``) and on the
         ``reference`` ones (sim_world/physics_settings.py), alternately in one run, and their
         ratios. ``--against REV [--physics NAME]``: instead, the same three on this source
         (on NAME) and on git revision REV's, alternately in child processes, by CPU time.
episode: a full oracle placing run of trees/place_cylinder.xml: real-time factor, the
         executive's share (ticking + blackboard) of the wall time, the 20-seed IK time, and
         the wall time with ``--record``, ``--groot`` (a client polling at 20 Hz) and
         ``--btlog`` against without. ``--compare-physics [NAME]``: instead, episodes on NAME
         and on the ``reference`` physics alternately, and the ratio. ``--against REV``: instead,
         the episode on this source and on git revision REV's, alternately
         (``placing_bt.commands.bench_against``), and the ratio; ``--physics NAME``: this
         source's episode on those physics settings.
trees:   loading a generated 16,000-node tree file (unnamed siblings, the loader's worst case)
         against lxml parsing the same bytes and against constructing as many py_trees
         behaviours the default way (our nodes skip its uuid4 and logger until first use:
         ``behaviours/lazy.py``); ``--against REV`` also loads it with this source and with
         that of git revision REV (e.g. ``main``, or one from before the loader moved into
         ``py_trees_btcpp``), alternately in child processes (``bench_against``).
         Then trees/lib/place_safe.xml with the script language and pre/post conditions
         against the same loader without them.
campaign: trials per minute on the pool vs on Ray (``placing_bt.commands.bench_campaign``).
"""

from __future__ import annotations

import gc
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from placing_bt import interrupts, shipped

TREES = shipped.folder("trees")


def _world(obj: str = "cylinder", **config_changes: object):
    from sim_world.world import HandoverSpec, SimWorld
    from sim_world.world_config import WorldConfig

    world = SimWorld(seed=0, config=replace(WorldConfig(), **config_changes))
    world.handover(HandoverSpec(object=obj, in_hand_deg=20.0, arm_pose=0))
    return world


def _frame_pair_ms(world) -> float:
    return _median_ms(lambda: world.pads.frame(world._pad_states(), world._distance,
                                               stamp=world.time()), 300)


def _profile_frame_costs() -> dict[tuple[str, str], float]:
    """(sensor, object) -> median ms of one frame pair, measured alternately in one run."""
    from sim_world.sensor_profiles import PROFILES

    worlds = {(sensor, obj): _world(obj, sensor=sensor) for sensor in PROFILES
              for obj in ("cylinder", "cuboid")}
    costs: dict[tuple[str, str], list[float]] = {key: [] for key in worlds}
    for _ in range(3):  # alternate, so that load on the machine hits every profile alike
        for key, world in worlds.items():
            costs[key].append(_frame_pair_ms(world))
    for world in worlds.values():
        world.close()
    return {key: min(values) for key, values in costs.items()}


def _step_reading(world, steps: int = 1) -> None:
    """``steps`` physics steps, reading the tactile frame after each: a 100 Hz stream whose
    every frame is read (a recording, serve-ros2), since the world renders a frame only when
    it is read (a repeated read is the same frame, at no cost)."""
    for _ in range(steps):
        world.step()
        world.tactile()


def _steps_per_second(world, steps: int) -> float:
    started = time.perf_counter()
    _step_reading(world, steps)
    return steps / (time.perf_counter() - started)


def bench_world(seconds: float) -> None:
    steps = int(seconds / (1.0 / 200.0))
    physics = _world(sample_period=1e9)  # never samples: physics alone
    bare = _steps_per_second(physics, steps)
    physics.close()
    world = _world()
    sampled = _steps_per_second(world, steps)
    frame_ms = _frame_pair_ms(world)
    points = np.concatenate([world.pads._points[0], world.pads._points[1]])
    starts, ends = points.tolist(), (points + [0.0, 0.007, 0.0]).tolist()
    ray_ms = _median_ms(lambda: world.bullet.rayTestBatch(starts, ends), 300)
    rtf = _placing_motion_rtf(world, seconds)
    world.close()
    mesh_ms, mesh_ray_ms = _mesh_frame_cost()
    profile_ms = _profile_frame_costs()
    print(f"physics only:            {bare:8.0f} steps/s  (real-time factor {bare / 200:.1f})")
    print(f"with pads at 100 Hz:     {sampled:8.0f} steps/s  ({sampled / bare:.2f} x physics)")
    print(f"tactile frame pair:      {frame_ms:8.3f} ms   ({frame_ms / ray_ms:.2f} x a bare "
          f"rayTestBatch of the same 512 rays, {ray_ms:.3f} ms)")
    print(f"mesh object frame pair:  {mesh_ms:8.3f} ms   ({mesh_ms / mesh_ray_ms:.2f} x a bare "
          f"rayTestBatch of the same rays against it, {mesh_ray_ms:.3f} ms)")
    print(f"placing-like motion RTF: {rtf:8.1f}      ({seconds:.0f} s simulated, tactile on, "
          f"sensor {world.sensor})")
    for obj in ("cylinder", "cuboid"):
        real, ideal = profile_ms[("realistic", obj)], profile_ms[("ideal", obj)]
        print(f"frame pair, {obj:<8}:     realistic {real:.3f} ms, ideal {ideal:.3f} ms "
              f"({real / ideal:.2f} x ideal)")


def _mesh_frame_cost() -> tuple[float, float]:
    """A mesh box held like the cuboid: its frame pair (rays) against the bare rays."""
    from sim_world.object_bodies import OBJECT_GROUP
    from sim_world.objects import load_catalogue, write_box_mesh
    from sim_world.world import HandoverSpec, SimWorld

    with tempfile.TemporaryDirectory() as folder:
        write_box_mesh(Path(folder) / "box.obj", (0.05, 0.05, 0.15))
        entry = Path(folder) / "mesh.toml"
        entry.write_text('[[object]]\nname = "mesh_box"\nshape = "mesh"\nmesh = "box.obj"\n'
                         "size = [0.05, 0.05, 0.15]\nmass = 0.25\nfriction = 1.0\n")
        world = SimWorld(seed=0, catalogue=load_catalogue([entry]))
        world.handover(HandoverSpec(object="mesh_box", in_hand_deg=20.0, arm_pose=0))
        frame_ms = _frame_pair_ms(world)
        pads = world._pad_states()
        normals = np.array([pad.rotation @ world.pads._inward[i] for i, pad in enumerate(pads)])
        points = np.concatenate([pad.position + world.pads._points[i] @ pad.rotation.T
                                 for i, pad in enumerate(pads)])
        inward = np.repeat(normals, 256, axis=0)
        starts = (points - 0.001 * inward).tolist()
        ends = (points + 0.006 * inward).tolist()
        ray_ms = _median_ms(lambda: world.bullet.rayTestBatch(
            starts, ends, collisionFilterMask=OBJECT_GROUP), 300)
        world.close()
    return frame_ms, ray_ms


def _median_ms(call, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        call()
        times.append(time.perf_counter() - started)
    return 1000 * statistics.median(times)


def _placing_motion_rtf(world, seconds: float) -> float:
    q0, z0, t0 = world.arm_positions(), world.torso_position(), world.time()
    started = time.perf_counter()
    while world.time() - t0 < seconds:
        s = (world.time() - t0) / seconds
        world.command_arm(q0 + 0.4 * np.sin(np.pi * s) * np.array([0, 0, 0, 0, 0, 0.5, 1.0]))
        world.command_torso(z0 - 0.02 * np.sin(np.pi * s))
        _step_reading(world, round(0.01 / world.config.dt))
    return seconds / (time.perf_counter() - started)


CHUNK_SECONDS = 0.1  # simulated per timed chunk of --compare-physics


def _motion_chunk(world, start: tuple, seconds: float) -> None:
    """The next ``CHUNK_SECONDS`` of the placing-like motion (``_placing_motion_rtf``'s)."""
    q0, z0, t0 = start
    end = world.time() + CHUNK_SECONDS - 1e-9
    while world.time() < end:
        s = ((world.time() - t0) / seconds) % 1.0
        world.command_arm(q0 + 0.4 * np.sin(np.pi * s) * np.array([0, 0, 0, 0, 0, 0.5, 1.0]))
        world.command_torso(z0 - 0.02 * np.sin(np.pi * s))
        _step_reading(world, round(0.01 / world.config.dt))


def _chunk_times(kind: str, seconds: float, physics: str) -> dict[str, list]:
    """Wall and CPU seconds of each chunk, the two physics in lockstep: chunk i of the world on
    ``physics``, then chunk i of the reference world, so that load on the machine hits both
    alike (keys: ``physics`` and ``BASELINE_PHYSICS``)."""
    from sim_world.physics_settings import BASELINE_PHYSICS

    changes = {"sample_period": 1e9} if kind == "physics" else {}
    worlds = {name: _world(physics=name, **changes) for name in (physics, BASELINE_PHYSICS)}
    starts = {key: (w.arm_positions(), w.torso_position(), w.time()) for key, w in worlds.items()}
    times: dict[str, list] = {key: [] for key in worlds}
    for _ in range(max(1, round(seconds / CHUNK_SECONDS))):
        for key, world in worlds.items():
            wall, cpu = time.perf_counter(), time.process_time()
            if kind == "motion":
                _motion_chunk(world, starts[key], seconds)
            else:
                _step_reading(world, round(CHUNK_SECONDS / world.config.dt))
            times[key].append((time.perf_counter() - wall, time.process_time() - cpu))
    for world in worlds.values():
        world.close()
    return times


def bench_world_compare_physics(seconds: float, repeats: int, physics: str) -> None:
    """The physics ``physics`` against the reference physics in lockstep chunks of 0.1 s simulated:
    the real-time factors from the median chunk, the ratio as the median of the chunks' ratios
    (by the wall clock, and by this process's CPU time, which other work on a loaded machine
    does not inflate)."""
    from sim_world.physics_settings import BASELINE_PHYSICS

    labels = {"physics": "physics only", "pads": "with pads at 100 Hz",
              "motion": "placing-like motion"}
    print(f"real-time factors over {repeats} x {seconds:g} s simulated, in lockstep chunks of "
          f"{CHUNK_SECONDS:g} s, {physics} physics ({BASELINE_PHYSICS} physics):")
    for kind, label in labels.items():
        times: dict[str, list] = {name: [] for name in (physics, BASELINE_PHYSICS)}
        for _ in range(repeats):
            for key, values in _chunk_times(kind, seconds, physics).items():
                times[key].extend(values)
        compared = CHUNK_SECONDS / statistics.median(t[0] for t in times[physics])
        reference = CHUNK_SECONDS / statistics.median(t[0] for t in times[BASELINE_PHYSICS])
        pairs = list(zip(times[physics], times[BASELINE_PHYSICS], strict=True))
        wall = statistics.median(r[0] / f[0] for f, r in pairs)
        cpu = statistics.median(r[1] / max(f[1], 1e-9) for f, r in pairs)
        print(f"{label + ':':<22} {compared:6.2f} ({BASELINE_PHYSICS} physics {reference:6.2f}) = "
              f"{wall:.2f} x  (by CPU time {cpu:.2f} x)")


def bench_episode_compare_physics(pairs: int, physics: str) -> None:
    """Episodes on the physics ``physics`` and on the reference physics, alternately."""
    from placing_bt.commands.trial import TrialSpec, run_trial
    from sim_world.physics_settings import BASELINE_PHYSICS

    compared = (physics, BASELINE_PHYSICS)
    specs = {name: TrialSpec(tree=TREES / "place_cylinder.xml",
                             ports={"in_hand_deg": "30", "physics": name}) for name in compared}
    run_trial(specs[BASELINE_PHYSICS])  # warm-up: imports, the IK model
    runs: dict[str, list] = {name: [] for name in compared}
    cpu: dict[str, list[float]] = {name: [] for name in compared}

    def episode(key: str) -> None:
        started = time.process_time()
        runs[key].append(run_trial(specs[key]).result)
        cpu[key].append(runs[key][-1].sim_time_s / (time.process_time() - started))

    for _ in range(pairs):  # alternate, so that load on the machine hits both alike
        for key in compared:
            episode(key)
    best = {key: min(results, key=lambda r: r.wall_time_s) for key, results in runs.items()}
    for key, result in best.items():
        print(f"episode, {key + ' physics:':<18} {result.status}, {result.sim_time_s:.2f} s "
              f"simulated in {result.wall_time_s:.2f} s wall: real-time factor "
              f"{result.sim_time_s / result.wall_time_s:.2f} (physics {result.physics})")
    chosen, reference = best[physics], best[BASELINE_PHYSICS]
    ratio = ((chosen.sim_time_s / chosen.wall_time_s)
             / (reference.sim_time_s / reference.wall_time_s))
    print(f"episode real-time factor: {ratio:.2f} x the {BASELINE_PHYSICS} physics (by CPU "
          f"time {max(cpu[physics]) / max(cpu[BASELINE_PHYSICS]):.2f} x; best of {pairs} "
          "alternating pairs)")


def bench_episode(pairs: int = 3) -> None:
    import json

    from placing_bt.commands.bench_groot2 import VARIANTS
    from placing_bt.commands.bench_groot2 import report as groot2_report
    from placing_bt.commands.trial import TrialSpec, run_trial

    tree = TREES / "place_cylinder.xml"

    def episode(folder: Path, record: bool) -> tuple[dict, int]:
        # What `placing-bt run TREE --set in_hand_deg=30 --json r.json [--record run.rrd]` does.
        out, rrd = folder / "r.json", folder / "run.rrd"
        spec = TrialSpec(tree=tree, ports={"in_hand_deg": "30"}, record=rrd if record else None)
        result = run_trial(spec).result
        if result.status == "INTERRUPTED":  # the trial caught the interrupt: stop the bench
            raise KeyboardInterrupt
        result.write(out)
        return json.loads(out.read_text()), rrd.stat().st_size if record else 0

    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        episode(folder, True)  # warm-up: imports, IK model, the recording SDK's first stream
        plain, recorded = [], []
        groot_runs: dict[str, list[dict]] = {variant: [] for variant in VARIANTS}
        for _ in range(pairs):  # interleaved, so that load on the machine hits all alike
            for variant in VARIANTS:
                groot_runs[variant].append(_groot2_episode(tree, folder, variant=variant))
            plain.append(groot_runs["plain"][-1])
            recorded.append(episode(folder, True))
    a = min(plain, key=lambda r: r["wall_time_s"])
    b, size = min(recorded, key=lambda r: r[0]["wall_time_s"])
    print(f"episode: {a['status']}, {a['sim_time_s']:.2f} s simulated in {a['wall_time_s']:.2f} s"
          f" wall: real-time factor {a['sim_time_s'] / a['wall_time_s']:.1f} (best of {pairs})")
    own = a["tick_wall_time_s"] - a["frame_s"]
    print(f"executive overhead (ticking + blackboard): {own:.3f} s = "
          f"{100 * own / a['wall_time_s']:.1f}% of the episode; the ticks also took "
          f"{a['frame_s']:.3f} s computing the simulated frames the nodes read")
    ratio = b["wall_time_s"] / a["wall_time_s"]
    print(f"with --record: {b['wall_time_s']:.2f} s wall = {ratio:.2f} x without (best of "
          f"{pairs} each); {size / 1e6:.2f} MB, {size / 1e6 / b['sim_time_s']:.2f} MB per sim s")
    for line in groot2_report(groot_runs):
        print(line)
    static = _static_scene_bytes()
    print(f"of the recording: {static / 1e6:.2f} MB = {100 * static / size:.0f}% is the static "
          "scene (the robot's URDF meshes, the table, styles), logged once per file")
    _bench_ik()


def _groot2_episode(tree: Path, folder: Path, *, variant: str) -> dict:
    """The episode plain, served to a polling Groot2 client, or logged to a .btlog."""
    from placing_bt.commands.bench_groot2 import watched_trial
    from placing_bt.commands.trial import TrialSpec

    spec = TrialSpec(tree=tree, ports={"in_hand_deg": "30"})
    return watched_trial(spec, folder=folder, variant=variant)


def _static_scene_bytes() -> int:
    """Size of a recording that holds only what every recording logs first: the robot model,
    the table and the entity styles (a run adds its time series to this)."""
    import py_trees

    from placing_bt.recording import Recorder
    from sim_world.world import SimWorld

    world = SimWorld(seed=0)
    with tempfile.TemporaryDirectory() as name:
        path = Path(name) / "static.rrd"
        idle = py_trees.behaviours.Success(name="idle")
        Recorder(path, robot=world, scene=world, tree_root=idle).close()
        size = path.stat().st_size
    world.close()
    return size


def _bench_ik() -> None:
    from placing_bt.estimation.rotations import axis_angle_to_matrix
    from placing_bt.kinematics import ReorientationIK
    from sim_world.world import SimWorld

    world = SimWorld(seed=0)
    solver = ReorientationIK(urdf=world.kinematics_urdf(), seeds=world.placing_configurations())
    times = []
    for index, q in enumerate(list(world.poses.values()) * 10):
        world.reset_configuration(q, opening=0.045)
        pose = world.gripper_pose()
        angle = np.radians(-40 + 80 * (index % 9) / 8)
        target = pose.rotation @ axis_angle_to_matrix(np.array([0.0, 1.0, 0.0]), angle)
        started = time.perf_counter()
        solver.solve(world.configuration(), target, pose.position)
        times.append(time.perf_counter() - started)
    world.close()
    print(f"20-seed IK: median {1000 * statistics.median(times):.1f} ms, "
          f"p90 {1000 * np.percentile(times, 90):.1f} ms over {len(times)} solves "
          "(corrections -40..40 deg about the pad normal)")


def generated_tree_xml(nodes: int) -> str:
    """A valid tree file of ``nodes`` nodes: one Sequence of unnamed AlwaysSuccess siblings."""
    leaves = "\n".join("      <AlwaysSuccess/>" for _ in range(nodes - 1))
    return ('<root BTCPP_format="4" main_tree_to_execute="Big">\n'
            '  <BehaviorTree ID="Big">\n    <Sequence>\n'
            f"{leaves}\n    </Sequence>\n  </BehaviorTree>\n</root>\n")


def _best_seconds(call, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        call()
        times.append(time.perf_counter() - started)
    return min(times)


def _bare_nodes(count: int) -> list:
    import py_trees

    return [(py_trees.behaviours.Success(name=f"n{index}"),
             py_trees.blackboard.Client(name=f"n{index}")) for index in range(count)]


def bench_trees(*, nodes: int = 16_000, against: str | None = None) -> None:
    from lxml import etree

    from placing_bt.commands.trial import palette
    from placing_bt.tree_files import load_tree

    nodes_palette = palette()
    with tempfile.TemporaryDirectory() as name:
        path = Path(name) / "big.xml"
        path.write_text(generated_tree_xml(nodes))
        size = path.stat().st_size
        parse = _best_seconds(lambda: etree.fromstring(path.read_bytes()), 3)
        floor = _best_seconds(lambda: _bare_nodes(nodes), 3)
        load = _best_seconds(lambda: load_tree(path, palette=nodes_palette), 3)
        print(f"tree load, {nodes} nodes ({size / 1e6:.2f} MB): {load:.3f} s (best of 3)")
        print(f"  = {load / parse:.0f} x lxml parsing the same file ({parse:.4f} s)")
        print(f"  = {load / floor:.2f} x constructing {nodes} py_trees behaviours the default way, "
              f"a uuid4, a logger and a blackboard client each ({floor:.3f} s)")
        if against:
            from placing_bt.commands.bench_against import tree_load_against

            tree_load_against(against, path)


def bench_tree_scripting(loads: int = 150) -> None:
    """Load time of trees/lib/place_safe.xml (21 nodes, 6 subtrees, an include) with the
    script language and pre/post conditions, against the same loader with them switched off
    (the loader before scripting). The two alternate load by load in one run; the fastest load
    of each counts (the machine's load only ever adds time)."""
    from placing_bt.tree_files import SHIPPED_TREES, default_palette
    from py_trees_btcpp import blackboard, trees
    from py_trees_btcpp.trees.conditions import ScriptBinder
    from py_trees_btcpp.trees.loader import load as load_with
    from py_trees_btcpp.trees.overrides import Overrides

    path = TREES / "lib" / "place_safe.xml"
    palette = trees.merged_palette(default_palette())

    class WithoutScripting(ScriptBinder):
        def check_underscore(self, attribute: str, where: str, label: str) -> None:
            return None

        def attach_conditions(self, *args: object) -> bool:
            return True

    def load(scripts: type[ScriptBinder]) -> float:
        blackboard.reset()
        gc.collect()  # the garbage of one load must not be collected during the next
        gc.disable()
        try:
            started = time.perf_counter()
            load_with(path, palette=palette, overrides=Overrides(), search_path=[SHIPPED_TREES],
                      scripts=scripts)
            return time.perf_counter() - started
        finally:
            gc.enable()

    scripted, plain = [], []
    for _ in range(loads):
        scripted.append(load(ScriptBinder))
        plain.append(load(WithoutScripting))
    best, baseline = min(scripted[5:]), min(plain[5:])  # the first loads warm up
    print(f"load trees/lib/place_safe.xml: {1000 * best:.2f} ms with scripting support, "
          f"{1000 * baseline:.2f} ms without = {best / baseline:.2f} x (fastest of {loads} "
          "alternating loads each)")


def main(what: str, *, seconds: float = 10.0, pairs: int = 3,
         against: str | None = None, compare_physics: str | None = None,
         physics: str | None = None) -> int:
    """Run the benchmark ``what``; an interrupt ends it at once, with no figures
    (``compare_physics``: the physics settings to compare with the reference ones;
    ``physics``: this source's physics settings against the revision ``against``)."""
    try:
        return _run(what, seconds=seconds, pairs=pairs, against=against,
                    compare_physics=compare_physics, physics=physics)
    except KeyboardInterrupt:
        print(f"placing-bt bench {what}: interrupted, no figures", file=sys.stderr)
        return interrupts.EXIT_INTERRUPTED


def _run(what: str, *, seconds: float, pairs: int, against: str | None,
         compare_physics: str | None, physics: str | None) -> int:
    if what == "campaign":
        from placing_bt.commands.bench_campaign import bench_campaign

        return bench_campaign()
    if what == "world" and compare_physics:
        bench_world_compare_physics(seconds, pairs, compare_physics)
    elif what == "episode" and compare_physics:
        bench_episode_compare_physics(pairs, compare_physics)
    elif what == "episode" and against:
        from placing_bt.commands.bench_against import episode_against

        episode_against(against, rounds=pairs, physics=physics)
    elif what == "world" and against:
        from placing_bt.commands.bench_against import world_against

        world_against(against, rounds=pairs, seconds=seconds, physics=physics)
    elif what == "world":
        bench_world(seconds)
    elif what == "trees":
        bench_trees(against=against)
        bench_tree_scripting()
    else:
        bench_episode(pairs)
    return 0
