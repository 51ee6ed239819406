"""Where the shipped data lives: the trees, the model weights and cards, the fault suite.

A source checkout keeps them in its top-level folders ``trees/``, ``models/`` and ``faults/``;
a built wheel carries the same folders inside this package (``placing_bt/shipped/trees`` ...,
mapped by ``[tool.setuptools.package-dir]`` in pyproject.toml). ``folder(kind)`` finds them
with ``importlib.resources`` in either layout, so every command works from any folder.

A shipped tree can be named without a path (``placing-bt run place_cylinder``):
``tree_argument`` turns such a name into the shipped file, and a file of that name in the
working folder wins. The catalogue and the placing poses are package data of ``sim_world``.
"""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

KINDS = ("trees", "models", "faults")
TREE_SUFFIX = ".xml"


@functools.cache
def checkout() -> Path | None:
    """The source checkout the code runs from (editable install or the checkout on the path),
    or None in an installed wheel, which carries the data inside this package."""
    if (resources.files(__name__) / "trees").is_dir():
        return None
    return Path(str(resources.files("placing_bt"))).parent


def folder(kind: str) -> Path:
    """The folder of one kind of shipped data (``trees``, ``models`` or ``faults``)."""
    if kind not in KINDS:
        raise ValueError(f"no shipped data of kind {kind!r}; kinds: {', '.join(KINDS)}")
    root = checkout()
    return root / kind if root is not None else Path(str(resources.files(__name__) / kind))


def trees() -> dict[str, Path]:
    """Every shipped tree file by name (its file name without .xml), library files included.

    Names are unique across the sub-folders (a test keeps them so); the top level comes first.
    """
    root = folder("trees")
    found: dict[str, Path] = {}
    for path in sorted(root.rglob(f"*{TREE_SUFFIX}"), key=lambda p: (len(p.parts), p)):
        found.setdefault(path.stem, path)
    return found


def tree_argument(text: str) -> Path:
    """A tree given on the command line: an existing file as given, else a shipped tree name.

    Anything else comes back as the path it names, so the loader reports it as missing.
    """
    given = Path(text)
    if given.exists() or given.suffix or len(given.parts) != 1:
        return given
    return trees().get(text, given)


def shown(path: Path) -> str:
    """A shipped file as ``trees/lib/place.xml``; any other path as given."""
    resolved = Path(path).resolve()
    for kind in KINDS:
        try:
            return str(Path(kind) / resolved.relative_to(folder(kind).resolve()))
        except ValueError:
            continue
    return str(path)
