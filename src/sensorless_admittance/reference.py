r"""Reference shaping: the reference the controller follows never jumps.

A new reference (the *target* given to ``set_reference``) is reached along a
path whose task velocity and acceleration stay within limits, per task axis:

.. math::

    v_k = \operatorname{clip}\Big(\operatorname{clip}\big(\tfrac{e_k}{h},\,
          v^*_k \pm \sqrt{2 a_{max} |e_k|}\big),\ \pm v_{max},\
          v_{k-1} \pm a_{max} h\Big), \qquad x_k = x_{k-1} \oplus v_k h

with ``e_k`` the task error from the shaped reference to the target, ``v*``
the target's own velocity and ``h`` the period: it lands on the target in one
period when it can, brakes so as to stop on it, and never exceeds the limits.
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
    """

    velocity: float = 0.25
    angular_velocity: float = 1.0
    acceleration: float = 2.5
    angular_acceleration: float = 10.0

    def __post_init__(self) -> None:
        for name in ("velocity", "angular_velocity", "acceleration", "angular_acceleration"):
            positive_real(getattr(self, name), name)

    def per_axis(self, task: TaskSpace) -> tuple[np.ndarray, np.ndarray]:
        """``(v_max, a_max)`` in task order."""
        lin = task.rows < 3
        v = np.where(lin, self.velocity, self.angular_velocity)
        a = np.where(lin, self.acceleration, self.angular_acceleration)
        return readonly(v.astype(float)), readonly(a.astype(float))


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
            self._vmax = self._amax = np.full(task.dim, math.inf)
        else:
            self._vmax, self._amax = limits.per_axis(task)
        self._dv = self._amax * self._dt
        self._two_a = 2.0 * self._amax
        self._ref: TaskTarget | None = None

    @property
    def limits(self) -> ReferenceLimits | None:
        """The limits (``None``: no shaping)."""
        return self._limits

    def reset(self, start: TaskTarget) -> None:
        """Start at rest on ``start``."""
        self._ref = start

    def step(self, target: TaskTarget) -> tuple[TaskTarget, bool]:
        """The shaped reference of this period, and whether a limit held it back."""
        ref = self._ref
        if ref is target or ref is None or self._limits is None:  # landed, or no shaping
            self._ref = target
            return target, False
        task, h = self._task, self._dt
        e = task.pose_error(target.position, target.rotation, ref.position, ref.rotation)
        v_land = e / h
        brake = np.sqrt(self._two_a * np.abs(e))
        v = np.clip(v_land, target.velocity - brake, target.velocity + brake)
        v = np.clip(v, -self._vmax, self._vmax)
        v = np.clip(v, ref.velocity - self._dv, ref.velocity + self._dv)
        if np.array_equal(v, v_land):  # landed: follow the target itself
            self._ref = target
            return target, False
        pos, rot = task.displace(ref.position, ref.rotation, v * h)
        acc = (v - ref.velocity) / h
        self._ref = TaskTarget(readonly(pos), readonly(rot), readonly(v), readonly(acc))
        return self._ref, True
