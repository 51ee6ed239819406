"""``placing-bt bench campaign``: trials per minute on the pool vs on Ray, same cores, same run.

The same 8 real trials (cylinder and cuboid x oracle and PCA x 1 arm pose x 2 in-hand
angles, ``run_one`` through the tree file) run on the spawn pool and on Ray actors, both with
``--workers`` workers on this machine, alternating pool, Ray, pool, Ray, ... so that the
load of other processes on the machine weighs on both alike. Each executor is started
before its clock starts (start-up is reported on its own): the rate is trials / wall time of
the run. Also prints Ray's start-up (``ray.init`` + every actor through its setup), checks
that both executors gave the same rows, and turns the measured per-trial cost into a paper
estimate of a large campaign on a cluster (``--cluster-nodes`` x ``--cluster-cores``).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

from placing_bt.commands.evaluation import (
    WALL_COLUMNS,
    CampaignConfig,
    plan_cells,
    plan_trials,
    run_one,
    task_id,
    worker_setup,
)
from placing_bt.executors import Finished, Task

BENCH = CampaignConfig(tables=(1,), objects=("cylinder", "cuboid"), methods=("oracle", "pca"),
                       arm_poses=1, in_hand_deg=(-40.0, 15.0), seed=0)


def _timed_run(executor, tasks: list[Task]) -> tuple[float, list[dict[str, str]]]:
    started = time.perf_counter()
    rows = [e.value for e in executor.run(run_one, tasks) if isinstance(e, Finished)]
    return time.perf_counter() - started, rows


def _key(row: dict[str, str]) -> tuple[str, ...]:
    return tuple(v for k, v in row.items() if k not in WALL_COLUMNS)


def bench_campaign(*, workers: int = 2, rounds: int = 2, trials: int = 50_000,
                   nodes: int = 10, cores: int = 16) -> int:
    from placing_bt.executors.pool import PoolExecutor
    from placing_bt.executors.ray_executor import RayExecutor, import_ray

    import_ray()
    plan = plan_trials(BENCH, plan_cells(BENCH))
    tasks = [Task(id=task_id(key), payload=key) for key in plan]
    pool_s: list[float] = []
    ray_s: list[float] = []
    pool_start: list[float] = []
    rows_by: dict[str, set[tuple[str, ...]]] = {}
    in_worker: list[float] = []
    with tempfile.TemporaryDirectory() as folder:
        ray = RayExecutor(workers=workers, address=None,
                          setup=worker_setup(executor="ray", out=Path(folder), uses_torch=False))
        try:
            ray_startup = ray.start()
            for _ in range(rounds):
                pool = PoolExecutor(workers=workers, setup=worker_setup(
                    executor="pool", out=Path(folder), uses_torch=False))
                try:
                    pool_start.append(pool.start())
                    wall, rows = _timed_run(pool, tasks)
                finally:
                    pool.close()
                pool_s.append(wall)
                rows_by.setdefault("pool", set()).update(map(_key, rows))
                wall, rows = _timed_run(ray, tasks)
                ray_s.append(wall)
                rows_by.setdefault("ray", set()).update(map(_key, rows))
                in_worker += [float(r["wall_time_s"]) for r in rows]
        finally:
            ray.close()
    n = len(tasks)
    pool_rate = [60 * n / s for s in pool_s]
    ray_rate = [60 * n / s for s in ray_s]
    same = rows_by["pool"] == rows_by["ray"] and len(rows_by["ray"]) == n
    print(f"campaign bench: {n} trials per run, {workers} workers each, {rounds} rounds "
          f"alternating pool / Ray on this machine (shared with other processes)")
    print(f"  pool: {statistics.median(pool_rate):7.1f} trials/min (runs: "
          f"{', '.join(f'{r:.1f}' for r in pool_rate)}); start-up "
          f"{statistics.median(pool_start):.1f} s")
    print(f"  Ray : {statistics.median(ray_rate):7.1f} trials/min (runs: "
          f"{', '.join(f'{r:.1f}' for r in ray_rate)}); start-up {ray_startup:.1f} s "
          f"(ray.init + {workers} actors through their setup)")
    ratio = statistics.median(ray_rate) / statistics.median(pool_rate)
    print(f"  Ray / pool: {ratio:.2f}x (target >= 0.9x); same rows on both: {same}")
    per_trial_core_s = workers * statistics.median(ray_s) / n
    slots = nodes * cores
    estimate = ray_startup + trials * per_trial_core_s / slots
    print(f"  per-trial cost on Ray: {per_trial_core_s:.2f} core-s (mean in-worker trial wall "
          f"{statistics.fmean(in_worker):.2f} s)")
    print(f"  paper estimate, {trials} trials on {nodes} nodes x {cores} cores ({slots} actors): "
          f"{trials} x {per_trial_core_s:.2f} core-s / {slots} + {ray_startup:.0f} s start-up "
          f"= {estimate / 60:.1f} min (this machine's contended core-speed; no node losses)")
    return 0 if same else 1
