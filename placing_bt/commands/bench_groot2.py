"""``placing-bt bench episode``'s Groot2 runs: what ``--groot`` (watched by a client polling at
20 Hz, as Groot2 does) and ``--btlog`` add to a run.

Two figures, because on a loaded machine the wall time of whole episodes is noisier than
either cost: the paired ratio (each variant's wall time over the plain run of the same
repetition, the variants interleaved), and the direct cost, which that noise does not swamp:
the CPU time spent inside the monitor's calls from the tick thread (``HookClock``: the pre-tick
hook while it is on, the visitor, the after-tick sweep; the server's and the log's listeners
run inside them), plus the CPU time of every other thread beyond the plain run's (the
server's thread, the polling client's, ZeroMQ's I/O threads; the first two also measured
alone with ``time.thread_time`` inside each), as a share of the episode's CPU time in the
tick thread, which on an idle machine is its wall time.
"""

from __future__ import annotations

import json
import socket
import statistics
import struct
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

POLL_HZ = 20.0
VARIANTS = ("plain", "groot", "btlog")
TARGETS = {"groot": 0.05, "btlog": 0.02}  # the share of the episode's wall time allowed
LABELS = {"groot": "--groot (a client polling at 20 Hz)", "btlog": "--btlog"}


def free_port() -> int:
    """A port p with p and p + 1 free."""
    while True:
        with socket.socket() as first:
            first.bind(("127.0.0.1", 0))
            port = first.getsockname()[1]
            with socket.socket() as second:
                try:
                    second.bind(("127.0.0.1", port + 1))
                except OSError:
                    continue
        return port


class HookClock:
    """A meter for ``StatusMonitor.metered``: sums the wall time of every wrapped call.

    ``perf_counter_ns`` costs tens of nanoseconds, where the thread's CPU clock is a system
    call that would weigh more than many a hook; and as the tick thread is preempted as often
    inside the hooks as outside them, their share of its wall time is their share of its work.
    The clock's own cost is counted in: an upper bound."""

    def __init__(self) -> None:
        self.ns = 0
        self.calls = 0

    def __call__(self, function: Callable[..., Any]) -> Callable[..., Any]:
        clock = time.perf_counter_ns

        def timed(*args: Any) -> Any:
            started = clock()
            try:
                return function(*args)
            finally:
                self.ns += clock() - started
                self.calls += 1

        return timed


class Poller:
    """A Groot2-like client in a thread of its own: STATUS at ``POLL_HZ`` (and the blackboard
    once a second), over a real ZeroMQ REQ socket."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.replies = 0
        self.thread_cpu_s = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True, name="groot2-client")

    def __enter__(self) -> Poller:
        self._thread.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def _loop(self) -> None:
        import zmq

        started = time.thread_time()
        context = zmq.Context()
        client = self._connect(context)
        count = 0
        while not self._stop.is_set():
            count += 1
            kind = b"B" if count % int(POLL_HZ) == 0 else b"S"
            parts = [struct.pack("<BcI", 2, kind, count)] + ([b"Main"] if kind == b"B" else [])
            try:
                client.send_multipart(parts)
                client.recv_multipart()
                self.replies += 1
            except zmq.Again:  # not serving yet: a REQ socket must be made anew
                client.close()
                client = self._connect(context)
            self._stop.wait(1.0 / POLL_HZ)
        client.close()
        context.term()
        self.thread_cpu_s = time.thread_time() - started

    def _connect(self, context: Any) -> Any:
        import zmq

        client = context.socket(zmq.REQ)
        client.setsockopt(zmq.LINGER, 0)
        client.setsockopt(zmq.RCVTIMEO, 200)
        client.connect(f"tcp://127.0.0.1:{self.port}")
        return client


def watched_trial(spec: Any, *, folder: Path, variant: str) -> dict[str, Any]:
    """Run ``spec`` as ``placing-bt run [--groot | --btlog run.btlog]`` would (``variant``:
    plain, groot or btlog); the result as JSON, with the costs measured."""
    from placing_bt.commands.trial import palette, run_trial
    from placing_bt.groot2.session import Session

    clock = HookClock()
    port = free_port() if variant == "groot" else None
    session = Session(port=port, btlog=folder / "run.btlog" if variant == "btlog" else None,
                      palette=palette(spec.robot), meter=clock)
    marks: list[float] = []  # the tick thread's CPU time when the episode starts
    robots: list[Any] = []

    def mark(_loaded: Any, robot: Any, _runner: Any) -> None:
        marks.append(time.thread_time())
        robots.append(robot)

    hooks = [mark] if variant == "plain" else [mark, session]
    out = folder / "r.json"
    cpu, main_cpu, started = time.process_time(), time.thread_time(), time.perf_counter()
    poller = Poller(port) if port is not None else None
    if poller is not None:
        with poller:
            trial = run_trial(spec, hooks=hooks)
    else:
        trial = run_trial(spec, hooks=hooks)
    server = session.server
    session.close()  # joins the server's thread: its CPU time is known after this
    ended = time.thread_time()
    costs = {"trial_wall_s": time.perf_counter() - started,
             "cpu_s": time.process_time() - cpu, "episode_cpu_s": ended - marks[0],
             "hooks_s": clock.ns / 1e9,
             "hook_calls": clock.calls,
             "server_cpu_s": server.thread_cpu_s if server is not None else 0.0,
             "client_cpu_s": poller.thread_cpu_s if poller else 0.0,
             "replies": poller.replies if poller else 0,
             # the simulated pads' frames the nodes read, computed inside their ticks
             "frame_s": getattr(robots[0], "frame_seconds", 0.0)}
    costs["others_cpu_s"] = costs["cpu_s"] - (ended - main_cpu)  # every other thread's
    trial.result.write(out)
    result = json.loads(out.read_text())
    if result["status"] == "INTERRUPTED":  # the trial caught the interrupt: stop the bench
        raise KeyboardInterrupt
    return {**result, **costs}


def costs(done: list[dict[str, Any]], plain: list[dict[str, Any]]) -> dict[str, float]:
    """Medians over the repetitions of one variant against the plain runs they interleave:
    ``ratio`` (wall time over the plain run's), ``low``/``high`` (its spread), ``hooks`` (the
    wall time inside the tick-path hooks over the episode's), ``threads`` (every other
    thread's CPU time beyond the plain run's: the server's, the client's, ZeroMQ's I/O
    threads) and ``server``/``client`` (those two threads alone), each over the tick thread's
    CPU time in the episode (less than its wall time on a loaded machine: the larger share),
    ``direct``, the hooks' share plus the other threads', and ``ours``, the same without the
    client's thread (Groot2's own cost, not the run's)."""
    pairs = list(zip(done, plain, strict=True))
    ratios = [r["wall_time_s"] / p["wall_time_s"] for r, p in pairs]

    def share(key: str) -> float:
        return statistics.median(r[key] / r["episode_cpu_s"] for r in done)

    hooks = statistics.median(r["hooks_s"] / r["wall_time_s"] for r in done)
    threads = statistics.median((r["others_cpu_s"] - p["others_cpu_s"]) / r["episode_cpu_s"]
                                for r, p in pairs)
    return {"ratio": statistics.median(ratios), "low": min(ratios), "high": max(ratios),
            "hooks": hooks, "threads": threads, "server": share("server_cpu_s"),
            "client": share("client_cpu_s"), "direct": hooks + max(threads, 0.0),
            "ours": hooks + max(threads - share("client_cpu_s"), 0.0),
            "calls": statistics.median(r["hook_calls"] for r in done),
            "replies": statistics.median(r["replies"] for r in done)}


def report(runs: dict[str, list[dict[str, Any]]]) -> list[str]:
    """The lines ``bench episode`` prints for interleaved ``runs`` (variant -> repetitions)."""
    lines = []
    for variant in ("groot", "btlog"):
        c = costs(runs[variant], runs["plain"])
        verdict = "within" if c["direct"] <= TARGETS[variant] else "OVER"
        lines += [
            f"with {LABELS[variant]}: wall time {c['ratio']:.3f} x the plain run (median of "
            f"{len(runs[variant])} interleaved repetitions; spread {c['low']:.3f}.."
            f"{c['high']:.3f})",
            f"  direct cost {100 * c['direct']:.2f}% of the episode ({verdict} the "
            f"{100 * TARGETS[variant]:.0f}% target; medians): the tick-path hooks "
            f"{100 * c['hooks']:.2f}% of its wall time ({c['calls']:.0f} calls), other "
            f"threads' CPU time beyond the plain run's {100 * c['threads']:+.2f}% of its tick "
            f"thread's (the server's thread {100 * c['server']:.2f}%, the 20 Hz client's "
            f"{100 * c['client']:.2f}%, {c['replies']:.0f} replies); without the client's "
            f"thread {100 * c['ours']:.2f}%"]
    return lines
