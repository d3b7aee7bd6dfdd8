#!/usr/bin/env python3
"""Benchmark: sweep throughput (variant-steps per second) against the single-run batch engine, same run.

    .venv/bin/python scripts/bench_sweep.py --variants 2000 [--jobs 2] [--repeat 3] [--breakdown]

Runs the first VARIANTS variants of config/sweeps/step_steer_10k.yaml (the same spec with a smaller
n: the same sampling, fewer rows) through ``eps-sim sweep``'s engine, and the default scenario through
the batch engine alone, interleaved; prints medians, the ratio, how the variants ran and the peak
memory of the sweep's processes. ``--breakdown``: where a variant's time goes, measured in this
process on one array run of 1000 variants (loading its scenario, building its parts and the array
copy, the array run, the analysis). A benchmark, not a test: the figures depend on the machine.
"""
from __future__ import annotations

import argparse
import dataclasses
import resource
import statistics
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
    a = ap.parse_args()
    spec = dataclasses.replace(load_spec(a.spec), n=a.variants)
    steps = load_scenario(spec.scenario).timing.steps if spec.duration is None else round(spec.duration * 1000)
    batch, sweep = [], []
    for _ in range(a.repeat):
        scenario = load_scenario(spec.scenario)
        # the single run: SINGLE_RUNS a round (36 ms each: one alone swings with the machine by +-25 %)
        batch += [BatchEngine(scenario).run().wall_time_s / scenario.timing.steps for _ in range(SINGLE_RUNS)]
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            summary = run_sweep(spec, Path(tmp), jobs=a.jobs, progress=False)
            sweep.append(time.perf_counter() - t0)
    single = 1.0 / statistics.median(batch)
    rate = a.variants * steps / statistics.median(sweep)
    peak_mib = max(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss,
                   resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) / 1024
    print(f"single-run batch engine: {single:12,.0f} steps/s ({1e6 / single:.2f} us/step)")
    print(f"sweep, {a.variants} variants x {steps} steps on {summary['jobs']} worker(s): {rate:12,.0f} variant-steps/s "
          f"({statistics.median(sweep):.1f} s, analysis included) = {rate / single:.2f}x the single run; "
          f"{summary['ok']} ok; peak memory of a process {peak_mib:.0f} MiB")
    print(f"how the variants ran: {summary['how_run']}")
    if a.breakdown:
        breakdown(spec, steps)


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
