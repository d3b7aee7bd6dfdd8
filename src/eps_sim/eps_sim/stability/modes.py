"""Modes of a linear model: eigenvalue, frequency, damping ratio, mode shape and participation.

The mode shape is the right eigenvector, normalised so that its largest component (in SI units
of the states) is 1 with phase 0. Because the states carry different units, the shape's
magnitudes compare only within one unit; the *participation factors* p_k = |v_k w_k| (v right,
w left eigenvector, wᴴv = 1; Pérez-Arriaga et al. 1982) are unit-free and name the mode by the
states that take part in it most.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .model import STATE_UNITS, LinearModel

#: Mode groups by state, for naming modes.
STATE_GROUPS = {
    "v": "sideslip", "r": "yaw", "phi": "roll", "phi_dot": "roll",
    "theta_h": "handwheel", "omega_h": "handwheel",
    "theta_c": "column", "omega_c": "column", "motor_current": "motor current",
    "torque_filter": "torque filter", "rate_filter": "acceleration filter",
    "previous_column_rate": "acceleration filter", "acceleration_filter": "acceleration filter",
    "motor_command": "command hold", "steering_axis_moment": "M_sa hold",
}


def state_group(name: str) -> str:
    """The group a state belongs to ('delay' for the Padé states)."""
    return "delay" if name.startswith("delay_") else STATE_GROUPS.get(name, name)


@dataclass(frozen=True)
class Mode:
    """One eigenvalue (of a conjugate pair, the one with Im >= 0) and its eigenvector."""

    eigenvalue: complex
    frequency_hz: float                  #: damped frequency |Im s| / 2 pi
    natural_frequency_hz: float          #: |s| / 2 pi
    damping_ratio: float                 #: -Re s / |s| (1 for a stable real mode, -1 for an unstable one)
    name: str                            #: dominant groups by participation, e.g. 'handwheel' or 'column+yaw'
    participation: dict[str, float]      #: per state, sums to 1
    shape: dict[str, complex]            #: eigenvector, largest component 1 + 0j

    @property
    def stable(self) -> bool:
        return self.eigenvalue.real < 0.0

    def to_dict(self) -> dict[str, object]:
        finite = math.isfinite(self.eigenvalue.real)
        return {
            "eigenvalue": {"real": self.eigenvalue.real if finite else None, "imag": self.eigenvalue.imag},
            "frequency_hz": self.frequency_hz, "natural_frequency_hz": self.natural_frequency_hz,
            "damping_ratio": self.damping_ratio, "name": self.name,
            "participation": {k: round(v, 6) for k, v in self.participation.items()},
            "shape": {k: {"magnitude": abs(c), "phase_deg": math.degrees(math.atan2(c.imag, c.real)),
                          "unit": STATE_UNITS.get(k, "-")} for k, c in self.shape.items()},
        }


def mode_name(participation: dict[str, float]) -> str:
    """Groups holding the most participation: the largest, plus any other with >= 25 %."""
    groups: dict[str, float] = {}
    for state, value in participation.items():
        groups[state_group(state)] = groups.get(state_group(state), 0.0) + value
    ranked = sorted(groups.items(), key=lambda item: -item[1])
    names = [ranked[0][0]] + [g for g, v in ranked[1:] if v >= 0.25]
    return "+".join(names)


def _normalised_shape(vector: np.ndarray) -> np.ndarray:
    k = int(np.argmax(np.abs(vector)))
    return vector / vector[k] if abs(vector[k]) > 0.0 else vector


def modes_of(model: LinearModel, include_pure_delays: bool = False) -> list[Mode]:
    """The modes of ``model`` sorted by real part, least stable first; conjugates appear once.

    A discrete model's eigenvalues are continuous equivalents; eigenvalues z = 0 (pure one-step
    hold states, s = -inf) are left out unless ``include_pure_delays``.
    """
    values, right, left = model.eigen()
    modes = []
    for i, s in enumerate(values):
        if s.imag < 0.0 and np.any(np.isclose(values, s.conjugate(), rtol=1e-9, atol=1e-12)):
            continue
        if not math.isfinite(s.real) and not include_pure_delays:
            continue
        weights = np.abs(right[:, i] * left[:, i].conj())
        total = float(np.sum(weights))
        participation = {name: float(w / total) if total > 0 else math.nan
                         for name, w in zip(model.state_names, weights)}
        shape = _normalised_shape(right[:, i])
        magnitude = abs(s)
        damping = (-s.real / magnitude) if (magnitude > 0.0 and math.isfinite(magnitude)) else (
            1.0 if not math.isfinite(s.real) else 0.0)
        modes.append(Mode(
            eigenvalue=complex(s.real, abs(s.imag)),
            frequency_hz=abs(s.imag) / (2.0 * math.pi),
            natural_frequency_hz=magnitude / (2.0 * math.pi),
            damping_ratio=float(damping),
            name=mode_name(participation) if total > 0 else "?",
            participation=participation,
            shape={name: complex(c) for name, c in zip(model.state_names, shape)},
        ))
    modes.sort(key=lambda m: -m.eigenvalue.real)
    return modes


def least_damped(modes: list[Mode]) -> Mode:
    """The mode with the smallest damping ratio."""
    return min(modes, key=lambda m: m.damping_ratio)


__all__ = ["Mode", "STATE_GROUPS", "least_damped", "mode_name", "modes_of", "state_group"]
