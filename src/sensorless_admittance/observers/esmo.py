"""Extended sliding-mode observer, the paper's second baseline (eq. 20-21)."""

from __future__ import annotations

import math

import numpy as np

from .._validation import positive_real
from ..dynamics import RobotState
from ..exceptions import ParameterError
from ..robot import RobotModel
from .base import Observer, ObserverEstimate

_MODES = ("elementwise", "norm")


class ExtendedSlidingModeObserver(Observer):
    r"""Observer of order 3n driven by a boundary-layer sign function.

    .. math::

        \dot{\hat x}_1 &= \hat x_2 + \nu \\
        \dot{\hat x}_2 &= g u + f(x_1, \hat x_2) + \hat d + 2\omega\nu \\
        \dot{\hat d} &= \omega^2 \nu, \qquad
        \nu = \eta\,\frac{x_1 - \hat x_1}{|x_1 - \hat x_1| + \varepsilon}

    (paper eq. 20-21). With ``mode="elementwise"`` (default) ``|·|`` is taken
    per joint, a boundary-layer sign function on each joint; with
    ``mode="norm"`` it is the Euclidean norm of the joint error vector.

    Discretisation: the period is split into ``N`` equal sub-steps. On each,
    ``ν`` is evaluated from the error at the sub-step start (with ``x1``
    interpolated linearly between samples), and ``ν`` and ``g u + f`` are
    held while the integrator chain is solved exactly. ``N`` is chosen so that
    ``h_sub · |λ|max ≤ 0.1``, where λ are the eigenvalues of the observer
    linearised inside the boundary layer (gain ``η/ε``): the sub-stepping keeps
    the explicit evaluation of ``ν`` stable at any ``ω·dt``.

    Args:
        robot: The robot model.
        omega: Observer gain ω [rad/s]; the paper uses 100.
        eta: Switching gain η [rad/s]; the paper uses 2.
        eps: Boundary-layer width ε [rad]; the paper uses 0.01.
        mode: ``"elementwise"`` or ``"norm"``.
        max_substeps: Largest number of sub-steps per period; a period that
            would need more (a very thin boundary layer ``ε``) is refused
            with the smallest ``ε`` that fits.
    """

    def __init__(
        self,
        robot: RobotModel,
        omega: float,
        eta: float = 2.0,
        eps: float = 0.01,
        mode: str = "elementwise",
        max_substeps: int = 1000,
    ):
        super().__init__(robot)
        self._omega = positive_real(omega, "omega")
        self._eta = positive_real(eta, "eta")
        self._eps = positive_real(eps, "eps")
        if mode not in _MODES:
            raise ParameterError("mode", mode, f"one of {_MODES}")
        self._mode = mode
        self._x = np.zeros((3, self._n))
        self._q_prev = np.zeros(self._n)
        g = self._eta / self._eps
        lam = np.roots([1.0, g, 2 * self._omega * g, self._omega**2 * g])
        self._lambda_max = float(np.abs(lam).max())
        if isinstance(max_substeps, bool) or not isinstance(max_substeps, int) or max_substeps < 1:
            raise ParameterError("max_substeps", max_substeps, "a whole number >= 1")
        self._max_substeps = max_substeps
        self._substeps = 1
        self._h = 0.0

    @property
    def omega(self) -> float:
        """Observer gain ω [rad/s]."""
        return self._omega

    @property
    def bandwidth(self) -> float:
        """``ω`` [rad/s]."""
        return self._omega

    @property
    def substeps(self) -> int:
        """Sub-steps per period used for the last period length."""
        return self._substeps

    def _rebased(
        self, state: RobotState, shift: np.ndarray, disturbance: np.ndarray
    ) -> ObserverEstimate:
        self._x[2] += shift  # d̂ is a state of its own
        return self._make_estimate(state, disturbance)

    def _reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        self._x[0] = q0
        self._x[1] = v0
        self._x[2] = 0.0
        self._q_prev = q0.copy()

    def _set_period(self, dt: float) -> None:
        n = max(1, math.ceil(dt * self._lambda_max / 0.1))
        if n > self._max_substeps:
            # λ_max ≈ η/ε for a thin boundary layer: n ≈ 10 dt η / ε
            eps_min = 10.0 * dt * self._eta / self._max_substeps
            raise ParameterError(
                "eps",
                self._eps,
                f"at least about {eps_min:.1e} rad with eta={self._eta:g} at dt={dt:g} s: "
                f"eps={self._eps:g} needs {n} sub-steps per period "
                f"(max_substeps={self._max_substeps})",
            )
        self._substeps = n
        self._h = dt / self._substeps

    def _nu(self, err: np.ndarray) -> np.ndarray:
        if self._mode == "elementwise":
            return self._eta * err / (np.abs(err) + self._eps)
        return self._eta * err / (np.linalg.norm(err) + self._eps)

    def _update(self, q: np.ndarray, tau: np.ndarray, accel: np.ndarray) -> ObserverEstimate:
        a = accel
        x1, x2, dh = self._x
        h, n_sub, w = self._h, self._substeps, self._omega
        step = (q - self._q_prev) / n_sub
        for j in range(n_sub):
            nu = self._nu(self._q_prev + j * step - x1)
            acc = a + dh + 2 * w * nu
            jerk = w * w * nu
            x1 += h * (x2 + nu) + 0.5 * h * h * acc + h**3 / 6.0 * jerk
            x2 += h * acc + 0.5 * h * h * jerk
            dh += h * jerk
        self._q_prev = q
        return self._make_estimate(self._dynamics.compute(q, x2.copy()), dh.copy())
