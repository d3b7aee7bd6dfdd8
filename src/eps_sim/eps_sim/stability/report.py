"""The stability report: numbers as JSON, a short text summary and PNG plots.

:class:`StabilityReport` holds what :func:`~.analysis.analyse_stability` found. ``to_dict`` /
``write_json`` give every number (eigenvalues per speed with frequency, damping ratio, name,
participation and shape; critical speeds; both Lyapunov tests; maps); ``summary`` a few lines for
the terminal; ``write_plots`` the root locus versus speed, the spectral abscissa versus speed and
one map per parameter (matplotlib's object API with the Agg canvas: no pyplot state, no display).
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .analysis import CriticalSpeed, SpeedPoint, StabilityMap, speed_intervals
from .options import StabilityOptions


def _format_intervals(runs: list[tuple[float, float]]) -> str:
    if not runs:
        return "no speed"
    return ", ".join(f"{a:g} m/s" if a == b else f"{a:g}–{b:g} m/s" for a, b in runs)


def _eigenvalue_text(s: complex) -> str:
    if abs(s.imag) < 1e-12:
        return f"{s.real:.4g}"
    return f"{s.real:.4g} ± {abs(s.imag):.4g}j"


@dataclass(frozen=True)
class StabilityReport:
    """Result of :func:`~eps_sim.stability.analyse_stability`."""

    vehicle_name: str
    controller_name: str
    options: StabilityOptions
    state_names: tuple[str, ...]
    points: list[SpeedPoint]
    critical_speeds: list[CriticalSpeed]
    maps: list[StabilityMap] = field(default_factory=list)
    reference_critical_speed: float | None = None

    # ------------------------------------------------------------------ derived numbers
    @property
    def speeds(self) -> list[float]:
        return [p.speed for p in self.points]

    @property
    def critical_speed(self) -> CriticalSpeed | None:
        """The lowest crossing of the spectral abscissa through zero, if any."""
        return self.critical_speeds[0] if self.critical_speeds else None

    def point_at(self, speed: float) -> SpeedPoint:
        """The analysed speed nearest ``speed``."""
        return min(self.points, key=lambda p: abs(p.speed - speed))

    def stable_intervals(self) -> list[tuple[float, float]]:
        return speed_intervals(self.speeds, [p.stable for p in self.points])

    def seed_lyapunov_intervals(self) -> list[tuple[float, float]]:
        """Speeds where test (a), V = ½ Σ x², certifies stability."""
        return speed_intervals(self.speeds, [bool(p.seed_lyapunov and p.seed_lyapunov.certified) for p in self.points])

    def exact_lyapunov_intervals(self) -> list[tuple[float, float]]:
        """Speeds where test (b), the solution of Aᵀ P + P A = -I, certifies stability."""
        return speed_intervals(self.speeds, [bool(p.exact_lyapunov and p.exact_lyapunov.certified)
                                             for p in self.points])

    def lyapunov_summary(self) -> dict[str, object]:
        """How many stable grid speeds each test certifies (the conservatism of (a))."""
        stable = [p for p in self.points if p.stable]
        seed = [p for p in stable if p.seed_lyapunov and p.seed_lyapunov.certified]
        exact = [p for p in stable if p.exact_lyapunov and p.exact_lyapunov.certified]
        wrong = [p.speed for p in self.points if not p.stable and p.seed_lyapunov and p.seed_lyapunov.certified]
        zero_diagonal = sorted({s for p in self.points if p.seed_lyapunov
                                for s in p.seed_lyapunov.zero_diagonal_states})
        return {
            "stable_speeds": len(stable), "speeds": len(self.points),
            "seed_certified": len(seed), "exact_certified": len(exact),
            "seed_fraction_of_stable": (len(seed) / len(stable)) if stable else None,
            "seed_certified_but_unstable": wrong,  # must stay empty: (a) is sufficient
            "stable_intervals": self.stable_intervals(),
            "seed_intervals": self.seed_lyapunov_intervals(),
            "exact_intervals": self.exact_lyapunov_intervals(),
            "zero_diagonal_states": zero_diagonal,
        }

    # ------------------------------------------------------------------ output
    def to_dict(self) -> dict[str, object]:
        crit = self.critical_speed
        return {
            "format": "eps_sim/stability/1",
            "vehicle": self.vehicle_name, "controller": self.controller_name,
            "options": dataclasses.asdict(self.options),
            "states": list(self.state_names),
            "speeds": self.speeds,
            "spectral_abscissa": [p.spectral_abscissa for p in self.points],
            "critical_speed": crit.speed if crit else None,
            "critical_speeds": [c.to_dict() for c in self.critical_speeds],
            "reference_critical_speed": self.reference_critical_speed,
            "lyapunov": self.lyapunov_summary(),
            "points": [p.to_dict() for p in self.points],
            "maps": [m.to_dict() for m in self.maps],
        }

    def write_json(self, path: str | Path) -> Path:
        path = Path(path)
        text = json.dumps(json_safe(self.to_dict()), indent=1, allow_nan=False, default=_json_default)
        path.write_text(text, encoding="utf-8")
        return path

    def summary(self, at_speed: float = 30.0) -> str:
        """A few lines: configuration, critical speed vs the reference, modes at one speed, Lyapunov, maps."""
        o = self.options
        speeds = self.speeds
        lines = [f"stability of {self.vehicle_name} with controller {self.controller_name}: {o.dof}, "
                 + ("" if o.subsystem == "coupled" else f"subsystem {o.subsystem}, ") + "handwheel "
                 f"{o.handwheel}, delay {o.delay}" + (f" (tau = {o.delay_time * 1e3:g} ms, Padé {o.pade_order})"
                                                      if o.delay == "pade" else "")
                 + (f" (dt = {o.controller_dt * 1e3:g} ms)" if o.delay == "discrete" else "")
                 + f", {len(speeds)} speeds {speeds[0]:g}–{speeds[-1]:g} m/s",
                 f"  states: {', '.join(self.state_names)}"]
        if self.critical_speeds:
            for c in self.critical_speeds:
                what = "loses" if c.loses_stability_with_speed else "regains"
                lines.append(f"  critical speed {c.speed:.6g} m/s ({what} stability with speed): mode '{c.mode.name}' "
                             f"at {c.mode.frequency_hz:.4g} Hz, s = {_eigenvalue_text(c.mode.eigenvalue)}")
        else:
            worst = max(self.points, key=lambda p: p.spectral_abscissa)
            verdict = "stable" if all(p.stable for p in self.points) else "unstable"
            lines.append(f"  no critical speed in {speeds[0]:g}–{speeds[-1]:g} m/s: {verdict} throughout "
                         f"(largest Re s = {worst.spectral_abscissa:.4g} 1/s at {worst.speed:g} m/s)")
        if self.reference_critical_speed is not None:
            ours = f"{self.critical_speed.speed:.4g} m/s" if self.critical_speed else "none"
            lines.append(f"  reference critical speed {self.reference_critical_speed:g} m/s; this model: {ours}")
        point = self.point_at(at_speed)
        lines.append(f"  modes at {point.speed:g} m/s (Re s, damping ratio, Hz):")
        for m in point.modes:
            lines.append(f"    {m.name:<34s} s = {_eigenvalue_text(m.eigenvalue):<22s} zeta = {m.damping_ratio:7.4f}"
                         f"  f = {m.frequency_hz:8.4g} Hz")
        if any(p.seed_lyapunov for p in self.points):
            zero_diagonal = sorted({s for p in self.points if p.seed_lyapunov
                                    for s in p.seed_lyapunov.zero_diagonal_states})
            lines.append(f"  Lyapunov (a) V = ½Σx² certifies at {_format_intervals(self.seed_lyapunov_intervals())}"
                         + (f" (B_ii = 0 for {', '.join(zero_diagonal)})" if zero_diagonal else ""))
            lines.append(f"  Lyapunov (b) AᵀP + PA = -I certifies at "
                         f"{_format_intervals(self.exact_lyapunov_intervals())}; "
                         f"eigenvalues: stable at {_format_intervals(self.stable_intervals())}")
        for mp in self.maps:
            lines.append(f"  map {mp.parameter} ({mp.symbol}, {mp.values[0]:g}–{mp.values[-1]:g} {mp.unit}): "
                         + _boundary_text(mp))
        return "\n".join(lines)

    def write_plots(self, out_dir: str | Path) -> list[Path]:
        """root_locus.png, spectral_abscissa.png and map_<parameter>.png in ``out_dir``."""
        from . import plots
        out = Path(out_dir)
        files = [plots.root_locus(self, out / "root_locus.png"), plots.abscissa(self, out / "spectral_abscissa.png")]
        files += [plots.stability_map_plot(mp, out / f"map_{mp.parameter}.png") for mp in self.maps]
        return files

    def write(self, out_dir: str | Path) -> list[Path]:
        """stability.json, summary.txt and the plots in ``out_dir`` (created)."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        files = [self.write_json(out / "stability.json")]
        summary = out / "summary.txt"
        summary.write_text(self.summary() + "\n", encoding="utf-8")
        files.append(summary)
        files += self.write_plots(out)
        return files


def _boundary_text(mp: StabilityMap) -> str:
    """Where the map is stable, the boundary along the parameter and the critical speed per value."""
    stable = float(np.mean(mp.abscissa < 0.0))
    parts = [f"stable on {100.0 * stable:.0f} % of the grid"]
    crossing = [(s, v) for s, v in mp.boundary if v]
    if crossing:
        first, last = crossing[0], crossing[-1]
        parts.append(f"boundary {', '.join(f'{x:.4g}' for x in first[1])} {mp.unit} at {first[0]:g} m/s"
                     + (f" ... {', '.join(f'{x:.4g}' for x in last[1])} {mp.unit} at {last[0]:g} m/s"
                        if last is not first else ""))
    with_speed = [(p, v) for p, v in mp.critical if v]
    if with_speed:
        shown = [with_speed[0], with_speed[len(with_speed) // 2], with_speed[-1]]
        parts.append("critical speed " + ", ".join(f"{v[0]:.4g} m/s at {p:.4g} {mp.unit}"
                                                   for p, v in dict(shown).items()))
    return "; ".join(parts)


def json_safe(value: object) -> object:
    """Non-finite floats -> None (strict JSON), recursively; tuples -> lists."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, np.floating):
        return json_safe(float(value))
    return value


def _json_default(value: object) -> object:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, complex):
        return {"real": value.real, "imag": value.imag}
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


__all__ = ["StabilityReport"]
