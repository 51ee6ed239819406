"""Training data from the simulated world: settled grasps with ground-truth labels.

``placing-bt collect --objects cylinder,cuboid --samples-per-object 800 --seed S --out DIR``
writes a dataset in format v1 (docs/DATASET.md). Each sample: a handover of one object at a
random in-hand angle (uniform in ``--angle-range``, default +-60 deg) and offset along the
approach axis, with the arm in a placing pose whose joints are perturbed (a random arm
posture around the placing poses), then a settle; it records both pads, raw counts, the wrench,
R_world_gripper and the label R_gripper_placing (mocap). ``--sensor`` picks the sensor-and-grasp
profile (default ``realistic``); its handover offsets are centred on the profile's range, and
its tilts and pad misalignments are drawn per sample as in a trial. ``--size-scale``,
``--mass-scale``, ``--friction-scale`` and ``--com-shift`` vary the training objects per sample
(domain randomisation: shapes and dynamics beyond the two catalogued objects). ``--physics``
picks the physics settings (default ``reference``; the meta names any other settings chosen,
and a dataset without a ``physics`` key is reference).

Every sample gets a fresh world and its own seed derived from (seed, index), so the dataset
is the same for a seed whatever the number of ``--workers`` or the executor (``--executor
pool|ray``, ``placing_bt.executors``): results are put back into plan order. With
``--shard-size K`` the collection is written as shards of K samples as they complete
(``placing_bt.estimation.shards``), read as one dataset by ``train`` and ``score``; a re-run
of the same command resumes at the first incomplete shard.
"""

from __future__ import annotations

import argparse
import hashlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from placing_bt import inputs
from placing_bt.backends import DEFAULT_SENSOR_PROFILE
from placing_bt.executors import (
    WORKERS_RANGE,
    Abandoned,
    Executor,
    ExecutorError,
    Retried,
    Task,
    WorkerSetup,
    default_workers,
)
from placing_bt.executors.options import add_executor_options, check_executor_options, make_executor
from py_trees_btcpp.ports import Range
from sim_world.objects import ObjectSpec
from sim_world.physics_settings import DEFAULT_PHYSICS, PHYSICS, physics_problem
from sim_world.sensor_profiles import PROFILES, UnknownProfile, sensor_profile
from sim_world.tiago import FINGER_TRAVEL
from sim_world.world import (
    HandoverError,
    HandoverSpec,
    SimWorld,
    WorldConfig,
    load_placing_poses,
)

ARRAYS = ("tactile", "raw", "wrench", "R_world_gripper", "R_gripper_placing")


@dataclass(frozen=True)
class CollectionPlan:
    objects: tuple[str, ...]
    samples_per_object: int
    seed: int
    angle_range: float = 60.0  # deg, uniform in [-range, range]
    offset_range: float = 0.04  # m, uniform around the object's default offset
    posture_noise: float = 0.05  # rad, uniform perturbation of each arm joint
    settle: float = 0.3  # s after the handover
    sensor: str = DEFAULT_SENSOR_PROFILE  # sensor-and-grasp profile
    physics: str = DEFAULT_PHYSICS  # physics settings (sim_world/physics_settings.py)
    size_scale: float = 1.0  # >= 1: each dimension times a log-uniform factor in [1/s, s]
    mass_scale: float = 1.0  # >= 1: the mass times a log-uniform factor in [1/s, s]
    friction_scale: float = 1.0  # >= 1: the friction times a log-uniform factor in [1/s, s]
    com_shift: float = 0.0  # m: the centre of mass moved along the object's z, uniform +-

    def jobs(self) -> list[tuple[int, str]]:
        return [(index, name) for name in self.objects
                for index in range(self.samples_per_object)]


def sample_seed(seed: int, name: str, index: int) -> int:
    """A stable per-sample seed (not Python's salted hash())."""
    digest = hashlib.sha256(f"{seed}/{name}/{index}".encode()).digest()
    return int.from_bytes(digest[:8], "little") & 0x7FFFFFFFFFFFFFFF


# The widest object the gripper can close on: both fingers' travel less 7.5 mm each to grip.
MAX_GRASP_WIDTH = 2 * FINGER_TRAVEL - 0.015


def varied_size(spec: ObjectSpec, scale: float, rng: np.random.Generator) -> ObjectSpec:
    """``spec`` with each dimension multiplied by its own log-uniform factor in [1/scale,
    scale] (a box's x, y and z; a cylinder's radius and height; an oval's two semi-axes and
    height; a revolved profile's radii and heights), the grasp width capped at what
    the gripper closes on. Mass, friction and centre of mass stay (``varied_dynamics`` varies
    them): only the geometry the pads see and the hand holds changes."""
    if scale == 1.0:
        return spec
    factors = _log_uniform(rng, scale, size=3)
    x, y, z = (float(v) for v in np.asarray(spec.size) * factors)
    if spec.shape == "cylinder":
        radius = min(spec.radius * float(factors[0]), MAX_GRASP_WIDTH / 2)
        return replace(spec, radius=radius, size=(2 * radius, 2 * radius, z))
    if spec.shape == "box":
        return replace(spec, size=(x, min(y, MAX_GRASP_WIDTH), z))
    if spec.shape == "rounded_box":
        size = (x, min(y, MAX_GRASP_WIDTH), z)
        return replace(spec, size=size, corner_radius=min(spec.corner_radius, min(size) / 2))
    if spec.shape == "oval":
        a, b = spec.semi_axes
        a, b = a * float(factors[0]), min(b * float(factors[1]), MAX_GRASP_WIDTH / 2)
        return replace(spec, semi_axes=(a, b), size=(2 * a, 2 * b, z))
    if spec.shape == "revolved":
        # the profile's radii by the x factor (the widest capped), its heights by the z one
        widest = max(r for _, r in spec.profile)
        radial = min(float(factors[0]), MAX_GRASP_WIDTH / 2 / widest)
        axial = float(factors[2])
        profile = tuple((height * axial, r * radial) for height, r in spec.profile)
        return replace(spec, profile=profile, size=(2 * widest * radial, 2 * widest * radial,
                                                    spec.profile[-1][0] * axial))
    raise ValueError(f"--size-scale varies every shape but meshes; '{spec.name}' is a mesh")


def varied_dynamics(spec: ObjectSpec, plan: CollectionPlan,
                    rng: np.random.Generator) -> ObjectSpec:
    """``spec`` with its mass and friction multiplied by log-uniform factors in [1/scale,
    scale] and its centre of mass moved along the object's long axis (z) by a uniform shift in
    [-com_shift, com_shift], each drawn only when its option is set (so a plan without them
    draws nothing and old datasets regenerate unchanged). What the hand must hold and the foam
    feels changes: how hard the object hangs in the grip, how easily it turns, its torque."""
    changes: dict[str, Any] = {}
    if plan.mass_scale != 1.0:
        changes["mass"] = spec.mass * float(_log_uniform(rng, plan.mass_scale))
    if plan.friction_scale != 1.0:
        changes["friction"] = spec.friction * float(_log_uniform(rng, plan.friction_scale))
    if plan.com_shift > 0.0:
        x, y, z = spec.com_offset
        changes["com_offset"] = (x, y, z + float(rng.uniform(-plan.com_shift, plan.com_shift)))
    return replace(spec, **changes) if changes else spec


def _log_uniform(rng: np.random.Generator, scale: float, size: int | None = None) -> Any:
    """A factor (or ``size`` factors) drawn log-uniformly in [1/scale, scale]."""
    return np.exp(rng.uniform(-np.log(scale), np.log(scale), size=size))


def collect_sample(plan: CollectionPlan, index: int, name: str) -> dict[str, np.ndarray]:
    """One settled grasp; retries with the next draw if the handover is refused or drops."""
    seed = sample_seed(plan.seed, name, index)
    rng = np.random.default_rng(seed)
    poses = load_placing_poses()
    low, high = sensor_profile(plan.sensor).grasp.offset_range
    centre = (low + high) / 2  # where the profile's handovers sit on average
    for _ in range(20):
        pose = int(rng.integers(len(poses)))
        angle = float(rng.uniform(-plan.angle_range, plan.angle_range))
        world = SimWorld(seed=seed, config=WorldConfig(physics=plan.physics))
        try:
            shape = varied_size(world.catalogue.get_object(name), plan.size_scale, rng)
            shape = varied_dynamics(shape, plan, rng)
            world.catalogue[name] = shape  # this world's object only: the sample's own size
            q = world.poses[list(world.poses)[pose]].copy()
            q[1:] += rng.uniform(-plan.posture_noise, plan.posture_noise, size=7)
            world.poses = {**world.poses, "collect": q}
            offset = shape.grasp_offset + centre + float(
                rng.uniform(-plan.offset_range, plan.offset_range))
            world.handover(HandoverSpec(object=name, in_hand_deg=angle, offset=offset,
                                        arm_pose="collect", seed=seed, sensor=plan.sensor))
            world.advance(plan.settle)
            frame = world.tactile()
            return {
                "tactile": frame.pressure, "raw": frame.raw,
                "wrench": np.asarray(world.wrench(), dtype=np.float32),
                "R_world_gripper": world.gripper_pose().rotation.astype(np.float32),
                "R_gripper_placing": world.true_R_gripper_placing().astype(np.float32),
                "object": name, "in_hand_deg": np.float32(angle), "arm_pose": np.int32(pose),
                "seed": np.int64(seed)}
        except HandoverError:
            continue  # e.g. this offset and angle would hit the palm: draw again
        finally:
            world.close()
    raise RuntimeError(f"no valid handover of '{name}' after 20 draws (sample {index})")


def _work(args: tuple[CollectionPlan, int, str]) -> dict[str, np.ndarray]:
    return collect_sample(*args)


def _warm_worker() -> None:
    """Once per worker process: the world's imports (PyBullet, the catalogue), kept warm."""
    import sim_world.world  # noqa: F401


def _tasks(plan: CollectionPlan, positions: Sequence[int]) -> list[Task]:
    jobs = plan.jobs()
    return [Task(id=f"{jobs[p][1]}/{jobs[p][0]}", payload=(p, (plan, *jobs[p])))
            for p in positions]


def _work_at(payload: tuple[int, tuple[CollectionPlan, int, str]]
             ) -> tuple[int, dict[str, np.ndarray]]:
    position, job = payload
    return position, _work(job)


@dataclass
class CollectTally:
    """What one collection did: retried after a worker death, given up (``abandoned``)."""

    retried: int = 0
    abandoned: list[dict[str, Any]] = field(default_factory=list)


def _results(plan: CollectionPlan, positions: Sequence[int], *, workers: int | None,
             executor: str, address: str | None, make: Callable[[WorkerSetup], Executor] | None,
             tally: CollectTally, bar: tqdm) -> Iterator[tuple[int, dict[str, np.ndarray] | None]]:
    """(plan position, sample or None if abandoned) for every position, as each finishes."""
    tasks = _tasks(plan, positions)
    if make is None and executor == "pool" and (workers or 1) <= 1:
        for task in tasks:  # one worker: in this process, no pool to start
            yield _work_at(task.payload)
            bar.update()
        return
    setup = WorkerSetup(function=_warm_worker)
    if make is not None:
        pool = make(setup)
    else:
        size = workers or (None if address else default_workers())
        pool = make_executor(executor, workers=min(size, len(tasks)) if size else None,
                             address=address, setup=setup)
    try:
        for event in pool.run(_work_at, tasks):
            if isinstance(event, Retried):
                tally.retried += 1
            elif isinstance(event, Abandoned):
                position = event.task.payload[0]
                tally.abandoned.append({"sample": event.task.id, "position": position,
                                        "reason": f"killed {event.attempts} workers: "
                                                  f"{event.reason}"})
                bar.update()
                yield position, None
            else:
                bar.update()
                yield event.value
            bar.set_postfix_str(f"retried {tally.retried}, lost {len(tally.abandoned)}")
    finally:
        if make is None:
            pool.close()


def _stack(samples: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {key: np.stack([row[key] for row in samples]) if key != "object"
            else np.array([row[key] for row in samples]) for key in samples[0]}


def collect(plan: CollectionPlan, *, workers: int | None = 1, progress: bool = True,
            executor: str = "pool", address: str | None = None,
            make: Callable[[WorkerSetup], Executor] | None = None,
            tally: CollectTally | None = None) -> dict[str, np.ndarray]:
    """Every sample of ``plan`` in plan order (whatever order the workers finish in)."""
    tally = tally if tally is not None else CollectTally()
    jobs = plan.jobs()
    bar = tqdm(total=len(jobs), desc=f"collect ({executor})", unit="grasp",
               disable=not progress)
    got: dict[int, dict[str, np.ndarray]] = {}
    try:
        for position, sample in _results(plan, range(len(jobs)), workers=workers,
                                         executor=executor, address=address, make=make,
                                         tally=tally, bar=bar):
            if sample is not None:
                got[position] = sample
    finally:
        bar.close()
    if not got:
        raise RuntimeError("every sample was lost with its worker")
    return _stack([got[p] for p in sorted(got)])


def collect_shards(plan: CollectionPlan, *, out: Path, shard_size: int, meta: dict[str, Any],
                   workers: int | None = 1, progress: bool = True, executor: str = "pool",
                   address: str | None = None,
                   make: Callable[[WorkerSetup], Executor] | None = None,
                   tally: CollectTally | None = None) -> int:
    """Collect into ``out`` as shards of ``shard_size`` samples, each written when complete.

    A re-run of the same plan skips the complete shards (an interrupted collection resumes);
    returns the number of shards written now.
    """
    from placing_bt.estimation.dataset import shard_dir
    from placing_bt.estimation.shards import prepare_shards, shard_ranges, write_shard

    tally = tally if tally is not None else CollectTally()
    total = len(plan.jobs())
    ranges = shard_ranges(total, shard_size)
    done = prepare_shards(out, plan=asdict(plan), shard_size=shard_size, count=total,
                          meta=meta)
    todo = [p for i, (lo, hi) in enumerate(ranges) if i not in done for p in range(lo, hi)]
    pending: dict[int, dict[int, dict[str, np.ndarray] | None]] = {}
    written = 0
    bar = tqdm(total=total, initial=total - len(todo), desc=f"collect ({executor})",
               unit="grasp", disable=not progress)
    try:
        for position, sample in _results(plan, todo, workers=workers, executor=executor,
                                         address=address, make=make, tally=tally, bar=bar):
            index = position // shard_size
            pending.setdefault(index, {})[position] = sample
            lo, hi = ranges[index]
            if len(pending[index]) == hi - lo:  # the shard is complete: to disk, out of memory
                got = pending.pop(index)
                lost = [a for a in tally.abandoned if lo <= a["position"] < hi]
                write_shard(shard_dir(out, index), _stack([got[p] for p in sorted(got)
                                                          if got[p] is not None]),
                            {**meta, "shard": index, "positions": [lo, hi], "lost": lost})
                written += 1
    finally:
        bar.close()
    return written


def add_subcommand(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("collect", help="collect a tactile training dataset in simulation")
    parser.add_argument("--objects", default="cylinder,cuboid", help="comma-separated names")
    parser.add_argument("--samples-per-object", type=inputs.count, default=800)
    parser.add_argument("--seed", type=inputs.seed, default=0)
    parser.add_argument("--angle-range", type=inputs.ranged(float, Range(0.0, 75.0, "deg")),
                        default=60.0, help="+- degrees")
    parser.add_argument("--offset-range", type=inputs.ranged(float, Range(0.0, 0.1, "m")),
                        default=0.04,
                        help="+- m along the approach axis (wide: unseen objects sit anywhere)")
    parser.add_argument("--size-scale", type=inputs.ranged(float, Range(1.0, 4.0, "factor")),
                        default=1.0, metavar="S",
                        help="vary each object's dimensions per sample by a log-uniform factor "
                             "in [1/S, S] (grasp width capped at the gripper's); 1: as "
                             "catalogued (default)")
    parser.add_argument("--mass-scale", type=inputs.ranged(float, Range(1.0, 4.0, "factor")),
                        default=1.0, metavar="S",
                        help="vary each object's mass per sample by a log-uniform factor in "
                             "[1/S, S]; 1: as catalogued (default)")
    parser.add_argument("--friction-scale",
                        type=inputs.ranged(float, Range(1.0, 2.0, "factor")), default=1.0,
                        metavar="S",
                        help="vary each object's friction per sample by a log-uniform factor "
                             "in [1/S, S]; 1: as catalogued (default)")
    parser.add_argument("--com-shift", type=inputs.ranged(float, Range(0.0, 0.05, "m")),
                        default=0.0, metavar="D",
                        help="move each object's centre of mass along its z by a uniform "
                             "shift in [-D, D] m per sample; 0: as catalogued (default)")
    parser.add_argument("--sensor", default=DEFAULT_SENSOR_PROFILE,
                        help=f"sensor-and-grasp profile: {', '.join(PROFILES)} "
                             f"(default {DEFAULT_SENSOR_PROFILE})")
    parser.add_argument("--physics", default=DEFAULT_PHYSICS,
                        help=f"physics settings: {', '.join(PHYSICS)} (default "
                             f"{DEFAULT_PHYSICS}; docs/SIMULATION.md)")
    parser.add_argument("--workers", type=inputs.ranged(int, WORKERS_RANGE), default=None,
                        help="parallel workers (default: 1 with the pool; all cores with a "
                             "local Ray; every CPU of the cluster with --address)")
    add_executor_options(parser)
    parser.add_argument("--shard-size", type=inputs.ranged(int, Range(1, 10**6, "samples")),
                        default=None, metavar="K",
                        help="write shards of K samples as they complete (DIR/shard-NNNNN/, "
                             "read as one dataset by train and score); a re-run resumes")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--out", type=Path, required=True)
    parser.set_defaults(func=_cmd_collect)


def _check_args(args: argparse.Namespace, objects: Sequence[str]) -> None:
    """Every option, before anything is collected or written (ValueError names the option)."""
    from placing_bt.estimation.dataset import META_FILE
    from sim_world.objects import load_catalogue

    catalogue = load_catalogue()
    if not objects:
        raise ValueError("--objects: give at least one object name")
    twice = sorted({name for name in objects if objects.count(name) > 1})
    if twice:
        # A name given twice would collect its samples twice with the same seeds: identical
        # samples on both sides of a train/test split.
        raise ValueError(f"--objects names {', '.join(repr(n) for n in twice)} more than once;"
                         " each object may be given once")
    for name in objects:
        try:
            spec = catalogue.get_object(name)
        except KeyError as error:
            raise ValueError(str(error.args[0])) from None
        if args.size_scale != 1.0 and spec.shape == "mesh":
            raise ValueError(f"--size-scale varies every shape but meshes; '{name}' is a "
                             "mesh")
    try:
        sensor_profile(args.sensor)
    except UnknownProfile as error:
        raise ValueError(str(error)) from None
    if physics_problem(args.physics) is not None:
        raise ValueError(f"--physics: {physics_problem(args.physics)}")
    if args.samples_per_object < 1:
        raise ValueError("--samples-per-object must be >= 1")
    if args.shard_size is not None and args.shard_size < 1:
        raise ValueError(f"--shard-size {args.shard_size}: need at least 1")
    if args.shard_size is None and (args.out / META_FILE).exists():
        raise ValueError(f"{args.out} already holds a dataset: use a new --out")
    check_executor_options(args)


def _dynamics_meta(plan: CollectionPlan) -> dict[str, float]:
    """The dynamics variation, recorded only when set (datasets without it read as none)."""
    meta = {"mass_scale": plan.mass_scale, "friction_scale": plan.friction_scale,
            "com_shift_m": plan.com_shift}
    return {key: value for key, value in meta.items() if value != DYNAMICS_DEFAULTS[key]}


DYNAMICS_DEFAULTS = {"mass_scale": 1.0, "friction_scale": 1.0, "com_shift_m": 0.0}


def _cmd_collect(args: argparse.Namespace) -> int:
    import sys

    from placing_bt.estimation.dataset import (
        META_FILE,
        SAMPLES_FILE,
        SHARDS_FILE,
        DatasetError,
        write_dataset,
    )

    objects = tuple(name.strip() for name in args.objects.split(",") if name.strip())
    try:
        inputs.check_output_folder("--out", args.out,
                                   writes=(META_FILE, SAMPLES_FILE, SHARDS_FILE,
                                           f"shard-00000/{SAMPLES_FILE}"))
        _check_args(args, objects)
    except (ValueError, ExecutorError) as error:
        print(f"placing-bt collect: {error}", file=sys.stderr)
        return 2
    plan = CollectionPlan(objects=objects, samples_per_object=args.samples_per_object,
                          seed=args.seed, angle_range=args.angle_range,
                          offset_range=args.offset_range, sensor=args.sensor,
                          size_scale=args.size_scale, mass_scale=args.mass_scale,
                          friction_scale=args.friction_scale, com_shift=args.com_shift,
                          physics=args.physics)
    meta = {"seed": args.seed, "created_by": "placing-bt collect (placing_bt.commands.collect) v1",
            "angle_range_deg": plan.angle_range, "offset_range_m": plan.offset_range,
            "posture_noise_rad": plan.posture_noise, "settle_s": plan.settle,
            "sensor": plan.sensor, "size_scale": plan.size_scale,
            **_dynamics_meta(plan),
            # Recorded only when not the default: a dataset without it is reference physics.
            **({"physics": plan.physics} if plan.physics != DEFAULT_PHYSICS else {})}
    tally = CollectTally()
    options = {"workers": args.workers, "progress": not args.quiet,
               "executor": args.executor, "address": args.address, "tally": tally}
    try:
        if args.shard_size is not None:
            written = collect_shards(plan, out=args.out, shard_size=args.shard_size,
                                     meta=meta, **options)
            print(f"wrote {written} shard(s) of {args.shard_size} to {args.out} "
                  f"({len(plan.jobs())} samples planned)")
        else:
            samples = collect(plan, **options)
            write_dataset(args.out, samples,
                          {**meta, **({"lost": tally.abandoned} if tally.abandoned else {})})
            print(f"wrote {len(samples['tactile'])} samples to {args.out}")
    except (DatasetError, ExecutorError) as error:
        print(f"placing-bt collect: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("placing-bt collect: interrupted"
              + (": run the same command to resume" if args.shard_size else ""),
              file=sys.stderr)
        return 130
    if tally.retried or tally.abandoned:
        print(f"{tally.retried} sample(s) retried after their worker died; "
              f"{len(tally.abandoned)} lost with their workers (listed as 'lost' in the "
              f"dataset.json)", file=sys.stderr)
    return 0
