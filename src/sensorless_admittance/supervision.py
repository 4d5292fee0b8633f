r"""Measurement supervision: a sample the joint cannot have reached is not believed.

Each period the supervisor predicts the joint positions from the last
estimate,

.. math:: \hat q_k = q_{k-1} + h\,\hat{\dot q}_{k-1} + \tfrac12 h^2 (a_{k-1} + \hat d_{k-1})

(``h`` the measured period, ``a`` the acceleration the applied torque
commands through the model, ``d̂`` the estimated disturbance), and rejects a
measurement

- that is not finite (NaN, an infinity);
- that differs from the prediction by more than ``max_jump`` on any joint;
- that lies beyond a joint's position limits by more than ``max_jump``;
- that is the previous sample again on every joint, bit for bit, while the
  prediction moves some joint by more than a tenth of its ``max_jump`` (5 %
  of its velocity limit, by default) plus its encoder's step (the smallest
  change its samples have shown) in the period: a frozen encoder, a stale
  buffer. An arm at rest repeats its samples, and coarse encoders in slow
  motion do; a moving arm's fine ones cannot (a 20-bit encoder steps 6 µrad).

A continuous joint's angle is first moved by the
whole turns that bring it nearest the prediction: an encoder that wraps at
±π (or at 0 and 2π) reads a motion across the wrap as the motion it is. A
rejected sample is replaced by the prediction: the observer predicts
through it (a frozen sample taken as true would read the arm's motion as
stopped by a force: 114 N of phantom on a Panda's hand at 0.25 m/s).
``max_rejections`` rejections in a row are a fault: 5 ms at 1 kHz by default.
So are as many periods in a row with a joint's velocity estimate beyond
:data:`OVERSPEED` (110 %) of its velocity limit: the joint guard holds 90 %, so
an arm that runs past its limits anyway is not under control (an instability
the other checks catch late: Stribeck friction the model lacks drove the Panda's
joints at rest to 12 rad/s before anything else called it a fault). So is a joint
that swings (``LIMIT_CYCLE``): its velocity estimate past :data:`SWING_SPEED` (10 %)
of its limit (and past :data:`SWING_STEPS` encoder steps a period) one way, then the
other within :data:`SWING_TIME` (0.15 s, a half-cycle faster than a hand moves an
arm), each swing peaking at 80 % of the one before at least (:data:`SWING_KEEP`: a
ring dies out faster), :data:`SWINGS` (4) times in a row: an oscillation below the force estimate's
band, or growing too fast for its steady count. The joint guard holds such an
oscillation within the velocity limits, where ``OVERSPEED`` does not see it: the
Panda at rest with static friction two and three times its Coulomb level, which its
model lacks, swung its elbow at 4 Hz, stopped at 1.385 s and 0.781 s at 52 % and
42 % of the limits (before the guard counted on the torque-rate limit ``OVERSPEED``
stopped it at 1.32 s and 0.857 s, the joints at 129 % and 140 %). Neither while an
arm taken over moving is braked (``reset`` on a moving arm): that braking is the
controlled stop's, and an arm taken over near its limits passes them before it.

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

OVERSPEED = 1.1
"""The share of a joint's velocity limit past which its estimate is out of control."""


SWING_SPEED = 0.1
"""The share of a joint's velocity limit past which its reversals count as swings."""
SWING_TIME = 0.15
"""The longest half-cycle of a swing [s]: reversals faster than 3.3 Hz, past a hand's pace."""
SWING_STEPS = 3.0
"""Encoder steps a period a swing must exceed as well (an estimate swings by them)."""
SWING_KEEP = 0.8
"""The least share of the swing before's peak a swing must reach: a ring dies out faster."""
SWINGS = 4
"""Swings in a row, the first excursion included, that make a limit cycle (a cycle and a half)."""


class SupervisorParams(NamedTuple):
    """The supervisor's bounds.

    Attributes: ``jump``, ``lower``, ``upper`` per joint (n,); ``turn`` per joint, 2π
    for a continuous joint, 0 otherwise (n,); ``still``, the predicted motion in a
    period beyond which a repeated sample is frozen (n,); ``fast``, the speed past
    which a joint is out of control (n,) (``inf``: none); ``swing_speed``, the speed
    past which a joint's reversals are swings (n,) (``inf``: none); ``swing``
    ``[longest half-cycle of a swing [s], swings that make a limit cycle, encoder
    steps a period a swing exceeds, share of the swing before's peak it keeps]`` (4,);
    ``half_h2`` ``[h²/2]``; ``max_rejections`` (1,) (int).
    """

    jump: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    turn: np.ndarray
    still: np.ndarray
    fast: np.ndarray
    swing_speed: np.ndarray
    swing: np.ndarray
    half_h2: np.ndarray
    max_rejections: np.ndarray


class SupervisorState(NamedTuple):
    """What the supervisor keeps.

    Attributes: ``rejections`` in a row (1,) (int); ``q_used``, the sample used, and
    ``q_in``, the sample measured, continuous joints within half a turn of the prediction
    (the prediction where it is not finite) (n,); ``q_raw``, the last sample as it came (n,);
    ``quantum``, the smallest change of each joint's samples so far (0: none yet) (n,);
    ``too_fast``, periods in a row with a joint past its ``fast`` speed (1,) (int);
    per joint, ``side``, the sign of its last speed past ``swing_speed`` (0: none yet),
    ``since``, the time since it came past it [s], ``swings``, its swings in a row
    (int), ``peak`` and ``last_peak``, the largest speed of this swing and of the one
    before (n,).
    """

    rejections: np.ndarray
    q_used: np.ndarray
    q_in: np.ndarray
    q_raw: np.ndarray
    quantum: np.ndarray
    too_fast: np.ndarray
    side: np.ndarray
    since: np.ndarray
    swings: np.ndarray
    peak: np.ndarray
    last_peak: np.ndarray


@layout
def supervisor_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, n: int
) -> tuple[SupervisorParams, SupervisorState, int, int]:
    """The supervisor's records in the step's buffers."""
    jump, ob = take(B, ob, n)
    lower, ob = take(B, ob, n)
    upper, ob = take(B, ob, n)
    turn, ob = take(B, ob, n)
    still, ob = take(B, ob, n)
    fast, ob = take(B, ob, n)
    swing_speed, ob = take(B, ob, n)
    swing, ob = take(B, ob, 4)
    half_h2, ob = take(B, ob, 1)
    max_rejections, oi = take(ints, oi, 1)
    rejections, oi = take(ints, oi, 1)
    q_used, ob = take(B, ob, n)
    q_in, ob = take(B, ob, n)
    q_raw, ob = take(B, ob, n)
    quantum, ob = take(B, ob, n)
    too_fast, oi = take(ints, oi, 1)
    side, ob = take(B, ob, n)
    since, ob = take(B, ob, n)
    swings, oi = take(ints, oi, n)
    peak, ob = take(B, ob, n)
    last_peak, ob = take(B, ob, n)
    return (
        SupervisorParams(
            jump, lower, upper, turn, still, fast, swing_speed, swing, half_h2, max_rejections
        ),
        SupervisorState(
            rejections,
            q_used,
            q_in,
            q_raw,
            quantum,
            too_fast,
            side,
            since,
            swings,
            peak,
            last_peak,
        ),
        ob,
        oi,
    )


# what supervise() returns
ACCEPTED = 0
REJECTED = 1  # not finite, a jump, beyond a limit
FROZEN = 2  # the last sample again while the arm is predicted to move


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
) -> int:
    """``ACCEPTED``, ``REJECTED`` or ``FROZEN``; ``ss.q_used`` becomes ``q`` or ``q̂``."""
    rejected = False
    repeated = True  # every joint's sample as the last one, bit for bit
    moving = False  # the prediction moves some joint by more than its `still`
    half_h2 = sp.half_h2[0]
    for j in range(q.size):
        motion = dt * v[j] + half_h2 * (acc[j] + dist[j])
        q_hat = q_prev[j] + motion
        qj = q[j]
        change = abs(qj - ss.q_raw[j])
        if qj != ss.q_raw[j]:
            repeated = False
            if change <= sp.jump[j] and (ss.quantum[j] == 0.0 or change < ss.quantum[j]):
                ss.quantum[j] = change  # the encoder's step, learnt
        if math.isfinite(qj):  # (a NaN is compared with nothing: the last finite one stays)
            ss.q_raw[j] = qj
        if abs(motion) > sp.still[j] + ss.quantum[j]:
            moving = True
        if not math.isfinite(qj):
            rejected = True
            qj = q_hat
        elif sp.turn[j] > 0.0:  # a continuous joint: the turn nearest the prediction
            qj -= sp.turn[j] * math.floor((qj - q_hat) / sp.turn[j] + 0.5)
        ss.q_in[j] = qj
        ss.q_used[j] = q_hat
        if abs(qj - q_hat) > sp.jump[j] or qj < sp.lower[j] or qj > sp.upper[j]:
            rejected = True
    frozen = repeated and moving
    if not rejected and not frozen:
        ss.rejections[0] = 0
        for j in range(q.size):
            ss.q_used[j] = ss.q_in[j]
        return ACCEPTED
    ss.rejections[0] += 1
    return FROZEN if frozen and not rejected else REJECTED


@kernel
def out_of_control(sp: SupervisorParams, ss: SupervisorState, v: np.ndarray) -> bool:
    """Whether some joint's velocity estimate ``v`` is out of control.

    Past its ``fast`` speed for ``max_rejections`` periods in a row, this one included.
    """
    fast = False
    for j in range(v.size):
        if abs(v[j]) > sp.fast[j]:
            fast = True
    if not fast:
        ss.too_fast[0] = 0
        return False
    ss.too_fast[0] += 1
    return ss.too_fast[0] >= sp.max_rejections[0]


@kernel
def swinging(sp: SupervisorParams, ss: SupervisorState, v: np.ndarray, h: float) -> bool:
    """Whether some joint swings back and forth at speed: a limit cycle (``h``: the period).

    A swing: the joint's velocity estimate past its ``swing_speed`` one way, at
    most ``swing[0]`` seconds after it came past it the other way (half a cycle
    of a limit cycle faster than ``1 / (2 swing[0])``), the swing it ends
    peaking at ``swing[3]`` of the one before at least (a ring dies out), past
    ``swing[2]`` encoder steps a period as well; ``swing[1]`` swings in a row, the
    first excursion included, make a limit cycle.
    """
    cycling = False
    for j in range(v.size):
        ss.since[j] += h
        # past the estimate's own swing too: a few encoder steps a period (14-bit encoders
        # swung the Panda's joint 6 estimate at 22 % of its limit in slow motion)
        speed = max(sp.swing_speed[j], sp.swing[2] * ss.quantum[j] / h)
        side = 0.0
        if v[j] > speed:
            side = 1.0
        elif v[j] < -speed:
            side = -1.0
        if side == 0.0:
            continue
        if side == ss.side[j]:
            ss.peak[j] = max(ss.peak[j], abs(v[j]))
            continue
        # the other way: a swing if soon enough and the last one not dying out
        keeps_up = ss.peak[j] >= sp.swing[3] * ss.last_peak[j]
        if ss.side[j] != 0.0 and ss.since[j] <= sp.swing[0] and keeps_up:
            ss.swings[j] += 1
        else:
            ss.swings[j] = 1
        ss.side[j] = side
        ss.since[j] = 0.0
        ss.last_peak[j] = ss.peak[j]
        ss.peak[j] = abs(v[j])
        if ss.swings[j] >= sp.swing[1]:
            cycling = True
    return cycling


class MeasurementSupervisor:
    """Rejects implausible joint-position samples (see the module docstring).

    Args:
        robot: The robot model (velocity and position limits).
        dt: Control period [s].
        max_jump: Largest believable deviation from the prediction [rad or m],
            scalar or per joint; ``None`` for half the velocity limit over a
            period; ``inf`` to switch the check off.

    Raises:
        LimitError: ``max_jump`` is ``None`` and a joint has no positive
            velocity limit (which would leave it unsupervised): pass ``max_jump``.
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
            vel = robot.require_limits(
                "velocity", "pass max_jump= per joint [rad] (inf for no check)"
            )
            jump = 0.5 * vel * dt
        else:
            jump = np.array(np.broadcast_to(np.asarray(max_jump, float), (n,)))
            if np.any(np.isnan(jump)) or np.any(jump <= 0):
                raise ParameterError("max_jump", max_jump, "positive [rad] (inf for no check)")
        if isinstance(max_rejections, bool) or not isinstance(max_rejections, int):
            raise ParameterError("max_rejections", max_rejections, "a whole number >= 1")
        if max_rejections < 1:
            raise ParameterError("max_rejections", max_rejections, "a whole number >= 1")
        lower, upper = robot.lower_limits, robot.upper_limits
        vlim = robot.velocity_limits
        rated = np.isfinite(vlim) & (vlim > 0.0)
        fast = np.where(rated, OVERSPEED * np.where(rated, vlim, 1.0), np.inf)
        self.params = SupervisorParams(
            readonly(jump),
            readonly(np.where(np.isfinite(lower), lower - jump, -np.inf)),
            readonly(np.where(np.isfinite(upper), upper + jump, np.inf)),
            readonly(np.where(robot.continuous, 2.0 * np.pi, 0.0)),
            readonly(0.1 * jump),
            readonly(fast),
            readonly(np.where(rated, SWING_SPEED * np.where(rated, vlim, 1.0), np.inf)),
            readonly(np.array([SWING_TIME, SWINGS, SWING_STEPS, SWING_KEEP], float)),
            readonly(np.array([0.5 * dt * dt])),
            readonly(np.array([max_rejections], dtype=np.int64)),
        )
        self.state = SupervisorState(
            np.zeros(1, np.int64), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n),
            np.zeros(1, np.int64), np.zeros(n), np.zeros(n), np.zeros(n, np.int64),
            np.zeros(n), np.zeros(n),
        )  # fmt: skip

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
