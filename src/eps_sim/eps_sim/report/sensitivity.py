"""How much the Figs. 2–8 verdicts owe to the chosen roll kinematics (batch engine, no bags).

Seed 000 gives no values for roll steer or roll camber (the vehicle file marks them
``chosen``). Without them the linear 3-DOF roll does not feed back into the tyre forces in a
steady turn, so the steady-state 3-DOF/2-DOF ratios go to 1. This module re-runs the 3-DOF step
in the batch engine with those coefficients zeroed and reports the steady-state ratios.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .. import paths
from ..analysis.signals import RunSignals, from_trajectory
from ..batch.engine import BatchEngine
from ..params.yamlfile import read_yaml
from ..scenario import load_scenario
from .claims import compare
from .seed000 import CLAIMS

VARIANTS: dict[str, dict[str, float]] = {
    "vehicle file (roll steer 0.1/0, roll camber 0.8/0.8)": {},
    "no roll steer": {"roll_steer_front": 0.0, "roll_steer_rear": 0.0},
    "no roll steer, no roll camber": {"roll_steer_front": 0.0, "roll_steer_rear": 0.0, "roll_camber_front": 0.0,
                                      "roll_camber_rear": 0.0},
}


def _variant_scenario(scenario_path: Path, changes: dict[str, float], directory: Path, tag: str) -> Path:
    data = read_yaml(scenario_path)
    vehicle_path = paths.resolve(data["vehicle"], scenario_path)
    vehicle = read_yaml(vehicle_path)
    for key, value in changes.items():
        entry = vehicle["roll_kinematics"][key]
        if isinstance(entry, dict):
            entry["value"] = value
        else:
            vehicle["roll_kinematics"][key] = value
    directory.mkdir(parents=True, exist_ok=True)
    vpath = directory / f"vehicle_{tag}.yaml"
    vpath.write_text(yaml.safe_dump(vehicle, sort_keys=False))
    data["vehicle"] = str(vpath)
    spath = directory / f"{scenario_path.stem}_{tag}.yaml"
    spath.write_text(yaml.safe_dump(data, sort_keys=False))
    return spath


def _signals(scenario_path: Path) -> RunSignals:
    return from_trajectory(BatchEngine(load_scenario(scenario_path)).run(), scenario_path)


def roll_kinematics_sensitivity(step_2dof: Path, step_3dof: Path, directory: Path) -> list[dict[str, Any]]:
    """[{variant, ratios: {figure: steady 3-DOF/2-DOF ratio}, verdicts: {figure: verdict}}] (batch engine)."""
    run2 = _signals(step_2dof)
    rows = []
    for i, (label, changes) in enumerate(VARIANTS.items()):
        run3 = _signals(_variant_scenario(step_3dof, changes, directory, f"v{i}"))
        results = [compare(c, run2, run3) for c in CLAIMS]
        rows.append({"variant": label, "ratios": {r.claim.figure: r.ratio_steady for r in results},
                     "verdicts": {r.claim.figure: r.verdict for r in results}})
    return rows
