"""Golden trajectories: the batch engine's output for fixed cases, to check a reformulation against.

The cases are one file, ``test/data/golden/cases.yaml`` (scenario, duration, model choice, parameter
overrides); :func:`compute` runs one in the batch engine and keeps every ``every``-th step of every
signal; ``scripts/make_golden.py`` writes them to ``test/data/golden/<case>.npz`` and
``test/test_golden.py`` compares today's engine with them (:func:`differences`).
"""
from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .. import paths
from ..params.yamlfile import read_yaml
from ..scenario import load_scenario, write_variant


def read_cases(path: Path) -> tuple[int, dict[str, dict[str, Any]]]:
    """(every, {case: spec}) of a cases file; each scenario resolved next to the file, else under config/."""
    data = read_yaml(path)
    cases = {name: dict(spec, scenario=str(paths.resolve(spec["scenario"], path))) for name, spec in data["cases"].items()}
    return int(data["every"]), cases


def compute(spec: dict[str, Any], every: int) -> dict[str, np.ndarray]:
    """Run one case in the batch engine: every ``every``-th step of each signal, and ``time``."""
    from ..batch.engine import BatchEngine
    sections: dict[str, Any] = {"timing": {"duration": float(spec["duration"])}}
    if "model" in spec:
        sections["model"] = dict(spec["model"])
    with tempfile.TemporaryDirectory() as tmp:
        variant = write_variant(spec["scenario"], tmp, **sections)
        scenario = load_scenario(variant, spec.get("overrides") or None)
        trajectory = BatchEngine(scenario).run()
    kept = {name: values[::every].copy() for name, values in trajectory.signals.items()}
    kept["time"] = trajectory.time[::every].copy()
    return kept


def differences(got: dict[str, np.ndarray], golden: dict[str, np.ndarray], rel: float) -> list[str]:
    """The signals of ``got`` further than ``rel`` from ``golden`` (relative to the golden signal's
    largest magnitude; NaN where and only where the golden signal is NaN), and those missing from
    either; empty when they match."""
    out = [f"{name}: missing" for name in sorted(set(golden) - set(got))]
    out += [f"{name}: not in the golden file" for name in sorted(set(got) - set(golden))]
    for name in sorted(set(golden) & set(got)):
        a, b = got[name], golden[name]
        if a.shape != b.shape:
            out.append(f"{name}: {a.shape[0]} samples, golden {b.shape[0]}")
            continue
        nan = np.isnan(b)                   # a signal a case does not drive is NaN throughout
        if not np.array_equal(np.isnan(a), nan):
            out.append(f"{name}: NaN at other steps than the golden signal's")
            continue
        a, b = a[~nan], b[~nan]
        scale = float(np.max(np.abs(b))) if b.size else 0.0
        worst = float(np.max(np.abs(a - b))) if a.size else 0.0
        if not worst <= rel * scale:
            out.append(f"{name}: max |difference| {worst:.3g} > {rel:g} x {scale:.3g}")
    return out
