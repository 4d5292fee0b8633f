r"""The task space: which of the six end-effector axes the controller uses.

A 6D end-effector quantity (velocity, wrench, pose error) is ordered
``[x, y, z, rx, ry, rz]`` in world axes at the end-effector origin (Pinocchio's
``LOCAL_WORLD_ALIGNED``). A task selects ``m`` of those rows, in that order; every
task vector of the library (``J``, ``F̂``, the admittance state) is in task order.

Poses compose as a position plus a rotation: a task displacement ``e`` (the
selected rows of ``[e_p, e_r]``) moves a reference pose ``(p_d, R_d)`` to

.. math:: p_c = p_d + e_p, \qquad R_c = \exp(e_r)\,R_d

and the error of a pose w.r.t. a reference is the inverse map,
``[p − p_ref, log(R R_refᵀ)]`` (the SO(3) logarithm in world axes, first-order
consistent with the world-aligned angular velocity).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TypeVar

import numpy as np
import pinocchio as pin

from .exceptions import InvalidAxisError

AXIS_NAMES: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")
"""Task-axis names, in the row order of a 6D world-aligned Jacobian."""

LINEAR_AXES: tuple[str, ...] = AXIS_NAMES[:3]
"""The translational axis names."""

_ZEROS3 = np.zeros(3)
_A = TypeVar("_A", bound=np.ndarray)  # select keeps the array type


def parse_axes(axes: str | Iterable[str]) -> tuple[str, ...]:
    """Return task axes as a tuple of names, from names or a comma-separated string.

    Raises:
        InvalidAxisError: An axis is unknown or repeated, or there is none.
    """
    if isinstance(axes, str):
        axes = (a.strip() for a in axes.split(",") if a.strip())
    names = tuple(axes)
    bad = [a for a in names if a not in AXIS_NAMES]
    if bad:
        raise InvalidAxisError(
            f"unknown task axes {bad}; valid axes are {list(AXIS_NAMES)}", names, AXIS_NAMES
        )
    if len(set(names)) != len(names):
        raise InvalidAxisError(f"task axes repeat: {list(names)}", names, AXIS_NAMES)
    if not names:
        raise InvalidAxisError("at least one task axis is needed", names, AXIS_NAMES)
    return names


class TaskSpace:
    """A selection of end-effector axes, with the maps between task and 6D quantities.

    Immutable: its arrays are read-only.

    Args:
        axes: Names from ``x, y, z, rx, ry, rz`` (any order is accepted; the
            task keeps the order given), or a comma-separated string.
    """

    __slots__ = ("_axes", "_rows", "_full", "_rotation", "_linear")

    def __init__(self, axes: str | Iterable[str] = AXIS_NAMES):
        self._axes = parse_axes(axes)
        rows = np.array([AXIS_NAMES.index(a) for a in self._axes], dtype=int)
        rows.setflags(write=False)
        self._rows = rows
        self._full = self._axes == AXIS_NAMES
        self._rotation = bool(np.any(rows >= 3))
        linear = np.flatnonzero(rows < 3)
        linear.setflags(write=False)
        self._linear = linear

    @property
    def axes(self) -> tuple[str, ...]:
        """Axis names, in task order."""
        return self._axes

    @property
    def dim(self) -> int:
        """Number of task axes ``m``."""
        return len(self._axes)

    @property
    def rows(self) -> np.ndarray:
        """Rows of the 6D quantities that form the task, in task order (read-only)."""
        return self._rows

    @property
    def linear(self) -> np.ndarray:
        """Task indices of the translational axes (read-only)."""
        return self._linear

    @property
    def has_rotation(self) -> bool:
        """Whether any rotational axis is selected."""
        return self._rotation

    @property
    def is_full(self) -> bool:
        """Whether the task is all six axes in the 6D order (selection is the identity)."""
        return self._full

    def index(self, axis: str) -> int:
        """Task index of axis ``axis``.

        Raises:
            InvalidAxisError: ``axis`` is not one of the task's axes.
        """
        if axis not in self._axes:
            raise InvalidAxisError(
                f'axis "{axis}" is not a task axis; task axes are {list(self._axes)}',
                (axis,),
                self._axes,
            )
        return self._axes.index(axis)

    def select(self, values6: _A) -> _A:
        """Task rows of a 6D quantity: ``(..., 6) -> (..., m)`` (a view when ``is_full``)."""
        return values6 if self._full else values6[..., self._rows]  # type: ignore[return-value]

    def select_rows(self, matrix6: np.ndarray) -> np.ndarray:
        """Task rows of a 6 x n matrix (a Jacobian): ``(6, n) -> (m, n)``."""
        return matrix6 if self._full else matrix6[self._rows]

    def scatter(self, values: np.ndarray) -> np.ndarray:
        """A task quantity as a 6D one, zero on the unselected axes: ``(..., m) -> (..., 6)``."""
        values = np.asarray(values, dtype=float)
        out = np.zeros((*values.shape[:-1], 6))
        out[..., self._rows] = values
        return out

    def pose_error(
        self,
        position: np.ndarray,
        rotation: np.ndarray,
        position_ref: np.ndarray,
        rotation_ref: np.ndarray,
    ) -> np.ndarray:
        """Task error ``[p − p_ref, log(R R_refᵀ)]`` of a pose, task rows [m, rad]."""
        if self._rotation:
            err6 = np.concatenate((position - position_ref, pin.log3(rotation @ rotation_ref.T)))
        else:
            err6 = np.concatenate((position - position_ref, _ZEROS3))
        return err6 if self._full else err6[self._rows]

    def displace(
        self, position: np.ndarray, rotation: np.ndarray, displacement: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The pose ``(p + e_p, exp(e_r) R)`` moved by a task displacement ``e`` (m,)."""
        if self._full:
            return position + displacement[:3], pin.exp3(displacement[3:]) @ rotation
        e6 = np.zeros(6)
        e6[self._rows] = displacement
        new_rotation = pin.exp3(e6[3:]) @ rotation if self._rotation else rotation
        return position + e6[:3], new_rotation

    def __eq__(self, other: object) -> bool:
        return isinstance(other, TaskSpace) and other._axes == self._axes

    def __hash__(self) -> int:
        return hash(self._axes)

    def __repr__(self) -> str:
        return f"TaskSpace({','.join(self._axes)!r})"
