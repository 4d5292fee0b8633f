r"""Measurement supervision: a sample the joint cannot have reached is not believed.

Each period the supervisor predicts the joint positions from the last
estimate,

.. math:: \hat q_k = q_{k-1} + h\,\hat{\dot q}_{k-1} + \tfrac12 h^2 (a_{k-1} + \hat d_{k-1})

(``a`` the acceleration the applied torque commands, ``d̂`` the estimated
disturbance), and rejects a measurement that differs from it by more than
``max_jump`` on any joint, or that lies beyond a joint's position limits by
more than ``max_jump``. A continuous joint's angle is first moved by the
whole turns that bring it nearest the prediction: an encoder that wraps at
±π (or at 0 and 2π) reads a motion across the wrap as the motion it is. A
rejected sample is replaced by the prediction: the observer predicts
through it. ``max_rejections`` rejections in a row are a
fault.

The default ``max_jump`` is half of what the joint travels in one period at
its velocity limit (the prediction absorbs the real motion, so that is
generous): 5 mrad on the paper's arm (10 rad/s), 1.1–1.3 mrad on a Panda.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ._jit import kernel, layout, take
from ._validation import readonly
from .exceptions import ParameterError
from .robot import RobotModel


class SupervisorParams(NamedTuple):
    """The supervisor's bounds.

    Attributes: ``jump``, ``lower``, ``upper`` per joint (n,); ``turn`` per joint, 2π
    for a continuous joint, 0 otherwise (n,); ``half_h2`` ``[h²/2]``; ``max_rejections``
    (1,) (int).
    """

    jump: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    turn: np.ndarray
    half_h2: np.ndarray
    max_rejections: np.ndarray


class SupervisorState(NamedTuple):
    """What the supervisor keeps.

    Attributes: ``rejections`` in a row (1,) (int); ``q_used``, the sample used, and
    ``q_in``, the sample measured, continuous joints within half a turn of the prediction (n,).
    """

    rejections: np.ndarray
    q_used: np.ndarray
    q_in: np.ndarray


@layout
def supervisor_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, n: int
) -> tuple[SupervisorParams, SupervisorState, int, int]:
    """The supervisor's records in the step's buffers."""
    jump, ob = take(B, ob, n)
    lower, ob = take(B, ob, n)
    upper, ob = take(B, ob, n)
    turn, ob = take(B, ob, n)
    half_h2, ob = take(B, ob, 1)
    max_rejections, oi = take(ints, oi, 1)
    rejections, oi = take(ints, oi, 1)
    q_used, ob = take(B, ob, n)
    q_in, ob = take(B, ob, n)
    return (
        SupervisorParams(jump, lower, upper, turn, half_h2, max_rejections),
        SupervisorState(rejections, q_used, q_in),
        ob,
        oi,
    )


@kernel
def supervise(
    sp: SupervisorParams,
    ss: SupervisorState,
    q: np.ndarray,
    q_prev: np.ndarray,
    v: np.ndarray,
    acc: np.ndarray,
    dist: np.ndarray,
    dt: float,
) -> bool:
    """Whether ``q`` is rejected; ``ss.q_used`` becomes the sample to use (``q`` or ``q̂``)."""
    rejected = False
    half_h2 = sp.half_h2[0]
    for j in range(q.size):
        q_hat = q_prev[j] + dt * v[j] + half_h2 * (acc[j] + dist[j])
        qj = q[j]
        if sp.turn[j] > 0.0:  # a continuous joint: the turn nearest the prediction
            qj -= sp.turn[j] * math.floor((qj - q_hat) / sp.turn[j] + 0.5)
        ss.q_in[j] = qj
        ss.q_used[j] = q_hat
        if abs(qj - q_hat) > sp.jump[j] or qj < sp.lower[j] or qj > sp.upper[j]:
            rejected = True
    if not rejected:
        ss.rejections[0] = 0
        for j in range(q.size):
            ss.q_used[j] = ss.q_in[j]
        return False
    ss.rejections[0] += 1
    return True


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
        self.params = SupervisorParams(
            readonly(jump),
            readonly(np.where(np.isfinite(lower), lower - jump, -np.inf)),
            readonly(np.where(np.isfinite(upper), upper + jump, np.inf)),
            readonly(np.where(robot.continuous, 2.0 * np.pi, 0.0)),
            readonly(np.array([0.5 * dt * dt])),
            readonly(np.array([max_rejections], dtype=np.int64)),
        )
        self.state = SupervisorState(np.zeros(1, np.int64), np.zeros(n), np.zeros(n))

    @property
    def max_jump(self) -> np.ndarray:
        """Largest believable deviation from the prediction, per joint [rad or m]."""
        return self.params.jump

    @property
    def max_rejections(self) -> int:
        """Rejections in a row that make a fault."""
        return int(self.params.max_rejections[0])

    @property
    def rejections(self) -> int:
        """Rejections in a row so far."""
        return int(self.state.rejections[0])

    @property
    def faulted(self) -> bool:
        """Whether ``max_rejections`` samples in a row were rejected."""
        return self.rejections >= self.max_rejections
