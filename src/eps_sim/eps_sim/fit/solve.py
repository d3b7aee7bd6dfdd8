"""The fit: bounded nonlinear least squares over every train segment at once, then what the data determine.

The solver (scipy.optimize.least_squares, trust-region reflective, the spec's robust ``loss``) works
on each parameter in its own unit (:attr:`Parameter.scale`: |start|). The Jacobian is forward
differences of the replay, one simulation per file parameter (a relative step of
:data:`RELATIVE_STEP`, towards the inside of the bounds), and the exact column of a fitted offset.
``starts`` > 1 adds starts drawn log-uniformly (uniformly for a bound range through 0) inside the
bounds from ``seed``; the lowest cost wins.

Uncertainty at the solution, from the weighted Jacobian J and the residuals r: with each output's
residual variance s_j² (its mean r²), the covariance of the estimate is the sandwich
(JᵀJ)⁻¹ Jᵀ S J (JᵀJ)⁻¹ (S = diag s_j² by row), which is s²(JᵀJ)⁻¹ when every output fits
equally well. It assumes white residuals: a model error that is not white makes it optimistic; with a
robust loss it is that of the plain least squares at the solution (an approximation).

A parameter is *not determined* by the data when its column is (numerically) zero, when it lies in
a direction of J that the data do not see (singular value below :data:`RANK_TOLERANCE` of the
largest of the column-normalised J), or when its standard error exceeds :data:`UNDETERMINED_SE`
of its value; it is reported as such and not written as fitted. Correlations above
:data:`CORRELATION_WARNING` in magnitude are warned about.
"""
from __future__ import annotations

import math
import os
import signal
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Sequence

import numpy as np
from scipy.optimize import least_squares

from ..models.integrators import one_blas_thread
from ..procs import die_with_parent, usable_cpus
from .problem import FitProblem

RELATIVE_STEP = 1e-6
RANK_TOLERANCE = 1e-8
UNDETERMINED_SE = 0.5
CORRELATION_WARNING = 0.95


@dataclass
class FitResult:
    x_start: np.ndarray
    x: np.ndarray
    cost_start: float
    cost: float
    converged: bool
    message: str
    evaluations: int
    standard_errors: np.ndarray
    correlation: np.ndarray
    determined: list[bool]
    warnings: list[str]
    starts: list[dict[str, Any]] = field(default_factory=list)
    wall_time_s: float = 0.0


_WORKER_PROBLEM: FitProblem | None = None


def _start_worker(problem: FitProblem, parent: int) -> None:
    global _WORKER_PROBLEM
    _WORKER_PROBLEM = problem
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl-C is the parent's to handle (no worker tracebacks)
    die_with_parent(parent)                           # a killed fit leaves no worker behind
    one_blas_thread()


def train_residuals(problem: FitProblem, x: np.ndarray) -> np.ndarray:
    """The weighted residuals of the train segments at parameter values ``x`` (a diverging
    variant's non-finite values replaced by a large residual: a large cost, not a crash)."""
    r = problem.residuals(problem.simulate(x, problem.train), problem.train)
    return r if np.all(np.isfinite(r)) else np.where(np.isfinite(r), r, 1e6)


def _worker_residuals(x: np.ndarray) -> np.ndarray:
    assert _WORKER_PROBLEM is not None
    return train_residuals(_WORKER_PROBLEM, x)


class _Objective:
    """The residuals and the Jacobian in the solver's units z = x / scale, with the last evaluation
    kept; the Jacobian's perturbed replays run on ``pool`` (worker processes) if given."""

    def __init__(self, problem: FitProblem, on_evaluation: Callable[[int, float], None], pool: Any = None) -> None:
        self.problem = problem
        self.pool = pool
        self.scales = np.array([p.scale for p in problem.parameters])
        self.lows = np.array([p.low for p in problem.parameters])
        self.highs = np.array([p.high for p in problem.parameters])
        self.offsets = problem.offset_columns(problem.train)
        self.evaluations = 0
        self.on_evaluation = on_evaluation
        self._last: tuple[bytes, np.ndarray] | None = None
        self._columns: tuple[bytes, dict[int, np.ndarray]] = (b"", {})   # the Jacobian columns at one x

    def residuals_at(self, x: np.ndarray) -> np.ndarray:
        key = x.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        r = train_residuals(self.problem, x)
        self.evaluations += 1
        self._last = (key, r)
        self.on_evaluation(self.evaluations, 0.5 * float(r @ r))
        return r

    def jacobian(self, x: np.ndarray, which: Sequence[int]) -> np.ndarray:
        """d residual / d z of the parameters ``which`` at ``x`` (z = x / scale)."""
        base = self.residuals_at(x)
        key = x.tobytes()
        if self._columns[0] != key:       # the solver asks again at its start and at its solution
            self._columns = (key, {})
        columns = self._columns[1]
        shifted, steps = [], []
        for index in which:
            if index in columns:
                continue
            if index in self.offsets:
                columns[index] = self.offsets[index] * self.scales[index]
                continue
            h = RELATIVE_STEP * max(abs(x[index]), self.scales[index])
            if x[index] + h > self.highs[index]:
                h = -h                                   # towards the inside of the bounds
            point = x.copy()
            point[index] += h
            shifted.append((index, point))
            steps.append(h)
        points = [point for _, point in shifted]
        replayed = None
        if self.pool is not None and len(points) > 1:
            try:
                replayed = list(self.pool.map(_worker_residuals, points))
            except BrokenProcessPool:             # a worker died (killed, out of memory): go on without them
                print("eps-sim fit: a worker process died; the fit goes on in this process", file=sys.stderr)
                self.pool = None
        if replayed is None:
            replayed = [train_residuals(self.problem, point) for point in points]
        for (index, _), h, r in zip(shifted, steps, replayed):
            columns[index] = (r - base) / h * self.scales[index]
        self.evaluations += len(points)
        return np.column_stack([columns[i] for i in which])


def _starts(problem: FitProblem, count: int, seed: int) -> list[np.ndarray]:
    first = np.array([p.start for p in problem.parameters])
    rng = np.random.default_rng(seed)
    out = [first]
    for _ in range(count - 1):
        point = []
        for p in problem.parameters:
            if p.low > 0:
                point.append(math.exp(rng.uniform(math.log(p.low), math.log(p.high))))
            elif p.high < 0:
                point.append(-math.exp(rng.uniform(math.log(-p.high), math.log(-p.low))))
            else:
                point.append(rng.uniform(p.low, p.high))
        out.append(np.array(point))
    return out


def uncertainty(problem: FitProblem, jacobian_z: np.ndarray, residuals: np.ndarray, x: np.ndarray,
                scales: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[bool], list[str]]:
    """(standard errors, correlation, determined?, warnings) at the solution (the module docstring)."""
    names = [p.name for p in problem.parameters]
    J = jacobian_z / scales                              # d r / d x
    n = J.shape[1]
    norms = np.linalg.norm(J, axis=0)
    warnings: list[str] = []
    determined = [True] * n
    zero = norms <= 1e-12 * max(float(norms.max()), 1e-300)
    for i in np.flatnonzero(zero):
        determined[i] = False
        warnings.append(f"{names[i]}: no effect on the compared outputs (its Jacobian column is zero): not determined")
    live = np.flatnonzero(~zero)
    standard_errors = np.full(n, math.inf)
    correlation = np.full((n, n), math.nan)
    if live.size:
        Jn = J[:, live] / norms[live]
        _, singular, vt = np.linalg.svd(Jn, full_matrices=False)
        weak = singular < RANK_TOLERANCE * singular[0]
        for k in np.flatnonzero(weak):
            members = [live[i] for i in np.flatnonzero(np.abs(vt[k]) > 0.1)]
            for i in members:
                determined[i] = False
            warnings.append("not determined: the data do not see the combination of "
                            + ", ".join(names[i] for i in members)
                            + f" (singular value {singular[k] / singular[0]:.1e} of the largest)")
        rows = problem.output_rows(problem.train)
        variance = np.zeros_like(residuals)
        for j in range(len(problem.spec.outputs)):
            on = rows == j
            variance[on] = float(np.mean(residuals[on] ** 2)) if on.any() else 0.0
        inner = np.linalg.pinv(Jn.T @ Jn, rcond=RANK_TOLERANCE ** 2)   # over the directions the data see
        meat = Jn.T @ (Jn * variance[:, None])
        cov_n = inner @ meat @ inner
        cov = cov_n / np.outer(norms[live], norms[live])
        se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        standard_errors[live] = se
        with np.errstate(invalid="ignore", divide="ignore"):
            corr = cov / np.outer(se, se)
        for a, i in enumerate(live):
            for b, j in enumerate(live):
                correlation[i, j] = corr[a, b]
    for i, p in enumerate(problem.parameters):
        if determined[i] and p.offset_of is None and standard_errors[i] > UNDETERMINED_SE * max(abs(x[i]), 1e-300):
            determined[i] = False
            warnings.append(f"{p.name}: standard error {standard_errors[i]:.3g} {p.unit} is "
                            f"{standard_errors[i] / max(abs(x[i]), 1e-300):.0%} of the value: not determined")
    for i in range(n):
        for j in range(i + 1, n):
            if determined[i] and determined[j] and abs(correlation[i, j]) > CORRELATION_WARNING:
                warnings.append(f"{names[i]} and {names[j]} are correlated ({correlation[i, j]:+.3f}): the data "
                                f"determine them mostly together")
    return standard_errors, correlation, determined, warnings


def fit(problem: FitProblem, on_evaluation: Callable[[int, float], None] = lambda n, cost: None,
        jobs: int | None = None) -> FitResult:
    """Fit ``problem`` (see the module docstring); the result says whether the solver converged.
    ``jobs``: worker processes for the Jacobian's replays (default: the CPUs; 1: none)."""
    jobs = usable_cpus() if jobs is None else jobs
    simulated_columns = sum(p.offset_of is None for p in problem.parameters)
    if jobs > 1 and simulated_columns > 1:
        with ProcessPoolExecutor(max_workers=min(jobs, simulated_columns), initializer=_start_worker,
                                 initargs=(problem, os.getpid())) as pool:
            return _fit(problem, on_evaluation, pool)
    return _fit(problem, on_evaluation, None)


def _fit(problem: FitProblem, on_evaluation: Callable[[int, float], None], pool: Any) -> FitResult:
    solver = problem.spec.solver
    started = time.perf_counter()
    objective = _Objective(problem, on_evaluation, pool)
    scales = objective.scales
    lower, upper = objective.lows / scales, objective.highs / scales
    x_start = np.array([p.start for p in problem.parameters])
    r_start = objective.residuals_at(x_start)
    cost_start = 0.5 * float(r_start @ r_start)
    # a parameter without effect at the start (a zero Jacobian column) stays at its start: the solver's
    # scaling cannot take a zero column (it crawls), and the data say nothing about it
    everything = list(range(len(problem.parameters)))
    first = objective.jacobian(x_start, everything)
    norms = np.linalg.norm(first, axis=0)
    free = [i for i in everything if norms[i] > 1e-12 * max(float(norms.max()), 1e-300)]
    best: Optional[Any] = None
    starts = []
    for start in _starts(problem, solver.starts, solver.seed):
        before = objective.evaluations
        point = x_start.copy()

        def expand(z: np.ndarray) -> np.ndarray:
            point[free] = z * scales[free]
            return point.copy()

        result = least_squares(lambda z: objective.residuals_at(expand(z)), start[free] / scales[free],
                               jac=lambda z: objective.jacobian(expand(z), free),
                               bounds=(lower[free], upper[free]), method="trf", loss=solver.loss,
                               f_scale=solver.f_scale, max_nfev=solver.max_evaluations, x_scale="jac",
                               xtol=solver.tolerance, ftol=solver.tolerance, gtol=solver.tolerance)
        x = expand(result.x)
        r = objective.residuals_at(x)
        cost = 0.5 * float(r @ r)
        starts.append({"start": [float(v) for v in start], "x": [float(v) for v in x], "cost": cost,
                       "converged": bool(result.status > 0), "message": str(result.message),
                       "evaluations": objective.evaluations - before})
        if best is None or cost < best[1]:
            best = (result, cost, x, r)
    assert best is not None
    result, cost, x, r = best
    jacobian = objective.jacobian(x, everything)
    se, corr, determined, warnings = uncertainty(problem, jacobian, r, x, scales)
    return FitResult(x_start=x_start, x=x, cost_start=cost_start, cost=cost, converged=bool(result.status > 0),
                     message=str(result.message), evaluations=objective.evaluations, standard_errors=se,
                     correlation=corr, determined=determined, warnings=warnings, starts=starts,
                     wall_time_s=time.perf_counter() - started)


__all__ = ["FitResult", "fit", "uncertainty"]
