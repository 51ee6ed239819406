"""Node coverage of the fault suite: which tree elements it drove to SUCCESS, FAILURE and halted."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from placing_bt import shipped
from placing_bt.faults.checks import Outcome


@dataclass
class CoverageNode:
    source: str
    name: str
    kind: str
    paths: set[str] = field(default_factory=set)
    ticked: bool = False
    statuses: set[str] = field(default_factory=set)
    halted: bool = False

    def marks(self) -> str:
        return "".join(mark if ok else "." for mark, ok in (
            ("S", "SUCCESS" in self.statuses), ("F", "FAILURE" in self.statuses),
            ("H", self.halted)))


def coverage(outcomes: Iterable[Outcome], *, only: Path | None = None
             ) -> dict[str, dict[str, CoverageNode]]:
    """Per tree file, per node element ("file:line"): what the outcomes drove it to.

    Forced statuses (``force_status``) do not count: a node covers SUCCESS or FAILURE when it
    returned that status itself. Halts count however the node got to RUNNING.
    """
    files: dict[str, dict[str, CoverageNode]] = {}
    for outcome in outcomes:
        for record in outcome.nodes.values():
            file, _, line = record.source.rpartition(":")
            shown = _shown(file)
            if only is not None and Path(file).resolve() != only.resolve():
                continue
            source = f"{shown}:{line}"
            node = files.setdefault(shown, {}).setdefault(source, CoverageNode(
                source, record.path.rsplit("/", 1)[-1], record.kind))
            node.paths.add(record.path)
            node.ticked |= record.ticks > 0
            node.statuses |= record.statuses
            node.halted |= record.halts > 0
    return files


def _shown(file: str) -> str:
    """A tree file relative to the working folder or, failing that, as a shipped file."""
    path = Path(file).resolve()
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return shipped.shown(path)


def coverage_summary(nodes: Mapping[str, CoverageNode]) -> dict[str, Any]:
    count = len(nodes)
    return {"nodes": count, "ticked": sum(n.ticked for n in nodes.values()),
            "success": sum("SUCCESS" in n.statuses for n in nodes.values()),
            "failure": sum("FAILURE" in n.statuses for n in nodes.values()),
            "halted": sum(n.halted for n in nodes.values()),
            "outcomes_covered": sum(len(n.statuses) + n.halted for n in nodes.values()),
            "outcomes_possible": 3 * count}


def coverage_json(files: Mapping[str, Mapping[str, CoverageNode]]) -> dict[str, Any]:
    return {file: {"summary": coverage_summary(nodes), "nodes": [
        {"source": n.source, "name": n.name, "kind": n.kind, "paths": sorted(n.paths),
         "ticked": n.ticked, "success": "SUCCESS" in n.statuses,
         "failure": "FAILURE" in n.statuses, "halted": n.halted}
        for n in _by_line(nodes)]} for file, nodes in sorted(files.items())}


def _by_line(nodes: Mapping[str, CoverageNode]) -> list[CoverageNode]:
    return sorted(nodes.values(), key=lambda n: int(n.source.rpartition(":")[2] or 0))


def coverage_text(files: Mapping[str, Mapping[str, CoverageNode]]) -> str:
    lines = []
    for file, nodes in sorted(files.items()):
        s = coverage_summary(nodes)
        lines.append(f"{file}: {s['nodes']} nodes, ticked {s['ticked']}, SUCCESS {s['success']}, "
                     f"FAILURE {s['failure']}, halted {s['halted']} "
                     f"({s['outcomes_covered']}/{s['outcomes_possible']} outcomes)")
        for node in _by_line(nodes):
            line = node.source.rpartition(":")[2]
            lines.append(f"  {node.marks()}  line {line:>3}  {node.name} ({node.kind})"
                         + ("" if node.ticked else "  never ticked"))
    lines.append("S = returned SUCCESS, F = returned FAILURE, H = halted while RUNNING")
    return "\n".join(lines)


