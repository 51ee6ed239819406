"""The import arrows, read from the source: commands -> executive core -> Robot protocol.

The application commands live in ``placing_bt.commands``; nothing below them (the executive
core, the protocol, ``sim_world``) imports them. No module of the executive core imports
``sim_world`` or ``pybullet`` (not even inside a function), the module graph has no cycle,
and no module imports another's ``_private`` name. The engine, ``py_trees_btcpp``, imports
nothing but the standard library, py_trees and lxml. The commands that drive the simulator
on purpose (the CLI, the benchmarks, the evaluation campaign) are the only ones allowed to
name it.
``tests/test_kinematic_robot.py`` checks the same at run time, with both made unimportable.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = ("placing_bt.commands",)
SIMULATOR = ("sim_world", "pybullet", "pybullet_data", "pybullet_utils")
PROJECT = ("placing_bt", "py_trees_btcpp", "sim_world", "placing_ros2")
ENGINE = "py_trees_btcpp"
ENGINE_MAY_IMPORT = {"py_trees", "lxml", ENGINE}


def _modules(packages: tuple[str, ...] = ("placing_bt", "sim_world")) -> dict[str, Path]:
    found = {}
    for package in packages:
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


# ------------------------------------------------------------------------ the import graph
def _resolve(module: str, path: Path, node: ast.ImportFrom) -> str:
    """The absolute module an ``ImportFrom`` names (relative imports resolved)."""
    if not node.level:
        return node.module or ""
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    base = package[:len(package) - (node.level - 1)]
    return ".".join([*base, *([node.module] if node.module else [])])


def _known(name: str, modules: dict[str, Path]) -> str | None:
    """The project module ``name`` is or lies in (the longest known prefix)."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def _edges(module: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules ``module`` imports: every import statement anywhere in the file
    (in functions, under TYPE_CHECKING), ``from pkg import mod`` as ``pkg.mod``, and the
    constant argument of ``importlib.import_module``."""
    named: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            named.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, path, node)
            for alias in node.names:
                full = f"{base}.{alias.name}"
                named.add(full if full in modules else base)
        elif (isinstance(node, ast.Call) and ast.unparse(node.func).endswith("import_module")
              and node.args and isinstance(node.args[0], ast.Constant)):
            named.add(str(node.args[0].value))
    return {known for name in named if (known := _known(name, modules)) not in (None, module)}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_the_module_graph_has_no_cycle() -> None:
    """Counting package <-> submodule imports and ``import_module("...")`` literals."""
    modules = _modules(PROJECT)
    graph = {module: _edges(module, path, modules) for module, path in modules.items()}
    assert graph["placing_bt.tree_files"] >= {"placing_bt.behaviours"}  # import_module
    assert _cycles(graph) == []


def test_the_engine_imports_only_the_standard_library_py_trees_and_lxml() -> None:
    offenders = {}
    for module, path in _modules((ENGINE,)).items():
        outside = sorted(name for name in _imports(path)
                         if name.split(".")[0] not in ENGINE_MAY_IMPORT | sys.stdlib_module_names)
        if outside:
            offenders[module] = outside
    assert offenders == {}


def _private_imports(module: str, path: Path, modules: dict[str, Path]) -> list[str]:
    """``from other import _name`` and ``other._name`` (``other`` bound by an import) where
    ``other`` is another project module."""
    found = []
    bound: dict[str, str] = {}  # local name -> the project module it is bound to
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in modules:
                    bound[alias.asname or alias.name.split(".")[0]] = (
                        alias.name if alias.asname else alias.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, path, node)
            for alias in node.names:
                full = f"{base}.{alias.name}"
                if full in modules:
                    bound[alias.asname or alias.name] = full
                elif (_is_private(alias.name) and _known(base, modules) not in (None, module)):
                    found.append(f"{module}:{node.lineno} imports {base}.{alias.name}")
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _is_private(node.attr):
            chain, value = [], node.value
            while isinstance(value, ast.Attribute):
                chain.append(value.attr)
                value = value.value
            if isinstance(value, ast.Name) and value.id in bound:
                owner = ".".join([bound[value.id], *reversed(chain)])
                if owner in modules and owner != module:
                    found.append(f"{module}:{node.lineno} uses {owner}.{node.attr}")
    return found


def _is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def test_the_private_import_finder_finds_both_kinds(tmp_path: Path) -> None:
    path = tmp_path / "m.py"
    path.write_text("import pkg.other as o\nfrom pkg.other import _hidden\nx = o._secret\n")
    modules = {"pkg": tmp_path, "pkg.other": tmp_path, "pkg.m": path}
    assert _private_imports("pkg.m", path, modules) == [
        "pkg.m:2 imports pkg.other._hidden", "pkg.m:3 uses pkg.other._secret"]


def test_no_module_imports_a_private_name_of_another() -> None:
    modules = _modules(PROJECT)
    found = [hit for module, path in modules.items()
             for hit in _private_imports(module, path, modules)]
    assert found == []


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
