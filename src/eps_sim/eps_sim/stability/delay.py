"""Padé approximant of the controller's sampling delay, as a state-space block.

The lockstep (eps_sim.parts) applies a motor command computed from the step-(k-1) samples over
step k+1 through a zero-order hold: one period of transport delay plus, on average, half a
period of hold, ``tau = 1.5 dt`` (docs/STABILITY.md). In the continuous model that delay is
``exp(-s tau)``; the (n, n) Padé approximant

    exp(-s tau) ~ P_n(-s tau) / P_n(s tau),   P_n(x) = sum_k (2n-k)! n! / ((2n)! k! (n-k)!) x^k

is all-pass (|H(jw)| = 1) and matches the phase -w tau to order (w tau)^(2n+1). It is built in
the scaled variable x = s tau (well-conditioned coefficients) and the time axis is then rescaled:
``A = A_x / tau``, ``B = B_x / tau``.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.signal import tf2ss


def pade_coefficients(order: int) -> np.ndarray:
    """Coefficients of P_n(x), lowest power first (P_n(0) = 1)."""
    n = order
    return np.array([math.factorial(2 * n - k) * math.factorial(n)
                     / (math.factorial(2 * n) * math.factorial(k) * math.factorial(n - k)) for k in range(n + 1)])


def pade_delay(tau: float, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of the (order, order) Padé approximant of a delay tau (s): y = exp(-s tau) u."""
    if not (math.isfinite(tau) and tau > 0.0):
        raise ValueError(f"a Padé delay needs tau > 0 s (got {tau!r})")
    if order < 1:
        raise ValueError(f"Padé order must be >= 1 (got {order!r})")
    p = pade_coefficients(order)
    signs = np.array([(-1.0) ** k for k in range(order + 1)])
    numerator = (p * signs)[::-1]   # highest power first: P_n(-x)
    denominator = p[::-1]           # P_n(x)
    a, b, c, d = tf2ss(numerator, denominator)
    return a / tau, b / tau, c, d


__all__ = ["pade_coefficients", "pade_delay"]
