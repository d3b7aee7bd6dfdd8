"""Verdicts on seed 000's Figs. 2–8 claims, computed from a 2-DOF and a 3-DOF run.

For each quantity: steady-state value (mean of the last 0.5 s) and peak |value| of both runs,
the 3-DOF/2-DOF ratio of the magnitudes, and the same ratio per unit of the run's own steady
lateral acceleration (which separates "roll changes this quantity" from "roll changes a_y").
The claim holds when both the steady-state and the peak ratio move in the claimed direction by
more than 1 %; the paper says "much stronger" (远强于), which we call out when the steady-state
change is below :data:`MUCH` (25 %).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from ..analysis._numeric import tail_mean
from ..analysis.signals import RunSignals
from .seed000 import Claim

STEADY_WINDOW_S = 0.5
MIN_CHANGE = 0.01
MUCH = 0.25
#: quantities whose ratio per a_y is 1 by definition at equal speed (a_y itself, r = a_y/u)
PER_AY_TRIVIAL = ("vehicle.a_y", "vehicle.r")


@dataclass(frozen=True)
class ClaimResult:
    claim: Claim
    steady_2dof: float
    steady_3dof: float
    peak_2dof: float
    peak_3dof: float
    ratio_steady: float
    ratio_peak: float
    ratio_per_ay: Optional[float]      # None for a_y itself and r (= a_y/u): trivially 1
    verdict: str              # 'holds' | 'holds, but not much' | 'does not hold' | 'mixed'
    explanation: str

    def as_dict(self) -> dict[str, Any]:
        c = self.claim
        return {"figure": c.figure, "signal": c.signal, "quantity": c.quantity, "claim": c.text_en,
                "direction": c.direction, "unit": c.unit, "steady_2dof": self.steady_2dof * c.scale,
                "steady_3dof": self.steady_3dof * c.scale, "peak_abs_2dof": self.peak_2dof * c.scale,
                "peak_abs_3dof": self.peak_3dof * c.scale, "ratio_steady_3dof_to_2dof": self.ratio_steady,
                "ratio_peak_3dof_to_2dof": self.ratio_peak, "ratio_per_ay_3dof_to_2dof": self.ratio_per_ay,
                "verdict": self.verdict, "explanation": self.explanation}


def _pct(ratio: float) -> str:
    return f"{(ratio - 1.0) * 100.0:+.1f} %"


def judge(claim: Claim, ratio_steady: float, ratio_peak: float, ratio_per_ay: Optional[float]) -> tuple[str, str]:
    """(verdict, one-sentence explanation) from the 3-DOF/2-DOF magnitude ratios."""
    sign = 1.0 if claim.direction == "stronger" else -1.0
    s, p = sign * (ratio_steady - 1.0), sign * (ratio_peak - 1.0)
    word = "larger" if claim.direction == "stronger" else "smaller"
    per_ay = "" if ratio_per_ay is None else (
        f" Per unit of each model's own lateral acceleration the 3-DOF value is {_pct(ratio_per_ay)} "
        f"relative to the 2-DOF one.")
    numbers = f"3-DOF vs 2-DOF: steady state {_pct(ratio_steady)}, peak {_pct(ratio_peak)}."
    if s > MIN_CHANGE and p > MIN_CHANGE:
        if s >= MUCH:
            return "holds", f"The 3-DOF magnitude is {word}, in steady state by a wide margin. {numbers}{per_ay}"
        return ("holds, but not much",
                f"The 3-DOF magnitude is {word} as claimed, but the steady-state change is {abs(ratio_steady - 1) * 100:.0f} %"
                f", not 'much' (远强于). {numbers}{per_ay}")
    if s < -MIN_CHANGE and p < -MIN_CHANGE:
        return "does not hold", f"The 3-DOF magnitude is not {word}: the change has the opposite sign. {numbers}{per_ay}"
    if abs(s) <= MIN_CHANGE and abs(p) <= MIN_CHANGE:
        return "does not hold", f"No difference larger than 1 % between the models. {numbers}{per_ay}"
    return "mixed", f"Steady state and peak disagree. {numbers}{per_ay}"


def compare(claim: Claim, run2: RunSignals, run3: RunSignals) -> ClaimResult:
    """The claim's numbers and verdict for the 2-DOF run ``run2`` and the 3-DOF run ``run3``."""
    values = []
    for run in (run2, run3):
        y, a_y = run.require(claim.signal, "vehicle.a_y", purpose=f"the Fig. {claim.figure} comparison")
        values.append((tail_mean(run.time, y, STEADY_WINDOW_S), float(np.max(np.abs(y))),
                       tail_mean(run.time, a_y, STEADY_WINDOW_S)))
    (s2, p2, ay2), (s3, p3, ay3) = values
    ratio_steady = abs(s3) / abs(s2)
    ratio_peak = p3 / p2
    ratio_per_ay = None if claim.signal in PER_AY_TRIVIAL else (abs(s3) / abs(ay3)) / (abs(s2) / abs(ay2))
    verdict, text = judge(claim, ratio_steady, ratio_peak, ratio_per_ay)
    return ClaimResult(claim, s2, s3, p2, p3, ratio_steady, ratio_peak, ratio_per_ay, verdict, text)
