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

from ._validation import positive_real, readonly
from .exceptions import NotResetError
from .task import TaskSpace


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


class ReferenceShaper:
    """Moves a reference towards a target within :class:`ReferenceLimits`.

    Args:
        task: The task space.
        limits: The limits, or ``None`` to follow every target at once.
        dt: Period [s].
    """

    def __init__(self, task: TaskSpace, limits: ReferenceLimits | None, dt: float):
        self._task = task
        self._dt = positive_real(dt, "dt")
        self._limits = limits
        if limits is None:
            self._vmax = self._amax = self._lead = np.full(task.dim, math.inf)
        else:
            self._vmax, self._amax, self._lead = limits.per_axis(task)
        self._dv = self._amax * self._dt
        self._two_over_ah2 = 2.0 / (self._amax * self._dt**2)
        self._ref: TaskTarget | None = None

    @property
    def limits(self) -> ReferenceLimits | None:
        """The limits (``None``: no shaping)."""
        return self._limits

    def reset(self, start: TaskTarget) -> None:
        """Start at rest on ``start``."""
        self._ref = start

    def step(self, target: TaskTarget, speed_scale: float = 1.0) -> tuple[TaskTarget, bool]:
        """The shaped reference of this period, and whether a limit held it back.

        Args:
            target: Where the reference should go.
            speed_scale: Factor [0, 1] on the velocity limits (the controller
                lowers it near a singularity; 0 stops the reference).
        """
        ref = self._ref
        if ref is None or self._limits is None:  # no shaping
            self._ref = target
            return target, False
        if ref is target and speed_scale >= 1.0:  # landed, target unchanged
            return target, False
        task, h = self._task, self._dt
        e = task.pose_error(target.position, target.rotation, ref.position, ref.rotation)
        v_land = e / h
        # the speed from which braking by a·h per period stops exactly on the target
        # (√(1/4 + x) − 1/2 written as x / (√(1/4 + x) + 1/2): no cancellation near landing)
        x = self._two_over_ah2 * np.abs(e)
        brake = self._dv * x / (np.sqrt(0.25 + x) + 0.5)
        v = np.clip(v_land, target.velocity - brake, target.velocity + brake)
        vmax = self._vmax if speed_scale >= 1.0 else speed_scale * self._vmax
        v = np.clip(v, -vmax, vmax)
        if speed_scale <= 0.0:  # held: stop as fast as the acceleration limit allows
            v = np.zeros_like(v)
        v = np.clip(v, ref.velocity - self._dv, ref.velocity + self._dv)
        if np.array_equal(v, v_land):  # landed: follow the target itself
            self._ref = target
            return target, ref is not target and speed_scale < 1.0 and bool(v_land.any())
        # step in the error coordinates, x_k = x* ⊕ (v h − e): a rotation stepped as
        # exp(v h) R would not commute with the remaining rotation, and per-axis steps then
        # feed one axis into the others (unstable beyond about 1.9 rad still to turn)
        pos, rot = task.displace(target.position, target.rotation, v * h - e)
        acc = (v - ref.velocity) / h
        self._ref = TaskTarget(readonly(pos), readonly(rot), readonly(v), readonly(acc))
        return self._ref, True

    def lead_ratio(self, error: np.ndarray, scale: float = 1.0) -> float:
        """How much of its lead (times ``scale``) a tracking error uses, ``max |e| / lead``."""
        lead = self._lead if scale >= 1.0 else scale * self._lead
        return float(np.max(np.abs(error) / lead))

    def lead_excess(self, error: np.ndarray, scale: float = 1.0) -> np.ndarray | None:
        """The part of a tracking error ``p − p_c`` (task order) beyond the allowed lead.

        ``None`` when the command is within its lead (times ``scale``) on every axis.
        """
        lead = self._lead if scale >= 1.0 else scale * self._lead
        if not (np.abs(error) > lead).any():
            return None
        return error - np.clip(error, -lead, lead)

    def hold_back(self, correction: np.ndarray) -> TaskTarget:
        """Move the shaped reference by ``correction`` (task order); it brakes on those axes.

        The caller stops it (``speed_scale = 0``) while it is held back.
        """
        ref = self._ref
        if ref is None:
            raise NotResetError("reference shaper")
        pos, rot = self._task.displace(ref.position, ref.rotation, correction)
        # it brakes within the acceleration limit, on the axes held back: a velocity step
        # would be a step in the inner loop's damping term (k1 + k2) ẋ_c
        held = correction != 0.0
        v = np.where(held, ref.velocity - np.clip(ref.velocity, -self._dv, self._dv), ref.velocity)
        acc = (v - ref.velocity) / self._dt
        self._ref = TaskTarget(readonly(pos), readonly(rot), readonly(v), readonly(acc))
        return self._ref
