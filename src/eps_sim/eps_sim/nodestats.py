"""Per-node statistics of a run: what each node rejected and which integrity violations it saw.

``eps-sim run`` gives every built-in participant and the recorder ``stats_file:=OUT/stats/<node>.json``;
a node writes there at its end a JSON object with (at least)

* ``"rejected"``: ``{topic: {kind: count}}`` — input samples it refused (kinds such as
  ``duplicate``, ``stale``, ``future``, ``nan``);
* ``"integrity"``: ``[str, ...]`` — lockstep integrity violations it detected (e.g. a foreign
  publisher), one sentence each.

:func:`read_node_stats` reads every such file of a directory; :func:`summarise` turns them into the
totals ``run.json`` keeps and the one line a failed run reports. A deterministic run rejects
nothing: any positive count or violation fails it (exit status 4).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass
class NodeStats:
    """Every stats file of a run by node name, and the files that broke the format."""

    nodes: dict[str, Any] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)


@dataclass
class IntegritySummary:
    rejections: dict[str, Any]   # {"total": n, "nodes": {node: {topic: {kind: count > 0}}}}
    integrity: list[str]         # "node: violation"
    message: str                 # one line, "" when the run is clean

    @property
    def clean(self) -> bool:
        return not self.message


def format_problem(data: Any) -> str:
    """Why ``data`` is not a node stats object ("" if it is one)."""
    if not isinstance(data, dict):
        return "not a JSON object"
    rejected = data.get("rejected", {})
    if not isinstance(rejected, dict):
        return "'rejected' is not an object {topic: {kind: count}}"
    for topic, kinds in rejected.items():
        if not isinstance(kinds, dict):
            return f"'rejected' / {topic!r} is not an object {{kind: count}}"
        for kind, count in kinds.items():
            if isinstance(count, bool) or not isinstance(count, int) or count < 0:
                return f"'rejected' / {topic!r} / {kind!r}: count must be a whole number >= 0 (got {count!r})"
    integrity = data.get("integrity", [])
    if not isinstance(integrity, list) or not all(isinstance(e, str) for e in integrity):
        return "'integrity' is not a list of strings"
    return ""


def read_node_stats(directory: Path) -> NodeStats:
    """Every ``<node>.json`` in ``directory`` (none if it does not exist)."""
    found = NodeStats()
    for path in sorted(directory.glob("*.json")) if directory.is_dir() else []:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            found.errors.append(f"{path}: unreadable node statistics ({exc})")
            continue
        problem = format_problem(data)
        if problem:
            found.errors.append(f"{path}: {problem}")
            continue
        found.nodes[path.stem] = data
    return found


def summarise(nodes: dict[str, Any]) -> IntegritySummary:
    """Totals of every positive rejection count and every violation, and the line naming them, e.g.
    ``steering_plant rejected 3 samples on /eps/motor_command (duplicate 3)``."""
    total = 0
    by_node: dict[str, dict[str, dict[str, int]]] = {}
    integrity: list[str] = []
    parts: list[str] = []
    for name, data in sorted(nodes.items()):
        for topic, kinds in sorted(data.get("rejected", {}).items()):
            positive = {kind: n for kind, n in sorted(kinds.items()) if n > 0}
            if not positive:
                continue
            n = sum(positive.values())
            total += n
            by_node.setdefault(name, {})[topic] = positive
            kinds_text = ", ".join(f"{kind} {count}" for kind, count in positive.items())
            parts.append(f"{name} rejected {n} sample{'' if n == 1 else 's'} on {topic} ({kinds_text})")
        for violation in data.get("integrity", []):
            integrity.append(f"{name}: {violation}")
    parts += integrity
    return IntegritySummary({"total": total, "nodes": by_node}, integrity, "; ".join(parts))
