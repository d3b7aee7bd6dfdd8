#!/usr/bin/env python3
"""Benchmark: real-time factor of the default scenario at dt = 1 ms.

* lockstep: every node its own OS process (sim_clock, driver_input, eps_controller,
  steering_plant, vehicle_body), without and with the recorder (lossless, all topics);
* batch: the same models and coupling in one process.

Prints µs per step and the real-time factor, and the recorder's throughput in messages/s.
A benchmark, not a test: numbers depend on the machine (2 cores here).

    .venv/bin/python scripts/bench_lockstep.py [--scenario config/scenarios/step_steer.yaml] [--repeat 2]
    .venv/bin/python scripts/bench_lockstep.py --repeat 5 --skeleton   # with the bare-rclpy floor
    .venv/bin/python scripts/bench_lockstep.py --repeat 5 --compare    # and the pre-repair configuration

``--compare`` also runs the scenario with ``lockstep: {transport: reliable, cpu: none,
sched_batch: false}`` (reliable readers, the OS scheduler's placement) in the same rounds.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Optional

from eps_sim.bag import bag_summary
from eps_sim.batch.engine import BatchEngine
from eps_sim.runner import run_scenario
from eps_sim.scenario import load_scenario, write_variant
from eps_sim.testing.domains import domain_env, reserve_domain

REPO = Path(__file__).resolve().parents[1]


def lockstep(scenario, record: bool) -> dict:
    with tempfile.TemporaryDirectory() as tmp, reserve_domain() as lease:   # never a test's domain
        env = domain_env(lease.domain_id)
        result = run_scenario(scenario, Path(tmp), record=record, env=env, wall_timeout_s=600)
        if result.returncode != 0:
            raise SystemExit(f"run failed: {result.message}")
        stats = dict(result.stats)
        if record:
            summary = bag_summary(Path(tmp) / "bag")
            wall = stats["us_per_step"] * stats["step"] * 1e-6
            stats["messages"] = summary.message_count
            stats["messages_per_s"] = summary.message_count / wall
        return stats


def skeleton(steps: int) -> Optional[float]:
    """us/step of the bare-rclpy floor (../shared/bench/lockstep_skeleton.py, 4 processes), if present."""
    sys.path.insert(0, str(REPO / "scripts"))
    from bench_transport import run_skeleton  # noqa: E402 - a sibling script
    result = run_skeleton(4, steps)
    return None if result is None else result[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(REPO / "config/scenarios/step_steer.yaml"))
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--skeleton", action="store_true",
                    help="also run the bare-rclpy skeleton (the floor the nodes issue quotes) in the same rounds")
    ap.add_argument("--compare", action="store_true",
                    help="also run the scenario with reliable readers and no CPU placement (the configuration "
                         "before the repair protocol) in the same rounds")
    ap.add_argument("--json", help="also write the figures to this file")
    a = ap.parse_args()
    scenario = load_scenario(a.scenario)
    out: dict[str, object] = {"scenario": scenario.name, "steps": scenario.timing.steps,
                              "dt_ms": scenario.timing.dt * 1e3}
    batch = [BatchEngine(scenario).run().real_time_factor for _ in range(max(3, a.repeat))]
    out["batch_rtf"] = max(batch)
    print(f"batch engine:            {1e6 * scenario.timing.dt / max(batch):7.1f} us/step   RTF {max(batch):7.1f}x")
    # interleaved rounds: the machine is shared and its speed drifts, so each round runs every
    # configuration once and the figures are medians (and best) over the rounds
    runs: dict[str, list] = {"lockstep": [], "recorder": [], "reliable": [], "skeleton": []}
    tmp = Path(tempfile.mkdtemp(prefix="bench_lockstep_"))
    reliable = load_scenario(write_variant(scenario.path, tmp, lockstep=dict(
        transport="reliable", cpu="none", sched_batch=False))) if a.compare else None
    for _ in range(a.repeat):
        runs["lockstep"].append(lockstep(scenario, False))
        runs["recorder"].append(lockstep(scenario, True))
        if reliable is not None:
            runs["reliable"].append(lockstep(reliable, False))
        if a.skeleton:
            us = skeleton(3000)
            if us is not None:
                runs["skeleton"].append(us)
    dt_us = scenario.timing.dt * 1e6
    for key, label in (("lockstep", "lockstep (5 processes):"), ("recorder", "lockstep + recorder:"),
                       ("reliable", "lockstep, before:")):
        if not runs[key]:
            continue
        us_all = [r["us_per_step"] for r in runs[key]]
        us = statistics.median(us_all)
        line = f"{label:<24} {us:7.1f} us/step   RTF {dt_us / us:7.2f}x   (best {dt_us / min(us_all):.2f}x)"
        if key == "recorder":
            mps = statistics.median(r["messages_per_s"] for r in runs[key])
            line += f"   recorder {mps:,.0f} msg/s ({runs[key][0]['messages']} messages)"
            out["recorder_messages_per_s"] = mps
        if key == "reliable":
            line += "   (reliable readers, cpu: none, sched_batch: false)"
        out[{"recorder": "lockstep_recorder_rtf", "reliable": "lockstep_before_rtf"}.get(key, "lockstep_rtf")] = dt_us / us
        print(line)
    if runs["skeleton"]:
        us = statistics.median(runs["skeleton"])
        out["skeleton_us_per_step"] = us
        print(f"{'bare-rclpy skeleton:':<24} {us:7.1f} us/step   RTF {1000.0 / us:7.2f}x   "
              f"(4 processes, no physics, the floor to beat)")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
