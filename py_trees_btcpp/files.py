"""Reading input files safely: a regular file of bounded size, never a device or a FIFO."""

from __future__ import annotations

import os
import stat
from pathlib import Path


def read_regular_file(path: Path, *, limit: int, what: str) -> bytes:
    """The bytes of ``path``, refusing anything but a regular file of at most ``limit`` bytes
    (a device such as /dev/zero, a FIFO or a huge file would read until memory runs out)."""
    descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # a FIFO must not block the open
    with os.fdopen(descriptor, "rb") as handle:
        if not stat.S_ISREG(os.fstat(descriptor).st_mode):
            raise ValueError(f"not a regular file (a {what} must be a file, not a device, "
                             "FIFO or directory)")
        data = handle.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"larger than the {limit // (1024 * 1024)} MiB allowed for a {what}")
    return data
