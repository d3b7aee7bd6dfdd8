"""A controllability class for a fault's reaction (``eps-sim faults --controllability FILE``).

ISO 26262-3 classes a hazard's controllability C0 (controllable in general) to C3 (difficult to control or
uncontrollable) by the share of drivers who keep control: a driver study, which a simulation cannot run.
What a simulation can give is a proxy from what the car does and what the driver feels, with the thresholds
stated in a file (``config/controllability/lane_margin.yaml``, every value sourced or marked chosen): a
class holds when the fault's largest lateral deviation from the fault-free run within 2 s of its start
and its handwheel-torque step are both at most that class's limits; the fault's class is the first of C0,
C1, C2 that holds, else C3. docs/MODEL.md §10d.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..params.errors import ParameterError
from ..params.schema import load_section, quantity, section, text
from ..params.yamlfile import read_yaml

#: Value of the ``format`` key of a controllability file.
CONTROLLABILITY_FORMAT = "eps_sim/controllability/1"
#: The classes with limits, mildest first; a reaction none of them holds is C3.
CLASSES = ("C0", "C1", "C2")
WORST = "C3"


@dataclass(frozen=True, kw_only=True)
class ClassLimits:
    lateral_deviation: float = quantity("m", "largest lateral deviation from the fault-free run within 2 s", gt=0)
    handwheel_torque_step: float = quantity("N*m", "largest handwheel-torque step within 2 s", gt=0)


@dataclass(frozen=True, kw_only=True)
class ControllabilityCriterion:
    """A controllability file: the limits of C0, C1 and C2 (each at least the one before's)."""

    name: str = text("short identifier of the criterion")
    description: str = text("what the criterion is and where its numbers come from", default="-")
    C0: ClassLimits = section(ClassLimits, "the limits of C0 (controllable in general)")
    C1: ClassLimits = section(ClassLimits, "the limits of C1 (simply controllable)")
    C2: ClassLimits = section(ClassLimits, "the limits of C2 (normally controllable)")

    def validate(self) -> None:
        for milder, harder in zip(CLASSES, CLASSES[1:]):
            for field in ("lateral_deviation", "handwheel_torque_step"):
                if getattr(getattr(self, harder), field) < getattr(getattr(self, milder), field):
                    raise ValueError(f"{harder}.{field} is below {milder}.{field}: a harder class allows more")


def load_criterion(path: str | Path) -> ControllabilityCriterion:
    """A controllability file, checked: one ParameterError naming the file, the key and the reason."""
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ParameterError(path, "<top level>", "expected a mapping")
    data = dict(data)
    file_format = data.pop("format", CONTROLLABILITY_FORMAT)
    if file_format != CONTROLLABILITY_FORMAT:
        raise ParameterError(path, "format", f"must be {CONTROLLABILITY_FORMAT!r} (got {file_format!r})")
    return load_section(ControllabilityCriterion, data, path)


def classify(metrics: dict[str, Any], criterion: ControllabilityCriterion, source: str) -> dict[str, Any]:
    """The class of one fault reaction (eps_sim.analysis.fault_reaction.reaction: its 2 s lateral deviation and
    handwheel-torque step), with the figures, the limits of the class and the criterion's file."""
    deviation = metrics["deviations"][-1]["lateral_position_m"]
    torque = metrics["handwheel_torque_step_Nm"]
    found = WORST
    for name in CLASSES:
        limits = getattr(criterion, name)
        if deviation <= limits.lateral_deviation and torque <= limits.handwheel_torque_step:
            found = name
            break
    return {"class": found, "lateral_deviation_m": deviation, "handwheel_torque_step_Nm": torque,
            "window_s": metrics["deviations"][-1]["window_s"], "criterion": criterion.name, "criterion_file": source}


__all__ = ["CLASSES", "ClassLimits", "ControllabilityCriterion", "classify", "load_criterion"]
