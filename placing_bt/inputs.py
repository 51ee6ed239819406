"""Validation of command-line inputs at the boundary: options, output paths, names from data.

Every command checks its inputs here before anything moves or is written. Numeric options are
argparse ``type=`` functions (a bad value exits 2 with the option named, its unit and allowed
range); output paths are checked together, so that two outputs never share a file and no
output overwrites an input. Tree files, fault plans, object files and weights have their own
loaders, which report file:line; the rules for every input are listed in docs/INPUTS.md.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path

from placing_bt import shipped
from placing_bt.output_files import NAME_MAX_BYTES
from py_trees_btcpp.ports import SEED_RANGE, Range


class InputError(ValueError):
    """A bad input: the message names the option or file and what is allowed."""


# --- numeric options (argparse types) ----------------------------------------------------------
def _number(text: str, kind: type, allowed: Range) -> float | int:
    try:
        value = kind(text)
    except ValueError:
        what = "an int" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"{text!r} is not {what} (allowed: {allowed})") from None
    problem = allowed.problem(value)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return value


def ranged(kind: type, allowed: Range):
    """An argparse type: ``kind`` (int or float), finite, inside ``allowed``."""
    def convert(text: str) -> float | int:
        return _number(text, kind, allowed)

    convert.__name__ = kind.__name__  # argparse names the type in its messages
    return convert


seed = ranged(int, SEED_RANGE)
sim_seconds = ranged(float, Range(0.0, 3600.0, "s", low_open=True))
workers = ranged(int, Range(1, 64, "processes"))
count = ranged(int, Range(1, 10**6, ""))


# --- the inputs of a command -------------------------------------------------------------------
def _package_folders(*names: str) -> tuple[Path, ...]:
    """The folders of these top-level packages, found without importing them (sim_world
    imports PyBullet); a package that is not installed has no files to protect."""
    folders = []
    for name in names:
        try:
            spec = importlib.util.find_spec(name)
        except ImportError:
            continue
        if spec is not None and spec.origin is not None:
            folders.append(Path(spec.origin).parent)
    return tuple(folders)


SHIPPED_INPUTS: tuple[Path, ...] = (*(shipped.folder(kind) for kind in shipped.KINDS),
                                    *_package_folders("sim_world"))
"""What every command may read whatever it is given: the tree library, the shipped weights
(every sensor profile's), the fault suite, the object catalogue, the placing poses and the
meshes (in a checkout or an installed wheel alike)."""
MAX_INPUT_FILES = 200_000  # files listed under input folders (a dataset's shards)


class Inputs:
    """Every file a command reads, by identity (through symlinks and '..'), with the name it
    was given by: outputs are checked against it (``check_outputs``).

    Folders count with every file under them; the shipped data (``SHIPPED_INPUTS``) is always
    in, since any tree may name a shipped weights file or a catalogue object at run time.
    """

    def __init__(self, paths: Iterable[str | Path | None] = ()) -> None:
        self.files: dict[Path, Path] = {}
        self._identities: dict[tuple[int, int], Path] = {}
        for path in (*SHIPPED_INPUTS, *paths):
            if path is not None and str(path) != "":
                self.add(Path(path))

    def add(self, path: Path) -> None:
        if path.is_dir():
            for count, file in enumerate(_files_under(path)):
                if count >= MAX_INPUT_FILES:
                    break
                self._add_file(file, named=file)
        else:
            self._add_file(path, named=path)

    def _add_file(self, path: Path, *, named: Path) -> None:
        self.files.setdefault(_identity(path), named)
        try:  # a hard link is the same file under another name
            info = path.stat()
        except OSError:
            return
        self._identities.setdefault((info.st_dev, info.st_ino), named)

    def which(self, path: Path) -> Path | None:
        """The input ``path`` would overwrite (directly or through a symlink), or None."""
        if _identity(path) in self.files:
            return self.files[_identity(path)]
        try:
            info = path.stat()
        except OSError:
            return None
        return self._identities.get((info.st_dev, info.st_ino))


def _files_under(folder: Path) -> Iterable[Path]:
    for parent, folders, names in os.walk(folder, followlinks=False):
        folders[:] = [name for name in folders if name != "__pycache__"]
        for name in names:
            yield Path(parent) / name


# --- output paths ------------------------------------------------------------------------------
def check_outputs(outputs: Mapping[str, str | Path | None],
                  inputs: Iterable[str | Path | None] | Inputs = ()) -> dict[str, Path]:
    """Check the files a command will write, before it starts; return them as Paths.

    ``outputs``: option -> path (None = not asked for). Each must not be a directory, its
    name must fit in 255 bytes, its folder must exist and be writable, no two outputs may be
    the same file, and none may be one of ``inputs`` or of the shipped data, directly or
    through a symlink (a ``--json`` over the tree file would destroy it).
    """
    checked: dict[str, Path] = {}
    seen: dict[Path, str] = {}
    known = inputs if isinstance(inputs, Inputs) else Inputs(inputs)
    for option, value in outputs.items():
        if value is None:
            continue
        path = Path(value)
        where = f"{option} {value}"
        if len(os.fsencode(path.name)) > NAME_MAX_BYTES:  # before any stat, which would fail
            raise InputError(f"{option}: the file name is {len(os.fsencode(path.name))} bytes "
                             f"long; at most {NAME_MAX_BYTES} are allowed")
        if str(value) == "" or path.is_dir():
            raise InputError(f"{where}: is a directory; give a file name")
        if path.exists() and not path.is_file():
            raise InputError(f"{where}: is not a regular file")
        folder = path.parent if str(path.parent) else Path(".")
        if not folder.is_dir():
            raise InputError(f"{where}: folder {folder} does not exist")
        if not os.access(folder, os.W_OK | os.X_OK) or (path.exists()
                                                        and not os.access(path, os.W_OK)):
            raise InputError(f"{where}: not writable")
        identity = _identity(path)
        if identity in seen:
            raise InputError(f"{where}: the same file as {seen[identity]}; each output needs "
                             "its own file")
        overwritten = known.which(path)
        if overwritten is not None:
            raise InputError(f"{where}: is an input of this command ({overwritten}); "
                             "it would be overwritten")
        seen[identity] = where
        checked[option] = path
    return checked


def check_output_folder(option: str, value: str | Path, *, writes: Iterable[str] = (),
                        inputs: Iterable[str | Path | None] | Inputs = ()) -> Path:
    """A folder a command writes into: absent (it is created) or a writable directory.

    ``writes``: the names the command writes in it; none may be one of ``inputs`` or of the
    shipped data, directly or through a symlink, and none may be a symlink at all.
    """
    folder = Path(value)
    if str(value) == "":
        raise InputError(f"{option}: give a folder")
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{option} {value}: exists and is not a folder")
    parent = folder if folder.exists() else _existing_ancestor(folder)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{option} {value}: not writable")
    known = inputs if isinstance(inputs, Inputs) else Inputs(inputs)
    for name in writes:
        overwritten = known.which(folder / name)
        if overwritten is not None:
            raise InputError(f"{option} {value}: its {name} would overwrite {overwritten}, an "
                             "input of this command; choose another folder")
        if (folder / name).is_symlink():  # appended to or locked, a link's target would suffer
            raise InputError(f"{option} {value}: its {name} is a symbolic link (to "
                             f"{os.readlink(folder / name)}); the command writes that file "
                             "itself: remove the link")
    return folder


def _existing_ancestor(path: Path) -> Path:
    for parent in path.absolute().parents:
        if parent.exists():
            return parent
    return Path("/")


def _identity(path: Path) -> Path:
    """The file a path names, through symlinks and '..' (the file need not exist yet)."""
    return path.resolve()


# --- names from data ---------------------------------------------------------------------------
_PLAIN_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+-]{0,127}$")


def plain_name_problem(name: str) -> str | None:
    """Why ``name`` (read from a data file) cannot be used as a file name, or None.

    A plain name is letters, digits, '_', '.', '+' and '-', at most 128 characters, not
    starting with '.' or '-': no separators, no '..', no absolute path, no hidden file.
    """
    if not isinstance(name, str) or not _PLAIN_NAME.match(name) or ".." in name:
        return (f"{name!r} is not a plain file name (letters, digits, _ . + -, up to 128 "
                "characters, no '/', no '..', not starting with '.' or '-')")
    return None


def inside(folder: Path, name: str) -> Path:
    """``folder / name`` after checking that it stays in ``folder`` (defence in depth)."""
    target = (folder / name).resolve()
    if not target.is_relative_to(folder.resolve()):
        raise InputError(f"{name!r} would be written outside {folder}")
    return folder / name
