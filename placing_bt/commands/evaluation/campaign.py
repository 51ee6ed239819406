"""Running (or resuming) a campaign into a results folder."""

from __future__ import annotations

import fcntl
import json
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from placing_bt.commands.evaluation.pool import execute_trials, worker_setup
from placing_bt.commands.evaluation.preflight import preflight
from placing_bt.commands.evaluation.protocol import (
    CampaignConfig,
    CampaignError,
    plan_cells,
    plan_trials,
)
from placing_bt.commands.evaluation.reports import git_revision, write_reports
from placing_bt.commands.evaluation.storage import (
    KEY_COLUMNS,
    check_manifest,
    order_rows,
    read_rows,
    write_rows,
)
from placing_bt.executors import Executor, WorkerSetup, default_workers
from placing_bt.executors.options import make_executor
from placing_bt.output_files import IsASymlink, open_lock, write_atomically

LOCK_FILE = "campaign.lock"
OUTPUT_NAMES: tuple[str, ...] = (
    "results.csv", "campaign.json", LOCK_FILE, "summary.json", "workers.log",
    *(f"{name}{number}.{kind}" for number in (1, 2)
      for name, kind in (("table", "md"), ("success_table", "png"),
                         ("angular_error_table", "png"), ("error_vs_in_hand_angle_table", "png"))))
"""The files ``evaluate`` writes into ``--out``: checked against the inputs before it runs."""


@dataclass
class Outcome:
    """What one invocation did."""

    total: int
    done: int
    ran: int
    complete: bool
    interrupted: bool
    wall_s: float
    retried: int = 0  # trials sent to another worker after theirs died
    abandoned: int = 0  # trials recorded as "worker lost" after DEFAULT_MAX_ATTEMPTS deaths


def run_campaign(config: CampaignConfig, *, out: Path, workers: int | None = None,
                 limit: int | None = None, progress: bool = True,
                 executor: str = "pool", address: str | None = None,
                 make: Callable[[WorkerSetup], Executor] | None = None) -> Outcome:
    """Run (or resume) the campaign into ``out``; the report files once it is complete.

    ``executor`` / ``address``: where the trials run (``placing_bt.executors``); ``make``
    builds the executor from the worker setup instead, and is not closed here (tests and the
    benchmark use it to share one Ray session or to inject worker crashes).
    """
    started = time.perf_counter()
    cells = plan_cells(config)
    plan = plan_trials(config, cells)
    weights = preflight(config, cells)
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock(out):
        return _run_locked(config, out=out, workers=workers, limit=limit, progress=progress,
                           started=started, cells=cells, plan=plan, weights=weights,
                           executor=executor, address=address, make=make)


@contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """One campaign per results folder: a second one into a folder in use is refused.

    An advisory ``flock`` on ``out/campaign.lock``: the kernel releases it when the holder
    exits, however it ends (a SIGKILL leaves no stale lock).
    """
    path = out / LOCK_FILE
    try:  # never through a symlink planted at the lock's name: its target would be truncated
        handle = os.fdopen(open_lock(path), "r+")
    except IsASymlink as error:
        raise CampaignError(f"--out {out}: {error}") from None
    try:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise CampaignError(f"--out {out}: a campaign is already running into this folder "
                                f"({holder}); wait for it or choose another --out") from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()}\n")
        handle.flush()
        yield
    finally:
        handle.close()


def _run_locked(config: CampaignConfig, *, out: Path, workers: int | None, limit: int | None,
                progress: bool, started: float, cells: list, plan: list,
                weights: dict, executor: str, address: str | None,
                make: Callable[[WorkerSetup], Executor] | None) -> Outcome:
    csv_path = out / "results.csv"
    manifest_path = out / "campaign.json"
    manifest = check_manifest(manifest_path, seed=config.seed, weights=weights,
                              sensor=config.sensor, physics=config.physics)
    rows = order_rows(read_rows(csv_path), plan)
    write_rows(csv_path, rows)  # canonical, and any torn last line gone before appending
    write_atomically(manifest_path, json.dumps(manifest, indent=2) + "\n")
    done = {tuple(r[c] for c in KEY_COLUMNS) for r in rows}
    todo = [key for key in plan if key.row_key not in done]
    if limit is not None:
        todo = todo[:max(0, limit)]
    outcome = Outcome(total=len(plan), done=len(rows), ran=0, complete=False,
                      interrupted=False, wall_s=0.0)
    setup = worker_setup(executor=executor, out=out, uses_torch=bool(weights))
    if make is None:
        # Never more pool processes than trials; a cluster brings its own size.
        size = workers or (None if address else default_workers())
        pool = make_executor(executor, workers=min(size, max(1, len(todo))) if size else None,
                             address=address, setup=setup)
    else:
        pool = make(setup)
    described: dict[str, Any] = {}
    try:
        if todo:
            pool.start()
            described = pool.describe()
            for row in execute_trials(todo, pool=pool, out=out, progress=progress,
                                initial=len(rows), total=len(plan), outcome=outcome):
                rows.append(row)
                outcome.ran += 1
    except KeyboardInterrupt:
        outcome.interrupted = True
    finally:
        if make is None:
            pool.close()
        rows = order_rows(rows, plan)
        write_rows(csv_path, rows)
    outcome.done = len(rows)
    outcome.complete = len(rows) == len(plan)
    outcome.wall_s = time.perf_counter() - started
    if outcome.ran:
        # The campaign's time is the sum over the invocations that ran its trials.
        manifest.setdefault("invocations", []).append(
            {"trials": outcome.ran, "wall_s": round(outcome.wall_s, 1),
             "workers": described.get("workers", workers), **described,
             "retried": outcome.retried, "worker_lost": outcome.abandoned,
             "interrupted": outcome.interrupted, "git": git_revision()})
        write_atomically(manifest_path, json.dumps(manifest, indent=2) + "\n")
    if outcome.complete:
        write_reports(out=out, config=config, cells=cells, rows=rows, weights=weights,
                      invocations=manifest.get("invocations", []))
    return outcome
