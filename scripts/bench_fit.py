#!/usr/bin/env python3
"""Benchmark: a fit of 5 parameters to 60 s of 1 kHz data, against one replay of that data, same run.

    .venv/bin/python scripts/bench_fit.py [--repeat 3] [--bags DIR]

The known answer (config/fit/known_answer.yaml: step, swept sine and weave, 60 s in all, recorded by
scripts/record_known_answer.py into DIR, or a temporary directory) with its five changed values and
the torque sensor's offset fitted, every second of it as train data (its test segments and the
undetermined handwheel inertia left out). Interleaved rounds of: the fit with the Jacobian's replays
on worker processes (the default), the same fit in one process (--jobs 1), and one replay of all the
data (the baseline: what a fit costs per evaluation). Prints the medians, the replays each fit took
and the parameters it found. A benchmark, not a test: the figures depend on the machine.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from eps_sim.fit.known_answer import load_known_answer, record
from eps_sim.fit.problem import FitProblem
from eps_sim.fit.solve import fit
from eps_sim.fit.spec import load_spec

REPO = Path(__file__).resolve().parents[1]
SPEC = REPO / "config" / "fit" / "known_answer.yaml"
ANSWER = REPO / "config" / "fit" / "known_answer_recordings.yaml"


def bench_spec(directory: Path) -> Path:
    """known_answer.yaml with all of every recording as train data and five file parameters."""
    data = yaml.safe_load(SPEC.read_text(encoding="utf-8"))
    data["vehicle"] = str((SPEC.parent / data["vehicle"]).resolve())
    data["controller"] = str((SPEC.parent / data["controller"]).resolve())
    for recording in data["recordings"]:
        recording.pop("test", None)
    data["parameters"].pop("vehicle.steering.handwheel_inertia")
    path = directory / "bench_fit.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--bags", default=None, help="the known-answer bags (default: record them into a temporary directory)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        bags = Path(a.bags) if a.bags else tmp / "bags"
        if not (bags / "step").exists():
            record(load_known_answer(ANSWER), bags)
        spec = load_spec(bench_spec(tmp), bag_dir=bags)
        problem = FitProblem(spec, tmp / "work")
        seconds = sum(problem.segments[i].steps * problem.dt for i in problem.train)
        files = sum(p.offset_of is None for p in problem.parameters)
        print(f"{files} file parameters + {len(problem.parameters) - files} offset, {seconds:.0f} s of train data "
              f"at {problem.dt * 1e3:g} ms ({len(problem.train)} segments)")
        x0 = np.array([p.start for p in problem.parameters])
        times: dict[str, list[float]] = {"fit (workers)": [], "fit (--jobs 1)": [], "one replay": []}
        results = {}
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            problem.simulate(x0, problem.train)
            times["one replay"].append(time.perf_counter() - t0)
            for label, jobs in (("fit (workers)", None), ("fit (--jobs 1)", 1)):
                t0 = time.perf_counter()
                results[label] = fit(problem, jobs=jobs)
                times[label].append(time.perf_counter() - t0)
        replay = statistics.median(times["one replay"])
        for label, values in times.items():
            median = statistics.median(values)
            extra = "" if label == "one replay" else (f", {results[label].evaluations} replays, "
                                                     f"converged {results[label].converged}")
            print(f"{label:16s} median {median:7.2f} s (runs: {', '.join(f'{v:.2f}' for v in values)}) = "
                  f"{median / replay:5.1f} replays{extra}")
        print(f"one replay: {replay / (seconds / problem.dt) * 1e6:.1f} us per step")
        best = results["fit (workers)"]
        for p, x, se in zip(problem.parameters, best.x, best.standard_errors):
            print(f"  {p.name}: {x:.6g} +- {se:.3g} {p.unit}")


if __name__ == "__main__":
    main()
