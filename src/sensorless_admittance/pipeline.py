"""The control step, in the order of the block diagram, as kernels over the parts' records.

One step of :class:`~sensorless_admittance.AdmittanceController`::

    measure q ─▶ supervise ─▶ observe (x̂2) ─▶ [Pinocchio: rnea, crba at (q, x̂2)]
      ─▶ dynamics (M, n, J, J⁺, σ) ─▶ estimate (τ̂_ext, F̂) ─▶ tare, weight / detect (reflex)
      ─▶ deadband, contact stability ─▶ shape the reference ─▶ admittance (x_c)
      ─▶ lead check ─▶ inner loop (eq. 14) ─▶ joint-limit guard ─▶ torque limits ─▶ τ

:func:`observe` runs up to the observer, :func:`control` from the dynamics
on; between them the caller runs Pinocchio's two algorithms on its
``pin.Data``. Every part's records live in two flat buffers, floats and
integers, cut by :func:`step_views` (the observer's records follow, cut by the
observer's own layout kernel). Run as Python or compiled (:func:`compile_step`),
the step is these functions.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from ._jit import compile_entry, entry_point, is_layout, kernel, layout, take
from ._linalg import copy, copy2
from .admittance import (
    AdmittanceParams,
    AdmittanceRecord,
    admittance_step,
    admittance_views,
    deadband,
    level_of,
)
from .backstepping import InnerParams, InnerState, inner, inner_views
from .detection import DetectorParams, detect, detector_views
from .dynamics import (
    DynamicsParams,
    DynamicsState,
    DynamicsWork,
    PinocchioViews,
    dynamics_param_views,
    dynamics_update,
    dynamics_views,
    hand_velocity,
    solve_mass,
)
from .exceptions import ParameterError
from .friction import FrictionParams, friction_views
from .limits import (
    GuardParams,
    GuardWork,
    LimiterParams,
    applied_acceleration,
    guard,
    guard_views,
    limit_torque,
    limiter_views,
)
from .observers.base import EstimateState, estimate, estimate_views, observer_update
from .reference import (
    CAUGHT,
    HELD_BACK,
    REF,
    REFLEX,
    SIGMA_FALLING,
    TARGET,
    ReferenceParams,
    ReferenceState,
    hold_back,
    lead_excess,
    lead_ratio,
    new_id,
    reference_views,
    shape,
)
from .stability import StabilizerParams, StabilizerState, stabilize, stabilizer_views
from .status import (
    COLLISION,
    CONTACT,
    DAMPING_RAISED,
    FAULT,
    JOINT_LIMIT,
    LIMIT_CYCLE,
    NEAR_SINGULAR,
    OVERSPEED,
    PERIOD,
    REFERENCE_SATURATED,
    SAMPLE_FROZEN,
    SAMPLE_REJECTED,
    TAKEOVER,
    WEIGHT_HELD,
)
from .supervision import (
    FROZEN,
    SupervisorParams,
    SupervisorState,
    out_of_control,
    supervise,
    supervisor_views,
    swinging,
)
from .tare import (
    NEW_WEIGHT,
    TareParams,
    TareState,
    WeightParams,
    WeightState,
    tare_views,
    tared,
    watch_weight,
    weight_views,
)
from .task import TaskParams, TaskWork, displace, pose_error, task_views

# what observe() returns
GO = 0  # run Pinocchio and control()
STOP = 1  # faulted: run Pinocchio and control(), which commands the controlled stop

# the integer buffer's header: the dimensions, and where Pinocchio's addresses are
H_N, H_NQ, H_M, H_ORDER, H_LEVELS, H_PIN = range(6)
HEADER = 6


class ControlState(NamedTuple):
    """What the step hands from one part to the next, and from one period to the next.

    Attributes:
        status: The Status bits of the step (1,) (int).
        tau: The torque of the last step, as applied (n,) [N·m].
        acc: The joint acceleration it commands, ``M⁻¹(τ − n)`` (n,): the
            observer's model term for the next period.
        wrench: What the admittance was given (m,) [N, N·m].
        hand: The hand's task velocity ``J x̂2`` (m,).
        dt: The period (1,) [s].
        stop_rate: The controlled stop's rate (1,) [1/s] (see :func:`brake`).
        fault_dist: The disturbance when the fault came, its short-time mean
            (n,), which the controlled stop keeps compensating
            (:func:`hold_disturbance`).
        braking: (1,) (int): 1 while an arm taken over moving is brought to
            rest (:func:`brake` on the observed state, the live disturbance
            estimate; no task) before it is held.
    """

    status: np.ndarray
    tau: np.ndarray
    acc: np.ndarray
    wrench: np.ndarray
    hand: np.ndarray
    dt: np.ndarray
    stop_rate: np.ndarray
    fault_dist: np.ndarray
    braking: np.ndarray


class Step(NamedTuple):
    """Every part's records but the observer's (see :func:`step_views`)."""

    task: TaskParams
    tw: TaskWork
    dp: DynamicsParams
    fp: FrictionParams
    ds: DynamicsState
    dw: DynamicsWork
    est: EstimateState
    sp: SupervisorParams
    ss: SupervisorState
    tp: TareParams
    ts: TareState
    wp: WeightParams
    ws: WeightState
    det: DetectorParams
    stp: StabilizerParams
    sts: StabilizerState
    rp: ReferenceParams
    rs: ReferenceState
    ap: AdmittanceParams
    ar: AdmittanceRecord
    ip: InnerParams
    ist: InnerState
    gp: GuardParams
    gw: GuardWork
    lp: LimiterParams
    ctl: ControlState


@layout
def step_views(B: np.ndarray, ints: np.ndarray) -> tuple[Step, int, int]:
    """The parts' records in the buffers, and where the observer's begin."""
    n, nq, m, levels = ints[H_N], ints[H_NQ], ints[H_M], ints[H_LEVELS]
    ob, oi = 0, HEADER
    task, tw, ob, oi = task_views(B, ints, ob, oi, m)
    dp, ob = dynamics_param_views(B, ob, n, m)
    fp, ob, oi = friction_views(B, ints, ob, oi, n)
    ds, dw, ob = dynamics_views(B, ob, n, nq, m)
    est, ob = estimate_views(B, ob, n, m)
    sp, ss, ob, oi = supervisor_views(B, ints, ob, oi, n)
    tp, ts, ob, oi = tare_views(B, ints, ob, oi, n)
    wp, ws, ob, oi = weight_views(B, ints, ob, oi, n, m)
    det, ob, oi = detector_views(B, ints, ob, oi, n, m)
    stp, sts, ob, oi = stabilizer_views(B, ints, ob, oi, m)
    rp, rs, ob, oi = reference_views(B, ints, ob, oi, m)
    ap, ar, ob, oi = admittance_views(B, ints, ob, oi, m, levels)
    ip, ist, ob, oi = inner_views(B, ints, ob, oi, n, m)
    gp, gw, ob, oi = guard_views(B, ints, ob, oi, n, m)
    lp, ob, oi = limiter_views(B, ints, ob, oi, n)
    status, oi = take(ints, oi, 1)
    tau, ob = take(B, ob, n)
    acc, ob = take(B, ob, n)
    wrench, ob = take(B, ob, m)
    hand, ob = take(B, ob, m)
    dt, ob = take(B, ob, 1)
    stop_rate, ob = take(B, ob, 1)
    fault_dist, ob = take(B, ob, n)
    braking, oi = take(ints, oi, 1)
    ctl = ControlState(status, tau, acc, wrench, hand, dt, stop_rate, fault_dist, braking)
    step = Step(
        task, tw, dp, fp, ds, dw, est, sp, ss, tp, ts, wp, ws, det, stp, sts, rp, rs, ap, ar, ip,
        ist, gp, gw, lp, ctl,
    )  # fmt: skip
    return step, ob, oi


# ---------------------------------------------------------------- the step
@kernel
def observe(q: np.ndarray, s: Step, op: Any, os: Any) -> int:
    """Measure, supervise, observe: ``GO`` (``s.ds.q``, ``s.ds.v`` to evaluate), or ``STOP``.

    A sample the supervisor rejects (not finite, a jump, beyond a limit,
    frozen) is replaced by the prediction; ``max_rejections`` in a row are a
    fault. In a fault (``STOP``: the controlled stop) the samples are still
    observed while they are trusted (a fault of the period: the loop
    stalled, the encoders did not); once ``max_rejections`` were rejected in
    a row, or one is not finite, none is: the model carries the state on
    (:func:`coast`).
    """
    ctl, ds, ss, est = s.ctl, s.ds, s.ss, s.est
    faulted = ctl.status[0] & FAULT
    if faulted:
        # why; the limits' bits are the step's
        ctl.status[0] &= FAULT | SAMPLE_REJECTED | SAMPLE_FROZEN | PERIOD | LIMIT_CYCLE | OVERSPEED
        total = 0.0
        for j in range(q.size):
            total += q[j]
        if not math.isfinite(total):
            ss.rejections[0] = s.sp.max_rejections[0]
        if ss.rejections[0] >= s.sp.max_rejections[0]:
            coast(ds, ctl, ctl.fault_dist, s.sp)
            return STOP
    else:
        ctl.status[0] = 0
    verdict = supervise(s.sp, ss, q, ds.q, ds.v, ctl.acc, est.dist, ctl.dt[0])
    if verdict:
        ctl.status[0] |= SAMPLE_REJECTED | (SAMPLE_FROZEN if verdict == FROZEN else 0)
        if ss.rejections[0] >= s.sp.max_rejections[0]:
            if not faulted:
                ctl.status[0] |= FAULT
                hold_disturbance(s)
            coast(ds, ctl, ctl.fault_dist, s.sp)
            return STOP
    q_used = ss.q_used
    observer_update(op, os, q_used, ctl.acc, ds.v, est.dist)
    copy(q_used, ds.q)
    # (an arm taken over moving is braked as in the stop itself: not yet under control)
    if not faulted and not ctl.braking[0]:
        if out_of_control(s.sp, ss, ds.v):
            ctl.status[0] |= FAULT | OVERSPEED
            hold_disturbance(s)
            return STOP
        if swinging(s.sp, ss, ds.v, ctl.dt[0]):
            ctl.status[0] |= FAULT | LIMIT_CYCLE
            hold_disturbance(s)
            return STOP
    return STOP if faulted else GO


@kernel
def hold_disturbance(s: Step) -> None:
    """``fault_dist ← M⁻¹ τ̄_ext``: what the controlled stop keeps compensating.

    The residual's short-time mean (the tare's, about 50 ms), not its last
    value: a load the model lacks is steady, the encoders' noise in the
    estimate is not (on 20-bit encoders the last value, integrated over a
    model-carried stop, left the arm turning at 0.03 rad/s). A mean younger
    than three of its windows (a fault soon after a start) has not reached
    the load yet: the last estimate then.
    """
    if s.ts.age[0] < 3.0 * s.tp.s[3]:
        copy(s.est.dist, s.ctl.fault_dist)
        return
    copy(s.ts.torque_mean, s.ctl.fault_dist)
    solve_mass(s.ds, s.dw, s.ctl.fault_dist)


@kernel
def coast(ds: DynamicsState, ctl: ControlState, dist: np.ndarray, sp: SupervisorParams) -> None:
    """One period of the model under the torque applied: the state of a stop on no sample.

    When no sample is trusted the state the stop acts on is the last trusted
    one, carried on (semi-implicit Euler) by the model under the torque the
    joints were given, and by the disturbance estimated last (a load the
    model lacks keeps pulling). No faster than the speed the supervisor faults
    at and within the range a sample may have, where the joint stops: the arm
    cannot do more, and past its limits the integration grows without bound
    (from 4.6 times the velocity limits it reached 304 rad/s in 5 s; from
    11 times, a non-finite torque).
    """
    h = ctl.dt[0]
    for j in range(ds.v.size):
        v = ds.v[j] + h * (ctl.acc[j] + dist[j])
        v = min(max(v, -sp.fast[j]), sp.fast[j])
        q = ds.q[j] + h * v
        if q < sp.lower[j] or q > sp.upper[j]:
            q = min(max(q, sp.lower[j]), sp.upper[j])
            v = 0.0
        ds.v[j] = v
        ds.q[j] = q


@kernel
def brake(lp: LimiterParams, ctl: ControlState, ist: InnerState, ds: DynamicsState,
          dw: DynamicsWork, dist: np.ndarray, first: bool) -> None:  # fmt: skip
    """The controlled stop: ``τ = n(q, v) + M(q) (−r v − d̂)``, limited.

    Gravity, the modelled friction and what the disturbance estimate held
    when the fault came (a load the model lacks), and a deceleration that
    takes every joint velocity down as ``exp(−r t)`` (``r`` the stop rate):
    the hand stops within its speed over ``r``, then the torque is what
    holds it there. The state is the observer's while samples are trusted,
    the model's (:func:`coast`) after. (Also how an arm taken over moving is
    brought to rest, with the live estimate ``d̂``; ``first``: no torque before.)
    """
    rate = ctl.stop_rate[0]
    n = ds.v.size
    for j in range(n):
        ist.qdd[j] = -rate * ds.v[j] - dist[j]
    for i in range(n):
        total = ds.nle[i]
        for j in range(n):
            total += ds.M[i, j] * ist.qdd[j]
        ist.tau[i] = total
    apply(lp, ctl, ist, ds, dw, first)


@kernel
def enter_reflex(
    task: TaskParams,
    tw: TaskWork,
    rs: ReferenceState,
    ds: DynamicsState,
    x: np.ndarray,
    hand: np.ndarray,
) -> None:
    """Stop the task where the hand is caught, and stay compliant.

    The commanded pose stays continuous: the reference restarts at
    ``hand ⊖ e`` (``e`` the admittance's displacement, ``x_c = x_d ⊕ e``),
    at the hand's speed less ``ė``, and goes within its limits to the pose
    where the hand was caught, where it stops. The admittance keeps
    yielding to the force estimate. Holding the hand still instead (the
    admittance stopped, the estimate still cancelled) is an integrator
    against an obstacle: each newton the obstacle pushes back with is
    echoed by the compensation, and a UR5 pinned on a MuJoCo wall was
    pushing 420 N after 1.3 s. Pinned, the arm now lets go to the force
    the reference leaves (none once it is back at the caught pose); pushed
    in free space, it yields ``F/K`` from there.
    """
    m = rs.e.size
    for a in range(m):
        rs.e[a] = -x[a]
    displace(task, tw, ds.pos, ds.rot, rs.e, rs.ref.pos, rs.ref.rot)
    for a in range(m):
        rs.ref.vel[a] = hand[a] - x[m + a]
        rs.ref.acc[a] = 0.0
    rs.ids[REF] = new_id(rs)
    copy(ds.pos, rs.caught.pos)
    copy2(ds.rot, rs.caught.rot)
    rs.ids[CAUGHT] = new_id(rs)
    rs.flags[REFLEX] = 1


@kernel
def control(s: Step, op: Any, os: Any, pv: PinocchioViews, out: np.ndarray) -> None:
    """Everything after Pinocchio: the torque into ``out`` (see the module docstring)."""
    ds, dw, est, ctl, rs, ar = s.ds, s.dw, s.est, s.ctl, s.rs, s.ar
    m = rs.e.size
    status = ctl.status
    # dynamics and the force estimate at (q, x̂2)
    dynamics_update(s.dp, s.fp, s.task, ds, dw, pv)
    if status[0] & FAULT:  # no estimate, no task: the controlled stop
        brake(s.lp, ctl, s.ist, ds, dw, ctl.fault_dist, False)
        copy(ctl.tau, out)
        return
    estimate(op, os, ds, dw, s.fp, est, ctl.tau, pv)
    hand_velocity(ds, ctl.hand)
    # what the admittance is given: tared, checked for contact, deadbanded
    tared(s.tp, s.ts, est.torque, est.wrench, ds.F_pinv, ctl.wrench)
    if ctl.braking[0]:  # an arm taken over moving: to rest first, no task yet
        status[0] |= TAKEOVER
        brake(s.lp, ctl, s.ist, ds, dw, est.dist, False)
        copy(ctl.tau, out)
        return
    if s.wp.on[0]:
        weight = watch_weight(s.wp, s.ws, s.ts, est.torque, ctl.wrench, ds.F_pinv)
        if weight:
            status[0] |= WEIGHT_HELD
        if weight == NEW_WEIGHT and s.stp.on[0]:  # a zero moved, no impact: the filters too
            for a in range(m):
                s.sts.last[a] -= s.ws.step[a]
                s.sts.mean[a] -= s.ws.step[a]
    if s.det.on[0]:
        level = detect(s.det, s.ts.torque, ctl.wrench)
        if level >= 1:
            status[0] |= CONTACT
            if level == 2 and not rs.flags[REFLEX]:
                enter_reflex(s.task, s.tw, rs, ds, ar.x, ctl.hand)
    if rs.flags[REFLEX]:
        status[0] |= COLLISION
    deadband(s.ap, ctl.wrench)
    # contact stability: the damping's level
    if s.stp.on[0]:
        factor = stabilize(s.stp, s.sts, ctl.wrench, ctl.hand)
        if s.sts.flags[4]:  # oscillating on at the most damping: a limit cycle, stop
            status[0] |= FAULT | LIMIT_CYCLE
            hold_disturbance(s)
            brake(s.lp, ctl, s.ist, ds, dw, ctl.fault_dist, False)
            copy(ctl.tau, out)
            return
        if factor != ar.asked[0]:
            ar.asked[0] = factor
            ar.level[0] = level_of(factor)
            if 2.0 ** (ar.level[0] / 8) > 1.0:
                status[0] |= DAMPING_RAISED
        elif 2.0 ** (ar.level[0] / 8) > 1.0:
            status[0] |= DAMPING_RAISED
    # the reference: slowed near a singularity as (σ/σ_t)², stopped while σ keeps falling
    # (with a hysteresis of 0.1 % of the threshold: σ's ripple must not start and stop it
    # every period) or while it is held back; in the reflex, to where the hand was caught
    sigma, threshold = ds.sigma[0], s.dp.sigma_thr[0]
    near = sigma < threshold
    scale = max((sigma / threshold) ** 2, 0.01) if near else 1.0
    band = s.rp.s[2]
    if sigma < rs.sigma_anchor[0] - band:
        rs.flags[SIGMA_FALLING] = 1
        rs.sigma_anchor[0] = sigma
    elif sigma > rs.sigma_anchor[0] + band:
        rs.flags[SIGMA_FALLING] = 0
        rs.sigma_anchor[0] = sigma
    stop = (near and rs.flags[SIGMA_FALLING] != 0) or rs.flags[HELD_BACK] != 0
    if rs.flags[REFLEX] and rs.ids[TARGET] != rs.ids[CAUGHT]:
        copy(rs.caught.pos, rs.target.pos)
        copy2(rs.caught.rot, rs.target.rot)
        for a in range(m):
            rs.target.vel[a] = 0.0
            rs.target.acc[a] = 0.0
        rs.ids[TARGET] = rs.ids[CAUGHT]
    if shape(s.rp, rs, s.task, s.tw, 0.0 if stop else scale):
        status[0] |= REFERENCE_SATURATED
    # the admittance: x_c = x_d ⊕ e
    admittance_step(s.ap, ar, ctl.wrench)
    x, ref, cmd = ar.x, rs.ref, rs.cmd
    displace(s.task, s.tw, ref.pos, ref.rot, x[:m], cmd.pos, cmd.rot)
    for a in range(m):
        cmd.vel[a] = ref.vel[a] + x[m + a]
        cmd.acc[a] = ref.acc[a] + x[2 * m + a]
    # out of reach (past the lead): the reference is held back and the hand stops, until
    # it is within half its lead again; in the reflex the reference follows the hand closely
    pose_error(s.task, s.tw, ds.pos, ds.rot, cmd.pos, cmd.rot, rs.z1)
    lead_scale = scale * s.rp.s[1] if rs.flags[REFLEX] else scale
    excess = lead_excess(s.rp, rs.z1, lead_scale, rs.excess)
    if not excess and rs.flags[HELD_BACK]:
        rs.flags[HELD_BACK] = 1 if lead_ratio(s.rp, rs.z1, lead_scale) > 0.5 else 0
    else:
        rs.flags[HELD_BACK] = 1 if excess else 0
    if excess:
        hold_back(s.rp, rs, s.task, s.tw)
        displace(s.task, s.tw, cmd.pos, cmd.rot, rs.excess, cmd.pos, cmd.rot)
        for a in range(m):
            cmd.vel[a] = ref.vel[a] + x[m + a]
            cmd.acc[a] = ref.acc[a] + x[2 * m + a]
            rs.z1[a] -= rs.excess[a]
        status[0] |= REFERENCE_SATURATED
    if near:
        status[0] |= NEAR_SINGULAR
    # the inner loop, the joint limits, the torque limits
    inner(s.ip, s.ist, ds, est.dist, rs.z1, cmd.vel, cmd.acc, ctl.hand)
    if s.gp.on[0] and guard(s.gp, s.gw, s.dp, ds, s.ist, est.dist, s.lp.change, ctl.dt[0]):
        status[0] |= JOINT_LIMIT
    apply(s.lp, ctl, s.ist, ds, dw, False)
    copy(ctl.tau, out)


@kernel
def apply(
    lp: LimiterParams,
    ctl: ControlState,
    ist: InnerState,
    ds: DynamicsState,
    dw: DynamicsWork,
    first: bool,
) -> None:
    """The inner loop's torque within the limits (no rate limit for the ``first``) as applied.

    A limited torque no longer produces the commanded acceleration: the
    observer is told the acceleration of the torque actually applied.
    """
    if first:
        for j in range(ctl.tau.size):
            ctl.tau[j] = ist.tau[j]  # no rate limit from a previous torque
    bits = limit_torque(lp, ist.tau, ctl.tau)
    ctl.status[0] |= bits
    copy(ist.tau, ctl.tau)
    if bits:
        applied_acceleration(ds, dw, ctl.tau, ctl.acc)
    else:
        copy(ist.qdd, ctl.acc)


@kernel
def start(s: Step, first: bool) -> None:
    """The torque of :meth:`reset`: the reference at the hand, or braking (see ``braking``).

    ``first``: no torque came before (no rate limit); otherwise the rate limit
    applies from the last one (an arm taken over after its motion was measured).
    """
    ds, rs, ctl = s.ds, s.rs, s.ctl
    m = rs.e.size
    hand_velocity(ds, ctl.hand)
    if ctl.braking[0]:
        ctl.status[0] |= TAKEOVER
        brake(s.lp, ctl, s.ist, ds, s.dw, s.est.dist, first)
        return
    pose_error(s.task, s.tw, ds.pos, ds.rot, ds.pos, ds.rot, rs.z1)
    for a in range(m):
        rs.e[a] = 0.0
    inner(s.ip, s.ist, ds, s.est.dist, rs.z1, rs.ref.vel, rs.ref.acc, ctl.hand)
    apply(s.lp, ctl, s.ist, ds, s.dw, first)


# ------------------------------------------------------------- compiling
_TEMPLATE = '''"""The compiled step's entry points (made by sensorless_admittance.pipeline)."""
from sensorless_admittance import pipeline as _pipeline
from sensorless_admittance._jit import read as _read
from sensorless_admittance.dynamics import PinocchioViews
from {module} import {views} as _observer_views

_H_N, _H_NQ, _H_ORDER, _H_PIN = _pipeline.H_N, _pipeline.H_NQ, _pipeline.H_ORDER, _pipeline.H_PIN


@njit(inline="always")
def _records(B, I):
    s, ob, oi = _pipeline.step_views(B, I)
    op, os, _, _ = _observer_views(B, I, ob, oi, I[_H_N], I[_H_ORDER])
    return s, op, os


@njit("int64(float64[:], float64[::1], int64[::1])")
def observe(q, B, I):
    s, op, os = _records(B, I)
    return _pipeline.observe(q, s, op, os)


@njit("void(float64[::1], int64[::1], float64[::1])")
def control(B, I, out):
    s, op, os = _records(B, I)
    n, a = I[_H_N], I[I[_H_PIN] :]
    pv = PinocchioViews(
        _read(a[0], n, n), _read(a[1], 1, n)[0], _read(a[2], n, 6), _read(a[3], 3, 3),
        _read(a[4], 1, 3)[0], _read(a[5], 1, 6)[0], _read(a[6], 1, 6)[0], _read(a[7], n, n),
        _read(a[8], 1, n)[0],
    )
    _pipeline.control(s, op, os, pv, out)
'''


class CompiledStep(NamedTuple):
    """The two compiled entry points (see :func:`compile_step`)."""

    observe: Callable[[np.ndarray, np.ndarray, np.ndarray], int]
    control: Callable[[np.ndarray, np.ndarray, np.ndarray], None]


def compile_step(observer_views: Callable[..., Any]) -> CompiledStep:
    """The step compiled for an observer (its layout kernel), from numba's cache if it has it.

    The first build on a machine takes tens of seconds; numba caches the
    machine code (see :func:`~sensorless_admittance._jit.compile_entry`).

    Raises:
        ParameterError: ``observer_views`` is not marked ``@layout``: numba would
            fail on it deep in the build (a function that returns views needs its
            runtime, which only layouts are compiled with).
    """
    if not is_layout(observer_views):
        raise ParameterError(
            "observer", getattr(observer_views, "__qualname__", observer_views),
            "an observer whose views function is marked @layout "
            "(sensorless_admittance._jit.layout; see docs/architecture.md)",
        )  # fmt: skip
    source = _TEMPLATE.format(module=observer_views.__module__, views=observer_views.__name__)
    module = compile_entry(source, "step")
    return CompiledStep(entry_point(module.observe), entry_point(module.control))
