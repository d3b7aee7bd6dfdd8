"""``eps-sim faults SCENARIO --out DIR``: the scenario without its faults and with each one alone, and
what each fault does against the fault-free run.

Runs are made in the batch engine, on the sweep's worker processes or Dask cluster (``--jobs``,
``--scheduler``; eps_sim.sweep.run), or with ``--ros`` through the simulator (`eps-sim run`, one after
another, each recorded and read back from its bag). For each fault of the scenario's ``faults:`` section (eps_sim.faults), from
its start t_f on, against the fault-free run of the same scenario:

* what the driver feels: the handwheel-torque step, max |T_h - T_h,free| over [t_f, t_f + 2 s], and
  the largest handwheel-torque rate |dT_h/dt| of the faulted run in that window (N*m, N*m/s);
* what the car does: the largest yaw-rate deviation |r - r_free| and lateral-position deviation
  |y - y_free| within 0.5, 1 and 2 s of t_f (deg/s, m); a window past the end of the run is cut there
  (``window_s`` says how long it was);
* with a supervised controller (eps_sim.control.supervision): the time from t_f to its safe state
  (``time_to_safe_state_s``; null if it never got there);
* the limits on automated steering over [t_f, end] (``steering_limits``: lateral acceleration, jerk,
  override effort; eps_sim.analysis.steering_limits).

Out (``DIR``): ``faults.json`` (the scenario, each fault with its definition and metrics), ``faults.csv``
(one row a fault), ``faults.md`` (the page: the table, the criterion, each fault's verdicts and plot) and
``<i>_<type>.png`` (handwheel torque, motor current, yaw rate and lateral position
of the faulted run over the fault-free one). A fault matrix (``--start-times``, ``--speeds``): every fault
at each start time, everything at each constant speed, one result a combination and one plot a fault
(``<i>_<type>_matrix.png``). Each result has a controllability class (C0-C3) by a stated proxy criterion
(eps_sim.analysis.controllability, ``--controllability FILE``).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ..control.supervision import SAFE_STATE
from ..procs import usable_cpus

#: The windows after a fault's start over which the car's deviations are taken [s] (issue 15).
WINDOWS_S = (0.5, 1.0, 2.0)
#: The window of the handwheel-torque step and rate [s].
FEEL_WINDOW_S = 2.0
#: The signals each run must have (names of the batch trajectory and of a bag read by eps_sim.analysis).
NEEDED = ("plant.handwheel_torque", "plant.motor_current", "vehicle.r", "vehicle.y", "vehicle.a_y")
#: The supervision's state (eps_sim.control.supervision), when the controller has supervision.
SUPERVISION_STATE = "controller.supervision_state"


def reaction(free: dict[str, np.ndarray], faulted: dict[str, np.ndarray], time: np.ndarray,
             start: float) -> dict[str, Any]:
    """The metrics of one faulted run against the fault-free one (module docstring); ``free`` and
    ``faulted`` map signal names to arrays on the same ``time`` base [s]."""
    after = time >= start - 1e-12
    if not after.any():
        raise ValueError(f"the fault starts at {start:g} s, after the run's last sample ({time[-1]:g} s)")
    first = int(np.argmax(after))
    out = driver_feel(faulted, time, start, free["plant.handwheel_torque"])
    out["deviations"] = []
    for seconds in WINDOWS_S:
        w = _window(time, first, seconds)
        out["deviations"].append({
            "window_s": round(float(time[w.stop - 1] - time[first]), 9),
            "yaw_rate_deg_s": math.degrees(float(np.max(np.abs(faulted["vehicle.r"][w] - free["vehicle.r"][w])))),
            "lateral_position_m": float(np.max(np.abs(faulted["vehicle.y"][w] - free["vehicle.y"][w]))),
        })
    return out


def _window(time: np.ndarray, first: int, seconds: float) -> slice:
    """The samples from index ``first`` over ``seconds`` (both ends in), cut at the run's end."""
    return slice(first, min(len(time), first + int(round(seconds / float(time[1] - time[0]))) + 1))


def driver_feel(faulted: dict[str, np.ndarray], time: np.ndarray, start: float,
                torque_free: Optional[np.ndarray] = None) -> dict[str, Any]:
    """What the driver feels from ``start`` on (module docstring): the handwheel-torque step, max |T_h -
    T_h,free| over the 2 s window (without a fault-free run: against the torque of the sample before the
    start, held), the largest |dT_h/dt|, the torque before and at the window's end; with supervision the
    time to its safe state."""
    first = int(np.argmax(time >= start - 1e-12))
    dt = float(time[1] - time[0])
    stop = _window(time, first, FEEL_WINDOW_S).stop
    torque = faulted["plant.handwheel_torque"]
    before = float(torque[max(first - 1, 0)])
    reference = before if torque_free is None else torque_free[first:stop]
    rate = np.abs(np.diff(torque[max(first - 1, 0):stop])) / dt
    out: dict[str, Any] = {
        "start_s": start,
        "handwheel_torque_step_Nm": float(np.max(np.abs(torque[first:stop] - reference))),
        "handwheel_torque_rate_max_Nm_s": float(np.max(rate)) if rate.size else 0.0,
        "handwheel_torque_before_Nm": before,
        "handwheel_torque_end_of_window_Nm": float(torque[stop - 1]),
    }
    state = faulted.get(SUPERVISION_STATE)
    if state is not None:     # the controller's supervision: when it reached its safe state
        safe = np.flatnonzero(state[first:] == SAFE_STATE)
        out["time_to_safe_state_s"] = round(float(time[first + safe[0]] - start), 9) if safe.size else None
    return out


def default_criterion_file() -> Path:
    """The controllability criterion used when none is given: config/controllability/lane_margin.yaml."""
    from .. import paths
    return paths.config_dir() / "controllability" / "lane_margin.yaml"


#: The recorded bit masks of the active faults (bit i: the scenario's faults[i]), by the part that owns them.
MASKS = ("plant.active_faults", "vehicle.active_faults")


def recorded_faults(run: Any) -> list[dict[str, Any]]:
    """The faults of a recorded run (eps_sim.analysis.signals.RunSignals) and when each acted: ``[{fault,
    type, start_s, end_s}]``, end None: to the run's end; start None: it never did. From the bag's masks
    (/eps/faults, /vehicle/faults: bit i active in step k means faults[i] acted over [t_k-1, t_k]) where
    the run has them, else from the fault definitions of the scenario it carries (a trajectory.npz)."""
    definitions = (run.scenario or {}).get("faults") or []
    masks = [run.signals[name] for name in MASKS if name in run.signals]
    time = run.time
    if masks:
        bits = np.bitwise_or.reduce([m.astype(np.int64) for m in masks])
        found = []
        for i in range(max(len(definitions), int(bits.max()).bit_length())):
            steps = np.flatnonzero((bits >> i) & 1)
            kind = definitions[i].get("type") if i < len(definitions) and isinstance(definitions[i], dict) else None
            if steps.size == 0:
                found.append({"fault": i, "type": kind, "start_s": None, "end_s": None, "from": "bag"})
                continue
            first, last = int(steps[0]), int(steps[-1])
            found.append({"fault": i, "type": kind, "start_s": float(time[max(first - 1, 0)]),
                          "end_s": None if last == len(time) - 1 else float(time[last]), "from": "bag"})
        return found
    if not definitions:
        return []
    from ..faults import load_faults
    from ..params.errors import ParameterError
    try:          # (the analysis needs when, not whether the run's controller allows it: any motor mode)
        faults = load_faults(definitions, Path(run.scenario_path or run.source), float(time[-1]) + run.dt, "current")
    except ParameterError as exc:
        from .errors import AnalysisError
        raise AnalysisError(f"the run's faults: {exc}") from None
    found = []
    for i, fault in enumerate(faults):
        start = started_at(fault, time, run.signals) if fault.condition is None or \
            fault.condition.signal in run.signals else None
        end = None if start is None or math.isinf(fault.duration) or start + fault.duration >= time[-1] \
            else start + fault.duration
        found.append({"fault": i, "type": fault.type, "start_s": start, "end_s": end, "from": "scenario"})
    return found


def fault_metrics(run: Any, reference: Any = None, criterion_file: Optional[Path] = None) -> dict[str, Any]:
    """``eps-sim analyze``'s family ``faults``: each fault of the recorded ``run`` (:func:`recorded_faults`),
    what the driver feels from its start (:func:`driver_feel`) and, given the ``reference`` (the fault-free
    run of the same scenario, on the same time base), the figures of ``eps-sim faults`` (:func:`reaction`)
    with the controllability class (``criterion_file``, default lane_margin)."""
    from .controllability import classify, load_criterion
    from .errors import AnalysisError
    if reference is not None:
        if len(reference.time) != len(run.time) or abs(reference.dt - run.dt) > 1e-12:
            raise AnalysisError(f"{reference.source}: the fault-free run has {len(reference.time) - 1} steps of "
                                f"{reference.dt * 1e3:g} ms, the run {len(run.time) - 1} of {run.dt * 1e3:g} ms: "
                                f"not the same scenario")
        missing = [name for name in NEEDED if name not in reference or name not in run]
        if missing:
            raise AnalysisError(f"the fault-free run or the run lacks {missing[0]} (the fault reaction needs "
                                f"{', '.join(NEEDED)})")
        acted = [f for f in recorded_faults(reference) if f["start_s"] is not None]
        if acted:
            raise AnalysisError(f"{reference.source}: not a fault-free run: its fault {acted[0]['fault']} "
                                f"({acted[0]['type'] or 'fault'}) acted from {acted[0]['start_s']:g} s")
    criterion_file = Path(criterion_file) if criterion_file is not None else default_criterion_file()
    criterion = load_criterion(criterion_file) if reference is not None else None
    results = []
    for entry in recorded_faults(run):
        start = entry["start_s"]
        if start is None:
            results.append({**entry, "started": False})
            continue
        if reference is None:
            felt = driver_feel(run.signals, run.time, start) if "plant.handwheel_torque" in run else {}
            results.append({**entry, "started": True, **felt,
                            "handwheel_torque_step_against": "the torque before the start" if felt else None})
            continue
        metrics = reaction(reference.signals, run.signals, run.time, start)
        results.append({**entry, "started": True, **metrics, "handwheel_torque_step_against": "the fault-free run",
                        "controllability": classify(metrics, criterion, str(criterion_file))})
    return {"faults": results, "fault_free_run": None if reference is None else reference.source}


def fault_entry_variants(path: Path) -> tuple[Any, list[dict[str, Any]]]:
    """The scenario's data and its ``faults`` entries as written (each run alone)."""
    from ..params.yamlfile import read_yaml
    data = read_yaml(path)
    return data, list(data.get("faults") or [])


def _write_scenario(path: Path, data: dict[str, Any], faults: list[dict[str, Any]], target: Path) -> Path:
    """``data`` with ``faults`` (its vehicle and controller resolved), written to ``target``."""
    import yaml

    from .. import paths
    data = dict(data)
    for key in ("vehicle", "controller"):
        if isinstance(data.get(key), str) and data[key] != "none":
            data[key] = str(paths.resolve(data[key], path).resolve())
    if faults:
        data["faults"] = faults
    else:
        data.pop("faults", None)
    target.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return target


def _needed(scenario: Any, extra: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The signals a run of the loaded ``scenario`` must give: NEEDED, ``extra`` (a conditional start's
    signal), and the supervision's state with a supervised controller."""
    supervised = scenario.controller_params().supervision is not None
    return NEEDED + tuple(name for name in extra if name not in NEEDED) + ((SUPERVISION_STATE,) if supervised else ())


def batch_signals(path: str, needed: tuple[str, ...]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(time, the ``needed`` signals) of the batch run of scenario file ``path`` (a worker's task)."""
    from ..batch.engine import BatchEngine
    from ..models.integrators import one_blas_thread
    from ..scenario import load_scenario
    one_blas_thread()                  # (as a sweep's task: a Dask worker is no process eps-sim started)
    trajectory = BatchEngine(load_scenario(path)).run()
    return trajectory.time, {name: trajectory[name] for name in needed}


def _ros_signals(scenario: Any, out: Path, needed: tuple[str, ...]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(time, the ``needed`` signals) of the loaded ``scenario`` run through the simulator, from its bag."""
    from ..runner import run_scenario
    from .signals import load_signals
    result = run_scenario(scenario, out, overwrite=True)
    if result.returncode != 0:
        raise RuntimeError(f"{scenario.path.name}: {result.message}")
    run = load_signals(out / "bag")
    return run.time, {name: run[name] for name in needed}


def _run_all(runs: list[tuple[Any, Path, tuple[str, ...]]], ros: bool, jobs: Optional[int],
             scheduler: Optional[str], scheduler_timeout_s: float) -> list[tuple[np.ndarray, dict[str, np.ndarray]]]:
    """Every run of ``runs`` (loaded scenario, its ``--ros`` output directory, its needed signals), in
    their order: through the simulator one after another, or in the batch engine on this process
    (``jobs`` 1), on worker processes (the sweep's, eps_sim.sweep.run) or on a Dask cluster."""
    if ros:
        return [_ros_signals(scenario, out, needed) for scenario, out, needed in runs]
    workers = min(jobs or usable_cpus(), len(runs))
    if scheduler is None and workers <= 1:
        return [batch_signals(str(scenario.path), needed) for scenario, _, needed in runs]
    from ..sweep.run import DaskWorkers, LocalWorkers
    runner = DaskWorkers(scheduler, scheduler_timeout_s) if scheduler else LocalWorkers(workers)
    finished = False
    try:
        futures = [runner.submit(batch_signals, str(scenario.path), needed) for scenario, _, needed in runs]
        try:
            results = [future.result() for future in futures]
        except runner.LOST:   # a worker process killed (by a user, or out of memory), a scheduler gone
            if isinstance(runner, LocalWorkers):
                raise RuntimeError("a worker process died (killed, or out of memory) before the runs were done: "
                                   "run again (--jobs 1 runs them in this process)") from None
            raise RuntimeError(f"--scheduler {scheduler}: the scheduler was lost before the runs were done: "
                               f"run again") from None
        finished = True
        return results
    finally:
        runner.close(cancel=not finished)


def started_at(fault: Any, time: np.ndarray, signals: dict[str, np.ndarray]) -> Optional[float]:
    """When ``fault`` started in a run [s]: its start time, or for a conditional start the step its
    condition held in the run's own signals (eps_sim.faults.first_started_step: the plant's rule), None
    if it never did."""
    if fault.condition is None:
        return fault.start
    from ..faults import first_started_step
    dt = float(time[1] - time[0])
    k = first_started_step(fault, signals[fault.condition.signal], dt)
    return None if k is None else float(time[k - 1])


def run_faults(scenario: Path, out: Path, ros: bool = False, start_times: Optional[list[float]] = None,
               speeds: Optional[list[float]] = None, controllability: Optional[Path] = None, *,
               jobs: Optional[int] = None, scheduler: Optional[str] = None,
               scheduler_timeout_s: float = 10.0) -> dict[str, Any]:
    """Run ``scenario`` without faults and with each of its faults alone; write and return the results.

    A fault matrix: ``start_times`` [s] gives every fault each of these starts instead of its own,
    ``speeds`` [m/s] runs everything (the fault-free run too) at each of these constant speeds (the
    scenario's ``driver.speed.value``); each combination is one result, with one plot a fault of its
    figures over the start times. ``controllability``: the criterion file of each result's class
    (eps_sim.analysis.controllability; default config/controllability/lane_margin.yaml). The batch runs
    go to ``jobs`` worker processes (default: every CPU this process may use; 1: this process) or to the Dask cluster at
    ``scheduler`` (the sweep's workers, eps_sim.sweep.run); the results do not depend on where they ran."""
    from ..scenario import load_scenario
    from .controllability import classify, load_criterion
    criterion_file = Path(controllability) if controllability is not None else default_criterion_file()
    criterion = load_criterion(criterion_file)
    loaded = load_scenario(scenario)                 # checks the whole file, faults included
    if not loaded.faults:
        from ..params.errors import ParameterError
        raise ParameterError(scenario, "faults", "the scenario has no faults to run")
    _check_matrix(scenario, loaded, start_times, speeds)
    data, entries = fault_entry_variants(scenario)
    out.mkdir(parents=True, exist_ok=True)
    work = out / "scenarios"
    work.mkdir(exist_ok=True)
    matrix = bool(start_times or speeds)
    # every run, written and loaded first: a fault-free run a speed, then its faulted ones
    runs: list[tuple[Any, Path, tuple[str, ...]]] = []
    plan: list[tuple[int, Optional[dict[str, Any]]]] = []     # (the run's fault-free run, its result) in order
    for speed in speeds or [None]:
        at_speed = data if speed is None else dict(data, parameters={
            **(data.get("parameters") or {}),
            "driver.speed.value": {"value": speed, "unit": "m/s", "source": "eps-sim faults --speeds"}})
        tag = "" if speed is None else f"_u{speed:g}"
        free_run = len(runs)
        free = load_scenario(_write_scenario(scenario, at_speed, [], work / f"fault_free{tag}.yaml"))
        runs.append((free, out / "runs" / f"fault_free{tag}", _needed(free)))
        plan.append((free_run, None))
        for i, entry in enumerate(entries):
            for start_time in start_times or [None]:
                definition = entry if start_time is None else dict(entry, start={"time": start_time})
                name = f"{i}_{entry['type']}" + ("" if start_time is None else f"_t{start_time:g}") + tag
                variant = load_scenario(_write_scenario(scenario, at_speed, [definition], work / f"{name}.yaml"))
                fault = variant.faults[0]
                extra = (fault.condition.signal,) if fault.condition is not None else ()
                runs.append((variant, out / "runs" / name, _needed(variant, extra)))
                plan.append((free_run, {"name": name, "fault": i, "definition": definition,
                                        "start_time_s": start_time, "speed_m_s": speed}))
    signals = _run_all(runs, ros, jobs, scheduler, scheduler_timeout_s)
    results = []
    for (variant, _, _), (time_f, faulted), (free_run, result) in zip(runs, signals, plan):
        if result is None:
            continue
        time, free = signals[free_run]
        fault = variant.faults[0]
        start = started_at(fault, time_f, faulted)
        if start is None:                    # a condition that never held: the fault-free run
            results.append({**result, "started": False, "metrics": None, "plot": None})
            continue
        metrics = reaction(free, faulted, time_f, start)
        metrics["steering_limits"] = _limits_after(start, time_f, faulted, variant.vehicle.steering.handwheel_radius)
        plot = None if matrix else _plot(time, free, faulted, fault, start, out / f"{result['name']}.png")
        results.append({**result, "started": True, "metrics": metrics, "plot": plot,
                        "controllability": classify(metrics, criterion, str(criterion_file))})
    plots = [_plot_matrix(results, i, entry["type"], out / f"{i}_{entry['type']}_matrix.png")
             for i, entry in enumerate(entries)] if matrix else []
    summary = {"scenario": str(scenario), "engine": "ros" if ros else "batch", "faults": results,
               "matrix": {"start_times_s": start_times, "speeds_m_s": speeds, "plots": plots} if matrix else None,
               "controllability_criterion": str(criterion_file)}
    (out / "faults.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    _write_table(results, out / "faults.csv")
    (out / "faults.md").write_text(fault_page(summary, criterion), encoding="utf-8")
    return summary


def _figure(value: Optional[float], digits: int = 3) -> str:
    return "-" if value is None or (isinstance(value, float) and not math.isfinite(value)) else f"{value:.{digits}f}"


def fault_page(summary: dict[str, Any], criterion: Any) -> str:
    """``faults.md``: the page of an ``eps-sim faults`` run, from its summary (what ``faults.json`` holds):
    one table of every result, the controllability criterion with its limits, and per fault its
    definition, the verdicts of the limits on automated steering and its plot over the fault-free run."""
    matrix = summary["matrix"]
    lines = [f"# Faults of {Path(summary['scenario']).name}", "",
             f"`eps-sim faults {summary['scenario']}` ({summary['engine']} engine): the scenario without its "
             f"faults and with each one alone; every figure is the faulted run against the fault-free one, from "
             f"the fault's start t_f (eps_sim.analysis.fault_reaction).", "",
             "| result | start [s] | speed [m/s] | handwheel-torque step [N·m] | max dT_h/dt [N·m/s] | "
             "yaw-rate deviation 0.5 / 1 / 2 s [deg/s] | lateral deviation 0.5 / 1 / 2 s [m] | "
             "safe state after [s] | steering limits | class |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in summary["faults"]:
        speed = "-" if r["speed_m_s"] is None else f"{r['speed_m_s']:g}"
        m = r["metrics"]
        if m is None:
            lines.append(f"| {r['name']} | not started (its condition never held) | {speed} | | | | | | | |")
            continue
        yaw = " / ".join(_figure(d["yaw_rate_deg_s"]) for d in m["deviations"])
        lateral = " / ".join(_figure(d["lateral_position_m"]) for d in m["deviations"])
        limits = "pass" if m["steering_limits"]["passed"] else "FAIL"
        lines.append(f"| {r['name']} | {m['start_s']:g} | {speed} | {_figure(m['handwheel_torque_step_Nm'])} | "
                     f"{_figure(m['handwheel_torque_rate_max_Nm_s'], 1)} | {yaw} | {lateral} | "
                     f"{_figure(m.get('time_to_safe_state_s'))} | {limits} | {r['controllability']['class']} |")
    lines += ["", f"Controllability: `{criterion.name}` ({summary['controllability_criterion']}): "
              f"{criterion.description}. A class holds when the lateral deviation within 2 s and the "
              f"handwheel-torque step are both at most its limits; the first that holds is the result's, "
              f"none: C3.", "", "| class | lateral deviation [m] | handwheel-torque step [N·m] |",
              "| --- | --- | --- |"]
    lines += [f"| {name} | ≤ {getattr(criterion, name).lateral_deviation:g} | "
              f"≤ {getattr(criterion, name).handwheel_torque_step:g} |" for name in ("C0", "C1", "C2")]
    lines += ["| C3 | more | more |", ""]
    if matrix is not None:
        lines += ["## The matrix", "", f"Start times {matrix['start_times_s'] or 'as defined'} s, speeds "
                  f"{matrix['speeds_m_s'] or 'as defined'} m/s.", ""]
        lines += [f"![{Path(plot).stem}]({Path(plot).name})" for plot in matrix["plots"] if plot]
        lines.append("")
    for r in summary["faults"]:
        lines += [f"## {r['name']}", "", f"`{json.dumps(r['definition'])}`", ""]
        m = r["metrics"]
        if m is None:
            lines += ["Not started: its condition never held in the run.", ""]
            continue
        for name, check in m["steering_limits"].items():
            if isinstance(check, dict):
                verdict = ("pass" if check["passed"] else "**FAIL**") if check.get("checked", True) \
                    else f"not checked ({check.get('why', '')})"
                value = check.get("value")
                lines.append(f"- {name.replace('_', ' ')}: {_figure(value)} {check.get('unit', '')} at "
                             f"{_figure(check.get('at_s'))} s, limit {check.get('limit', '-')} "
                             f"({check.get('source', '')}): {verdict}")
        lines.append("")
        if r["plot"]:
            lines += [f"![{r['name']}]({Path(r['plot']).name})", ""]
    return "\n".join(lines)


def _limits_after(start: float, time: np.ndarray, faulted: dict[str, np.ndarray], radius: float
                  ) -> dict[str, Any]:
    """The faulted run's steering limits (eps_sim.analysis.steering_limits) from the fault's start on."""
    from .steering_limits import limit_checks
    after = time >= start - 1e-12
    return limit_checks(time[after], faulted["vehicle.a_y"][after], faulted["plant.handwheel_torque"][after], radius)


def _check_matrix(path: Path, loaded: Any, start_times: Optional[list[float]], speeds: Optional[list[float]]) -> None:
    """A start time at or after the run's end, or a speed the scenario cannot take, is one error naming the option."""
    from ..params.errors import ParameterError
    from ..scenario import load_scenario
    for t in start_times or []:
        if not (math.isfinite(t) and 0.0 <= t < loaded.timing.duration):
            raise ParameterError(path, "--start-times", f"{t:g} s is not in [0, {loaded.timing.duration:g}) s "
                                                        "(the run)")
    for speed in speeds or []:
        try:
            load_scenario(path, parameter_overrides={"driver.speed.value": speed})
        except ParameterError as exc:
            raise ParameterError(path, "--speeds", f"{speed:g} m/s: {exc.key}: {exc.reason}") from None


def _plot_matrix(results: list[dict[str, Any]], fault: int, kind: str, path: Path) -> str:
    """One fault's handwheel-torque step and yaw-rate deviation (2 s) over the start times, a line a speed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = [r for r in results if r["fault"] == fault and r["metrics"] is not None]
    fig, axes = plt.subplots(2, 1, figsize=(7.0, 5.5), sharex=True, constrained_layout=True)
    for speed in sorted({r["speed_m_s"] for r in rows}, key=lambda v: -1.0 if v is None else v):
        line = sorted((r for r in rows if r["speed_m_s"] == speed), key=lambda r: r["metrics"]["start_s"])
        starts = [r["metrics"]["start_s"] for r in line]
        label = "scenario speed" if speed is None else f"{speed:g} m/s"
        axes[0].plot(starts, [r["metrics"]["handwheel_torque_step_Nm"] for r in line], "o-", label=label)
        axes[1].plot(starts, [r["metrics"]["deviations"][-1]["yaw_rate_deg_s"] for r in line], "o-", label=label)
    axes[0].set_ylabel("handwheel torque step [N·m]", fontsize=8)
    axes[1].set_ylabel("yaw-rate deviation, 2 s [deg/s]", fontsize=8)
    axes[1].set_xlabel("fault start [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{kind}: what it does over its start time and the speed", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def _write_table(results: list[dict[str, Any]], path: Path) -> None:
    head = ["fault", "type", "speed_m_s", "start_s", "controllability", "handwheel_torque_step_Nm",
            "handwheel_torque_rate_max_Nm_s", "time_to_safe_state_s"]
    head += [f"{quantity}_{w:g}s" for w in WINDOWS_S for quantity in ("yaw_rate_deviation_deg_s",
                                                                         "lateral_deviation_m")]
    with open(path, "w", encoding="utf-8", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(head)
        for r in results:
            m = r["metrics"]
            speed = "" if r["speed_m_s"] is None else r["speed_m_s"]
            if m is None:                    # never started
                writer.writerow([r["name"], r["definition"]["type"], speed, "not started"])
                continue
            row = [r["name"], r["definition"]["type"], speed, m["start_s"], r["controllability"]["class"],
                   m["handwheel_torque_step_Nm"],
                   m["handwheel_torque_rate_max_Nm_s"], m.get("time_to_safe_state_s", "")]
            for d in m["deviations"]:
                row += [d["yaw_rate_deg_s"], d["lateral_position_m"]]
            writer.writerow([repr(v) if isinstance(v, float) else v for v in row])


def _plot(time: np.ndarray, free: dict, faulted: dict, fault: Any, start: float, path: Path) -> Optional[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = (("plant.handwheel_torque", "handwheel torque [N·m]", 1.0), ("plant.motor_current", "motor current [A]", 1.0),
            ("vehicle.r", "yaw rate [deg/s]", 180.0 / math.pi), ("vehicle.y", "lateral position [m]", 1.0))
    fig, axes = plt.subplots(len(rows), 1, figsize=(7.5, 8.0), sharex=True, constrained_layout=True)
    for ax, (name, label, scale) in zip(axes, rows):
        ax.plot(time, free[name] * scale, color="0.55", label="fault-free")
        ax.plot(time, faulted[name] * scale, color="tab:red", label=f"{fault.type}")
        ax.axvline(start, color="black", linewidth=0.7, linestyle=":")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time [s]")
    ends = "permanent" if math.isinf(fault.duration) else f"until {start + fault.duration:g} s"
    fig.suptitle(f"{fault.type} from {start:g} s ({ends}) against the fault-free run", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def plot_faults(run: Any, faults: list[dict[str, Any]], reference: Any, path: Path) -> str:
    """``faults.png`` of ``eps-sim analyze``: handwheel torque, yaw rate and lateral position of the run
    (over the fault-free one, if given), each fault's span shaded and named."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = [(name, label, scale) for name, label, scale in (
        ("plant.handwheel_torque", "handwheel torque [N·m]", 1.0), ("vehicle.r", "yaw rate [deg/s]", 180.0 / math.pi),
        ("vehicle.y", "lateral position [m]", 1.0)) if name in run]
    fig, axes = plt.subplots(max(len(rows), 1), 1, figsize=(7.5, 2.2 * max(len(rows), 1) + 0.8), sharex=True,
                             constrained_layout=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (name, label, scale) in zip(axes[:, 0], rows):
        if reference is not None and name in reference:
            ax.plot(reference.time, reference[name] * scale, color="0.55", label="fault-free")
        ax.plot(run.time, run[name] * scale, color="tab:red", label="run")
        for n, fault in enumerate(f for f in faults if f["start_s"] is not None):
            end = run.time[-1] if fault["end_s"] is None else fault["end_s"]
            ax.axvspan(fault["start_s"], end, color=colours[n % len(colours)], alpha=0.15,
                       label=f"{fault['fault']}: {fault['type'] or 'fault'}")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"{run.name}: the faults" + (" against the fault-free run" if reference is not None else ""),
                 fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def cmd_faults(args: argparse.Namespace) -> int:
    from ..outdir import OutputDirError, check_out_dir
    from ..params.errors import ParameterError
    out = Path(args.out)
    if args.ros and (args.jobs is not None or args.scheduler is not None):
        print("eps-sim faults: error: --ros runs through the simulator one run after another; --jobs and "
              "--scheduler are for the batch engine", file=sys.stderr)
        return 2
    try:
        check_out_dir(out)
        summary = run_faults(Path(args.scenario), out, ros=args.ros, start_times=args.start_times,
                             speeds=args.speeds, controllability=args.controllability, jobs=args.jobs,
                             scheduler=args.scheduler, scheduler_timeout_s=args.scheduler_timeout)
    except (ParameterError, OutputDirError, RuntimeError, OSError) as exc:     # (SweepError: a RuntimeError)
        print(f"eps-sim faults: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    for r in summary["faults"]:
        m = r["metrics"]
        if m is None:
            print(f"{r['name']}: not started (its condition never held)")
            continue
        last = m["deviations"][-1]
        speed = "" if r["speed_m_s"] is None else f" at {r['speed_m_s']:g} m/s"
        print(f"{r['name']}: from {m['start_s']:g} s{speed}: handwheel torque step "
              f"{m['handwheel_torque_step_Nm']:.3f} N*m (rate up to "
              f"{m['handwheel_torque_rate_max_Nm_s']:.1f} N*m/s); within {last['window_s']:g} s: yaw rate "
              f"{last['yaw_rate_deg_s']:.3f} deg/s, lateral position {last['lateral_position_m']:.3f} m off the "
              "fault-free run" + (f"; safe state {m['time_to_safe_state_s'] * 1000:.0f} ms after the start"
                                  if m.get("time_to_safe_state_s") is not None else "")
              + f"; {r['controllability']['class']} ({r['controllability']['criterion']})")
    print(f"  wrote {out / 'faults.json'}, {out / 'faults.csv'}, {out / 'faults.md'}")
    return 0


def _numbers(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas (got {text!r})") from None
    if not values:
        raise argparse.ArgumentTypeError("expected at least one number")
    return values


def add_faults_parser(subparsers) -> argparse.ArgumentParser:
    from ..sweep.cli import positive_int, positive_seconds
    from ..sweep.run import SCHEDULER_TIMEOUT_S
    p = subparsers.add_parser("faults", help="run a scenario without and with each of its faults: what each does",
                              description=__doc__.split("\n\n")[0],
                              epilog="exit status: 0 done, 2 bad input (one line names it)")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario with a faults: section (eps_sim.faults)")
    p.add_argument("--out", required=True, help="output directory (faults.json, faults.csv, the page faults.md, one plot a fault)")
    p.add_argument("--ros", action="store_true", help="run through the simulator (eps-sim run) instead of the "
                                                      "batch engine")
    p.add_argument("--start-times", type=_numbers, metavar="T1,T2,...",
                   help="a fault matrix: every fault at each of these start times [s] instead of its own")
    p.add_argument("--controllability", metavar="FILE", default=None,
                   help="the criterion of each fault's controllability class (default: "
                        "config/controllability/lane_margin.yaml; eps_sim.analysis.controllability)")
    p.add_argument("--speeds", type=_numbers, metavar="U1,U2,...",
                   help="a fault matrix: everything at each of these constant speeds [m/s] (driver.speed.value)")
    p.add_argument("--jobs", type=positive_int, default=None,
                   help="worker processes for the batch runs (default: every CPU this process may use; 1: this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the batch runs on the Dask cluster at ADDRESS (e.g. tcp://host:8786), as eps-sim sweep")
    p.add_argument("--scheduler-timeout", type=positive_seconds, default=SCHEDULER_TIMEOUT_S, metavar="SECONDS",
                   help="how long to wait for the scheduler to answer (default: %(default)g s)")
    p.set_defaults(func=cmd_faults)
    return p


__all__ = ["add_faults_parser", "reaction", "run_faults"]
