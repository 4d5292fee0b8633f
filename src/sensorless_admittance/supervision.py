r"""Measurement supervision: a sample the joint cannot have reached is not believed.

Each period the supervisor predicts the joint positions from the last
estimate,

.. math:: \hat q_k = q_{k-1} + h\,\hat{\dot q}_{k-1} + \tfrac12 h^2 (a_{k-1} + \hat d_{k-1})

(``a`` the acceleration the applied torque commands, ``d̂`` the estimated
disturbance), and rejects a measurement that differs from it by more than
``max_jump`` on any joint, or that lies beyond a joint's position limits by
more than ``max_jump``. A rejected sample is replaced by the prediction: the
observer predicts through it. ``max_rejections`` rejections in a row are a
fault.

The default ``max_jump`` is half of what the joint travels in one period at
its velocity limit (the prediction absorbs the real motion, so that is
generous): 5 mrad on the paper's arm (10 rad/s), 1.1–1.3 mrad on a Panda.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ._validation import readonly
from .exceptions import ParameterError
from .observers.base import ObserverEstimate
from .robot import RobotModel


class MeasurementSupervisor:
    """Rejects implausible joint-position samples (see the module docstring).

    Args:
        robot: The robot model (velocity and position limits).
        dt: Control period [s].
        max_jump: Largest believable deviation from the prediction [rad or m],
            scalar or per joint; ``None`` for half the velocity limit over a
            period (no check on joints without a velocity limit); ``inf`` to
            switch the check off.
        max_rejections: Rejections in a row that make a fault (≥ 1).
    """

    def __init__(
        self,
        robot: RobotModel,
        dt: float,
        max_jump: ArrayLike | None = None,
        max_rejections: int = 5,
    ):
        n = robot.nv
        if max_jump is None:
            vel = robot.velocity_limits
            jump = np.where((vel > 0) & np.isfinite(vel), 0.5 * vel * dt, np.inf)
        else:
            jump = np.array(np.broadcast_to(np.asarray(max_jump, float), (n,)))
            if np.any(np.isnan(jump)) or np.any(jump <= 0):
                raise ParameterError("max_jump", max_jump, "positive [rad] (inf for no check)")
        if isinstance(max_rejections, bool) or not isinstance(max_rejections, int):
            raise ParameterError("max_rejections", max_rejections, "a whole number >= 1")
        if max_rejections < 1:
            raise ParameterError("max_rejections", max_rejections, "a whole number >= 1")
        lower, upper = robot.lower_limits, robot.upper_limits
        self._jump = readonly(jump)
        self._lower = readonly(np.where(np.isfinite(lower), lower - jump, -np.inf))
        self._upper = readonly(np.where(np.isfinite(upper), upper + jump, np.inf))
        self._half_h2 = 0.5 * dt * dt
        self._dt = dt
        self._max_rejections = max_rejections
        self._rejections = 0

    @property
    def max_jump(self) -> np.ndarray:
        """Largest believable deviation from the prediction, per joint [rad or m]."""
        return self._jump

    @property
    def max_rejections(self) -> int:
        """Rejections in a row that make a fault."""
        return self._max_rejections

    @property
    def rejections(self) -> int:
        """Rejections in a row so far."""
        return self._rejections

    def reset(self) -> None:
        """Forget past rejections."""
        self._rejections = 0

    def prediction(self, estimate: ObserverEstimate, accel: np.ndarray) -> np.ndarray:
        """``q̂_k`` from the last estimate and the commanded acceleration ``a`` [rad]."""
        st = estimate.state
        return st.q + self._dt * estimate.velocity + self._half_h2 * (accel + estimate.disturbance)

    def check(
        self, q: np.ndarray, estimate: ObserverEstimate, accel: np.ndarray
    ) -> tuple[np.ndarray, bool]:
        """The sample to use (``q`` or the prediction) and whether ``q`` was rejected."""
        q_hat = self.prediction(estimate, accel)
        # method forms: half the overhead of np.all in the control step
        if not (
            (np.abs(q - q_hat) > self._jump).any()
            or (q < self._lower).any()
            or (q > self._upper).any()
        ):
            self._rejections = 0
            return q, False
        self._rejections += 1
        return q_hat, True

    @property
    def faulted(self) -> bool:
        """Whether ``max_rejections`` samples in a row were rejected."""
        return self._rejections >= self._max_rejections
