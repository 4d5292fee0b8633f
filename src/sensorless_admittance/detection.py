"""Contact and collision detection on the force estimate, in joint and task space.

Two levels, as on the Franka: past a *contact* threshold a step is flagged
(``Status.CONTACT``); past a *collision* threshold the controller's reflex
stops the admittance motion and holds the arm where it is
(``Status.COLLISION``) until ``resume()``. Each level is checked per joint on
the external-torque estimate and per task axis on the wrench estimate, both as
the admittance sees them (after :meth:`~sensorless_admittance.AdmittanceController.tare`).

The default levels are Franka's, scaled to the arm. On a Franka (libfranka's
``setCollisionBehavior`` in its examples): 20, 20, 18, 18, 16, 14, 12 N·m per
joint and 20 N / 25 N·m per task axis, for contact. Any other arm gets
``20/87`` of each joint's effort limit (Franka's share on its four big joints)
and 20 N / 25 N·m times ``s = max(1, Σ τ_max / 384 N·m)``, its joints' effort
limits summed over the Franka's: motors are sized for the arm's own weight and
payload, so a heavier, stronger arm (a UR5: s = 1.39, a UR10: 2.5) reads larger
forces at a touch and is built to take them (at the Franka's 40 N a UR10 touching
a surface at 20 mm/s was stopped by its reflex). The task levels are not scaled
below the Franka's: the presets press 20 N whatever the arm, and a lighter arm's
touch-down on them reads more than that (the SO-100's demo: 19 N, against 18 N
scaled to its file's effort limits). An arm without finite, positive effort
limits keeps the Franka's task levels and has no joint levels. Franka's examples use the same
values for both levels; here the collision level defaults to twice the contact
level, so a contact is flagged before the reflex acts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from ._jit import kernel, layout, take
from ._validation import readonly
from .exceptions import ParameterError
from .robot import RobotModel

__all__ = [
    "FRANKA_EFFORT_LIMITS",
    "FRANKA_JOINT_THRESHOLDS",
    "JOINT_SHARE",
    "CollisionDetector",
    "CollisionThresholds",
    "DetectorParams",
    "detect",
]

FRANKA_JOINT_THRESHOLDS = (20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0)
"""Franka's default joint torque thresholds [N·m], joints 1 to 7."""

FRANKA_EFFORT_LIMITS = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
"""A Franka's joint torque limits [N·m]: what the default levels are scaled from."""

JOINT_SHARE = 20.0 / 87.0
"""The share of a joint's effort limit that is its default contact level (not a Franka)."""


@dataclass(frozen=True)
class CollisionThresholds:
    """Contact and collision thresholds on the force estimate.

    A level left ``None`` is the arm's default (see the module docstring;
    :meth:`for_robot` gives the numbers).

    Attributes:
        joint_contact: Per joint [N·m]; ``None``: Franka's on a Franka,
            ``JOINT_SHARE`` of each effort limit on another arm.
        force_contact: Per translational task axis [N]; ``None``: 20 N · s (``s ≥ 1``).
        torque_contact: Per rotational task axis [N·m]; ``None``: 25 N·m · s.
        collision_factor: Collision level as a multiple of the contact level
            (> 1; ``inf``: contact flags only, no reflex).
    """

    joint_contact: tuple[float, ...] | None = None
    force_contact: float | None = None
    torque_contact: float | None = None
    collision_factor: float = 2.0

    def __post_init__(self) -> None:
        for name in ("force_contact", "torque_contact"):
            value = getattr(self, name)
            if value is None:
                continue
            if not (isinstance(value, (int, float)) and value > 0):
                raise ParameterError(name, value, "positive, or None for the arm's default")
        if not self.collision_factor > 1.0:
            raise ParameterError("collision_factor", self.collision_factor, "greater than 1")
        if self.joint_contact is not None and not all(t > 0 for t in self.joint_contact):
            raise ParameterError("joint_contact", self.joint_contact, "positive per joint")

    def for_robot(self, robot: RobotModel) -> CollisionThresholds:
        """These thresholds with every level left ``None`` set to ``robot``'s default.

        Raises:
            ParameterError: ``joint_contact`` does not have one level per joint.
        """
        effort = robot.effort_limits
        rated = bool(np.all(np.isfinite(effort)) and np.all(effort > 0.0))
        scale = max(1.0, float(effort.sum()) / sum(FRANKA_EFFORT_LIMITS)) if rated else 1.0
        joint = self.joint_contact
        if joint is None:
            franka = effort.shape == (7,) and np.allclose(effort, FRANKA_EFFORT_LIMITS, rtol=1e-3)
            if franka:
                joint = FRANKA_JOINT_THRESHOLDS
            else:
                joint = tuple(JOINT_SHARE * effort) if rated else (math.inf,) * robot.nv
        elif len(joint) != robot.nv:
            raise ParameterError("joint_contact", joint, f"{robot.nv} values")
        return replace(
            self,
            joint_contact=tuple(float(t) for t in joint),
            force_contact=20.0 * scale if self.force_contact is None else self.force_contact,
            torque_contact=25.0 * scale if self.torque_contact is None else self.torque_contact,
        )


class DetectorParams(NamedTuple):
    """The levels per joint (n,) and per task axis (m,); ``on`` (1,) (int): 0 off."""

    joint_contact: np.ndarray
    joint_collision: np.ndarray
    axis_contact: np.ndarray
    axis_collision: np.ndarray
    on: np.ndarray


@layout
def detector_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, n: int, m: int
) -> tuple[DetectorParams, int, int]:
    """The detector's record in the step's buffers."""
    jc, ob = take(B, ob, n)
    jcol, ob = take(B, ob, n)
    ac, ob = take(B, ob, m)
    acol, ob = take(B, ob, m)
    on, oi = take(ints, oi, 1)
    return DetectorParams(jc, jcol, ac, acol, on), ob, oi


@kernel
def detect(dp: DetectorParams, torque: np.ndarray, wrench: np.ndarray) -> int:
    """``0`` nothing, ``1`` contact, ``2`` contact and collision (any level crossed)."""
    contact = False
    for j in range(torque.size):
        if abs(torque[j]) > dp.joint_contact[j]:
            contact = True
    for a in range(wrench.size):
        if abs(wrench[a]) > dp.axis_contact[a]:
            contact = True
    if not contact:
        return 0
    for j in range(torque.size):
        if abs(torque[j]) > dp.joint_collision[j]:
            return 2
    for a in range(wrench.size):
        if abs(wrench[a]) > dp.axis_collision[a]:
            return 2
    return 1


class CollisionDetector:
    """Checks the estimates of one step against :class:`CollisionThresholds`.

    Args:
        robot: The robot (its joints and task axes).
        thresholds: The thresholds.
    """

    def __init__(self, robot: RobotModel, thresholds: CollisionThresholds):
        levels = thresholds.for_robot(robot)
        joint = np.asarray(levels.joint_contact, dtype=float)
        force, torque = float(levels.force_contact or 0.0), float(levels.torque_contact or 0.0)
        axis = np.where(robot.task.rows < 3, force, torque)
        factor = levels.collision_factor
        self.params = DetectorParams(
            readonly(joint),
            readonly(joint * factor),
            readonly(axis.astype(float)),
            readonly(axis * factor),
            readonly(np.ones(1, np.int64)),
        )
        self._thresholds = levels

    @property
    def thresholds(self) -> CollisionThresholds:
        """The thresholds, every level set (:meth:`CollisionThresholds.for_robot`)."""
        return self._thresholds

    def check(self, torque: np.ndarray, wrench: np.ndarray) -> tuple[bool, bool]:
        """``(contact, collision)`` for an external-torque and a wrench estimate."""
        level = detect(self.params, np.asarray(torque, float), np.asarray(wrench, float))
        return level >= 1, level == 2
