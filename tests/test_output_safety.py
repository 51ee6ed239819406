"""No command destroys its own inputs, loses its result after the work is done, or trusts the
shared temp folder (docs/INPUTS.md, "Output paths" and "Files written").

Every command's outputs are pointed at each of its inputs in turn, directly and through a
symlink, and the inputs' hashes are compared before and after. The writer is checked for
symlinks planted at its partial and lock names, 255-byte file names and a full disk (a real
tiny tmpfs where the test may mount one, an injected ENOSPC everywhere).
"""

from __future__ import annotations

import argparse
import errno
import hashlib
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from test_placenet import synthetic_dataset

from placing_bt import output_files
from placing_bt.commands.cli import main
from placing_bt.commands.evaluation.storage import write_rows
from placing_bt.estimation.dataset import write_dataset
from placing_bt.executors import default_workers
from placing_bt.executors.options import check_executor_options
from placing_bt.output_files import NoSpaceError, partial_path, write_atomically

REPO = Path(__file__).resolve().parents[1]
SHIPPED_WEIGHTS = REPO / "models" / "placenet-tactile.pt"
CATALOGUE = REPO / "sim_world" / "objects.toml"
PLAN = REPO / "faults" / "descent_dead_taxels.toml"


def cli(*args: str | Path) -> int:
    try:
        return main([str(arg) for arg in args])
    except SystemExit as exit_:
        return int(exit_.code or 0)


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def entries(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


# --- the inputs of every command ---------------------------------------------------------------
@pytest.fixture
def workspace(tmp_path: Path) -> dict[str, Path]:
    """Copies of a tree with its include, a plan, a weights file and a sharded dataset."""
    shutil.copytree(REPO / "trees", tmp_path / "trees")
    plan = tmp_path / "plan.toml"
    plan.write_text(PLAN.read_text().replace('"../../trees/', f'"{REPO}/trees/'))
    weights = tmp_path / "weights.pt"
    shutil.copyfile(SHIPPED_WEIGHTS, weights)
    data = tmp_path / "data"
    write_dataset(data / "shard-00000", synthetic_dataset(5).samples,
                  {"seed": 0, "created_by": "test"})
    return {"tree": tmp_path / "trees" / "place_cylinder.xml",
            "include": tmp_path / "trees" / "lib" / "place.xml",
            "plan": plan, "weights": weights, "data": data,
            "samples": data / "shard-00000" / "samples.npz",
            "data_meta": data / "shard-00000" / "dataset.json",
            "shipped_weights": SHIPPED_WEIGHTS, "catalogue": CATALOGUE}


def _run(w: dict[str, Path], option: str, target: Path) -> list[str | Path]:
    return ["run", w["tree"], "--quiet", "--faults", w["plan"], "--set",
            "method=placenet-tactile", "--set", f"estimate_placing_normal.weights={w['weights']}",
            option, target]


def _nodes(w: dict[str, Path], option: str, target: Path) -> list[str | Path]:
    return ["nodes", "--groot", target, w["tree"]]


def _inject(w: dict[str, Path], option: str, target: Path) -> list[str | Path]:
    return ["inject", w["tree"], w["plan"], "--quiet", option, target]


def _train(w: dict[str, Path], option: str, target: Path) -> list[str | Path]:
    return ["train", "--data", w["data"], "--modality", "tactile", "--epochs", "1",
            "--out", target]


# (command, its output options, the inputs each output is pointed at)
CASES = [
    (_run, ("--json", "--record"),
     ("tree", "include", "plan", "weights", "shipped_weights", "catalogue")),
    (_nodes, ("--groot",), ("tree", "include", "catalogue")),
    (_inject, ("--json",), ("tree", "include", "plan", "shipped_weights")),
    (_train, ("--out",), ("samples", "data_meta", "shipped_weights")),
]
MATRIX = [pytest.param(command, option, name, via, id=f"{command.__name__[1:]}-{option}-{name}-"
                       f"{via}")
          for command, options, names in CASES for option in options for name in names
          for via in ("direct", "symlink")]


@pytest.mark.parametrize("command,option,name,via", MATRIX)
def test_an_output_on_an_input_is_refused_and_nothing_is_overwritten(
        workspace: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str],
        command, option: str, name: str, via: str) -> None:
    victim = workspace[name]
    target = victim
    if via == "symlink":
        target = tmp_path / "elsewhere" / "innocent-name.json"
        target.parent.mkdir()
        target.symlink_to(victim)
    hashes = {key: digest(path) for key, path in workspace.items() if path.is_file()}
    code = cli(*command(workspace, option, target))
    err = capsys.readouterr().err
    assert code == 2, err
    assert "is an input of this command" in err and str(victim.name) in err, err
    assert "Traceback" not in err
    assert {key: digest(path) for key, path in workspace.items() if path.is_file()} == hashes


EVALUATE = ["--tables", "1", "--objects", "cylinder", "--methods", "pca", "--arm-poses", "1",
            "--in-hand-angles", "15", "--max-trials", "0", "--quiet"]
COLLECT = ["--objects", "cylinder", "--samples-per-object", "1", "--quiet"]


@pytest.mark.parametrize("command,extra,name", [
    ("evaluate", EVALUATE, "summary.json"), ("evaluate", EVALUATE, "results.csv"),
    ("evaluate", EVALUATE, "table1.md"), ("collect", COLLECT, "dataset.json"),
    ("collect", COLLECT, "samples.npz"),
])
def test_a_file_an_output_folder_would_get_linked_to_an_input_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, extra: list[str],
        name: str) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / name).symlink_to(SHIPPED_WEIGHTS)
    before = digest(SHIPPED_WEIGHTS)
    code = cli(command, "--out", out, *extra)
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"its {name} would overwrite" in err and "placenet-tactile.pt" in err, err
    assert digest(SHIPPED_WEIGHTS) == before


def test_inject_out_linked_to_the_tree_is_refused(workspace: dict[str, Path], tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "plan.json").symlink_to(workspace["include"])  # the plan is named after its file
    before = digest(workspace["include"])
    code = cli("inject", workspace["tree"], workspace["plan"], "--out", out)
    err = capsys.readouterr().err
    assert code == 2 and "plan.json would overwrite" in err, err
    assert digest(workspace["include"]) == before


def test_a_symlink_at_the_campaign_lock_is_refused_and_its_target_kept(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    victim = tmp_path / "precious.txt"
    victim.write_text("keep me\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "campaign.lock").symlink_to(victim)
    code = cli("evaluate", "--tables", "1", "--objects", "cylinder", "--methods", "pca",
               "--arm-poses", "1", "--in-hand-angles", "15", "--max-trials", "0", "--quiet",
               "--out", out)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "campaign.lock is a symbolic link" in err and "Traceback" not in err
    assert victim.read_text() == "keep me\n"


@pytest.mark.parametrize("name", ["campaign.lock", "workers.log", "results.csv"])
def test_a_symlink_at_a_name_evaluate_writes_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str) -> None:
    victim = tmp_path / "precious.txt"
    victim.write_text("keep me\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / name).symlink_to(victim)
    code = cli("evaluate", "--out", out, *EVALUATE)
    err = capsys.readouterr().err
    assert code == 2 and f"its {name} is a symbolic link" in err, err
    assert victim.read_text() == "keep me\n"


def test_the_lock_itself_does_not_follow_a_symlink(tmp_path: Path) -> None:
    from placing_bt.commands.evaluation.campaign import folder_lock
    from placing_bt.commands.evaluation.protocol import CampaignError

    victim = tmp_path / "precious.txt"
    victim.write_text("keep me\n")
    (tmp_path / "campaign.lock").symlink_to(victim)
    with pytest.raises(CampaignError, match="campaign.lock: is a symbolic link"):
        with folder_lock(tmp_path):
            pass
    assert victim.read_text() == "keep me\n"


# --- the writer: partial names, planted links, a full disk -------------------------------------
def test_the_partial_of_a_250_character_name_fits_in_255_bytes(tmp_path: Path) -> None:
    target = tmp_path / ("r" * 245 + ".json")
    partial = partial_path(target)
    assert partial.parent == tmp_path and partial.name.startswith(".")
    assert len(os.fsencode(partial.name)) <= 255
    assert partial_path(tmp_path / "run.json").name == f".run.json.partial-{os.getpid()}"
    write_atomically(target, "{}\n")
    assert entries(tmp_path) == {target.name}


def test_a_symlink_planted_at_the_partial_is_not_followed(tmp_path: Path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me\n")
    target = tmp_path / "run.json"
    partial_path(target).symlink_to(victim)
    write_atomically(target, '{"status": "SUCCESS"}\n')
    assert victim.read_text() == "keep me\n"
    assert json.loads(target.read_text()) == {"status": "SUCCESS"}
    assert entries(tmp_path) == {"victim.txt", "run.json"}


def _disk_fills_after(limit: int):
    """A stand-in for ``output_files._write_all`` that writes ``limit`` bytes, then ENOSPC."""
    def write(descriptor: int, data: bytes) -> None:
        os.write(descriptor, data[:limit])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    return write


def test_a_full_disk_is_no_space_left_and_leaves_no_partial(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "results.csv"
    target.write_text("the old file\n")
    monkeypatch.setattr(output_files, "_write_all", _disk_fills_after(10))
    with pytest.raises(NoSpaceError, match="no space left"):
        write_atomically(target, "x" * 10_000)
    with pytest.raises(NoSpaceError, match="results.csv: no space left"):
        write_rows(target, [])
    assert entries(tmp_path) == {"results.csv"}
    assert target.read_text() == "the old file\n"


def test_run_json_on_a_full_disk_exits_1_with_no_space_left(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(output_files, "_write_all", _disk_fills_after(100))
    code = cli("run", REPO / "trees" / "place_cylinder.xml", "--quiet", "--json",
               tmp_path / "run.json")
    err = capsys.readouterr().err
    assert code == 1, err
    assert "no space left" in err and "Traceback" not in err
    assert entries(tmp_path) == set()


def test_groot_on_a_full_disk_exits_1_with_no_space_left(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(output_files, "_write_all", _disk_fills_after(100))
    code = cli("nodes", "--groot", tmp_path / "nodes.xml")
    err = capsys.readouterr().err
    assert code == 1, err
    assert f"{tmp_path / 'nodes.xml'}: no space left on device" in err and "Traceback" not in err
    assert entries(tmp_path) == set()


def test_evaluate_on_a_full_disk_exits_1_and_leaves_no_partial(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(output_files, "_write_all", _disk_fills_after(10))
    code = cli("evaluate", "--out", tmp_path / "out", *EVALUATE)
    err = capsys.readouterr().err
    assert code == 1, err
    assert "results.csv: no space left on device" in err and "Traceback" not in err
    assert entries(tmp_path / "out") == {"campaign.lock"}  # no results.csv.tmp, no partial


@pytest.fixture
def full_tmpfs(tmp_path: Path) -> Iterator[Path]:
    """A 64 KiB tmpfs, filled up, where the test may mount one (root on Linux); else skip."""
    folder = tmp_path / "full"
    folder.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)],
                             capture_output=True, check=False) if shutil.which("mount") else None
    if mounted is None or mounted.returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root); the injected ENOSPC tests cover it")
    try:
        descriptor = os.open(folder / "filler", os.O_WRONLY | os.O_CREAT)
        try:
            while True:
                os.write(descriptor, b"\0" * 4096)
        except OSError as error:
            assert error.errno == errno.ENOSPC
        finally:
            os.close(descriptor)
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


def test_a_recording_on_a_full_disk_goes_into_the_json(
        tmp_path: Path, full_tmpfs: Path, capsys: pytest.CaptureFixture[str]) -> None:
    result = tmp_path / "run.json"
    code = cli("run", REPO / "trees" / "place_cylinder.xml", "--quiet", "--record",
               full_tmpfs / "run.rrd", "--json", result)
    err = capsys.readouterr().err
    assert code == 1, err
    assert "no space left" in err and "Traceback" not in err
    written = json.loads(result.read_text())
    assert written["status"] == "SUCCESS"
    assert written["recording"] is None
    assert "no space left" in written["recording_error"]
    assert entries(full_tmpfs) == {"filler"}  # the hidden partial is gone


def test_json_on_a_full_disk_exits_1_and_leaves_no_partial(
        full_tmpfs: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = cli("run", REPO / "trees" / "place_cylinder.xml", "--quiet", "--json",
               full_tmpfs / "run.json")
    err = capsys.readouterr().err
    assert code == 1, err
    assert "no space left" in err and "Traceback" not in err
    assert entries(full_tmpfs) == {"filler"}


def test_250_character_json_and_record_names_are_written(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    json_path = tmp_path / ("j" * 245 + ".json")
    record = tmp_path / ("r" * 246 + ".rrd")
    code = cli("run", REPO / "trees" / "place_cylinder.xml", "--quiet", "--json", json_path,
               "--record", record)
    err = capsys.readouterr().err
    assert code == 0, err
    assert "Traceback" not in err
    assert json.loads(json_path.read_text())["recording"] == str(record)
    assert record.stat().st_size > 0
    assert entries(tmp_path) == {json_path.name, record.name}


def test_a_name_over_255_bytes_is_refused_before_the_run(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = cli("run", REPO / "trees" / "place_cylinder.xml", "--json", tmp_path / ("j" * 256))
    err = capsys.readouterr().err
    assert code == 2 and "256 bytes" in err and "at most 255" in err, err


# --- the shared temp folder is not used; the per-user cache is checked -------------------------
def _run_in(env_changes: dict[str, str], out: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1", **env_changes}
    return subprocess.run([sys.executable, "-m", "placing_bt.commands.cli", "run",
                           str(REPO / "trees" / "place_cylinder.xml"), "--quiet", "--json",
                           str(out / "run.json"), "--record", str(out / "run.rrd")],
                          env=env, capture_output=True, text=True, check=False, timeout=600)


def test_a_trial_writes_nothing_outside_its_outputs_and_the_cache(tmp_path: Path) -> None:
    temp, cache, out = (tmp_path / name for name in ("tmp", "cache", "out"))
    for folder in (temp, out):
        folder.mkdir()
    done = _run_in({"TMPDIR": str(temp), "PLACING_BT_CACHE": str(cache)}, out)
    assert done.returncode == 0, done.stderr
    assert entries(temp) == set()
    assert entries(out) == {"run.json", "run.rrd"}
    assert [p.name for p in cache.iterdir()][0].startswith("tiago_myrmex_")
    assert cache.stat().st_mode & 0o777 == 0o700


def test_inject_without_out_writes_nothing_to_the_temp_folder(tmp_path: Path) -> None:
    temp, cache = tmp_path / "tmp", tmp_path / "cache"
    temp.mkdir()
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1", "TMPDIR": str(temp),
           "PLACING_BT_CACHE": str(cache)}
    done = subprocess.run([sys.executable, "-m", "placing_bt.commands.cli", "inject",
                           str(REPO / "trees" / "place_with_recovery.xml"), str(PLAN), "--quiet"],
                          env=env, capture_output=True, text=True, check=False, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "PASS" in done.stdout
    assert entries(temp) == set()
    assert not [p for p in cache.iterdir() if p.name.startswith("inject-")]  # scratch removed


def test_a_trial_runs_with_a_temp_folder_nothing_can_be_written_to(tmp_path: Path) -> None:
    unusable = tmp_path / "not-a-folder"
    unusable.write_text("TMPDIR names a file: nothing can be created under it\n")
    out = tmp_path / "out"
    out.mkdir()
    done = _run_in({"TMPDIR": str(unusable), "PLACING_BT_CACHE": str(tmp_path / "cache")}, out)
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "run.json").read_text())["status"] == "SUCCESS"


def test_a_tampered_or_planted_cached_urdf_is_rewritten(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from sim_world.tiago import build_urdf_text, robot_urdf

    monkeypatch.setenv("PLACING_BT_CACHE", str(tmp_path / "cache"))
    expected = build_urdf_text().encode()
    path = robot_urdf()
    assert path.parent == tmp_path / "cache" and path.read_bytes() == expected
    path.write_text('<robot name="x"><link name="base_link"/></robot>\n')  # one link
    assert robot_urdf().read_bytes() == expected
    victim = tmp_path / "victim.urdf"
    victim.write_text("keep me\n")
    path.unlink()
    path.symlink_to(victim)  # a link planted at the cached name
    assert robot_urdf() == path and not path.is_symlink()
    assert path.read_bytes() == expected and victim.read_text() == "keep me\n"


def test_a_cache_folder_of_another_kind_is_refused(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real)
    monkeypatch.setenv("PLACING_BT_CACHE", str(link))
    with pytest.raises(output_files.IsASymlink, match="not a folder"):
        output_files.cache_dir()


# --- workers -----------------------------------------------------------------------------------
@pytest.mark.parametrize("command", ["evaluate", "collect"])
def test_workers_above_64_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      command: str) -> None:
    extra = ["--objects", "cylinder"] if command == "collect" else []
    code = cli(command, "--workers", "1000", "--out", tmp_path / "out", *extra)
    err = capsys.readouterr().err
    assert code == 2 and "--workers" in err and "[1, 64]" in err, err
    assert not (tmp_path / "out").exists()


def test_workers_above_the_cores_warn(capsys: pytest.CaptureFixture[str]) -> None:
    cores = default_workers()
    check_executor_options(argparse.Namespace(workers=cores + 1, address=None,
                                              executor="pool"))
    assert f"--workers {cores + 1} is more than the {cores} cores" in capsys.readouterr().err
    check_executor_options(argparse.Namespace(workers=cores, address=None, executor="pool"))
    assert capsys.readouterr().err == ""
