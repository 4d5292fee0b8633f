r"""Reference shaping: the reference the controller follows never jumps.

A new reference (the *target* given to ``set_reference``) is reached along a
path whose task velocity and acceleration stay within limits, per task axis:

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

While no limit acts the shaped reference *is* the target, with the target's
own velocity and acceleration (a smooth path within the limits passes through
unchanged).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ._jit import kernel, layout, take, take2
from ._linalg import copy, copy2
from ._validation import positive_real, readonly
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
    """

    velocity: float = 0.25
    angular_velocity: float = 1.0
    acceleration: float = 2.5
    angular_acceleration: float = 10.0
    lead: float = 0.01
    angular_lead: float = 0.03

    def __post_init__(self) -> None:
        for name in (
            "velocity", "angular_velocity", "acceleration", "angular_acceleration", "lead",
            "angular_lead",
        ):  # fmt: skip
            positive_real(getattr(self, name), name)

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
        lead: How far the command may lead the hand (m,) [m, rad].
        s: ``[h, reflex lead share, σ band]`` (3,): the period [s], the share of
            the lead kept in the collision reflex, the hysteresis of σ's trend.
        on: (1,) (int): 0 follows every target at once.
    """

    vmax: np.ndarray
    dv: np.ndarray
    two_ah2: np.ndarray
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
    rp = ReferenceParams(vmax, dv, two_ah2, lead, s, on)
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
        e[a] = v[a] * h - e[a]
    displace(task, tw, tgt.pos, tgt.rot, e, ref.pos, ref.rot)
    for a in range(m):
        ref.acc[a] = (v[a] - ref.vel[a]) / h
        ref.vel[a] = v[a]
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
    return ReferenceParams(
        readonly(np.array(vmax, float)),
        readonly(dv),
        readonly(2.0 / (amax * dt**2)),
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
