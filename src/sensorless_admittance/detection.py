"""Contact and collision detection on the force estimate, in joint and task space.

Two levels, as on the Franka: past a *contact* threshold a step is flagged
(``Status.CONTACT``); past a *collision* threshold the controller's reflex
stops the admittance motion and holds the arm where it is
(``Status.COLLISION``) until ``resume()``. Each level is checked per joint on
the external-torque estimate and per task axis on the wrench estimate, both as
the admittance sees them (after :meth:`~sensorless_admittance.AdmittanceController.tare`).

The defaults are Franka's (libfranka's ``setCollisionBehavior`` in its
examples): 20, 20, 18, 18, 16, 14, 12 N·m per joint (for a seven-joint arm;
none otherwise) and 20 N / 25 N·m per task axis, for contact. Franka's examples
use the same values for both levels; here the collision level defaults to twice
the contact level, so a contact is flagged before the reflex acts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ._jit import kernel, layout, take
from ._validation import readonly
from .exceptions import ParameterError
from .robot import RobotModel

__all__ = [
    "FRANKA_JOINT_THRESHOLDS",
    "CollisionDetector",
    "CollisionThresholds",
    "DetectorParams",
    "detect",
]

FRANKA_JOINT_THRESHOLDS = (20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0)
"""Franka's default joint torque thresholds [N·m], joints 1 to 7."""


@dataclass(frozen=True)
class CollisionThresholds:
    """Contact and collision thresholds on the force estimate.

    Attributes:
        joint_contact: Per joint [N·m]; ``None``: Franka's for a seven-joint
            arm, none for other arms.
        force_contact: Per translational task axis [N].
        torque_contact: Per rotational task axis [N·m].
        collision_factor: Collision level as a multiple of the contact level
            (> 1; ``inf``: contact flags only, no reflex).
    """

    joint_contact: tuple[float, ...] | None = None
    force_contact: float = 20.0
    torque_contact: float = 25.0
    collision_factor: float = 2.0

    def __post_init__(self) -> None:
        for name in ("force_contact", "torque_contact"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise ParameterError(name, value, "positive")
        if not self.collision_factor > 1.0:
            raise ParameterError("collision_factor", self.collision_factor, "greater than 1")
        if self.joint_contact is not None and not all(t > 0 for t in self.joint_contact):
            raise ParameterError("joint_contact", self.joint_contact, "positive per joint")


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
        n = robot.nv
        if thresholds.joint_contact is None:
            joint = np.array(FRANKA_JOINT_THRESHOLDS) if n == 7 else np.full(n, np.inf)
        else:
            joint = np.asarray(thresholds.joint_contact, dtype=float)
            if joint.shape != (n,):
                raise ParameterError("joint_contact", thresholds.joint_contact, f"{n} values")
        axis = np.where(robot.task.rows < 3, thresholds.force_contact, thresholds.torque_contact)
        factor = thresholds.collision_factor
        self.params = DetectorParams(
            readonly(joint),
            readonly(joint * factor),
            readonly(axis.astype(float)),
            readonly(axis * factor),
            readonly(np.ones(1, np.int64)),
        )
        self._thresholds = thresholds

    @property
    def thresholds(self) -> CollisionThresholds:
        """The thresholds."""
        return self._thresholds

    def check(self, torque: np.ndarray, wrench: np.ndarray) -> tuple[bool, bool]:
        """``(contact, collision)`` for an external-torque and a wrench estimate."""
        level = detect(self.params, np.asarray(torque, float), np.asarray(wrench, float))
        return level >= 1, level == 2
