"""What a replay publishes, and when: options, topic selection, remapping, step grouping (no rclpy).

A :class:`ReplayPlan` is built from :class:`ReplayOptions` and a bag; it validates everything
the user gave (bag, topics, regexes, remappings, offsets, mode combinations) up front and raises
:class:`PlayerError` -- one line, naming the bad value -- before any ROS entity is created.

Two ways to walk the bag, both streaming (the bag is never held in memory):

* :meth:`ReplayPlan.groups` -- ``(t_ns, [(topic, cdr), ...])``: every message with log time
  ``t_ns`` in the selected window, for wall-paced (free) replay;
* :meth:`ReplayPlan.steps` -- ``(k, [(topic, cdr), ...])``: the messages of lockstep step ``k``,
  i.e. with bag log time in ``(base + (k-1)*dt, base + k*dt]`` (``base`` = bag start + start
  offset, rounded up to the dt grid; ``t == base`` is step 0), header stamps shifted by ``-base``
  when ``base != 0`` so that the live step ``k`` is stamped ``k*dt``.

Within one group/step, messages are published in topic order: the order of the ``topics``
include list first, then the other selected topics by name.  In lockstep the LAST topic of that
order is the one to list in sim_clock's ``required_topics`` (:attr:`ReplayPlan.last_topic`).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, fields, replace
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple

from ..bag import BagError, bag_summary, read_bag
from ..bag.qos import QosProfile
from ..wire import NS_PER_S, header_first, peek_stamp_ns, restamp

DEFAULT_DT_NS = 1_000_000
CLOCK_TOPIC = "/clock"
#: keep-last depth of the replay publishers when the bag does not say (discovery never reports
#: history/depth, so eps_sim and ros2 bag record bags always store "unknown", 0): the simulator's
#: lockstep depth (eps_sim.lockstep.protocol.LOCKSTEP_DEPTH)
DEFAULT_QOS_DEPTH = 1000

_TOPIC_NAME = re.compile(r"^/[A-Za-z0-9_~{}]+(/[A-Za-z0-9_{}]+)*$")


class PlayerError(ValueError):
    """A user-facing replay error (bad bag, option or combination): one line, exit status 2."""


@dataclass
class ReplayOptions:
    """Everything a replay is configured with (CLI flags, ROS parameters and the Python API alike).

    :param bag: bag directory (or its ``.mcap`` file).
    :param rate: wall pacing factor of free replay (2.0 = twice real time); ``0`` = as fast as
        possible.  Lockstep modes are paced by the lockstep and refuse any other value than 1.
    :param start_offset: skip this much bag time [s] from the bag's start.
    :param duration: replay at most this much bag time [s] after the start offset (0 = to the end).
    :param loop: free replay only: start over at the end (the clock jumps back, as ros2 bag play).
    :param topics: include list (exact names); empty = every topic (subject to ``regex``).
    :param regex: also include every topic matching this regex (``re.search``).
    :param exclude_topics: never replay these.  :param exclude_regex: nor topics matching this.
    :param remap: ``old:=new`` pairs: publish bag topic ``old`` as ``new``.
    :param clock: free replay publishes ``/clock`` from bag time (default); False = not at all.
    :param lockstep: advance one lockstep step at a time (see :mod:`eps_sim.player`).
    :param own_clock: with ``lockstep``: the player is the /clock of the live nodes and waits for
        ``required`` (instead of answering a live sim_clock).
    :param required: own-clock mode: topics (``/topic`` or ``/topic:period``) whose step-k sample
        completes step k, one per live participant (its last topic), as sim_clock's list.
    :param dt: lockstep step [s]; 0 = from the bag (custom_data ``dt_ns``), else 1 ms.
    :param delay: wall seconds to wait after creating the publishers before replaying (free mode).
    :param qos_depth: keep-last depth of the publishers when the bag does not record one.
    :param timeout: own-clock mode: a required topic missing this long [s] stops the replay (exit 3).
    :param discovery_timeout: own-clock mode: wall seconds to wait for the required publishers.
    """

    bag: str = ""
    rate: float = 1.0
    start_offset: float = 0.0
    duration: float = 0.0
    loop: bool = False
    topics: Sequence[str] = ()
    regex: str = ""
    exclude_topics: Sequence[str] = ()
    exclude_regex: str = ""
    remap: Sequence[str] = ()
    clock: bool = True
    lockstep: bool = False
    own_clock: bool = False
    required: Sequence[str] = ()
    dt: float = 0.0
    delay: float = 0.0
    qos_depth: int = DEFAULT_QOS_DEPTH
    timeout: float = 5.0
    discovery_timeout: float = 30.0

    @property
    def mode(self) -> str:
        """``"free"``, ``"lockstep"`` (participant of a live sim_clock) or ``"own_clock"``."""
        if not self.lockstep:
            return "free"
        return "own_clock" if self.own_clock else "lockstep"

    def with_(self, **changes: Any) -> "ReplayOptions":
        return replace(self, **changes)

    def check(self) -> None:
        """Reject impossible values and combinations (PlayerError)."""
        if not self.bag:
            raise PlayerError("no bag given (BAG argument or parameter 'bag')")
        for name in ("rate", "start_offset", "duration", "dt", "delay", "timeout", "discovery_timeout"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v < 0:
                raise PlayerError(f"{name} must be a finite number >= 0, got {v!r}")
        if self.timeout == 0:
            raise PlayerError("timeout must be > 0")
        if not isinstance(self.qos_depth, int) or isinstance(self.qos_depth, bool) or self.qos_depth < 1:
            raise PlayerError(f"qos_depth must be an integer >= 1, got {self.qos_depth!r}")
        if self.own_clock and not self.lockstep:
            raise PlayerError("own_clock needs lockstep (--lockstep --own-clock)")
        if self.lockstep:
            if self.loop:
                raise PlayerError("loop is for free replay only: lockstep time cannot go back")
            if self.rate != 1.0:
                raise PlayerError("rate paces free replay only; in lockstep the lockstep sets the pace "
                                  "(sim_clock's free_run rate_factor if you want wall pacing)")
        if self.own_clock and not self.required:
            raise PlayerError("own_clock needs required topics (--required /topic ...): the last topic "
                              "of every live participant, as in sim_clock's required_topics")
        if self.required and not self.own_clock:
            raise PlayerError("required topics are waited for in own-clock mode only (--lockstep --own-clock)")


OPTION_NAMES = tuple(f.name for f in fields(ReplayOptions))


@dataclass(frozen=True)
class ReplayTopic:
    """One replayed topic: its bag name, the name it is published on, type and recorded QoS."""

    index: int
    name: str
    out: str
    type: str
    qos: Tuple[QosProfile, ...]
    message_count: int
    stamped: bool = False          # first field is std_msgs/Header (the stamp can be shifted)


@dataclass
class ReplayPlan:
    """The validated replay: selected topics (in publish order), time window, step grid."""

    options: ReplayOptions
    path: str
    topics: List[ReplayTopic]
    dt_ns: int
    bag_start_ns: int
    bag_end_ns: int
    first_ns: int                  # bag time of the first message replayed (start + offset)
    end_ns: int                    # bag time of the last message replayed (inclusive)
    base_ns: int                   # lockstep: bag time of step 0 (first_ns rounded up to the grid)
    by_name: Dict[str, ReplayTopic] = field(default_factory=dict)

    @property
    def mode(self) -> str:
        return self.options.mode

    @property
    def last_topic(self) -> str:
        """The topic published last in every step (its published name): the one a live sim_clock
        must list in ``required_topics`` for the player in lockstep mode."""
        return self.topics[-1].out

    @property
    def last_step(self) -> int:
        """Lockstep: the last step that has messages (``ceil((end - base) / dt)``)."""
        return max(0, -(-(self.end_ns - self.base_ns) // self.dt_ns))

    @property
    def shift_ns(self) -> int:
        """Lockstep: what is subtracted from the bag's header stamps (0: bytes published as recorded)."""
        return self.base_ns

    # ------------------------------------------------------------------ iteration
    def _raw(self) -> Iterator[Tuple[ReplayTopic, int, bytes]]:
        by_name = self.by_name
        first, end = self.first_ns, self.end_ns
        try:
            for topic, t, _msgtype, data in read_bag(self.path, list(by_name)):
                if t < first:
                    continue
                if t > end:
                    break
                yield by_name[topic], t, bytes(data)
        except BagError as exc:               # the file changed or broke since open_bag checked it
            raise PlayerError(" ".join(str(exc).split())) from None

    def groups(self) -> Iterator[Tuple[int, List[Tuple[ReplayTopic, bytes]]]]:
        """(bag log time, messages with that log time in publish order), in time order."""
        current: List[Tuple[ReplayTopic, bytes]] = []
        t_cur = None
        for topic, t, data in self._raw():
            if t != t_cur:
                if current:
                    yield t_cur, _ordered(current)
                current = []
                t_cur = t
            current.append((topic, data))
        if current:
            yield t_cur, _ordered(current)

    def steps(self) -> Iterator[Tuple[int, List[Tuple[ReplayTopic, bytes]]]]:
        """(lockstep step k, its messages in publish order, restamped by -base), k increasing;
        steps without messages are left out."""
        dt, base = self.dt_ns, self.base_ns
        shift = base
        current: List[Tuple[ReplayTopic, bytes]] = []
        k_cur = None
        for topic, t, data in self._raw():
            if t < base:
                continue
            k = -(-(t - base) // dt)
            if k != k_cur:
                if current:
                    yield k_cur, _ordered(current)
                current = []
                k_cur = k
            if shift and topic.stamped:
                data = shift_stamp(data, t, shift)
            current.append((topic, data))
        if current:
            yield k_cur, _ordered(current)


def _ordered(items: List[Tuple[ReplayTopic, bytes]]) -> List[Tuple[ReplayTopic, bytes]]:
    return sorted(items, key=lambda item: item[0].index)      # stable: same topic keeps its order


def shift_stamp(data: bytes, log_time_ns: int, shift_ns: int) -> bytes:
    """Shift the header stamp by ``-shift_ns`` if it equals the log time (the eps_sim convention:
    the recorder logs a message at its header stamp); any other stamp is left as recorded."""
    if peek_stamp_ns(data) != log_time_ns or log_time_ns < shift_ns:
        return data
    return restamp(data, log_time_ns - shift_ns)


# ---------------------------------------------------------------------------------------------
# building the plan
# ---------------------------------------------------------------------------------------------
def parse_remap(pairs: Sequence[str]) -> Dict[str, str]:
    """``["old:=new", ...]`` -> {old: new} (names made absolute)."""
    out: Dict[str, str] = {}
    for pair in pairs:
        if not isinstance(pair, str) or ":=" not in pair:
            raise PlayerError(f"remap {pair!r}: expected old:=new")
        old, new = (_absolute(s.strip()) for s in pair.split(":=", 1))
        for name in (old, new):
            if not _TOPIC_NAME.match(name):
                raise PlayerError(f"remap {pair!r}: {name!r} is not a valid topic name")
        if old in out and out[old] != new:
            raise PlayerError(f"remap: {old} is remapped twice ({out[old]} and {new})")
        out[old] = new
    return out


def _absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def _compile(pattern: str, what: str):
    if not pattern:
        return None
    try:
        return re.compile(pattern)
    except re.error as exc:
        raise PlayerError(f"{what} {pattern!r}: not a valid regular expression ({exc})") from None


def _dt_from_bag(custom: Dict[str, str]) -> Optional[int]:
    v = custom.get("dt_ns")
    try:
        n = int(v) if v is not None else None
    except ValueError:
        return None
    return n if n and n > 0 else None


def open_bag(path: str):
    """The bag's summary (metadata); PlayerError (one line) if it is missing, damaged or empty."""
    if not path:
        raise PlayerError("no bag given (BAG argument or parameter 'bag')")
    try:
        summary = bag_summary(path)
    except BagError as exc:
        raise PlayerError(str(exc).replace("\n", " ")) from None
    if summary.message_count == 0:
        raise PlayerError(f"{summary.path}: the bag holds no messages")
    return summary


def build_plan(options: ReplayOptions) -> ReplayPlan:
    """Open the bag and validate ``options`` against it; raises :class:`PlayerError`."""
    options.check()
    summary = open_bag(options.bag)
    in_bag = {t.name: t for t in summary.topics}
    wanted = [_absolute(t) for t in options.topics]
    unknown = [t for t in wanted if t not in in_bag]
    if unknown:
        raise PlayerError(f"{summary.path}: no topic(s) {', '.join(unknown)} in the bag "
                          f"(it has {', '.join(sorted(in_bag))})")
    regex = _compile(options.regex, "regex")
    exclude_regex = _compile(options.exclude_regex, "exclude_regex")
    exclude = {_absolute(t) for t in options.exclude_topics}
    publishes_clock = options.mode == "own_clock" or (options.mode == "free" and options.clock)
    never = {CLOCK_TOPIC} if (publishes_clock or options.mode == "lockstep") else set()

    def selected(name: str) -> bool:
        if name in never or name in exclude or (exclude_regex is not None and exclude_regex.search(name)):
            return False
        if not wanted and regex is None:
            return True
        return name in wanted or (regex is not None and regex.search(name) is not None)

    order = [t for t in wanted if selected(t)]
    order += sorted(t for t in in_bag if t not in order and selected(t))
    order = [t for t in order if in_bag[t].message_count > 0]      # nothing to publish on the others
    if not order:
        raise PlayerError(f"{summary.path}: the selection leaves no topic with messages to replay "
                          f"(bag topics: {', '.join(sorted(in_bag))})")
    remap = parse_remap(options.remap)
    for old in remap:
        if old not in in_bag:
            raise PlayerError(f"remap {old}:={remap[old]}: no topic {old} in the bag")
    topics: List[ReplayTopic] = []
    outs: Dict[str, str] = {}
    for i, name in enumerate(order):
        info = in_bag[name]
        if info.serialization_format != "cdr":
            raise PlayerError(f"{name}: serialization format {info.serialization_format!r} is not cdr")
        out = remap.get(name, name)
        if out in outs:
            raise PlayerError(f"remap: {name} and {outs[out]} would both be published on {out}")
        if publishes_clock and out == CLOCK_TOPIC:
            raise PlayerError(f"remap: {name} cannot be published on {CLOCK_TOPIC}: the player publishes it")
        outs[out] = name
        topics.append(ReplayTopic(i, name, out, info.type, tuple(info.offered_qos_profiles),
                                  info.message_count, header_first(info.type)))
    if options.dt:
        dt_ns = round(options.dt * NS_PER_S)
        if dt_ns <= 0:
            raise PlayerError(f"dt {options.dt!r} s is not a positive number of nanoseconds")
    else:
        dt_ns = _dt_from_bag(summary.custom_data) or DEFAULT_DT_NS
    start, end = summary.start_ns, summary.end_ns
    offset_ns = round(options.start_offset * NS_PER_S)
    first = start + offset_ns
    if first > end:
        raise PlayerError(f"start_offset {options.start_offset:g} s is beyond the bag's end "
                          f"({(end - start) / NS_PER_S:g} s)")
    last = end if not options.duration else min(end, first + round(options.duration * NS_PER_S))
    base = -(-first // dt_ns) * dt_ns
    plan = ReplayPlan(options=options, path=summary.path, topics=topics, dt_ns=dt_ns, bag_start_ns=start,
                      bag_end_ns=end, first_ns=first, end_ns=last, base_ns=base,
                      by_name={t.name: t for t in topics})
    return plan
