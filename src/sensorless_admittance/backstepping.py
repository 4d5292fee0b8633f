"""The inner position loop: backstepping on the commanded task trajectory."""

from __future__ import annotations

import numpy as np

from ._validation import as_gain_matrix
from .robot import RobotModel, RobotState


class BacksteppingLoop:
    """Makes the end effector follow the commanded trajectory (paper eq. 14).

    With ``z1 = x − x_c``, ``α1 = ẋ_c − k1 z1``, ``ẑ2 = J x̂2 − α1`` and
    ``α̇1 = ẍ_c − k1 (J x̂2 − ẋ_c)``:

    .. math::

        u = -M\\hat d + C(q, \\hat x_2)\\hat x_2 + G(q)
            + M\\big[J^{+}(\\dot\\alpha_1 - \\dot J \\hat x_2 - k_2 \\hat z_2)
            + (I - J^{+}J)\\,\\ddot q_0\\big]

    where ``J⁺`` is the damped pseudo-inverse of the robot model and
    ``q̈0 = −K_n (q − q_posture) − D_n x̂2`` is a joint-space posture term acting
    only in the null space of the task (redundant arms, ``m < n``; the paper
    does not treat this). ``−M d̂`` cancels the estimated disturbance, contact
    force included, so all compliance comes from the outer loop.

    Args:
        robot: The robot model.
        k1: Position-error gain [1/s] (scalar, per-axis vector or matrix).
        k2: Velocity-error gain [1/s].
        null_stiffness: Posture stiffness ``K_n`` [1/s²] (scalar or per joint).
        null_damping: Posture damping ``D_n`` [1/s] (scalar or per joint).
    """

    def __init__(
        self,
        robot: RobotModel,
        k1: object,
        k2: object,
        null_stiffness: object = 25.0,
        null_damping: object = 10.0,
    ):
        m, n = robot.task_dim, robot.nv
        self._k1 = as_gain_matrix(k1, m, "k1")
        self._k2 = as_gain_matrix(k2, m, "k2")
        self._kn = np.diag(as_gain_matrix(null_stiffness, n, "null_stiffness", positive=False)).copy()
        self._dn = np.diag(as_gain_matrix(null_damping, n, "null_damping", positive=False)).copy()
        self._redundant = m < n
        self._posture = robot.neutral()

    @property
    def k1(self) -> np.ndarray:
        """``k1`` (m x m)."""
        return self._k1.copy()

    @property
    def k2(self) -> np.ndarray:
        """``k2`` (m x m)."""
        return self._k2.copy()

    @property
    def posture(self) -> np.ndarray:
        """Joint posture of the null-space term."""
        return self._posture.copy()

    def set_posture(self, q: np.ndarray) -> None:
        """Set the posture the null-space term pulls towards (copied)."""
        self._posture = np.array(q, dtype=float)

    def torque(
        self,
        state: RobotState,
        disturbance: np.ndarray,
        z1: np.ndarray,
        xc_dot: np.ndarray,
        xc_ddot: np.ndarray,
    ) -> np.ndarray:
        """Joint torque of eq. (14) at ``state`` (computed at ``q`` and ``x̂2``).

        Args:
            state: Robot state at the measured ``q`` and the velocity estimate.
            disturbance: ``d̂`` [rad/s²].
            z1: Task error ``x − x_c`` [m, rad].
            xc_dot: Commanded task velocity ``ẋ_c``.
            xc_ddot: Commanded task acceleration ``ẍ_c``.
        """
        xdot = state.J @ state.v
        alpha_dot = xc_ddot - self._k1 @ (xdot - xc_dot)
        z2 = xdot - xc_dot + self._k1 @ z1
        qdd = state.J_pinv @ (alpha_dot - state.Jdot_v - self._k2 @ z2) - disturbance
        if self._redundant:
            qdd0 = -self._kn * (state.q - self._posture) - self._dn * state.v
            qdd += qdd0 - state.J_pinv @ (state.J @ qdd0)
        return state.nle + state.M @ qdd
