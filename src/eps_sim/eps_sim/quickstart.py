"""The quick start's main job: the default step steer through the ROS 2 nodes (every node its own
process, recorded to a bag), its key results next to the linear model's analytic values and the
batch engine's, and a plot."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

import numpy as np

from . import progress
from .batch.engine import Trajectory, run_batch
from .models import handling
from .models.suspension import roll_parameters
from .scenario import Scenario, load_scenario


def steady_window(traj: Trajectory, seconds: float = 0.5) -> slice:
    """The last ``seconds`` of a run, where a step steer has settled."""
    n = max(1, int(round(seconds / traj.dt)))
    return slice(len(traj.time) - n, len(traj.time))


def key_results(scenario: Scenario, traj: Trajectory, real_time_factor: float) -> dict[str, float]:
    """Steady-state values of the step steer next to the linear model's analytic gains."""
    w = steady_window(traj)
    mean = {name: float(np.mean(values[w])) for name, values in traj.signals.items()}
    vehicle = scenario.vehicle
    speed = mean["vehicle.speed"]
    delta = mean["plant.road_wheel_angle"]
    if scenario.model.dof == "roll3dof":
        gains = handling.roll3dof_steady_state_gains(vehicle.body, vehicle.tyres, vehicle.kinematics,
                                                     roll_parameters(vehicle), speed)
    else:
        gains = handling.bicycle_steady_state_gains(vehicle.body, vehicle.tyres, speed)
    k_us = handling.understeer_gradient(vehicle.body, vehicle.tyres)
    return {
        "speed_mps": speed,
        "handwheel_angle_deg": math.degrees(mean["plant.theta_h"]),
        "road_wheel_angle_deg": math.degrees(delta),
        "yaw_rate_dps": math.degrees(mean["vehicle.r"]),
        "yaw_rate_analytic_dps": math.degrees(gains.yaw_rate * delta),
        "lateral_acceleration_mps2": mean["vehicle.a_y"],
        "lateral_acceleration_analytic_mps2": gains.lateral_acceleration * delta,
        "sideslip_deg": math.degrees(mean["vehicle.beta"]),
        "roll_angle_deg": math.degrees(mean["vehicle.phi"]),
        "torsion_bar_torque_Nm": mean["plant.torsion_bar_torque"],
        "handwheel_torque_Nm": mean["plant.handwheel_torque"],
        "assist_torque_Nm": mean["controller.assist_torque"],
        "motor_current_A": mean["plant.motor_current"],
        "understeer_gradient_deg_per_g": handling.to_deg_per_g(k_us, vehicle.body.gravity),
        "real_time_factor": real_time_factor,
    }


def plot_step_steer(traj: Trajectory, path: Path, title: str, analytic: Optional[dict[str, float]] = None) -> Path:
    """Six panels: steer, yaw rate, lateral acceleration, sideslip/roll, torques, motor current;
    ``analytic``: steady values of the linear model by signal (in the panel's unit), drawn dashed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = traj.time
    s = traj.signals
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    panels = [
        ("handwheel / road-wheel angle [deg]", [("plant.theta_h", "handwheel", 1.0), ("plant.road_wheel_angle",
                                                                                   "road wheel ×15", 15.0)], True),
        ("yaw rate [deg/s]", [("vehicle.r", "r", 1.0)], True),
        ("lateral acceleration [m/s²]", [("vehicle.a_y", "a_y", 1.0)], False),
        ("sideslip β, roll φ [deg]", [("vehicle.beta", "β", 1.0), ("vehicle.phi", "φ", 1.0)], True),
        ("torque [N·m]", [("plant.torsion_bar_torque", "torsion bar", 1.0), ("controller.assist_torque",
                                                                             "assist (column)", 1.0)], False),
        ("motor current [A]", [("plant.motor_current", "i", 1.0)], False),
    ]
    for ax, (label, series, degrees) in zip(axes.flat, panels):
        for key, name, scale in series:
            y = s[key] * scale
            ax.plot(t, np.degrees(y) if degrees else y, label=name)
            if analytic and key in analytic:
                ax.axhline(analytic[key], color="k", ls="--", lw=1.0,
                           label=f"linear model, steady state: {analytic[key]:.3g}")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if len(ax.get_lines()) > 1:
            ax.legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def same_messages(bag: Path, other: Path) -> bool:
    """Whether two bags hold the same messages, topic by topic, byte for byte."""
    from collections import defaultdict

    from .bag import read_bag

    def by_topic(path: Path) -> dict:
        messages = defaultdict(list)
        for topic, t, _, data in read_bag(path):
            messages[topic].append((t, bytes(data)))
        return messages
    return by_topic(bag) == by_topic(other)


def run_quickstart(scenario_path: Path, out: Path) -> dict[str, float]:
    from .analysis.signals import load_signals
    from .runner import RunError, run_scenario
    scenario = load_scenario(scenario_path)
    steps = scenario.timing.steps
    # the two lockstep runs (one process, then every node its own) are the waiting: one bar over both
    with progress.bar(total=2 * steps, desc="quickstart", unit="step") as shown:
        result = run_scenario(scenario, out, overwrite=True,
                              on_progress=progress.follow_lockstep(shown, "quickstart (single)"))
        if result.returncode != 0:
            raise RunError(result.message)
        shown.update(steps - shown.n)
        # the same scenario with every node its own process (lockstep.composition: processes)
        processes = run_scenario(scenario, out / "processes", overwrite=True, composition="processes",
                                 on_progress=progress.follow_lockstep(shown, "quickstart (processes)", steps))
        if processes.returncode != 0:
            raise RunError(processes.message)
        shown.update(2 * steps - shown.n)
        shown.set_postfix_str("batch engine, plot", refresh=True)
        run = load_signals(out / "bag")
        batch = run_batch(scenario, out / "batch")
    results = key_results(scenario, run, result.stats.get("rtf", float("nan")))
    shared = [k for k in batch.signals if k in run.signals]
    difference = max(float(np.max(np.abs(run.signals[k] - batch.signals[k]))) for k in shared)
    results["lockstep_vs_batch_max_abs_difference"] = difference
    results["batch_real_time_factor"] = batch.real_time_factor
    results["processes_real_time_factor"] = processes.stats.get("rtf", float("nan"))
    results["processes_same_bag"] = same_messages(out / "bag", out / "processes" / "bag")
    plot = plot_step_steer(run, out / "step_steer.png", f"{scenario.name}: {scenario.vehicle.name} (recorded bag)",
                           {"vehicle.r": results["yaw_rate_analytic_dps"],
                            "vehicle.a_y": results["lateral_acceleration_analytic_mps2"]})
    (out / "key_results.json").write_text(json.dumps(results, indent=2))
    print(f"eps_sim quick start: {scenario.name} ({scenario.vehicle.name}, {scenario.model.dof}, "
          f"{'linear' if scenario.model.linear else scenario.tyre_model} tyres), "
          f"{scenario.timing.steps} lockstep steps of {scenario.timing.dt * 1e3:g} ms, "
          f"{'every node in one process' if scenario.lockstep.composition == 'single' else 'every node its own process'}")
    rows = [
        ("speed", results["speed_mps"], "m/s", None),
        ("handwheel angle", results["handwheel_angle_deg"], "deg", None),
        ("road-wheel angle", results["road_wheel_angle_deg"], "deg", None),
        ("yaw rate", results["yaw_rate_dps"], "deg/s", results["yaw_rate_analytic_dps"]),
        ("lateral acceleration", results["lateral_acceleration_mps2"], "m/s^2",
         results["lateral_acceleration_analytic_mps2"]),
        ("sideslip angle", results["sideslip_deg"], "deg", None),
        ("roll angle", results["roll_angle_deg"], "deg", None),
        ("handwheel torque", results["handwheel_torque_Nm"], "N*m", None),
        ("torsion-bar torque", results["torsion_bar_torque_Nm"], "N*m", None),
        ("assist torque (column)", results["assist_torque_Nm"], "N*m", None),
        ("motor current", results["motor_current_A"], "A", None),
        ("understeer gradient (2-DOF)", results["understeer_gradient_deg_per_g"], "deg/g", None),
    ]
    print("steady state (last 0.5 s)            simulated      analytic (linear model)")
    for name, value, unit, analytic in rows:
        extra = f"{analytic:12.4f}" if analytic is not None else ""
        print(f"  {name:<24} {value:12.4f} {unit:<6} {extra}")
    print(f"lockstep: {results['real_time_factor']:.2f}x real time, every node its own process "
          f"{results['processes_real_time_factor']:.2f}x (the same bag: "
          f"{'yes' if results['processes_same_bag'] else 'NO'}); "
          f"batch engine: {results['batch_real_time_factor']:.0f}x; lockstep vs batch: max |difference| "
          f"{difference:.1e} over {len(shared)} signals")
    print(f"bag: {out / 'bag'}; plot: {plot}")
    return results
