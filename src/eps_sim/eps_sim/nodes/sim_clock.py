"""sim_clock: the only /clock publisher; owns sim time and the lockstep barrier.

Publishes /clock k+1 only when every required topic (parameter ``required_topics``, default
in config/ros/sim_clock.yaml: one topic per participant) has arrived stamped k. A topic
missing for ``lockstep.timeout`` (from the scenario) is reported with topic and step; then the
node stops with exit status 3 (``on_timeout: error``) or keeps waiting (``wait``). Free-run
mode (``mode: free_run``, non-deterministic) paces ticks at ``rate_factor`` × real time.
Services: ``~/pause``, ``~/resume``, ``~/step`` (std_srvs/Trigger; ``step_n`` steps),
``~/set_paused`` (std_srvs/SetBool). ``ros2 run eps_sim sim_clock``.
"""
from __future__ import annotations

import os
import sys
import time
from typing import Any, Optional

from rclpy.node import Node

from ..lockstep import protocol
from ..lockstep.coordinator import Coordinator, DiscoveryTimeout, LockstepTimeout
from ..lockstep.loop import LeanLoop
from ..lockstep.protocol import EXIT_INTEGRITY, LockstepIntegrityError
from ..progress import describe_lockstep
from . import topics
from .common import (StartupError, declare_checked, declare_in_range, declare_scenario, lean_loop, read_only,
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
        self._last_progress = (time.monotonic(), 0)
        self.loop.add_periodic(PROGRESS_PERIOD_S, self.report_progress)

    def report_progress(self) -> dict:
        """Log where the lockstep is at INFO (what it waits for, the step, the real-time factor over
        the last period) and write it to ``progress_file`` (if given, replaced atomically)."""
        progress = self.coordinator.progress()
        now, step = time.monotonic(), max(progress["step"], 0)
        then, step_then = self._last_progress
        self._last_progress = (now, step)
        progress["real_time_factor"] = ((step - step_then) * self.scenario.timing.dt / (now - then)
                                        if now > then else 0.0)
        self.get_logger().info(describe_lockstep(progress))
        if self._progress_file:
            import json
            temporary = f"{self._progress_file}.tmp"
            with open(temporary, "w", encoding="utf-8") as f:
                json.dump(progress, f)
            os.replace(temporary, self._progress_file)
        return progress

    def spin(self) -> str:
        try:
            reason = self.loop.spin()
        except (LockstepTimeout, DiscoveryTimeout) as exc:
            print(f"[sim_clock] error: {exc}", file=sys.stderr)
            raise SystemExit(EXIT_TIMEOUT) from None
        except LockstepIntegrityError as exc:
            self.integrity.append(str(exc))
            print(f"[sim_clock] {exc}", file=sys.stderr)
            reason = "integrity"
        self.write_stats()
        if self.integrity:
            raise SystemExit(EXIT_INTEGRITY)
        return reason

    def write_stats(self) -> None:
        """Log the run's statistics and write them to ``stats_file`` (if given)."""
        stats = self.coordinator.stats()
        stats["placement"] = process_placement()
        stats["integrity"] = self.integrity
        self.get_logger().info(f"done: {stats}")
        path = self.get_parameter("stats_file").value
        if path:
            import json
            with open(path, "w", encoding="utf-8") as f:
                json.dump(stats, f, indent=2)

    def close(self) -> None:
        self.loop.close()
        self.destroy_node()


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
