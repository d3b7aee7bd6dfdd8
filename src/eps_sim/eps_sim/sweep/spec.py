"""A sweep specification: a base scenario, the parameters to vary, how to sample them, what to keep.

    format: eps_sim/sweep/1
    name: step_steer_stiffness_speed
    scenario: scenarios/step_steer.yaml       # relative to this file, or to eps_sim's config/
    duration: 3.0                             # optional: the scenario's timing.duration
    parameters:                               # any quantity a node's -p accepts (vehicle.*, controller.*, driver.*, faults.*)
      vehicle.steering.torsion_bar_stiffness: {low: 80.0, high: 200.0}      # a range (random, lhs; grid: `steps` points)
      driver.speed.value: {values: [15.0, 22.2, 30.0]}                     # explicit values (grid only)
    sampling: {method: lhs, n: 1000, seed: 1}  # grid | random | lhs (scipy.stats.qmc.LatinHypercube)
    metrics: all                              # or a list of metric names, e.g. step_steer.yaw_rate.response_time_s

Variants are numbered 0..N-1 in the order the sampling gives them; the same spec gives the same
variants (the seed), so a variant id names one scenario for good (``eps-sim sweep --export``).
A bad spec is one :class:`~eps_sim.params.errors.ParameterError` naming the file, key and reason.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np

from .. import paths
from ..params.errors import ParameterError
from ..params.yamlfile import finite_number, read_mapping, whole_number
from ..scenario import OVERRIDE_PREFIXES

FORMAT = "eps_sim/sweep/1"
METHODS = ("grid", "random", "lhs")
KEYS = {"format", "name", "description", "scenario", "duration", "parameters", "sampling", "metrics"}
#: The most variants one spec may have: their parameter values are held in memory (a few hundred
#: bytes each) and every one is a row of results.csv; a larger study is several specs.
MOST_VARIANTS = 10_000_000


@dataclass(frozen=True)
class SweptParameter:
    """One varied quantity: explicit ``values``, or a range ``low``..``high`` (``steps`` points on a grid)."""

    name: str
    values: Optional[tuple[float, ...]] = None
    low: Optional[float] = None
    high: Optional[float] = None
    steps: Optional[int] = None

    def grid(self) -> tuple[float, ...]:
        if self.values is not None:
            return self.values
        return tuple(float(v) for v in np.linspace(self.low, self.high, self.steps))

    def scale(self, unit: np.ndarray) -> np.ndarray:
        """Samples in [0, 1) mapped onto the range."""
        return self.low + unit * (self.high - self.low)


@dataclass(frozen=True)
class SweepSpec:
    path: Path
    name: str
    scenario: Path
    duration: Optional[float]
    parameters: tuple[SweptParameter, ...]
    method: str
    n: Optional[int]
    seed: int
    metrics: Optional[tuple[str, ...]]      # None: every metric

    def variants(self) -> list[dict[str, float]]:
        """Every variant's parameter values, in variant-id order."""
        names = [p.name for p in self.parameters]
        if self.method == "grid":
            return [dict(zip(names, combo)) for combo in itertools.product(*(p.grid() for p in self.parameters))]
        if self.method == "random":
            unit = np.random.default_rng(self.seed).random((self.n, len(names)))
        else:
            from scipy.stats import qmc
            unit = qmc.LatinHypercube(d=len(names), seed=self.seed).random(self.n)
        columns = [p.scale(unit[:, j]) for j, p in enumerate(self.parameters)]
        return [{name: float(col[i]) for name, col in zip(names, columns)} for i in range(self.n)]


def _parameter(path: Path, name: Any, body: Any, method: str) -> SweptParameter:
    key = f"parameters.{name}"
    if not isinstance(name, str) or not name.startswith(OVERRIDE_PREFIXES):
        raise ParameterError(path, key, f"must name a quantity under {', '.join(OVERRIDE_PREFIXES)}")
    if not isinstance(body, dict) or not body or set(body) - {"values", "low", "high", "steps"}:
        raise ParameterError(path, key, "must be {values: [...]} or {low: L, high: H} (grid: also steps: N)")
    if "values" in body:
        if set(body) != {"values"}:
            raise ParameterError(path, key, "values and a range (low/high/steps) exclude each other")
        values = body["values"]
        if not isinstance(values, list) or not values:
            raise ParameterError(path, f"{key}.values", "must be a non-empty list of numbers")
        if method != "grid":
            raise ParameterError(path, f"{key}.values", f"explicit values need sampling method grid (not {method})")
        return SweptParameter(name, values=tuple(finite_number(v, path, f"{key}.values") for v in values))
    if "low" not in body or "high" not in body:
        raise ParameterError(path, key, "a range needs low and high")
    low, high = finite_number(body["low"], path, f"{key}.low"), finite_number(body["high"], path, f"{key}.high")
    if not low < high:
        raise ParameterError(path, key, f"low ({low:g}) must be below high ({high:g})")
    steps = body.get("steps")
    if method == "grid":
        whole = whole_number(steps)
        if whole is None or whole < 2:
            raise ParameterError(path, f"{key}.steps", f"a grid over a range needs steps: an integer >= 2 (got {steps!r})")
        steps = whole
    elif steps is not None:
        raise ParameterError(path, f"{key}.steps", f"steps is for sampling method grid (not {method})")
    return SweptParameter(name, low=low, high=high, steps=steps)


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep spec (not yet the parameters' names and ranges: :func:`check_spec`)."""
    path = Path(path)
    data = read_mapping(path, KEYS)
    if data.get("format") != FORMAT:
        raise ParameterError(path, "format", f"must be {FORMAT} (got {data.get('format')!r})")
    if not isinstance(data.get("scenario"), str):
        raise ParameterError(path, "scenario", "required: the base scenario file")
    scenario = paths.resolve(data["scenario"], path)
    if not scenario.is_file():
        raise ParameterError(path, "scenario", f"no such file: {data['scenario']}")
    duration = data.get("duration")
    if duration is not None:
        duration = finite_number(duration, path, "duration")
        if duration <= 0:
            raise ParameterError(path, "duration", f"must be > 0 s (got {duration:g})")
    sampling = data.get("sampling")
    if not isinstance(sampling, dict) or set(sampling) - {"method", "n", "seed"}:
        raise ParameterError(path, "sampling", "must be {method: grid|random|lhs, n: N, seed: S}")
    method = sampling.get("method")
    if method not in METHODS:
        raise ParameterError(path, "sampling.method", f"must be one of {', '.join(METHODS)} (got {method!r})")
    given_n, given_seed = sampling.get("n"), sampling.get("seed", 0)
    n, seed = whole_number(given_n), whole_number(given_seed)
    if method == "grid":
        if given_n is not None:
            raise ParameterError(path, "sampling.n", "a grid's size is the product of its parameters' values")
    elif n is None or n < 1:
        raise ParameterError(path, "sampling.n", f"must be an integer >= 1 (got {given_n!r})")
    elif n > MOST_VARIANTS:
        raise ParameterError(path, "sampling.n", f"{n} variants is more than a spec may have ({MOST_VARIANTS}); "
                                                 "split the study into several specs")
    if seed is None or seed < 0:
        raise ParameterError(path, "sampling.seed", f"must be an integer >= 0 (got {given_seed!r})")
    params = data.get("parameters")
    if not isinstance(params, dict) or not params:
        raise ParameterError(path, "parameters", "must map at least one quantity to its values or range")
    parameters = tuple(_parameter(path, name, body, method) for name, body in params.items())
    if method == "grid":
        size = math.prod(len(p.values) if p.values is not None else p.steps for p in parameters)
        if size > MOST_VARIANTS:
            raise ParameterError(path, "parameters", f"the grid has {size} variants, more than a spec may have "
                                                     f"({MOST_VARIANTS}); split the study into several specs")
    metrics = data.get("metrics", "all")
    if metrics == "all":
        metric_names = None
    elif isinstance(metrics, list) and metrics and all(isinstance(m, str) and m for m in metrics):
        metric_names = tuple(metrics)
    else:
        raise ParameterError(path, "metrics", "must be 'all' or a non-empty list of metric names")
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise ParameterError(path, "name", "must be a non-empty string")
    return SweepSpec(path, name, scenario, duration, parameters, method, n, seed, metric_names)


def check_spec(spec: SweepSpec) -> None:
    """Every swept name is a quantity of the base scenario (the base loads; a value a parameter's
    check refuses is a variant's ``invalid`` status, not an error of the spec)."""
    import dataclasses
    import difflib

    from ..scenario import load_scenario
    base = load_scenario(spec.scenario)

    def quantities(prefix: str, params: Any) -> list[str]:
        names = []
        for f in dataclasses.fields(params):
            value = getattr(params, f.name)
            if f.metadata.get("kind") == "quantity":
                names.append(f"{prefix}.{f.name}")
            elif f.metadata.get("kind") == "section" and value is not None:
                names += quantities(f"{prefix}.{f.name}", value)
        return names
    known = [n for prefix, params in base.parameter_sets().items() for n in quantities(prefix, params)]
    for p in spec.parameters:
        if p.name not in known:
            near = difflib.get_close_matches(p.name, known, n=1)
            hint = f"; did you mean {near[0]}?" if near else ""
            raise ParameterError(spec.path, f"parameters.{p.name}",
                                 f"not a quantity of {spec.scenario.name}{hint}")
    if spec.metrics is not None:
        _check_metric_names(spec)


def _check_metric_names(spec: SweepSpec) -> None:
    """Each metric the spec keeps is one the analysis gives for the base scenario (run once, as a
    variant with no change): a misspelt name would be a column of NaN. A name under a metric the base
    leaves empty (null: e.g. no cone down in a lane change) is accepted: a variant may give it."""
    import difflib
    import tempfile

    from ..analysis.errors import AnalysisError
    from ..batch.engine import BatchEngine, Diverged
    from ..scenario import load_scenario
    from .run import analysis_of, base_scenario, flatten
    with tempfile.TemporaryDirectory(prefix="eps_sim_sweep_") as tmp:
        scenario = load_scenario(base_scenario(spec, Path(tmp)))
        try:
            nested = analysis_of(BatchEngine(scenario).run(), scenario)
        except (Diverged, AnalysisError):   # the base itself fails: its variants' rows say why
            return
    known = flatten(nested)

    def empty(metrics: dict, prefix: str = "") -> list[str]:
        found = []
        for key, value in metrics.items():
            if value is None:
                found.append(f"{prefix}{key}.")
            elif isinstance(value, dict):
                found += empty(value, f"{prefix}{key}.")
        return found
    optional = empty(nested)
    for name in spec.metrics:
        if name not in known and not any(name.startswith(prefix) for prefix in optional):
            near = difflib.get_close_matches(name, list(known), n=1)
            hint = f"; did you mean {near[0]}?" if near else ""
            raise ParameterError(spec.path, "metrics", f"{name!r} is no metric of {spec.scenario.name}{hint} "
                                                       f"(its metrics: those of results.csv with metrics: all)")
