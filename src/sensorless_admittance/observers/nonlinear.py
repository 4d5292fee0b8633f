"""The proposed second-order nonlinear observer (Dao, Kwak & Ahn 2022, eq. 5)."""

from __future__ import annotations

import numpy as np

from .linear import LinearObserver


class NonlinearObserver(LinearObserver):
    r"""Observer of order 2n estimating joint velocity and disturbance from q.

    .. math::

        \dot v_1 &= v_2 + 2\omega (x_1 - v_1) \\
        \dot v_2 &= g(x_1) u + f(x_1, \hat x_2) + \omega^2 (x_1 - v_1) \\
        \hat x_2 &= v_2 + 2\omega (x_1 - v_1), \qquad
        \hat d = \omega^2 (x_1 - v_1)

    (paper eq. 5, with ``f(x1, v̇1)`` evaluated at ``v̇1 = x̂2``). The error
    dynamics have the double eigenvalue ``−ω``; the velocity error scales as
    ``ω^{-3/2}`` and the disturbance error as ``ω^{-1/2}`` (Theorem 1).

    Discretisation: exact for the linear part, with the measured ``x1``
    interpolated linearly over the period and ``g u + f`` held at its value
    at the start of the period (see :class:`LinearObserver`).

    Args:
        robot: The robot model.
        omega: Observer bandwidth ω [rad/s]; the paper uses 100.
    """

    @staticmethod
    def _continuous(omega: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        lin = np.array([[-2 * omega, 1.0], [-(omega**2), 0.0]])
        b_x = np.array([2 * omega, omega**2])
        b_a = np.array([0.0, 1.0])
        h_out = np.array([[-2 * omega, 1.0, 2 * omega], [-(omega**2), 0.0, omega**2]])
        return lin, b_x, b_a, h_out

    def _initial_state(self, q0: np.ndarray, v0: np.ndarray) -> np.ndarray:
        return np.vstack((q0, v0))
