r"""Joint position limits inside the loop: every joint slows down and stops before its limit.

For joint ``j`` at distance ``δ`` from its limit less a margin (``δ < 0`` past
it), the joint may move towards the limit at most at

.. math:: \bar v = \operatorname{sign}(\delta)\,\sqrt{2\,a_b\,|\delta|}

(the speed from which braking at ``a_b`` stops it on the margin; negative past
it, so it is pushed back). The commanded joint acceleration, as the arm will
see it (inner-loop acceleration plus the estimated disturbance), is bounded so
that the velocity follows that curve with gain ``g``:

.. math:: \ddot q_j \le g\,(\bar v_{up} - \dot q_j), \qquad
          \ddot q_j \ge -g\,(\bar v_{low} + \dot q_j)

The bound changes nothing while a joint is far from its limits; near them the
joint slows down smoothly, the task gives way and the controller reports
``Status.JOINT_LIMIT``.
"""

from __future__ import annotations

import math

import numpy as np

from ._validation import positive_real, readonly
from .backstepping import InnerLoopOutput
from .dynamics import RobotState
from .exceptions import ParameterError
from .robot import RobotModel


class JointLimitGuard:
    """Bounds the commanded joint accelerations near the position limits.

    Args:
        robot: The robot model (its position limits; joints without finite
            limits are not guarded).
        margin: Distance kept from each limit [rad or m].
        braking: Deceleration ``a_b`` used to stop before the margin [rad/s²].
        gain: Gain ``g`` of the velocity-curve tracking [1/s]; default half the
            control rate, so the bound reaches the braking curve in about two periods
            and stays far above any acceleration the task asks away from the limits.
        dt: Control period [s] (for the default gain).
    """

    def __init__(
        self,
        robot: RobotModel,
        margin: float = 0.05,
        braking: float = 2.0,
        gain: float | None = None,
        dt: float = 1e-3,
    ):
        self._margin = positive_real(margin, "joint_limit_margin", allow_zero=True)
        self._braking = positive_real(braking, "braking")
        self._gain = positive_real(0.5 / dt if gain is None else gain, "gain")
        lower, upper = robot.lower_limits, robot.upper_limits
        finite = np.isfinite(lower) & np.isfinite(upper)
        self._upper = readonly(np.where(finite, upper - self._margin, np.inf))
        self._lower = readonly(np.where(finite, lower + self._margin, -np.inf))
        if np.any(self._upper <= self._lower):
            raise ParameterError(
                "joint_limit_margin", margin, "less than half of every joint's range"
            )
        # skipped farther than the braking distance at 2 rad/s: its cost matters at
        # 1 kHz (bounds checked nearer only acted later and too hard: the Panda test of
        # turning the hand into the last joint's limit then diverged)
        watch = self._margin + 4.0 / (2.0 * self._braking)
        self._watch_upper = readonly(np.where(finite, upper - watch, np.inf))
        self._watch_lower = readonly(np.where(finite, lower + watch, -np.inf))
        self._two_ab = 2.0 * self._braking
        self._robot = robot

    @property
    def margin(self) -> float:
        """Distance kept from each limit [rad or m]."""
        return self._margin

    def apply(
        self, out: InnerLoopOutput, state: RobotState, disturbance: np.ndarray
    ) -> tuple[InnerLoopOutput, bool]:
        """The command with its joint accelerations bounded, and whether a bound acted."""
        q, v = state.q, state.v
        if not ((q > self._watch_upper).any() or (q < self._watch_lower).any()):
            return out, False  # every joint far from its limits
        actual = out.acceleration + disturbance  # what the arm will do under this torque
        d_up, d_low = self._upper - q, q - self._lower
        nearest = min(float(d_up.min()), float(d_low.min()))
        if nearest > 0.0:  # no bound can bind: the loosest check first (it is the common case)
            slack = self._gain * (math.sqrt(self._two_ab * nearest) - float(np.abs(v).max()))
            if float(np.abs(actual).max()) < slack:
                return out, False
        v_up = np.sign(d_up) * np.sqrt(self._two_ab * np.abs(d_up))
        v_low = np.sign(d_low) * np.sqrt(self._two_ab * np.abs(d_low))
        a_hi = self._gain * (v_up - v)
        a_lo = -self._gain * (v_low + v)
        a_hi = np.maximum(a_hi, a_lo)
        if not ((actual > a_hi).any() or (actual < a_lo).any()):
            return out, False
        bounded = self._saturate_in_task(actual, a_lo, a_hi, state)
        accel = bounded - disturbance
        return InnerLoopOutput(state.nle + state.M @ accel, accel), True

    def _saturate_in_task(
        self, a: np.ndarray, a_lo: np.ndarray, a_hi: np.ndarray, state: RobotState
    ) -> np.ndarray:
        """Bound the joint accelerations, handing what a bound removes to the free joints.

        Saturation in the null space (after Flacco, De Luca & Khatib): a joint at a
        bound keeps it, and the task acceleration it can no longer give,
        ``J_S (a_S − bound)``, is re-solved over the free joints with a damped
        least-squares step, repeated while new joints hit their bounds.
        """
        J = state.J
        eye = np.eye(J.shape[0])
        a = a.copy()
        saturated = np.zeros(a.shape, dtype=bool)
        for _ in range(a.size):
            target = np.clip(a, a_lo, a_hi)
            new = (target != a) & ~saturated
            if not new.any():
                break
            lost = J[:, new] @ (a[new] - target[new])  # task acceleration the bound takes
            a[new] = target[new]
            saturated |= new
            free = ~saturated
            if not free.any():
                break
            J_free = J[:, free]
            gram = J_free @ J_free.T
            # damped for the free joints' own distance to singularity: with a joint held,
            # the rest can be singular where the arm is not (the stretched elbow at its limit)
            sigma = math.sqrt(max(float(np.linalg.eigvalsh(gram)[0]), 0.0))
            lam = self._robot.pinv_damping_at(sigma)
            a[free] += J_free.T @ np.linalg.solve(gram + lam * lam * eye, lost)
        return np.clip(a, a_lo, a_hi)
