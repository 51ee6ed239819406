"""Running trials: one trial through the real tree file, on any executor (placing_bt.executors).

``run_one`` is the task every executor runs; ``worker_setup`` what each worker process runs
once before its first trial; ``execute_trials`` streams the rows of finished trials to results.csv
as the executor reports them, whichever executor it is (the local spawn pool or Ray actors).
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Protocol

from placing_bt.commands.evaluation.protocol import TREE, TrialKey, format_deg
from placing_bt.commands.evaluation.storage import COLUMNS, Row, RowAppender
from placing_bt.executors import (
    Abandoned,
    Executor,
    Retried,
    Task,
    WorkerSetup,
    default_workers,  # noqa: F401 - re-exported: the campaign's default size
)


def _init_worker(log_path: str | None, uses_torch: bool) -> None:
    """Runs once per worker process: imports, single-threaded torch, quiet C libraries.

    ``log_path`` None (a Ray actor, maybe on another machine): Ray keeps the worker's output
    in its own log files, away from the driver's terminal.
    """
    # Ctrl-C goes to the whole process group, and so does the SIGHUP of a closed terminal;
    # only the parent handles them (it ends its workers). A worker that saw Ctrl-C would let
    # the Runner turn the trial into an INTERRUPTED result.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    if log_path is not None:
        # PyBullet prints on every connect straight to fd 1/2; keep it out of the progress bar.
        # never through a link (checked before the campaign; this is defence in depth)
        log = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND | os.O_NOFOLLOW, 0o644)
        os.dup2(log, 1)
        os.dup2(log, 2)
        os.close(log)
    import placing_bt.commands.trial  # noqa: F401 - import once per worker, reused by every trial
    import sim_world.world  # noqa: F401

    if uses_torch:
        import torch

        # Two workers on two cores: intra-op threads would only fight each other, and one
        # thread keeps the float results independent of the machine's core count.
        torch.set_num_threads(1)


def worker_setup(*, executor: str, out: Path, uses_torch: bool) -> WorkerSetup:
    """The per-process setup of a campaign worker for ``executor`` ("pool" or "ray")."""
    log = str(out / "workers.log") if executor == "pool" else None
    return WorkerSetup(function=_init_worker, kwargs={"log_path": log, "uses_torch": uses_torch})


def task_id(key: TrialKey) -> str:
    """How events and crash plans name a trial: its results.csv key joined by "/"."""
    return "/".join(key.row_key)


def abandoned_row(key: TrialKey, *, attempts: int, reason: str) -> Row:
    """The row of a trial that killed every worker it ran on: a failure that says so."""
    why = f"worker lost: the trial killed {attempts} workers ({reason}); not retried again"
    return dict(zip(COLUMNS, (*key.row_key, "False", "", why, "0.0", "0.000", key.sensor),
                    strict=True))


def run_one(key: TrialKey) -> Row | None:
    """Run one trial through the real tree file; its CSV row (None if it was interrupted)."""
    from placing_bt.commands.trial import TrialSpec, run_trial

    ports = {"object": key.object, "method": key.method, "arm_pose": str(key.arm_pose),
             "in_hand_deg": format_deg(key.in_hand_deg), "seed": str(key.seed),
             "sensor": key.sensor, "physics": key.physics}
    started = time.perf_counter()
    result = run_trial(TrialSpec(tree=TREE, ports=ports, seed=key.seed)).result
    wall = time.perf_counter() - started  # tree load + world build + run
    if result.status == "INTERRUPTED":
        return None
    error = result.angular_error_rad
    reason = (result.failure_reason or "").replace("\r", " ").replace("\n", " ")
    return dict(zip(COLUMNS, (*key.row_key, str(bool(result.success)),
                              "" if error is None else repr(float(error)),
                              "" if result.success else reason,
                              repr(float(result.sim_time_s)), f"{wall:.3f}",
                              str(result.sensor)), strict=True))


class Counts(Protocol):
    """Retried and abandoned trials of one invocation (the campaign's Outcome has them)."""

    retried: int
    abandoned: int


def execute_trials(todo: Sequence[TrialKey], *, pool: Executor, out: Path, progress: bool,
             initial: int, total: int, outcome: Counts) -> Iterator[Row]:
    """Run ``todo`` on ``pool``, appending each finished row to results.csv as it arrives."""
    from tqdm import tqdm

    appender = RowAppender(out / "results.csv")
    bar = tqdm(total=total, initial=initial, unit="trial", disable=not progress,
               dynamic_ncols=True, desc=f"evaluate ({pool.name})", smoothing=0.05)
    keys = {task_id(key): key for key in todo}
    placed = failed = 0
    try:
        for event in pool.run(run_one, [Task(id=i, payload=k) for i, k in keys.items()]):
            if isinstance(event, Retried):
                outcome.retried += 1
                row = None
            elif isinstance(event, Abandoned):
                outcome.abandoned += 1
                row = abandoned_row(keys[event.task.id], attempts=event.attempts,
                                    reason=event.reason)
            else:
                row = event.value
            if row is not None:  # None: interrupted in the worker, not a result; runs again
                appender.append(row)
                placed += row["success"] == "True"
                failed += row["success"] != "True"
                bar.update(1)
            bar.set_postfix_str(f"placed {placed}, failed {failed}, retried {outcome.retried}"
                                + (f", worker lost {outcome.abandoned}"
                                   if outcome.abandoned else ""))
            if row is not None:
                yield row
    finally:
        bar.close()
        appender.close()
