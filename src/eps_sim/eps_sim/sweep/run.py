"""Running a sweep: every variant through the batch engine and the analysis, rows into a table.

A variant is the base scenario with the spec's parameters as overrides (what a node's ``-p``
applies). Its row: ``variant`` (the id), the parameter values, ``status`` (``ok``, ``invalid: ...``
for a value the parameter checks refuse, ``failed: ...`` for a run or analysis that raised) and
the metrics (``family.name`` of :func:`eps_sim.analysis.compute_metrics`, numbers only).

Out (``DIR``): ``results.csv`` (sorted by variant), ``sweep.json`` (the spec's path and text, the
code version, counts, wall time, the sensitivities), the plots of :mod:`.plots`
(``metrics_over_parameters.png``, ``heatmap.png``, ``sensitivity.png``), ``base_scenario.yaml`` (the base with the spec's duration) and,
while running, ``results.partial.jsonl`` (one line per finished variant): Ctrl-C keeps it, and
``--resume`` runs only the variants it does not hold. Variants run in tasks (:func:`chunk_size`) on
worker processes (``jobs``, default all CPUs), or on a Dask distributed cluster (``scheduler``, or
``DASK_SCHEDULER_ADDRESS``); a task runs its variants as arrays (:func:`run_chunk`), and the table
is the same either way. The progress bar (tqdm, on a terminal) shows the rate and the ETA.
"""
from __future__ import annotations

import csv
import json
import logging
import math
import mmap
import os
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, CancelledError, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any, Optional

import numpy as np

from .. import __version__
from ..params import overrides
from ..params.errors import ParameterError
from ..models.integrators import one_blas_thread
from ..outdir import OutputDirError, check_out_dir
from ..procs import die_with_parent, usable_cpus
from ..scenario import write_variant
from .plots import figure_tasks, prepare_pyplot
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
    """(status, metrics) of one variant, run alone (the batch engine of a single run)."""
    from ..scenario import load_scenario
    try:
        scenario = load_scenario(base, overrides)
    except ParameterError as exc:
        return _invalid(exc), {}
    return _run_alone(scenario, metrics)


def _invalid(exc: ParameterError) -> str:
    """The row's status: the file, key and reason; a value the spec gave is the variant's, not a ROS
    parameter (the loaders' name for an override: eps_sim.params.overrides.SOURCE)."""
    source = exc.file.replace(f"{overrides.SOURCE} over ", "the variant's values over ", 1)
    if source == overrides.SOURCE:
        source = "the variant's values"
    return f"invalid: {' '.join(f'{source}: {exc.key}: {exc.reason}'.split())}"


def _failed(exc: Exception) -> str:
    return f"failed: {type(exc).__name__}: {' '.join(str(exc).split())}"


def _run_alone(scenario: Any, metrics: Optional[tuple[str, ...]]) -> tuple[str, dict]:
    from ..batch.engine import BatchEngine
    try:
        trajectory = BatchEngine(scenario).run()
        return "ok", _metrics_of(trajectory, scenario, metrics, track=True)
    except Exception as exc:  # noqa: BLE001 - one variant's failure is its row's status, not the sweep's end
        return _failed(exc), {}


#: The signals the analysis has read in this process so far: what an array run records (the
#: rest of a trajectory is never looked at, and recording it would bound the variants per run
#: by memory). A variant whose analysis reads one more is run again alone (:class:`_Recorded`).
_READ: set[str] = set()
#: A Dask worker runs tasks in threads: they share _READ (changed and read under this lock) and
#: each has a log buffer of its own.
_READ_LOCK = threading.Lock()
#: Memory for one array run's log, per worker process or thread (the variants per run follow from it).
LOG_BYTES = 720 * 2 ** 20
#: Most variants in one array run (past ~1000 the per-operation cost of numpy is paid off).
MOST_PER_RUN = 1250
#: Fewest variants worth an array run: below this, numpy's cost per operation makes each variant
#: slower than its single run (see docs/SWEEPS.md).
FEWEST_PER_RUN = 48


_BUFFERS = threading.local()


def _log_buffer(shape: tuple[int, ...]) -> np.ndarray:
    """A log of ``shape`` in this thread's one buffer (kept: a new one costs a page fault per 4 KiB
    on its first write). The last run's trajectories are views of it: done with before the next."""
    size = int(np.prod(shape))
    buffer = getattr(_BUFFERS, "log", None)
    if buffer is None or buffer.size < size:
        buffer = _BUFFERS.log = _small_page_array(size)
    return buffer[:size].reshape(shape)


def _small_page_array(size: int) -> np.ndarray:
    """``size`` float64 in memory of 4 KiB pages where the system can tell (Linux), else numpy's own.

    numpy asks for transparent huge pages for a large array; in a virtual machine whose host takes
    back the memory the guest frees, a fresh huge page can cost milliseconds to fault in, and the
    log's first run then took about a second longer than in small pages, with the later runs no faster
    (docs/SWEEPS.md)."""
    try:
        memory = mmap.mmap(-1, size * 8, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
        memory.madvise(mmap.MADV_NOHUGEPAGE)
    except (AttributeError, OSError, ValueError):
        return np.empty(size)
    return np.frombuffer(memory, dtype=np.float64, count=size)


class _NotRecorded(Exception):
    """The analysis asked for a signal the array run did not record."""


class _Recorded(dict):
    """A run's signals of which some were not recorded: asking for one of those (``[]``, ``in``,
    ``get``) raises :class:`_NotRecorded` rather than answering "absent"; ``track`` instead
    notes every name asked for in :data:`_READ`."""

    def __init__(self, signals: dict, names: frozenset, track: bool = False) -> None:
        super().__init__(signals)
        self.names = names
        self.track = track

    def _ask(self, name: Any) -> None:
        if self.track:
            with _READ_LOCK:
                _READ.add(name)
        elif name in self.names and not dict.__contains__(self, name):
            raise _NotRecorded(name)

    def __getitem__(self, name: Any) -> Any:
        self._ask(name)
        return dict.__getitem__(self, name)

    def __contains__(self, name: Any) -> bool:
        self._ask(name)
        return dict.__contains__(self, name)

    def get(self, name: Any, default: Any = None) -> Any:
        self._ask(name)
        return dict.get(self, name, default)


def analysis_of(trajectory: Any, scenario: Any, track: Optional[bool] = None) -> dict[str, Any]:
    """A variant's metrics as ``eps-sim analyze`` gives them ({family: {...}}), on its trajectory with its
    scenario's driver and vehicle; ``track`` (not None): through :class:`_Recorded` (see there)."""
    from ..analysis.manoeuvre import manoeuvre_info
    from ..analysis.metrics import compute_metrics
    from ..analysis.signals import from_trajectory
    from ..batch.engine import signal_names
    run = from_trajectory(trajectory, scenario=scenario)
    if track is not None:
        run.signals = _Recorded(run.signals, frozenset(signal_names()), track)
    return compute_metrics(run, manoeuvre_info(run))[0]


def _metrics_of(trajectory: Any, scenario: Any, metrics: Optional[tuple[str, ...]], track: bool = False) -> dict:
    values = flatten(analysis_of(trajectory, scenario, track))
    if metrics is not None:
        values = {name: values.get(name, math.nan) for name in metrics}
    return values


def run_chunk(base: str, chunk: list[tuple[int, dict[str, float]]],
              metrics: Optional[tuple[str, ...]], how: Optional[dict[str, int]] = None) -> list[tuple[int, str, dict]]:
    """(variant, status, metrics) of each variant of ``chunk`` (a task of a worker).

    The valid variants run as arrays (eps_sim.batch.variants) in runs of as many as fit
    :data:`LOG_BYTES`; variants the array copy cannot run (:class:`NotVectorisable`), and a
    variant whose analysis needs a signal the run did not record, run alone. The rows are the
    same either way (tested). ``how`` (optional) counts the variants by how they ran: ``as
    arrays``, or ``alone: <why>``."""
    from ..scenario import ScenarioFile
    how = {} if how is None else how
    rows: list[tuple[int, str, dict]] = []
    loaded = []
    try:
        base_file = ScenarioFile(base)          # read and checked once for the task
    except ParameterError as exc:
        return [(i, _invalid(exc), {}) for i, _ in chunk]
    for i, values in chunk:
        try:
            loaded.append((i, base_file.load(values)))
        except ParameterError as exc:
            rows.append((i, _invalid(exc), {}))
    if loaded and not _READ:   # learn what the analysis reads from the first variant, run alone
        i, scenario = loaded.pop(0)
        rows.append((i, *_run_alone(scenario, metrics)))
        _count(how, "alone: the first of a worker (it learns which signals the analysis reads)")
    while loaded:
        steps = loaded[0][1].timing.steps
        most = max(1, min(MOST_PER_RUN, LOG_BYTES // (8 * (steps + 1) * max(1, len(_READ)))))
        per_run = math.ceil(len(loaded) / math.ceil(len(loaded) / most))   # equal runs: no small remainder
        group, loaded = loaded[:per_run], loaded[per_run:]
        if len(group) < FEWEST_PER_RUN:
            rows += [(i, *_run_alone(scenario, metrics)) for i, scenario in group]
            _count(how, f"alone: fewer than {FEWEST_PER_RUN} in a task", len(group))
        else:
            rows += _run_group(group, metrics, how)
    return sorted(rows, key=lambda row: row[0])


def _count(how: dict[str, int], key: str, n: int = 1) -> None:
    how[key] = how.get(key, 0) + n


def run_task(base: str, chunk: list[tuple[int, dict[str, float]]],
             metrics: Optional[tuple[str, ...]]) -> tuple[list[tuple[int, str, dict]], dict[str, int]]:
    """A worker's task: (:func:`run_chunk`'s rows, how its variants ran)."""
    one_blas_thread()
    how: dict[str, int] = {}
    return run_chunk(base, chunk, metrics, how), how


def _run_group(group: list, metrics: Optional[tuple[str, ...]], how: dict[str, int]) -> list[tuple[int, str, dict]]:
    from ..batch.engine import signal_names
    from ..batch.variants import NotVectorisable, VariantEngine
    with _READ_LOCK:
        recorded = sorted(_READ & set(signal_names()))
    try:
        engine = VariantEngine([scenario for _, scenario in group])
        trajectories = engine.run(signals=recorded, log=_log_buffer((len(recorded), len(group), engine.steps + 1)))
    except NotVectorisable as exc:
        _count(how, f"alone: not as arrays ({str(exc).splitlines()[0][:200]})", len(group))
        return [(i, *_run_alone(scenario, metrics)) for i, scenario in group]
    rows = []
    diverged = set(engine.diverged)
    for v, ((i, scenario), trajectory) in enumerate(zip(group, trajectories)):
        if v in diverged:      # run alone, its Diverged names the signal and step: the row's status
            rows.append((i, *_run_alone(scenario, metrics)))
            _count(how, "alone: its state diverged in the array run")
            continue
        try:
            rows.append((i, "ok", _metrics_of(trajectory, scenario, metrics)))
            _count(how, "as arrays")
        except _NotRecorded as missing:
            rows.append((i, *_run_alone(scenario, metrics)))   # notes the signal in _READ
            _count(how, f"alone: its analysis read {missing} (recorded from then on)")
        except Exception as exc:  # noqa: BLE001 - as in _run_alone
            rows.append((i, _failed(exc), {}))
            _count(how, "as arrays")
    return rows


def _start_worker(parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the parent's to handle
    die_with_parent(parent)                         # a killed sweep leaves no worker computing on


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


def _check_same_spec(done: dict[int, dict], variants: list[dict], spec: SweepSpec, out: Path) -> None:
    """Refuse (:class:`SweepError`) to resume from rows of another spec: a variant's parameter values, or
    the metrics kept, that differ from this spec's (the table would mix two sweeps)."""
    for i, row in sorted(done.items()):
        for name, value in variants[i].items():
            if row.get(name) != value:
                raise SweepError(f"{out / PARTIAL}: variant {i} has {name} = {row.get(name)!r} there and {value!r} "
                                 f"in {spec.path}: rows of another sweep; resume with its spec, or give another --out")
        if spec.metrics is not None and row["status"] == "ok":
            kept = set(row) - set(variants[i]) - {"variant", "status"}
            if kept != set(spec.metrics):
                other = sorted(kept ^ set(spec.metrics))[0]
                raise SweepError(f"{out / PARTIAL}: variant {i} keeps other metrics than {spec.path} ({other}): rows "
                                 f"of another sweep; resume with its spec, or give another --out")


class SweepError(RuntimeError):
    """The sweep cannot run (e.g. no Dask scheduler at the address given): one line, exit 2."""


def chunk_size(variants: int, jobs: int) -> int:
    """Variants per task: two tasks per worker (the last ones even out), at most MOST_PER_RUN, and
    at least one array run's worth (FEWEST_PER_RUN and a worker's first variant, which runs alone)."""
    return max(1, min(variants, max(FEWEST_PER_RUN + 1, min(MOST_PER_RUN, math.ceil(variants / (2 * jobs))))))


class LocalWorkers:
    """Worker processes of this machine (a Ctrl-C stops the tasks under way: they are run again
    on --resume)."""

    def __init__(self, jobs: Optional[int]):
        self.jobs = max(1, jobs or usable_cpus())
        self.pool = ProcessPoolExecutor(max_workers=self.jobs, initializer=_start_worker, initargs=(os.getpid(),))
        #: what a task's result raises when a worker process was killed: the whole pool is broken
        self.LOST = (BrokenExecutor,)
        self.slots = self.jobs * IN_FLIGHT_PER_JOB

    def submit(self, function, *args):
        return self.pool.submit(function, *args)

    @staticmethod
    def wait_any(futures):
        return wait(futures, return_when=FIRST_COMPLETED)[0]

    def close(self, cancel: bool) -> None:
        if cancel:   # a task can take seconds; the workers ignore SIGINT (the parent's to handle)
            processes = list(getattr(self.pool, "_processes", {}).values())
            for process in processes:
                process.terminate()
            for process in processes:
                process.join(timeout=5.0)
            # A worker stopped while it sent a result leaves the executor's reader waiting for the rest of
            # that message for ever (our end of the result pipe keeps it open), and shutdown, and the
            # interpreter's exit, with it: found as a Ctrl-C'd sweep still alive an hour later. With the
            # workers gone, closing our write end gives the reader EOF (CPython's
            # concurrent.futures.process: the pool then counts as broken and its thread ends).
            writer = getattr(getattr(self.pool, "_result_queue", None), "_writer", None)
            if writer is not None:
                writer.close()
        self.pool.shutdown(wait=True, cancel_futures=cancel)


#: s: how long a sweep waits for the Dask scheduler to answer before it gives up (one line, exit 2).
SCHEDULER_TIMEOUT_S = 10.0


class DaskWorkers:
    """A Dask distributed cluster at ``address``. Its workers need eps_sim and the scenario's files
    at the same paths (a shared file system, the same image)."""

    def __init__(self, address: str, timeout_s: float):
        self.address, self.timeout_s = address, timeout_s
        try:
            from distributed import Client
            from distributed.comm.core import CommClosedError
            self.client = Client(address, timeout=f"{timeout_s}s")
        except (OSError, TimeoutError, ValueError, ImportError) as exc:
            raise SweepError(f"--scheduler {address}: {' '.join(str(exc).split()) or type(exc).__name__}") from None
        #: what the client's calls raise when the scheduler is gone mid-sweep (killed, its machine down):
        #: the futures cancelled ("scheduler-connection-lost") or the connection closed (not any OSError:
        #: a full disk under the partial results is no lost scheduler)
        self.LOST = (CancelledError, CommClosedError, TimeoutError)
        # the client's own log of a lost scheduler is tracebacks on stderr; the sweep says it in one line
        self._levels = {name: logging.getLogger(name).level for name in
                        ["distributed", *(n for n in logging.root.manager.loggerDict if n.startswith("distributed."))]}
        for name in self._levels:
            logging.getLogger(name).setLevel(logging.CRITICAL)
        threads = sum(self.client.nthreads().values())
        if not threads:   # an adaptive cluster starts workers for the tasks it is given; a bare scheduler never will
            print(f"eps-sim sweep: the scheduler at {address} has no workers yet: the tasks wait for them "
                  f"(dask worker {address}; Ctrl-C stops)", file=sys.stderr)
        self.jobs = max(1, threads)
        self.slots = 2 * self.jobs

    def submit(self, function, *args):
        return self.client.submit(function, *args, pure=False)

    @staticmethod
    def wait_any(futures):
        from distributed import wait as dask_wait
        return dask_wait(list(futures), return_when="FIRST_COMPLETED").done

    def close(self, cancel: bool) -> None:
        try:
            self.client.close(timeout=self.timeout_s)
        except self.LOST:
            pass                 # a scheduler already gone: nothing to close there
        finally:
            for name, level in self._levels.items():
                logging.getLogger(name).setLevel(level)


def run_sweep(spec: SweepSpec, out: Path, *, jobs: Optional[int] = None, resume: bool = False,
              progress: bool = True, scheduler: Optional[str] = None,
              scheduler_timeout_s: float = SCHEDULER_TIMEOUT_S) -> dict[str, Any]:
    """Run every variant of ``spec`` not yet in ``out`` (``resume``); returns the sweep's summary.
    ``scheduler``: a Dask distributed scheduler's address (default: ``DASK_SCHEDULER_ADDRESS``, else
    worker processes here). KeyboardInterrupt leaves the finished variants in ``out`` (see the
    module doc) and propagates."""
    scheduler = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    try:
        check_out_dir(out)          # a file where the directory must be, or no right to write: one line
        out.mkdir(parents=True, exist_ok=True)
    except OutputDirError as exc:
        raise SweepError(f"--out {exc}") from None
    except OSError as exc:
        raise SweepError(f"--out {out}: cannot be created ({exc.strerror})") from None
    variants = spec.variants()
    done = read_partial(out, len(variants)) if resume else {}
    _check_same_spec(done, variants, spec, out)
    if not resume:
        (out / PARTIAL).unlink(missing_ok=True)
    base = str(base_scenario(spec, out))
    todo = [i for i in range(len(variants)) if i not in done]
    t0 = time.monotonic()
    runner = DaskWorkers(scheduler, scheduler_timeout_s) if scheduler else LocalWorkers(jobs)
    jobs = runner.jobs
    bar = _progress(len(variants), len(done), progress)
    cancelled = False
    with open(out / PARTIAL, "a", encoding="utf-8") as partial:
        pending: dict[Any, int] = {}
        warmed = False
        how: dict[str, int] = {}
        size = chunk_size(len(todo), jobs)
        chunks = (todo[k:k + size] for k in range(0, len(todo), size))
        try:
            while True:
                while len(pending) < runner.slots:
                    chunk = next(chunks, None)
                    if chunk is None:
                        if not warmed and isinstance(runner, LocalWorkers):
                            # queued behind the last chunks: a worker that runs dry imports the plotting
                            # library while the others finish (it draws the figures next, _write_results)
                            for _ in range(jobs):
                                runner.submit(prepare_pyplot)
                        warmed = True
                        break
                    pending[runner.submit(run_task, base, [(i, variants[i]) for i in chunk], spec.metrics)] = len(chunk)
                if not pending:
                    break
                for future in runner.wait_any(pending):
                    pending.pop(future)
                    finished, task_how = future.result()
                    for key, n in task_how.items():
                        how[key] = how.get(key, 0) + n
                    for i, status, metrics in finished:
                        row = {"variant": i, **variants[i], "status": status, **metrics}
                        done[i] = row
                        partial.write(json.dumps(row) + "\n")
                        if bar is not None:
                            bar.update(1)
                    partial.flush()
            table = [done[i] for i in sorted(done)]
            figures = _write_results(spec, table, out, runner)
        except KeyboardInterrupt:
            cancelled = True
            for future in pending:
                future.cancel()
            raise
        except runner.LOST as exc:   # a worker process killed (by a user, or out of memory), a scheduler gone
            kept = (f"the {len(done)} of {len(variants)} finished are kept in {out / PARTIAL}; run the rest with: "
                    f"eps-sim sweep {spec.path} --out {out} --resume")
            if isinstance(runner, LocalWorkers):
                raise SweepError(f"a worker process died (killed, or out of memory) with variants still to run: "
                                 f"{kept}") from None
            why = "its tasks cancelled: the connection lost" if isinstance(exc, CancelledError) else \
                " ".join(str(exc).split()) or type(exc).__name__
            raise SweepError(f"--scheduler {runner.address}: the scheduler was lost with variants still to run "
                             f"({why}): {kept} --scheduler ADDRESS") from None
        finally:
            runner.close(cancelled)
            if bar is not None:
                bar.close()
    summary = {"spec": str(spec.path), "spec_text": spec.path.read_text(encoding="utf-8"),
               "eps_sim_version": __version__, "variants": len(variants),
               "ok": sum(r["status"] == "ok" for r in done.values()),
               "invalid": sum(r["status"].startswith("invalid") for r in done.values()),
               "failed": sum(r["status"].startswith("failed") for r in done.values()),
               "wall_s": round(time.monotonic() - t0, 3), "jobs": jobs,
               "how_run": dict(sorted(how.items())), **figures}
    (out / "sweep.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    (out / PARTIAL).unlink(missing_ok=True)
    return summary


def _write_results(spec: SweepSpec, table: list[dict], out: Path, runner: Any) -> dict:
    """``results.csv`` and the figures (:mod:`.plots`); returns the summary's ``plots`` and
    ``sensitivity``. Local workers, idle by now, draw the figures side by side while this process
    writes the table; with a cluster this process draws them (its workers may not share this file system)."""
    tasks, figures = figure_tasks(table, [p.name for p in spec.parameters], spec.metrics, out)
    drawing = [runner.submit(function, *args) for function, args in tasks] if isinstance(runner, LocalWorkers) else None
    write_table(spec, table, out / RESULTS)
    try:
        names = [future.result() for future in drawing] if drawing is not None else None
    except BrokenExecutor:       # a worker died drawing: this process draws them
        names = None
    if names is None:
        names = [function(*args) for function, args in tasks]
    return {"plots": names, **figures}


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
    """The sweep's bar (eps_sim.progress: on a terminal, not with --quiet), or None if not ``wanted``."""
    if not wanted:
        return None
    from .. import progress
    return progress.bar(total=total, initial=initial, unit="variant", desc="sweep")