"""What a person looks at in a sweep's table: each metric over each parameter, a heat map over the
first two parameters, and the sensitivities.

Sensitivity = the standardized regression coefficient (SRC) of a metric on the parameters: the
least-squares slope of the metric's z-score on the parameters' z-scores. It is the metric's change,
in its standard deviations, per standard deviation of one parameter with the others held (for a
linear response and uncorrelated parameters, sum(SRC^2) = R^2 <= 1). It says which parameters matter
over the swept ranges.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

#: metrics plotted when the spec keeps all: the steering feel and the car's response, where present
KEY_METRICS = ("step_steer.yaw_rate.response_time_s", "step_steer.yaw_rate.gain_1_s",
               "eps.steady_torsion_bar_torque_Nm", "eps.motor_current_max_abs_A")
MAX_PLOTTED = 4


def plotted_metrics(rows: list[dict], parameters: list[str], kept: tuple[str, ...] | None) -> list[str]:
    """The metrics to draw: the spec's list (first four), else :data:`KEY_METRICS` that the rows have."""
    ok = [r for r in rows if r["status"] == "ok"]

    def finite_somewhere(metric: str) -> bool:
        return any(isinstance(v, float) and math.isfinite(v) for v in (r.get(metric) for r in ok))
    wanted = kept if kept is not None else KEY_METRICS
    chosen = [m for m in wanted if m not in parameters and m not in ("variant", "status")
              and finite_somewhere(m)][:MAX_PLOTTED]
    if chosen:
        return chosen
    return sorted({k for r in ok for k, v in r.items() if k not in parameters and k not in ("variant", "status")
                   and isinstance(v, float) and math.isfinite(v)})[:MAX_PLOTTED]


def columns(rows: list[dict], names: list[str]) -> np.ndarray:
    """The ok rows' values of ``names`` as an (n, len(names)) array (NaN where missing)."""
    ok = [r for r in rows if r["status"] == "ok"]
    return np.array([[float(r.get(n, math.nan)) for n in names] for r in ok], dtype=float).reshape(len(ok), len(names))


def sensitivities(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Standardized regression coefficients of ``y`` (n,) on ``x`` (n, p); NaN where undefined
    (fewer rows than parameters + 2, a constant parameter or metric)."""
    good = np.all(np.isfinite(x), axis=1) & np.isfinite(y)
    x, y = x[good], y[good]
    out = np.full(x.shape[1], math.nan)
    if len(y) < x.shape[1] + 2:
        return out
    sx, sy = x.std(axis=0), y.std()
    if sy == 0 or np.any(sx == 0):
        return out
    zx, zy = (x - x.mean(axis=0)) / sx, (y - y.mean()) / sy
    coef, *_ = np.linalg.lstsq(zx, zy, rcond=None)
    return coef


def figure_tasks(rows: list[dict], parameters: list[str], kept: tuple[str, ...] | None,
                 out: Path) -> tuple[list[tuple[Callable[..., str], tuple]], dict]:
    """The sweep's figures as independent tasks ``(function, args)``, each drawing one PNG into ``out``
    and returning its file name (so that worker processes can draw them side by side), and the
    summary's ``{"sensitivity": {metric: {param: SRC}}}``, computed here."""
    metrics = plotted_metrics(rows, parameters, kept)
    if not metrics:
        return [], {"sensitivity": {}}
    x, y = columns(rows, parameters), columns(rows, metrics)
    src = {m: dict(zip(parameters, (float(v) for v in sensitivities(x, y[:, i])))) for i, m in enumerate(metrics)}
    tasks: list[tuple[Callable[..., str], tuple]] = [(draw_grid, (x, y, parameters, metrics, out))]
    if len(parameters) >= 2 and len(x) >= 16:
        tasks.append((draw_heatmap, (x, y, parameters, metrics, out)))
    tasks.append((draw_sensitivity, (src, parameters, metrics, out)))
    return tasks, {"sensitivity": src}


def plot_sweep(rows: list[dict], parameters: list[str], kept: tuple[str, ...] | None, out: Path) -> dict:
    """Write the PNGs into ``out`` here; returns {"plots": [file names], "sensitivity": {metric: {param: SRC}}}."""
    tasks, result = figure_tasks(rows, parameters, kept, out)
    return {"plots": [function(*args) for function, args in tasks], **result}


def _pyplot() -> Any:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def prepare_pyplot() -> None:
    """Import the plotting library now (a worker's warm-up before it draws)."""
    _pyplot()


def draw_grid(x: np.ndarray, y: np.ndarray, parameters: list[str], metrics: list[str], out: Path) -> str:
    """Each metric (row) over each parameter (column): ``metrics_over_parameters.png``."""
    plt = _pyplot()
    # a fixed layout: constrained layout measured every tick label of the grid again, 1.5 s of a
    # 10 000-variant sweep's 2.2 s of plotting. A column is one parameter, a row one metric: shared axes
    # (comparable panels, labels on the outer ones) and four ticks a side -- each tick is an object drawn,
    # and the default 6-9 were most of what was left (docs/SWEEPS.md)
    width, height = 3.2 * len(parameters), 2.4 * len(metrics)     # inches; the margins below in inches too
    fig, axes = plt.subplots(len(metrics), len(parameters), figsize=(width, height), squeeze=False, sharex="col",
                             sharey="row",
                             gridspec_kw={"left": 0.85 / width, "right": 1 - 0.15 / width, "bottom": 0.5 / height,
                                          "top": 1 - 0.45 / height, "wspace": 0.3, "hspace": 0.3})
    for i, metric in enumerate(metrics):
        for j, param in enumerate(parameters):
            ax = axes[i][j]
            ax.plot(x[:, j], y[:, i], ".", markersize=3, alpha=0.6)
            ax.set_xlabel(param if i == len(metrics) - 1 else "", fontsize=7)
            ax.set_ylabel(metric if j == 0 else "", fontsize=7)
            ax.tick_params(labelsize=7)
            ax.locator_params(nbins=4)
    fig.suptitle(f"each metric over each parameter ({len(x)} variants)", fontsize=9)
    fig.savefig(out / "metrics_over_parameters.png", dpi=110)
    plt.close(fig)
    return "metrics_over_parameters.png"


def draw_heatmap(x: np.ndarray, y: np.ndarray, parameters: list[str], metrics: list[str], out: Path) -> str:
    """The first metric's mean over the first two parameters' cells: ``heatmap.png``."""
    plt = _pyplot()
    bins = max(4, min(20, int(math.sqrt(len(x) / 2))))
    finite = np.isfinite(y[:, 0])
    total, xe, ye = np.histogram2d(x[finite, 0], x[finite, 1], bins=bins, weights=y[finite, 0])
    count, _, _ = np.histogram2d(x[finite, 0], x[finite, 1], bins=[xe, ye])
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = total / count
    fig, ax = plt.subplots(figsize=(5.4, 4.2), constrained_layout=True)
    image = ax.pcolormesh(xe, ye, mean.T, shading="flat")
    fig.colorbar(image, ax=ax, label=metrics[0])
    ax.set_xlabel(parameters[0])
    ax.set_ylabel(parameters[1])
    ax.set_title("mean per cell (the other parameters vary within it)", fontsize=8)
    fig.savefig(out / "heatmap.png", dpi=110)
    plt.close(fig)
    return "heatmap.png"


def draw_sensitivity(src: dict[str, dict[str, float]], parameters: list[str], metrics: list[str], out: Path) -> str:
    """The sensitivities, a group of bars per parameter: ``sensitivity.png``."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(1.6 + 1.4 * len(parameters), 3.6), constrained_layout=True)
    width = 0.8 / len(metrics)
    for i, m in enumerate(metrics):
        ax.bar(np.arange(len(parameters)) + i * width, [src[m][p] for p in parameters], width, label=m)
    ax.set_xticks(np.arange(len(parameters)) + 0.4 - width / 2, parameters, fontsize=7, rotation=15)
    ax.axhline(0.0, color="black", linewidth=0.6)
    ax.set_ylabel("standardized regression coefficient")
    ax.legend(fontsize=7)
    fig.savefig(out / "sensitivity.png", dpi=110)
    plt.close(fig)
    return "sensitivity.png"
