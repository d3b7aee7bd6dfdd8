"""A node's message fields by name: the wiring table read through the topic table.

The wiring table (eps_sim.parts.wiring.WIRING) says which part output feeds which input slot;
the topic table (eps_sim.nodes.topics.CARRIERS) says which message field carries each output.
Together they give, for one part and the topics its node takes and publishes:

* :class:`InputSlots` -- decode the step-(k-1) messages and fill the part's input slots, e.g. the
  controller's ``torsion_bar_torque`` from /steering/joint_states ``effort_column``;
* :class:`Publication` -- encode a topic from the part's outputs, field by field, e.g.
  /steering/motor's three efforts from ``motor_current``, ``motor_voltage``, ``assist_torque_column``;
  a field no output carries is named by the node (``effort_road_wheel=...``).

so that no node repeats where a quantity travels.
"""
from __future__ import annotations

from operator import attrgetter
from typing import Any, Collection, Mapping, Sequence

from ..parts.frames import yaw_from_quaternion
from ..parts.wiring import INPUT_HOLDER, WIRING, source_output
from . import topics
from .codecs import TopicCodec

#: The one conversion a wiring row asks of a subscriber: the yaw from the odometry's quaternion.
CONVERTED = {"psi@quaternion": ("vehicle", topics.ODOM, topics.ORIENTATION_FIELDS, yaw_from_quaternion)}


def _carrier(part: str, output: str, topics_taken: Collection[str]) -> tuple[str, str]:
    found = [(topic, field) for p, o, topic, field in topics.CARRIERS if (p, o) == (part, output)
             and topic in topics_taken]
    if len(found) != 1:
        raise ValueError(f"{part}.{output} is carried by {len(found)} of the topics {sorted(topics_taken)} "
                         f"(eps_sim.nodes.topics.CARRIERS); a node reads it from exactly one")
    return found[0]


class InputSlots:
    """The input slots of ``part`` filled from its node's inputs (``codecs``, in the order of the
    node's input list); ``unread``: slots the part's step never reads (left out)."""

    def __init__(self, part: str, codecs: Sequence[TopicCodec], handwheel_mode: str,
                 unread: Collection[str] = ()) -> None:
        taken = [codec.topic for codec in codecs]
        self.codecs = tuple(codecs)
        self.holder = INPUT_HOLDER[part].lstrip(".")
        self.copies: list[tuple[int, int, str]] = []          # (input, value index, slot)
        self.conversions: list[tuple[int, tuple[int, ...], str, Any]] = []
        for destination, slot, source, output in WIRING:
            if destination != part or slot in unread:
                continue
            if output in CONVERTED:
                carrier_part, topic, fields, convert = CONVERTED[output]
                assert carrier_part == source, output
                fields_of = self.codecs[taken.index(topic)].layout.fields
                self.conversions.append((taken.index(topic), tuple(fields_of.index(f) for f in fields), slot, convert))
                continue
            topic, field = _carrier(source, source_output(output, handwheel_mode), taken)
            index = taken.index(topic)
            self.copies.append((index, self.codecs[index].layout.fields.index(field), slot))

    def fill(self, inputs: Sequence[bytes], part: Any) -> None:
        """Decode ``inputs`` (the raw step-(k-1) messages) into the input slots of ``part``."""
        decoded = [codec.decode(raw) for codec, raw in zip(self.codecs, inputs)]
        target = getattr(part, self.holder) if self.holder else part
        for index, value, slot in self.copies:
            setattr(target, slot, decoded[index][value])
        for index, values, slot, convert in self.conversions:
            message = decoded[index]
            setattr(target, slot, convert(*(message[i] for i in values)))


class Publication:
    """Encode ``codec``'s topic from the outputs of ``part`` (read on the ``holder`` given to
    :meth:`encode`: the part or its model), the ``fixed`` field values and the ``named`` fields
    the node gives at each step; a field that is none of these is an error here, at start-up."""

    def __init__(self, codec: TopicCodec, part: str, fixed: Mapping[str, float] | None = None,
                 named: Collection[str] = ()) -> None:
        self.codec = codec
        fixed = dict(fixed or {})
        carried = {field: output for p, output, topic, field in topics.CARRIERS if p == part and topic == codec.topic}
        fields = codec.layout.fields[2:]                      # after sec, nanosec
        for field in fields:
            if field not in carried and field not in fixed and field not in named:
                raise ValueError(f"{codec.topic} {field}: no output of {part} carries it and the node gives none")
        outputs = [carried[f] for f in fields if f in carried]
        read = attrgetter(*outputs) if outputs else (lambda holder: ())
        self._read = read if len(outputs) != 1 else (lambda holder: (read(holder),))
        self._direct = len(outputs) == len(fields)                 # every field an output, in order
        self._positions = [i for i, f in enumerate(fields) if f in carried]
        self._named = [(i, f) for i, f in enumerate(fields) if f not in carried and f not in fixed]
        self._template = [fixed.get(f, 0.0) for f in fields]

    def encode(self, sec: int, nanosec: int, holder: Any, **named: float) -> bytes:
        values = self._read(holder)
        if self._direct:
            return self.codec.encode(sec, nanosec, *values)
        row = self._template.copy()
        for position, value in zip(self._positions, values):
            row[position] = value
        for position, field in self._named:
            row[position] = named[field]
        return self.codec.encode(sec, nanosec, *row)


def zeros(*fields: str) -> dict[str, float]:
    """``fixed`` fields of a :class:`Publication` that the model has no quantity for (0.0)."""
    return dict.fromkeys(fields, 0.0)


__all__ = ["InputSlots", "Publication", "zeros"]
