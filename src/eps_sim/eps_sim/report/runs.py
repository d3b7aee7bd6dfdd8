"""The report's runs: scenario files (seed000_*.yaml, shortened with ``quick``) run through the
ROS nodes with the recorder (``engine='ros'``, default: each figure from a recorded bag) or in
the batch engine (``engine='batch'``, no ROS, same numbers bit for bit).

ROS runs go through :func:`eps_sim.runner.run_scenario`, each in its own worker process (the
runner handles SIGINT/SIGTERM/SIGHUP, so it must own a main thread; a worker dies with the report,
eps_sim.procs.die_with_parent, and its nodes with it) with localhost-only discovery, up to ``jobs``
of them at once, each on a ROS domain id reserved for it (eps_sim.testing.domains: no other process
on the host holds it). With ``ROS_DOMAIN_ID`` set, every run uses that domain instead, one at a
time. Each bag is checked against the batch engine (they are equal bit for bit). A bag that does not
match, or a run stopped by a lockstep integrity violation (exit 4: a foreign publisher on its
domain), fails the report at once: repeating it would hide what went wrong. A run that failed
otherwise (e.g. a timeout on a loaded machine) is repeated.
"""
from __future__ import annotations

import copy
import math
import os
import time
from concurrent.futures import BrokenExecutor, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Callable, Iterator, Optional, Sequence

import yaml

from .. import paths
from ..params.yamlfile import read_yaml
from ..lockstep.protocol import EXIT_INTEGRITY
from ..procs import die_of, die_with_parent, usable_cpus
from ..testing.domains import DomainLease, DomainReservationError, reserve_domain

SWEEP_SPEEDS = (5.0, 10.0, 20.0, 30.0, 40.0, 50.0, 55.9017, 65.0, 80.0, 100.0)
QUICK_SWEEP_SPEEDS = (10.0, 30.0, 55.9017, 80.0)
QUICK_SWEEP_HOLD_S = 6.0
QUICK_STEP = {"duration": 3.0, "start_time": 0.3}
#: bag vs batch engine: equal bit for bit except roll/yaw, which pass through the odom quaternion
BATCH_TOLERANCE = 1e-12
#: The largest ROS domain id (Fast DDS port mapping on Linux).
MAX_DOMAIN_ID = 232


class ReportError(RuntimeError):
    """A report run failed (the message names the run and points at its logs)."""


@dataclass(frozen=True)
class RunSpec:
    """One run: its name, the base scenario in config/scenarios, and what ``quick`` changes."""

    name: str
    base: str
    kind: str                 # 'step' or 'sweep'


def run_specs(quick: bool) -> list[RunSpec]:
    specs = [RunSpec("step_bicycle", "seed000_step_bicycle", "step"),
             RunSpec("step_roll3dof", "seed000_step_roll3dof", "step"),
             RunSpec("sweep_bicycle", "seed000_yaw_gain_sweep", "sweep")]
    if not quick:
        specs.append(RunSpec("sweep_roll3dof", "seed000_yaw_gain_sweep_roll3dof", "sweep"))
    return specs


def speed_table(speeds: Sequence[float], hold_s: float, ramp_s: float = 1.0) -> tuple[list[float], list[float]]:
    """(times, speeds) of a stepped table: plateaus of ``hold_s`` joined by ``ramp_s`` ramps."""
    times, table = [0.0], [float(speeds[0])]
    for i, u in enumerate(speeds):
        if i:
            times.append(times[-1] + ramp_s)
            table.append(float(u))
        times.append(times[-1] + hold_s)
        table.append(float(u))
    return times, table


def scenario_file(spec: RunSpec, quick: bool, directory: Path) -> Path:
    """Write the run's scenario (the config file, shortened when ``quick``) into ``directory``."""
    data: dict[str, Any] = read_yaml(paths.config_dir() / "scenarios" / f"{spec.base}.yaml")
    data = copy.deepcopy(data)
    data["vehicle"] = str(paths.resolve(data["vehicle"], paths.config_dir() / "scenarios"))
    if data.get("controller") not in (None, "none"):
        data["controller"] = str(paths.resolve(data["controller"], paths.config_dir() / "scenarios"))
    if quick and spec.kind == "step":
        data["timing"]["duration"] = QUICK_STEP["duration"]
        data["driver"]["manoeuvre"]["start_time"] = QUICK_STEP["start_time"]
    if quick and spec.kind == "sweep":
        times, table = speed_table(QUICK_SWEEP_SPEEDS, QUICK_SWEEP_HOLD_S)
        data["driver"]["speed"] = {"type": "table", "time": times, "speed": table}
        data["timing"]["duration"] = times[-1]
    data["name"] = f"{data['name']}{'_quick' if quick else ''}"
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{spec.name}.yaml"
    path.write_text("# written by eps-sim report from config/scenarios/" + spec.base + ".yaml\n"
                    + yaml.safe_dump(data, sort_keys=False))
    return path


def user_domain() -> Optional[int]:
    """The caller's ``ROS_DOMAIN_ID``, or None when it is unset (then each run reserves its own)."""
    text = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return None
    if not text.isdigit() or int(text) > MAX_DOMAIN_ID:
        raise ReportError(f"ROS_DOMAIN_ID = {text!r}: must be an integer from 0 to {MAX_DOMAIN_ID}")
    return int(text)


@contextmanager
def run_domains(n: int) -> Iterator[list[int]]:
    """ROS domain ids for ``n`` runs: the caller's ``ROS_DOMAIN_ID`` for every run, or else ``n``
    ids reserved (:func:`eps_sim.testing.domains.reserve_domain`) until the ``with`` ends."""
    own = user_domain()
    if own is not None:
        yield [own] * n
        return
    leases: list[DomainLease] = []
    try:
        try:
            leases = [reserve_domain() for _ in range(n)]
        except DomainReservationError as exc:
            raise ReportError(str(exc)) from None
        yield [lease.domain_id for lease in leases]
    finally:
        for lease in leases:
            lease.release()


def _run_ros(scenario_path: str, out: str, domain_id: int, wall_timeout_s: float) -> dict[str, Any]:
    """Worker: one scenario through the nodes with the recorder (bag in OUT/bag)."""
    from ..runner import run_scenario
    from ..scenario import load_scenario
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    t0 = time.monotonic()
    result = run_scenario(load_scenario(scenario_path), Path(out), env=env, overwrite=True,
                          wall_timeout_s=wall_timeout_s)
    if result.stopped_by is not None:   # told to stop (the report died or was interrupted): no next task
        die_of(result.stopped_by)
    return {"returncode": result.returncode, "message": result.message, "stats": result.stats,
            "wall_s": time.monotonic() - t0, "path": str(Path(out) / "bag"), "domain_id": domain_id}


def _run_batch(scenario_path: str, out: str) -> dict[str, Any]:
    from ..batch.engine import run_batch
    from ..scenario import load_scenario
    t0 = time.monotonic()
    traj = run_batch(load_scenario(scenario_path), out)
    return {"returncode": 0, "message": "", "stats": {"step": len(traj.time) - 1, "rtf": traj.real_time_factor},
            "wall_s": time.monotonic() - t0, "path": str(Path(out) / "trajectory.npz")}


def check_against_batch(bag: str, scenario_path: str) -> float:
    """Max |bag − batch engine| over every signal both have (0 for an intact lockstep recording).

    The lockstep equals the batch engine bit for bit, so a difference means the recording is not
    this scenario's (e.g. another run on the same ROS domain leaked into it)."""
    import numpy as np

    from ..analysis.signals import load_signals
    from ..batch.engine import BatchEngine
    from ..scenario import load_scenario
    run = load_signals(bag)
    traj = BatchEngine(load_scenario(scenario_path)).run()
    worst = 0.0
    for name, values in run.signals.items():
        if name in traj.signals:
            ref = traj.signals[name]
            if ref.shape != values.shape:
                return math.inf
            worst = max(worst, float(np.max(np.abs(values - ref))))
    return worst


def _attempt(specs: Sequence[RunSpec], scenarios: dict[str, Path], out: Path, jobs: int,
             wall_timeout_s: float, on_done: Callable[[str], Any]) -> dict[str, dict[str, Any]]:
    with run_domains(len(specs)) as ids:
        # runs on one domain would hear each other: on the caller's own domain they run one at a time
        workers = jobs if len(set(ids)) == len(ids) else 1
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"),
                                 initializer=die_with_parent, initargs=(os.getpid(),)) as pool:
            futures = {pool.submit(_run_ros, str(scenarios[s.name]), str(out / s.name), dom, wall_timeout_s): s.name
                       for s, dom in zip(specs, ids)}
            done = {}
            try:
                for future in as_completed(futures):
                    done[futures[future]] = future.result()
                    on_done(futures[future])
            except BrokenExecutor:   # a worker process killed (by a user, or out of memory): the pool with it
                raise ReportError(f"a worker process died (killed, or out of memory) with {len(futures) - len(done)} "
                                  f"run(s) unfinished: run the report again") from None
            return done


def run_all(specs: Sequence[RunSpec], scenarios: dict[str, Path], out: Path, *, engine: str = "ros",
            jobs: Optional[int] = None, wall_timeout_s: float = 900.0, attempts: int = 3,
            on_done: Callable[[str], Any] = lambda name: None) -> dict[str, dict[str, Any]]:
    """Run every spec; {name: {'path': bag dir or trajectory.npz, 'wall_s', 'stats', ...}}.
    ``on_done(name)`` is called as each run ends (a repeated run again).

    ROS runs are checked against the batch engine (:func:`check_against_batch`); a run that does
    not match or hit an integrity violation fails the report, one that failed otherwise is repeated,
    up to ``attempts`` times.
    """
    from ..analysis.errors import AnalysisError
    from ..bag.errors import BagError
    results: dict[str, dict[str, Any]] = {}
    if engine == "batch":
        for s in specs:
            results[s.name] = {**_run_batch(str(scenarios[s.name]), str(out / s.name)), "engine": engine}
            on_done(s.name)
        return results
    if engine != "ros":
        raise ReportError(f"unknown engine {engine!r} (use 'ros' or 'batch')")
    pending = list(specs)
    why: dict[str, str] = {}
    for attempt in range(1, attempts + 1):
        done = _attempt(pending, scenarios, out, max(1, min(len(pending), jobs or usable_cpus())),
                        wall_timeout_s, on_done)
        retry = []
        for spec in pending:
            r = done[spec.name]
            if r["returncode"] == 0:
                try:
                    r["max_abs_diff_to_batch"] = check_against_batch(r["path"], str(scenarios[spec.name]))
                except (AnalysisError, BagError) as exc:
                    r["returncode"], r["message"] = 1, str(exc)
            if r["returncode"] == 0 and r["max_abs_diff_to_batch"] <= BATCH_TOLERANCE:
                results[spec.name] = {**r, "engine": engine, "attempts": attempt}
            elif r["returncode"] == 0:
                raise ReportError(f"run {spec.name}: the bag differs from the batch engine by "
                                  f"{r['max_abs_diff_to_batch']:.3g} (the lockstep must match it bit for bit)")
            elif r["returncode"] == EXIT_INTEGRITY:
                raise ReportError(f"run {spec.name}: {' '.join(r['message'].split())}")
            else:
                why[spec.name] = r["message"]
                retry.append(spec)
        pending = retry
        if not pending:
            break
    if pending:
        name = pending[0].name
        raise ReportError(f"run {name} failed {attempts} times; last: {' '.join(why[name].split())}")
    return results
