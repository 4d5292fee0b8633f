r"""Joint friction models: the torque each joint loses to its own motion.

A robot model may carry one (:meth:`RobotModel.with_friction
<sensorless_admittance.RobotModel.with_friction>`); the dynamics then read

.. math:: M(q)\,\ddot q + C(q, \dot q)\,\dot q + G(q) + \tau_f(\dot q) = u + J^T F_c

everywhere the model term is used: every observer (evaluated at the
*estimated* velocity), the inner loop's feed-forward and the plant. Each model
is per joint, smooth (so observers and RK4 integrate it) and immutable.

- :class:`ViscousCoulomb`: ``τ_f = b q̇ + c tanh(q̇ / v_s) + o``.
- :class:`DryFriction`: static friction that holds a joint at rest, for plants
  (the plant integrates the stick-slip exactly; as a model term it is smooth).
- :class:`StribeckFriction`: ``τ_f = (τ_c + (τ_s − τ_c) exp(−(q̇/v_st)²))
  tanh(q̇ / v_s) + b q̇``, the friction falling from its static to its Coulomb
  level as the joint speeds up (Stribeck): a negative slope that feeds a
  limit cycle at low speed, for plants.
- :class:`SigmoidFriction`: Gaz, Cognetti, Oliva, Robuffo Giordano and De Luca,
  "Dynamic identification of the Franka Emika Panda robot with retrieval of
  feasible parameters using penalty-based optimization", RA-L 2019:
  ``τ_f = φ1 / (1 + exp(−φ2 (q̇ + φ3))) − φ1 / (1 + exp(−φ2 φ3))`` (zero at rest).

:func:`panda_friction` returns the Panda's published sigmoid parameters
(shipped as data, ``robots/panda_friction.json``).
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from . import robot_data
from ._jit import kernel, layout, take, take2
from ._validation import readonly
from .exceptions import ParameterError, ShapeError

__all__ = [
    "DryFriction",
    "Friction",
    "FrictionParams",
    "SigmoidFriction",
    "StribeckFriction",
    "ViscousCoulomb",
    "friction_from_dict",
    "panda_friction",
    "require_model_term",
]


def _per_joint(value: ArrayLike, n: int | None, name: str, *, positive: bool) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1:
        raise ShapeError(name, (n if n is not None else -1,), arr.shape)
    if n is not None:
        if arr.ndim == 1 and arr.size != n:
            raise ShapeError(name, (n,), arr.shape)
        arr = np.broadcast_to(arr, (n,))
    arr = np.array(np.atleast_1d(arr))
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, value, "finite")
    if positive and np.any(arr < 0):
        raise ParameterError(name, value, "non-negative")
    return readonly(arr)


def _joint_count(nv: int | None, *params: ArrayLike | None) -> int:
    """``nv``, or the length of the first per-joint parameter when it is ``None``."""
    if nv is not None:
        return nv
    sizes = [np.size(p) for p in params if p is not None and np.ndim(p) == 1]
    if not sizes:
        raise ParameterError("nv", nv, "given when every parameter is a scalar")
    return int(sizes[0])


def _speed(value: float, name: str) -> float:
    """A positive, finite speed [rad/s]."""
    if not np.isfinite(float(value)) or float(value) <= 0:
        raise ParameterError(name, value, "positive [rad/s]")
    return float(value)


TANH_FORM = 1  # b q̇ + c tanh(q̇ / v_s) + o, coefficients [b, c, 1/v_s, o]
SIGMOID_FORM = 2  # φ1 / (1 + exp(−φ2 (q̇ + φ3))) − r, coefficients [φ1, φ2, φ3, r]


class FrictionParams(NamedTuple):
    """A friction model as the kernels evaluate it.

    Attributes:
        form: ``0`` none, ``TANH_FORM`` or ``SIGMOID_FORM`` (1,) (int).
        coef: The form's four coefficients per joint (4 x n).
    """

    form: np.ndarray
    coef: np.ndarray


@layout
def friction_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, n: int
) -> tuple[FrictionParams, int, int]:
    """The friction model's record in the step's buffers."""
    form, oi = take(ints, oi, 1)
    coef, ob = take2(B, ob, 4, n)
    return FrictionParams(form, coef), ob, oi


@kernel
def friction_of(form: int, c0: Any, c1: Any, c2: Any, c3: Any, v: Any) -> Any:
    """One joint's ``τ_f(v)`` for a form and its four coefficients (arrays broadcast in Python)."""
    if form == TANH_FORM:
        return c0 * v + c1 * np.tanh(v * c2) + c3
    if form == SIGMOID_FORM:
        return c0 / (1.0 + np.exp(-c1 * (v + c2))) - c3
    return 0.0 * v


@kernel
def add_friction(fp: FrictionParams, v: np.ndarray, out: np.ndarray) -> None:
    """``out ← out + τ_f(v)`` [N·m]."""
    f, form = fp.coef, fp.form[0]
    for j in range(v.size):
        out[j] += friction_of(form, f[0, j], f[1, j], f[2, j], f[3, j], v[j])


def require_model_term(friction: Friction | None) -> None:
    """Refuse a friction the control step cannot evaluate as a model term.

    Both steps (compiled and numpy) evaluate the model's friction through its
    compiled form; one without would be left out of every observer's model term
    and the feed-forward without a word (a StribeckFriction model read a 10 N
    circle's friction as 3.2 N, as the URDF did). A plant may carry any.

    Raises:
        ParameterError: ``friction`` has no compiled form.
    """
    if friction is not None and friction.params() is None:
        raise ParameterError(
            "robot.friction", type(friction).__name__,
            "a friction the control step evaluates as a model term (ViscousCoulomb, "
            "SigmoidFriction, DryFriction, or one whose compiled_form gives their forms): "
            "this one's torque would be left out; a plant may carry it",
        )  # fmt: skip


def _form_torque(form: tuple[int, np.ndarray], v: ArrayLike) -> np.ndarray:
    """``τ_f(v)`` of a form, for velocities of any shape ending in the joints (or a scalar)."""
    c = form[1]
    return np.asarray(friction_of(form[0], c[0], c[1], c[2], c[3], np.asarray(v, float)), float)


class Friction(ABC):
    """A per-joint friction torque ``τ_f(q̇)`` [N·m], opposing the motion."""

    @property
    @abstractmethod
    def nv(self) -> int:
        """Number of joints."""

    @abstractmethod
    def torque(self, v: np.ndarray) -> np.ndarray:
        """``τ_f`` at joint velocities ``v`` (n,) [N·m] (inputs not checked)."""

    @abstractmethod
    def derivative(self, v: np.ndarray) -> np.ndarray:
        """``∂τ_f/∂q̇`` per joint at ``v`` (n,) [N·m·s/rad] (its local viscous damping)."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """The parameters as plain lists (JSON), with ``"model"`` naming the type."""

    def params(self) -> FrictionParams | None:
        """The model as the kernels evaluate it, or ``None`` (see :meth:`compiled_form`)."""
        form = self.compiled_form()
        return None if form is None else FrictionParams(np.array([form[0]]), form[1])

    def compiled_form(self) -> tuple[int, np.ndarray] | None:
        """The form the control steps evaluate, or ``None`` if it has none.

        ``(1, [b, c, 1/v_s, o])`` for ``b q̇ + c tanh(q̇ / v_s) + o`` and
        ``(2, [φ1, φ2, φ3, r])`` for ``φ1 / (1 + exp(−φ2 (q̇ + φ3))) − r``, each
        row per joint (4 x n). A model of another form, or a subclass that
        overrides ``torque`` (the form would not be its torque), is refused as a
        controller's or an observer's model term (:func:`require_model_term`) and
        keeps a plant in Python.
        """
        return None

    def _overridden(self, cls: type) -> bool:
        """Whether this model's ``torque`` is no longer ``cls``'s (a subclass changed it)."""
        return type(self).torque is not cls.torque  # type: ignore[attr-defined]

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Friction)
            and type(other) is type(self)
            and self.to_dict() == other.to_dict()
        )

    def __hash__(self) -> int:
        return hash(json.dumps(self.to_dict(), sort_keys=True))


class ViscousCoulomb(Friction):
    """Viscous, smooth Coulomb and offset friction, per joint.

    ``τ_f = b q̇ + c tanh(q̇ / v_s) + o``.

    Args:
        viscous: ``b`` [N·m·s/rad], scalar or per joint.
        coulomb: ``c`` [N·m], scalar or per joint.
        offset: ``o`` [N·m] (a constant torque, e.g. a cable or a sensor bias).
        velocity_scale: ``v_s`` [rad/s]: the Coulomb term reaches 76 % of ``c``
            at ``q̇ = v_s``; smaller is closer to a sign, stiffer to integrate.
        nv: Number of joints (needed when every parameter is a scalar).
    """

    def __init__(
        self,
        viscous: ArrayLike = 0.0,
        coulomb: ArrayLike = 0.0,
        offset: ArrayLike = 0.0,
        velocity_scale: float = 0.01,
        nv: int | None = None,
    ):
        if nv is None:  # the first parameter given per joint sets the count
            sizes = [np.size(p) for p in (viscous, coulomb, offset) if np.ndim(p) == 1]
            if not sizes:
                raise ParameterError("nv", nv, "given when every parameter is a scalar")
            nv = int(sizes[0])
        self._b = _per_joint(viscous, nv, "viscous", positive=True)
        self._c = _per_joint(coulomb, nv, "coulomb", positive=True)
        self._o = _per_joint(offset, nv, "offset", positive=False)
        vs = float(velocity_scale)
        if not np.isfinite(vs) or vs <= 0:
            raise ParameterError("velocity_scale", velocity_scale, "positive [rad/s]")
        self._vs = vs
        self._inv_vs = 1.0 / vs

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self._b.size)

    @property
    def viscous(self) -> np.ndarray:
        """``b`` per joint [N·m·s/rad]."""
        return self._b

    @property
    def coulomb(self) -> np.ndarray:
        """``c`` per joint [N·m]."""
        return self._c

    @property
    def offset(self) -> np.ndarray:
        """``o`` per joint [N·m]."""
        return self._o

    @property
    def velocity_scale(self) -> float:
        """``v_s`` [rad/s]."""
        return self._vs

    def torque(self, v: np.ndarray) -> np.ndarray:
        """``b q̇ + c tanh(q̇ / v_s) + o`` [N·m]."""
        return _form_torque(self._form(), v)

    def derivative(self, v: np.ndarray) -> np.ndarray:
        """``b + (c / v_s) (1 − tanh²(q̇ / v_s))`` [N·m·s/rad]."""
        t = np.tanh(v * self._inv_vs)
        return self._b + self._c * self._inv_vs * (1.0 - t * t)

    def compiled_form(self) -> tuple[int, np.ndarray] | None:
        """``(1, [b, c, 1/v_s, o])`` (see :meth:`Friction.compiled_form`)."""
        return None if self._overridden(ViscousCoulomb) else self._form()

    def _form(self) -> tuple[int, np.ndarray]:
        inv = np.full(self.nv, self._inv_vs)
        return TANH_FORM, np.vstack((self._b, self._c, inv, self._o))

    def to_dict(self) -> dict[str, Any]:
        """The parameters as plain lists."""
        return {
            "model": "viscous_coulomb",
            "viscous": self._b.tolist(),
            "coulomb": self._c.tolist(),
            "offset": self._o.tolist(),
            "velocity_scale": self._vs,
        }

    def __repr__(self) -> str:
        return (
            f"ViscousCoulomb(viscous={self._b.tolist()}, coulomb={self._c.tolist()}, "
            f"offset={self._o.tolist()}, velocity_scale={self._vs:g})"
        )


class SigmoidFriction(Friction):
    """The sigmoid friction model of Gaz et al. (RA-L 2019), per joint.

    ``τ_f = φ1 / (1 + exp(−φ2 (q̇ + φ3))) − φ1 / (1 + exp(−φ2 φ3))``: a smooth
    Coulomb-like step of height ``φ1`` and slope ``φ2``, centred at
    ``q̇ = −φ3``; the constant term makes it zero at rest (the paper's
    offset, ``φ1 / (1 + exp(−φ2 φ3))``, is then folded into gravity).

    Args:
        phi1: ``φ1`` [N·m], per joint.
        phi2: ``φ2`` [s/rad], per joint.
        phi3: ``φ3`` [rad/s], per joint.
    """

    def __init__(self, phi1: ArrayLike, phi2: ArrayLike, phi3: ArrayLike):
        n = int(np.size(phi1))
        self._p1 = _per_joint(phi1, n, "phi1", positive=True)
        self._p2 = _per_joint(phi2, n, "phi2", positive=True)
        self._p3 = _per_joint(phi3, n, "phi3", positive=False)
        self._rest = readonly(self._p1 / (1.0 + np.exp(-self._p2 * self._p3)))

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self._p1.size)

    @property
    def phi1(self) -> np.ndarray:
        """``φ1`` per joint [N·m]."""
        return self._p1

    @property
    def phi2(self) -> np.ndarray:
        """``φ2`` per joint [s/rad]."""
        return self._p2

    @property
    def phi3(self) -> np.ndarray:
        """``φ3`` per joint [rad/s]."""
        return self._p3

    def torque(self, v: np.ndarray) -> np.ndarray:
        """``φ1 / (1 + exp(−φ2 (q̇ + φ3))) − φ1 / (1 + exp(−φ2 φ3))`` [N·m]."""
        return _form_torque(self._form(), v)

    def derivative(self, v: np.ndarray) -> np.ndarray:
        """``φ1 φ2 s (1 − s)`` with ``s`` the sigmoid at ``q̇`` [N·m·s/rad]."""
        s = 1.0 / (1.0 + np.exp(-self._p2 * (v + self._p3)))
        return self._p1 * self._p2 * s * (1.0 - s)

    def compiled_form(self) -> tuple[int, np.ndarray] | None:
        """``(2, [φ1, φ2, φ3, r])`` (see :meth:`Friction.compiled_form`)."""
        return None if self._overridden(SigmoidFriction) else self._form()

    def _form(self) -> tuple[int, np.ndarray]:
        return SIGMOID_FORM, np.vstack((self._p1, self._p2, self._p3, self._rest))

    def to_dict(self) -> dict[str, Any]:
        """The parameters as plain lists."""
        return {
            "model": "sigmoid",
            "phi1": self._p1.tolist(),
            "phi2": self._p2.tolist(),
            "phi3": self._p3.tolist(),
        }

    def __repr__(self) -> str:
        return (
            f"SigmoidFriction(phi1={self._p1.tolist()}, phi2={self._p2.tolist()}, "
            f"phi3={self._p3.tolist()})"
        )


class DryFriction(Friction):
    """Dry friction that holds a joint at rest (stiction), then slides: for plants.

    A joint at rest stays at rest while the torque needed to hold it is below
    its static level ``τ_s``; once moving it loses ``τ_c sign(q̇) + b q̇``. The
    :class:`~sensorless_admittance.Plant` integrates that exactly (Karnopp's
    model: the joints inside the stick window have their velocity held at zero,
    the friction is whatever that takes, up to ``τ_s``). As a *model* term
    (:meth:`torque`, for an observer or the inner loop) it is the smooth
    ``τ_c tanh(q̇ / v_s) + b q̇``, the most a function of the velocity can say:
    at rest the friction torque is not a function of the velocity at all.

    Args:
        static: ``τ_s`` [N·m], per joint or scalar (with ``nv``).
        coulomb: ``τ_c`` [N·m]; default ``static``.
        viscous: ``b`` [N·m·s/rad].
        stick_velocity: Speed below which a joint may stick [rad/s].
        velocity_scale: ``v_s`` of the smooth model term [rad/s].
        nv: Number of joints when every parameter is a scalar.
    """

    def __init__(
        self,
        static: ArrayLike,
        coulomb: ArrayLike | None = None,
        viscous: ArrayLike = 0.0,
        stick_velocity: float = 1e-3,
        velocity_scale: float = 0.01,
        nv: int | None = None,
    ):
        nv = _joint_count(nv, static, coulomb, viscous)
        self._s = _per_joint(static, nv, "static", positive=True)
        self._c = self._s if coulomb is None else _per_joint(coulomb, nv, "coulomb", positive=True)
        self._b = _per_joint(viscous, nv, "viscous", positive=True)
        self._v_stick = _speed(stick_velocity, "stick_velocity")
        self._vs = _speed(velocity_scale, "velocity_scale")

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self._s.size)

    @property
    def static(self) -> np.ndarray:
        """``τ_s`` per joint [N·m]."""
        return self._s

    @property
    def coulomb(self) -> np.ndarray:
        """``τ_c`` per joint [N·m]."""
        return self._c

    @property
    def viscous(self) -> np.ndarray:
        """``b`` per joint [N·m·s/rad]."""
        return self._b

    @property
    def stick_velocity(self) -> float:
        """Speed below which a joint may stick [rad/s]."""
        return self._v_stick

    def torque(self, v: np.ndarray) -> np.ndarray:
        """The smooth model term ``τ_c tanh(q̇ / v_s) + b q̇`` [N·m]."""
        return _form_torque(self._form(), v)

    def derivative(self, v: np.ndarray) -> np.ndarray:
        """Of the smooth model term [N·m·s/rad]."""
        t = np.tanh(v / self._vs)
        return self._c / self._vs * (1.0 - t * t) + self._b

    def compiled_form(self) -> tuple[int, np.ndarray] | None:
        """``(1, [b, τ_c, 1/v_s, 0])``, the smooth model term (:meth:`Friction.compiled_form`)."""
        return None if self._overridden(DryFriction) else self._form()

    def _form(self) -> tuple[int, np.ndarray]:
        n = self.nv
        return TANH_FORM, np.vstack((self._b, self._c, np.full(n, 1.0 / self._vs), np.zeros(n)))

    def sliding(self, v: np.ndarray) -> np.ndarray:
        """The friction of joints sliding at ``v``: ``τ_c sign(q̇) + b q̇`` [N·m]."""
        return self._c * np.sign(v) + self._b * v

    def to_dict(self) -> dict[str, Any]:
        """The parameters as plain lists."""
        return {
            "model": "dry",
            "static": self._s.tolist(),
            "coulomb": self._c.tolist(),
            "viscous": self._b.tolist(),
            "stick_velocity": self._v_stick,
            "velocity_scale": self._vs,
        }

    def __repr__(self) -> str:
        return f"DryFriction(static={self._s.tolist()}, coulomb={self._c.tolist()})"


class StribeckFriction(Friction):
    """Friction that falls from a static to a Coulomb level with speed (Stribeck), smooth.

    ``τ_f = (τ_c + (τ_s − τ_c) exp(−(q̇ / v_st)²)) tanh(q̇ / v_s) + b q̇``: up to
    ``τ_s`` within ``v_s`` of rest, down towards ``τ_c`` past ``v_st`` (a negative
    slope in between, where a joint slowed by it is pulled on), then viscous.
    Smooth, so the plant integrates it as any (in Python: it has no compiled
    form). For plants only: without a compiled form no control step can
    evaluate it, so a controller or an observer refuses it as a model term.

    Args:
        static: ``τ_s`` [N·m], per joint or scalar (with ``nv``).
        coulomb: ``τ_c`` [N·m] (at most ``static``).
        viscous: ``b`` [N·m·s/rad].
        stribeck_velocity: ``v_st`` [rad/s].
        velocity_scale: ``v_s`` [rad/s], the width of the sign change at rest.
        nv: Number of joints when every parameter is a scalar.
    """

    def __init__(
        self,
        static: ArrayLike,
        coulomb: ArrayLike,
        viscous: ArrayLike = 0.0,
        stribeck_velocity: float = 0.02,
        velocity_scale: float = 1e-3,
        nv: int | None = None,
    ):
        nv = _joint_count(nv, static, coulomb, viscous)
        self._s = _per_joint(static, nv, "static", positive=True)
        self._c = _per_joint(coulomb, nv, "coulomb", positive=True)
        if np.any(self._c > self._s):
            raise ParameterError("coulomb", coulomb, "at most the static level per joint")
        self._b = _per_joint(viscous, nv, "viscous", positive=True)
        self._v_st = _speed(stribeck_velocity, "stribeck_velocity")
        self._vs = _speed(velocity_scale, "velocity_scale")

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self._s.size)

    def torque(self, v: np.ndarray) -> np.ndarray:
        """``(τ_c + (τ_s − τ_c) exp(−(q̇/v_st)²)) tanh(q̇ / v_s) + b q̇`` [N·m]."""
        level = self._c + (self._s - self._c) * np.exp(-((v / self._v_st) ** 2))
        return level * np.tanh(v / self._vs) + self._b * v

    def derivative(self, v: np.ndarray) -> np.ndarray:
        """Of :meth:`torque` [N·m·s/rad] (negative on the Stribeck slope)."""
        bump = np.exp(-((v / self._v_st) ** 2))
        level = self._c + (self._s - self._c) * bump
        t = np.tanh(v / self._vs)
        slope = -2.0 * v / self._v_st**2 * (self._s - self._c) * bump
        return slope * t + level * (1.0 - t * t) / self._vs + self._b

    def to_dict(self) -> dict[str, Any]:
        """The parameters as plain lists."""
        return {
            "model": "stribeck",
            "static": self._s.tolist(),
            "coulomb": self._c.tolist(),
            "viscous": self._b.tolist(),
            "stribeck_velocity": self._v_st,
            "velocity_scale": self._vs,
        }

    def __repr__(self) -> str:
        return f"StribeckFriction(static={self._s.tolist()}, coulomb={self._c.tolist()})"


def friction_from_dict(params: dict[str, Any]) -> Friction:
    """The friction model a :meth:`Friction.to_dict` describes."""
    if not isinstance(params, dict) or "model" not in params:
        raise ParameterError("friction", params, 'a dict with a "model" key')
    kind = params["model"]
    args = {k: v for k, v in params.items() if k != "model"}
    try:
        if kind == "viscous_coulomb":
            return ViscousCoulomb(**args, nv=len(args["viscous"]))
        if kind == "sigmoid":
            return SigmoidFriction(**args)
        if kind == "dry":
            return DryFriction(**args, nv=len(args["static"]))
        if kind == "stribeck":
            return StribeckFriction(**args, nv=len(args["static"]))
    except (TypeError, KeyError) as exc:
        raise ParameterError("friction", params, f"the parameters of {kind!r}: {exc}") from exc
    raise ParameterError(
        "friction model", kind, '"viscous_coulomb", "sigmoid", "dry" or "stribeck"'
    )


def panda_friction() -> SigmoidFriction:
    """The Panda's joint friction as identified by Gaz et al. (RA-L 2019, supplementary Table I)."""
    path = robot_data.shipped_file("panda_friction.json")
    with path.open(encoding="utf-8") as fh:
        data = json.load(fh)
    friction = friction_from_dict(data["friction"])
    assert isinstance(friction, SigmoidFriction)
    return friction
