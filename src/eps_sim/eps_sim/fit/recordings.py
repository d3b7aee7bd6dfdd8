"""Recordings as measured quantities on the replay's time grid, cut into train and test segments.

A simulator bag (the recorder's, no ``map``) is read with :func:`eps_sim.analysis.signals.load_signals`:
its step grid, each quantity from the signal that simulates it (eps_sim.fit.signals). Any other
rosbag2 bag (mcap or sqlite3, read with rosbags' AnyReader) is read through its ``map``: each
quantity from its topic's field, stamped by the message header (or the log time), converted to SI,
and interpolated linearly onto the grid t = k·dt from the first stamp of the mapped topics to the
last time every mapped topic still has a sample. Times in a spec (``train``, ``test``, ``skip``) are
seconds from that start.

Errors are :class:`RecordingError`: one line naming the recording (its spec key) and the reason.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from .signals import QUANTITIES, read_field
from .spec import RecordingSpec


class RecordingError(ValueError):
    """A recording cannot give what the fit needs (the message names it and why)."""


#: A foreign bag's topic without a sample for longer than this many of its median sample spacings
#: (and at least 2 steps) has a gap: interpolating over it would invent the signal.
GAP_SPACINGS = 5.0


@dataclass
class Recording:
    """One recording on a uniform grid: ``values[quantity][k]`` at t = k·dt [s] from its start;
    ``gaps``: (quantity, from, to) [s] where a foreign bag had no sample (a segment may not hold one)."""

    name: str
    source: str
    dt: float
    values: dict[str, np.ndarray]
    gaps: tuple[tuple[str, float, float], ...] = ()

    @property
    def duration(self) -> float:
        return (self.steps) * self.dt

    @property
    def steps(self) -> int:
        return len(next(iter(self.values.values()))) - 1


@dataclass
class Segment:
    """A stretch of a recording replayed on its own: steps ``first``..``last`` of the recording."""

    recording: str
    role: str            # 'train' or 'test'
    start: float         # s from the recording's start
    values: dict[str, np.ndarray]
    dt: float

    @property
    def steps(self) -> int:
        return len(next(iter(self.values.values()))) - 1

    @property
    def label(self) -> str:
        return f"{self.recording} {self.role} {self.start:g}-{self.start + self.steps * self.dt:g} s"


def read_recording(spec: RecordingSpec, quantities: tuple[str, ...], dt: Optional[float], where: str) -> Recording:
    """The ``quantities`` of one recording on a grid of ``dt`` (None: the simulator bag's own step)."""
    if not spec.bag.exists():
        raise RecordingError(f"{where}: bag {spec.bag}: no such file or directory")
    if spec.map is None:
        return _own_bag(spec, quantities, dt, where)
    return _foreign_bag(spec, quantities, dt, where)


def _own_bag(spec: RecordingSpec, quantities: tuple[str, ...], dt: Optional[float], where: str) -> Recording:
    from ..analysis.errors import AnalysisError
    from ..analysis.signals import load_signals
    from ..bag import BagError
    try:
        run = load_signals(spec.bag)
    except (AnalysisError, BagError) as exc:
        raise RecordingError(f"{where}: {' '.join(str(exc).split())} (a foreign bag needs a map:)") from None
    values = {}
    for name in quantities:
        simulated = QUANTITIES[name].simulated
        if simulated not in run.signals:
            raise RecordingError(f"{where}: bag {spec.bag} has no {name} ({simulated}; its topics: "
                                 f"{', '.join(run.topics) or 'none'}); map it from a topic with map:")
        if run.interpolated.get(simulated):
            raise RecordingError(f"{where}: bag {spec.bag} lacks {run.interpolated[simulated]} step(s) of {name} "
                                 f"({simulated}); a fit needs every step (eps-sim bag info; recover or skip)")
        values[name] = np.asarray(run.signals[simulated], dtype=float)
    if dt is None or abs(dt - run.dt) <= 1e-12 * run.dt:
        return Recording(spec.name, str(spec.bag), run.dt, values)
    return _resampled(spec.name, str(spec.bag), run.time, values, dt)


def _resampled(name: str, source: str, time: np.ndarray, values: dict[str, np.ndarray], dt: float) -> Recording:
    steps = int(math.floor((time[-1] - time[0]) / dt + 1e-9))
    grid = time[0] + np.arange(steps + 1) * dt
    return Recording(name, source, dt, {q: np.interp(grid, time, v) for q, v in values.items()})


def _foreign_bag(spec: RecordingSpec, quantities: tuple[str, ...], dt: Optional[float], where: str) -> Recording:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    assert spec.map is not None
    wanted = {q: spec.map[q] for q in quantities}
    samples: dict[str, tuple[list[int], list[float]]] = {q: ([], []) for q in wanted}   # stamps in ns
    try:
        with AnyReader([spec.bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            topics = {c.topic for c in reader.connections}
            for q, fmap in wanted.items():
                if fmap.topic not in topics:
                    raise RecordingError(f"{where}.map.{q}: topic {fmap.topic} is not in bag {spec.bag} "
                                         f"(its topics: {', '.join(sorted(topics)) or 'none'})")
            by_topic: dict[str, list[str]] = {}
            for q, fmap in wanted.items():
                by_topic.setdefault(fmap.topic, []).append(q)
            connections = [c for c in reader.connections if c.topic in by_topic]
            for connection, log_ns, raw in reader.messages(connections=connections):
                message = reader.deserialize(raw, connection.msgtype)
                for q in by_topic[connection.topic]:
                    fmap = wanted[q]
                    try:
                        value = read_field(message, fmap.steps)
                    except (AttributeError, IndexError, KeyError, TypeError, ValueError):
                        raise RecordingError(f"{where}.map.{q}: {fmap.topic} ({connection.msgtype}) has no number "
                                             f"at field {fmap.field}") from None
                    stamp = log_ns
                    if fmap.stamp == "header":
                        header = getattr(message, "header", None)
                        if header is not None:
                            stamp = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
                    times, vals = samples[q]
                    times.append(stamp)
                    vals.append(value * fmap.factor)
    except RecordingError:
        raise
    except Exception as exc:  # noqa: BLE001 - rosbags' errors (not a bag, damaged, unknown type) as one line
        raise RecordingError(f"{where}: bag {spec.bag} cannot be read ({type(exc).__name__}: "
                             f"{' '.join(str(exc).split())})") from None
    for q, (times, _) in samples.items():
        if len(times) < 2:
            raise RecordingError(f"{where}.map.{q}: {wanted[q].topic} has {len(times)} message(s) in bag "
                                 f"{spec.bag}; a signal needs at least two")
    origin = min(min(times) for times, _ in samples.values())
    arrays = {}
    for q, (times, vals) in samples.items():
        t, v = (np.asarray(times, dtype=np.int64) - origin) * 1e-9, np.asarray(vals)   # s from the start, exact to 1 ns
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        keep = np.concatenate(([True], np.diff(t) > 0))           # one sample per stamp
        arrays[q] = (t[keep], v[keep])
    for q, (t, v) in arrays.items():
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise RecordingError(f"{where}.map.{q}: {wanted[q].topic} {wanted[q].field} is not a finite number "
                                 f"({float(v[bad[0]])!r}) at {t[bad[0]]:g} s, {bad.size} sample(s) in all; skip: that time")
    start = min(t[0] for t, _ in arrays.values())
    end = min(t[-1] for t, _ in arrays.values())
    step = dt if dt is not None else float(np.median(np.diff(arrays[quantities[0]][0])))
    gaps = []
    for q, (t, _) in arrays.items():
        spacing = np.diff(t)
        limit = max(GAP_SPACINGS * float(np.median(spacing)), 2.0 * step)
        gaps += [(q, float(t[i] - start), float(t[i + 1] - start)) for i in np.flatnonzero(spacing > limit)]
    if not end - start >= 2 * step:
        raise RecordingError(f"{where}: the mapped topics of bag {spec.bag} overlap for {max(end - start, 0):g} s "
                             f"only; nothing to replay")
    steps = int(math.floor((end - start) / step + 1e-9))
    grid = start + np.arange(steps + 1) * step
    return Recording(spec.name, str(spec.bag), step, {q: np.interp(grid, t, v) for q, (t, v) in arrays.items()},
                     tuple(gaps))


def _subtract(intervals: list[tuple[float, float]], holes: tuple[tuple[float, float], ...]) -> list[tuple[float, float]]:
    for hole_start, hole_end in holes:
        kept = []
        for start, end in intervals:
            if hole_end <= start or hole_start >= end:
                kept.append((start, end))
                continue
            if hole_start > start:
                kept.append((start, hole_start))
            if hole_end < end:
                kept.append((hole_end, end))
        intervals = kept
    return intervals


def segments_of(recording: Recording, spec: RecordingSpec, where: str) -> list[Segment]:
    """The train and test segments of a recording: its ``test`` intervals, and its ``train`` ones
    (default: the rest of the recording), each less ``skip``. An interval outside the recording is
    a RecordingError naming its key."""
    duration = recording.steps * recording.dt
    train = spec.train if spec.train is not None else tuple(_subtract([(0.0, duration)], spec.test))
    out: list[Segment] = []
    for role, intervals in (("train", train), ("test", spec.test)):
        for i, (start, end) in enumerate(intervals):
            if end > duration + 0.5 * recording.dt:
                raise RecordingError(f"{where}.{role}[{i}]: [{start:g}, {end:g}] s is outside the recording "
                                     f"({recording.name} lasts {duration:g} s)")
            for piece_start, piece_end in _subtract([(start, end)], spec.skip):
                for quantity, gap_from, gap_to in recording.gaps:
                    if gap_from < piece_end and gap_to > piece_start:
                        raise RecordingError(f"{where}.map.{quantity}: no sample from {gap_from:g} to {gap_to:g} s, "
                                             f"inside {role}[{i}] [{start:g}, {end:g}] s; skip: that time")
                first = int(round(piece_start / recording.dt))
                last = min(int(round(piece_end / recording.dt)), recording.steps)
                if last - first < 2:
                    continue
                out.append(Segment(recording.name, role, first * recording.dt,
                                   {q: v[first:last + 1] for q, v in recording.values.items()}, recording.dt))
    return out


__all__ = ["Recording", "RecordingError", "Segment", "read_recording", "segments_of"]
