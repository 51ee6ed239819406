"""SIGINT, SIGTERM and SIGHUP as one orderly interrupt: a ``KeyboardInterrupt`` where it is safe.

``install()`` (the commands call it) turns the three signals into ``KeyboardInterrupt``, which
the runner and ``run_trial`` turn into an INTERRUPTED result with complete files. Inside
``deferred()`` (while the world or a recording is being created, while results are written) a
signal is only noted and raised when the block ends, so that no file is left half-written.

The first interrupt stops the whole command: a command that runs many units (the plans of
``inject --coverage``, the episodes of ``bench``) asks ``interrupted()`` before it starts the
next one and starts none once it is true. Further signals are noted, not raised: what is left
after the first one is writing the files, which a second signal must not cut in half.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType


class _State:
    installed = False
    depth = 0  # nesting of deferred() blocks
    pending: int | None = None  # a signal that arrived while deferred
    raised = False  # one KeyboardInterrupt was raised: later signals are only noted


def _handler(signum: int, frame: FrameType | None) -> None:
    if _State.depth > 0 or _State.raised:
        _State.pending = _State.pending or signum
        return
    _State.raised = True
    raise KeyboardInterrupt(signal.Signals(signum).name)


SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""What a user or a service manager sends to stop a command; SIGHUP (the terminal closed) is
treated like SIGTERM."""

EXIT_INTERRUPTED = 130  # 128 + SIGINT: a command of many units stopped by an interrupt


def install() -> None:
    """SIGINT, SIGTERM and SIGHUP -> KeyboardInterrupt (main thread only; idempotent: a
    signal already noted stays pending)."""
    if _State.installed or threading.current_thread() is not threading.main_thread():
        return
    for signum in SIGNALS:
        signal.signal(signum, _handler)
    _State.installed = True


def hold() -> None:
    """Start holding signals, until ``release()`` (across functions, unlike ``deferred``)."""
    _State.depth += 1


def release() -> None:
    """End a ``hold()``; raise the interrupt that arrived meanwhile, if any."""
    _State.depth = max(0, _State.depth - 1)
    if _State.depth == 0 and _State.pending is not None and not _State.raised:
        signum, _State.pending = _State.pending, None
        _State.raised = True
        raise KeyboardInterrupt(signal.Signals(signum).name)


def hold_from_start_up(script: str) -> None:
    """For the ``placing-bt`` script only: install and hold from its first import on, so
    that a signal during the (seconds long) imports still ends the run in order."""
    # A spawned worker re-imports the script with the parent's argv: it must stay killable
    # by the pool (SIGTERM), so only the command's own process holds.
    worker = "--multiprocessing-fork" in getattr(sys, "orig_argv", ())
    if os.path.basename(script) == "placing-bt" and not worker:
        install()
        hold()


def uninstall() -> None:
    if _State.installed and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
    _State.installed, _State.raised, _State.pending, _State.depth = False, False, None, 0


@contextmanager
def deferred() -> Iterator[None]:
    """Hold signals for the block; an interrupt that arrived in it is raised at its end."""
    hold()
    try:
        yield
    finally:
        release()


def holding() -> bool:
    return _State.depth > 0


def interrupted() -> bool:
    """Whether an interrupt was raised (or is pending) since ``install()``: once it is true,
    a command starts no further unit of work."""
    return _State.raised or _State.pending is not None
