"""The shipped data (placing_bt.shipped) and the commands around it: trees by name, --version,
the package list of pyproject.toml, PyBullet's banner.

The wheel itself is built, installed in a clean venv and run from an empty folder by .ci/run.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from placing_bt import shipped
from placing_bt.commands.cli import main
from placing_bt.commands.fault_suite import SUITE
from placing_bt.estimation import default_weights

ROOT = Path(__file__).resolve().parents[1]


def test_the_checkout_ships_its_top_level_folders() -> None:
    assert shipped.checkout() == ROOT
    for kind in shipped.KINDS:
        assert shipped.folder(kind) == ROOT / kind
    assert SUITE == ROOT / "faults" and len(list(SUITE.glob("*.toml"))) >= 40
    assert default_weights("placenet-tactile") == ROOT / "models" / "placenet-tactile.pt"
    with pytest.raises(ValueError, match="kinds: trees, models, faults"):
        shipped.folder("poses")


def test_every_tree_file_has_a_name_of_its_own() -> None:
    files = sorted((ROOT / "trees").rglob("*.xml"))
    assert len({path.stem for path in files}) == len(files), "two tree files share a name"
    assert sorted(shipped.trees().values()) == files
    assert shipped.trees()["place"] == ROOT / "trees" / "lib" / "place.xml"


def test_a_name_is_a_shipped_tree_unless_the_working_folder_has_that_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert shipped.tree_argument("place_cylinder") == ROOT / "trees" / "place_cylinder.xml"
    assert shipped.tree_argument("tidy_table") == ROOT / "trees" / "household" / "tidy_table.xml"
    # a path, a file name with a suffix or an unknown name stays what it says
    assert shipped.tree_argument("place_cylinder.xml") == Path("place_cylinder.xml")
    assert shipped.tree_argument("lib/place") == Path("lib/place")
    assert shipped.tree_argument("plaec") == Path("plaec")
    (tmp_path / "place_cylinder").write_text("mine")
    assert shipped.tree_argument("place_cylinder") == Path("place_cylinder")


def test_run_takes_a_shipped_name_and_a_users_file_wins(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
        ) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["nodes", "--groot", "model.xml", "place_safe"]) == 0
    assert 'SubTree ID="PlaceSafe"' in (tmp_path / "model.xml").read_text()
    (tmp_path / "place_cylinder").write_text(
        '<root BTCPP_format="4"><BehaviorTree ID="Mine"><AlwaysFailure/></BehaviorTree></root>')
    assert main(["run", "place_cylinder", "--quiet", "--json", "r.json"]) == 1
    result = json.loads((tmp_path / "r.json").read_text())
    assert result["failure_reason"] == "AlwaysFailure: AlwaysFailure"  # mine, not the shipped
    assert main(["run", "plaec", "--quiet"]) == 2
    assert "plaec" in capsys.readouterr().err


def test_trees_lists_every_shipped_tree(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["trees"]) == 0
    lines = capsys.readouterr().out.splitlines()
    listed = {line.split()[0]: line.split()[1] for line in lines}
    assert listed == {name: shipped.shown(path) for name, path in shipped.trees().items()}
    assert listed["place_cylinder"] == "trees/place_cylinder.xml"
    assert listed["place_at"] == "trees/household/lib/place_at.xml"


def test_version_is_the_installed_distributions(capsys: pytest.CaptureFixture[str]) -> None:
    from importlib import metadata

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"placing-bt {metadata.version('placing-bt')}"


def _source_packages() -> set[str]:
    return {".".join(init.parent.relative_to(ROOT).parts)
            for package in ("placing_bt", "py_trees_btcpp", "sim_world", "placing_ros2")
            for init in (ROOT / package).rglob("__init__.py")}


def test_pyproject_lists_every_package_and_maps_every_data_folder() -> None:
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(setuptools["packages"])
    mapped = setuptools["package-dir"]
    assert mapped == {f"placing_bt.shipped.{kind}": kind for kind in shipped.KINDS}
    data = {f"placing_bt.shipped.{'.'.join(folder.relative_to(ROOT).parts)}"
            for kind in shipped.KINDS
            for folder in [ROOT / kind, *(p for p in (ROOT / kind).rglob("*") if p.is_dir())]
            if "__pycache__" not in folder.parts}
    assert listed == _source_packages() | data
    suffixes = {p.suffix for kind in shipped.KINDS for p in (ROOT / kind).rglob("*.*")}
    patterns = {pattern for globs in setuptools["package-data"].values() for pattern in globs}
    assert {f"*{suffix}" for suffix in suffixes} <= patterns, "a data file type not shipped"


def test_no_command_prints_pybullets_banner() -> None:
    code = ("from sim_world.world import SimWorld\n"
            "world = SimWorld(seed=0)\nworld.close()\nprint('done')")
    process = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             cwd=ROOT, check=True)
    assert process.stdout == "done\n"
    assert "pybullet build time" not in process.stderr and "argv[0]" not in process.stderr
