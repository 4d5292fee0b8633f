"""Extended state observer, the paper's first baseline."""

from __future__ import annotations

import numpy as np

from .linear import LinearObserver


class ExtendedStateObserver(LinearObserver):
    r"""Observer of order 3n with the disturbance as an extra state.

    .. math::

        \dot{\hat x}_1 &= \hat x_2 + 3\omega (x_1 - \hat x_1) \\
        \dot{\hat x}_2 &= g u + f(x_1, \hat x_2) + \hat d + 3\omega^2 (x_1 - \hat x_1) \\
        \dot{\hat d} &= \omega^3 (x_1 - \hat x_1)

    Gains place the triple eigenvalue at ``−ω``. Discretised exactly for the
    linear part (first-order hold on ``x1``, ``g u + f`` held), like
    :class:`NonlinearObserver`.

    Args:
        robot: The robot model.
        omega: Observer bandwidth ω [rad/s].
    """

    @staticmethod
    def _continuous(omega: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        lin = np.array([[-3 * omega, 1.0, 0.0], [-3 * omega**2, 0.0, 1.0], [-(omega**3), 0.0, 0.0]])
        b_x = np.array([3 * omega, 3 * omega**2, omega**3])
        b_a = np.array([0.0, 1.0, 0.0])
        h_out = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
        return lin, b_x, b_a, h_out

    def _initial_state(self, q0: np.ndarray, v0: np.ndarray) -> np.ndarray:
        return np.vstack((q0, v0, np.zeros_like(q0)))
