"""Inputs a user having a bad day gives: each one exits 2 with a message that names the file
(and line) or option and says what is allowed, with no traceback and no file left behind.

Duplicate objects for ``collect``, two rows of one trial in results.csv, weights of the wrong
dtype, integers too large for a float, files nested thousands of levels deep, a corrupt
campaign.json, binary bytes in results.csv, absurd or broken mesh files, and a fault plan's
bad ``set`` values, blamed on the plan's own line.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from placing_bt.commands.cli import main
from placing_bt.estimation import EstimatorError
from placing_bt.estimation.placenet import load_placenet
from sim_world import snapshot
from sim_world.objects import write_box_mesh

REPO = Path(__file__).resolve().parents[1]
CYLINDER = str(REPO / "trees" / "place_cylinder.xml")
SMOKE_ARGS = ["--objects", "cylinder", "--methods", "oracle", "--arm-poses", "1",
              "--in-hand-angles", "-40", "15", "40", "--seed", "3", "--quiet"]
HUGE = "1" + "0" * 400
ROW = "cylinder,oracle,0,-40,0,1,True,0.0,,10.2,1.0,realistic\n"
HEADER = ("object,method,arm_pose,in_hand_deg,repeat,seed,success,angular_error_rad,"
          "failure_reason,sim_time_s,wall_time_s,sensor\n")


def cli(*args: str) -> int:
    try:
        return main(list(args))
    except SystemExit as exit_:
        return int(exit_.code or 0)


def refused(capsys: pytest.CaptureFixture[str], code: int, *expected: str) -> str:
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err and "Error:" not in err.replace("error:", ""), err
    for text in expected:
        assert text in err, err
    return err


# --- F13: collect --objects cylinder,cylinder ----------------------------------------------
def test_collect_refuses_an_object_named_twice(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    code = cli("collect", "--objects", "cylinder,cuboid, cylinder", "--samples-per-object", "1",
               "--out", str(tmp_path / "data"))
    refused(capsys, code, "--objects names 'cylinder' more than once")
    assert not (tmp_path / "data").exists()


# --- F14, F16: results.csv and campaign.json ------------------------------------------------
def test_two_rows_of_one_trial_are_refused_naming_both_lines(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    results = tmp_path / "results.csv"
    text = HEADER + ROW + ROW.replace(",-40,", ",15,") + ROW.replace("True,0.0", "False,0.5")
    results.write_text(text)
    code = cli("evaluate", *SMOKE_ARGS, "--out", str(tmp_path))
    refused(capsys, code, f"{results}: lines 2 and 4 are both the trial object=cylinder, "
                          "method=oracle, arm_pose=0, in_hand_deg=-40, repeat=0, seed=1")
    assert results.read_text() == text  # nothing rewritten


@pytest.mark.parametrize("garbage,expected", [
    (b"\xff\xfe\x00binary", "is not UTF-8 text"),
    (b"cylinder,oracle,0,15,0,1,True,0.0,\x00,1.0,1.0,realistic\n", ":3: a NUL byte"),
    (b'cylinder,oracle,0,15,0,1,True,0.0,"' + b"x" * 200_000 + b'\n', "not a CSV row"),
])
def test_binary_bytes_in_results_csv_are_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], garbage: bytes,
        expected: str) -> None:
    results = tmp_path / "results.csv"
    results.write_bytes(HEADER.encode() + ROW.encode() + garbage)
    code = cli("evaluate", *SMOKE_ARGS, "--out", str(tmp_path))
    refused(capsys, code, str(results), expected)


@pytest.mark.parametrize("text,expected", [
    ('{"seed": 3, "trees": ', "not JSON (line 1, column 22"),
    ("[1, 2]", "a JSON list, not an object"),
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ('{"seed": 3, "weights": {"placenet-tactile": "x"}}', "'weights' is not a table"),
])
def test_a_corrupt_campaign_json_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            text: str, expected: str) -> None:
    (tmp_path / "campaign.json").write_text(text)
    code = cli("evaluate", *SMOKE_ARGS, "--out", str(tmp_path))
    refused(capsys, code, f"{tmp_path / 'campaign.json'}: {expected}", "use a new --out")
    assert (tmp_path / "campaign.json").read_text() == text


# --- F17b: weights of the wrong dtype -------------------------------------------------------
def test_int64_weights_are_refused_naming_the_tensor(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    payload = torch.load(REPO / "models" / "placenet-tactile.pt", weights_only=True)
    name = next(k for k, v in payload["state_dict"].items() if v.is_floating_point())
    payload["state_dict"][name] = payload["state_dict"][name].round().long()
    weights = tmp_path / "int.pt"
    torch.save(payload, weights)
    with pytest.raises(EstimatorError, match=f"tensor '{name}' is int64, the network's is "
                                             "float32"):
        load_placenet(weights)
    code = cli("run", CYLINDER, "--set", "method=placenet-tactile", "--set",
               f"weights={weights}", "--json", str(tmp_path / "r.json"))
    refused(capsys, code, str(weights), "int64")
    assert not (tmp_path / "r.json").exists()


# --- F15: integers too large for a float ----------------------------------------------------
@pytest.mark.parametrize("args,expected", [
    (["run", CYLINDER, "--seed", HUGE], "argument --seed: an integer of about 401 digits is "
                                        "outside the allowed range [0, 4294967295]"),
    (["run", CYLINDER, "--set", f"seed={HUGE}"], "an integer of about 401 digits is outside "
                                                 "the allowed range [0, 4294967295]"),
    (["evaluate", *SMOKE_ARGS, "--workers", HUGE, "--out", "unused"],
     "argument --workers: an integer of about 401 digits is outside the allowed range"),
])
def test_huge_integers_are_out_of_range(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                        args: list[str], expected: str,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    refused(capsys, cli(*args), expected)
    assert list(tmp_path.iterdir()) == []


# --- F16: nested thousands deep; F17c: a plan's own values at its own line -------------------
def plan_text(extra: str = "") -> str:
    return (f'[plan]\nname = "p"\n{extra}\n[[fault]]\ntarget = "solve_ik"\n'
            'inject = "ik_no_solution"\n\n[expect]\nstatus = "FAILURE"\n')


def test_a_plan_nested_3000_deep_is_refused(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    plan = tmp_path / "deep.toml"
    plan.write_text(plan_text("description = " + "[" * 3000 + "]" * 3000))
    code = cli("inject", CYLINDER, str(plan), "--out", str(tmp_path / "out"))
    refused(capsys, code, f"{plan}:1:", "nested too deeply")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("table", ["[plan.set]\nin_hand_deg = inf\n",
                                   "set = { in_hand_deg = inf }\n"])
def test_a_plans_inf_is_blamed_on_the_plans_line(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str],
                                                 table: str) -> None:
    plan = tmp_path / "inf.toml"
    text = plan_text().replace('name = "p"\n', f'name = "p"\n{table}')
    plan.write_text(text)
    line = text.splitlines().index(next(x for x in text.splitlines() if "inf" in x)) + 1
    code = cli("inject", CYLINDER, str(plan), "--out", str(tmp_path / "out"))
    err = refused(capsys, code, f"{plan}:{line}: set.in_hand_deg: inf is not a finite number")
    assert "--set" not in err and "place_cylinder.xml" not in err
    assert not (tmp_path / "out").exists()


def test_a_plans_out_of_range_values_are_blamed_on_its_line_and_leave_no_folder(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plan = tmp_path / "wide.toml"
    plan.write_text(plan_text().replace(
        'name = "p"\n', 'name = "p"\nset = { in_hand_deg = 500, "handover.offset" = 7 }'))
    code = cli("inject", CYLINDER, str(plan), "--out", str(tmp_path / "new" / "out"))
    err = refused(capsys, code,
                  f"(set at {plan}:3): 500 is outside the allowed range [-75, 75] deg",
                  f"{plan}:3: set.handover.offset = 7: port 'offset' (float): 7 m is outside")
    assert "--set" not in err
    assert list(tmp_path.iterdir()) == [plan]  # the --out folders it made are gone again


# --- F16: object files and meshes -----------------------------------------------------------
def snapshot_refuses(tmp_path: Path, capsys: pytest.CaptureFixture[str], entry: str,
                     *expected: str) -> None:
    objects = tmp_path / "objects.toml"
    objects.write_text(entry)
    code = snapshot.main(["--object", "thing", "--objects-file", str(objects),
                          "--out", str(tmp_path / "snap.npz")])
    refused(capsys, code, str(objects), *expected)
    assert not (tmp_path / "snap.npz").exists()


def mesh_entry(mesh: str) -> str:
    return ('[[object]]\nname = "thing"\nshape = "mesh"\n'
            f'mesh = "{mesh}"\nsize = [0.05, 0.05, 0.15]\nmass = 0.25\nfriction = 1.0\n')


def test_an_object_file_nested_3000_deep_is_refused(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    snapshot_refuses(tmp_path, capsys, '[[object]]\nname = "thing"\ncolour = '
                     + "[" * 3000 + "]" * 3000 + "\n", "nested too deeply")


def test_a_900k_character_mesh_path_is_refused(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    snapshot_refuses(tmp_path, capsys, mesh_entry("a" * 900_000),
                     "a path of 900000 characters; at most 4096")


def test_a_mesh_name_too_long_for_the_file_system_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    snapshot_refuses(tmp_path, capsys, mesh_entry("m" * 300 + ".obj"), "cannot read it")


@pytest.mark.parametrize("content,expected", [
    (b"", "0 vertices and 0 faces"),
    (b"\x89PNG\r\n\x1a\n\x00\x00garbage", "not text"),
    (b"hello world\nthis is not a mesh\n", "0 vertices and 0 faces"),
    (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", "line 4: a face needs at least three indices"),
    (b"v 0 0 nan\n", "line 1: a vertex needs three finite numbers"),
])
def test_an_empty_or_garbage_obj_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            content: bytes, expected: str) -> None:
    (tmp_path / "thing.obj").write_bytes(content)
    snapshot_refuses(tmp_path, capsys, mesh_entry("thing.obj"),
                     "not a usable Wavefront .obj mesh", expected)


def test_a_real_mesh_still_loads(tmp_path: Path) -> None:
    from sim_world.objects import read_object_file

    write_box_mesh(tmp_path / "thing.obj", (0.05, 0.05, 0.15))
    (tmp_path / "objects.toml").write_text(mesh_entry("thing.obj"))
    (spec,) = read_object_file(tmp_path / "objects.toml")
    assert spec.mesh == (tmp_path / "thing.obj").resolve()
