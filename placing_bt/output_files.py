"""Writing files safely: hidden partials, atomic renames, lock files and the per-user cache.

Every file a command writes goes through here:

- ``write_atomically(target, data)`` writes a hidden partial beside ``target`` and renames it
  into place, so a killed process never leaves a truncated file under the user's name. The
  partial is created with ``O_EXCL | O_NOFOLLOW`` (never through a symlink planted at its
  name), its name fits the 255-byte limit of a file name however long ``target``'s name is,
  and it is removed whatever goes wrong. A full disk raises ``NoSpaceError`` ("no space left").
- ``open_lock(path)`` opens (or creates) a lock file without following a symlink.
- ``cache_dir()`` is the per-user cache folder (mode 0700) and ``cached_file(name, data)``
  a generated file in it, checked by content hash before use and rewritten when wrong.
"""

from __future__ import annotations

import errno
import hashlib
import os
import stat
import sys
from pathlib import Path

from placing_bt import interrupts

NAME_MAX_BYTES = 255  # the longest file name (one path component) on Linux and macOS
_NO_SPACE = (errno.ENOSPC, errno.EDQUOT)
_CREATE_NEW = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)


class NoSpaceError(OSError):
    """The file system is full: the message says so and names the file; no partial is left."""

    def __str__(self) -> str:  # the message alone, without OSError's "[Errno 28]"
        return self.strerror or super().__str__()


def partial_path(target: Path, *, reserve: int = 0) -> Path:
    """The hidden partial of ``target``: ``.NAME.partial-PID`` beside it, or, when that would
    pass the 255-byte name limit (less ``reserve`` bytes a caller appends), ``.HASH.partial-PID``
    (the hash of the name)."""
    suffix = f".partial-{os.getpid()}"
    name = f".{target.name}{suffix}"
    if len(os.fsencode(name)) + reserve > NAME_MAX_BYTES:
        digest = hashlib.sha256(os.fsencode(target.name)).hexdigest()[:32]
        name = f".{digest}{suffix}"
    return target.with_name(name)


def create_new(path: Path, *, mode: int = 0o644) -> int:
    """A descriptor of a new, empty file at ``path``: never an existing file, never a symlink's
    target. A stale file of the same name (a previous process of the same pid) is removed first;
    removing it does not follow a symlink either."""
    try:
        return os.open(path, _CREATE_NEW, mode)
    except FileExistsError:
        os.unlink(path)
        return os.open(path, _CREATE_NEW, mode)


def no_space(error: OSError) -> bool:
    return error.errno in _NO_SPACE


def _write_all(descriptor: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(descriptor, view):]


def write_atomically(target: Path | str, data: bytes | str) -> None:
    """Write ``data`` to ``target`` via a hidden partial and an atomic rename.

    Signals are held until the file is in place. Any failure removes the partial; a full disk
    raises ``NoSpaceError`` naming ``target``.
    """
    target = Path(target)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    partial = partial_path(target)
    with interrupts.deferred():
        try:
            descriptor = create_new(partial)
            try:
                _write_all(descriptor, payload)
            finally:
                os.close(descriptor)
            os.replace(partial, target)
        except OSError as error:
            _remove(partial)
            if no_space(error):
                raise NoSpaceError(error.errno, f"{target}: no space left on device") from None
            raise
        except BaseException:
            _remove(partial)
            raise


def _remove(path: Path) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


def open_lock(path: Path) -> int:
    """A read-write descriptor of the lock file ``path``, created if absent (mode 0644).

    A symlink at ``path`` is refused (``IsASymlink``), so that a link planted there cannot make
    the lock holder truncate and overwrite the link's target; so is anything but a regular file.
    """
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
    try:
        descriptor = os.open(path, flags, 0o644)
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise IsASymlink(f"{path}: is a symbolic link; a lock file must be a plain file "
                             "(remove the link)") from None
        raise
    if not stat.S_ISREG(os.fstat(descriptor).st_mode):
        os.close(descriptor)
        raise IsASymlink(f"{path}: is not a regular file; remove it")
    return descriptor


class IsASymlink(ValueError):
    """A file the command must create or lock itself is a symlink or a special file."""


# --- the per-user cache ------------------------------------------------------------------------
def cache_dir() -> Path:
    """The per-user cache folder, created with mode 0700 if absent.

    ``PLACING_BT_CACHE`` if set, else the platform's cache folder: ``$XDG_CACHE_HOME`` or
    ``~/.cache`` on Linux, ``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on Windows; the
    folder is ``placing_bt`` inside it. A folder that is a symlink, or belongs to another user,
    is refused: its files would not be ours.
    """
    override = os.environ.get("PLACING_BT_CACHE")
    folder = Path(override) if override else _platform_cache() / "placing_bt"
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    info = os.lstat(folder)
    if not stat.S_ISDIR(info.st_mode):
        raise IsASymlink(f"cache folder {folder}: is not a folder (a symlink?); remove it")
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        raise IsASymlink(f"cache folder {folder}: belongs to another user; set "
                         "PLACING_BT_CACHE to a folder of your own")
    if info.st_mode & 0o077:  # an older, looser folder of ours: others may not write in it
        os.chmod(folder, 0o700)
    return folder


def _platform_cache() -> Path:
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches"
    if sys.platform == "win32" and os.environ.get("LOCALAPPDATA"):
        return Path(os.environ["LOCALAPPDATA"])
    xdg = os.environ.get("XDG_CACHE_HOME")
    return Path(xdg) if xdg and Path(xdg).is_absolute() else Path.home() / ".cache"


def cached_file(name: str, data: bytes) -> Path:
    """``cache_dir() / name`` holding exactly ``data``: used as it is when its content hash
    matches, rewritten atomically (never through a symlink) when it is missing or differs."""
    path = cache_dir() / name
    if _holds(path, data):
        return path
    write_atomically(path, data)  # the rename replaces a planted symlink, not its target
    return path


def _holds(path: Path, data: bytes) -> bool:
    """Whether ``path`` is a regular file (not a symlink) whose bytes hash to ``data``'s."""
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError:
        return False
    with os.fdopen(descriptor, "rb") as handle:
        info = os.fstat(descriptor)
        if not stat.S_ISREG(info.st_mode) or info.st_size != len(data):
            return False
        return hashlib.sha256(handle.read()).digest() == hashlib.sha256(data).digest()
