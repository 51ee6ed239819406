"""`placing-bt evaluate` under a second campaign and SIGTERM: one campaign per folder (a
lock), workers stop, the campaign file keeps its history, bad options exit 2 naming them."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from placing_bt.commands.cli import main
from placing_bt.commands.evaluation.campaign import LOCK_FILE, folder_lock

SMOKE_ARGS = ["--objects", "cylinder", "--methods", "oracle", "--arm-poses", "1",
              "--in-hand-angles", "-40", "15", "40", "--seed", "3", "--quiet"]


def cli(*args: str) -> int:
    try:
        return main(list(args))
    except SystemExit as exit_:
        return int(exit_.code or 0)


def test_a_second_campaign_into_a_folder_in_use_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with folder_lock(tmp_path):  # the first campaign holds the folder
        code = cli("evaluate", *SMOKE_ARGS, "--out", str(tmp_path))
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "a campaign is already running into this folder" in err and f"pid {os.getpid()}" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == [LOCK_FILE]


@pytest.mark.parametrize("option,value", [("--workers", "0"), ("--seed", "-1"),
                                          ("--max-trials", "-3"), ("--arm-poses", "0")])
def test_bad_campaign_option_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                     option: str, value: str) -> None:
    code = cli("evaluate", *SMOKE_ARGS, option, value, "--out", str(tmp_path / "out"))
    err = capsys.readouterr().err
    assert code == 2 and option in err and "allowed range" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_out_that_is_a_file_is_refused(tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "file"
    target.write_text("keep")
    code = cli("evaluate", *SMOKE_ARGS, "--out", str(target))
    assert code == 2 and "is not a folder" in capsys.readouterr().err
    assert target.read_text() == "keep"


def test_sigterm_stops_the_workers_and_keeps_the_history(tmp_path: Path) -> None:
    assert cli("evaluate", *SMOKE_ARGS, "--workers", "1", "--max-trials", "1",
               "--out", str(tmp_path)) == 1  # stopped before the end: one invocation recorded
    # The installed script: its spawned workers re-import it and must stay killable.
    command = [str(Path(sys.executable).parent / "placing-bt"), "evaluate", *SMOKE_ARGS,
               "--workers", "1", "--out", str(tmp_path)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               text=True)
    deadline = time.monotonic() + 120
    while not (tmp_path / "workers.log").exists() or not _children(process.pid):
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    workers = _children(process.pid)
    time.sleep(1.0)
    process.send_signal(signal.SIGTERM)  # the parent only, as a service manager would
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130 and "Traceback" not in err, err
    stopped = time.monotonic() + 20  # the pool's workers and its resource tracker
    while any(Path(f"/proc/{pid}").exists() and not _zombie(pid) for pid in workers):
        assert time.monotonic() < stopped, f"processes {workers} outlived the campaign"
        time.sleep(0.1)
    manifest = json.loads((tmp_path / "campaign.json").read_text())
    assert manifest["invocations"][0]["trials"] == 1
    assert all(entry["interrupted"] for entry in manifest["invocations"][1:])


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


def _zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[1].split()[0] == "Z"
    except FileNotFoundError:
        return True
