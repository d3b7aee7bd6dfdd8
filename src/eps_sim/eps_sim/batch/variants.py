"""Many variants of a scenario at once: the parts' own step code, run on arrays of variants.

A sweep's variants differ in parameter values, not in structure. :func:`array_copy` takes the
parts of V variants, built as for a single run, and makes one copy of them whose numbers are
numpy arrays with one entry per variant (a number all variants share stays a float); the step
code that runs a single variant then runs all V at once, element by element: the same
statement of each model, not a second one (the few spellings that differ between a float and an
array go through eps_sim.models.ops). Element-wise float64 arithmetic is IEEE arithmetic, so a
variant's trajectory equals its single run's to rounding of the library functions (np.cos for
math.cos...): within 1e-12 relative, tested.

What the array copy cannot run raises on the first step, since numpy refuses to take an array
of several variants as one truth value (``if x > 0``), as a float (``math.tanh``) or as an index:
e.g. a path-following driver, a speed that changes during the run, RK4 sub-step counts that
differ (Coulomb friction, the nonlinear bodies), or a manoeuvre whose timing differs between the
variants. (The nonlinear bodies on brush, MF 5.2 and MF 6.1 tyres do run as arrays.)
:class:`VariantEngine` then reports :class:`NotVectorisable`; the sweep runs those variants one
by one instead (eps_sim.sweep.run), so the table is the same either way.
"""
from __future__ import annotations

import time
import types
from pathlib import PurePath
from typing import Any, Sequence

import numpy as np

from ..models.ops import ARRAY, SCALAR
from ..models.vehicle.body import VehicleBody, preparation_deferred
from ..parts.wiring import WIRING, compile_gather
from ..scenario import Scenario
from .engine import (PART_CLASSES, PARTS, Trajectory, build_parts, output_holder, signal_names, step_times,
                     unread_inputs)

NUMBERS = (float, int, bool, np.floating, np.integer, np.bool_)
#: The body's pose: the vehicle outputs its array form may leave out when nobody reads them.
POSE = ("x", "y", "psi")
#: Values compared, never copied: equal in every variant, or the variants cannot share a step.
IMMUTABLE = (str, bytes, type(None), type, types.FunctionType, types.BuiltinFunctionType, types.ModuleType,
             PurePath, frozenset, range)


class NotVectorisable(Exception):
    """These variants cannot run as one array copy (why: the message); run them one by one."""


def array_copy(variants: Sequence[Any]) -> Any:
    """One copy of ``variants`` (equal in structure: one object per variant) holding arrays.

    Numbers equal in all variants stay as they are, differing ones become an array over variants
    (a tuple of numbers: shape (n, V)); objects are copied attribute by attribute (their
    ``FRESH_IN_ARRAY_COPY`` attributes, caches, start empty), bound methods are bound to the copy
    of their object (to the owner's ``ARRAY_FORMS[name]`` where it names one: the same model, applied
to arrays in fewer numpy operations), an ops attribute (eps_sim.models.ops.SCALAR) becomes ARRAY. Raises
    :class:`NotVectorisable` where the variants differ in structure.
    """
    return _copy(list(variants), {}, "parts")


def _copy(values: list, memo: dict, where: str) -> Any:
    first = values[0]
    if first is SCALAR:
        return ARRAY
    kind = type(first)
    if any(type(v) is not kind for v in values):
        raise NotVectorisable(f"{where}: differs in type between the variants")
    if isinstance(first, NUMBERS):
        if all(v == first for v in values):
            return first
        return np.array(values)
    if isinstance(first, IMMUTABLE):
        if all(v is first or v == first for v in values):
            return first
        raise NotVectorisable(f"{where}: differs between the variants ({first!r}, ...)")
    key = tuple(map(id, values))
    if key in memo:
        return memo[key]
    if kind is tuple or kind is list:
        if any(len(v) != len(first) for v in values):
            raise NotVectorisable(f"{where}: differs in length between the variants")
        if all(v == first for v in values) and all(isinstance(x, NUMBERS + IMMUTABLE) for x in first):
            return first
        try:
            numbers = np.array(values, dtype=float)
        except (TypeError, ValueError):
            copied = kind(_copy([v[i] for v in values], memo, f"{where}[{i}]") for i in range(len(first)))
        else:
            # the variant axis last: row j is entry j of every variant, contiguous (a step reads rows whole;
            # strided, the 3-DOF body's step took 1.3x as long)
            copied = np.ascontiguousarray(np.moveaxis(numbers, 0, -1))
        memo[key] = copied
        return copied
    if kind is dict:
        if all(v == first for v in values):
            return dict(first)
        raise NotVectorisable(f"{where}: a mapping that differs between the variants")
    if isinstance(first, np.ndarray):
        if all(v.shape == first.shape and np.array_equal(v, first) for v in values):
            return first.copy()
        return np.ascontiguousarray(np.stack(values, axis=-1))
    if isinstance(first, types.MethodType):
        if any(v.__func__ is not first.__func__ for v in values):
            raise NotVectorisable(f"{where}: a different step variant in some variants")
        owner = type(first.__self__)
        function = first.__func__
        array_form = getattr(owner, "ARRAY_FORMS", {}).get(function.__name__)
        if array_form is not None:     # the owner's form of this method for arrays of variants
            function = getattr(owner, array_form)
        return types.MethodType(function, _copy([v.__self__ for v in values], memo, where))
    copied = object.__new__(kind)
    memo[key] = copied
    fresh = getattr(kind, "FRESH_IN_ARRAY_COPY", ())
    for name in _attribute_names(first):
        try:
            attributes = [getattr(v, name) for v in values]
        except AttributeError:
            continue   # a slot not set
        value = type(attributes[0])() if name in fresh else _copy(attributes, memo, f"{where}.{name}")
        object.__setattr__(copied, name, value)
    return copied


def _attribute_names(obj: Any) -> list[str]:
    names = list(getattr(obj, "__dict__", ()))
    for cls in type(obj).__mro__:
        slots = cls.__dict__.get("__slots__", ())
        names += [slots] if isinstance(slots, str) else [n for n in slots if n not in ("__dict__", "__weakref__")]
    return names


class VariantEngine:
    """The batch engine for V variants of one structure at once (see the module docstring).

    ``run()`` returns one :class:`~eps_sim.batch.engine.Trajectory` per variant, in order; its
    ``wall_time_s`` is the run's wall time over V. Raises :class:`NotVectorisable` when the
    variants cannot run as one array copy, and a variant's own error (a refused parameter) as a
    single run would: the caller then runs the variants one by one.
    """

    #: Steps whose rows are gathered before they go into the log: one 64-byte cache line of each
    #: (signal, variant) row of the log.
    STAGED_STEPS = 8

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        if not scenarios:
            raise ValueError("no variants")
        self.scenarios = list(scenarios)
        if any(s.faults for s in self.scenarios):
            raise NotVectorisable("faults (eps_sim.faults): their bus and power stage run on floats")
        timings = {(s.timing.dt_ns, s.timing.steps) for s in self.scenarios}
        if len(timings) != 1:
            raise NotVectorisable("the variants differ in dt or duration")
        self.steps = self.scenarios[0].timing.steps
        with preparation_deferred() as pending:   # the linear bodies' linearisations: all at once, below
            variants = [build_parts(s) for s in self.scenarios]
        VehicleBody.prepare_together(pending, array_copy)
        if any(controller.supervisor is not None for _, controller, _, _ in variants):
            raise NotVectorisable("supervision (eps_sim.control.supervision): its monitors run on floats")
        if any(vehicle.longitudinal is not None for _, _, _, vehicle in variants):
            raise NotVectorisable("the longitudinal DOF (driver.longitudinal): each variant's speed is its own "
                                  "state, and the models' set-up per speed runs on floats")
        self.parts = array_copy(variants) if len(variants) > 1 else variants[0]
        driver, controller, plant, vehicle = self.parts
        unread = unread_inputs(driver, controller, plant, vehicle)
        self._gather = compile_gather(driver.mode, unread=unread)
        # the vehicle's outputs the gather copies into some part's input (``psi@quaternion`` reads psi)
        self._vehicle_outputs_read = {attr.split("@")[0] for dst, slot, src, attr in WIRING
                                      if src == "vehicle" and slot not in unread.get(dst, ())}
        holders = [output_holder(part, name) for name, part in zip(PARTS, self.parts)]
        self._outputs = [(holder, output) for holder, cls in zip(holders, PART_CLASSES) for output in cls.OUTPUTS]
        self._outputs_names = signal_names()
        self.diverged: list[int] = []

    def run(self, signals: Sequence[str] | None = None, log: np.ndarray | None = None) -> list[Trajectory]:
        """Run every variant; each trajectory holds ``signals`` (``part.output`` names, default
        all of them). ``log`` (optional): a float64 buffer of shape (signals, V, steps + 1) to log
        into (the trajectories are views of it, each signal of a variant contiguous: its analysis
        reads it several times), e.g. the last run's, whose memory is already mapped (a fresh one
        costs a page fault per 4 KiB on its first write). Afterwards ``diverged`` lists the variants
        whose final state is not finite (NaN or inf; their run alone raises
        :class:`~eps_sim.batch.engine.Diverged`, naming the step)."""
        scenario = self.scenarios[0]
        n = scenario.timing.steps
        count = len(self.scenarios)
        names = signal_names()
        wanted = names if signals is None else list(signals)
        unknown = sorted(set(wanted) - set(names))
        if unknown:
            raise ValueError(f"no such signal: {unknown[0]} (the signals are {', '.join(names)})")
        outputs = [self._outputs[names.index(name)] for name in wanted]
        shape = (len(outputs), count, n + 1)
        if log is None:
            log = np.empty(shape)
        elif log.shape != shape or log.dtype != np.float64:
            raise ValueError(f"log buffer has shape {log.shape} {log.dtype}; needs {shape} float64")
        parts = self.parts
        # the pose nobody reads is not computed (the body's array form): not logged, and no part's input
        parts[3].body.pose_wanted = any(output in self._vehicle_outputs_read or f"vehicle.{output}" in wanted
                                        for output in POSE)
        steps = [part.step for part in parts]
        gather = self._gather
        # rows of STAGED_STEPS steps at a time in a small buffer, then into the log a cache line per
        # (signal, variant): writing each step's row straight into the log touches one cache line
        # per value, 3x the time (docs/SWEEPS.md)
        stage = np.empty((self.STAGED_STEPS, len(outputs), count))
        staged_from = 0
        started = time.perf_counter()
        try:
            for k in range(0, n + 1):
                if k:
                    gather(*parts)
                    for step in steps:
                        step(k)
                row = k - staged_from
                self._record(stage[row], outputs)
                if row == self.STAGED_STEPS - 1 or k == n:
                    log[:, :, staged_from:k + 1] = stage[:row + 1].transpose(1, 2, 0)
                    staged_from = k + 1
        except (TypeError, ValueError, IndexError) as exc:
            if count == 1:
                raise
            raise NotVectorisable(f"{type(exc).__name__}: {exc}") from exc
        wall = (time.perf_counter() - started) / count
        _, _, plant, vehicle = parts
        finite = np.ones(count, dtype=bool)
        for value in (*plant.column.state, *vehicle.body.state):
            finite &= np.isfinite(value)
        self.diverged = [int(v) for v in np.flatnonzero(~finite)]
        t = step_times(scenario, n)
        return [Trajectory(s.name, s.timing.dt, t, {name: log[i, v] for i, name in enumerate(wanted)}, wall)
                for v, s in enumerate(self.scenarios)]

    @staticmethod
    def _record(row: np.ndarray, outputs: list) -> None:
        for i, (holder, name) in enumerate(outputs):
            row[i] = getattr(holder, name)


__all__ = ["NotVectorisable", "VariantEngine", "array_copy"]
