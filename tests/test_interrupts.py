"""The first SIGINT, SIGTERM or SIGHUP stops the whole command: the plan of ``inject
--coverage``, the episode of ``bench`` or the trial in progress ends as INTERRUPTED, nothing
further starts, the report counts honestly, and every file left is complete. Further signals
do not cut the writing of those files short.

Each test signals a real command once it reached a known state (tests/signal_support.py: it
waits at the fifth tick of a chosen trial, or a file appeared), never after a time.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from signal_support import BIN, MARK, REPO, start_waiting, verify_recording, wait_for_line

from placing_bt import interrupts

SUITE = REPO / "faults"
PLANS = ["plain_calibrate_nan", "plain_ik_no_solution", "estimate_nan_aborts"]


def test_sighup_is_an_interrupt_like_sigterm() -> None:
    interrupts.install()
    try:
        with pytest.raises(KeyboardInterrupt, match="SIGHUP"):
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(5)  # the handler raises on the main thread before this ends
        assert interrupts.interrupted()
    finally:
        interrupts.uninstall()
    assert signal.getsignal(signal.SIGHUP) is signal.SIG_DFL


def _signal(process: subprocess.Popen[str], names: list[str]) -> None:
    for name in names:
        process.send_signal(getattr(signal, name))


@pytest.mark.parametrize("signals", [["SIGTERM"], ["SIGTERM", "SIGTERM", "SIGINT", "SIGINT"]])
def test_inject_coverage_stops_the_whole_suite(tmp_path: Path, signals: list[str]) -> None:
    out, report, log = tmp_path / "out", tmp_path / "report.json", tmp_path / "stderr.txt"
    suite = [arg for name in PLANS for arg in ("--suite", str(SUITE / f"{name}.toml"))]
    process = start_waiting(["inject", "--coverage", *suite, "--out", str(out),
                             "--json", str(report)], run=2, log=log)
    lines = wait_for_line(process, MARK, log=log)  # the second plan is at its fifth tick
    assert [line.split()[:2] for line in lines if line.startswith(("PASS", "FAIL"))] == \
        [["PASS", str(SUITE / f"{PLANS[0]}.toml")]]
    _signal(process, signals)
    rest, _ = process.communicate(timeout=300)
    err = log.read_text()
    assert process.returncode == interrupts.EXIT_INTERRUPTED, err
    assert "Traceback" not in err
    assert f"interrupted during {SUITE / f'{PLANS[1]}.toml'}" in err
    assert "1 plan(s) ran to the end, 1 not run" in err
    assert "faults tried 1, plans passed 1, survived 1" in rest
    assert "interrupted 1, not run 1" in rest
    data = json.loads(report.read_text())
    assert data["numbers"] == {"faults_tried": 1, "plans_passed": 1, "survived": 1,
                               "dropped_from_height": 0, "exceptions_escaped": 0,
                               "interrupted": 1, "not_run": 1}
    assert [plan["plan"] for plan in data["plans"]] == [str(SUITE / f"{PLANS[0]}.toml")]
    assert data["interrupted"] == [str(SUITE / f"{PLANS[1]}.toml")]
    assert data["not_run"] == [str(SUITE / f"{PLANS[2]}.toml")]
    # The interrupted plan's result and recording are complete files; the third never began.
    assert sorted(p.name for p in out.iterdir()) == sorted(
        f"{name}.{ext}" for name in PLANS[:2] for ext in ("json", "rrd"))
    second = json.loads((out / f"{PLANS[1]}.json").read_text())
    assert second["status"] == "INTERRUPTED" and second["ticks"] == 5
    verify_recording(out / f"{PLANS[1]}.rrd")


@pytest.mark.parametrize("signals", [["SIGTERM"], ["SIGTERM", "SIGTERM", "SIGINT"]])
def test_bench_episode_stops_on_sigterm(tmp_path: Path, signals: list[str]) -> None:
    log = tmp_path / "stderr.txt"
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    process = start_waiting(["bench", "episode", "--pairs", "1"], run=1, log=log,
                            env={**os.environ, "TMPDIR": str(scratch)})
    wait_for_line(process, MARK, log=log)  # in the warm-up episode
    _signal(process, signals)
    out, _ = process.communicate(timeout=300)
    err = log.read_text()
    assert process.returncode == interrupts.EXIT_INTERRUPTED, err
    assert "Traceback" not in err and "bench episode: interrupted, no figures" in err
    assert "real-time factor" not in out  # no episode after the interrupted one
    assert not list(scratch.rglob("*.rrd*")) and not list(scratch.rglob("r.json"))


@pytest.mark.parametrize("signals", [["SIGHUP"], ["SIGHUP", "SIGTERM", "SIGINT"]])
def test_sighup_ends_a_run_with_complete_files(tmp_path: Path, signals: list[str]) -> None:
    out, log = tmp_path / "out", tmp_path / "stderr.txt"
    out.mkdir()
    process = start_waiting(["run", str(REPO / "trees" / "place_cylinder.xml"), "--quiet",
                             "--record", str(out / "run.rrd"), "--json", str(out / "run.json")],
                            run=1, log=log)
    wait_for_line(process, MARK, log=log)
    _signal(process, signals)
    process.communicate(timeout=300)
    assert process.returncode == 1 and "Traceback" not in log.read_text()
    assert sorted(p.name for p in out.iterdir()) == ["run.json", "run.rrd"]
    result = json.loads((out / "run.json").read_text())
    assert result["status"] == "INTERRUPTED" and result["ticks"] == 5
    verify_recording(out / "run.rrd")


def test_sighup_stops_a_campaign_and_keeps_its_rows(tmp_path: Path) -> None:
    """SIGHUP and then SIGINT to the parent alone, once the first trial's row is written."""
    command = [str(BIN / "placing-bt"), "evaluate", "--objects", "cylinder", "--methods",
               "oracle", "--arm-poses", "1", "--in-hand-angles", "-40", "15", "40", "--seed", "3",
               "--quiet", "--workers", "1", "--out", str(tmp_path)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               text=True)
    results = tmp_path / "results.csv"
    while not results.exists() or len(results.read_text().splitlines()) < 2:
        assert process.poll() is None, process.communicate()
        time.sleep(0.05)  # polling for the state: the row, not a time
    process.send_signal(signal.SIGHUP)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=300)
    assert process.returncode == 130 and "Traceback" not in err, err
    rows = results.read_text().splitlines()
    assert 2 <= len(rows) < 4  # the header, the first trial, at most one more
    manifest = json.loads((tmp_path / "campaign.json").read_text())
    assert manifest["invocations"][-1]["interrupted"] is True
    assert not [p.name for p in tmp_path.iterdir() if ".partial-" in p.name or
                p.name.endswith(".tmp")]
