"""PNG plots of an analysed run (matplotlib, Agg backend; nothing is shown on screen)."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .frequency import FrequencyResponse
from .signals import RunSignals


def _plt() -> Any:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return path


def plot_overview(run: RunSignals, path: Path) -> Path:
    """Time histories: steering, yaw rate, a_y, sideslip/roll, torques, motor current (what exists)."""
    plt = _plt()
    panels: Sequence[tuple[str, Sequence[tuple[str, str, float]]]] = (
        ("angle [deg]", (("plant.theta_h", "handwheel", math.degrees(1)), ("plant.road_wheel_angle",
                                                                            "road wheel x15", 15 * math.degrees(1)))),
        ("yaw rate [deg/s]", (("vehicle.r", "r", math.degrees(1)),)),
        ("lateral acceleration [m/s²]", (("vehicle.a_y", "a_y", 1.0),)),
        ("sideslip, roll [deg]", (("vehicle.beta", "β", math.degrees(1)), ("vehicle.phi", "φ", math.degrees(1)))),
        ("torque [N·m]", (("plant.handwheel_torque", "handwheel", 1.0), ("plant.torsion_bar_torque", "torsion bar", 1.0),
                          ("controller.assist_torque", "assist", 1.0))),
        ("motor current [A]", (("plant.motor_current", "i", 1.0),)),
    )
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for ax, (label, series) in zip(axes.flat, panels):
        for name, legend, scale in series:
            if name in run:
                ax.plot(run.time, run.signals[name] * scale, label=legend)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if len(series) > 1:
            ax.legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"{run.name} ({run.kind})")
    return _save(fig, path)


def plot_step(run: RunSignals, metrics: Mapping[str, Any], path: Path) -> Path:
    """Normalised step responses against t − t0 with the ISO 7401 90 % level and peaks."""
    plt = _plt()
    t = run.time - metrics["t0_s"]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    th = run.signals["plant.theta_h"]
    ax.plot(t, (th - metrics["handwheel_angle_initial_rad"]) /
            (metrics["handwheel_angle_final_rad"] - metrics["handwheel_angle_initial_rad"]), "k--", label="handwheel")
    for name, key, unit in (("vehicle.r", "yaw_rate", "rad_s"), ("vehicle.a_y", "lateral_acceleration", "mps2")):
        m = metrics[key]
        y0, yss = m[f"initial_{unit}"], m[f"steady_state_{unit}"]
        ax.plot(t, (run.signals[name] - y0) / (yss - y0),
                label=f"{key.replace('_', ' ')}: T90 {m['response_time_s']:.3f} s, OS {m['overshoot_percent']:.1f} %")
    ax.axhline(0.9, color="grey", lw=0.8, ls=":")
    ax.axvline(0.0, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("t − t0 [s] (t0: handwheel at 50 %)")
    ax.set_ylabel("normalised response")
    ax.set_title("ISO 7401 step steer")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_frequency(responses: Mapping[str, FrequencyResponse], path: Path) -> Path:
    """Gain, phase and coherence of each channel (ISO 7401 frequency response)."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for name, fr in responses.items():
        g = fr.gain / fr.gain[0]
        axes[0].plot(fr.frequency_hz, g, label=name.replace("_", " "))
        axes[1].plot(fr.frequency_hz, fr.phase_deg)
        axes[2].plot(fr.frequency_hz, fr.coherence)
    axes[0].set_ylabel("gain / gain at f_min")
    axes[1].set_ylabel("phase [deg]")
    axes[2].set_ylabel("coherence")
    axes[2].set_xlabel("frequency [Hz]")
    axes[0].legend(fontsize=8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].set_title("ISO 7401 frequency response (per steering-wheel angle)")
    return _save(fig, path)


def plot_xy(series: Sequence[tuple[np.ndarray, np.ndarray, str]], path: Path, xlabel: str, ylabel: str,
            title: str, lines: Sequence[tuple[np.ndarray, np.ndarray, str]] = ()) -> Path:
    """A generic x–y plot (loops, gradients): ``series`` as lines, ``lines`` dashed (fits)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 5))
    for x, y, label in series:
        ax.plot(x, y, label=label)
    for x, y, label in lines:
        ax.plot(x, y, "--", label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10 if "\n" in title else None)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_swd(run: RunSignals, metrics: Mapping[str, Any], path: Path) -> Path:
    """Steering-wheel angle and yaw rate with BOS, COS and the FMVSS 126 ratio instants."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(run.time, np.degrees(run.signals["plant.theta_h"]) / 10.0, "k--", label="handwheel / 10 [deg]")
    ax.plot(run.time, np.degrees(run.signals["vehicle.r"]), label="yaw rate [deg/s]")
    for key, label in (("bos_s", "BOS"), ("cos_s", "COS")):
        ax.axvline(metrics[key], color="grey", ls=":")
        ax.text(metrics[key], ax.get_ylim()[1] * 0.9, label, fontsize=8)
    for dt, key in ((1.0, "1_00s"), (1.75, "1_75s")):
        ax.plot(metrics["cos_s"] + dt, math.degrees(metrics[f"yaw_rate_at_cos_plus_{key}_rad_s"]), "o",
                label=f"YRR {dt:g} s: {metrics[f'yaw_rate_ratio_{key}_percent']:.1f} %")
    ax.set_xlabel("time [s]")
    ax.set_title(f"FMVSS 126 sine with dwell; lateral displacement {metrics['lateral_displacement_1_07s_m']:.2f} m")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)
