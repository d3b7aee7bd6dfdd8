#!/usr/bin/env python3
"""Benchmark: sweep throughput (variant-steps per second) against the single-run batch engine, same run.

    .venv/bin/python scripts/bench_sweep.py --variants 2000 [--jobs 2] [--repeat 3] [--breakdown]

Runs the first VARIANTS variants of config/sweeps/step_steer_10k.yaml (the same spec with a smaller
n: the same sampling, fewer rows) through ``eps-sim sweep``'s engine, and the default scenario through
the batch engine alone, interleaved; prints medians, the ratio, how the variants ran and the peak
memory of the sweep's processes. Each measurement of a round runs in a fresh interpreter (the sweep's
workers are forks of it), and the rounds interleave: the machine's speed switches under a run
(docs/SWEEPS.md), so a figure is worth only its median against the baseline measured in the same minutes. ``--breakdown``: where a variant's time goes, measured in this
process on one array run of 1000 variants (loading its scenario, building its parts and the array
copy, the array run, the analysis). A benchmark, not a test: the figures depend on the machine.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from eps_sim.batch.engine import BatchEngine
from eps_sim.scenario import ScenarioFile, load_scenario
from eps_sim.sweep.run import run_sweep
from eps_sim.sweep.spec import load_spec

REPO = Path(__file__).resolve().parents[1]
#: single runs of the batch engine in each round, interleaved with the sweeps; the figure is their median
SINGLE_RUNS = 7


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(REPO / "config" / "sweeps" / "step_steer_10k.yaml"))
    ap.add_argument("--variants", type=int, default=200)
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--breakdown", action="store_true")
    ap.add_argument("--measure", choices=("single", "sweep"), help=argparse.SUPPRESS)   # one round's part, in a child
    a = ap.parse_args()
    spec = dataclasses.replace(load_spec(a.spec), n=a.variants)
    steps = load_scenario(spec.scenario).timing.steps if spec.duration is None else round(spec.duration * 1000)
    if a.measure:
        print(json.dumps(measure_single(spec) if a.measure == "single" else measure_sweep(spec, a.jobs)))
        return
    singles, sweeps = [], []
    for _ in range(a.repeat):
        singles.append(in_fresh_process(a, "single"))
        sweeps.append(in_fresh_process(a, "sweep"))
    per_step = [r["s_per_step"] for r in singles]
    single = 1.0 / statistics.median(per_step)
    wall = statistics.median(r["wall_s"] for r in sweeps)
    rate = a.variants * steps / wall
    last = sweeps[-1]
    walls = ", ".join(f"{r['wall_s']:.1f}" for r in sweeps)
    print(f"single-run batch engine: {single:12,.0f} steps/s ({1e6 / single:.2f} us/step; by process "
          f"{', '.join(f'{1e6 * x:.2f}' for x in per_step)})")
    print(f"sweep, {a.variants} variants x {steps} steps on {last['jobs']} worker(s): {rate:12,.0f} variant-steps/s "
          f"({wall:.1f} s, analysis included; by process {walls}) "
          f"= {rate / single:.2f}x the single run; {last['ok']} ok; peak memory of a process "
          f"{max(r['peak_mib'] for r in sweeps):.0f} MiB")
    print(f"how the variants ran: {last['how_run']}")
    if a.breakdown:
        breakdown(spec, steps)


def in_fresh_process(a: argparse.Namespace, what: str) -> dict:
    """One measurement (:func:`measure_single` or :func:`measure_sweep`) in a new interpreter."""
    command = [sys.executable, __file__, "--spec", a.spec, "--variants", str(a.variants), "--measure", what]
    if a.jobs is not None:
        command += ["--jobs", str(a.jobs)]
    done = subprocess.run(command, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.splitlines()[-1])


def measure_single(spec) -> dict:
    """The single-run batch engine on the spec's scenario: the median of SINGLE_RUNS runs (36 ms each:
    one alone swings with the machine by +-25 %)."""
    scenario = load_scenario(spec.scenario)
    runs = [BatchEngine(scenario).run().wall_time_s / scenario.timing.steps for _ in range(SINGLE_RUNS)]
    return {"s_per_step": statistics.median(runs)}


def measure_sweep(spec, jobs) -> dict:
    """One sweep of ``spec`` through ``eps-sim sweep``'s engine: its wall time, summary and peak memory."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        summary = run_sweep(spec, Path(tmp), jobs=jobs, progress=False)
        wall = time.perf_counter() - t0
    peak_mib = max(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss,
                   resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) / 1024
    return {"wall_s": wall, "jobs": summary["jobs"], "ok": summary["ok"], "how_run": summary["how_run"],
            "peak_mib": peak_mib}


def breakdown(spec, steps: int, count: int = 1000) -> None:
    """Milliseconds per variant of each phase of one array run of ``count`` variants, in this process."""
    from eps_sim.batch.variants import VariantEngine
    from eps_sim.sweep import run as sweep_run
    from eps_sim.models.integrators import one_blas_thread
    one_blas_thread()   # as in a sweep's worker
    variants = dataclasses.replace(spec, n=max(spec.n, count)).variants()[:count]
    with tempfile.TemporaryDirectory() as tmp:
        base = str(sweep_run.base_scenario(spec, Path(tmp)))
        sweep_run.run_chunk(base, list(enumerate(variants[:60])), spec.metrics)   # learn the signals, warm up
        t0 = time.perf_counter()
        base_file = ScenarioFile(base)
        scenarios = [base_file.load(v) for v in variants]
        t1 = time.perf_counter()
        engine = VariantEngine(scenarios)
        t2 = time.perf_counter()
        recorded = sorted(sweep_run._READ & set(engine._outputs_names))
        log = sweep_run._log_buffer((len(recorded), count, engine.steps + 1))
        log.fill(0.0)           # mapped, as a worker's buffer is after its first run
        t_run = time.perf_counter()
        runs = engine.run(signals=recorded, log=log)
        t3 = time.perf_counter()
        for scenario, trajectory in zip(scenarios, runs):
            sweep_run._metrics_of(trajectory, scenario, spec.metrics)
        t4 = time.perf_counter()
    per = 1e3 / count
    print(f"one array run of {count} variants, ms per variant: load {per * (t1 - t0):.2f}, parts and array copy "
          f"{per * (t2 - t1):.2f}, run {per * (t3 - t_run):.2f} ({(t3 - t_run) / count / steps * 1e6:.3f} us per "
          f"variant-step, {len(recorded)} signals recorded), analysis {per * (t4 - t3):.2f}")


if __name__ == "__main__":
    main()
