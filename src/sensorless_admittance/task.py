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
from typing import NamedTuple, TypeVar

import numpy as np

from ._jit import kernel, layout, take, take2
from ._linalg import copy2, exp3, log3, matmul3
from .exceptions import InvalidAxisError

AXIS_NAMES: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")
"""Task-axis names, in the row order of a 6D world-aligned Jacobian."""

LINEAR_AXES: tuple[str, ...] = AXIS_NAMES[:3]
"""The translational axis names."""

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
        par, work = self.records()
        out = np.zeros(self.dim)
        p, R, p_ref, R_ref = _floats(position, rotation, position_ref, rotation_ref)
        pose_error(par, work, p, R, p_ref, R_ref, out)
        return out

    def displace(
        self, position: np.ndarray, rotation: np.ndarray, displacement: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The pose ``(p + e_p, exp(e_r) R)`` moved by a task displacement ``e`` (m,)."""
        par, work = self.records()
        p, R = np.zeros(3), np.zeros((3, 3))
        p0, R0, e = _floats(position, rotation, displacement)
        displace(par, work, p0, R0, e, p, R)
        return p, R

    def records(self) -> tuple[TaskParams, TaskWork]:
        """The task as the kernels take it, with scratch of its own."""
        rows = np.array(self._rows, dtype=np.int64)
        rotation = np.array([int(self._rotation)], dtype=np.int64)
        return TaskParams(rows, rotation), TaskWork(
            np.zeros(6), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(3)
        )

    def __eq__(self, other: object) -> bool:
        return isinstance(other, TaskSpace) and other._axes == self._axes

    def __hash__(self) -> int:
        return hash(self._axes)

    def __repr__(self) -> str:
        return f"TaskSpace({','.join(self._axes)!r})"


def _floats(*arrays: np.ndarray) -> list[np.ndarray]:
    return [np.asarray(a, dtype=float) for a in arrays]


class TaskParams(NamedTuple):
    """The task as the kernels take it.

    Attributes:
        rows: The 6D rows of the task axes, in task order (m,) (int).
        rotation: 1 if any axis is rotational (1,) (int).
    """

    rows: np.ndarray
    rotation: np.ndarray


class TaskWork(NamedTuple):
    """Scratch of the task maps: a 6D vector, two rotations, a 3-vector."""

    e6: np.ndarray
    R1: np.ndarray
    R2: np.ndarray
    v3: np.ndarray


@layout
def task_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, m: int
) -> tuple[TaskParams, TaskWork, int, int]:
    """The task's records in the step's buffers (floats ``B``, integers ``I``)."""
    rows, oi = take(ints, oi, m)
    rotation, oi = take(ints, oi, 1)
    e6, ob = take(B, ob, 6)
    R1, ob = take2(B, ob, 3, 3)
    R2, ob = take2(B, ob, 3, 3)
    v3, ob = take(B, ob, 3)
    return TaskParams(rows, rotation), TaskWork(e6, R1, R2, v3), ob, oi


@kernel
def pose_error(
    task: TaskParams,
    work: TaskWork,
    p: np.ndarray,
    R: np.ndarray,
    p_ref: np.ndarray,
    R_ref: np.ndarray,
    out: np.ndarray,
) -> None:
    """``out ← [p − p_ref, log(R R_refᵀ)]`` on the task rows."""
    e6 = work.e6
    for i in range(3):
        e6[i] = p[i] - p_ref[i]
    if task.rotation[0]:
        R1 = work.R1
        for i in range(3):
            for j in range(3):
                R1[i, j] = R[i, 0] * R_ref[j, 0] + R[i, 1] * R_ref[j, 1] + R[i, 2] * R_ref[j, 2]
        log3(R1, work.v3)
        for i in range(3):
            e6[3 + i] = work.v3[i]
    else:
        e6[3] = e6[4] = e6[5] = 0.0
    for a in range(task.rows.size):
        out[a] = e6[task.rows[a]]


@kernel
def displace(
    task: TaskParams,
    work: TaskWork,
    p: np.ndarray,
    R: np.ndarray,
    disp: np.ndarray,
    p_out: np.ndarray,
    R_out: np.ndarray,
) -> None:
    """``(p_out, R_out) ← (p + e_p, exp(e_r) R)``; the outputs may alias the inputs."""
    e6 = work.e6
    for i in range(6):
        e6[i] = 0.0
    for a in range(task.rows.size):
        e6[task.rows[a]] = disp[a]
    if task.rotation[0]:
        exp3(e6[3:], work.R1)
        matmul3(work.R1, R, work.R2)
        copy2(work.R2, R_out)
    else:
        copy2(R, R_out)
    for i in range(3):
        p_out[i] = p[i] + e6[i]
