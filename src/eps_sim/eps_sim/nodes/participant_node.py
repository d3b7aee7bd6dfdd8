"""Base class of the four lockstep participant nodes: scenario, lean loop, lockstep, diagnostics."""
from __future__ import annotations

from typing import Any, List, Optional, Sequence

from rclpy.node import Node

from ..lockstep import protocol
from ..lockstep.loop import LeanLoop
from ..lockstep.participant import InputSpec, LockstepParticipant
from ..scenario import Scenario
from .common import RejectionReporter, declare_int, declare_scenario


class ParticipantNode(Node):
    """A node that takes part in the lockstep: subclasses build their part and implement ``compute``.

    Subclass contract: call :meth:`start` at the end of ``__init__`` with the input specs;
    ``compute(k, inputs)`` copies the step-(k-1) input messages into the part's input slots,
    calls ``part.step(k)`` (k > 0) and publishes the outputs through publishers made by
    :meth:`output`. The topic sim_clock waits for must be published last.
    """

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.scenario: Scenario = declare_scenario(self)
        self.period = declare_int(self, "period", 1, 1, 1000, "compute every `period` lockstep steps")
        self.dt_ns = self.scenario.timing.dt_ns
        self.loop = LeanLoop(self)
        self.lockstep: Optional[LockstepParticipant] = None
        self.reporter: Optional[RejectionReporter] = None

    def start(self, inputs: Sequence[InputSpec]) -> None:
        self.lockstep = LockstepParticipant(self, self.loop, list(inputs), self.compute, period=self.period,
                                            dt_ns=self.dt_ns, transport=self.scenario.lockstep.transport)
        self.reporter = RejectionReporter(self, lambda: self.lockstep.rejected_by_topic)
        self.loop.add_periodic(1.0, self.reporter.check)

    def output(self, msg_type: Any, topic: str):
        """A lockstep publisher (stamped with the step time on publish)."""
        return self.lockstep.create_publisher(msg_type, topic)

    @staticmethod
    def raw_input(codec: Any) -> InputSpec:
        """An input taken as CDR bytes, checked by the topic's codec (eps_sim.nodes.codecs)."""
        return InputSpec(codec.msg_type, codec.topic, raw=True, validate=codec.validate)

    def raw_output(self, codec: Any):
        """A lockstep publisher for bytes the node encodes with the codec (``publish_serialized``)."""
        return self.lockstep.create_publisher(codec.msg_type, codec.topic, autostamp=False)

    def compute(self, k: int, inputs: List[Any]) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def spin(self) -> str:
        return self.loop.spin()

    def close(self) -> None:
        if self.reporter is not None:
            try:
                self.reporter.publish()
            except Exception:  # noqa: BLE001 - the context may already be down
                pass
        self.loop.close()
        self.destroy_node()


def header_frame(msg: Any, frame: str) -> Any:
    msg.header.frame_id = frame
    return msg


_ = protocol  # the QoS profiles used by the lockstep publishers live in lockstep.protocol
