"""Bag as oracle: compare a run's bag with a stored reference bag, topic by topic, within tolerances.

Messages are decoded (rosbags) and compared field by field: numbers within ``atol + rtol·|ref|``,
everything else exactly. The first difference is reported with topic, time and field path.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, Optional

import numpy as np

from ..bag import read_messages


@dataclass(frozen=True)
class Difference:
    topic: str
    time_ns: int
    field: str
    value: Any
    reference: Any

    def __str__(self) -> str:
        return (f"{self.topic} at t = {self.time_ns / 1e9:.6f} s: {self.field} = {self.value!r}, "
                f"reference {self.reference!r}")


class BagMismatch(AssertionError):
    def __init__(self, difference: Difference) -> None:
        super().__init__(str(difference))
        self.difference = difference


def _fields(msg: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    slots = getattr(msg, "__dataclass_fields__", None)
    if slots is None:
        yield prefix, msg
        return
    for name in slots:
        if name == "__msgtype__":
            continue
        value = getattr(msg, name)
        path = f"{prefix}.{name}" if prefix else name
        if isinstance(value, np.ndarray):
            yield f"len({path})", value.size          # before the elements: an extra or missing one differs
            for i, v in enumerate(value.tolist()):
                yield f"{path}[{i}]", v
        elif isinstance(value, (list, tuple)):
            yield f"len({path})", len(value)
            for i, v in enumerate(value):
                yield from _fields(v, f"{path}[{i}]")
        else:
            yield from _fields(value, path)


def _close(a: Any, b: Any, rtol: float, atol: float) -> bool:
    if a == b:                                        # also inf == inf (whose difference is NaN)
        return True
    if isinstance(a, float) or isinstance(b, float):
        if math.isnan(a) and math.isnan(b):
            return True
        return abs(a - b) <= atol + rtol * abs(b)
    return a == b


def first_difference(bag: str | Path, reference: str | Path, topics: Optional[Iterable[str]] = None, *,
                     rtol: float = 0.0, atol: float = 0.0,
                     tolerances: Optional[Mapping[str, tuple[float, float]]] = None) -> Optional[Difference]:
    """The first differing message field in time, over every topic (``None`` if the bags agree; at equal
    times the topic first by name). ``tolerances``: per topic (rtol, atol)."""
    wanted = None if topics is None else list(topics)
    runs: dict[str, list] = {}
    refs: dict[str, list] = {}
    for topic, t, msg in read_messages(bag, wanted):
        runs.setdefault(topic, []).append((t, msg))
    for topic, t, msg in read_messages(reference, wanted):
        refs.setdefault(topic, []).append((t, msg))
    found = [d for d in (_topic_difference(topic, runs.get(topic, []), refs.get(topic, []),
                                           *(tolerances or {}).get(topic, (rtol, atol)))
                         for topic in sorted(set(runs) | set(refs))) if d is not None]
    return min(found, key=lambda d: d.time_ns) if found else None


def _topic_difference(topic: str, got: list, ref: list, rt: float, at: float) -> Optional[Difference]:
    for (t, m), (t_ref, m_ref) in zip(got, ref):
        if t != t_ref:
            return Difference(topic, min(t, t_ref), "<log time>", t, t_ref)
        for (path, v), (_, v_ref) in zip(_fields(m), _fields(m_ref)):
            if not _close(v, v_ref, rt, at):
                return Difference(topic, t, path, v, v_ref)
    if len(got) != len(ref):
        t = (ref[len(got)][0] if len(ref) > len(got) else got[len(ref)][0])
        return Difference(topic, t, "<message count>", len(got), len(ref))
    return None


def assert_bags_match(bag: str | Path, reference: str | Path, topics: Optional[Iterable[str]] = None, *,
                      rtol: float = 0.0, atol: float = 0.0,
                      tolerances: Optional[Mapping[str, tuple[float, float]]] = None) -> None:
    diff = first_difference(bag, reference, topics, rtol=rtol, atol=atol, tolerances=tolerances)
    if diff is not None:
        raise BagMismatch(diff)
