"""Executors: where a campaign's independent tasks (trials, grasps) run.

One interface for ``placing-bt evaluate`` and ``placing-bt collect``: an executor is started
once, runs a picklable top-level function over ``Task`` items and yields an ``Event`` per
task as it finishes (in completion order, not submission order; callers that need an order
restore it from the task ids). Two implementations:

- ``pool.PoolExecutor``: a local ``multiprocessing`` spawn pool (the default);
- ``ray_executor.RayExecutor``: long-lived Ray actors on a local Ray or a cluster
  (``--executor ray [--address ADDR]``; ``ray`` is the optional extra ``placing-bt[ray]``
  and is imported only then).

``options`` chooses one by ``--executor`` (``make_executor``) and checks the options.

Rules every executor keeps:

- a task's value is what the function returned; an exception the function raised is raised
  again in the caller (bad input stays bad input, whatever the executor);
- a worker process that dies mid-task (killed, out of memory) is replaced and the task runs
  again on a live worker (``Retried``); after ``max_attempts`` deaths on one task it is given
  up (``Abandoned``) and the other tasks go on. No task yields more than one ``Finished`` or
  ``Abandoned``, so nothing is lost or counted twice;
- ``setup`` runs once in every worker process before its first task (imports, thread
  counts, quiet C libraries): what it loads stays warm for every later task.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from py_trees_btcpp.ports import Range

EXECUTORS: tuple[str, ...] = ("pool", "ray")
DEFAULT_MAX_ATTEMPTS = 3  # a task that kills this many workers is given up
# --workers: a pool of processes or a Ray cluster's actors. 64 is the documented bound
# (docs/INPUTS.md): a thousand worker processes on a small machine only thrash it.
WORKERS_RANGE = Range(1, 64, "workers")


class ExecutorError(ValueError):
    """The executor cannot start or go on (missing ray, unreachable cluster, bad options)."""


@dataclass(frozen=True)
class Task:
    """One unit of work: ``id`` names it in events and logs, ``payload`` is the argument."""

    id: str
    payload: Any


@dataclass(frozen=True)
class WorkerSetup:
    """``function(**kwargs)``, run once per worker process; both must be picklable."""

    function: Callable[..., None] | None = None
    kwargs: Mapping[str, Any] = field(default_factory=dict)

    def __call__(self) -> None:
        if self.function is not None:
            self.function(**self.kwargs)


@dataclass(frozen=True)
class Finished:
    """The task ran to its end on some worker; ``value`` is what the function returned."""

    task: Task
    value: Any


@dataclass(frozen=True)
class Retried:
    """The worker running the task died; the task is queued again (``attempt`` deaths so far)."""

    task: Task
    attempt: int
    reason: str


@dataclass(frozen=True)
class Abandoned:
    """The task killed ``attempts`` workers; it will not run again in this invocation."""

    task: Task
    attempts: int
    reason: str


Event = Finished | Retried | Abandoned


def worker_death(task: Task, deaths: dict[str, int], *, max_attempts: int,
                 reason: str) -> Retried | Abandoned:
    """Count one more worker death on ``task`` in ``deaths``: ``Retried`` (the caller queues
    it again) until it has killed ``max_attempts`` workers, then ``Abandoned``."""
    deaths[task.id] = deaths.get(task.id, 0) + 1
    if deaths[task.id] >= max_attempts:
        return Abandoned(task=task, attempts=deaths[task.id], reason=reason)
    return Retried(task=task, attempt=deaths[task.id], reason=reason)


class Executor(Protocol):
    """Start once, ``run`` any number of times, ``close`` once (also as a context manager)."""

    name: str
    workers: int

    def start(self) -> float:
        """Start the workers and wait until each has run its setup; the seconds it took."""
        ...

    def run(self, function: Callable[[Any], Any], tasks: Sequence[Task]) -> Iterator[Event]:
        """``function(task.payload)`` for every task, an event per task as each finishes."""
        ...

    def describe(self) -> dict[str, Any]:
        """What a result file should record about where the tasks ran."""
        ...

    def close(self) -> None:
        ...


def default_workers() -> int:
    """The cores this process may use (its CPU affinity), at least 1."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1
