"""Diagnostics shared by every input checker: problem records, did-you-mean hints, exceptions.

A bad tree file, fault plan, object file or option is reported as ``file:line: message``
lines (``Problem``), with a hint at the closest known name (``did_you_mean``); an exception
that escaped a node or a run is reported as one line naming its type, message and the last
frame (``describe_exception``). Written once here, used by the tree loader, the fault plans,
the estimators and the simulator's object files.
"""

from __future__ import annotations

import difflib
import traceback
from collections.abc import Iterable
from dataclasses import dataclass


class BadInput(ValueError):
    """A command cannot start: the message names what is wrong and where (exit 2)."""


@dataclass(frozen=True)
class Problem:
    """One problem in an input file: ``str()`` is ``file:line: message``."""

    file: str
    line: int
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.message}"


def closest(word: str, candidates: Iterable[str], *, cutoff: float = 0.6) -> str | None:
    """The candidate ``word`` was probably meant to be: same letters in another case first,
    else the closest by ``difflib`` (ratio >= ``cutoff``); None when nothing is close."""
    options = sorted(set(candidates))
    by_case = {option.lower(): option for option in options}
    match = by_case.get(word.lower())
    if match is None:
        close = difflib.get_close_matches(word, options, n=1, cutoff=cutoff)
        match = close[0] if close else None
    return match


def did_you_mean(word: str, candidates: Iterable[str], *, cutoff: float = 0.6) -> str:
    """`` (did you mean 'x'?)`` for the closest candidate, or "" (also when ``word`` is one)."""
    match = closest(word, candidates, cutoff=cutoff)
    return f" (did you mean '{match}'?)" if match and match != word else ""


def describe_exception(error: BaseException) -> str:
    """``Type: message at file.py:line`` (the innermost frame), for results and reports."""
    frames = traceback.extract_tb(error.__traceback__) if error.__traceback__ else []
    where = f" at {frames[-1].filename.rsplit('/', 1)[-1]}:{frames[-1].lineno}" if frames else ""
    return f"{type(error).__name__}: {error}{where}"
