"""Environments: the wrench the world applies to the end effector.

Every environment maps the end-effector motion to a 6D wrench
``[f (N), m (N·m)]`` at the end-effector frame origin, in world axes (the
convention of :mod:`sensorless_admittance.robot`). Environments add up:
``SpringDamperPlane(...) + ScriptedPush(...)``.

The built-in environments also have a compiled form
(:meth:`Environment.compiled_form`), which the plant's kernels evaluate; an
environment of the user's own is evaluated in Python, and the plant with it.
Their array parameters are read-only, and setting an attribute of an
environment tells the plants on it (or on a sum holding it) to read it again:
each environment counts its own changes (:meth:`Environment.generation`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_vector, positive_real, readonly
from ..exceptions import ParameterError, ShapeError


def _as_wrench(value: ArrayLike, name: str) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.shape == (3,):
        arr = np.concatenate((arr, np.zeros(3)))
    return as_vector(arr, 6, name)


ENV_STEP = 1  # compiled forms: [time, end, wrench (6)]
ENV_SCRIPT = 2  # [knots K, times (K), wrenches (K x 6)]
ENV_PLANE = 3  # [point (3), normal (3), stiffness, damping]

CompiledForm = list[tuple[int, np.ndarray]]
"""An environment's parts as the plant's kernels take them: ``(kind, parameters)`` each."""


class Environment(ABC):
    """Something that pushes on the end effector."""

    _changes = 0  # attributes set on this instance (each instance counts its own)

    def __setattr__(self, name: str, value: object) -> None:
        super().__setattr__(name, value)
        object.__setattr__(self, "_changes", self._changes + 1)

    def generation(self) -> int:
        """A number that grows whenever an attribute of this environment is set.

        A plant compares it with the one it read the environment at, and reads
        the environment again when it differs. A sum of environments adds its
        parts' (so a change to a part is a change to the sum). An environment
        of the user's own that holds others outside a sum should add theirs in
        the same way, if a plant is to see their changes.
        """
        return self._changes

    def compiled_form(self) -> CompiledForm | None:
        """The parts the plant's kernels evaluate, or ``None`` if there is no compiled form.

        A subclass that overrides ``wrench`` has none (unless it defines its
        own): the plant then evaluates it, and integrates, in Python.
        """
        return None

    def _form_of(self, cls: type, kind: int, params: list[float]) -> CompiledForm | None:
        """``[(kind, params)]`` if ``wrench`` is still ``cls``'s own, else ``None``."""
        if type(self).wrench is not cls.wrench:  # type: ignore[attr-defined]
            return None
        return [(kind, np.array(params, dtype=float))]

    @abstractmethod
    def wrench(
        self, t: float, position: np.ndarray, rotation: np.ndarray, twist: np.ndarray
    ) -> np.ndarray:
        """Wrench on the end effector (6,) [N, N·m].

        Args:
            t: Time [s].
            position: End-effector position (3,) [m].
            rotation: End-effector orientation (3 x 3).
            twist: World-aligned end-effector twist ``[v, ω]`` (6,) [m/s, rad/s].
        """

    def __add__(self, other: object) -> Environment:
        if not isinstance(other, Environment):
            return NotImplemented
        return CompositeEnvironment([self, other])


class NoContact(Environment):
    """Free space: no wrench."""

    def compiled_form(self) -> CompiledForm | None:  # noqa: D102 - see base class
        return [] if type(self).wrench is NoContact.wrench else None

    def wrench(  # noqa: D102 - see base class
        self, t: float, position: np.ndarray, rotation: np.ndarray, twist: np.ndarray
    ) -> np.ndarray:
        return np.zeros(6)


class CompositeEnvironment(Environment):
    """The sum of several environments."""

    def __init__(self, parts: Sequence[Environment]):
        flat: list[Environment] = []
        self.parts: tuple[Environment, ...]
        for p in parts:
            flat.extend(p.parts if isinstance(p, CompositeEnvironment) else [p])
        self.parts = tuple(flat)

    def __setattr__(self, name: str, value: object) -> None:
        if name != "parts":
            super().__setattr__(name, value)
            return
        try:  # the sum's generation so far: the new parts may have counted fewer changes
            before = self.generation()
        except (AttributeError, TypeError):  # no parts yet (or parts that are not environments)
            before = self._changes
        super().__setattr__(name, value)
        object.__setattr__(self, "_changes", before + 1)  # so it still only grows

    def generation(self) -> int:  # noqa: D102 - see base class
        total = self._changes  # (a loop: read at every plant call, twice as fast as sum())
        for p in self.parts:
            total += p.generation()
        return total

    def compiled_form(self) -> CompiledForm | None:  # noqa: D102 - see base class
        if type(self).wrench is not CompositeEnvironment.wrench:
            return None
        out: CompiledForm = []
        for p in self.parts:
            form = p.compiled_form()
            if form is None:
                return None
            out.extend(form)
        return out

    def wrench(  # noqa: D102 - see base class
        self, t: float, position: np.ndarray, rotation: np.ndarray, twist: np.ndarray
    ) -> np.ndarray:
        total = np.zeros(6)
        for p in self.parts:
            total += p.wrench(t, position, rotation, twist)
        return total


class StepForce(Environment):
    """A constant wrench switched on at ``time`` (the paper's contact force).

    Args:
        wrench: Force (3,) [N] or wrench (6,) [N, N·m] in world axes.
        time: Switch-on time [s].
        duration: How long it lasts [s]; ``None`` for ever.
    """

    def __init__(self, wrench: ArrayLike, time: float = 0.0, duration: float | None = None):
        self.value = readonly(_as_wrench(wrench, "wrench"))
        self.time = positive_real(time, "time", allow_zero=True)
        self.duration = None if duration is None else positive_real(duration, "duration")

    def compiled_form(self) -> CompiledForm | None:  # noqa: D102 - see base class
        value = as_vector(self.value, 6, "value")  # (attributes may have been set since)
        start = positive_real(self.time, "time", allow_zero=True)
        end = np.inf if self.duration is None else start + positive_real(self.duration, "duration")
        return self._form_of(StepForce, ENV_STEP, [start, end, *value])

    def wrench(  # noqa: D102 - see base class
        self, t: float, position: np.ndarray, rotation: np.ndarray, twist: np.ndarray
    ) -> np.ndarray:
        on = t >= self.time and (self.duration is None or t < self.time + self.duration)
        return self.value.copy() if on else np.zeros(6)


def _check_knots(times: np.ndarray) -> None:
    if times.ndim != 1 or times.size < 2:
        raise ParameterError("times", times, "at least two knot times")
    if np.any(np.diff(times) <= 0) or not np.all(np.isfinite(times)):
        raise ParameterError("times", times, "finite and strictly increasing")


class ScriptedPush(Environment):
    """A force profile over time, linear between knots, zero outside them.

    Args:
        times: Increasing knot times [s].
        wrenches: One force (3,) or wrench (6,) per knot.
    """

    def __init__(self, times: Sequence[float], wrenches: Sequence[ArrayLike]):
        self.times = np.array(times, dtype=float)
        _check_knots(self.times)
        if len(wrenches) != self.times.size:
            raise ShapeError("wrenches", (self.times.size, 6), (len(wrenches),))
        readonly(self.times)
        self.values = readonly(np.array([_as_wrench(w, "wrenches") for w in wrenches]))

    def compiled_form(self) -> CompiledForm | None:  # noqa: D102 - see base class
        times, values = np.asarray(self.times, dtype=float), np.asarray(self.values, dtype=float)
        _check_knots(times)  # (attributes may have been set since)
        if values.shape != (times.size, 6):
            raise ShapeError("values", (times.size, 6), values.shape)
        params = [float(times.size), *times, *values.ravel()]
        return self._form_of(ScriptedPush, ENV_SCRIPT, params)

    @classmethod
    def trapezoid(
        cls, force: ArrayLike, start: float, rise: float, hold: float, fall: float
    ) -> ScriptedPush:
        """A push that ramps up over ``rise``, holds, and ramps down over ``fall`` [s]."""
        f = _as_wrench(force, "force")
        t = [start, start + rise, start + rise + hold, start + rise + hold + fall]
        return cls(t, [np.zeros(6), f, f, np.zeros(6)])

    def wrench(  # noqa: D102 - see base class
        self, t: float, position: np.ndarray, rotation: np.ndarray, twist: np.ndarray
    ) -> np.ndarray:
        if t < self.times[0] or t > self.times[-1]:
            return np.zeros(6)
        return np.array([np.interp(t, self.times, self.values[:, i]) for i in range(6)])


class SpringDamperPlane(Environment):
    """A unilateral spring-damper wall or table the end effector can touch and leave.

    The plane passes through ``point`` with unit ``normal`` pointing into free
    space. With penetration ``δ = (point − p)·n > 0`` the wall pushes along
    the normal with ``f_n = max(0, k δ − c ṗ·n)``; it never pulls. No friction.

    Args:
        point: A point of the plane (3,) [m].
        normal: Normal into free space (3,), normalised here.
        stiffness: Contact stiffness k [N/m].
        damping: Contact damping c [N·s/m].
    """

    def __init__(self, point: ArrayLike, normal: ArrayLike, stiffness: float, damping: float = 0.0):
        self.point = as_vector(point, 3, "point")
        n = as_vector(normal, 3, "normal")
        norm = float(np.linalg.norm(n))
        if norm < 1e-12:
            raise ParameterError("normal", normal, "a non-zero vector")
        self.normal = readonly(n / norm)
        readonly(self.point)
        self.stiffness = positive_real(stiffness, "stiffness")
        self.damping = positive_real(damping, "damping", allow_zero=True)

    def compiled_form(self) -> CompiledForm | None:  # noqa: D102 - see base class
        if type(self).penetration is not SpringDamperPlane.penetration:
            return None
        params = [
            *as_vector(self.point, 3, "point"),  # (attributes may have been set since)
            *as_vector(self.normal, 3, "normal"),
            positive_real(self.stiffness, "stiffness"),
            positive_real(self.damping, "damping", allow_zero=True),
        ]
        return self._form_of(SpringDamperPlane, ENV_PLANE, params)

    def penetration(self, position: np.ndarray) -> float:
        """``δ = (point − p)·n`` [m]; positive inside the wall."""
        return float((self.point - position) @ self.normal)

    def wrench(  # noqa: D102 - see base class
        self, t: float, position: np.ndarray, rotation: np.ndarray, twist: np.ndarray
    ) -> np.ndarray:
        depth = self.penetration(position)
        out = np.zeros(6)
        if depth > 0.0:
            fn = self.stiffness * depth - self.damping * float(twist[:3] @ self.normal)
            if fn > 0.0:
                out[:3] = fn * self.normal
        return out
