"""The import arrows, read from the source: commands -> executive core -> Robot protocol.

The application commands live in ``placing_bt.commands``; nothing below them (the executive
core, the protocol, ``sim_world``) imports them. No module of the executive core imports
``sim_world`` or ``pybullet`` (not even inside a function), and no two modules of the project
import each other. The commands that drive the simulator on purpose (the CLI, the benchmarks,
the evaluation campaign) are the only ones allowed to name it.
``tests/test_kinematic_robot.py`` checks the same at run time, with both made unimportable.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = ("placing_bt.commands",)
SIMULATOR = ("sim_world", "pybullet", "pybullet_data", "pybullet_utils")
# Cycles that exist and are waiting for their owner to split them (each one named here is a
# debt, not a licence: the test fails on any other).
KNOWN_CYCLES = {
    ("placing_bt.estimation.dataset", "placing_bt.estimation.shards"),  # read_sharded (lazy)
}


def _modules() -> dict[str, Path]:
    found = {}
    for package in ("placing_bt", "sim_world"):
        for path in (ROOT / package).rglob("*.py"):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            found[name.removesuffix(".__init__")] = path
    return found


def _imports(path: Path) -> set[str]:
    """Every module named by an import statement anywhere in the file (typing-only ones too)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def _is_command(module: str) -> bool:
    return any(module == c or module.startswith(c + ".") for c in COMMANDS)


def test_the_core_never_imports_the_simulator() -> None:
    offenders = {}
    for module, path in _modules().items():
        if not module.startswith("placing_bt") or _is_command(module):
            continue
        sim = sorted(name for name in _imports(path) if name.split(".")[0] in SIMULATOR)
        if sim:
            offenders[module] = sim
    assert offenders == {}


def test_nothing_below_the_commands_imports_them() -> None:
    offenders = {}
    for module, path in _modules().items():
        if _is_command(module):
            continue
        named = sorted(name for name in _imports(path) if _is_command(name))
        if named:
            offenders[module] = named
    assert offenders == {}


def test_every_command_module_lives_in_the_commands_package() -> None:
    """A module that builds an argparse sub-command is an application command."""
    stray = sorted(module for module, path in _modules().items()
                   if module.startswith("placing_bt") and not _is_command(module)
                   and ".add_parser(" in path.read_text())
    assert stray == []


def test_no_two_modules_import_each_other() -> None:
    modules = _modules()
    edges = {m: {n for n in _imports(p) if n in modules and n != m} for m, p in modules.items()}
    mutual = sorted({tuple(sorted((a, b))) for a in edges for b in edges[a]
                     if a in edges[b] and not (a.startswith(b + ".") or b.startswith(a + "."))})
    assert [pair for pair in mutual if pair not in KNOWN_CYCLES] == []


# --------------------------------------------------------------------------- the README's table
LISTED_FILES = {"docs": "*.md", "tools": "*.py"}  # data folders whose every file is named


def _layout_rows() -> dict[str, str]:
    """The README's Layout table: {folder: its cell}."""
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Layout\n", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        match = re.match(r"^\| `([\w/.-]+/)` \| (.*) \|$", line)
        if match:
            rows[match.group(1)] = match.group(2)
    return rows


def _named(cell: str, suffix: str) -> set[str]:
    return {name for name in re.findall(r"`([^`]+)`", cell) if name.endswith(suffix)
            and "/" not in name}


def test_the_layout_table_has_a_row_for_every_package_and_names_its_modules() -> None:
    rows = _layout_rows()
    packages = sorted({path.parent for top in ("placing_bt", "py_trees_btcpp")
                       for path in (ROOT / top).rglob("__init__.py")} | {ROOT / "sim_world"})
    for package in packages:
        folder = f"{package.relative_to(ROOT).as_posix()}/"
        assert folder in rows, f"README Layout: no row for {folder}"
        modules = {path.name for path in package.glob("*.py") if path.name != "__init__.py"}
        named = _named(rows[folder], ".py")
        assert named == modules, (f"README Layout, row {folder}: missing "
                                  f"{sorted(modules - named)}, gone {sorted(named - modules)}")


def test_every_folder_of_the_layout_table_exists_and_its_files_are_named() -> None:
    rows = _layout_rows()
    for folder, cell in rows.items():
        assert (ROOT / folder).is_dir(), f"README Layout names {folder}, which is gone"
        for sub in re.findall(r"`([\w/]+/)`", cell):
            if sub.startswith(folder):
                assert (ROOT / sub).is_dir(), f"README Layout names {sub}, which is gone"
    for folder, pattern in LISTED_FILES.items():
        files = {path.name for path in (ROOT / folder).glob(pattern)}
        named = _named(rows[f"{folder}/"], pattern[1:])
        assert named == files, (f"README Layout, row {folder}/: missing "
                                f"{sorted(files - named)}, gone {sorted(named - files)}")
    data = {path.relative_to(ROOT).as_posix() + "/" for top in ("trees", "models", "faults")
            for path in [ROOT / top, *(ROOT / top).rglob("*")] if path.is_dir()}
    mentioned = set(rows) | {sub for cell in rows.values()
                             for sub in re.findall(r"`([\w/]+/)`", cell)}
    assert data <= mentioned, f"README Layout misses {sorted(data - mentioned)}"
