"""Fixed-step integration for real-time stepping, and exact discretisation of linear models.

The nodes and the batch engine call these same functions once per lockstep step, so a
trajectory does not depend on where the model runs. Both are deterministic: no adaptive
step, no tolerance-driven branching.

* :func:`rk4_step` — classic 4th-order Runge–Kutta for ``x' = f(x, u)`` with ``u`` held
  constant over the step (zero-order hold, the lockstep contract); :func:`rk4_sequence_step` the
  same for ``x' = f(t, x)`` on a plain sequence (the models' stepping with friction or nonlinear
  tyres).
* :func:`zoh_discretise` — the exact discretisation ``x[k+1] = Ad x[k] + Bd u[k]`` of
  ``x' = A x + B u`` under a zero-order hold, via one matrix exponential of the augmented
  matrix (Van Loan). Cheaper than RK4 per step and exact for any dt.
"""
from __future__ import annotations

from typing import Any, Callable, Sequence, TypeVar

import numpy as np

Vec = TypeVar("Vec")


def rk4_step(f: Callable[..., Vec], x: Vec, dt: float, *args: object) -> Vec:
    """One RK4 step of ``x' = f(x, *args)`` with ``args`` held over the step.

    ``x`` may be a numpy array or anything ``f`` accepts that supports ``+`` and scalar
    ``*`` (numpy arrays are the usual case).
    """
    k1 = f(x, *args)
    k2 = f(x + (0.5 * dt) * k1, *args)  # type: ignore[operator]
    k3 = f(x + (0.5 * dt) * k2, *args)  # type: ignore[operator]
    k4 = f(x + dt * k3, *args)  # type: ignore[operator]
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)  # type: ignore[operator]


def rk4_sequence_step(f: Callable[[float, Sequence[Any]], Sequence[Any]], t: float, x: Sequence[Any],
                      h: float) -> list[Any]:
    """One classic RK4 step of ``x' = f(t, x)`` from t to t + h, for ``x`` a plain sequence of numbers
    (element-wise: no vector type needed, so the entries may as well be arrays of variants)."""
    half = 0.5 * h
    k1 = f(t, x)
    k2 = f(t + half, [xi + half * ki for xi, ki in zip(x, k1)])
    k3 = f(t + half, [xi + half * ki for xi, ki in zip(x, k2)])
    k4 = f(t + h, [xi + h * ki for xi, ki in zip(x, k3)])
    sixth = h / 6.0
    return [xi + sixth * (a + 2.0 * (b + c) + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4)]


_BLAS_LIMITED = False


def one_blas_thread() -> None:
    """Limit BLAS (OpenBLAS, under scipy's matrix exponentials) to one thread in this process, once.
    The simulator's matrices have a few rows: BLAS threads only cost wake-ups, and on a busy machine
    their spinning made one 5x5 ``expm`` take 3.6 ms instead of 0.07 ms (a linear body whose speed
    changes takes one a step: docs/SWEEPS.md, README "Speed"). eps-sim's commands and workers call it;
    a program importing eps_sim decides for itself."""
    global _BLAS_LIMITED
    if not _BLAS_LIMITED:
        import scipy.linalg  # noqa: F401 - threadpoolctl limits the libraries loaded: scipy's own OpenBLAS too
        from threadpoolctl import threadpool_limits
        threadpool_limits(limits=1, user_api="blas")
        _BLAS_LIMITED = True


def zoh_discretise(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation: ``Ad = e^{A dt}``, ``Bd = (∫_0^dt e^{A s} ds) B``; ``a`` (..., n, n) and
    ``b`` (..., n, m) or (..., n) may be stacks of systems (scipy's expm of a stack: each system's own
    matrices, the same floats as one at a time)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if b.ndim == a.ndim - 1:
        b = b[..., None]
    if a.ndim < 2 or b.ndim != a.ndim or a.shape[-2] != a.shape[-1] or b.shape[:-1] != a.shape[:-1]:
        raise ValueError(f"shape mismatch: A {a.shape}, B {b.shape}")
    n, m = a.shape[-1], b.shape[-1]
    if not dt > 0:
        raise ValueError(f"dt must be > 0 s (got {dt!r})")
    aug = np.zeros(a.shape[:-2] + (n + m, n + m))
    aug[..., :n, :n] = a
    aug[..., :n, n:] = b
    from scipy.linalg import expm   # here: scipy.linalg costs every node process ~0.35 s of start-up
    with np.errstate(over="ignore", invalid="ignore"):   # a model too stiff for floats: inf/NaN, which the run reports
        phi = expm(aug * dt)
    return phi[..., :n, :n].copy(), phi[..., :n, n:].copy()
