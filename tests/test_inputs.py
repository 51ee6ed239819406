"""Bad input at the boundary: exit 2, the option or file:line named, no traceback, no file.

One test per case of the hardening issue (bad ports and options, output paths, tree files that
are not files or too large, includes from outside the tree folders). Each checks the exit code,
that stderr carries the message and no traceback, and exactly which files exist afterwards.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from placing_bt.commands.cli import main

TREES = Path(__file__).resolve().parents[1] / "trees"
CYLINDER = str(TREES / "place_cylinder.xml")


def cli(*args: str) -> int:
    """``placing-bt ARGS`` in-process; argparse's own exits become their code."""
    try:
        return main(list(args))
    except SystemExit as exit_:
        return int(exit_.code or 0)


def files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def refused(capsys: pytest.CaptureFixture[str], code: int, *expected: str) -> str:
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    for text in expected:
        assert text in err, err
    return err


# --- ports: ranges with unit and allowed range, catalogue and pose names, seeds -------------------
@pytest.mark.parametrize("setting,expected", [
    ("threshold=0", ["threshold", "(0.0025, 1]", "pad-mean activation"]),
    ("threshold=0.002", ["threshold", "(0.0025, 1]"]),
    ("speed=0", ["speed", "(0, 0.07] m/s"]),
    ("speed=-0.01", ["speed", "m/s"]),
    ("object=anvil", ["object", "unknown object 'anvil'", "cylinder"]),
    ("arm_pose=99", ["arm_pose", "unknown placing pose '99'", "0.."]),
    ("in_hand_deg=720", ["in_hand_deg", "[-75, 75] deg"]),
    ("seed=-1", ["seed", "[0, 4294967295]"]),
    ("descend_until_contact.timeout=0", ["timeout", "(0, 600] s"]),
    ("estimate_placing_normal.frames=0", ["frames", "[1, 1000]"]),
    ("open_gripper.opening=0.2", ["opening", "(0, 0.045] m"]),
])
def test_out_of_range_port_exits_2_at_load(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                           setting: str, expected: list[str]) -> None:
    out, rrd = tmp_path / "r.json", tmp_path / "r.rrd"
    code = cli("run", CYLINDER, "--set", setting, "--json", str(out), "--record", str(rrd),
               "--quiet")
    refused(capsys, code, *expected)
    assert files(tmp_path) == set()


def test_in_range_values_still_load() -> None:
    from placing_bt.commands.trial import TrialSpec, load

    loaded = load(TrialSpec(tree=Path(CYLINDER), ports={"threshold": "0.003", "speed": "0.07",
                                                        "arm_pose": "4", "in_hand_deg": "-75",
                                                        "object": "tabasco"}))
    assert loaded.ports["threshold"][1] == 0.003


# --- options -------------------------------------------------------------------------------------
@pytest.mark.parametrize("option,value,expected", [
    ("--seed", "-1", ["--seed", "[0, 4294967295]"]),
    ("--seed", "x", ["--seed", "not an int"]),
    ("--max-sim-time", "nan", ["--max-sim-time", "(0, 3600] s"]),
    ("--max-sim-time", "0", ["--max-sim-time", "(0, 3600] s"]),
    ("--max-sim-time", "-5", ["--max-sim-time"]),
    ("--max-sim-time", "inf", ["--max-sim-time"]),
])
def test_bad_option_exits_2_naming_it(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      option: str, value: str, expected: list[str]) -> None:
    code = cli("run", CYLINDER, option, value, "--json", str(tmp_path / "r.json"), "--quiet")
    refused(capsys, code, *expected)
    assert files(tmp_path) == set()


# --- output paths ---------------------------------------------------------------------------------
def test_json_on_a_directory_is_refused(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "d").mkdir()
    code = cli("run", CYLINDER, "--json", str(tmp_path / "d"), "--quiet")
    refused(capsys, code, "--json", "is a directory")
    assert files(tmp_path) == {"d"}


@pytest.mark.parametrize("option", ["--json", "--record"])
def test_unwritable_output_is_refused_before_the_run(tmp_path: Path, option: str,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    # root writes through permissions: a read-only mount is unwritable for it too
    folder = Path("/proc/sys") if os.geteuid() == 0 else locked
    try:
        code = cli("run", CYLINDER, option, str(folder / "out"), "--quiet")
        refused(capsys, code, option, "not writable")
        assert files(tmp_path) == {"locked"}
    finally:
        locked.chmod(0o700)


def test_missing_output_folder_is_refused(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    code = cli("run", CYLINDER, "--record", str(tmp_path / "no" / "run.rrd"), "--quiet")
    refused(capsys, code, "--record", "does not exist")
    assert files(tmp_path) == set()


def test_record_and_json_on_the_same_file_are_refused(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    same = str(tmp_path / "out")
    code = cli("run", CYLINDER, "--record", same, "--json", same, "--quiet")
    refused(capsys, code, "--json", "the same file as --record")
    assert files(tmp_path) == set()


def test_json_over_the_tree_file_is_refused(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    tree = tmp_path / "tree.xml"
    text = (TREES / "place_cylinder.xml").read_text().replace('path="lib/place.xml"',
                                                              f'path="{TREES}/lib/place.xml"')
    tree.write_text(text)
    code = cli("run", str(tree), "--json", str(tree), "--quiet")
    refused(capsys, code, "--json", "is an input of this command")
    assert tree.read_text() == text and files(tmp_path) == {"tree.xml"}


def test_groot_output_on_a_directory_is_refused(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    code = cli("nodes", "--groot", str(tmp_path))
    refused(capsys, code, "--groot", "is a directory")
    assert files(tmp_path) == set()


# --- tree files: regular files, a size cap, linear loading ----------------------------------------
def test_device_is_not_a_tree_file(capsys: pytest.CaptureFixture[str]) -> None:
    code = cli("run", "/dev/zero", "--quiet")
    refused(capsys, code, "/dev/zero", "not a regular file")


def test_directory_is_not_a_tree_file(tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    code = cli("run", str(tmp_path), "--quiet")
    refused(capsys, code, "cannot read tree file", "Is a directory")


def test_fifo_is_refused_without_blocking(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    fifo = tmp_path / "tree.xml"
    os.mkfifo(fifo)
    code = cli("run", str(fifo), "--quiet")
    refused(capsys, code, "not a regular file")


def test_tree_file_over_the_size_cap_is_refused(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    from py_trees_btcpp.trees import TREE_FILE_MAX_BYTES

    big = tmp_path / "big.xml"
    big.write_bytes(b"<root/>" + b" " * TREE_FILE_MAX_BYTES)
    code = cli("run", str(big), "--quiet")
    refused(capsys, code, "big.xml", "larger than the 4 MiB allowed")


def test_16000_unnamed_siblings_load_with_unique_names(tmp_path: Path) -> None:
    """The worst case of the sibling naming (it was quadratic): 16,000 nodes, one parent.
    An explicit name that looks like a generated one is kept and skipped by the numbering."""
    from placing_bt.commands.bench import generated_tree_xml
    from placing_bt.tree_files import load_tree

    text = generated_tree_xml(16_000).replace("<AlwaysSuccess/>",
                                              '<AlwaysSuccess name="AlwaysSuccess_3"/>', 1)
    path = tmp_path / "big.xml"
    path.write_text(text)
    loaded = load_tree(path)
    names = [child.name for child in loaded.root.children]
    assert len(names) == 15_999 == len(set(names))
    assert names[:4] == ["AlwaysSuccess_3", "AlwaysSuccess", "AlwaysSuccess_2",
                         "AlwaysSuccess_4"]
    assert names[-1] == "AlwaysSuccess_15999"


# --- includes: relative to the including file, inside the tree folders ----------------------------
def _including(folder: Path, target: str) -> Path:
    tree = folder / "main.xml"
    tree.write_text(f'<root BTCPP_format="4" main_tree_to_execute="Main">\n'
                    f'  <include path="{target}"/>\n'
                    '  <BehaviorTree ID="Main"><SubTree ID="Lib"/></BehaviorTree>\n</root>\n')
    return tree


def _library(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "lib.xml").write_text('<root BTCPP_format="4">\n  <BehaviorTree ID="Lib">'
                                    '<AlwaysSuccess/></BehaviorTree>\n</root>\n')


def test_include_outside_the_tree_folder_is_refused(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    _library(tmp_path / "elsewhere")
    (tmp_path / "trees").mkdir()
    tree = _including(tmp_path / "trees", "../elsewhere/lib.xml")
    code = cli("run", str(tree), "--quiet")
    refused(capsys, code, "main.xml:2", "outside the tree folders", "--tree-path")


def test_include_via_a_symlink_out_of_the_folder_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _library(tmp_path / "elsewhere")
    (tmp_path / "trees").mkdir()
    (tmp_path / "trees" / "lib.xml").symlink_to(tmp_path / "elsewhere" / "lib.xml")
    code = cli("run", str(_including(tmp_path / "trees", "lib.xml")), "--quiet")
    refused(capsys, code, "outside the tree folders")


def test_include_from_a_tree_path_folder_loads(tmp_path: Path) -> None:
    from placing_bt.tree_files import load_tree

    _library(tmp_path / "elsewhere")
    (tmp_path / "trees").mkdir()
    tree = _including(tmp_path / "trees", "../elsewhere/lib.xml")
    loaded = load_tree(tree, search_path=[tmp_path / "elsewhere"])
    assert loaded.tree_id == "Main"


def test_shipped_library_includes_still_load() -> None:
    """trees/household/lib/place_at.xml includes ../../lib/place.xml: the shipped folder."""
    from placing_bt.commands.trial import TrialSpec, load

    assert load(TrialSpec(tree=TREES / "household" / "tidy_table.xml")).tree_id


# --- object files ---------------------------------------------------------------------------------
def test_object_file_mesh_outside_its_folder_is_refused(tmp_path: Path) -> None:
    from sim_world.objects import ObjectFileError, read_object_file, write_box_mesh

    write_box_mesh(tmp_path / "box.obj", (0.05, 0.05, 0.15))
    (tmp_path / "objects").mkdir()
    entry = tmp_path / "objects" / "mesh.toml"
    entry.write_text('[[object]]\nname = "m"\nshape = "mesh"\nmesh = "../box.obj"\n'
                     "size = [0.05, 0.05, 0.15]\nmass = 0.25\nfriction = 1.0\n")
    with pytest.raises(ObjectFileError, match="outside the object file's folder"):
        read_object_file(entry)


def test_a_device_is_not_an_object_file() -> None:
    from sim_world.objects import ObjectFileError, read_object_file

    with pytest.raises(ObjectFileError, match="not a regular file"):
        read_object_file("/dev/zero")
