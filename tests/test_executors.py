"""Executors: a campaign and a collection on Ray give the pool's results, survive worker deaths.

One local Ray with 2 CPUs for the whole module (starting Ray costs seconds); each test makes
its own 2 actors on it. Every campaign runs real trials: the cylinder x oracle and PCA x 1 arm
pose x 2 in-hand angles = 4 trials of about a second each. Worker deaths are real process
deaths: ``CrashPlan`` makes the actor that is about to run a chosen trial ``os._exit``.
"""

from __future__ import annotations

import builtins
import json
from pathlib import Path

import numpy as np
import pytest

from placing_bt.commands.cli import main
from placing_bt.commands.evaluation import (
    WALL_COLUMNS,
    CampaignConfig,
    plan_cells,
    plan_trials,
    read_rows,
    run_campaign,
    task_id,
)
from placing_bt.estimation.dataset import read_dataset
from placing_bt.executors import Finished, Task, WorkerSetup
from placing_bt.executors.pool import _pid_after

ray = pytest.importorskip("ray")

from placing_bt.commands.collect import CollectionPlan, CollectTally, collect, collect_shards  # noqa: E402
from placing_bt.executors.ray_executor import CrashPlan, RayExecutor, init_ray  # noqa: E402

SMALL = CampaignConfig(tables=(1,), objects=("cylinder",), methods=("oracle", "pca"),
                       arm_poses=1, in_hand_deg=(-40.0, 15.0), seed=5)
PLAN = plan_trials(SMALL, plan_cells(SMALL))


@pytest.fixture(scope="module")
def ray_session() -> None:
    init_ray(address=None, num_cpus=2)
    yield
    ray.shutdown()


def on_ray(crash: CrashPlan | None = None, max_attempts: int = 3):
    """A ``make`` for run_campaign / collect: 2 actors on the module's local Ray, made once
    and reused by every call (that Ray has 2 CPUs: a second pair could not start)."""
    def make(setup: WorkerSetup) -> RayExecutor:
        if not made:
            made.append(RayExecutor(workers=2, address=None, setup=setup, crash=crash,
                                    max_attempts=max_attempts))
        return made[0]

    made: list[RayExecutor] = []
    make.made = made  # type: ignore[attr-defined]
    return make


def close_all(make) -> None:
    for executor in make.made:
        executor.close()


def without_wall_time(path: Path) -> list[dict[str, str]]:
    return [{k: v for k, v in row.items() if k not in WALL_COLUMNS} for row in read_rows(path)]


@pytest.fixture(scope="module")
def pool_reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The campaign on the default executor, the local spawn pool with 2 processes."""
    out = tmp_path_factory.mktemp("pool")
    outcome = run_campaign(SMALL, out=out, workers=2, progress=False)
    assert outcome.complete and outcome.ran == len(PLAN) == 4
    return out


def tables(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())["tables"]


# --------------------------------------------------------------------------- evaluate
def test_a_ray_campaign_gives_the_pools_results(ray_session: None, pool_reference: Path,
                                                tmp_path: Path) -> None:
    make = on_ray()
    try:
        outcome = run_campaign(SMALL, out=tmp_path, progress=False, executor="ray", make=make)
    finally:
        close_all(make)
    assert (outcome.complete, outcome.ran, outcome.retried) == (True, 4, 0)
    reference = without_wall_time(pool_reference / "results.csv")
    assert without_wall_time(tmp_path / "results.csv") == reference
    assert tables(tmp_path) == tables(pool_reference)
    invocation = json.loads((tmp_path / "campaign.json").read_text())["invocations"][-1]
    assert (invocation["executor"], invocation["workers"]) == ("ray", 2)


def test_a_worker_killed_mid_trial_loses_and_duplicates_nothing(
        ray_session: None, pool_reference: Path, tmp_path: Path) -> None:
    victim = task_id(PLAN[1])
    markers = tmp_path / "crashes"
    markers.mkdir()
    make = on_ray(CrashPlan(task_ids=frozenset({victim}), marker_dir=str(markers), times=1))
    out = tmp_path / "campaign"
    try:
        outcome = run_campaign(SMALL, out=out, progress=False, executor="ray", make=make)
    finally:
        close_all(make)
    assert len(list(markers.iterdir())) == 1, "the worker running the trial really died"
    assert (outcome.complete, outcome.ran, outcome.retried, outcome.abandoned) == (
        True, 4, 1, 0)
    lines = (out / "results.csv").read_text().splitlines()
    assert len(lines) == 1 + 4  # header + each trial once
    assert without_wall_time(out / "results.csv") == without_wall_time(
        pool_reference / "results.csv")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timing"]["trials_retried"] == 1


def test_a_trial_that_kills_every_worker_is_recorded_and_the_campaign_goes_on(
        ray_session: None, pool_reference: Path, tmp_path: Path) -> None:
    victim = task_id(PLAN[2])
    markers = tmp_path / "crashes"
    markers.mkdir()
    make = on_ray(CrashPlan(task_ids=frozenset({victim}), marker_dir=str(markers),
                            times=None), max_attempts=2)
    out = tmp_path / "campaign"
    try:
        outcome = run_campaign(SMALL, out=out, progress=False, executor="ray", make=make)
    finally:
        close_all(make)
    assert len(list(markers.iterdir())) == 2  # the bound: two workers, then no more
    assert (outcome.complete, outcome.retried, outcome.abandoned) == (True, 1, 1)
    rows = without_wall_time(out / "results.csv")
    reference = without_wall_time(pool_reference / "results.csv")
    assert [r for i, r in enumerate(rows) if i != 2] == [r for i, r in enumerate(reference)
                                                         if i != 2]
    lost = rows[2]
    assert (lost["success"], lost["angular_error_rad"]) == ("False", "")
    assert lost["failure_reason"].startswith("worker lost: the trial killed 2 workers")
    again = run_campaign(SMALL, out=out, progress=False, executor="ray", make=on_ray())
    assert again.ran == 0  # recorded means done: a resume does not run it a third time


def test_a_resumed_ray_campaign_equals_an_uninterrupted_one(
        ray_session: None, pool_reference: Path, tmp_path: Path) -> None:
    make = on_ray()
    try:
        first = run_campaign(SMALL, out=tmp_path, progress=False, limit=2, executor="ray",
                             make=make)
        assert (first.done, first.complete) == (2, False)
        assert not (tmp_path / "summary.json").exists()
        second = run_campaign(SMALL, out=tmp_path, progress=False, executor="ray", make=make)
    finally:
        close_all(make)
    assert (second.ran, second.complete) == (2, True)
    assert without_wall_time(tmp_path / "results.csv") == without_wall_time(
        pool_reference / "results.csv")
    assert tables(tmp_path) == tables(pool_reference)


def test_the_command_line_runs_a_campaign_on_ray(ray_session: None, pool_reference: Path,
                                                 tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """``evaluate --executor ray`` (on the Ray already running here), 2 trials of the plan."""
    assert main(["evaluate", "--tables", "1", "--objects", "cylinder", "--methods", "oracle",
                 "pca", "--arm-poses", "1", "--in-hand-angles", "-40", "15", "--seed", "5",
                 "--executor", "ray", "--max-trials", "2", "--quiet",
                 "--out", str(tmp_path)]) == 1  # incomplete: --max-trials
    assert "executor ray" in capsys.readouterr().err
    assert without_wall_time(tmp_path / "results.csv") == without_wall_time(
        pool_reference / "results.csv")[:2]


def test_an_exception_in_a_task_is_raised_again_not_retried(ray_session: None) -> None:
    from placing_bt.commands.collect import _work

    plan = CollectionPlan(objects=("no_such_object",), samples_per_object=1, seed=0)
    with RayExecutor(workers=1, address=None, setup=WorkerSetup()) as executor:
        events = executor.run(_work, [Task(id="bad", payload=(plan, 0, "no_such_object"))])
        with pytest.raises(KeyError, match="no_such_object"):
            list(events)


def test_actors_stay_warm_between_tasks(ray_session: None) -> None:
    """One process per actor for the whole run: its setup and caches serve every task."""
    with RayExecutor(workers=2, address=None, setup=WorkerSetup()) as executor:
        executor.start()
        pids = set(executor.worker_pids())
        events = list(executor.run(_pid_after, [Task(id=str(i), payload=0.05)
                                                for i in range(6)]))
    assert len(pids) == 2
    assert {e.value for e in events if isinstance(e, Finished)} <= pids


# --------------------------------------------------------------------------- collect
def test_a_sharded_ray_collection_is_the_pools_dataset_and_trains(
        ray_session: None, tmp_path: Path) -> None:
    from placing_bt.estimation.train import train_placenet

    plan = CollectionPlan(objects=("cylinder", "cuboid"), samples_per_object=3, seed=8)
    reference = collect(plan, workers=1, progress=False)
    out = tmp_path / "shards"
    meta = {"seed": 8, "created_by": "test", "sensor": plan.sensor}
    make = on_ray()
    try:
        tally = CollectTally()
        assert collect_shards(plan, out=out, shard_size=4, meta=meta, progress=False,
                              make=make, tally=tally) == 2
        assert sorted(p.name for p in out.iterdir()) == ["shard-00000", "shard-00001",
                                                          "shards.json"]
        data = read_dataset(out)
        assert len(data) == 6 and data.objects == ["cuboid", "cylinder"]
        for key in reference:
            np.testing.assert_array_equal(data[key], reference[key])
        # An interrupted collection: one shard gone; the same call writes only that one.
        for file in (out / "shard-00001").iterdir():
            file.unlink()
        assert collect_shards(plan, out=out, shard_size=4, meta=meta, progress=False,
                              make=make) == 1
    finally:
        close_all(make)
    np.testing.assert_array_equal(read_dataset(out)["tactile"], reference["tactile"])
    result = train_placenet(out, "tactile", epochs=1, seed=0, progress=False)
    assert result.n_train + result.n_test == 6
    assert result.card["sensor"] == plan.sensor == "realistic"  # the shards' profile


def test_an_incomplete_sharded_collection_is_refused_with_how_to_finish(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "shards"
    assert main(["collect", "--objects", "cylinder", "--samples-per-object", "2",
                 "--shard-size", "1", "--quiet", "--out", str(out)]) == 0
    (out / "shard-00001" / "dataset.json").unlink()
    assert main(["score", "--data", str(out), "--methods", "pca"]) == 2
    err = capsys.readouterr().err
    assert "1 of 2 shards are not complete" in err and "shard-00001" in err
    assert "run the same `placing-bt collect` command again" in err


# --------------------------------------------------------------------------- the options
@pytest.mark.parametrize("command", ["evaluate", "collect"])
def test_address_without_ray_is_refused(command: str, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    extra = ["--tables", "1"] if command == "evaluate" else []
    assert main([command, *extra, "--address", "10.0.0.1:6379", "--out",
                 str(tmp_path / "x")]) == 2
    assert "needs --executor ray" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("command", ["evaluate", "collect"])
def test_a_missing_ray_install_says_how_to_get_it(command: str, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    real_import = builtins.__import__

    def no_ray(name: str, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    extra = ["--tables", "1"] if command == "evaluate" else []
    assert main([command, *extra, "--executor", "ray", "--out", str(tmp_path / "x")]) == 2
    assert "pip install -e '.[ray]'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("command,option", [("collect", "--shard-size"),
                                            ("collect", "--workers"),
                                            ("evaluate", "--workers")])
def test_bad_shard_size_and_workers_are_refused(command: str, option: str, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        main([command, option, "0", "--out", str(tmp_path / "x")])
    assert stop.value.code == 2
    assert f"argument {option}: 0 is outside the allowed range" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
