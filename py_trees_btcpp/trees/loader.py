"""The loader: one pass over a file and its includes, every problem collected."""

from __future__ import annotations

import gc
import logging
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

from py_trees.behaviour import Behaviour

from py_trees_btcpp.diagnostics import Problem
from py_trees_btcpp.nodes.control import CONTROL_NODES, SetBlackboard
from py_trees_btcpp.ports import Direction
from py_trees_btcpp.registry import PALETTE
from py_trees_btcpp.trees.bindings import Bindings
from py_trees_btcpp.trees.building import Building
from py_trees_btcpp.trees.checks import Checks
from py_trees_btcpp.trees.conditions import Conditions
from py_trees_btcpp.trees.models import Models
from py_trees_btcpp.trees.reading import Reading
from py_trees_btcpp.trees.records import (
    Document,
    KeyUse,
    LoadedTree,
    TreeDef,
    TreeError,
    TreeModel,
)
from py_trees_btcpp.trees.subtrees import SubTrees

_LOG = logging.getLogger("py_trees_btcpp.trees")


def load_tree(path: str | Path, *, overrides: Mapping[str, str] | None = None,
              node_overrides: Mapping[str, Mapping[str, str]] | None = None,
              palette: Mapping[str, type] | None = None,
              search_path: Sequence[str | Path] = (), tree_id: str | None = None,
              enums: Mapping[str, int] | None = None,
              override_origins: Mapping[str, str] | None = None) -> LoadedTree:
    """Load and build the main tree of ``path``; raise TreeError listing every problem.

    ``overrides`` set the main tree's declared ports (``--set port=value``); ``node_overrides``
    replace attributes of nodes named by name or path (``--set NODE.PORT=VALUE``). ``palette``
    (default: every class registered in ``registry.PALETTE``) adds node classes to the
    standard BT.CPP nodes. ``<include>`` paths are relative to the including file and must
    stay inside the main file's folder or a folder of ``search_path``. ``tree_id`` chooses
    the tree to run (default: ``main_tree_to_execute``, or the file's only tree); ``enums``
    are the names scripts may use for integers (BT.CPP's scripting enums).
    ``override_origins`` maps a key of ``overrides`` (``PORT``) or of ``node_overrides``
    (``NODE.PORT``) to the ``file:line`` it came from (a fault plan's ``set`` table): a problem
    with that value is reported there, not as ``--set``.
    """
    nodes = merged_palette(PALETTE if palette is None else palette)
    loader = Loader(nodes, dict(overrides or {}),
                     {key: dict(ports) for key, ports in (node_overrides or {}).items()},
                     search_path=[Path(folder) for folder in search_path],
                     tree_id=tree_id, enums=enums, override_origins=override_origins)
    with _cyclic_gc_paused():
        return loader.load(Path(path))


@contextmanager
def _cyclic_gc_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector while a tree is built.

    Building allocates objects that all survive (nodes, ports, bindings), so every automatic
    collection walks a growing heap and frees nothing: a quarter of loading a 16,000-node tree.
    Reference counting still frees everything else; the collector runs again afterwards.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def merged_palette(palette: Mapping[str, type]) -> dict[str, type]:
    """The standard BT.CPP nodes plus ``palette``; a palette entry may not replace one."""
    merged = dict(CONTROL_NODES)
    for tag, cls in palette.items():
        if tag in CONTROL_NODES and CONTROL_NODES[tag] is not cls:
            raise ValueError(f"palette entry '{tag}' ({cls.__qualname__}) would replace the "
                             "standard BT.CPP node of that name")
        merged[tag] = cls
    return merged



# --- the loader ------------------------------------------------------------------------------
class Loader(Reading, Models, Building, Bindings, Conditions, SubTrees, Checks):
    def __init__(self, palette: dict[str, type], overrides: dict[str, str],
                 node_overrides: dict[str, dict[str, str]],
                 search_path: Sequence[Path] = (), tree_id: str | None = None,
                 enums: Mapping[str, int] | None = None,
                 override_origins: Mapping[str, str] | None = None) -> None:
        self.palette = palette
        self.search_path = tuple(search_path)
        self.include_roots: tuple[Path, ...] = ()
        self.overrides = overrides
        self.node_overrides = node_overrides
        self.override_origins = dict(override_origins or {})
        self.problems: list[Problem] = []
        self.warnings: list[Problem] = []
        self._seen: set[Problem] = set()
        self.documents: dict[Path, Document] = {}
        self.trees: dict[str, TreeDef] = {}
        self.models: dict[str, TreeModel] = {}
        self.sources: dict[str, str] = {}
        self.leaves: list[Behaviour] = []
        self.scopes: dict[str, str] = {}
        self.override_hits: dict[str, list[str]] = {key: [] for key in node_overrides}
        self.key_uses: list[tuple[KeyUse, Direction]] = []
        self.raw_values: list[tuple[SetBlackboard, str, str, str]] = []
        self.anonymous = 0
        self.tree_id = tree_id
        self.enums = dict(enums or {})

    # --- problems ----------------------------------------------------------------------------
    def error(self, where: str, message: str) -> None:
        file, _, line = where.rpartition(":")
        problem = Problem(file, int(line), message)
        if problem not in self._seen:  # a subtree used twice reports its problems once
            self._seen.add(problem)
            self.problems.append(problem)

    def warn(self, where: str, message: str) -> None:
        """Note input that BT.CPP accepts and that loads here too, with the same meaning."""
        file, _, line = where.rpartition(":")
        problem = Problem(file, int(line), message)
        if problem not in self._seen:
            self._seen.add(problem)
            self.warnings.append(problem)

    def raise_if_problems(self) -> None:
        if self.problems:
            raise TreeError.of(self.problems)

    # --- entry -------------------------------------------------------------------------------
    def load(self, path: Path) -> LoadedTree:
        self.include_roots = (path.resolve().parent,
                              *(Path(folder).resolve() for folder in self.search_path))
        main = self.read(path, display=str(path), where=None, stack=())
        if main is None:
            self.raise_if_problems()
        assert main is not None
        self.check_models()
        main_id = self.main_tree_id(main)
        if main_id is None:
            self.raise_if_problems()
        assert main_id is not None
        scope, ports = self.root_scope(main_id)
        root = self.build_tree(self.trees[main_id], scope, parent_path="", stack=(main_id,))
        self.check_node_overrides(self.where_of_tree(main_id))
        self.check_key_types()
        self.type_raw_values()
        if root is not None:
            self.check_reactive_parents(root)
        self.raise_if_problems()
        assert root is not None
        for warning in self.warnings:
            _LOG.warning("%s (warning)", warning)
        return LoadedTree(root=root, tree_id=main_id, file=path, ports=ports,
                          sources=self.sources, leaves=self.leaves,
                          subtree_ports={tree_id: tuple(model.ports.values())
                                         for tree_id, model in self.models.items()},
                          warnings=tuple(self.warnings))

    def where_of_tree(self, tree_id: str) -> str:
        definition = self.trees[tree_id]
        return definition.doc.where(definition.element)

