"""Observers whose correction is linear in ``x1 − x̂1``, identical per joint (the paper's, the ESO).

Per joint, internal state ``y`` (order k) follows

    ẏ = L y + b_x x1(t) + b_a a,       [x̂2, d̂] = H [y; x1]

discretised exactly with the measured ``x1`` interpolated linearly between
samples (first-order hold) and ``a`` held (zero-order hold): stable for every
``ω·dt`` (the eigenvalues of L are all ``−ω``), with an accuracy that does not
depend on Euler-type truncation.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import Any, NamedTuple

import numpy as np

from .._discrete import foh_zoh
from .._jit import layout, take2
from .._validation import positive_real
from ..robot import RobotModel
from .base import Observer, observer_residual, observer_update, torque_of_disturbance


class LinearParams(NamedTuple):
    """The discretised observer: ``[y⁺] = gain [y; x_prev; x_new; a]``, ``[x̂2, d̂] = out [...]``.

    Attributes:
        gain: (k x k+3).
        out: (2 x k+3).
    """

    gain: np.ndarray
    out: np.ndarray


class LinearState(NamedTuple):
    """Per joint (columns): ``[y (k rows); x_prev; x_new; a]``, and a scratch row.

    Attributes:
        buf: (k+3 x n).
        y: Scratch (1 x k).
    """

    buf: np.ndarray
    y: np.ndarray


@layout
def linear_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, n: int, order: int
) -> tuple[LinearParams, LinearState, int, int]:
    """The records of a linear observer of order ``order`` in the step's buffers."""
    gain, ob = take2(B, ob, order, order + 3)
    out, ob = take2(B, ob, 2, order + 3)
    buf, ob = take2(B, ob, order + 3, n)
    y, ob = take2(B, ob, 1, order)
    return LinearParams(gain, out), LinearState(buf, y), ob, oi


@observer_update.register(LinearParams)
def linear_update(
    op: LinearParams,
    os: LinearState,
    q: np.ndarray,
    acc: np.ndarray,
    v: np.ndarray,
    dist: np.ndarray,
) -> None:
    """One period: ``y ← gain [y; x_prev; q; a]``, then ``[x̂2, d̂] = out [y; ·; q; ·]``."""
    buf, gain, out, y = os.buf, op.gain, op.out, os.y[0]
    order = gain.shape[0]
    for j in range(v.size):
        buf[order + 1, j] = q[j]
        buf[order + 2, j] = acc[j]
    for j in range(v.size):  # y ← gain @ buf, per joint (column)
        for r in range(order):
            s = 0.0
            for c in range(order + 3):
                s += gain[r, c] * buf[c, j]
            y[r] = s
        for r in range(order):
            buf[r, j] = y[r]
        x2 = 0.0
        d = 0.0
        for c in range(order + 3):
            x2 += out[0, c] * buf[c, j]
            d += out[1, c] * buf[c, j]
        v[j] = x2
        dist[j] = d
        buf[order, j] = q[j]


@observer_residual.register(LinearParams)
def linear_residual(op: LinearParams, os: LinearState, ds: Any, dw: Any, fp: Any,
                    est: Any, tau: np.ndarray, pv: Any) -> None:  # fmt: skip
    """``τ̂_ext = M d̂``."""
    torque_of_disturbance(ds, est)


class LinearObserver(Observer):
    """An observer whose correction is linear in ``x1 − x̂1`` (see the module docstring).

    Args:
        robot: The robot model.
        omega: Observer bandwidth ω [rad/s].
    """

    views = staticmethod(linear_views)

    def __init__(self, robot: RobotModel, omega: float):
        self._omega = positive_real(omega, "omega")
        lin, b_x, b_a, h_out = self._continuous(self._omega)
        self._lin, self._bx, self._ba, self._h = lin, b_x, b_a, h_out
        self._k = lin.shape[0]
        super().__init__(robot)

    @property
    def order(self) -> int:
        """The per-joint order k of the internal state."""
        return self._k

    @property
    def omega(self) -> float:
        """Observer bandwidth ω [rad/s]."""
        return self._omega

    @property
    def bandwidth(self) -> float:
        """``ω`` [rad/s]."""
        return self._omega

    @abstractmethod
    def _continuous(self, omega: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return ``L (k x k), b_x (k), b_a (k), H (2 x (k+1))``."""

    @abstractmethod
    def _initial_state(self, q0: np.ndarray, v0: np.ndarray) -> np.ndarray:
        """Internal state (k x n) that reproduces ``x̂2 = v0`` and ``d̂ = 0`` at ``q0``."""

    def _reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        buf, k = self._os.buf, self._k
        buf[:] = 0.0
        buf[:k] = self._initial_state(q0, v0)
        buf[k] = q0
        buf[k + 1] = q0

    def _set_period(self, dt: float) -> None:
        k = self._k
        phi, g_prev, g_next, g_a = foh_zoh(self._lin, self._bx, self._ba, dt)
        gain, out = self._op.gain, self._op.out
        gain[:, :k] = phi
        gain[:, k] = g_prev
        gain[:, k + 1] = g_next
        gain[:, k + 2] = g_a
        out[:] = 0.0
        out[:, :k] = self._h[:, :k]
        out[:, k + 1] = self._h[:, k]

    def _rebased(self, shift: np.ndarray, disturbance: np.ndarray) -> None:
        # the state change that moves d̂ by the shift and leaves x̂2 alone (least norm):
        # for the paper's observer (k = 2) it is unique, for the ESO it is the x̂3 state
        c = np.linalg.pinv(self._h[:, : self._k]) @ np.array([0.0, 1.0])
        self._os.buf[: self._k] += np.outer(c, shift)
