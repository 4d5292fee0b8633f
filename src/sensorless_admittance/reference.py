r"""Reference shaping: the reference the controller follows never jumps.

A new reference (the *target* given to ``set_reference``) is reached along a
path whose task velocity, acceleration and jerk stay within limits, per task
axis. Without a jerk limit the step is

.. math::

    v_k = \operatorname{clip}\Big(\operatorname{clip}\big(\tfrac{e_k}{h},\,
          v^*_k \pm \bar v(e_k)\big),\ \pm v_{max},\
          v_{k-1} \pm a_{max} h\Big), \qquad x_k = x^* \oplus (v_k h - e_k)

with ``e_k`` the task error from the shaped reference to the target
(``log(R* R_{k-1}ᵀ)`` for rotations), ``v*`` the target's own velocity, ``h``
the period and ``v̄(e) = a h (√(1/4 + 2|e|/(a h²)) − 1/2)`` the speed from which
braking by ``a_max h`` per period stops exactly on the target: it lands on the
target in one period when it can, brakes so as to stop on it, never overshoots
a fixed target and never exceeds the limits. The step is taken in the error
coordinates (``R_k = exp(v_k h − e_k) R*``), so what is left to turn shrinks
per axis exactly as a position error does (a turn about one axis stays about
that axis); the rotational velocity is the rate of those coordinates: the
angular velocity itself for a turn about one axis, and never below the angular
speed.

With a jerk limit ``j`` (the default) the acceleration also changes by at most
``j h`` per period: of the accelerations within that and ``±a_max``, each
period takes the one that goes most towards the target from which a stop
still ends on it (the fastest jerk-limited stop, :func:`stop_distance`) and
from which the speed can still level off at ``v_max``; it lands only with
the target's own acceleration. A step in the reference's acceleration is a
step in the torque: a Franka's drives take at most 1000 N·m/s, and a torque
stepped faster is clipped joint by joint, which turns the motion off its path
(without the jerk limit a 1 mm step of the Panda's hand from its home pose,
at 2.5 m/s² steps, went into a limit cycle and a fault).

While no limit acts the shaped reference *is* the target, with the target's
own velocity and acceleration (a smooth path within the limits passes through
unchanged, but for a few periods where its velocity crosses zero: measured
within 10 µm on sines up to 0.2 m/s, 2 m/s², 54 m/s³).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ._jit import kernel, layout, take, take2
from ._linalg import copy, copy2
from ._validation import positive_real, readonly
from .exceptions import ParameterError
from .task import TaskParams, TaskSpace, TaskWork, displace, pose_error


class TaskTarget(NamedTuple):
    """A task-space pose with velocity and acceleration.

    Attributes:
        position: Position in the world frame (3,) [m].
        rotation: Orientation, world from frame (3 x 3).
        velocity: Task velocity in axis order (m,) [m/s, rad/s], world axes.
        acceleration: Task acceleration in axis order (m,) [m/s², rad/s²].
    """

    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


@dataclass(frozen=True)
class ReferenceLimits:
    """Largest speed and acceleration of the shaped reference, per task axis.

    Attributes:
        velocity: Translational axes [m/s].
        angular_velocity: Rotational axes [rad/s].
        acceleration: Translational axes [m/s²].
        angular_acceleration: Rotational axes [rad/s²].
        lead: How far the commanded position may run ahead of the hand [m]:
            beyond it (a reference out of reach, past a joint limit, through a
            singularity) the reference is held back, so the hand stops at the
            boundary.
        angular_lead: The same for the orientation, per rotational axis [rad].
        jerk: Translational axes [m/s³] (``math.inf``: none; the acceleration
            then steps). The default reaches ``acceleration`` in 25 ms: the
            Panda's torque then changes by at most about 0.7 N·m per
            millisecond at its home pose, within its drives' 1000 N·m/s.
        angular_jerk: Rotational axes [rad/s³] (``math.inf``: none).
    """

    velocity: float = 0.25
    angular_velocity: float = 1.0
    acceleration: float = 2.5
    angular_acceleration: float = 10.0
    lead: float = 0.01
    angular_lead: float = 0.03
    jerk: float = 100.0
    angular_jerk: float = 400.0

    def __post_init__(self) -> None:
        for name in (
            "velocity", "angular_velocity", "acceleration", "angular_acceleration", "lead",
            "angular_lead",
        ):  # fmt: skip
            positive_real(getattr(self, name), name)
        for name in ("jerk", "angular_jerk"):
            value = getattr(self, name)
            real = isinstance(value, numbers.Real) and not isinstance(value, bool)
            if not (real and value > 0.0):
                raise ParameterError(name, value, "positive (math.inf for no jerk limit)")

    def per_axis_jerk(self, task: TaskSpace) -> np.ndarray:
        """The jerk limits in task order [m/s³, rad/s³] (``inf``: none)."""
        lin = task.rows < 3
        return readonly(np.where(lin, self.jerk, self.angular_jerk).astype(float))

    def per_axis(self, task: TaskSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(v_max, a_max, lead)`` in task order."""
        lin = task.rows < 3
        v = np.where(lin, self.velocity, self.angular_velocity)
        a = np.where(lin, self.acceleration, self.angular_acceleration)
        lead = np.where(lin, self.lead, self.angular_lead)
        return readonly(v.astype(float)), readonly(a.astype(float)), readonly(lead.astype(float))


class ReferenceParams(NamedTuple):
    """The shaping per task axis and period.

    Attributes:
        vmax: Speed limit (m,) [m/s, rad/s].
        dv: Speed change per period, ``a_max h`` (m,).
        two_ah2: ``2 / (a_max h²)`` (m,).
        jerk: Jerk limit (m,) [m/s³, rad/s³] (``inf``: none).
        lead: How far the command may lead the hand (m,) [m, rad].
        s: ``[h, reflex lead share, σ band]`` (3,): the period [s], the share of
            the lead kept in the collision reflex, the hysteresis of σ's trend.
        on: (1,) (int): 0 follows every target at once.
    """

    vmax: np.ndarray
    dv: np.ndarray
    two_ah2: np.ndarray
    jerk: np.ndarray
    lead: np.ndarray
    s: np.ndarray
    on: np.ndarray


class Pose(NamedTuple):
    """A :class:`TaskTarget` as arrays.

    Position (3,), rotation (3 x 3), velocity and acceleration (m,).
    """

    pos: np.ndarray
    rot: np.ndarray
    vel: np.ndarray
    acc: np.ndarray


class ReferenceState(NamedTuple):
    """The target, the shaped reference, the command and where a collision caught the hand.

    Attributes:
        ids: Identities ``[target, reference, caught, last given]`` (4,) (int): the
            reference *is* the target (it landed) when their identities are equal.
        flags: ``[reflex, held back, σ falling]`` (3,) (int).
        sigma_anchor: ``σ_min`` where its trend last changed (1,).
        e, v: Scratch (m,).
        z1: The task error of the hand from the command (m,) [m, rad].
        excess: The part of ``z1`` beyond the lead (m,).
    """

    target: Pose
    ref: Pose
    cmd: Pose
    caught: Pose
    ids: np.ndarray
    flags: np.ndarray
    sigma_anchor: np.ndarray
    e: np.ndarray
    v: np.ndarray
    z1: np.ndarray
    excess: np.ndarray


TARGET, REF, CAUGHT, LAST = 0, 1, 2, 3  # ReferenceState.ids
REFLEX, HELD_BACK, SIGMA_FALLING = 0, 1, 2  # ReferenceState.flags


@layout
def pose_views(B: np.ndarray, ob: int, m: int) -> tuple[Pose, int]:
    """A pose record in a float buffer."""
    pos, ob = take(B, ob, 3)
    rot, ob = take2(B, ob, 3, 3)
    vel, ob = take(B, ob, m)
    acc, ob = take(B, ob, m)
    return Pose(pos, rot, vel, acc), ob


@layout
def reference_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, m: int
) -> tuple[ReferenceParams, ReferenceState, int, int]:
    """The shaping's records in the step's buffers."""
    vmax, ob = take(B, ob, m)
    dv, ob = take(B, ob, m)
    two_ah2, ob = take(B, ob, m)
    jerk, ob = take(B, ob, m)
    lead, ob = take(B, ob, m)
    s, ob = take(B, ob, 3)
    on, oi = take(ints, oi, 1)
    target, ob = pose_views(B, ob, m)
    ref, ob = pose_views(B, ob, m)
    cmd, ob = pose_views(B, ob, m)
    caught, ob = pose_views(B, ob, m)
    ids, oi = take(ints, oi, 4)
    flags, oi = take(ints, oi, 3)
    anchor, ob = take(B, ob, 1)
    e, ob = take(B, ob, m)
    v, ob = take(B, ob, m)
    z1, ob = take(B, ob, m)
    excess, ob = take(B, ob, m)
    rp = ReferenceParams(vmax, dv, two_ah2, jerk, lead, s, on)
    rs = ReferenceState(target, ref, cmd, caught, ids, flags, anchor, e, v, z1, excess)
    return rp, rs, ob, oi


@kernel
def copy_pose(src: Pose, dst: Pose) -> None:
    """``dst ← src``."""
    copy(src.pos, dst.pos)
    copy2(src.rot, dst.rot)
    copy(src.vel, dst.vel)
    copy(src.acc, dst.acc)


@kernel
def new_id(rs: ReferenceState) -> int:
    """A new pose's identity."""
    rs.ids[LAST] += 1
    return rs.ids[LAST]


@kernel
def land(rs: ReferenceState) -> None:
    """The shaped reference becomes the target itself."""
    copy_pose(rs.target, rs.ref)
    rs.ids[REF] = rs.ids[TARGET]


@kernel
def stop_distance(w: float, a: float, jerk: float, a_max: float) -> float:
    """How far the fastest stop from speed ``w`` and acceleration ``a`` (along ``w``) goes.

    Within ``±a_max`` and a jerk of ``±jerk`` (finite), ending at rest with
    no acceleration: the acceleration ramps down to ``−a_p`` (``a_p ≤ a_max``),
    stays there, and ramps back to 0 as the speed reaches 0. 0 when the speed
    never turns forward again.
    """
    if w <= 0.0 and a <= 0.0:
        return 0.0
    j = jerk
    if a < 0.0 and w < a * a / (2.0 * j):  # at rest before the braking eases off
        t = (-a - math.sqrt(max(a * a - 2.0 * j * w, 0.0))) / j
        return max(w * t + 0.5 * a * t * t + j * t * t * t / 6.0, 0.0)
    reach = w + a * a / (2.0 * j)  # a_p² / j + a_p · hold: what the braking takes off
    if reach <= 0.0:
        return 0.0
    a_p = math.sqrt(j * reach)
    hold = 0.0
    if a_p > a_max:
        a_p = a_max
        hold = (reach - a_max * a_max / j) / a_max
    t1 = (a + a_p) / j
    d = w * t1 + 0.5 * a * t1 * t1 - j * t1 * t1 * t1 / 6.0
    w1 = w + a * t1 - 0.5 * j * t1 * t1
    d += w1 * hold - 0.5 * a_p * hold * hold
    w2 = w1 - a_p * hold
    t3 = a_p / j
    return d + w2 * t3 - 0.5 * a_p * t3 * t3 + j * t3 * t3 * t3 / 6.0


@kernel
def _can_stop(e: float, v0: float, a1: float, vt: float, at: float, h: float, a_max: float,
              jerk: float) -> bool:  # fmt: skip
    """Whether, after a period at acceleration ``a1``, a stop still ends at most on the target.

    ``e`` is to the target where it is this period; the step leaves ``e − v1 h`` of it,
    closed from then on at the speed and acceleration relative to the target's own
    (``vt``, ``at``).
    """
    v1 = v0 + a1 * h
    w = v1 - vt
    return stop_distance(w, a1 - at, jerk, a_max) + w * h <= e - v1 * h


@kernel
def jerk_limited_speed(e: float, v0: float, a0: float, vt: float, at: float, h: float,
                       a_max: float, jerk: float, vmax: float) -> float:  # fmt: skip
    """This period's speed on one axis, a target ``e`` away (see the module docstring).

    ``v0, a0``: the reference's speed and acceleration; ``vt, at``: the target's.
    """
    sg = 1.0 if e >= 0.0 else -1.0  # mirrored: the target ahead
    e, v0, a0, vt, at = sg * e, sg * v0, sg * a0, sg * vt, sg * at
    jh = jerk * h
    lo = max(a0 - jh, -a_max)
    hi = min(a0 + jh, a_max)
    room = vmax - v0  # the speed must still level off at v_max: v1 + a1² / (2 j) <= v_max
    cap = 2.0 * room / (math.sqrt(h * h + 2.0 * room / jerk) + h) if room >= 0.0 else room / h
    hi = min(hi, cap)
    if hi <= lo or not _can_stop(e, v0, lo, vt, at, h, a_max, jerk):
        return sg * (v0 + lo * h)  # brake as hard as the jerk allows
    if not _can_stop(e, v0, hi, vt, at, h, a_max, jerk):
        for _ in range(24):  # the boundary to a resolution of 2 j h / 2^24
            mid = 0.5 * (lo + hi)
            if _can_stop(e, v0, mid, vt, at, h, a_max, jerk):
                lo = mid
            else:
                hi = mid
        hi = lo
    return sg * (v0 + hi * h)


@kernel
def shape(
    rp: ReferenceParams,
    rs: ReferenceState,
    task: TaskParams,
    tw: TaskWork,
    speed_scale: float,
) -> bool:
    """The shaped reference of this period (see the module docstring); whether a limit held it.

    ``speed_scale`` in [0, 1] scales the speed limits (the controller lowers
    it near a singularity; 0 stops the reference).
    """
    m = rs.e.size
    if not rp.on[0]:
        land(rs)
        return False
    landed = rs.ids[REF] == rs.ids[TARGET]
    if landed and speed_scale >= 1.0:  # landed, target unchanged
        return False
    h = rp.s[0]
    tgt, ref, e, v = rs.target, rs.ref, rs.e, rs.v
    pose_error(task, tw, tgt.pos, tgt.rot, ref.pos, ref.rot, e)
    same = True
    any_land = False
    for a in range(m):
        v_land = e[a] / h
        # the speed from which braking by a·h per period stops exactly on the target
        # (√(1/4 + x) − 1/2 written as x / (√(1/4 + x) + 1/2): no cancellation near landing)
        x = rp.two_ah2[a] * abs(e[a])
        brake = rp.dv[a] * x / (math.sqrt(0.25 + x) + 0.5)
        va = min(max(v_land, tgt.vel[a] - brake), tgt.vel[a] + brake)
        vmax = rp.vmax[a] if speed_scale >= 1.0 else speed_scale * rp.vmax[a]
        va = min(max(va, -vmax), vmax)
        if speed_scale <= 0.0:  # held: stop as fast as the acceleration limit allows
            va = 0.0
        va = min(max(va, ref.vel[a] - rp.dv[a]), ref.vel[a] + rp.dv[a])
        jerk = rp.jerk[a]
        if speed_scale > 0.0 and jerk < math.inf:
            if va != v_land or abs(tgt.acc[a] - ref.acc[a]) > jerk * h:
                va = jerk_limited_speed(
                    e[a], ref.vel[a], ref.acc[a], tgt.vel[a], tgt.acc[a], h, rp.dv[a] / h,
                    jerk, vmax,
                )  # fmt: skip
        v[a] = va
        if va != v_land:
            same = False
        if v_land != 0.0:
            any_land = True
    if same:  # landed: follow the target itself
        land(rs)
        return (not landed) and speed_scale < 1.0 and any_land
    # step in the error coordinates, x_k = x* ⊕ (v h − e): a rotation stepped as
    # exp(v h) R would not commute with the remaining rotation, and per-axis steps then
    # feed one axis into the others (unstable beyond about 1.9 rad still to turn)
    for a in range(m):
        if speed_scale > 0.0 and v[a] == e[a] / h:  # this axis lands: on as the target
            ref.acc[a] = tgt.acc[a]
            ref.vel[a] = tgt.vel[a]
        else:
            ref.acc[a] = (v[a] - ref.vel[a]) / h
            ref.vel[a] = v[a]
        e[a] = v[a] * h - e[a]
    displace(task, tw, tgt.pos, tgt.rot, e, ref.pos, ref.rot)
    rs.ids[REF] = new_id(rs)
    return True


@kernel
def lead_ratio(rp: ReferenceParams, z1: np.ndarray, scale: float) -> float:
    """How much of its lead (times ``scale``) a tracking error uses, ``max |e| / lead``."""
    ratio = -math.inf
    for a in range(z1.size):
        lead = rp.lead[a] if scale >= 1.0 else scale * rp.lead[a]
        ratio = max(ratio, abs(z1[a]) / lead)
    return ratio


@kernel
def lead_excess(rp: ReferenceParams, z1: np.ndarray, scale: float, excess: np.ndarray) -> bool:
    """The part of a tracking error ``p − p_c`` beyond the lead (times ``scale``); whether any."""
    out = False
    for a in range(z1.size):
        lead = rp.lead[a] if scale >= 1.0 else scale * rp.lead[a]
        if abs(z1[a]) > lead:
            out = True
    if out:
        for a in range(z1.size):
            lead = rp.lead[a] if scale >= 1.0 else scale * rp.lead[a]
            excess[a] = z1[a] - min(max(z1[a], -lead), lead)
    return out


@kernel
def hold_back(rp: ReferenceParams, rs: ReferenceState, task: TaskParams, tw: TaskWork) -> None:
    """Move the shaped reference by ``rs.excess``; it brakes on those axes.

    (Within the acceleration limit: a velocity step would be a step in the
    inner loop's damping term ``(k1 + k2) ẋ_c``.) The caller stops it while it
    is held back.
    """
    ref = rs.ref
    displace(task, tw, ref.pos, ref.rot, rs.excess, ref.pos, ref.rot)
    dt = rp.s[0]
    for a in range(rs.e.size):
        rv = ref.vel[a]
        if rs.excess[a] != 0.0:
            v = rv - min(max(rv, -rp.dv[a]), rp.dv[a])
        else:
            v = rv
        ref.acc[a] = (v - rv) / dt
        ref.vel[a] = v
    rs.ids[REF] = new_id(rs)


def reference_params(task: TaskSpace, limits: ReferenceLimits | None, dt: float,
                     reflex_lead: float, sigma_band: float) -> ReferenceParams:  # fmt: skip
    """The shaping's parameter record."""
    dt = positive_real(dt, "dt")
    m = task.dim
    if limits is None:
        vmax = amax = lead = np.full(m, math.inf)
    else:
        vmax, amax, lead = limits.per_axis(task)
    dv = amax * dt
    jerk = np.full(m, math.inf) if limits is None else limits.per_axis_jerk(task)
    return ReferenceParams(
        readonly(np.array(vmax, float)),
        readonly(dv),
        readonly(2.0 / (amax * dt**2)),
        readonly(np.array(jerk, float)),
        readonly(np.array(lead, float)),
        readonly(np.array([dt, reflex_lead, sigma_band])),
        readonly(np.array([int(limits is not None)], np.int64)),
    )


def target_of(pose: Pose) -> TaskTarget:
    """A read-only copy of a pose record as a :class:`TaskTarget`."""
    return TaskTarget(
        readonly(pose.pos.copy()),
        readonly(pose.rot.copy()),
        readonly(pose.vel.copy()),
        readonly(pose.acc.copy()),
    )
