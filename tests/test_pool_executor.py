"""The local pool executor keeps every executor's rules: values and errors come back, a worker
that dies mid-task is replaced and the task runs again, a task that keeps killing workers is
given up while the others go on. Deaths are real: the task's process ``os._exit``s."""

from __future__ import annotations

import functools
import os
import time
from pathlib import Path

import pytest

from placing_bt.executors import Abandoned, ExecutorError, Finished, Retried, Task, WorkerSetup
from placing_bt.executors.pool import PoolExecutor


def square(value: int) -> tuple[int, int]:
    return value * value, os.getpid()


def refuse(value: int) -> int:
    raise ValueError(f"bad input {value}")


def die_once(payload: tuple[str, int]) -> int:
    """Kills its worker the first time it runs (a marker file remembers), then answers."""
    marker, value = payload
    if not Path(marker).exists():
        Path(marker).touch()
        os._exit(9)  # what the OOM killer or kill -9 leaves: no answer, no clean-up
    return value


def die_always(value: int) -> int:
    os._exit(9)


def fail_setup() -> None:
    raise RuntimeError("no such library")


def events(executor: PoolExecutor, function, payloads) -> list:
    tasks = [Task(id=str(i), payload=p) for i, p in enumerate(payloads)]
    return list(executor.run(function, tasks))


def test_every_task_finishes_once_with_its_value_on_warm_workers() -> None:
    with PoolExecutor(workers=2, setup=WorkerSetup()) as pool:
        done = events(pool, square, range(6))
        again = events(pool, square, range(2))
    assert all(isinstance(e, Finished) for e in done)
    assert sorted(int(e.task.id) for e in done) == list(range(6))
    assert all(e.value[0] == int(e.task.id) ** 2 for e in done)
    pids = {e.value[1] for e in done + again}
    assert len(pids) <= 2, "the same two processes take every task (imports stay warm)"


def test_an_error_in_a_task_is_raised_in_the_caller() -> None:
    with PoolExecutor(workers=1, setup=WorkerSetup()) as pool, \
            pytest.raises(ValueError, match="bad input 3"):
        events(pool, refuse, [3])


def test_a_worker_killed_mid_task_is_replaced_and_the_task_runs_again(tmp_path: Path) -> None:
    payloads = [(str(tmp_path / f"m{i}"), i) for i in range(4)]
    with PoolExecutor(workers=2, setup=WorkerSetup()) as pool:
        seen = events(pool, die_once, payloads)
        assert len(pool._pool) == 2 and all(w.process.is_alive() for w in pool._pool)
    retried = [e for e in seen if isinstance(e, Retried)]
    finished = [e for e in seen if isinstance(e, Finished)]
    assert sorted(e.task.id for e in retried) == ["0", "1", "2", "3"]
    assert all(e.attempt == 1 and "died running it" in e.reason for e in retried)
    assert sorted((e.task.id, e.value) for e in finished) == [(str(i), i) for i in range(4)]


def test_a_task_that_kills_every_worker_is_given_up_and_the_others_go_on() -> None:
    with PoolExecutor(workers=2, setup=WorkerSetup(), max_attempts=2) as pool:
        tasks = [Task(id="bad", payload=0), Task(id="a", payload=2), Task(id="b", payload=3)]
        seen = list(pool.run(die_always, tasks[:1])) + list(pool.run(square, tasks[1:]))
    kinds = [(type(e).__name__, e.task.id) for e in seen]
    assert kinds[:2] == [("Retried", "bad"), ("Abandoned", "bad")]
    assert isinstance(seen[1], Abandoned) and seen[1].attempts == 2
    assert sorted(k for k in kinds[2:]) == [("Finished", "a"), ("Finished", "b")]


def test_a_setup_that_fails_is_an_executor_error_not_a_hang() -> None:
    import multiprocessing

    pool = PoolExecutor(workers=2, setup=WorkerSetup(function=fail_setup))
    started = time.perf_counter()
    with pytest.raises(ExecutorError, match="died during its setup"):
        pool.start()
    pool.close()
    assert time.perf_counter() - started < 60
    assert multiprocessing.active_children() == [], "no worker is left behind"


def crash_on_pca_once(marker: str, function, payload):
    """The campaign's trial function, but the first PCA trial kills its worker."""
    if getattr(payload, "method", None) == "pca" and not Path(marker).exists():
        Path(marker).touch()
        os._exit(9)
    return function(payload)


class CrashingPool(PoolExecutor):
    def __init__(self, marker: Path, **kwargs) -> None:
        super().__init__(**kwargs)
        self.marker = str(marker)

    def run(self, function, tasks):
        return super().run(functools.partial(crash_on_pca_once, self.marker, function), tasks)


def test_a_campaign_on_the_pool_survives_a_killed_worker(tmp_path: Path) -> None:
    from placing_bt.commands.evaluation import CampaignConfig, read_rows, run_campaign

    config = CampaignConfig(tables=(1,), objects=("cylinder",), methods=("oracle", "pca"),
                            arm_poses=1, in_hand_deg=(-40.0, 15.0), seed=5)
    made: list[PoolExecutor] = []

    def make(setup: WorkerSetup) -> PoolExecutor:
        made.append(CrashingPool(tmp_path / "crashed", workers=2, setup=setup))
        return made[-1]

    try:
        outcome = run_campaign(config, out=tmp_path / "out", progress=False, make=make)
    finally:
        for pool in made:
            pool.close()
    assert (tmp_path / "crashed").exists(), "a worker really died"
    assert (outcome.complete, outcome.ran, outcome.retried, outcome.abandoned) == \
        (True, 4, 1, 0)
    rows = read_rows(tmp_path / "out" / "results.csv")
    keys = [(r["method"], r["in_hand_deg"]) for r in rows]
    assert len(keys) == len(set(keys)) == 4, "nothing lost, nothing counted twice"
