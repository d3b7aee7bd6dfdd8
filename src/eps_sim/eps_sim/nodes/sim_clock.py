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
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node

from ..lockstep.coordinator import Coordinator, DiscoveryTimeout, LockstepTimeout
from ..lockstep.loop import LeanLoop
from . import topics
from .common import StartupError, declare_scenario, run_node

DEFAULT_REQUIRED = [topics.PARTICIPANT_TOPICS[n] for n in ("driver_input", "eps_controller", "steering_plant",
                                                          "vehicle_body")]
EXIT_TIMEOUT = 3


class SimClockNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("sim_clock", **kwargs)
        scenario = declare_scenario(self)
        self.scenario = scenario
        self.declare_parameter("required_topics", DEFAULT_REQUIRED, ParameterDescriptor(
            description="topics whose step-k sample completes step k ('/topic' or '/topic:period')"))
        self.declare_parameter("mode", "lockstep", ParameterDescriptor(description="lockstep | free_run"))
        self.declare_parameter("rate_factor", 1.0, ParameterDescriptor(
            description="free-run pacing: sim seconds per wall second", floating_point_range=[
                FloatingPointRange(from_value=1e-3, to_value=1e3, step=0.0)]))
        self.declare_parameter("start_paused", False)
        self.declare_parameter("stats_file", "", ParameterDescriptor(
            description="write the run's statistics (steps, wall time, RTF) as JSON here at the end"))
        self.declare_parameter("discovery_timeout", 60.0, ParameterDescriptor(
            description="wall seconds to wait for every required topic's publisher [s]"))
        required = list(self.get_parameter("required_topics").value or [])
        if not required:
            raise StartupError("parameter 'required_topics': empty; at least one participant topic is needed")
        mode = self.get_parameter("mode").value
        if mode not in ("lockstep", "free_run"):
            raise StartupError(f"parameter 'mode' = {mode!r}: must be 'lockstep' or 'free_run'")
        on_timeout = "error" if scenario.lockstep.on_timeout == "error" else "warn"
        self.loop = LeanLoop(self)
        self.coordinator = Coordinator(
            self, self.loop, required, dt_ns=scenario.timing.dt_ns, timeout_s=scenario.lockstep.timeout,
            handshake_timeout_s=scenario.lockstep.startup_timeout,
            on_timeout=on_timeout, max_steps=scenario.timing.steps, mode=mode,
            rate=float(self.get_parameter("rate_factor").value),
            start_paused=bool(self.get_parameter("start_paused").value),
            discovery_timeout_s=float(self.get_parameter("discovery_timeout").value),
            transport=scenario.lockstep.transport, repair_after_s=scenario.lockstep.repair_after)

    def spin(self) -> str:
        try:
            reason = self.loop.spin()
        except (LockstepTimeout, DiscoveryTimeout) as exc:
            print(f"[sim_clock] error: {exc}", file=sys.stderr)
            raise SystemExit(EXIT_TIMEOUT) from None
        stats = self.coordinator.stats()
        stats["placement"] = process_placement()
        self.get_logger().info(f"done: {stats}")
        path = self.get_parameter("stats_file").value
        if path:
            import json
            with open(path, "w", encoding="utf-8") as f:
                json.dump(stats, f, indent=2)
        return reason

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
