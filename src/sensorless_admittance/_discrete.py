"""Exact discretisation of small linear time-invariant systems.

Used by the linear observers and the admittance filter: over one sampling
period ``h`` the continuous system ``ẏ = L y + B u(t)`` is solved exactly for
inputs that are piecewise constant (zero-order hold, ZOH) or piecewise linear
(first-order hold, FOH). The result is stable for every ``h`` whenever ``L``
is Hurwitz, unlike forward Euler, whose accuracy degrades as ``|λ| h`` grows.
"""

from __future__ import annotations

import numpy as np


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series.

    Meant for the small (≤ 20 x 20), well-scaled matrices of this library:
    the argument is scaled to norm ≤ 1/2, where 20 Taylor terms are exact to
    machine precision, then squared back.
    """
    a = np.asarray(a, dtype=float)
    norm = np.abs(a).sum(axis=1).max() if a.size else 0.0
    squarings = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    scaled = a / 2.0**squarings
    result = np.eye(a.shape[0])
    term = np.eye(a.shape[0])
    for k in range(1, 21):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def zoh(lin: np.ndarray, inp: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretisation: ``y_{k+1} = Φ y_k + Γ u_k`` for ``ẏ = L y + B u``."""
    n, m = inp.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = lin
    aug[:n, n:] = inp
    e = expm(aug * h)
    return e[:n, :n], e[:n, n:]


def foh_zoh(
    lin: np.ndarray, b_foh: np.ndarray, b_zoh: np.ndarray, h: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Discretise ``ẏ = L y + b_foh x(t) + b_zoh a`` with ``x`` piecewise linear.

    ``x`` goes linearly from ``x_k`` to ``x_{k+1}`` over the period and ``a``
    is held. Returns ``(Φ, Γ_prev, Γ_next, Γ_a)`` with

        y_{k+1} = Φ y_k + Γ_prev x_k + Γ_next x_{k+1} + Γ_a a_k

    (vectors ``b_foh`` and ``b_zoh`` of length n; the Γ are vectors too).
    """
    n = lin.shape[0]
    aug = np.zeros((n + 3, n + 3))
    aug[:n, :n] = lin
    aug[:n, n] = b_foh
    aug[n, n + 1] = 1.0  # x' = slope
    aug[:n, n + 2] = b_zoh
    e = expm(aug * h)
    phi = e[:n, :n]
    g_x, g_slope, g_a = e[:n, n], e[:n, n + 1], e[:n, n + 2]
    return phi, g_x - g_slope / h, g_slope / h, g_a
