r"""Joint limits inside the loop: every joint slows down and stops before its limit.

For joint ``j`` at distance ``δ`` from its position limit less a margin
(``δ < 0`` past it), the joint may move towards the limit at most at

.. math:: \bar v = \min\big(\operatorname{sign}(\delta)\,\sqrt{2\,a_b\,|\delta|},\ v_{lim}\big)

(the speed from which braking at ``a_b`` stops it on the margin, negative past
it so it is pushed back, and never above the joint's velocity limit
``v_lim``). The commanded joint acceleration, as the arm will see it
(inner-loop acceleration plus the estimated disturbance), is bounded so that
the velocity follows that curve with gain ``g``:

.. math:: \ddot q_j \le g\,(\bar v_{up} - \dot q_j), \qquad
          \ddot q_j \ge -g\,(\bar v_{low} + \dot q_j)

The bound changes nothing while a joint is far from its limits and slow; near
them the joint slows down smoothly, the task gives way and the controller
reports ``Status.JOINT_LIMIT``. Near a singular pose the task asks the joints
for speeds that grow as ``1/σ``: the velocity bound is what holds them (the
Panda's elbow reached 2.7 rad/s, past its 2.175 rad/s limit, before it).
"""

from __future__ import annotations

import math

import numpy as np

from ._validation import positive_real, readonly
from .backstepping import InnerLoopOutput, InnerLoopTerms
from .dynamics import RobotState
from .exceptions import ParameterError
from .robot import RobotModel


class JointLimitGuard:
    """Bounds the commanded joint accelerations near the position and velocity limits.

    Args:
        robot: The robot model (its position limits; joints without finite
            limits are not guarded).
        margin: Distance kept from each limit [rad or m].
        braking: Deceleration ``a_b`` used to stop before the margin [rad/s²].
        gain: Gain ``g`` of the velocity-curve tracking [1/s]; default a tenth
            of the control rate (100 /s at 1 kHz): the bound reaches the braking
            curve in about 10 ms. Half the rate (500 /s) asked for torque changes
            the 1000 N·m/s rate limit could not give, and a hand pushed into a
            joint limit for seconds then oscillated.
        dt: Control period [s] (for the default gain).
        velocity_fraction: Fraction of the URDF velocity limits the joints are
            held to (a real arm faults at its limits); joints without a positive
            velocity limit get none.
    """

    def __init__(
        self,
        robot: RobotModel,
        margin: float = 0.05,
        braking: float = 2.0,
        gain: float | None = None,
        dt: float = 1e-3,
        velocity_fraction: float = 0.9,
    ):
        self._margin = positive_real(margin, "joint_limit_margin", allow_zero=True)
        self._braking = positive_real(braking, "braking")
        self._gain = positive_real(0.1 / dt if gain is None else gain, "gain")
        lower, upper = robot.lower_limits, robot.upper_limits
        finite = np.isfinite(lower) & np.isfinite(upper)
        self._upper = readonly(np.where(finite, upper - self._margin, np.inf))
        self._lower = readonly(np.where(finite, lower + self._margin, -np.inf))
        if np.any(self._upper <= self._lower):
            raise ParameterError(
                "joint_limit_margin", margin, "less than half of every joint's range"
            )
        fraction = positive_real(velocity_fraction, "velocity_fraction")
        vlim = robot.velocity_limits
        has_vlim = np.isfinite(vlim) & (vlim > 0)
        self._vlim = readonly(np.where(has_vlim, fraction * vlim, np.inf))
        # skipped while every joint is slower than half its velocity limit and farther
        # than the braking distance from its limit at that limit (2 rad/s without one):
        # its cost matters at 1 kHz (bounds checked nearer only acted later and too hard)
        v_watch = np.where(has_vlim, self._vlim, 2.0)
        watch = self._margin + v_watch**2 / (2.0 * self._braking)
        self._watch_upper = readonly(np.where(finite, upper - watch, np.inf))
        self._watch_lower = readonly(np.where(finite, lower + watch, -np.inf))
        self._slow = readonly(np.where(has_vlim, 0.5 * self._vlim, np.inf))
        self._two_ab = 2.0 * self._braking
        self._robot = robot

    @property
    def margin(self) -> float:
        """Distance kept from each limit [rad or m]."""
        return self._margin

    def apply(
        self,
        out: InnerLoopOutput,
        state: RobotState,
        disturbance: np.ndarray,
        terms: InnerLoopTerms | None = None,
    ) -> tuple[InnerLoopOutput, bool]:
        """The command with its joint accelerations bounded, and whether a bound acted.

        With the inner loop's ``terms`` the task is scaled in the null space of
        the joints at their bounds; without them the accelerations are clipped.
        """
        q, v = state.q, state.v
        if not (
            (q > self._watch_upper).any()
            or (q < self._watch_lower).any()
            or (np.abs(v) > self._slow).any()
        ):
            return out, False  # every joint far from its limits and slow
        actual = out.acceleration + disturbance  # what the arm will do under this torque
        d_up, d_low = self._upper - q, q - self._lower
        nearest = min(float(d_up.min()), float(d_low.min()))
        if nearest > 0.0:  # no bound can bind: the loosest check first (it is the common case)
            v_cap = min(math.sqrt(self._two_ab * nearest), float(self._vlim.min()))
            slack = self._gain * (v_cap - float(np.abs(v).max()))
            if float(np.abs(actual).max()) < slack:
                return out, False
        vlim = self._vlim
        v_up = np.minimum(np.sign(d_up) * np.sqrt(self._two_ab * np.abs(d_up)), vlim)
        v_low = np.minimum(np.sign(d_low) * np.sqrt(self._two_ab * np.abs(d_low)), vlim)
        a_hi = self._gain * (v_up - v)
        a_lo = -self._gain * (v_low + v)
        a_hi = np.maximum(a_hi, a_lo)
        if not ((actual > a_hi).any() or (actual < a_lo).any()):
            return out, False
        if terms is None:
            bounded = np.clip(actual, a_lo, a_hi)
        else:
            bounded = self._saturate_in_null_space(terms.task, terms.posture, a_lo, a_hi, state)
        accel = bounded - disturbance
        return InnerLoopOutput(state.nle + state.M @ accel, accel), True

    def _saturate_in_null_space(
        self,
        task: np.ndarray,
        posture: np.ndarray,
        a_lo: np.ndarray,
        a_hi: np.ndarray,
        state: RobotState,
    ) -> np.ndarray:
        r"""Joint accelerations within the bounds that do as much of the task as they can.

        Saturation in the null space with task scaling (Flacco, De Luca and
        Khatib, ICRA 2012), at the acceleration level:

        .. math:: \ddot q = \tilde p + (J W)^{\#}\,(s\,\ddot x - J \tilde p)

        with ``W`` selecting the free joints, ``p̃`` the posture term on them and
        the bound on the saturated ones, ``(J W)^#`` damped for the free joints'
        own distance to singularity and ``s ∈ [0, 1]`` the largest task scale the
        free joints can take. Each round saturates the joint that limits ``s``
        most; the best scale found wins. The task keeps its direction and gives
        way in magnitude: no joint is asked for what another could not give.
        """
        J = state.J
        n = J.shape[1]
        eye = np.eye(J.shape[0])
        free = np.ones(n, dtype=bool)
        held = np.zeros(n)  # accelerations of the saturated joints
        best, best_scale = None, -1.0
        for _ in range(n):
            p = np.where(free, posture, held)
            J_free = J[:, free]
            gram = J_free @ J_free.T
            sigma = math.sqrt(max(float(np.linalg.eigvalsh(gram)[0]), 0.0))
            lam = self._robot.pinv_damping_at(sigma)
            sol = np.linalg.solve(gram + lam * lam * eye, np.column_stack((task, J @ p)))
            b = np.zeros(n)
            b[free] = J_free.T @ sol[:, 0]  # the task's share, per unit of scale
            a0 = p.copy()
            a0[free] -= J_free.T @ sol[:, 1]  # the rest, the task left out
            # per free joint, the scales s with a_lo <= a0 + s b <= a_hi
            with np.errstate(divide="ignore", invalid="ignore"):
                t_hi, t_lo = (a_hi - a0) / b, (a_lo - a0) / b
            s_max = np.where(b > 0, t_hi, np.where(b < 0, t_lo, np.inf))
            s_min = np.where(b > 0, t_lo, np.where(b < 0, t_hi, -np.inf))
            stuck = (b == 0) & ((a0 > a_hi) | (a0 < a_lo))  # out of bounds at any scale
            s_max = np.where(free & ~stuck, s_max, np.inf)
            s_min = np.where(free & ~stuck, s_min, -np.inf)
            top, bottom = float(s_max.min()), float(s_min.max())
            if top >= 1.0 and bottom <= 1.0 and not stuck[free].any():
                return a0 + b  # the whole task fits
            scale = min(top, 1.0)
            if bottom <= scale and scale > best_scale and not stuck[free].any():
                best, best_scale = a0 + max(scale, 0.0) * b, scale
            # saturate the joint that limits the scale most, at the bound it meets
            if stuck[free].any():
                k = int(np.flatnonzero(free & stuck)[0])
                held[k] = min(max(a0[k], a_lo[k]), a_hi[k])
            else:
                k = int(np.argmin(np.where(free, s_max, np.inf)))
                held[k] = a_hi[k] if b[k] > 0 else a_lo[k]
            free[k] = False
            if not free.any():
                break
        if best is None:  # nothing feasible with the task: hold every joint on its bounds
            best = np.where(free, posture, held)
        return np.clip(best, a_lo, a_hi)
