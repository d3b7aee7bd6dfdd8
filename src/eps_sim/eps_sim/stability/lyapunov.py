"""Two quadratic Lyapunov tests of the linearised car: the seed's V = ½ Σ x_i² and the exact one.

(a) Seed 001 §2 eq. (2.3)–(2.4): V = ½ xᵀx, so along x' = A x, V' = xᵀ B x with
    B = sym(A) = (A + Aᵀ)/2. If B is negative definite (Sylvester: the leading principal minors
    S_k alternate in sign, (-1)^k S_k > 0) the origin is asymptotically stable. The test is only
    sufficient: it can certify, never refute. It depends on the units of the states (scaling
    x -> D x changes sym(A) but not the eigenvalues), and it can never certify a model written in
    positions and rates: a position row of A has A_ii = 0 (theta' = omega), so B_ii = 0 and B is
    at best semi-definite — which in seed 001 is the case "K_s = J_h" (a stiffness equal to an
    inertia, i.e. an identity that only holds in one set of units).
    For a discrete model x_k = M x_{k-1} the same V gives ΔV = ½ xᵀ(MᵀM - I)x: certified iff
    the spectral norm ‖M‖₂ < 1.

(b) The exact quadratic Lyapunov function: solve Aᵀ P + P A = -Q (Q = I) with
    scipy.linalg.solve_continuous_lyapunov (discrete: Mᵀ P M - P = -Q with
    solve_discrete_lyapunov). For Q > 0 the solution P is positive definite iff A is Hurwitz
    (|z| < 1), so (b) certifies exactly the stable speeds; near the margin P grows without bound.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_lyapunov, solve_discrete_lyapunov

from .model import LinearModel


@dataclass(frozen=True)
class SeedLyapunovResult:
    """Test (a) with V = ½ Σ x² (seed 001 eq. 2.3–2.4)."""

    certified: bool                     #: B negative definite: V' < 0 for every x != 0
    semidefinite: bool                  #: B negative semi-definite (V' <= 0), largest eigenvalue ~ 0
    largest_eigenvalue: float           #: of B (continuous) or of MᵀM - I (discrete)
    leading_minors: tuple[float, ...]   #: S_1 .. S_n of B (seed 001 §2; continuous only)
    zero_diagonal_states: tuple[str, ...]  #: states with B_ii = 0: B cannot be negative definite

    def to_dict(self) -> dict[str, object]:
        return {"certified": self.certified, "semidefinite": self.semidefinite,
                "largest_eigenvalue": self.largest_eigenvalue, "leading_minors": list(self.leading_minors),
                "zero_diagonal_states": list(self.zero_diagonal_states)}


@dataclass(frozen=True)
class ExactLyapunovResult:
    """Test (b): P from the Lyapunov equation with Q = I."""

    certified: bool             #: P symmetric positive definite (and the equation solved)
    smallest_eigenvalue: float  #: of P
    largest_eigenvalue: float   #: of P (grows without bound towards the stability margin)
    residual: float             #: residual of the Lyapunov equation relative to the size of its terms

    def to_dict(self) -> dict[str, object]:
        return {"certified": self.certified, "smallest_eigenvalue": self.smallest_eigenvalue,
                "largest_eigenvalue": self.largest_eigenvalue, "residual": self.residual}


def symmetric_part(matrix: np.ndarray) -> np.ndarray:
    """B = (A + Aᵀ)/2 (seed 001 eq. 2.4: V' = xᵀ B x for V = ½ xᵀx)."""
    return 0.5 * (matrix + matrix.T)


def leading_principal_minors(matrix: np.ndarray) -> tuple[float, ...]:
    """S_k = det(B[:k, :k]), k = 1..n (the seed's 顺序主子式)."""
    return tuple(float(np.linalg.det(matrix[:k, :k])) for k in range(1, matrix.shape[0] + 1))


def seed_lyapunov_test(model: LinearModel, tolerance: float = 1e-12) -> SeedLyapunovResult:
    """Test (a): is V = ½ Σ x² a Lyapunov function of ``model`` (module docstring)?

    Certification uses the eigenvalues of the symmetric matrix (robust); the leading principal
    minors are reported as the seed computes them. ``tolerance`` is relative to ‖B‖.
    """
    a = model.matrix
    if model.time_domain == "discrete":
        b = a.T @ a - np.eye(a.shape[0])
        minors: tuple[float, ...] = ()
    else:
        b = symmetric_part(a)
        minors = leading_principal_minors(b)
    eigenvalues = np.linalg.eigvalsh(b)
    scale = max(float(np.max(np.abs(b))), 1e-300)
    largest = float(eigenvalues[-1])
    zero_diagonal = tuple(name for name, d in zip(model.state_names, np.diag(b)) if abs(d) <= tolerance * scale)
    return SeedLyapunovResult(certified=largest < -tolerance * scale, semidefinite=largest <= tolerance * scale,
                              largest_eigenvalue=largest, leading_minors=minors, zero_diagonal_states=zero_diagonal)


def exact_lyapunov_test(model: LinearModel, q: np.ndarray | None = None) -> ExactLyapunovResult:
    """Test (b): solve for P and check it is positive definite (module docstring)."""
    a = model.matrix
    n = a.shape[0]
    q = np.eye(n) if q is None else np.asarray(q, dtype=float)
    try:
        if model.time_domain == "discrete":
            p = solve_discrete_lyapunov(a.T, q)           # Mᵀ P M - P + Q = 0
            residual = a.T @ p @ a - p + q
        else:
            p = solve_continuous_lyapunov(a.T, -q)         # Aᵀ P + P A = -Q
            residual = a.T @ p + p @ a + q
    except (np.linalg.LinAlgError, ValueError):
        return ExactLyapunovResult(False, float("nan"), float("nan"), float("inf"))
    if not np.all(np.isfinite(p)):
        return ExactLyapunovResult(False, float("nan"), float("nan"), float("inf"))
    p = 0.5 * (p + p.T)
    eigenvalues = np.linalg.eigvalsh(p)
    scale = 2.0 * float(np.max(np.abs(a))) * float(np.max(np.abs(p))) + float(np.max(np.abs(q)))
    if model.time_domain == "discrete":
        scale = float(np.max(np.abs(a))) ** 2 * float(np.max(np.abs(p))) + float(np.max(np.abs(p))) + float(
            np.max(np.abs(q)))
    relative = float(np.max(np.abs(residual)) / scale)
    certified = bool(eigenvalues[0] > 0.0 and relative < 1e-8)
    return ExactLyapunovResult(certified, float(eigenvalues[0]), float(eigenvalues[-1]), relative)


__all__ = ["ExactLyapunovResult", "SeedLyapunovResult", "exact_lyapunov_test", "leading_principal_minors",
           "seed_lyapunov_test", "symmetric_part"]
