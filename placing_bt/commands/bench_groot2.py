"""``placing-bt bench episode``'s Groot2 runs: what ``--groot`` (watched by a client polling at
20 Hz, as Groot2 does) and ``--btlog`` add to a run; ``watched_trial`` runs one trial so."""

from __future__ import annotations

import socket
import struct
import threading
import time
from pathlib import Path
from typing import Any

import zmq

POLL_HZ = 20.0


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


class Poller:
    """A Groot2-like client: STATUS at ``POLL_HZ`` (and the blackboard once a second)."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.replies = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def __enter__(self) -> Poller:
        self._thread.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def _loop(self) -> None:
        context = zmq.Context()
        client = context.socket(zmq.REQ)
        client.setsockopt(zmq.LINGER, 0)
        client.setsockopt(zmq.RCVTIMEO, 200)
        client.connect(f"tcp://127.0.0.1:{self.port}")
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
                client = context.socket(zmq.REQ)
                client.setsockopt(zmq.LINGER, 0)
                client.setsockopt(zmq.RCVTIMEO, 200)
                client.connect(f"tcp://127.0.0.1:{self.port}")
            self._stop.wait(1.0 / POLL_HZ)
        client.close()
        context.term()


def watched_trial(spec: Any, *, folder: Path, groot: bool, btlog: bool) -> dict[str, Any]:
    """Run ``spec`` as ``placing-bt run --groot`` / ``--btlog`` would; the result as JSON."""
    import json

    from placing_bt.commands.trial import palette, run_trial
    from placing_bt.groot2.session import Session

    port = free_port() if groot else None
    session = Session(port=port, btlog=folder / "run.btlog" if btlog else None,
                      palette=palette(spec.robot))
    out = folder / "r.json"
    started = time.perf_counter()
    if groot:
        with Poller(port):
            trial = run_trial(spec, hooks=[session])
    else:
        trial = run_trial(spec, hooks=[session])
    session.close()
    trial.result.write(out)
    result = json.loads(out.read_text())
    result["trial_wall_s"] = time.perf_counter() - started
    return result
