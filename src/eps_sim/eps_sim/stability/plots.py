"""PNG plots of a stability report: root locus versus speed, spectral abscissa, stability maps.

Matplotlib's object API on the Agg canvas (no pyplot, no global state, no display needed).
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from .analysis import StabilityMap
    from .report import StabilityReport


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=120)
    return path


def root_locus(report: "StabilityReport", path: Path) -> Path:
    """Eigenvalues (Im >= 0) coloured by speed: all modes, and a zoom on the slowest ones."""
    fig = Figure(figsize=(11, 4.8), constrained_layout=True)
    axes = fig.subplots(1, 2)
    speeds = np.array(report.speeds)
    reals, imags, colours = [], [], []
    for point in report.points:
        for mode in point.modes:
            reals.append(mode.eigenvalue.real)
            imags.append(mode.eigenvalue.imag)
            colours.append(point.speed)
    reals_a, imags_a = np.array(reals), np.array(imags)
    magnitude = np.abs(reals_a + 1j * imags_a)
    slow = magnitude[magnitude < 150.0]      # vehicle, handwheel and column-return modes
    limit = 1.25 * float(np.max(slow)) if slow.size else 100.0
    for ax, zoom in zip(axes, (False, True)):
        sc = ax.scatter(reals_a, imags_a, c=colours, s=8, cmap="viridis", vmin=speeds.min(), vmax=speeds.max())
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel("Re s [1/s]")
        ax.set_ylabel("Im s [rad/s]")
        ax.grid(True, alpha=0.3)
        if zoom:
            ax.set_xlim(-limit, max(0.1 * limit, float(np.max(reals_a)) * 1.2 if reals_a.size else 1.0))
            ax.set_ylim(-0.05 * limit, limit)
            ax.set_title("zoom on the slow modes")
        else:
            ax.set_title(f"root locus vs speed: {report.vehicle_name}, {report.controller_name}")
    fig.colorbar(sc, ax=axes, label="speed [m/s]")
    for crit in report.critical_speeds:
        for ax in axes:
            ax.plot([crit.mode.eigenvalue.real], [crit.mode.eigenvalue.imag], "rx", ms=10)
    label_modes(axes, report.points[-1].modes, limit)
    return _save(fig, path)


def label_modes(axes, modes, zoom_limit: float) -> None:
    """Name each mode (its dominant state groups, eps_sim.stability.modes) at its eigenvalue at the
    highest speed; on the zoom only those inside it. Complex pairs are labelled once (Im >= 0)."""
    for mode in modes:
        s = mode.eigenvalue
        if s.imag < 0.0:
            continue
        text = f"{mode.name} (ζ={mode.damping_ratio:.2f})" if s.imag > 0.0 else mode.name
        for ax, zoom in zip(axes, (False, True)):
            if zoom and abs(s) > zoom_limit:
                continue
            ax.annotate(text, (s.real, s.imag), xytext=(4, 4), textcoords="offset points", fontsize=7,
                        color="0.25", clip_on=True)


def abscissa(report: "StabilityReport", path: Path) -> Path:
    """Largest real part and least damping ratio versus speed, with the critical speed(s)."""
    fig = Figure(figsize=(8, 5), constrained_layout=True)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    speeds = report.speeds
    ax1.plot(speeds, [p.spectral_abscissa for p in report.points], "b.-")
    ax1.axhline(0.0, color="k", lw=0.8)
    ax1.set_ylabel("max Re s [1/s]")
    ax2.plot(speeds, [p.least_damped.damping_ratio for p in report.points], "g.-")
    ax2.set_ylabel("least damping ratio")
    ax2.set_xlabel("speed [m/s]")
    for crit in report.critical_speeds:
        for ax in (ax1, ax2):
            ax.axvline(crit.speed, color="r", ls="--", lw=1)
    if report.reference_critical_speed is not None:
        for ax in (ax1, ax2):
            ax.axvline(report.reference_critical_speed, color="m", ls=":", lw=1, label="reference")
        ax1.legend()
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    ax1.set_title(f"{report.vehicle_name}, {report.controller_name}, delay {report.options.delay}")
    return _save(fig, path)


def stability_map_plot(mp: "StabilityMap", path: Path) -> Path:
    """Spectral abscissa and least damping ratio over speed x parameter, the zero contour (stability
    boundary) and the nominal value."""
    fig = Figure(figsize=(13, 5), constrained_layout=True)
    axes = fig.subplots(1, 2, sharey=True)
    speeds, values = np.array(mp.speeds), np.array(mp.values)
    data = mp.abscissa
    bound = float(np.max(np.abs(data))) or 1.0
    bound = min(bound, 5.0 * float(np.median(np.abs(data))) + 1e-9)
    mesh = axes[0].pcolormesh(speeds, values, np.clip(data, -bound, bound), cmap="RdBu_r", vmin=-bound, vmax=bound,
                              shading="nearest")
    fig.colorbar(mesh, ax=axes[0], label="max Re s [1/s] (clipped)")
    mesh = axes[1].pcolormesh(speeds, values, np.clip(mp.damping, -0.2, 1.0), cmap="viridis", vmin=-0.2, vmax=1.0,
                              shading="nearest")
    fig.colorbar(mesh, ax=axes[1], label="least damping ratio")
    for ax in axes:
        if np.nanmin(data) < 0.0 < np.nanmax(data) and len(speeds) > 1 and len(values) > 1:
            ax.contour(speeds, values, data, levels=[0.0], colors="k", linewidths=1.5)
        if mp.nominal is not None:
            ax.axhline(mp.nominal, color="y", ls="--", lw=1.2, label=f"nominal: {quantity(mp.symbol, mp.nominal, mp.unit)}")
            ax.legend(loc="upper right")
        ax.set_xlabel("speed [m/s]")
    axes[0].set_ylabel(mp.symbol + ("" if dimensionless(mp.unit) else f" [{mp.unit}]"))
    fig.suptitle(f"stability map over speed and {mp.symbol}")
    axes[0].set_title("max Re s (black: the boundary Re s = 0; blue: stable)", fontsize=10)
    axes[1].set_title("least damping ratio of any mode", fontsize=10)
    return _save(fig, path)


def dimensionless(unit: str) -> bool:
    return unit in ("", "1", "-")


def quantity(symbol: str, value: float, unit: str) -> str:
    """``K_s = 1.2e+03 N*m/rad``, or ``gain = 0`` for a dimensionless one."""
    return f"{symbol} = {value:g}" + ("" if dimensionless(unit) else f" {unit}")


__all__ = ["abscissa", "label_modes", "quantity", "root_locus", "stability_map_plot"]
