"""The Ray executor: long-lived actors, one per CPU, on a local Ray or a Ray cluster.

Without ``address`` it starts a private local Ray with ``workers`` CPUs (no dashboard, Ray's
own logging at ERROR, worker output kept in Ray's log files instead of the terminal); with
``address`` it joins a running cluster (``ray start --head`` / ``ray start --address=...``)
and, unless ``workers`` is given, uses one actor per CPU of the cluster. A Ray that is
already initialised in this process (a test session, a notebook) is used as it is and left
running.

Each actor runs the ``WorkerSetup`` once in its constructor and then keeps its imports, IK
models and loaded weights warm for every task it runs. The driver sends each idle actor one
task at a time and waits on all of them with ``ray.wait``, so results come back as they
finish.

Faults (at-most-once actor tasks, ``max_restarts=0``, ``max_task_retries=0``; the retrying
is done here, where it can be counted and bounded per task):

- an actor that dies mid-task (``RayActorError``: killed, out of memory, node lost) is
  replaced by a fresh actor and its task goes back to the front of the queue, to run on
  whichever actor is idle first (``Retried``);
- a task that killed ``max_attempts`` actors is ``Abandoned`` and the campaign goes on;
- an exception raised by the task function itself (``RayTaskError``) is raised again here
  as the original exception, as the pool does;
- actors that cannot even start (``ready`` fails) more than ``2 * workers + 2`` times stop
  the run with ``ExecutorError`` (a broken node installation is not a trial's fault).

``CrashPlan`` is a fault injector for tests of exactly this: the actor that is about to run
a named task ``os._exit``s instead, the first ``times`` times (markers in a folder that the
driver and the actors share).
"""

from __future__ import annotations

import logging
import os
import re
import socket
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from placing_bt.executors import (
    DEFAULT_MAX_ATTEMPTS,
    Event,
    ExecutorError,
    Finished,
    Retried,
    Task,
    WorkerSetup,
    worker_death,
)

RAY_EXTRA = "pip install -e '.[ray]' (ray==2.60.1)"
CRASH_EXIT_CODE = 70
STARTUP_NOTE_S = 60.0  # say why nothing happens when actors wait this long for a CPU


def import_ray() -> Any:
    """``ray``, or ExecutorError saying how to install it (it is an optional extra)."""
    try:
        import ray
    except ImportError:
        raise ExecutorError(f"--executor ray needs the optional dependency ray: "
                            f"{RAY_EXTRA}") from None
    return ray


def init_ray(*, address: str | None, num_cpus: int | None, attempts: int = 3) -> None:
    """``ray.init``, quiet: no dashboard, Ray's logging at ERROR, worker output kept in Ray's
    log files. A local start is tried ``attempts`` times: Ray gives a starting node a fixed
    30 s, which a machine under heavy load can miss."""
    ray = import_ray()
    options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                               "logging_level": logging.ERROR}
    for attempt in range(1, attempts + 1):
        try:
            if address is None:
                ray.init(num_cpus=num_cpus, **options)
            else:
                ray.init(address=address, **options)
            return
        except Exception:
            ray.shutdown()  # whatever half-started, before the next try
            if address is not None or attempt == attempts:
                raise


@dataclass(frozen=True)
class CrashPlan:
    """The actor about to run a task of ``task_ids`` dies, ``times`` times (None: always)."""

    task_ids: frozenset[str]
    marker_dir: str
    times: int | None = 1

    def strike(self, task_id: str) -> None:
        if task_id not in self.task_ids:
            return
        stem = re.sub(r"[^A-Za-z0-9_.-]", "_", task_id)
        folder = Path(self.marker_dir)
        if self.times is not None and len(list(folder.glob(f"{stem}.*"))) >= self.times:
            return
        (folder / f"{stem}.{os.getpid()}").touch()
        os._exit(CRASH_EXIT_CODE)  # no cleanup, no exception: what a kill -9 or the OOM killer does


class TaskWorker:
    """The actor's body (made a Ray actor class by ``_actor_class``)."""

    def __init__(self, setup: WorkerSetup, crash: CrashPlan | None) -> None:
        setup()
        self._crash = crash

    def ready(self) -> dict[str, Any]:
        return {"pid": os.getpid(), "host": socket.gethostname()}

    def run(self, function: Callable[[Any], Any], task: Task) -> Any:
        if self._crash is not None:
            self._crash.strike(task.id)
        return function(task.payload)


@dataclass
class _Slot:
    """One actor place: the handle of its current actor and that actor's pid once known."""

    actor: Any
    pid: int | None = None
    tasks_run: int = 0


@dataclass
class _Books:
    """What a run must not lose: queued tasks, deaths per task, the in-flight refs."""

    queue: deque[Task]
    deaths: dict[str, int] = field(default_factory=dict)
    running: dict[Any, tuple[_Slot, Task]] = field(default_factory=dict)
    starting: dict[Any, _Slot] = field(default_factory=dict)
    idle: list[_Slot] = field(default_factory=list)


class RayExecutor:
    """``workers`` actors with one CPU each; see the module docstring for the fault rules."""

    name = "ray"

    def __init__(self, *, workers: int | None, address: str | None, setup: WorkerSetup,
                 max_attempts: int = DEFAULT_MAX_ATTEMPTS, crash: CrashPlan | None = None
                 ) -> None:
        if address is None and workers is None:
            from placing_bt.executors import default_workers

            workers = default_workers()
        self._ray = import_ray()
        self.workers = workers or 0  # known after start() when joining a cluster
        self.address = address
        self._setup = setup
        self._max_attempts = max(1, max_attempts)
        self._crash = crash
        self._owns_ray = False
        self._slots: list[_Slot] = []
        self._actor_class: Any = None
        self._start_failures = 0
        self.startup_s: float | None = None

    # ------------------------------------------------------------------ start / stop
    def start(self) -> float:
        if self.startup_s is not None:
            return self.startup_s
        ray = self._ray
        started = time.perf_counter()
        if not ray.is_initialized():
            self._init_ray()
        if not self.workers:
            self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._actor_class = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(
            TaskWorker)
        books = _Books(queue=deque())
        for _ in range(self.workers):
            self._spawn(books)
        warned = False
        while books.starting:
            ready, _ = ray.wait(list(books.starting), num_returns=1, timeout=STARTUP_NOTE_S)
            if not ready and not warned:
                # Not an error: an autoscaling cluster may still be adding nodes.
                free = ray.available_resources().get("CPU", 0)
                print(f"placing-bt: still waiting for {len(books.starting)} of {self.workers} "
                      f"Ray workers after {STARTUP_NOTE_S:.0f} s (free CPUs in the cluster: "
                      f"{free:g}); each needs 1 CPU", file=sys.stderr)
                warned = True
            for ref in ready:
                self._on_started(books, ref)
        self.startup_s = time.perf_counter() - started
        return self.startup_s

    def _init_ray(self) -> None:
        try:
            init_ray(address=self.address, num_cpus=None if self.address else self.workers)
        except Exception as error:  # noqa: BLE001 - ray raises bare Exception on a slow start
            where = f"the Ray cluster at {self.address}" if self.address else "a local Ray"
            raise ExecutorError(f"--executor ray: cannot start or join {where}: "
                                f"{_first_line(error)}") from None
        self._owns_ray = True

    def _spawn(self, books: _Books, slot: _Slot | None = None) -> None:
        actor = self._actor_class.remote(self._setup, self._crash)
        if slot is None:
            slot = _Slot(actor=actor)
            self._slots.append(slot)
        else:
            slot.actor, slot.pid, slot.tasks_run = actor, None, 0
        books.starting[actor.ready.remote()] = slot

    def _on_started(self, books: _Books, ref: Any) -> None:
        slot = books.starting.pop(ref)
        try:
            slot.pid = self._ray.get(ref)["pid"]
        except self._ray.exceptions.RayError as error:
            self._start_failures += 1
            if self._start_failures > 2 * self.workers + 2:
                raise ExecutorError(f"--executor ray: workers keep failing to start "
                                    f"({self._start_failures} times); last: "
                                    f"{_first_line(error)}") from None
            self._spawn(books, slot)
            return
        books.idle.append(slot)

    def close(self) -> None:
        ray = self._ray
        for slot in self._slots:
            try:
                ray.kill(slot.actor, no_restart=True)
            except Exception:  # noqa: BLE001 - already gone is what we want
                pass
        self._slots = []
        if self._owns_ray and ray.is_initialized():
            ray.shutdown()
        self._owns_ray = False
        self.startup_s = None

    def __enter__(self) -> RayExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def describe(self) -> dict[str, Any]:
        return {"executor": self.name, "workers": self.workers,
                "address": self.address or "local", "ray": self._ray.__version__}

    def worker_pids(self) -> list[int]:
        """The pids of the live actors (tests kill one of them)."""
        return [slot.pid for slot in self._slots if slot.pid is not None]

    # ------------------------------------------------------------------ running
    def run(self, function: Callable[[Any], Any], tasks: Sequence[Task]) -> Iterator[Event]:
        if not tasks:
            return
        self.start()
        ray = self._ray
        books = _Books(queue=deque(tasks), idle=list(self._slots))
        try:
            while books.queue or books.running or books.starting:
                while books.idle and books.queue:
                    slot, task = books.idle.pop(), books.queue.popleft()
                    books.running[slot.actor.run.remote(function, task)] = (slot, task)
                waiting = [*books.running, *books.starting]
                ready, _ = ray.wait(waiting, num_returns=1)
                for ref in ready:
                    if ref in books.starting:
                        self._on_started(books, ref)
                    else:
                        yield from self._on_finished(books, ref, function)
        finally:
            for ref in books.running:  # interrupted: the running tasks are not results
                try:
                    ray.cancel(ref, force=False)
                except Exception:  # noqa: BLE001 - close() kills the actors anyway
                    pass

    def _on_finished(self, books: _Books, ref: Any, function: Callable[[Any], Any]
                     ) -> Iterator[Event]:
        ray = self._ray
        slot, task = books.running.pop(ref)
        try:
            value = ray.get(ref)
        except ray.exceptions.RayTaskError as error:
            raise error.cause if isinstance(error.cause, BaseException) else error from None
        except (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError,
                ray.exceptions.ObjectLostError) as error:
            reason = f"worker pid {slot.pid} died running it ({type(error).__name__})"
            try:
                ray.kill(slot.actor, no_restart=True)
            except Exception:  # noqa: BLE001 - it is dead already
                pass
            self._spawn(books, slot)
            event = worker_death(task, books.deaths, max_attempts=self._max_attempts,
                                 reason=reason)
            if isinstance(event, Retried):
                books.queue.appendleft(task)  # next idle actor: a live one, never the dead one
            yield event
            return
        slot.tasks_run += 1
        books.idle.append(slot)
        yield Finished(task=task, value=value)


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__
