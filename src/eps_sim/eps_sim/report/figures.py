"""The report's PNGs: seed 000 Fig. 1 (yaw-rate gain vs speed) and Figs. 2–8 (2-DOF vs 3-DOF)."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from ..analysis.signals import RunSignals
from .seed000 import Claim, Fig1Analytic


def _plt() -> Any:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def figure1(analytic: Fig1Analytic, points_2dof: Sequence[dict[str, Any]], path: Path,
            points_3dof: Optional[Sequence[dict[str, Any]]] = None,
            curve_3dof: Optional[tuple[np.ndarray, np.ndarray]] = None, source: str = "recorded") -> Path:
    """Eq. 20 curve, its peak, the simulated steady points (and the 3-DOF ones if given)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5))
    u = np.linspace(0.5, 110.0, 500)
    ax.plot(u, analytic.gain(u), "k-", lw=1.2, label="eq. 20: u / (l + k_us u²)")
    ax.plot([p["speed_mps"] for p in points_2dof], [p["yaw_rate_gain_road_wheel_1_s"] for p in points_2dof], "o",
            color="tab:blue", label=f"2-DOF bicycle, {source} steady states")
    if curve_3dof is not None:
        ax.plot(curve_3dof[0], curve_3dof[1], "--", color="tab:orange", lw=1.0, label="3-DOF linear steady state")
    if points_3dof:
        ax.plot([p["speed_mps"] for p in points_3dof], [p["yaw_rate_gain_road_wheel_1_s"] for p in points_3dof],
                "s", color="tab:orange", mfc="none", label=f"3-DOF, {source} steady states")
    ax.plot([analytic.peak_speed_mps], [analytic.peak_gain_1_s], "r*", ms=12,
            label=f"peak {analytic.peak_speed_mps:.2f} m/s, {analytic.peak_gain_1_s:.2f} 1/s")
    ax.set_xlabel("speed u [m/s]")
    ax.set_ylabel("yaw-rate gain r/δ [1/s]")
    ax.set_title(f"Seed 000 Fig. 1: yaw-rate gain vs speed (k_us = {analytic.understeer_gradient_deg_per_g:.4f} deg/g)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def comparison(claim: Claim, run2: RunSignals, run3: RunSignals, path: Path) -> Path:
    """Fig. N: the claim's quantity, 2-DOF vs 3-DOF, against time."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.2))
    ax.plot(run2.time, run2[claim.signal] * claim.scale, label="2-DOF bicycle")
    ax.plot(run3.time, run3[claim.signal] * claim.scale, label="3-DOF (roll)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{claim.quantity} [{claim.unit}]")
    ax.set_title(f"Seed 000 Fig. {claim.figure}: {claim.quantity}, 2-DOF vs 3-DOF")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
