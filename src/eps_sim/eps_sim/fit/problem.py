"""A fit's problem: the segments, the replay, the parameters, the weighted residuals and the scores.

Residual of output j at a scored sample (a segment's steps after its ``transient``)::

    r = weight_j * (simulated_j + offset_j - measured_j) / scale_j

``scale_j``: the spec's, else the standard deviation of the measured output over the train
segments (each output then counts by its relative error, whatever its unit). The cost is
0.5·sum r² (scipy.optimize.least_squares). A fitted ``offset`` (``offset: fit``) is a parameter
of the fit whose residual derivative is ``weight_j / scale_j``, no simulation needed.

Scores (:func:`score`), per output and segment set: RMSE, NRMSE = RMSE / (max - min of the
measured signal), the largest absolute error, and the fit percentage 100·(1 - |e| / |y - mean y|).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ..params.errors import ParameterError
from ..scenario import Scenario
from .recordings import Recording, RecordingError, Segment, read_recording, segments_of
from .replay import SegmentReplay, base_with, write_base_scenario
from .signals import QUANTITIES
from .spec import DEFAULT_DT, TYRE_PREFIX, FitSpec, ParameterSpec


@dataclass(frozen=True)
class Parameter:
    """A fitted value: a file's quantity (``name`` a dotted parameter name) or an output's offset."""

    name: str
    start: float
    low: float
    high: float
    unit: str
    offset_of: Optional[str] = None          # the output whose offset this is

    @property
    def scale(self) -> float:
        """The solver's unit of this parameter: |start|, or the bound range for a start of 0."""
        return abs(self.start) if self.start != 0.0 else (self.high - self.low)


def quantity_value(scenario: Scenario, name: str) -> tuple[float, str] | None:
    """(value in SI, unit) of a dotted parameter name in a loaded scenario; None if it names none."""
    from ..params.schema import iter_quantities
    for prefix, params in scenario.parameter_sets().items():
        if name.startswith(prefix + "."):
            for info, value in iter_quantities(params):
                if f"{prefix}.{info.name}" == name and value is not None:
                    return float(value), info.unit
    return None


class FitProblem:
    """Everything a fit or a validation replays, built from a :class:`FitSpec` (one-line errors)."""

    def __init__(self, spec: FitSpec, work_dir: Path) -> None:
        self.spec = spec
        quantities = tuple(dict.fromkeys((*spec.inputs, *(o.name for o in spec.outputs))))
        self.recordings: list[Recording] = []
        self.segments: list[Segment] = []
        for i, rec_spec in enumerate(spec.recordings):
            where = f"{spec.path}: recordings[{i}] ({rec_spec.name})"
            recording = read_recording(rec_spec, quantities, spec.dt, where)
            self.recordings.append(recording)
            self.segments += segments_of(recording, rec_spec, where)
        dts = {round(r.dt * 1e9) for r in self.recordings}
        if len(dts) != 1:
            raise RecordingError(f"{spec.path}: the recordings have different steps "
                                 f"({', '.join(f'{d * 1e-6:g} ms' for d in sorted(dts))}); give dt: to resample them")
        self.dt = self.recordings[0].dt if self.recordings else (spec.dt or DEFAULT_DT)
        self.base_path = write_base_scenario(work_dir, spec.name, spec.vehicle, spec.controller, spec.model, self.dt)
        try:
            self.base = base_with(self.base_path, {})
        except ParameterError as exc:
            raise ParameterError(spec.path, "vehicle/controller/model", f"the replay's scenario does not load: "
                                 f"{exc}") from None
        self.train = [i for i, s in enumerate(self.segments) if s.role == "train"]
        self.test = [i for i, s in enumerate(self.segments) if s.role == "test"]
        self.parameters = self._parameters(spec.parameters)
        self.replays = [SegmentReplay(s, spec.inputs, spec.mode, spec.initial, spec.speed_resolution)
                        for s in self.segments]
        self.scored = [self._scored_mask(s) for s in self.segments]
        self.scales = {o.name: self._scale(o) for o in spec.outputs}

    # ------------------------------------------------------------------ set-up
    def _parameters(self, given: Sequence[ParameterSpec]) -> list[Parameter]:
        out = []
        for p in given:
            key = f"parameters.{p.name}"
            found = self._tyre_quantity(p.name, key) if p.name.startswith(TYRE_PREFIX) else \
                quantity_value(self.base, p.name)
            if found is None:
                try:
                    base_with(self.base_path, {p.name: 0.0})
                except ParameterError as exc:
                    raise ParameterError(self.spec.path, key, f"not a numeric value of the vehicle or controller "
                                                              f"file: {exc.reason}") from None
                raise ParameterError(self.spec.path, key, "not a numeric value of the vehicle or controller file")
            value, unit = found
            start = value if p.start is None else p.start
            if not p.low <= start <= p.high:
                raise ParameterError(self.spec.path, key, f"the bounds [{p.low:g}, {p.high:g}] {unit} exclude the "
                                     f"start value {start:g} {unit}"
                                     f"{' (the file value)' if p.start is None else ''}")
            for what, value, where in (("start value", start, key), ("lower bound", p.low, f"{key}.low"),
                                       ("upper bound", p.high, f"{key}.high")):
                try:   # the solver may go anywhere between the bounds: the files must take both
                    self.scenario_at({p.name: value})
                except ParameterError as exc:
                    raise ParameterError(self.spec.path, where, f"the files refuse the {what} {value:g} {unit}: "
                                         f"{exc.reason}") from None
            out.append(Parameter(p.name, start, p.low, p.high, unit))
        for o in self.spec.outputs:
            if o.offset is None:
                unit = QUANTITIES[o.name].unit
                span = self._measured_span(o.name)
                out.append(Parameter(f"offset.{o.name}", 0.0, -span, span, unit, offset_of=o.name))
        if not self.train:
            raise RecordingError(f"{self.spec.path}: no train segment (every train interval is skipped, "
                                 f"empty or shorter than 2 steps)")
        return out

    def _tyre_quantity(self, name: str, key: str) -> tuple[float, str] | None:
        """(value, unit) of ``tyre.<section>.<NAME>`` in the vehicle's Magic Formula file."""
        from ..models.tyres import load_magic_formula
        from ..params.schema import iter_quantities
        if self.base.tyre_model != "magic_formula":
            raise ParameterError(self.spec.path, key, f"tyre.* names a Magic Formula coefficient, and this model's "
                                                      f"tyres are {self.base.tyre_model!r} (model.tyre_model)")
        path = self.tyre_file()
        if path.suffix.lower() == ".tir":
            raise ParameterError(self.spec.path, key, f"{path.name} is a .tir file: fitting its coefficients needs "
                                                      f"the YAML form (eps_sim/magic_formula/1)")
        for info, value in iter_quantities(load_magic_formula(path)):
            if TYRE_PREFIX + info.name == name and value is not None:
                return float(value), info.unit
        return None

    def _measured_span(self, name: str) -> float:
        values = np.concatenate([self.segments[i].values[name] for i in self.train])
        return float(max(np.ptp(values), np.abs(values).max(), 1e-9))

    def _scored_mask(self, segment: Segment) -> slice:
        first = int(math.ceil(self.spec.transient / segment.dt - 1e-9))
        if first >= segment.steps:
            raise RecordingError(f"{self.spec.path}: transient {self.spec.transient:g} s leaves nothing of segment "
                                 f"{segment.label} to score")
        return slice(first, segment.steps + 1)

    def _scale(self, output) -> float:
        if output.scale is not None:
            return output.scale
        values = np.concatenate([self.segments[i].values[output.name][self.scored[i]] for i in self.train])
        std = float(values.std())
        if not std > 0.0:
            raise RecordingError(f"{self.spec.path}: outputs.{output.name}: the measured signal is constant over "
                                 f"the train segments; give outputs.{output.name}.scale")
        return std

    # ------------------------------------------------------------------ evaluation
    def file_values(self, x: Sequence[float]) -> dict[str, float]:
        return {p.name: float(v) for p, v in zip(self.parameters, x) if p.offset_of is None}

    def scenario_at(self, values: dict[str, float]) -> Scenario:
        """The base scenario with parameter values: ``vehicle.*``/``controller.*`` as overrides of their
        files, ``tyre.*`` in a copy of the Magic Formula file (written once per set of values)."""
        tyre = {name[len(TYRE_PREFIX):]: v for name, v in values.items() if name.startswith(TYRE_PREFIX)}
        scenario = base_with(self.base_path, {n: v for n, v in values.items() if not n.startswith(TYRE_PREFIX)})
        if not tyre:
            return scenario
        tyres = dataclasses.replace(scenario.vehicle.tyres, magic_formula_file=str(self._tyre_file(tyre)))
        return dataclasses.replace(scenario, vehicle=dataclasses.replace(scenario.vehicle, tyres=tyres))

    def tyre_file(self) -> Path:
        """The Magic Formula file of the base vehicle (a YAML one: its values are what ``tyre.*`` names)."""
        return Path(self.base.vehicle.tyres.magic_formula_file)

    def _tyre_file(self, values: dict[str, float]) -> Path:
        """The Magic Formula file with ``values`` (keys as in the file: ``lateral.PKY1``), checked by its loader."""
        import hashlib
        import os

        import yaml

        from ..models.tyres import load_magic_formula
        from ..params import overrides
        from ..params.yamlfile import read_yaml
        digest = hashlib.sha1(repr(sorted(values.items())).encode()).hexdigest()[:16]
        target = self.base_path.parent / f"tyre_{digest}.yaml"
        if not target.exists():          # (a worker process may write the same one: write, then rename)
            data = overrides.apply(read_yaml(self.tyre_file()), values)
            scratch = target.with_suffix(f".{os.getpid()}.tmp")
            scratch.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
            try:
                load_magic_formula(scratch)
            except ParameterError as exc:
                scratch.unlink()
                raise ParameterError(self.tyre_file(), exc.key, exc.reason) from None
            os.replace(scratch, target)
        return target

    def offsets(self, x: Sequence[float]) -> dict[str, float]:
        given = {o.name: (o.offset or 0.0) for o in self.spec.outputs}
        given.update({p.offset_of: float(v) for p, v in zip(self.parameters, x) if p.offset_of is not None})
        return given

    def simulate(self, x: Sequence[float], which: Sequence[int]) -> list[dict[str, np.ndarray]]:
        """The simulated outputs of segments ``which`` with the parameter values ``x`` (offsets added)."""
        base = self.scenario_at(self.file_values(x))
        offsets = self.offsets(x)
        out = []
        for i in which:
            trajectory = self.replays[i].run(base)
            out.append({o.name: trajectory[QUANTITIES[o.name].simulated] + offsets[o.name] for o in self.spec.outputs})
        return out

    def estimate_offsets(self, simulated: Sequence[dict[str, np.ndarray]], which: Sequence[int]) -> dict[str, float]:
        """For each output whose offset the spec fits (``offset: fit``), its least-squares value given the
        simulation: the mean of measured - simulated over the scored samples; added to ``simulated``
        in place (what ``eps-sim validate`` does: a sensor offset is no property of the car's files)."""
        found = {}
        for o in self.spec.outputs:
            if o.offset is None:
                gap = np.concatenate([self.segments[i].values[o.name][self.scored[i]] - sim[o.name][self.scored[i]]
                                      for sim, i in zip(simulated, which)])
                found[o.name] = float(gap.mean())
                for sim in simulated:
                    sim[o.name] = sim[o.name] + found[o.name]
        return found

    def residuals(self, simulated: Sequence[dict[str, np.ndarray]], which: Sequence[int]) -> np.ndarray:
        parts = []
        for sim, i in zip(simulated, which):
            segment, mask = self.segments[i], self.scored[i]
            for o in self.spec.outputs:
                parts.append(o.weight / self.scales[o.name] * (sim[o.name][mask] - segment.values[o.name][mask]))
        return np.concatenate(parts)

    def offset_columns(self, which: Sequence[int]) -> dict[int, np.ndarray]:
        """d residual / d offset for each fitted offset (by parameter index): weight / scale on its rows."""
        columns = {}
        for index, p in enumerate(self.parameters):
            if p.offset_of is None:
                continue
            rows = []
            for i in which:
                length = self.segments[i].steps + 1 - self.scored[i].start
                for o in self.spec.outputs:
                    rows.append(np.full(length, o.weight / self.scales[o.name] if o.name == p.offset_of else 0.0))
            columns[index] = np.concatenate(rows)
        return columns

    def output_rows(self, which: Sequence[int]) -> np.ndarray:
        """The output index of each residual row (for per-output residual variances)."""
        rows = []
        for i in which:
            length = self.segments[i].steps + 1 - self.scored[i].start
            for j, _ in enumerate(self.spec.outputs):
                rows.append(np.full(length, j))
        return np.concatenate(rows)

    def score(self, simulated: Sequence[dict[str, np.ndarray]], which: Sequence[int]) -> dict[str, dict[str, float]]:
        """Per output: rmse, nrmse, max_error, fit_percent over segments ``which`` (scored samples)."""
        out: dict[str, dict[str, float]] = {}
        for o in self.spec.outputs:
            errors = np.concatenate([sim[o.name][self.scored[i]] - self.segments[i].values[o.name][self.scored[i]]
                                     for sim, i in zip(simulated, which)])
            measured = np.concatenate([self.segments[i].values[o.name][self.scored[i]] for i in which])
            rmse = float(np.sqrt(np.mean(errors ** 2)))
            span = float(np.ptp(measured))
            spread = float(np.linalg.norm(measured - measured.mean()))
            out[o.name] = {"rmse": rmse, "nrmse": rmse / span if span > 0 else math.inf,
                           "max_error": float(np.abs(errors).max()),
                           "fit_percent": 100.0 * (1.0 - float(np.linalg.norm(errors)) / spread) if spread > 0 else -math.inf,
                           "unit": QUANTITIES[o.name].unit, "samples": int(errors.size)}
        return out


__all__ = ["FitProblem", "Parameter", "quantity_value"]
