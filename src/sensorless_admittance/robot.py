r"""Robot model: an immutable description of a manipulator and its task.

Everything comes from Pinocchio:

.. math::

    M(q)\,\ddot q + C(q, \dot q)\,\dot q + G(q) = u + J(q)^T F_c

with the task Jacobian :math:`J` made of the selected rows of the end-effector
frame Jacobian expressed in the *world-aligned frame at the end effector*
(Pinocchio's ``LOCAL_WORLD_ALIGNED``): linear rows are the velocity of the
frame origin in world axes [m/s], angular rows the angular velocity in world
axes [rad/s]. A wrench in the same convention is a force [N] applied at the
frame origin and a moment [N·m] about it, both in world axes.

Data ownership: a :class:`RobotModel` holds the Pinocchio *model* and is never
mutated after construction, so any number of observers, controllers, plants
and threads may share one. It owns no ``pin.Data``: whatever computes dynamics
owns a :class:`~sensorless_admittance.dynamics.RobotDynamics` with its own.
The few computing methods here (``compute``, ``mass_matrix``, ``gravity``)
make a fresh one per call: safe anywhere, about 20 µs of overhead on a Panda.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from . import robot_data
from ._validation import as_vector, positive_real, readonly
from .exceptions import (
    AmbiguousFrameError,
    FrameNotFoundError,
    InvalidArgumentError,
    LimitError,
    ModelLoadError,
    NonFiniteError,
    ParameterError,
    ShapeError,
    UnsupportedJointError,
)
from .friction import Friction
from .task import AXIS_NAMES, TaskSpace

if TYPE_CHECKING:
    from .dynamics import RobotDynamics, RobotState

__all__ = ["AXIS_NAMES", "FRAME_TYPES", "RobotModel", "find_frame"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

FRAME_TYPES = {
    "body": pin.FrameType.BODY,
    "joint": pin.FrameType.JOINT,
    "fixed": pin.FrameType.FIXED_JOINT,
    "op": pin.FrameType.OP_FRAME,
    "sensor": pin.FrameType.SENSOR,
}
"""The frame types a name may be qualified with (``frame_type=``), as Pinocchio has them."""


def find_frame(model: pin.Model, name: str, frame_type: str | None = None) -> int:
    """The index of the frame ``name`` in ``model``.

    A URDF may give a joint and a link one name (the SO-100's ``gripper``):
    Pinocchio then has a joint frame and a body frame of that name. Without
    ``frame_type`` the body frame is taken where there is exactly one;
    ``frame_type`` (a key of :data:`FRAME_TYPES`) chooses explicitly.

    Raises:
        FrameNotFoundError: No frame (of that type) has the name.
        AmbiguousFrameError: Several do, and nothing says which.
        ParameterError: ``frame_type`` is not one of :data:`FRAME_TYPES`.
    """
    if frame_type is not None and frame_type not in FRAME_TYPES:
        raise ParameterError("frame_type", frame_type, f"one of {sorted(FRAME_TYPES)}")
    found = [i for i, f in enumerate(model.frames) if f.name == name]
    if frame_type is not None:
        found = [i for i in found if model.frames[i].type == FRAME_TYPES[frame_type]]
    if not found:
        kind = "frame" if frame_type is None else f"{frame_type} frame"
        valid = [f.name for f in model.frames
                 if frame_type is None or f.type == FRAME_TYPES[frame_type]]  # fmt: skip
        raise FrameNotFoundError(kind, name, valid)
    if len(found) > 1:
        bodies = [i for i in found if model.frames[i].type == pin.FrameType.BODY]
        if frame_type is None and len(bodies) == 1:
            return bodies[0]
        key = {kind: key for key, kind in FRAME_TYPES.items()}
        raise AmbiguousFrameError(name, [
            (key[model.frames[i].type], model.names[model.frames[i].parentJoint]) for i in found
        ])  # fmt: skip
    return found[0]


class RobotModel:
    """A fixed-base manipulator with a selected end-effector frame and task axes.

    Build one with :meth:`from_urdf` or :meth:`from_example_robot_data`.

    Every joint's position is one coordinate, what its encoder reads: a
    continuous joint (Pinocchio's ``(cos θ, sin θ)``) is given by its angle
    ``θ``, over any number of turns; :attr:`model` holds it as a revolute
    joint without limits, with the same kinematics and dynamics (see
    :attr:`continuous_joints`).

    Args:
        model: The Pinocchio model (copied, continuous joints made revolute
            without limits; the caller's model is not touched).
        ee_frame: Name of the end-effector frame.
        axes: Task axes, a sequence of names from ``x, y, z, rx, ry, rz``,
            or a comma-separated string.
        pinv_damping: Damping ``λ0`` of the task pseudo-inverse
            ``Jᵀ (J Jᵀ + λ² I)⁻¹`` (and of ``(Jᵀ)⁺``) away from singularities.
            The bias it introduces is of relative order ``λ² / σ_min(J)²``.
        singularity_threshold: ``σ_min(J)`` below which the task counts as
            near-singular [m/rad or 1]: the damping grows there (variable
            damped least squares), the controller reports it and warns when
            it starts there.
        max_pinv_damping: Damping reached at the singularity itself; default
            ``singularity_threshold`` (the pseudo-inverse's gain then stays
            below ``1 / (2 λ)``).
        source: Where the model came from (for messages and the viewer).
        friction: Joint friction ``τ_f(q̇)``
            (:mod:`~sensorless_admittance.friction`), part of the model term
            everywhere (observers, inner loop, plant); ``None``: none.
        frame_type: Which frame ``ee_frame`` is where several have its name
            (a URDF joint and link of one name): ``"body"``, ``"joint"``, ...
            (:data:`FRAME_TYPES`); default the one body frame of that name.
    """

    def __init__(
        self,
        model: pin.Model,
        ee_frame: str,
        axes: str | Iterable[str] = AXIS_NAMES,
        *,
        pinv_damping: float = 1e-3,
        singularity_threshold: float = 0.05,
        max_pinv_damping: float | None = None,
        source: Mapping[str, Any] | None = None,
        friction: Friction | None = None,
        frame_type: str | None = None,
    ):
        self._model, self._continuous = _in_joint_coordinates(model)
        self._config_size = int(model.nq)
        self._config_rows = [
            (model.joints[i].idx_q + k, model.joints[i].nq == 2)
            for i in range(1, model.njoints)
            for k in range(model.joints[i].nv)
        ]  # per joint: where it starts in the loaded model's configuration, continuous
        if self._model.nv == 0:
            raise UnsupportedJointError("the model has no movable joint", [])
        self._fid = find_frame(self._model, ee_frame, frame_type)
        self._ee_frame, self._frame_type = ee_frame, frame_type
        self._task = TaskSpace(axes)
        self._damping = positive_real(pinv_damping, "pinv_damping")
        self._sigma_thr = positive_real(singularity_threshold, "singularity_threshold")
        self._max_damping = positive_real(
            self._sigma_thr if max_pinv_damping is None else max_pinv_damping, "max_pinv_damping"
        )
        self._source = dict(source or {})
        if friction is not None:
            if not isinstance(friction, Friction):
                raise InvalidArgumentError("friction", "a Friction model or None", friction)
            if friction.nv != self._model.nv:
                raise ShapeError("friction", (self._model.nv,), (friction.nv,))
        self._friction = friction
        self._limits = {
            name: readonly(np.array(getattr(self._model, attr), dtype=float))
            for name, attr in (
                ("lower", "lowerPositionLimit"),
                ("upper", "upperPositionLimit"),
                ("velocity", "velocityLimit"),
                ("effort", "effortLimit"),
            )
        }

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        ee_frame: str,
        axes: str | Iterable[str] = AXIS_NAMES,
        locked_joints: Sequence[str] = (),
        *,
        locked_configuration: ArrayLike | None = None,
        package_dirs: Sequence[str | Path] = (),
        pinv_damping: float = 1e-3,
        frame_type: str | None = None,
    ) -> RobotModel:
        """Load a fixed-base robot from a URDF file.

        Args:
            path: URDF file.
            ee_frame: End-effector frame name.
            axes: Task axes (see the class docstring).
            locked_joints: Joints removed from the controlled model, held at
                ``locked_configuration`` (default: the neutral configuration).
            locked_configuration: Full-model configuration for the locked joints.
            package_dirs: Folders that resolve ``package://`` mesh URIs (only
                needed by the viewer).
            pinv_damping: See the class docstring.
            frame_type: See the class docstring.

        Raises:
            ModelLoadError: Missing or unparsable file.
            FrameNotFoundError: ``ee_frame`` or a locked joint is not in the model.
            AmbiguousFrameError: Several frames are named ``ee_frame`` (see
                :func:`find_frame`).
            UnsupportedJointError: A spherical, planar or free-flyer joint (see
                :class:`RobotModel`).
        """
        path = Path(path)
        if not path.is_file():
            raise ModelLoadError(f"URDF file not found: {path}", str(path))
        try:
            full = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            raise ModelLoadError(f"could not parse URDF {path}: {exc}", str(path)) from exc
        locked = list(locked_joints)
        valid = list(full.names)[1:]
        for name in locked:
            if not full.existJointName(name):
                raise FrameNotFoundError("joint", name, valid)
        if locked_configuration is None:
            q_ref = pin.neutral(full)
        else:
            q_ref = as_vector(locked_configuration, full.nq, "locked_configuration")
        model = _reduced(full, locked, q_ref) if locked else full
        source = {
            "urdf": str(path.resolve()),
            "package_dirs": [str(p) for p in package_dirs],
            "locked_joints": locked,
            "locked_configuration": q_ref.tolist(),
        }
        return cls(
            model, ee_frame, axes, pinv_damping=pinv_damping, source=source, frame_type=frame_type
        )

    @classmethod
    def from_example_robot_data(
        cls,
        name: str,
        ee_frame: str | None = None,
        axes: str | Iterable[str] | None = None,
        locked_joints: Sequence[str] | None = None,
        *,
        pinv_damping: float = 1e-3,
        frame_type: str | None = None,
        armature: ArrayLike | None = None,
    ) -> RobotModel:
        """Load a robot shipped by the ``example-robot-data`` package.

        Args:
            name: Robot name, e.g. ``"panda"`` (see
                :func:`sensorless_admittance.robot_data.available_robots`).
            ee_frame: End-effector frame; defaults to the robot's usual tool
                frame where the library knows one (``panda_hand_tcp``).
            axes: Task axes; default those the robot can hold where the
                library knows them (the SO-100's five joints: ``x, y, z``), else all six.
            locked_joints: Joints to lock; defaults to the robot's gripper
                joints where known (the Panda's two fingers, the SO-100's gripper).
            pinv_damping: See the class docstring.
            frame_type: See the class docstring.
            armature: Rotor inertia per joint [kg·m²] (scalar or one per joint,
                as :meth:`with_armature`); default a low estimate where the library
                knows the arm's gears (the SO-100's servos: 0.01 kg·m² per joint,
                see :data:`~sensorless_admittance.robot_data.KNOWN_ROBOTS`), else
                none (the URDF's). ``0``: none. :meth:`from_urdf` adds none.
        """
        desc = robot_data.describe(name)
        if ee_frame is None:
            if desc.ee_frame is None:
                raise ModelLoadError(
                    f'no default end-effector frame for "{name}"; pass ee_frame', name
                )
            ee_frame = desc.ee_frame
        if locked_joints is None:
            locked_joints = desc.locked_joints
        if axes is None:
            axes = AXIS_NAMES if desc.axes is None else desc.axes
        robot = cls.from_urdf(
            robot_data.robots_dir() / desc.urdf,
            ee_frame,
            axes,
            locked_joints,
            package_dirs=[robot_data.package_dir()],
            pinv_damping=pinv_damping,
            frame_type=frame_type,
        )
        if armature is None and desc.armature == 0.0:
            return robot
        return robot.with_armature(desc.armature if armature is None else armature)

    # -------------------------------------------------------------- description
    @property
    def model(self) -> pin.Model:
        """The Pinocchio model (the library's own copy; treat it as read-only)."""
        return self._model

    @property
    def nq(self) -> int:
        """Number of position coordinates: one per joint, continuous joints included (= nv)."""
        return int(self._model.nq)

    @property
    def nv(self) -> int:
        """Number of joints (velocity coordinates)."""
        return int(self._model.nv)

    @property
    def task(self) -> TaskSpace:
        """The task space (axes, rows, maps between task and 6D quantities)."""
        return self._task

    @property
    def axes(self) -> tuple[str, ...]:
        """Selected task axes, in the order of task vectors."""
        return self._task.axes

    @property
    def task_dim(self) -> int:
        """Number of selected task axes ``m``."""
        return self._task.dim

    @property
    def ee_frame(self) -> str:
        """End-effector frame name."""
        return self._ee_frame

    @property
    def ee_frame_id(self) -> int:
        """End-effector frame index in :attr:`model`."""
        return self._fid

    @property
    def pinv_damping(self) -> float:
        """Damping ``λ`` of the task pseudo-inverses."""
        return self._damping

    @property
    def singularity_threshold(self) -> float:
        """``σ_min(J)`` below which the task counts as near-singular.

        Below it the pseudo-inverse damping grows, from ``pinv_damping`` to
        ``max_pinv_damping`` at ``σ = 0``; the controller flags each such step
        (``Status.NEAR_SINGULAR``) and warns
        (:class:`~sensorless_admittance.SingularityWarning`) when it starts there.
        """
        return self._sigma_thr

    @property
    def max_pinv_damping(self) -> float:
        """Damping of the task pseudo-inverse at a singularity."""
        return self._max_damping

    def pinv_damping_at(self, sigma_min: float) -> float:
        """The damping ``λ`` used where ``σ_min(J) = sigma_min``.

        ``λ² = λ0² + (1 − (σ/σ_t)²) λ_max²`` below the threshold ``σ_t``,
        ``λ0²`` above it (Nakamura and Hanafusa's variable damping).
        """
        ratio = min(sigma_min / self._sigma_thr, 1.0)
        return float(np.sqrt(self._damping**2 + (1.0 - ratio * ratio) * self._max_damping**2))

    @property
    def joint_names(self) -> list[str]:
        """Names of the controlled joints."""
        return list(self._model.names)[1:]

    @property
    def lower_limits(self) -> np.ndarray:
        """Lower joint position limits [rad or m] (read-only; ``−inf`` for continuous joints)."""
        return self._limits["lower"]

    @property
    def upper_limits(self) -> np.ndarray:
        """Upper joint position limits [rad or m] (read-only; ``inf`` for continuous joints)."""
        return self._limits["upper"]

    @property
    def velocity_limits(self) -> np.ndarray:
        """Joint velocity limits [rad/s or m/s] (read-only)."""
        return self._limits["velocity"]

    @property
    def effort_limits(self) -> np.ndarray:
        """Joint effort limits [N·m or N] (read-only)."""
        return self._limits["effort"]

    @property
    def source(self) -> dict[str, Any]:
        """Where the model came from (URDF path, package dirs, locked joints)."""
        return dict(self._source)

    @property
    def continuous_joints(self) -> tuple[str, ...]:
        """The joints the URDF calls continuous (no position limits, any number of turns).

        Pinocchio configures such a joint by ``(cos θ, sin θ)``; the library
        by its angle ``θ``, as for a revolute joint (what its encoder reads),
        with infinite limits: every position vector has one entry per joint.
        :meth:`coordinates` converts a Pinocchio configuration of the model
        as loaded.
        """
        return self._continuous

    @property
    def continuous(self) -> np.ndarray:
        """Per joint (velocity coordinate), whether it is continuous (n,) (bool, read-only)."""
        return readonly(np.array([unbounded for _, unbounded in self._config_rows]))

    def coordinates(self, configuration: ArrayLike) -> np.ndarray:
        """Joint positions (one per joint) from a Pinocchio configuration of the loaded model.

        ``configuration`` holds ``(cos θ, sin θ)`` for each continuous joint,
        in the order of Pinocchio's model as built from the URDF (length
        :attr:`configuration_size`); the angles come back in ``(−π, π]``.
        """
        c = as_vector(configuration, self._config_size, "configuration")
        q = np.empty(self.nv)
        for j, (row, unbounded) in enumerate(self._config_rows):
            q[j] = np.arctan2(c[row + 1], c[row]) if unbounded else c[row]
        return q

    @property
    def configuration_size(self) -> int:
        """The length of a Pinocchio configuration of the model as loaded (its ``nq``)."""
        return self._config_size

    def neutral(self) -> np.ndarray:
        """Neutral configuration."""
        return np.array(pin.neutral(self._model))

    def __repr__(self) -> str:
        return (
            f"RobotModel(nv={self.nv}, ee_frame={self._ee_frame!r}, axes={self.axes}, "
            f"urdf={self._source.get('urdf')!r})"
        )

    def __str__(self) -> str:
        """The joints with their limits, the frame and the task: what a user checks first."""
        lines = [
            f"{Path(self._source.get('urdf', 'robot')).name}: {self.nv} joints, "
            f"axes {','.join(self.axes)} at {self._ee_frame}"
        ]
        model, rows = self._model, []
        for i in range(1, model.njoints):  # one row per coordinate
            joint = model.joints[i]
            prismatic = joint.shortname().startswith(("JointModelP", "JointModelTranslation"))
            for k in range(joint.nv):
                name = model.names[i] + (f"[{k}]" if joint.nv > 1 else "")
                rows.append(
                    (name, joint.idx_v + k, ("m/s", "N") if prismatic else ("rad/s", "N·m"))
                )
        width = max(len(row[0]) for row in rows)
        continuous = self.continuous
        for name, j, (speed, effort) in rows:
            lo, hi = self.lower_limits[j], self.upper_limits[j]
            where = "continuous" if continuous[j] else f"[{lo:+.3f}, {hi:+.3f}]"
            lines.append(
                f"  {name:<{width}}  {where:<18}  {self.velocity_limits[j]:g} {speed}  "
                f"{self.effort_limits[j]:g} {effort}"
            )
        return "\n".join(lines)

    # --------------------------------------------------------------- validation
    def check_q(self, q: ArrayLike, name: str = "q") -> np.ndarray:
        """Return ``q`` as a new float vector of length ``nq`` or raise."""
        return as_vector(q, self.nq, name)

    def check_v(self, v: ArrayLike, name: str = "v") -> np.ndarray:
        """Return ``v`` as a new float vector of length ``nv`` or raise."""
        return as_vector(v, self.nv, name)

    def difference(self, q0: ArrayLike, q1: ArrayLike) -> np.ndarray:
        """Tangent vector from ``q0`` to ``q1`` (``q1 − q0``: every joint is one coordinate)."""
        return np.array(pin.difference(self._model, self.check_q(q0, "q0"), self.check_q(q1, "q1")))

    def within_limits(self, q: ArrayLike, margin: float = 0.0) -> bool:
        """Whether ``q`` lies within the joint position limits (minus ``margin``)."""
        q = self.check_q(q)
        return bool(
            np.all(q >= self.lower_limits + margin) and np.all(q <= self.upper_limits - margin)
        )

    def require_limits(self, kind: str, remedy: str) -> np.ndarray:
        """The ``"effort"`` or ``"velocity"`` limits, every one positive and finite, or raise.

        A URDF that gives a joint a limit of 0 (or a negative one, or none)
        would silently switch off what the library bounds with it (torque
        clipping, measurement supervision): the error names those joints and
        says what to pass instead (``remedy``).

        Raises:
            LimitError: A joint's limit is 0, negative or not finite.
        """
        units = {"effort": "N·m", "velocity": "rad/s"}
        if kind not in units:
            raise ParameterError("kind", kind, '"effort" or "velocity"')
        limits = self._limits[kind]
        bad = [j for j in range(self.nv) if not (np.isfinite(limits[j]) and limits[j] > 0)]
        if bad:
            names = self.joint_names_by_coordinate
            listed = ", ".join(f"{names[j]} ({limits[j]:g} {units[kind]})" for j in bad)
            raise LimitError(
                f"the model gives no usable {kind} limit for {listed}: {remedy}, "
                f"or give the model limits with robot.with_limits({kind}=...)",
                kind,
                [names[j] for j in bad],
            )
        return limits

    @property
    def joint_names_by_coordinate(self) -> list[str]:
        """One name per velocity coordinate (a joint of several gets ``name[k]``)."""
        model, names = self._model, []
        for i in range(1, model.njoints):
            nv = model.joints[i].nv
            names += [model.names[i] + (f"[{k}]" if nv > 1 else "") for k in range(nv)]
        return names

    def check_within_limits(self, q: ArrayLike, tolerance: ArrayLike = 0.0,
                            name: str = "q") -> np.ndarray:  # fmt: skip
        """``q`` as a vector if no joint lies beyond its position limits by more than ``tolerance``.

        Raises:
            LimitError: A joint lies beyond a limit; the message says by how much.
        """
        q = self.check_q(q, name)
        tol = np.broadcast_to(np.asarray(tolerance, float), (self.nq,))
        below = self.lower_limits - tol - q
        above = q - self.upper_limits - tol
        names = self.joint_names_by_coordinate
        out = [
            f"{names[j]} at {q[j]:+.4f} is {excess[j] + tol[j]:.4f} {side} its {word} limit "
            f"{limit[j]:+.4f}"
            for excess, side, word, limit in (
                (below, "below", "lower", self.lower_limits),
                (above, "above", "upper", self.upper_limits),
            )
            for j in np.flatnonzero(excess > 0)
        ]
        if out:
            raise LimitError(
                f"{name} lies beyond the joint limits: {'; '.join(out)} (move the arm within "
                "its limits, or correct the model's limits with robot.with_limits)",
                "position",
                [names[j] for j in np.flatnonzero((below > 0) | (above > 0))],
            )
        return q

    def with_limits(
        self,
        *,
        effort: ArrayLike | None = None,
        velocity: ArrayLike | None = None,
        lower: ArrayLike | None = None,
        upper: ArrayLike | None = None,
    ) -> RobotModel:
        """The same robot with the given joint limits (scalar or one per joint; ``None`` keeps).

        Effort and velocity limits are what the controller clips to and
        supervises with: positive and finite (to clip no torque, give the
        controller ``torque_limits=None``; to supervise no sample, ``max_jump=inf``).

        Raises:
            ParameterError: An effort or velocity limit that is not positive
                and finite, or a lower limit not below its upper one.
            ShapeError: Not one value per joint.
        """
        model = pin.Model(self._model)
        for kind, given, attr in (("effort", effort, "effortLimit"),
                                  ("velocity", velocity, "velocityLimit")):  # fmt: skip
            if given is not None:
                arr = np.array(np.broadcast_to(np.asarray(given, float), (self.nv,)))
                if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                    raise ParameterError(kind, given, "positive and finite per joint")
                setattr(model, attr, arr)
        lo = self.lower_limits if lower is None else np.broadcast_to(
            np.asarray(lower, float), (self.nq,))  # fmt: skip
        hi = self.upper_limits if upper is None else np.broadcast_to(
            np.asarray(upper, float), (self.nq,))  # fmt: skip
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo >= hi):
            raise ParameterError("lower, upper", (lower, upper), "lower < upper on every joint")
        if lower is not None or upper is not None:
            if np.any(self.continuous):
                raise ParameterError("lower, upper", (lower, upper),
                                     "not given for a model with continuous joints")  # fmt: skip
            model.lowerPositionLimit = np.array(lo)
            model.upperPositionLimit = np.array(hi)
        return self._rebuilt(model=model)

    def _rebuilt(
        self,
        model: pin.Model | None = None,
        axes: str | Iterable[str] | None = None,
        friction: Friction | None | str = "same",
    ) -> RobotModel:
        """This robot with some parts replaced, every other setting kept."""
        robot = RobotModel(
            self._model if model is None else model,
            self._ee_frame,
            self.axes if axes is None else axes,
            pinv_damping=self._damping,
            singularity_threshold=self._sigma_thr,
            max_pinv_damping=self._max_damping,
            source=self._source,
            friction=self._friction if isinstance(friction, str) else friction,
            frame_type=self._frame_type,
        )
        # (its model is in joint coordinates already: what was converted is said here)
        robot._continuous, robot._config_size = self._continuous, self._config_size
        robot._config_rows = self._config_rows
        return robot

    def with_axes(self, axes: str | Iterable[str]) -> RobotModel:
        """The same robot with other task axes."""
        return self._rebuilt(axes=axes)

    @property
    def friction(self) -> Friction | None:
        """The joint friction model (``None``: the model has none)."""
        return self._friction

    def with_friction(self, friction: Friction | None) -> RobotModel:
        """The same robot with joint friction ``friction`` (``None`` removes it).

        Raises:
            ShapeError: ``friction`` is for another number of joints.
        """
        return self._rebuilt(friction=friction)

    @property
    def armature(self) -> np.ndarray:
        """Rotor inertia per joint [kg·m², or kg for a prismatic joint] (read-only).

        What a geared joint's motor adds to the joint-space inertia, ``M(q) + diag(armature)``:
        Pinocchio's ``crba``, ``rnea`` and ``aba`` include it, and so every part of the
        library (observers, inner loop, plants, MuJoCo). A URDF has no field for it.
        """
        return readonly(np.array(self._model.armature, dtype=float))

    def with_armature(self, values: ArrayLike) -> RobotModel:
        """The same robot with rotor inertia ``values`` per joint (scalar or one per joint).

        Raises:
            ParameterError: A negative value.
            NonFiniteError: A value that is not finite.
            ShapeError: Not one value per joint.
        """
        given = np.asarray(values, dtype=float)
        rotor = as_vector(np.full(self.nv, float(given)) if given.ndim == 0 else given,
                          self.nv, "armature")  # fmt: skip
        if np.any(rotor < 0.0):
            raise ParameterError("armature", values, "rotor inertias >= 0 [kg·m²]")
        model = pin.Model(self._model)
        model.armature = rotor
        return self._rebuilt(model=model)

    @property
    def inertial_parameters(self) -> np.ndarray:
        """Each joint's body's ten inertial parameters (njoints x 10), Pinocchio's order.

        ``[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`` in the joint's
        frame, the rotational inertia about the joint's origin (a payload included
        where one was added): the columns of ``computeJointTorqueRegressor``.
        """
        return readonly(np.array([np.asarray(self._model.inertias[i].toDynamicParameters())
                                  for i in range(1, self._model.njoints)]))  # fmt: skip

    def with_inertial_parameters(self, params: ArrayLike) -> RobotModel:
        """The same robot with each joint's body's inertial parameters replaced.

        Args:
            params: (njoints x 10), as :attr:`inertial_parameters` orders them.

        Raises:
            ShapeError: Not one row of ten per joint.
            NonFiniteError: A value that is not finite.
        """
        values = np.asarray(params, dtype=float)
        shape = (self._model.njoints - 1, 10)
        if values.shape != shape:
            raise ShapeError("params", shape, values.shape)
        if not np.all(np.isfinite(values)):
            raise NonFiniteError("params")
        model = pin.Model(self._model)
        for i in range(1, model.njoints):
            p = values[i - 1]
            if abs(p[0]) > 1e-12:
                model.inertias[i] = pin.Inertia.FromDynamicParameters(p)
                continue
            # no mass (a URDF body without <inertial>): no centre of mass to divide by
            if np.abs(p[1:4]).max() > 1e-12:
                raise ParameterError(
                    "params", p.tolist(),
                    f"a first moment of zero where the mass is zero ({model.names[i]}'s body)",
                )  # fmt: skip
            xx, xy, yy, xz, yz, zz = p[4:]
            rotational = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
            model.inertias[i] = pin.Inertia(0.0, np.zeros(3), rotational)
        return self._rebuilt(model=model)

    def geometry_model(self, kind: str = "visual") -> pin.GeometryModel:
        """The robot's visual or collision geometry from its URDF, reduced like the robot.

        Args:
            kind: ``"visual"`` or ``"collision"``.

        Raises:
            ModelLoadError: The robot was not loaded from a URDF, or its meshes are missing.
        """
        types = {"visual": pin.GeometryType.VISUAL, "collision": pin.GeometryType.COLLISION}
        if kind not in types:
            raise ParameterError("kind", kind, '"visual" or "collision"')
        src = self._source
        if "urdf" not in src:
            raise ModelLoadError(f"the robot was not loaded from a URDF: no {kind} geometry", "")
        full = pin.buildModelFromUrdf(src["urdf"])
        try:
            geom = pin.buildGeomFromUrdf(
                full, src["urdf"], types[kind], package_dirs=src["package_dirs"]
            )
        except (RuntimeError, ValueError) as exc:
            raise ModelLoadError(
                f"could not load the {kind} meshes of {src['urdf']}: {exc}. Pass the folders "
                "that resolve its package:// URIs (package_dirs=..., or --package-dir on the "
                "command line)",
                src["urdf"],
            ) from exc
        if src.get("locked_joints"):
            full, locked, _ = _unique_locked_names(full, list(src["locked_joints"]))
            q_ref = np.array(src["locked_configuration"])
            _, geoms = pin.buildReducedModel(full, [geom], locked, q_ref)
            geom = geoms[0]
        return geom

    def with_scaled_masses(self, factor: float) -> RobotModel:
        """The same robot with every link's mass and rotational inertia times ``factor``.

        For model-error studies: a plant whose links are heavier (``factor > 1``)
        or lighter than the model says.

        Raises:
            ParameterError: ``factor`` is not positive.
        """
        factor = positive_real(factor, "factor")
        model = pin.Model(self._model)
        for j in range(1, model.njoints):
            inertia = model.inertias[j]
            model.inertias[j] = pin.Inertia(
                inertia.mass * factor, inertia.lever, inertia.inertia * factor
            )
        return self._rebuilt(model=model)

    def with_payload(
        self,
        mass: float,
        com: ArrayLike,
        inertia: ArrayLike | None = None,
        frame: str | None = None,
        frame_type: str | None = None,
    ) -> RobotModel:
        """The same robot carrying a rigid payload on a frame.

        Args:
            mass: Payload mass [kg] (positive).
            com: Its centre of mass in ``frame`` (3,) [m].
            inertia: Its rotational inertia about the centre of mass, in
                ``frame`` axes (3 x 3, symmetric positive semidefinite)
                [kg·m²]; default none (a point mass).
            frame: The frame it is fixed to; default the end-effector frame.
            frame_type: Which frame ``frame`` is, where several have its name
                (see :func:`find_frame`).

        Raises:
            FrameNotFoundError: ``frame`` is not in the model.
            ParameterError: A non-positive mass or an invalid inertia.
        """
        mass = positive_real(mass, "mass")
        com_ = as_vector(com, 3, "com")
        if inertia is None:
            inertia_ = np.zeros((3, 3))
        else:
            inertia_ = np.array(inertia, dtype=float)
            if inertia_.shape != (3, 3):
                raise ShapeError("inertia", (3, 3), inertia_.shape)
            if not np.all(np.isfinite(inertia_)) or not np.allclose(inertia_, inertia_.T):
                raise ParameterError("inertia", inertia, "a finite symmetric 3 x 3 matrix")
            if np.linalg.eigvalsh(inertia_).min() < -1e-12:
                raise ParameterError("inertia", inertia, "positive semidefinite")
        fid = self._fid if frame is None else find_frame(self._model, frame, frame_type)
        model = pin.Model(self._model)
        placement = model.frames[fid].placement  # joint from frame
        local = pin.Inertia(mass, com_, inertia_)
        model.inertias[model.frames[fid].parentJoint] += placement.act(local)
        return self._rebuilt(model=model)

    def copy(self) -> RobotModel:
        """An equal, independent model (same frame, axes and damping)."""
        return self.with_axes(self.axes)

    # ----------------------------------------------------------------- analysis
    # Convenience for a single evaluation: each call makes a fresh RobotDynamics
    # (its own pin.Data), safe anywhere. For anything else, own a RobotDynamics.
    def dynamics(self) -> RobotDynamics:
        """A new :class:`~sensorless_admittance.dynamics.RobotDynamics` on this model."""
        from .dynamics import RobotDynamics

        return RobotDynamics(self)

    def compute(self, q: ArrayLike, v: ArrayLike) -> RobotState:
        """Every quantity of a control step at ``(q, v)`` (see :meth:`RobotDynamics.compute`)."""
        return self.dynamics().compute(self.check_q(q), self.check_v(v))

    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """Joint-space inertia matrix ``M(q)`` [kg·m²]."""
        return self.dynamics().mass_matrix(q)

    def gravity(self, q: ArrayLike) -> np.ndarray:
        """Generalized gravity ``G(q)`` [N·m]."""
        return self.dynamics().gravity(q)


def _reduced(full: pin.Model, locked: list[str], q_ref: np.ndarray) -> pin.Model:
    """``full`` with the ``locked`` joints fixed at ``q_ref``.

    (Pinocchio's reduction finds a joint's frame by the joint's name, and
    fails where a link has that name too, as the SO-100's ``gripper``: such
    a joint is reduced under a name of its own, and its frame named back.)
    """
    full, ids, renamed = _unique_locked_names(full, locked)
    model = pin.buildReducedModel(full, ids, q_ref)
    for k in range(len(model.frames)):
        frame = model.frames[k]
        if frame.name in renamed:
            frame.name = renamed[frame.name]
            model.frames[k] = frame
    return model


def _unique_locked_names(
    full: pin.Model, locked: list[str]
) -> tuple[pin.Model, list[int], dict[str, str]]:
    """A copy of ``full`` whose ``locked`` joints' names no frame of another kind shares.

    Returns the copy, the locked joints' ids, and the names given (new to old).
    """
    full = pin.Model(full)
    ids = [full.getJointId(name) for name in locked]
    renamed = {}
    for name, joint in zip(locked, ids, strict=True):
        if sum(f.name == name for f in full.frames) > 1:
            unique = f"{name}#locked"
            full.names[joint] = unique
            for k in range(len(full.frames)):
                frame = full.frames[k]
                if frame.type == pin.FrameType.JOINT and frame.parentJoint == joint:
                    frame.name = unique
                    full.frames[k] = frame
            renamed[unique] = name
    return full, ids, renamed


_UNBOUNDED = {
    "JointModelRUBX": pin.JointModelRX,
    "JointModelRUBY": pin.JointModelRY,
    "JointModelRUBZ": pin.JointModelRZ,
}


def _in_joint_coordinates(model: pin.Model) -> tuple[pin.Model, tuple[str, ...]]:
    """A copy of ``model`` whose continuous joints are revolute joints without limits.

    A continuous joint's configuration in Pinocchio is ``(cos θ, sin θ)``
    (nq = 2, nv = 1); the same joint as a revolute one is configured by its
    angle ``θ``, with the same kinematics and dynamics at every angle. So
    every joint's position is one coordinate, what its encoder reads, and
    the library's arithmetic on positions (observers, supervision, limits,
    plants) holds as it is, with the angle free to go round any number of
    turns. Returns the copy and the names of the joints converted.

    Raises:
        UnsupportedJointError: A joint with several coordinates (spherical,
            planar, free-flyer, ...), which has no such chart.
    """
    names = list(model.names)
    kinds = [model.joints[i].shortname() for i in range(model.njoints)]
    unbounded = [i for i in range(1, model.njoints) if kinds[i] in _UNBOUNDED
                 or kinds[i] == "JointModelRevoluteUnboundedUnaligned"]  # fmt: skip
    other = [names[i] for i in range(1, model.njoints)
             if model.joints[i].nq != model.joints[i].nv and i not in unbounded]  # fmt: skip
    if other:
        raise UnsupportedJointError(
            f"joints {other} have several position coordinates (spherical, planar or "
            "free-flyer joints): the library needs one coordinate per joint (revolute, "
            "prismatic or continuous). Lock them, or split them into single joints.",
            other,
        )
    if not unbounded:
        return pin.Model(model), ()
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    out = pin.Model()
    out.name = model.name
    out.gravity = model.gravity
    lower, upper = [], []
    for i in range(1, model.njoints):
        joint = model.joints[i]
        if i in unbounded:
            if kinds[i] in _UNBOUNDED:
                new = _UNBOUNDED[kinds[i]]()
            else:  # (the bindings give no axis: the joint's motion subspace is it)
                new = pin.JointModelRevoluteUnaligned(np.ravel(data.joints[i].S)[3:])
            lower.append(-np.inf)
            upper.append(np.inf)
        else:
            new = joint
            rows = slice(joint.idx_q, joint.idx_q + joint.nq)
            lower.extend(model.lowerPositionLimit[rows])
            upper.extend(model.upperPositionLimit[rows])
        out.addJoint(model.parents[i], new, model.jointPlacements[i], names[i])
        out.inertias[i] = model.inertias[i]
    for frame in list(model.frames)[1:]:  # the universe frame is there already
        out.addFrame(pin.Frame(frame), False)
    for name in ("effortLimit", "velocityLimit", "lowerEffortLimit", "upperEffortLimit",
                 "lowerVelocityLimit", "upperVelocityLimit", "friction", "damping", "armature",
                 "rotorInertia", "rotorGearRatio", "lowerDryFrictionLimit",
                 "upperDryFrictionLimit"):  # fmt: skip
        if hasattr(model, name):  # (per velocity coordinate: the same in both)
            setattr(out, name, np.array(getattr(model, name)))
    out.lowerPositionLimit, out.upperPositionLimit = np.array(lower), np.array(upper)
    return out, tuple(names[i] for i in unbounded)
