"""``--executor pool|ray`` and ``--address``: the options, their checks, the executor they name.

Shared by ``placing-bt evaluate`` and ``placing-bt collect``. The executors' common contract
(tasks, events, ``Executor``) is the package's (``placing_bt.executors``); the Ray executor is
imported only when asked for.
"""

from __future__ import annotations

from typing import Any

from placing_bt.executors import (
    DEFAULT_MAX_ATTEMPTS,
    EXECUTORS,
    Executor,
    ExecutorError,
    WorkerSetup,
    default_workers,
)


def make_executor(kind: str, *, workers: int | None, address: str | None,
                  setup: WorkerSetup, max_attempts: int = DEFAULT_MAX_ATTEMPTS) -> Executor:
    """The executor named by ``--executor`` (checked here: bad options raise ExecutorError)."""
    if kind not in EXECUTORS:
        raise ExecutorError(f"--executor {kind!r}: known executors are {', '.join(EXECUTORS)}")
    if workers is not None and workers < 1:
        raise ExecutorError(f"--workers {workers}: need at least 1")
    if kind == "pool":
        if address is not None:
            raise ExecutorError("--address joins a Ray cluster: it needs --executor ray")
        from placing_bt.executors.pool import PoolExecutor

        return PoolExecutor(workers=workers or default_workers(), setup=setup,
                            max_attempts=max_attempts)
    from placing_bt.executors.ray_executor import RayExecutor

    return RayExecutor(workers=workers, address=address, setup=setup,
                       max_attempts=max_attempts)


def add_executor_options(parser: Any) -> None:
    """``--executor pool|ray`` and ``--address``, shared by evaluate and collect."""
    parser.add_argument("--executor", choices=EXECUTORS, default="pool",
                        help="pool: local processes (default); ray: Ray actors, a local Ray "
                             "with --workers CPUs or the cluster at --address (needs the "
                             "optional extra: pip install -e '.[ray]')")
    parser.add_argument("--address", default=None, metavar="ADDR",
                        help="join the Ray cluster at ADDR (e.g. 10.0.0.1:6379 or auto) "
                             "instead of starting a local Ray; needs --executor ray")


def check_executor_options(args: Any) -> None:
    """``--workers``, ``--address`` and ``--executor`` together, and ray installed if asked
    for: before anything is written (ExecutorError names the option)."""
    if args.address is not None and args.executor != "ray":
        raise ExecutorError("--address joins a Ray cluster: it needs --executor ray")
    if args.workers is not None and args.workers < 1:
        raise ExecutorError(f"--workers {args.workers}: need at least 1")
    cores = default_workers()
    if args.workers is not None and args.address is None and args.workers > cores:
        import sys

        print(f"placing-bt: warning: --workers {args.workers} is more than the {cores} cores "
              "this process may use; the workers will share them and run no faster",
              file=sys.stderr)
    if args.executor == "ray":
        from placing_bt.executors.ray_executor import import_ray

        import_ray()
