"""Errors of fault plans and the exception a ``raise`` fault injects."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from py_trees_btcpp.diagnostics import BadInput, Problem, did_you_mean

# One "file:line: message" problem: the same record as a tree file's problems.
PlanProblem = Problem


class PlanError(BadInput):
    """A fault plan cannot be used: one "file:line: message" line per problem."""

    def __init__(self, problems: Sequence[PlanProblem]) -> None:
        self.problems = tuple(sorted(problems, key=lambda p: (p.file, p.line)))
        super().__init__("\n".join(str(problem) for problem in self.problems))


class InjectedFault(RuntimeError):
    """The exception a ``raise`` fault puts into a node's code."""


def hint(word: str, candidates: Iterable[str]) -> str:
    """Plans name things loosely (globs, kinds): a looser did-you-mean than the tree loader's."""
    return did_you_mean(word, candidates, cutoff=0.5)
