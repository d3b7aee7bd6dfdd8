"""Running a sweep: every variant through the batch engine and the analysis, rows into a table.

A variant is the base scenario with the spec's parameters as overrides (what ``eps-sim run -p``
applies). Its row: ``variant`` (the id), the parameter values, ``status`` (``ok``, ``invalid: ...``
for a value the parameter checks refuse, ``failed: ...`` for a run or analysis that raised) and
the metrics (``family.name`` of :func:`eps_sim.analysis.compute_metrics`, numbers only).

Out (``DIR``): ``results.csv`` (sorted by variant), ``sweep.json`` (the spec's path and text, the
code version, counts, wall time, the sensitivities), the plots of :mod:`.plots`
(``metrics_over_parameters.png``, ``heatmap.png``, ``sensitivity.png``), ``base_scenario.yaml`` (the base with the spec's duration) and,
while running, ``results.partial.jsonl`` (one line per finished variant): Ctrl-C keeps it, and
``--resume`` runs only the variants it does not hold. Variants run in worker processes (``jobs``,
default all CPUs), or on a Dask distributed cluster (``scheduler``, or ``DASK_SCHEDULER_ADDRESS``)
in tasks of 16 variants; the table is the same either way. The progress bar (tqdm, on a
terminal) shows the rate and the ETA.
"""
from __future__ import annotations

import csv
import json
import math
import os
import signal
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any, Optional

from .. import __version__
from ..params.errors import ParameterError
from ..scenario import write_variant
from .spec import SweepSpec

PARTIAL = "results.partial.jsonl"
RESULTS = "results.csv"
#: variants in flight per worker (keeps the workers busy without queueing the whole sweep)
IN_FLIGHT_PER_JOB = 4


def base_scenario(spec: SweepSpec, out: Path) -> Path:
    """The base scenario with the spec's duration, written into ``out`` (its variants' common part)."""
    sections = {"timing": {"duration": spec.duration}} if spec.duration is not None else {}
    written = write_variant(spec.scenario, out, **sections)
    target = out / "base_scenario.yaml"
    written.replace(target)
    return target


def flatten(metrics: dict[str, Any], prefix: str = "") -> dict[str, float]:
    """{family: {name: value, ...}} -> {"family.name": value} for the numbers (lists, text left out)."""
    flat: dict[str, float] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, name + "."))
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            flat[name] = float(value)
    return flat


def run_variant(base: str, overrides: dict[str, float], metrics: Optional[tuple[str, ...]]) -> tuple[str, dict]:
    """(status, metrics) of one variant (in a worker process)."""
    from ..analysis.manoeuvre import manoeuvre_info
    from ..analysis.metrics import compute_metrics
    from ..analysis.signals import from_trajectory
    from ..batch.engine import BatchEngine
    from ..scenario import load_scenario
    try:
        scenario = load_scenario(base, overrides)
    except ParameterError as exc:
        return f"invalid: {' '.join(str(exc).split())}", {}
    try:
        run = from_trajectory(BatchEngine(scenario).run(), scenario=scenario)   # the variant's driver and vehicle
        values = flatten(compute_metrics(run, manoeuvre_info(run))[0])
    except Exception as exc:  # noqa: BLE001 - one variant's failure is its row's status, not the sweep's end
        return f"failed: {type(exc).__name__}: {' '.join(str(exc).split())}", {}
    if metrics is not None:
        values = {name: values.get(name, math.nan) for name in metrics}
    return "ok", values


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the parent's to handle


def read_partial(out: Path, variants: int) -> dict[int, dict]:
    """The rows of finished variants in ``out`` (an interrupted sweep), by variant id; a line that
    is not a row of one of ``variants`` (cut by the interruption, edited) is run again."""
    rows: dict[int, dict] = {}
    path = out / PARTIAL
    if path.exists():
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                row = json.loads(line)
                i = row["variant"]
                if type(i) is int and 0 <= i < variants and isinstance(row.get("status"), str):
                    rows[i] = row
            except (ValueError, KeyError, TypeError):
                continue          # a line cut by the interruption
    return rows


class SweepError(RuntimeError):
    """The sweep cannot run (e.g. no Dask scheduler at the address given): one line, exit 2."""


def run_chunk(base: str, chunk: list[tuple[int, dict[str, float]]],
              metrics: Optional[tuple[str, ...]]) -> list[tuple[int, str, dict]]:
    """(variant, status, metrics) of each variant of ``chunk`` (a task of a worker)."""
    return [(i, *run_variant(base, overrides, metrics)) for i, overrides in chunk]


class _Local:
    """Worker processes of this machine; a task is one variant (the progress bar moves with each)."""
    chunk = 1

    def __init__(self, jobs: Optional[int]):
        self.jobs = max(1, jobs or os.cpu_count() or 1)
        self.pool = ProcessPoolExecutor(max_workers=self.jobs, initializer=_ignore_sigint)
        self.slots = self.jobs * IN_FLIGHT_PER_JOB

    def submit(self, *args):
        return self.pool.submit(run_chunk, *args)

    @staticmethod
    def wait_any(futures):
        return wait(futures, return_when=FIRST_COMPLETED)[0]

    def close(self, cancel: bool) -> None:
        self.pool.shutdown(wait=True, cancel_futures=cancel)


class _Dask:
    """A Dask distributed cluster at ``address``; a task is ``chunk`` variants. Its workers
    need eps_sim and the scenario's files at the same paths (a shared file system, the same image)."""
    chunk = 16

    def __init__(self, address: str):
        try:
            from distributed import Client
            self.client = Client(address, timeout="10s")
        except (OSError, TimeoutError, ValueError, ImportError) as exc:
            raise SweepError(f"--scheduler {address}: {' '.join(str(exc).split()) or type(exc).__name__}") from None
        self.jobs = max(1, sum(self.client.nthreads().values()))
        self.slots = 2 * self.jobs

    def submit(self, *args):
        return self.client.submit(run_chunk, *args, pure=False)

    @staticmethod
    def wait_any(futures):
        from distributed import wait as dask_wait
        return dask_wait(list(futures), return_when="FIRST_COMPLETED").done

    def close(self, cancel: bool) -> None:
        self.client.close()


def run_sweep(spec: SweepSpec, out: Path, *, jobs: Optional[int] = None, resume: bool = False,
              progress: bool = True, scheduler: Optional[str] = None) -> dict[str, Any]:
    """Run every variant of ``spec`` not yet in ``out`` (``resume``); returns the sweep's summary.
    ``scheduler``: a Dask distributed scheduler's address (default: ``DASK_SCHEDULER_ADDRESS``, else
    worker processes here). KeyboardInterrupt leaves the finished variants in ``out`` (see the
    module doc) and propagates."""
    scheduler = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    out.mkdir(parents=True, exist_ok=True)
    variants = spec.variants()
    done = read_partial(out, len(variants)) if resume else {}
    if not resume:
        (out / PARTIAL).unlink(missing_ok=True)
    base = str(base_scenario(spec, out))
    todo = [i for i in range(len(variants)) if i not in done]
    t0 = time.monotonic()
    runner = _Dask(scheduler) if scheduler else _Local(jobs)
    jobs = runner.jobs
    bar = _progress(len(variants), len(done), progress)
    cancelled = False
    with open(out / PARTIAL, "a", encoding="utf-8") as partial:
        pending: dict[Any, int] = {}
        chunks = (todo[k:k + runner.chunk] for k in range(0, len(todo), runner.chunk))
        try:
            while True:
                while len(pending) < runner.slots:
                    chunk = next(chunks, None)
                    if chunk is None:
                        break
                    pending[runner.submit(base, [(i, variants[i]) for i in chunk], spec.metrics)] = len(chunk)
                if not pending:
                    break
                for future in runner.wait_any(pending):
                    pending.pop(future)
                    for i, status, metrics in future.result():
                        row = {"variant": i, **variants[i], "status": status, **metrics}
                        done[i] = row
                        partial.write(json.dumps(row) + "\n")
                        if bar is not None:
                            bar.update(1)
                    partial.flush()
        except KeyboardInterrupt:
            cancelled = True
            for future in pending:
                future.cancel()
            raise
        finally:
            runner.close(cancelled)
            if bar is not None:
                bar.close()
    table = [done[i] for i in sorted(done)]
    write_table(spec, table, out / RESULTS)
    from .plots import plot_sweep
    figures = plot_sweep(table, [p.name for p in spec.parameters], spec.metrics, out)
    summary = {"spec": str(spec.path), "spec_text": spec.path.read_text(encoding="utf-8"),
               "eps_sim_version": __version__, "variants": len(variants),
               "ok": sum(r["status"] == "ok" for r in done.values()),
               "invalid": sum(r["status"].startswith("invalid") for r in done.values()),
               "failed": sum(r["status"].startswith("failed") for r in done.values()),
               "wall_s": round(time.monotonic() - t0, 3), "jobs": jobs, **figures}
    (out / "sweep.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    (out / PARTIAL).unlink(missing_ok=True)
    return summary


def write_table(spec: SweepSpec, rows: list[dict], path: Path) -> None:
    """``results.csv``: variant, the parameters, status, then the metrics (sorted by name)."""
    head = ["variant", *(p.name for p in spec.parameters), "status"]
    metric_names = sorted({k for r in rows for k in r} - set(head))
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=head + metric_names, restval="")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    tmp.replace(path)


def _progress(total: int, initial: int, wanted: bool):
    if not wanted or not sys.stderr.isatty():
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, initial=initial, unit="variant", desc="sweep", file=sys.stderr)
