"""sim_clock: the only /clock publisher; owns sim time and the lockstep barrier.

Publishes /clock k+1 only when every required topic (parameter ``required_topics``, default
in config/ros/sim_clock.yaml: one topic per participant) has arrived stamped k. A topic
missing for ``lockstep.timeout`` (from the scenario) is reported with topic and step; then the
node stops with exit status 3 (``on_timeout: error``) or keeps waiting (``wait``). Free-run
mode (``mode: free_run``, non-deterministic) paces ticks at ``rate_factor`` × real time.
Services: ``~/pause``, ``~/resume``, ``~/step`` (std_srvs/Trigger; ``step_n`` steps),
``~/set_paused`` (std_srvs/SetBool). At the end it publishes the end-of-run signal
(``/sim_clock/end_of_run``, eps_sim.lockstep.protocol), on which the participants stop.
``ros2 run eps_sim sim_clock``.
"""
from __future__ import annotations

import os
import sys
from typing import Any, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node

from ..lockstep import protocol
from ..lockstep.coordinator import Coordinator, DiscoveryTimeout, LockstepTimeout
from ..lockstep.loop import LeanLoop
from ..lockstep.protocol import EXIT_INTEGRITY, LockstepIntegrityError
from ..progress import describe_lockstep
from . import topics
from .common import (NodeDiagnostics, StartupError, Status, StepRate, bounded_in_middleware, declare_checked,
                     declare_in_range, declare_scenario, lean_loop, read_only, rejection_values, release_ros,
                     run_node)

DEFAULT_REQUIRED = [topics.PARTICIPANT_TOPICS[n] for n in ("driver_input", "eps_controller", "steering_plant",
                                                          "vehicle_body")]
EXIT_TIMEOUT = 3
#: How often sim_clock logs and writes its progress (wall seconds).
PROGRESS_PERIOD_S = 1.0


class SimClockNode(Node):
    """``loop``: a LeanLoop shared with other nodes of the process (eps_sim.nodes.composed); by
    default the node has its own."""

    def __init__(self, *, loop: Optional[LeanLoop] = None, **kwargs: Any) -> None:
        super().__init__("sim_clock", **kwargs)
        scenario = declare_scenario(self)
        self.scenario = scenario
        required = list(declare_checked(self, "required_topics", DEFAULT_REQUIRED, read_only(
            "topics whose step-k sample completes step k ('/topic', '/topic:period' or '/topic:lag=L')")) or [])
        mode = declare_checked(self, "mode", "lockstep", read_only("lockstep | free_run"))
        rate = declare_in_range(self, "rate_factor", 1.0, 1e-3, 1e3, "free-run pacing: sim seconds per wall second")
        start_paused = declare_checked(self, "start_paused", False, read_only(
            "start paused (resume with ~/resume or ~/step)"))
        declare_checked(self, "stats_file", "", read_only(
            "write the run's statistics (steps, wall time, RTF) as JSON here at the end"))
        self._progress_file = declare_checked(self, "progress_file", "", read_only(
            "write the lockstep's progress (state, step, steps, real-time factor, what it waits for) as "
            "JSON here once a second"))
        discovery_timeout = declare_in_range(self, "discovery_timeout", 60.0, 1e-3, 1e6,
                                          "wall seconds to wait for every required topic's publisher [s]")
        if not required:
            raise StartupError("parameter 'required_topics': empty; at least one participant topic is needed")
        try:
            names, periods, _, lags = protocol.parse_required(required)
            protocol.RequiredTopics(names, periods, lags)
        except ValueError as exc:
            raise StartupError(f"parameter 'required_topics' = {required}: {exc}") from None
        if mode not in ("lockstep", "free_run"):
            raise StartupError(f"parameter 'mode' = {mode!r}: must be 'lockstep' or 'free_run'")
        on_timeout = "error" if scenario.lockstep.on_timeout == "error" else "warn"
        self.integrity: list[str] = []
        self.loop = lean_loop(self, loop)
        self.coordinator = Coordinator(
            self, self.loop, required, dt_ns=scenario.timing.dt_ns, timeout_s=scenario.lockstep.timeout,
            handshake_timeout_s=scenario.lockstep.startup_timeout,
            on_timeout=on_timeout, max_steps=scenario.timing.steps, mode=mode,
            rate=rate, start_paused=bool(start_paused), discovery_timeout_s=discovery_timeout,
            transport=scenario.lockstep.transport, repair_after_s=scenario.lockstep.repair_after, strict=True)
        self._rate = StepRate(scenario.timing.dt)
        self.diagnostics = NodeDiagnostics(self, self.loop, self.status, self.rejections, period_s=PROGRESS_PERIOD_S)
        self._end_of_run = self.create_publisher(DiagnosticStatus, protocol.ros_name(protocol.END_OF_RUN_TOPIC),
                                                 protocol.qos_end_of_run())
        # the progress file from the start, then every PROGRESS_PERIOD_S while the loop runs: eps-sim run
        # tells a loop that stopped running (stuck in a call) by it (eps_sim.runner.LoopWatch)
        self.report_progress(log=False)

    def report_progress(self, log: bool = True) -> dict:
        """Log (``log``) where the lockstep is at INFO (what it waits for, the step, the real-time factor
        over the last period) and write it to ``progress_file`` (if given, replaced atomically)."""
        progress = self.coordinator.progress()
        progress["real_time_factor"] = self._rate(progress["step"])
        if log:
            self.get_logger().info(describe_lockstep(progress))
        if self._progress_file:
            import json
            temporary = f"{self._progress_file}.tmp"
            with open(temporary, "w", encoding="utf-8") as f:
                json.dump(progress, f)
            os.replace(temporary, self._progress_file)
        return progress

    def rejections(self) -> dict[str, dict[str, int]]:
        """What sim_clock rejected, by topic and kind."""
        out: dict[str, dict[str, int]] = {}
        for kind, by_topic in self.coordinator.required.rejected_counts().items():
            for topic, n in by_topic.items():
                out.setdefault(topic, {})[kind] = n
        return out

    def status(self) -> Status:
        """sim_clock's /diagnostics status (and its progress report, :meth:`report_progress`): OK
        while the lockstep runs or waits, ERROR after an integrity violation or a timeout."""
        progress = self.report_progress()
        values = {"state": progress["state"], "step": str(progress["step"]), "steps": str(progress["steps"]),
                  "paused": str(progress["paused"]).lower(), "real_time_factor": f"{progress['real_time_factor']:.3f}",
                  "waiting_for": ", ".join(progress["waiting_for"]), "timeouts": str(self.coordinator.timeouts),
                  "repairs": str(self.coordinator.repairs),
                  **rejection_values(self.rejections())}
        if self.integrity:
            return Status(DiagnosticStatus.ERROR, f"lockstep integrity violation: {self.integrity[0]}", values)
        if self.coordinator.timeouts:
            return Status(DiagnosticStatus.WARN, f"{describe_lockstep(progress)}; {self.coordinator.timeouts} "
                                                 "step(s) timed out", values)
        return Status(DiagnosticStatus.OK, describe_lockstep(progress), values)

    def spin(self) -> str:
        try:
            reason = self.loop.spin()
        except (LockstepTimeout, DiscoveryTimeout) as exc:
            print(f"[sim_clock] error: {exc}", file=sys.stderr)
            # the statistics first, as on every path that announces the end: the nodes stop (exit 0) on
            # the end-of-run signal while sim_clock still waits for its acknowledgements, and a runner
            # tells such a stop from an early exit by this file (eps_sim.runner)
            self.write_stats(missing=getattr(exc, "topics", []))
            self.announce_end(DiagnosticStatus.ERROR, f"lockstep timeout: {exc}", EXIT_TIMEOUT)
            raise SystemExit(EXIT_TIMEOUT) from None
        except LockstepIntegrityError as exc:
            self.integrity.append(str(exc))
            print(f"[sim_clock] {exc}", file=sys.stderr)
            reason = "integrity"
        self.write_stats()
        if self.integrity:
            self.announce_end(DiagnosticStatus.ERROR, f"lockstep integrity violation: {self.integrity[0]}",
                              EXIT_INTEGRITY)
            raise SystemExit(EXIT_INTEGRITY)
        self.announce_completion(reason)
        return reason

    def announce_completion(self, reason: str, work_done: bool = True) -> None:
        """The end-of-run signal of a run that ended without an error: done, or stopped early."""
        if self.coordinator.done:
            self.announce_end(DiagnosticStatus.OK, "done", 0, work_done)
        else:
            self.announce_end(DiagnosticStatus.WARN, f"stopped ({reason}) at step {self.coordinator.completed}", 0,
                              work_done)

    def announce_end(self, level: bytes, message: str, status: int, work_done: bool = True) -> None:
        """The end-of-run signal (eps_sim.lockstep.protocol): publish it, wait for its readers'
        acknowledgements (at most END_OF_RUN_ACK_S; the context may already be shut down). A publish
        or wait stuck in the middleware (seen once under a heavily loaded machine: the statistics
        written, the nodes stopped, sim_clock alive until the run's wall-clock timeout) ends the process
        after SHUTDOWN_GRACE_S (:func:`~eps_sim.nodes.common.bounded_in_middleware`): with ``status``
        and a warning if ``work_done`` (the process has nothing else to write), else with status 1."""
        from rclpy.duration import Duration
        with bounded_in_middleware("sim_clock", status, "its end-of-run signal", work_done):
            try:
                self._end_of_run.publish(protocol.end_of_run_message(
                    level, message, self.coordinator.completed, self.scenario.timing.steps,
                    self.scenario.timing.dt_ns))
                self._end_of_run.wait_for_all_acked(Duration(nanoseconds=int(protocol.END_OF_RUN_ACK_S * 1e9)))
            except Exception:  # noqa: BLE001 - e.g. rclpy already shut down by Ctrl-C: nobody to tell
                pass

    def write_stats(self, missing: Sequence[str] = ()) -> None:
        """Log the run's statistics and write them to ``stats_file`` (if given); ``missing``: the
        required topics a lockstep timeout waited for (``"missing"``, read by eps_sim.runner)."""
        stats = self.coordinator.stats()
        stats["placement"] = process_placement()
        stats["integrity"] = self.integrity
        if missing:
            stats["missing"] = list(missing)
        self.get_logger().info(f"done: {stats}")
        path = self.get_parameter("stats_file").value
        if path:
            import json
            with open(path, "w", encoding="utf-8") as f:
                json.dump(stats, f, indent=2)

    def close(self) -> None:
        self.loop.close()
        release_ros(self)


def process_placement() -> dict:
    """Where this process ran: its CPUs and whether it was under SCHED_BATCH (see lockstep.cpu)."""
    out: dict = {}
    if hasattr(os, "sched_getaffinity"):
        out["cpus"] = sorted(os.sched_getaffinity(0))
    if hasattr(os, "SCHED_BATCH"):
        out["sched_batch"] = os.sched_getscheduler(0) == os.SCHED_BATCH
    return out


def main(args=None) -> int:
    return run_node(SimClockNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
