#!/usr/bin/env python3
"""Benchmark: real-time factor of the default scenario at dt = 1 ms, and where a step goes.

Configurations, each without and with the recorder (lossless, all topics):

* ``processes``: every node its own OS process (sim_clock, driver_input, eps_controller,
  steering_plant, vehicle_body, recorder);
* ``single`` (``lockstep.composition: single``): the same nodes in one process, one loop;
* ``--compare``: processes with reliable readers and no CPU placement (the configuration before
  the repair protocol), and single + recorder with DDS between its nodes (before the loop's local
  delivery); ``--skeleton``: the bare-rclpy skeleton (the floor to beat);
* ``--external``: both compositions with scripts/external_eps_controller.py as its own process in
  place of eps_controller, with the recorder (a user's controller joining over DDS);
* the batch engine: the same models and coupling in one process, no ROS.

Per configuration: µs per step and real-time factor of the stepping; and, with ``--breakdown``,
where each process's share of a step goes: its own Python in
``compute`` (physics, encoding, publishing: its CPU time, from the nodes' statistics), the rest of its user CPU
(the lean loop, rclpy, Fast DDS), kernel CPU, and the wall time it spent waiting -- from
/proc/<pid>/stat sampled during the stepping only. Then the command as a user types it, ``eps-sim run``
(recorder on) of the scenario cut to 2.5 s, in each composition measured: its start-up (from the
command's own start, interpreter and imports included, to step 1) and its whole-run real-time factor
(sim seconds / wall seconds of the command), from its run.json. A benchmark, not a test: numbers depend on
the machine (2 cores here); rounds are interleaved and the figures are medians.

    .venv/bin/python scripts/bench_lockstep.py --repeat 5 --skeleton --compare --breakdown
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Optional

import yaml

from eps_sim.bag import bag_summary
from eps_sim.batch.engine import BatchEngine
from eps_sim.runner import run_scenario
from eps_sim.scenario import load_scenario, write_variant
from eps_sim.testing.domains import domain_env, reserve_domain

REPO = Path(__file__).resolve().parents[1]
TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


class CpuSampler:
    """Samples (wall time, user s, system s) of each started process every ``period_s``."""

    def __init__(self, period_s: float = 0.02):
        self.period_s = period_s
        self.samples: dict[str, list[tuple[float, float, float]]] = {}
        self._procs: dict = {}

    def __call__(self, procs: dict) -> None:       # run_scenario's on_started
        self._procs = dict(procs)
        threading.Thread(target=self._poll, daemon=True).start()

    def _poll(self) -> None:
        while any(p.poll() is None for p in self._procs.values()):
            now = time.time()
            for name, p in self._procs.items():
                try:
                    fields = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()
                except OSError:
                    continue
                self.samples.setdefault(name, []).append((now, int(fields[11]) * TICK_S, int(fields[12]) * TICK_S))
            time.sleep(self.period_s)

    def between(self, name: str, t0: float, t1: float) -> Optional[tuple[float, float]]:
        """(user, system) CPU seconds of ``name`` from t0 to t1 (nearest samples)."""
        s = self.samples.get(name, [])
        before = [x for x in s if x[0] <= t0]
        after = [x for x in s if x[0] >= t1]
        if not before or not after:
            return None
        a, b = before[-1], after[0]
        return b[1] - a[1], b[2] - a[2]


def external_controller() -> dict:
    """run_scenario's arguments for scripts/external_eps_controller.py in place of eps_controller."""
    from eps_sim.nodes import topics
    cmd = [sys.executable, str(REPO / "scripts" / "external_eps_controller.py")]
    recorded = [t for t, _, publisher in topics.ALL_TOPICS if publisher != "eps_controller"] + [topics.MOTOR_COMMAND]
    return dict(participants=("driver_input", "steering_plant", "vehicle_body"),
                extra_nodes=[("external_eps_controller", cmd)], extra_required=[topics.MOTOR_COMMAND],
                record_topics=recorded)


def lockstep(scenario, record: bool, breakdown: bool, external: bool = False, extra_env=None) -> dict:
    with tempfile.TemporaryDirectory() as tmp, reserve_domain() as lease:   # never a test's domain
        sampler = CpuSampler() if breakdown else None
        env = dict(domain_env(lease.domain_id), **(extra_env or {}))
        if breakdown:
            env["EPS_SIM_TIME_COMPUTE"] = "1"     # the participants time their compute (~1.3 us a reading)
        result = run_scenario(scenario, Path(tmp) / "out", record=record, env=env,
                              wall_timeout_s=600, on_started=sampler, **(external_controller() if external else {}))
        if result.returncode != 0:
            raise SystemExit(f"run failed: {result.message}")
        stats = dict(result.stats, **result.timing)
        steps = stats["step"]
        stepping_s = stats["us_per_step"] * steps * 1e-6
        if record:
            stats["messages"] = bag_summary(Path(tmp) / "out" / "bag").message_count
            stats["messages_per_s"] = stats["messages"] / stepping_s
        if sampler is not None:
            t0 = stats["stepping_began_unix"]
            parts = {}
            for name in sampler.samples:
                cpu = sampler.between(name, t0, t0 + stepping_s)
                if cpu is None:
                    continue
                user, system = cpu
                members = [n for n in result.nodes if name in ("composed", n)]
                compute = sum(result.nodes[n].get("compute_us", 0) for n in members) * 1e-6
                parts[name] = {"compute": compute / steps * 1e6, "loop_rclpy_dds": (user - compute) / steps * 1e6,
                               "kernel": system / steps * 1e6,
                               "waiting": (stepping_s - user - system) / steps * 1e6}
            stats["breakdown"] = parts
        return stats


#: s: the scenario of the command's start-up and whole-run figures (issue 11's "2.5 s scenario")
COMMAND_DURATION_S = 2.5


def command(scenario_path: Path, composition: str) -> dict:
    """run.json of ``eps-sim run SCENARIO --composition C`` in a process of its own, as typed."""
    exe = Path(sys.executable).with_name("eps-sim")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "eps_sim.cli"]
    with tempfile.TemporaryDirectory() as tmp, reserve_domain() as lease:
        out = Path(tmp) / "out"
        proc = subprocess.run(cmd + ["run", str(scenario_path), "--out", str(out), "--composition", composition, "-q"],
                              env=dict(os.environ, **domain_env(lease.domain_id)), capture_output=True, text=True,
                              timeout=600)
        if proc.returncode != 0:
            raise SystemExit(f"eps-sim run failed: {proc.stderr.strip()}")
        return json.loads((out / "run.json").read_text(encoding="utf-8"))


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
    ap.add_argument("--external", action="store_true",
                    help="also run both compositions, with the recorder, with an external controller process")
    ap.add_argument("--breakdown", action="store_true",
                    help="per process: own Python (compute), loop/rclpy/DDS, kernel, waiting -- us per step")
    ap.add_argument("--faults", action="store_true",
                    help="also run single and processes with the recorder on the scenario with a delayed, lossy "
                         "bus and a limited power stage from 0.5 s (eps_sim.faults; as bench_batch.py's faults)")
    ap.add_argument("--only", action="append", metavar="NAME",
                    help="run only this configuration (as printed, e.g. 'single + recorder'; repeatable)")
    ap.add_argument("--json", help="also write the figures to this file")
    a = ap.parse_args()
    scenario = load_scenario(a.scenario)
    out: dict[str, object] = {"scenario": scenario.name, "steps": scenario.timing.steps,
                              "dt_ms": scenario.timing.dt * 1e3}
    batch = [BatchEngine(scenario).run().real_time_factor for _ in range(max(3, a.repeat))]
    out["batch_rtf"] = max(batch)
    print(f"batch engine:                 {1e6 * scenario.timing.dt / max(batch):7.1f} us/step   "
          f"RTF {max(batch):7.1f}x")
    tmp = Path(tempfile.mkdtemp(prefix="bench_lockstep_"))
    processes = load_scenario(write_variant(scenario.path, tmp, lockstep=dict(composition="processes")))
    single = load_scenario(write_variant(scenario.path, tmp, lockstep=dict(composition="single")))
    configs = {"processes": (processes, False, False), "processes + recorder": (processes, True, False),
               "single": (single, False, False), "single + recorder": (single, True, False)}
    extra_env = {}
    if a.external:
        configs["processes + ext. controller + rec."] = (processes, True, True)
        configs["single + ext. controller + rec."] = (single, True, True)
    if a.compare:
        before = load_scenario(write_variant(scenario.path, tmp, lockstep=dict(
            composition="processes", transport="reliable", cpu="none", sched_batch=False)))
        configs["processes, before"] = (before, False, False)
        # single with DDS between its nodes, as before the loop's local delivery (eps_sim.nodes.composed)
        configs["single + recorder, DDS between nodes"] = (single, True, False)
        extra_env["single + recorder, DDS between nodes"] = {"EPS_SIM_LOCAL_DELIVERY": "0"}
    if a.faults:
        for composition, base in (("single", single), ("processes", processes)):
            data = yaml.safe_load(base.path.read_text(encoding="utf-8"))
            data["faults"] = [{"type": "command_delay", "start": {"time": 0.5}, "steps": 3},
                              {"type": "command_drop", "start": {"time": 0.5}, "probability": 0.1, "seed": 1},
                              {"type": "assist_limit", "start": {"time": 0.5}, "fraction": 0.8}]
            faulted = tmp / f"faulted_{composition}.yaml"
            faulted.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
            configs[f"{composition} + recorder, faulted"] = (load_scenario(faulted), True, False)
    if a.only:
        unknown = sorted(set(a.only) - set(configs))
        if unknown:
            ap.error(f"no configuration {unknown[0]!r} (with these options: {', '.join(configs)})")
        configs = {name: config for name, config in configs.items() if name in a.only}
    # interleaved rounds: the machine is shared and its speed drifts, so each round runs every
    # configuration once and the figures are medians (and best) over the rounds
    runs: dict[str, list] = {name: [] for name in configs}
    runs["skeleton"] = []
    short = write_variant(scenario.path, tmp, timing=dict(duration=COMMAND_DURATION_S))
    commands: dict[str, list] = {c: [] for c in ("single", "processes") if f"{c} + recorder" in configs}
    for _ in range(a.repeat):
        for name, (sc, record, external) in configs.items():
            runs[name].append(lockstep(sc, record, a.breakdown, external, extra_env.get(name)))
        for composition, done in commands.items():
            done.append(command(short, composition))
        if a.skeleton:
            us = skeleton(3000)
            if us is not None:
                runs["skeleton"].append(us)
    dt_us = scenario.timing.dt * 1e6
    out["configurations"] = {}
    for name in configs:
        rs = runs[name]
        us_all = [r["us_per_step"] for r in rs]
        us = statistics.median(us_all)
        figures = {"us_per_step": us, "rtf": dt_us / us, "best_rtf": dt_us / min(us_all)}
        line = f"{name + ':':<40} {us:7.1f} us/step   RTF {figures['rtf']:5.2f}x (best {figures['best_rtf']:.2f}x)"
        if "messages_per_s" in rs[0]:
            figures["recorder_messages_per_s"] = statistics.median(r["messages_per_s"] for r in rs)
            line += f"   recorder {figures['recorder_messages_per_s']:,.0f} msg/s"
        unfaulted = name.removesuffix(", faulted")
        if unfaulted != name and unfaulted in configs:
            # the faults' cost: the median over the rounds of the faulted run's step over the unfaulted
            # one's of the same round (the machine's drift moves both alike)
            figures["over_unfaulted"] = statistics.median(
                f["us_per_step"] / u["us_per_step"] for f, u in zip(rs, runs[unfaulted]))
            line += f"   {figures['over_unfaulted']:.3f}x the unfaulted run's step"
        print(line)
        if a.breakdown:
            figures["breakdown"] = {}
            for proc in rs[0]["breakdown"]:
                parts = {k: statistics.median(r["breakdown"][proc][k] for r in rs if proc in r["breakdown"])
                         for k in ("compute", "loop_rclpy_dds", "kernel", "waiting")}
                figures["breakdown"][proc] = parts
                print(f"    {proc:<16} own Python {parts['compute']:6.1f}   loop/rclpy/DDS {parts['loop_rclpy_dds']:6.1f}"
                      f"   kernel {parts['kernel']:6.1f}   waiting {parts['waiting']:6.1f}   us/step")
        out["configurations"][name] = figures
    out["command"] = {}
    for composition, done in commands.items():
        figures = {"startup_s": statistics.median(r["startup_s"] for r in done),
                   "whole_run_rtf": statistics.median(r["real_time_factor"] for r in done),
                   "wall_s": statistics.median(r["wall_s"] for r in done)}
        out["command"][composition] = figures
        print(f"{f'eps-sim run, {COMMAND_DURATION_S:g} s, {composition}:':<40} start-up {figures['startup_s']:4.2f} s "
              f"(the command to step 1)   whole run {figures['wall_s']:4.2f} s = {figures['whole_run_rtf']:.2f}x real time")
    if runs["skeleton"]:
        us = statistics.median(runs["skeleton"])
        out["skeleton_us_per_step"] = us
        print(f"{'bare-rclpy skeleton:':<40} {us:7.1f} us/step   RTF {1000.0 / us:5.2f}x   "
              f"(4 processes, no physics, the floor to beat)")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
