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

A torque that may change by at most ``Δτ_j`` a period (the rate limit) takes an
acceleration ``a`` to zero only at ``ρ_j = s Δτ_j / (h M_jj)`` (``s`` =
:data:`JERK_SHARE`), the speed rising by ``a² / (2 ρ_j)`` meanwhile; so also

.. math:: \ddot q_j \le \sqrt{2\,\rho_j\,(\bar v_{up} - \dot q_j)}, \qquad
          \ddot q_j \ge -\sqrt{2\,\rho_j\,(\bar v_{low} + \dot q_j)}

(without it the guard asked for accelerations the arm could not unwind in time:
hand guided at 15 N towards its workspace boundary, the Panda's elbow ran on to
122 % of its velocity limit and faulted; 14 of 17 light hand-guiding pushes in
``benchmarks/hand_guiding.py`` ended in a fault, 10 with it, the joints' swings
counted as one: :mod:`~sensorless_admittance.supervision`; 7 once the force
estimate near a singularity was damped by the admittance's mobility).

The bound changes nothing while a joint is far from its limits and slow; near
them the joint slows down smoothly, the task gives way and the controller
reports ``Status.JOINT_LIMIT``. Near a singular pose the task asks the joints
for speeds that grow as ``1/σ``: the velocity bound is what holds them (the
Panda's elbow reached 2.7 rad/s, past its 2.175 rad/s limit, before it).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ._jit import kernel, layout, take, take2
from ._linalg import chol_solve, cholesky, smallest_eigenvalue
from ._validation import positive_real, readonly
from .backstepping import InnerState, torque_of
from .dynamics import DynamicsParams, DynamicsState, pinv_damping_at, solve_mass
from .exceptions import ParameterError
from .robot import RobotModel
from .status import RATE_LIMITED, TORQUE_SATURATED

JERK_SHARE = 0.5
"""Share of a joint's torque rate limit the guard counts on to take its acceleration to zero.

``Δτ_j / (h M_jj)`` is the rate the joint's own torque gives it while the other
joints' accelerations hold still (less than it gets while their torques do:
``(M⁻¹)_jj ≥ 1 / M_jj``); half of it leaves room for the others' torque changes,
which move its acceleration through ``M⁻¹``'s coupling, and the task's own."""


class GuardParams(NamedTuple):
    """The guard's bounds.

    Per joint (n,): ``upper``, ``lower`` (the limits less the margin),
    ``vlim`` (the held velocity limits), ``watch_upper``, ``watch_lower`` and ``slow``
    (beyond which the guard looks); ``s = [2 a_b, g, 2 × JERK_SHARE]`` (3,); ``on`` (1,) (int).
    """

    upper: np.ndarray
    lower: np.ndarray
    vlim: np.ndarray
    watch_upper: np.ndarray
    watch_lower: np.ndarray
    slow: np.ndarray
    s: np.ndarray
    on: np.ndarray


class GuardWork(NamedTuple):
    """Scratch of the guard (per joint, and m x m for the free joints' Gram matrix)."""

    actual: np.ndarray
    a_lo: np.ndarray
    a_hi: np.ndarray
    held: np.ndarray
    free: np.ndarray
    b: np.ndarray
    jerk: np.ndarray
    a0: np.ndarray
    best: np.ndarray
    p: np.ndarray
    s_max: np.ndarray
    s_min: np.ndarray
    gram: np.ndarray
    eigvec: np.ndarray
    eig_s: np.ndarray
    chol: np.ndarray
    t1: np.ndarray
    t2: np.ndarray


@layout
def guard_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, n: int, m: int
) -> tuple[GuardParams, GuardWork, int, int]:
    """The guard's records in the step's buffers."""
    upper, ob = take(B, ob, n)
    lower, ob = take(B, ob, n)
    vlim, ob = take(B, ob, n)
    watch_upper, ob = take(B, ob, n)
    watch_lower, ob = take(B, ob, n)
    slow, ob = take(B, ob, n)
    s, ob = take(B, ob, 3)
    on, oi = take(ints, oi, 1)
    actual, ob = take(B, ob, n)
    a_lo, ob = take(B, ob, n)
    a_hi, ob = take(B, ob, n)
    held, ob = take(B, ob, n)
    free, ob = take(B, ob, n)
    b, ob = take(B, ob, n)
    jerk, ob = take(B, ob, n)
    a0, ob = take(B, ob, n)
    best, ob = take(B, ob, n)
    p, ob = take(B, ob, n)
    s_max, ob = take(B, ob, n)
    s_min, ob = take(B, ob, n)
    gram, ob = take2(B, ob, m, m)
    eigvec, ob = take2(B, ob, m, m)
    eig_s, ob = take2(B, ob, m, m)
    chol, ob = take2(B, ob, m, m)
    t1, ob = take(B, ob, m)
    t2, ob = take(B, ob, m)
    gp = GuardParams(upper, lower, vlim, watch_upper, watch_lower, slow, s, on)
    gw = GuardWork(
        actual, a_lo, a_hi, held, free, b, jerk, a0, best, p, s_max, s_min,
        gram, eigvec, eig_s, chol, t1, t2,
    )  # fmt: skip
    return gp, gw, ob, oi


@kernel
def saturate(dp: DynamicsParams, ds: DynamicsState, gw: GuardWork, ist: InnerState) -> None:
    r"""Joint accelerations within the bounds that do the most of the task, into ``gw.best``.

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
    J = ds.J
    m, n = J.shape[0], J.shape[1]
    free, held, b, a0, pv = gw.free, gw.held, gw.b, gw.a0, gw.p
    a_lo, a_hi, best = gw.a_lo, gw.a_hi, gw.best
    for j in range(n):
        free[j] = 1.0
        held[j] = 0.0
    have_best = False
    best_scale = -1.0
    for _ in range(n):
        for j in range(n):
            pv[j] = ist.qdd0[j] if free[j] else held[j]
        gram = gw.gram
        for a in range(m):
            for c in range(a, m):
                s = 0.0
                for j in range(n):
                    if free[j]:
                        s += J[a, j] * J[c, j]
                gram[a, c] = s
                gram[c, a] = s
        sigma = math.sqrt(max(smallest_eigenvalue(gram, gw.eigvec, gw.eig_s, gw.chol, m), 0.0))
        lam = pinv_damping_at(dp, sigma)
        for a in range(m):
            gram[a, a] += lam * lam
        cholesky(gram, gw.chol, m)
        for a in range(m):
            gw.t1[a] = ist.rhs[a]
            s = 0.0
            for j in range(n):
                s += J[a, j] * pv[j]
            gw.t2[a] = s
        chol_solve(gw.chol, gw.t1, m)
        chol_solve(gw.chol, gw.t2, m)
        top = math.inf
        bottom = -math.inf
        any_stuck = False
        first_stuck = -1
        for j in range(n):  # the task's share per unit of scale b, and the rest a0
            a0[j] = pv[j]
            b[j] = 0.0
            if free[j]:
                s0 = 0.0
                s1 = 0.0
                for a in range(m):
                    s0 += J[a, j] * gw.t1[a]
                    s1 += J[a, j] * gw.t2[a]
                b[j] = s0
                a0[j] -= s1
        for j in range(n):  # per free joint, the scales s with a_lo <= a0 + s b <= a_hi
            stuck = b[j] == 0.0 and (a0[j] > a_hi[j] or a0[j] < a_lo[j])
            if b[j] > 0:
                s_max, s_min = (a_hi[j] - a0[j]) / b[j], (a_lo[j] - a0[j]) / b[j]
            elif b[j] < 0:
                s_max, s_min = (a_lo[j] - a0[j]) / b[j], (a_hi[j] - a0[j]) / b[j]
            else:
                s_max, s_min = math.inf, -math.inf
            if not (free[j] and not stuck):
                s_max, s_min = math.inf, -math.inf
            gw.s_max[j] = s_max if free[j] else math.inf  # for the argmin below
            gw.s_min[j] = s_min if free[j] else -math.inf  # for the argmax below
            top = min(top, s_max)
            bottom = max(bottom, s_min)
            if free[j] and stuck:
                any_stuck = True
                if first_stuck < 0:
                    first_stuck = j
        if top >= 1.0 and bottom <= 1.0 and not any_stuck:  # the whole task fits
            for j in range(n):
                best[j] = a0[j] + b[j]
            return
        scale = min(top, 1.0)
        if bottom <= scale and scale > best_scale and not any_stuck:
            for j in range(n):
                best[j] = a0[j] + max(scale, 0.0) * b[j]
            have_best, best_scale = True, scale
        # saturate the joint that limits the scale most, at the bound it meets
        if any_stuck:
            kk = first_stuck
            held[kk] = min(max(a0[kk], a_lo[kk]), a_hi[kk])
        elif bottom > scale and top >= 0.0:
            # a joint out of its bounds at rest (a0) that the task's share brings in only at a
            # scale past the largest the others allow (or past 1): it, not the joint that
            # limits the scale, is saturated, at the bound it is short of. (Out of its bounds at
            # rest the other way, s_max < 0, it is the one limiting the scale: the rule below.)
            kk = 0
            for j in range(1, n):
                if gw.s_min[j] > gw.s_min[kk]:
                    kk = j
            held[kk] = a_lo[kk] if b[kk] > 0 else a_hi[kk]
        else:
            kk = 0
            for j in range(1, n):
                if gw.s_max[j] < gw.s_max[kk]:
                    kk = j
            held[kk] = a_hi[kk] if b[kk] > 0 else a_lo[kk]
        free[kk] = 0.0
        left = False
        for j in range(n):
            if free[j]:
                left = True
        if not left:
            break
    if not have_best:  # nothing feasible with the task: hold every joint on its bounds
        for j in range(n):
            best[j] = ist.qdd0[j] if free[j] else held[j]
    for j in range(n):
        best[j] = min(max(best[j], a_lo[j]), a_hi[j])


@kernel
def guard(
    gp: GuardParams,
    gw: GuardWork,
    dp: DynamicsParams,
    ds: DynamicsState,
    ist: InnerState,
    dist: np.ndarray,
    change: np.ndarray,
    h: float,
) -> bool:
    """Bound the inner loop's joint accelerations (``ist.qdd``, ``ist.tau``); whether one acted.

    ``change``: the largest torque change per period ``h`` [N·m] (inf: no rate limit).
    """
    n = dist.size
    q, v = ds.q, ds.v
    watch = False
    for j in range(n):
        if q[j] > gp.watch_upper[j] or q[j] < gp.watch_lower[j] or abs(v[j]) > gp.slow[j]:
            watch = True
    if not watch:  # every joint far from its limits and slow
        return False
    actual = gw.actual  # what the arm will do under this torque
    jerk = gw.jerk  # 2 ρ per joint
    nearest = math.inf
    vmax = 0.0
    amax = 0.0
    vlim_min = math.inf
    two_jerk = math.inf  # the least over the joints
    for j in range(n):
        actual[j] = ist.qdd[j] + dist[j]
        jerk[j] = gp.s[2] * change[j] / (h * ds.M[j, j])
        nearest = min(nearest, gp.upper[j] - q[j], q[j] - gp.lower[j])
        vmax = max(vmax, abs(v[j]))
        amax = max(amax, abs(actual[j]))
        vlim_min = min(vlim_min, gp.vlim[j])
        two_jerk = min(two_jerk, jerk[j])
    two_ab, gain = gp.s[0], gp.s[1]
    if nearest > 0.0:  # no bound can bind: the loosest check first (it is the common case)
        room = min(math.sqrt(two_ab * nearest), vlim_min) - vmax
        if amax < gain * room and (room > 0.0 and amax * amax < two_jerk * room):
            return False
    outside = False
    for j in range(n):
        d_up, d_low = gp.upper[j] - q[j], q[j] - gp.lower[j]
        s_up = 1.0 if d_up > 0 else (-1.0 if d_up < 0 else 0.0)
        s_low = 1.0 if d_low > 0 else (-1.0 if d_low < 0 else 0.0)
        v_up = min(s_up * math.sqrt(two_ab * abs(d_up)), gp.vlim[j])
        v_low = min(s_low * math.sqrt(two_ab * abs(d_low)), gp.vlim[j])
        hi = gain * (v_up - v[j])
        lo = -gain * (v_low + v[j])
        if hi > 0.0:  # an acceleration the rate limit can take to zero by the bound
            hi = min(hi, math.sqrt(jerk[j] * (v_up - v[j])))
        if lo < 0.0:
            lo = max(lo, -math.sqrt(jerk[j] * (v_low + v[j])))
        hi = max(hi, lo)
        gw.a_hi[j] = hi
        gw.a_lo[j] = lo
        if actual[j] > hi or actual[j] < lo:
            outside = True
    if not outside:
        return False
    saturate(dp, ds, gw, ist)
    for j in range(n):
        ist.qdd[j] = gw.best[j] - dist[j]
    torque_of(ds, ist.qdd, ist.tau)
    return True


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
        braking = positive_real(braking, "braking")
        gain = positive_real(0.1 / dt if gain is None else gain, "gain")
        lower, upper = robot.lower_limits, robot.upper_limits
        finite = np.isfinite(lower) & np.isfinite(upper)
        up = np.where(finite, upper - self._margin, np.inf)
        lo = np.where(finite, lower + self._margin, -np.inf)
        if np.any(up <= lo):
            raise ParameterError(
                "joint_limit_margin", margin, "less than half of every joint's range"
            )
        fraction = positive_real(velocity_fraction, "velocity_fraction")
        vlim = robot.velocity_limits
        has_vlim = np.isfinite(vlim) & (vlim > 0)
        held = np.where(has_vlim, fraction * vlim, np.inf)
        # skipped while every joint is slower than half its velocity limit and farther
        # than the braking distance from its limit at that limit (2 rad/s without one):
        # its cost matters at 1 kHz (bounds checked nearer only acted later and too hard)
        v_watch = np.where(has_vlim, held, 2.0)
        watch = self._margin + v_watch**2 / (2.0 * braking)
        self.params = GuardParams(
            readonly(up),
            readonly(lo),
            readonly(held),
            readonly(np.where(finite, upper - watch, np.inf)),
            readonly(np.where(finite, lower + watch, -np.inf)),
            readonly(np.where(has_vlim, 0.5 * held, np.inf)),
            readonly(np.array([2.0 * braking, gain, 2.0 * JERK_SHARE])),
            readonly(np.ones(1, np.int64)),
        )

    @property
    def margin(self) -> float:
        """Distance kept from each limit [rad or m]."""
        return self._margin


class LimiterParams(NamedTuple):
    """The torque limiter.

    Per joint (n,): the torque limits [N·m] and the largest change per period [N·m];
    ``flags = [limits on, rate limit on]`` (2,) (int).
    """

    limits: np.ndarray
    change: np.ndarray
    flags: np.ndarray


@layout
def limiter_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, n: int
) -> tuple[LimiterParams, int, int]:
    """The limiter's record in the step's buffers."""
    limits, ob = take(B, ob, n)
    change, ob = take(B, ob, n)
    flags, oi = take(ints, oi, 2)
    return LimiterParams(limits, change, flags), ob, oi


@kernel
def limit_torque(lp: LimiterParams, tau: np.ndarray, previous: np.ndarray) -> int:
    """Clip ``tau`` to ``±limits``, then to ``previous ± change``; the Status bits that acted."""
    n = tau.size
    bits = 0
    if lp.flags[0]:
        over = False
        for j in range(n):
            if abs(tau[j]) > lp.limits[j]:
                over = True
        if over:
            for j in range(n):
                tau[j] = min(max(tau[j], -lp.limits[j]), lp.limits[j])
            bits |= TORQUE_SATURATED
    if lp.flags[1]:
        over = False
        for j in range(n):
            if abs(tau[j] - previous[j]) > lp.change[j]:
                over = True
        if over:
            for j in range(n):
                tau[j] = min(max(tau[j], previous[j] - lp.change[j]), previous[j] + lp.change[j])
            bits |= RATE_LIMITED
    return bits


def limiter_params(n: int, lim: np.ndarray | None, rate: np.ndarray | None,
                   dt: float) -> LimiterParams:  # fmt: skip
    """The limiter's record: per-joint limits [N·m] and rates [N·m/s], or ``None``."""
    change = None if rate is None else rate * dt
    return LimiterParams(
        readonly(np.full(n, np.inf) if lim is None else lim),
        readonly(np.full(n, np.inf) if change is None else change),
        readonly(np.array([lim is not None, change is not None], np.int64)),
    )


def torque_limits_of(robot: RobotModel, limits: ArrayLike | str | None) -> np.ndarray | None:
    """Per-joint torque limits as ``AdmittanceController`` takes them (``"urdf"``, values, None)."""
    if limits is None:
        return None
    if isinstance(limits, str):
        if limits != "urdf":
            raise ParameterError("torque_limits", limits, 'None, "urdf" or per-joint limits')
        return robot.require_limits(
            "effort", "pass torque_limits= per joint [N·m] (inf for none), or None for no clipping"
        )
    arr = np.array(np.broadcast_to(np.asarray(limits, float), (robot.nv,)))
    if np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise ParameterError("torque_limits", limits, "positive (inf for no limit)")
    return readonly(arr)


def rate_of(robot: RobotModel, rate: ArrayLike) -> np.ndarray:
    """Per-joint torque rate limits [N·m/s], checked."""
    arr = np.array(np.broadcast_to(np.asarray(rate, float), (robot.nv,)))
    if np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise ParameterError("torque_rate_limit", rate, "positive [N·m/s] (inf for none)")
    return readonly(arr)


@kernel
def applied_acceleration(ds: DynamicsState, dw: object, tau: np.ndarray, out: np.ndarray) -> None:
    """``out ← M⁻¹ (τ − n)``: what a torque commands, the disturbance aside."""
    for j in range(tau.size):
        out[j] = tau[j] - ds.nle[j]
    solve_mass(ds, dw, out)  # type: ignore[arg-type]
