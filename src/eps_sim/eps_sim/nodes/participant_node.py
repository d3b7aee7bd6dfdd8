"""Base class of the four lockstep participant nodes: scenario, lean loop, lockstep, diagnostics."""
from __future__ import annotations

import sys
import time
from typing import Any, List, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node

from ..lockstep import protocol
from ..lockstep.loop import LeanLoop
from ..lockstep.participant import InputSpec, LockstepParticipant
from ..scenario import Scenario
from .common import (NodeDiagnostics, Status, StepRate, declare_checked, declare_int, declare_scenario, lean_loop,
                     read_only, rejection_values, release_ros)


#: how often a participant that has not started stepping says in its log what it waits for [wall s]
WAITING_LOG_S = 5.0


class ParticipantNode(Node):
    """A node that takes part in the lockstep: subclasses build their part and implement ``compute``.

    Subclass contract: call :meth:`start` at the end of ``__init__`` with the input specs;
    ``compute(k, inputs)`` copies the step-(k-1) input messages into the part's input slots,
    calls ``part.step(k)`` (k > 0) and publishes the outputs through publishers made by
    :meth:`output`. The topic sim_clock waits for must be published last.

    Integrity: the lockstep runs ``strict`` -- a sample that would make the run differ from the
    deterministic one (a second publisher's, a stamp off the grid or ahead of the lockstep, a
    content the node rejects, a /clock tick sim_clock cannot have sent) stops the node with one
    line "lockstep integrity: ..." naming the topic, the step and the topic's publishers, exit
    status 4 (:data:`~eps_sim.lockstep.protocol.EXIT_INTEGRITY`); parameter ``strict:=false`` only
    rejects and counts such samples (for interactive use). ``stats_file`` (parameter):
    the node's counts as JSON at its end, whatever the end (``eps-sim run`` puts them in run.json).
    ``loop``: a :class:`LeanLoop` shared with other nodes of the process (eps_sim.nodes.composed);
    by default the node has its own.
    """

    def __init__(self, name: str, *, loop: Optional[LeanLoop] = None, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.scenario: Scenario = declare_scenario(self)
        self.period = declare_int(self, "period", 1, 1, 1000, "compute every `period` lockstep steps")
        declare_checked(self, "stats_file", "", read_only(
            "write the node's lockstep counts (rejections, re-sends) as JSON here at its end"))
        declare_checked(self, "strict", True, read_only(
            "stop with exit status 4 on a lockstep integrity violation (a foreign or broken "
            "sample); false: reject and count it only"))
        self.integrity: List[str] = []
        self.dt_ns = self.scenario.timing.dt_ns
        self.loop = lean_loop(self, loop)
        self.lockstep: Optional[LockstepParticipant] = None
        self.diagnostics: Optional[NodeDiagnostics] = None
        self._rate = StepRate(self.scenario.timing.dt)
        self._waiting_logged = 0.0

    def start(self, inputs: Sequence[InputSpec]) -> None:
        self.lockstep = LockstepParticipant(self, self.loop, list(inputs), self.compute, period=self.period,
                                            dt_ns=self.dt_ns, transport=self.scenario.lockstep.transport,
                                            strict=bool(self.get_parameter("strict").value))
        self.diagnostics = NodeDiagnostics(self, self.loop, self.status, lambda: self.lockstep.rejected_by_topic)
        self.get_logger().info(f"started: waiting for {self.describe_waiting()}")
        self._waiting_logged = time.monotonic()

    def describe_waiting(self) -> str:
        """What the next step waits for, for a person: sim_clock's tick, the inputs of step k-1."""
        ls = self.lockstep
        waiting = ls.waiting_for()
        if ls.k < 0 and ls.tick < 0:
            return f"sim_clock's /clock (step 0){'; inputs ' + ', '.join(waiting[1:]) if waiting[1:] else ''}"
        return ", ".join(waiting) or "nothing (step computed)"

    def status(self) -> Status:
        """This node's /diagnostics status: ERROR after an integrity violation, WARN with rejected
        inputs, else OK; the step, the real-time factor over the last period, what it waits for."""
        ls = self.lockstep
        steps = self.scenario.timing.steps
        rate = self._rate(ls.k)
        values = {"step": str(ls.k), "steps": str(steps), "real_time_factor": f"{rate:.3f}",
                  "waiting_for": ", ".join(ls.waiting_for()) if ls.k < steps else "",
                  **rejection_values(ls.rejected_by_topic), "resent": str(ls.resent)}
        if ls.k < 0:
            message = f"waiting for {self.describe_waiting()}"
            if time.monotonic() - self._waiting_logged >= WAITING_LOG_S and self.context.ok():  # and in the log
                self._waiting_logged = time.monotonic()
                self.get_logger().info(message)
        else:
            message = f"step {ls.k}/{steps}, {rate:.2f}x real time"
        if self.integrity:
            return Status(DiagnosticStatus.ERROR, f"lockstep integrity violation: {self.integrity[0]}", values)
        if values["rejected"] != "0":
            return Status(DiagnosticStatus.WARN, f"{message}; {values['rejected']} input messages rejected", values)
        return Status(DiagnosticStatus.OK, message, values)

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
        try:
            reason = self.loop.spin()
            end = self.lockstep.end_of_run if self.lockstep is not None else None
            if end is not None:
                self.get_logger().info(f"sim_clock ended the run at step {end['step']} ({end['message']}): stopping")
            return reason
        except protocol.LockstepIntegrityError as exc:
            self.integrity.append(str(exc))
            print(f"[{self.get_name()}] {exc}", file=sys.stderr)
            raise SystemExit(protocol.EXIT_INTEGRITY) from None
        finally:
            self.write_stats()

    def stats(self) -> dict:
        ls = self.lockstep
        return {"node": self.get_name(), "steps_computed": ls.steps_computed, "last_step": ls.k,
                "compute_us": round(ls.compute_ns / 1e3),
                "rejected": ls.rejected_by_topic, "resent": ls.resent, "resends": ls.resends,
                "superseded": ls.superseded, "integrity": self.integrity}

    def write_stats(self) -> None:
        path = self.get_parameter("stats_file").value
        if path and self.lockstep is not None:
            try:
                protocol.write_json_atomically(path, self.stats())
            except OSError as exc:
                print(f"[{self.get_name()}] cannot write parameter 'stats_file' = {path!r}: {exc.strerror}",
                      file=sys.stderr)

    def close(self) -> None:
        if self.diagnostics is not None:
            try:
                self.diagnostics.publish()
            except Exception:  # noqa: BLE001 - the context may already be down
                pass
        self.loop.close()
        release_ros(self)


def header_frame(msg: Any, frame: str) -> Any:
    msg.header.frame_id = frame
    return msg

