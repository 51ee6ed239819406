"""`placing-bt evaluate`: a smoke campaign's files and tables, resuming, the plan, Wilson.

Every campaign here runs real trials (the tree file against PyBullet): 2 objects (one per
table) x oracle and PCA x 1 arm pose x 2 in-hand angles = 8 trials of about a second each.
"""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from placing_bt.commands.cli import main
from placing_bt.commands.evaluation import (
    COLUMNS,
    DEFAULT_IN_HAND_DEG,
    WALL_COLUMNS,
    CampaignConfig,
    CampaignError,
    plan_cells,
    plan_trials,
    read_rows,
    run_campaign,
    trial_seed,
    wilson_interval,
)

REPO = Path(__file__).resolve().parents[1]
SMOKE_ARGS = ["--objects", "cylinder", "pringles", "--methods", "oracle", "pca",
              "--arm-poses", "1", "--in-hand-angles", "-40", "15", "--seed", "3"]
SMOKE = CampaignConfig(tables=(1, 2), objects=("cylinder", "pringles"),
                       methods=("oracle", "pca"), arm_poses=1, in_hand_deg=(-40.0, 15.0),
                       seed=3)
PLOTS = ("success", "angular_error", "error_vs_in_hand_angle")


@pytest.fixture(scope="module")
def smoke(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The uninterrupted reference campaign, through the CLI, on 2 workers."""
    out = tmp_path_factory.mktemp("smoke")
    assert main(["evaluate", *SMOKE_ARGS, "--workers", "2", "--quiet", "--out", str(out)]) == 0
    return out


def without_wall_time(path: Path) -> list[dict[str, str]]:
    return [{k: v for k, v in row.items() if k not in WALL_COLUMNS} for row in read_rows(path)]


def summary_without_timing(path: Path) -> dict:
    summary = json.loads((path / "summary.json").read_text())
    summary.pop("timing")
    return summary


def markdown_table(text: str) -> list[list[str]]:
    """The first markdown table of ``text`` as rows of cells (separator row dropped)."""
    block = text.split("\n\n| ", 1)[1].split("\n\n", 1)[0]
    rows = [[c.strip() for c in ("| " + line if i == 0 else line).strip("|").split("|")]
            for i, line in enumerate(block.splitlines())]
    return [rows[0], *rows[2:]]


# --------------------------------------------------------------------------- the smoke campaign
def test_smoke_campaign_writes_every_file_with_its_columns(smoke: Path) -> None:
    with (smoke / "results.csv").open() as handle:
        assert tuple(next(csv.reader(handle))) == COLUMNS
    rows = read_rows(smoke / "results.csv")
    assert len(rows) == 8
    plan = plan_trials(SMOKE, plan_cells(SMOKE))
    assert [tuple(r[c] for c in COLUMNS[:6]) for r in rows] == [k.row_key for k in plan]
    for row in rows:
        assert row["seed"] == str(trial_seed(
            campaign_seed=3, object=row["object"], method=row["method"],
            arm_pose=int(row["arm_pose"]), in_hand_deg=float(row["in_hand_deg"]),
            repeat=int(row["repeat"])))
        assert row["success"] in ("True", "False")
        assert (row["failure_reason"] == "") == (row["success"] == "True")
        assert 0.0 <= float(row["angular_error_rad"]) < 3.2
        assert 5.0 < float(row["sim_time_s"]) < 60.0 and float(row["wall_time_s"]) > 0.0
    oracle = [r for r in rows if r["method"] == "oracle"]
    assert all(float(r["angular_error_rad"]) < 1e-6 for r in oracle)  # mocap is the truth
    for name in PLOTS:
        for number in (1, 2):
            assert (smoke / f"{name}_table{number}.png").read_bytes()[:4] == b"\x89PNG"
    summary = json.loads((smoke / "summary.json").read_text())
    assert summary["protocol"]["trials"] == 8 and summary["protocol"]["tree"].endswith(
        "place_object.xml")
    cells = summary["tables"]["1"]["cells"]
    assert set(cells) == {"oracle", "pca"} and set(cells["pca"]) == {"cylinder", "average"}
    assert cells["pca"]["cylinder"]["n"] == 2
    assert set(summary["tables"]["2"]["cells"]["oracle"]) == {"pringles", "average"}
    assert [i["trials"] for i in summary["timing"]["invocations"]] == [8]


def test_summary_counts_equal_the_rows_of_results_csv(smoke: Path) -> None:
    rows = read_rows(smoke / "results.csv")
    summary = json.loads((smoke / "summary.json").read_text())
    seen = 0
    for table in summary["tables"].values():
        for method, by_object in table["cells"].items():
            for obj in table["objects"]:
                mine = [r for r in rows if r["object"] == obj and r["method"] == method]
                successes = sum(r["success"] == "True" for r in mine)
                assert by_object[obj]["n"] == len(mine)
                assert by_object[obj]["successes"] == successes
                assert sum(by_object[obj]["failures"].values()) == len(mine) - successes
                seen += len(mine)
            pooled = [r for r in rows if r["method"] == method and r["object"] in
                      table["objects"]]
            assert by_object["average"]["n"] == len(pooled)
            assert by_object["average"]["successes"] == sum(r["success"] == "True"
                                                            for r in pooled)
    assert seen == len(rows) == summary["protocol"]["trials"]


def test_tables_have_the_papers_rows_and_columns(smoke: Path) -> None:
    success = re.compile(r"^\d+(\.\d)?% \[\d+–\d+\]$")
    error = re.compile(r"^\d+\.\d\d ± \d+\.\d\d( \(n=\d+\))?$|^—$")
    for number, column in ((1, "Cylinder"), (2, "Pringles")):
        rows = markdown_table((smoke / f"table{number}.md").read_text())
        assert rows[0] == ["Method", "Metric", column, "Average"]
        assert [r[:2] for r in rows[1:]] == [["OptiTrack (oracle)", "% Suc."],
                                             ["", "Ang.Err."],
                                             ["PCA (Tactile)", "% Suc."], ["", "Ang.Err."]]
        for metric_row in rows[1::2]:
            assert all(success.match(cell) for cell in metric_row[2:]), metric_row
        for metric_row in rows[2::2]:
            assert all(error.match(cell) for cell in metric_row[2:]), metric_row
    comparison = (smoke / "table1.md").read_text().split("simulated / the paper", 1)[1]
    rows = markdown_table(comparison)
    assert rows[0] == ["Method", "Metric", "Cylinder", "Average"]
    pca = rows[3][2:]  # "ours / the paper's" for PCA's success on Cylinder and Average
    assert all(re.match(r"^\d+(\.\d)?% / ", cell) for cell in pca), pca
    assert [cell.split(" / ")[1] for cell in pca] == ["90%", "50%"]


# --------------------------------------------------------------------------- resume
def test_resume_after_a_stop_gives_the_uninterrupted_csv(smoke: Path, tmp_path: Path) -> None:
    first = run_campaign(SMOKE, out=tmp_path, workers=1, limit=3, progress=False)
    assert (first.done, first.ran, first.complete) == (3, 3, False)
    assert not (tmp_path / "table1.md").exists()  # no tables from half a campaign
    assert main(["evaluate", *SMOKE_ARGS, "--workers", "2", "--quiet",
                 "--out", str(tmp_path)]) == 0
    assert without_wall_time(tmp_path / "results.csv") == without_wall_time(smoke / "results.csv")
    assert summary_without_timing(tmp_path) == summary_without_timing(smoke)
    for number in (1, 2):
        name = f"table{number}.md"
        assert (tmp_path / name).read_text() == (smoke / name).read_text()
    again = run_campaign(SMOKE, out=tmp_path, workers=1, progress=False)
    assert (again.ran, again.complete) == (0, True)  # nothing is run twice


def test_ctrl_c_then_resume_gives_the_uninterrupted_csv(smoke: Path, tmp_path: Path) -> None:
    """Ctrl-C reaches the whole process group, workers included, as from a terminal."""
    command = [sys.executable, "-m", "placing_bt.commands.cli", "evaluate", *SMOKE_ARGS,
               "--workers", "1", "--quiet", "--out", str(tmp_path)]
    process = subprocess.Popen(command, env={**os.environ, "PYTHONPATH": str(REPO)},
                               start_new_session=True, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 90
    results = tmp_path / "results.csv"
    while time.monotonic() < deadline and process.poll() is None:
        if results.exists() and len(results.read_text().splitlines()) >= 1 + 3:
            break
        time.sleep(0.05)
    assert process.poll() is None, "the campaign ended before it could be interrupted"
    os.killpg(process.pid, signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "resume" in err
    done = without_wall_time(results)
    assert 3 <= len(done) < 8
    reference = without_wall_time(smoke / "results.csv")
    assert all(row in reference for row in done)  # no half-run trial was recorded
    assert main(["evaluate", *SMOKE_ARGS, "--workers", "2", "--quiet",
                 "--out", str(tmp_path)]) == 0
    assert without_wall_time(results) == reference


def test_a_torn_last_line_is_dropped_and_rerun(tmp_path: Path) -> None:
    path = tmp_path / "results.csv"
    row = "cylinder,oracle,0,-40,0,1,True,0.0,,10.2,1.0,realistic\n"
    path.write_text(",".join(COLUMNS) + "\n" + row + row.replace(",-40,", ",15,") + row[:20])
    assert [r["in_hand_deg"] for r in read_rows(path)] == ["-40", "15"]


def test_rows_of_another_campaign_are_refused(smoke: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "results.csv").write_text((smoke / "results.csv").read_text())
    args = [a if a != "3" else "4" for a in SMOKE_ARGS]  # --seed 4
    assert main(["evaluate", *args, "--quiet", "--out", str(tmp_path)]) == 2
    assert "not in this campaign" in capsys.readouterr().err


# --------------------------------------------------------------------------- the plan
def test_default_protocol_is_the_papers() -> None:
    config = CampaignConfig()
    cells = plan_cells(config)
    assert len([c for c in cells if c.table == 1]) == 7 * 2
    assert len([c for c in cells if c.table == 2]) == 5 * 7
    plan = plan_trials(config, cells)
    assert len(plan) == 20 * len(cells) == 980
    per_cell = {(k.object, k.method) for k in plan}
    assert all(sum((k.object, k.method) == cell for k in plan) == 20 for cell in per_cell)
    assert {k.arm_pose for k in plan} == set(range(5))
    assert {k.in_hand_deg for k in plan} == set(DEFAULT_IN_HAND_DEG)
    assert len({k.seed for k in plan}) == len(plan)


def test_trial_seeds_are_stable_across_processes() -> None:
    # Pinned: a salted hash() or a changed key spelling would silently change every result.
    assert trial_seed(campaign_seed=0, object="cylinder", method="oracle", arm_pose=0,
                      in_hand_deg=-40.0, repeat=0) == 1444299430


def test_an_object_outside_the_selected_tables_is_refused() -> None:
    with pytest.raises(CampaignError, match="tabasco"):
        plan_cells(CampaignConfig(tables=(1,), objects=("cylinder", "tabasco")))


def test_missing_weights_stop_the_campaign_before_any_trial(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import placing_bt.estimation

    monkeypatch.setattr(placing_bt.estimation, "MODELS_DIR", tmp_path / "no-models")
    config = CampaignConfig(tables=(1,), objects=("cylinder",), methods=("placenet-tactile",))
    with pytest.raises(CampaignError, match=r"no-models/placenet-tactile\.pt"):
        run_campaign(config, out=tmp_path / "out", progress=False)
    assert not (tmp_path / "out" / "results.csv").exists()


# --------------------------------------------------------------------------- statistics
@pytest.mark.parametrize("successes,n,lower,upper", [
    (0, 20, 0.0, 0.1611),  # z^2 / (n + z^2), by hand
    (10, 20, 0.2993, 0.7007),  # 0.5 -+ 0.2007, by hand
    (20, 20, 0.8389, 1.0),
    # Newcombe (1998), Stat. Med. 17:857, Table I, method 3 (Wilson score without correction)
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (1, 29, 0.0061, 0.1718),
])
def test_wilson_interval_matches_known_values(successes: int, n: int, lower: float,
                                              upper: float) -> None:
    lo, hi = wilson_interval(successes, n)
    assert lo == pytest.approx(lower, abs=5e-5) and hi == pytest.approx(upper, abs=5e-5)


def test_wilson_interval_edges() -> None:
    assert wilson_interval(0, 0) == (0.0, 1.0)
    assert wilson_interval(0, 20)[0] == 0.0 and wilson_interval(20, 20)[1] == 1.0


# --------------------------------------------------------------------------- physics settings
def test_a_campaign_folder_keeps_its_physics(tmp_path: Path) -> None:
    from placing_bt.commands.evaluation.storage import check_manifest

    config = CampaignConfig(tables=(1,), objects=("cuboid",), methods=("pca",), arm_poses=1,
                            physics="fast")
    assert {key.physics for key in plan_trials(config, plan_cells(config))} == {"fast"}
    assert CampaignConfig().physics == "reference"
    path = tmp_path / "campaign.json"
    path.write_text(json.dumps(check_manifest(path, seed=0, weights={}, physics="fast")))
    with pytest.raises(CampaignError, match="physics 'fast', not 'reference'"):
        check_manifest(path, seed=0, weights={})
    # A campaign.json from before the physics was named was run on the reference physics.
    old = check_manifest(path, seed=0, weights={}, physics="fast")
    old.pop("physics")
    path.write_text(json.dumps(old))
    assert check_manifest(path, seed=0, weights={})["physics"] == "reference"
    with pytest.raises(CampaignError, match="physics 'reference', not 'fast'"):
        check_manifest(path, seed=0, weights={}, physics="fast")


def test_a_fast_physics_campaign_names_it_in_its_reports(tmp_path: Path) -> None:
    assert main(["evaluate", "--objects", "cylinder", "--methods", "oracle", "--arm-poses", "1",
                 "--in-hand-angles", "15", "--workers", "1", "--quiet", "--physics", "fast",
                 "--out", str(tmp_path)]) == 0
    assert json.loads((tmp_path / "campaign.json").read_text())["physics"] == "fast"
    assert json.loads((tmp_path / "summary.json").read_text())["protocol"]["physics"] == "fast"
    assert "Simulated physics: `fast`" in (tmp_path / "table1.md").read_text()
    rows = read_rows(tmp_path / "results.csv")
    assert len(rows) == 1 and rows[0]["success"] == "True"
    assert tuple(rows[0]) == COLUMNS  # no physics column: results.csv reads as before
