"""The local executor: spawned worker processes on this machine, one task at a time each.

spawn, not fork: the parent may hold torch and PyBullet state that a fork would duplicate.
Every process runs the ``WorkerSetup`` once and then keeps its imports, caches and loaded
models for every task it takes. Each worker has its own pipe and gets its next task only when
it sent back the last one, so the slowest trial never holds others behind it, and the parent
always knows which task a worker is running.

A worker that dies mid-task (killed, out of memory: its process ends without an answer) is
replaced by a fresh process and the task runs again (``Retried``); a task that killed
``max_attempts`` workers is given up (``Abandoned``) and the others go on. These are the rules
of every executor (``placing_bt.executors``); ``multiprocessing.Pool``, used before, waited
forever for a dead worker's result.
"""

from __future__ import annotations

import os
import pickle
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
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

READY = "ready"


def _serve(connection: Connection, setup: WorkerSetup) -> None:
    """A worker's life: set up, say so, then answer one task at a time until told to stop."""
    setup()
    connection.send((READY, os.getpid()))
    while True:
        job = connection.recv()
        if job is None:
            return
        function, payload = job
        try:
            connection.send(("ok", function(payload)))
        except BaseException as error:  # noqa: BLE001 - the caller raises it again
            connection.send(("error", _picklable(error)))


def _picklable(error: BaseException) -> BaseException:
    """``error`` if it survives pickling (it is raised again in the parent), else its text."""
    try:
        pickle.dumps(error)
    except Exception:  # noqa: BLE001 - any pickling failure
        return RuntimeError(f"{type(error).__name__}: {error}")
    return error


def _pid_after(delay: float) -> int:
    time.sleep(delay)
    return os.getpid()


@dataclass
class _Worker:
    process: Any  # multiprocessing.Process (spawn context)
    connection: Connection
    task: Task | None = None  # what it runs now


class PoolExecutor:
    """``workers`` spawned processes on this machine."""

    name = "pool"

    def __init__(self, *, workers: int, setup: WorkerSetup,
                 max_attempts: int = DEFAULT_MAX_ATTEMPTS) -> None:
        self.workers = workers
        self._setup = setup
        self._max_attempts = max(1, max_attempts)
        self._pool: list[_Worker] = []

    def start(self) -> float:
        started = time.perf_counter()
        # Launch every missing worker first, then wait for each: their setups run in parallel.
        launched = [self._launch() for _ in range(self.workers - len(self._pool))]
        try:
            for worker in launched:
                self._pool.append(self._ready(worker))
        except ExecutorError:
            for worker in launched:
                if worker not in self._pool:
                    worker.process.kill()
                    worker.process.join()
                    worker.connection.close()
            raise
        return time.perf_counter() - started

    def _launch(self) -> _Worker:
        import multiprocessing

        context = multiprocessing.get_context("spawn")
        parent, child = context.Pipe()
        process = context.Process(target=_serve, args=(child, self._setup), daemon=True)
        process.start()
        child.close()
        return _Worker(process=process, connection=parent)

    def _ready(self, worker: _Worker) -> _Worker:
        """``worker`` once its setup ran (it answers READY); ExecutorError if it died."""
        try:
            kind, _ = worker.connection.recv()
        except EOFError:
            worker.process.join()
            raise ExecutorError(f"a pool worker died during its setup (exit code "
                                f"{worker.process.exitcode}); see its output above") from None
        assert kind == READY
        return worker

    def run(self, function: Callable[[Any], Any], tasks: Sequence[Task]) -> Iterator[Event]:
        if not tasks:
            return
        self.start()
        waiting = deque(tasks)
        deaths: dict[str, int] = {}
        while waiting or any(worker.task is not None for worker in self._pool):
            for worker in self._pool:
                if worker.task is None and waiting:
                    worker.task = waiting.popleft()
                    worker.connection.send((function, worker.task.payload))
            busy = [worker for worker in self._pool if worker.task is not None]
            wait([w.connection for w in busy] + [w.process.sentinel for w in busy])
            for worker in busy:
                event = self._collect(worker, deaths)
                if isinstance(event, Retried):
                    waiting.appendleft(event.task)  # next, on the fresh worker
                if event is not None:
                    yield event

    def _collect(self, worker: _Worker, deaths: dict[str, int]) -> Event | None:
        """The worker's answer if it has one, its death if it died, else None (still busy).
        An answer sent just before dying still counts: the pipe is read first."""
        task = worker.task
        assert task is not None
        if worker.connection.poll():
            try:
                kind, value = worker.connection.recv()
            except EOFError:
                pass  # the pipe closed mid-answer: a death
            else:
                worker.task = None
                if kind == "error":
                    raise value
                return Finished(task=task, value=value)
        if worker.process.is_alive():
            return None
        worker.process.join()
        reason = (f"worker pid {worker.process.pid} died running it (exit code "
                  f"{worker.process.exitcode})")
        self._replace(worker)
        return worker_death(task, deaths, max_attempts=self._max_attempts, reason=reason)

    def _replace(self, worker: _Worker) -> None:
        worker.connection.close()
        fresh = self._ready(self._launch())
        worker.process, worker.connection, worker.task = fresh.process, fresh.connection, None

    def describe(self) -> dict[str, Any]:
        return {"executor": self.name, "workers": self.workers}

    def close(self) -> None:
        """Idle workers are told to stop; a busy one (an interrupted campaign) is ended now:
        its task never reported, so a resume runs it again."""
        for worker in self._pool:
            if worker.task is None:
                try:
                    worker.connection.send(None)
                except OSError:  # already gone
                    pass
            else:
                worker.process.terminate()
        for worker in self._pool:
            worker.process.join(timeout=5)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
            worker.connection.close()
        self._pool = []

    def __enter__(self) -> PoolExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
