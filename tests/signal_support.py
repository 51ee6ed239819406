"""A real ``placing-bt`` command in a subprocess that stops at a known state and waits there
for the test's signal, so that a signal test never depends on timing.

``WAITING`` is a small driver: it runs ``placing_bt.commands.cli.main`` with the given
arguments, and in the RUN-th trial of the process (1-based) an observer of the runner prints
``waiting at tick 5`` once the fifth tick is done and then waits until a signal interrupts it.
Everything else (the world, the tree file, the recording, the command) is the real one.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
MARK = "waiting at tick 5"

WAITING = f"""
import sys, time
from placing_bt import runner
from placing_bt.commands import cli

wanted, runs, original = int(sys.argv[1]), [], runner.Runner.run

def run(self):
    runs.append(self)
    if len(runs) == wanted:
        def wait(tree, robot, ticks):
            if ticks == 5:
                print({MARK!r}, flush=True)
                # Until the test's signal raises here. Short sleeps: a signal the kernel hands
                # to another thread (rerun's, torch's) does not cut a long one short.
                for _ in range(60000):
                    time.sleep(0.01)
        self.observers.append(wait)
    return original(self)

runner.Runner.run = run
sys.exit(cli.main(sys.argv[2:]))
"""


def start_waiting(args: list[str], *, run: int, log: Path,
                  env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    """``placing-bt ARGS`` that waits in its ``run``-th trial; stderr goes to ``log``."""
    return subprocess.Popen([sys.executable, "-c", WAITING, str(run), *args], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=log.open("w"), text=True, env=env)


def wait_for_line(process: subprocess.Popen[str], text: str, *, log: Path) -> list[str]:
    """Read stdout until a line holds ``text``; the lines read so far."""
    lines = []
    assert process.stdout is not None
    for line in process.stdout:
        lines.append(line)
        if text in line:
            return lines
    process.wait()
    pytest.fail(f"the command ended (exit {process.returncode}) before printing {text!r}:\n"
                f"{''.join(lines)}\n{log.read_text()}")


def verify_recording(path: Path) -> None:
    verify = subprocess.run([str(BIN / "rerun"), "rrd", "verify", str(path)],
                            capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
