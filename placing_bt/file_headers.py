"""Versioned file headers: the ``format`` tag and ``version`` a data file starts with.

The dataset (``dataset.json``), the sharded dataset's manifest (``shards.json``) and PlaceNet
weights each carry ``{"format": TAG, "version": N, ...}``. One ``VersionedFormat`` per kind
writes that header and checks it on reading, with the same message for all of them: which tag
was found and which one is expected, or which version this code reads.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class VersionedFormat:
    tag: str
    version: int
    tag_label: str = "format"  # what a message calls the tag ("format tag" for weights)

    def header(self) -> dict[str, Any]:
        """The header's keys, first in the file: ``{"format": tag, "version": version}``."""
        return {"format": self.tag, "version": self.version}

    def problem(self, found: Mapping[str, Any]) -> str | None:
        """What is wrong with the header of ``found`` (None: it is this format and version)."""
        if found.get("format") != self.tag:
            return f"{self.tag_label} is {found.get('format')!r}, expected {self.tag!r}"
        if found.get("version") != self.version:
            return (f"version {found.get('version')!r} is not supported (this code reads "
                    f"version {self.version})")
        return None
