r"""Robot model: the rigid-body quantities the observers and controller need.

Everything comes from Pinocchio:

.. math::

    M(q)\,\ddot q + C(q, \dot q)\,\dot q + G(q) = u + J(q)^T F_c

with the task Jacobian :math:`J` made of the selected rows of the end-effector
frame Jacobian expressed in the *world-aligned frame at the end effector*
(Pinocchio's ``LOCAL_WORLD_ALIGNED``): linear rows are the velocity of the
frame origin in world axes [m/s], angular rows the angular velocity in world
axes [rad/s]. A wrench in the same convention is a force [N] applied at the
frame origin and a moment [N·m] about it, both in world axes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import eigenpy
import numpy as np
import pinocchio as pin

from . import robot_data
from ._validation import as_vector, positive_real
from .exceptions import (
    FrameNotFoundError,
    InvalidAxisError,
    ModelLoadError,
    UnsupportedJointError,
)

AXIS_NAMES: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")
"""Task-axis names, in the row order of a 6D world-aligned Jacobian."""

ALL_AXES = AXIS_NAMES

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_ZEROS3 = np.zeros(3)


class RobotState(NamedTuple):
    """Everything a control step needs at one ``(q, v)``, computed once.

    Attributes:
        q: Joint positions [rad or m].
        v: Joint velocities used for the velocity-dependent terms [rad/s].
        M: Joint-space inertia matrix ``M(q)`` (n x n) [kg·m²].
        Minv: Its inverse (n x n); ``None`` in the states the observers
            compute for the controller, which never needs it (use
            :meth:`RobotModel.inverse_mass_matrix`).
        nle: Non-linear effects ``C(q, v) v + G(q)`` (n,) [N·m].
        J: Task Jacobian, selected rows (m x n).
        J_pinv: Damped pseudo-inverse ``Jᵀ (J Jᵀ + λ² I)⁻¹`` (n x m).
        Jdot_v: ``J̇(q, v) v`` for the selected rows (m,) [m/s², rad/s²].
        position: End-effector position in the world frame (3,) [m].
        rotation: End-effector orientation, world from frame (3 x 3).
    """

    q: np.ndarray
    v: np.ndarray
    M: np.ndarray
    Minv: np.ndarray | None
    nle: np.ndarray
    J: np.ndarray
    J_pinv: np.ndarray
    Jdot_v: np.ndarray
    position: np.ndarray
    rotation: np.ndarray


def _parse_axes(axes: Sequence[str]) -> tuple[str, ...]:
    if isinstance(axes, str):
        axes = tuple(a.strip() for a in axes.split(",") if a.strip())
    axes = tuple(axes)
    bad = [a for a in axes if a not in AXIS_NAMES]
    if bad:
        raise InvalidAxisError(
            f"unknown task axes {bad}; valid axes are {list(AXIS_NAMES)}", axes, AXIS_NAMES
        )
    if len(set(axes)) != len(axes):
        raise InvalidAxisError(f"task axes repeat: {list(axes)}", axes, AXIS_NAMES)
    if not axes:
        raise InvalidAxisError("at least one task axis is needed", axes, AXIS_NAMES)
    return axes


class RobotModel:
    """A fixed-base manipulator with a selected end-effector frame and task axes.

    Build one with :meth:`from_urdf` or :meth:`from_example_robot_data`.

    Args:
        model: The Pinocchio model (copied; the caller's model is not touched).
        ee_frame: Name of the end-effector frame.
        axes: Task axes, a sequence of names from ``x, y, z, rx, ry, rz``,
            or a comma-separated string.
        pinv_damping: Damping ``λ`` of the task pseudo-inverse
            ``Jᵀ (J Jᵀ + λ² I)⁻¹`` (and of ``(Jᵀ)⁺``). The bias it introduces
            is of relative order ``λ² / σ_min(J)²``.
        source: Where the model came from (for messages and the viewer).
    """

    def __init__(
        self,
        model: pin.Model,
        ee_frame: str,
        axes: Sequence[str] = ALL_AXES,
        *,
        pinv_damping: float = 1e-3,
        source: dict | None = None,
    ):
        self._model = pin.Model(model)
        self._data = self._model.createData()
        self._check_joints()
        if not self._model.existFrame(ee_frame):
            raise FrameNotFoundError("frame", ee_frame, [f.name for f in self._model.frames])
        self._ee_frame = ee_frame
        self._fid = self._model.getFrameId(ee_frame)
        self._axes = _parse_axes(axes)
        self._rows = np.array([AXIS_NAMES.index(a) for a in self._axes], dtype=int)
        self._all_rows = len(self._axes) == 6 and tuple(self._rows) == tuple(range(6))
        self._has_rotation = any(a.startswith("r") for a in self._axes)
        self._damping = positive_real(pinv_damping, "pinv_damping")
        self._lam2_eye = self._damping**2 * np.eye(len(self._axes))
        self._source = dict(source or {})

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        ee_frame: str,
        axes: Sequence[str] = ALL_AXES,
        locked_joints: Sequence[str] = (),
        *,
        locked_configuration: Sequence[float] | None = None,
        package_dirs: Sequence[str | Path] = (),
        pinv_damping: float = 1e-3,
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

        Raises:
            ModelLoadError: Missing or unparsable file.
            FrameNotFoundError: ``ee_frame`` or a locked joint is not in the model.
            UnsupportedJointError: A joint is not a plain coordinate (nq ≠ nv).
        """
        path = Path(path)
        if not path.is_file():
            raise ModelLoadError(f"URDF file not found: {path}", str(path))
        try:
            full = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            raise ModelLoadError(f"could not parse URDF {path}: {exc}", str(path)) from exc
        return cls._from_full_model(
            full,
            ee_frame,
            axes,
            locked_joints,
            locked_configuration,
            pinv_damping,
            {"urdf": str(path.resolve()), "package_dirs": [str(p) for p in package_dirs]},
        )

    @classmethod
    def from_example_robot_data(
        cls,
        name: str,
        ee_frame: str | None = None,
        axes: Sequence[str] = ALL_AXES,
        locked_joints: Sequence[str] | None = None,
        *,
        pinv_damping: float = 1e-3,
    ) -> RobotModel:
        """Load a robot shipped by the ``example-robot-data`` package.

        Args:
            name: Robot name, e.g. ``"panda"`` (see
                :func:`sensorless_admittance.robot_data.available_robots`).
            ee_frame: End-effector frame; defaults to the robot's usual tool
                frame where the library knows one (``panda_hand_tcp``).
            axes: Task axes.
            locked_joints: Joints to lock; defaults to the robot's gripper
                joints where known (the Panda's two fingers).
            pinv_damping: See the class docstring.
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
        return cls.from_urdf(
            robot_data.robots_dir() / desc.urdf,
            ee_frame,
            axes,
            locked_joints,
            package_dirs=[robot_data.package_dir()],
            pinv_damping=pinv_damping,
        )

    @classmethod
    def _from_full_model(
        cls, full, ee_frame, axes, locked_joints, locked_configuration, pinv_damping, source
    ) -> RobotModel:
        locked = list(locked_joints)
        valid = list(full.names)[1:]
        for name in locked:
            if not full.existJointName(name):
                raise FrameNotFoundError("joint", name, valid)
        if locked_configuration is None:
            q_ref = pin.neutral(full)
        else:
            q_ref = as_vector(locked_configuration, full.nq, "locked_configuration")
        if locked:
            ids = [full.getJointId(n) for n in locked]
            model = pin.buildReducedModel(full, ids, q_ref)
        else:
            model = full
        source = dict(source, locked_joints=locked, locked_configuration=q_ref.tolist())
        return cls(model, ee_frame, axes, pinv_damping=pinv_damping, source=source)

    def _check_joints(self) -> None:
        bad = [
            self._model.names[i]
            for i in range(1, self._model.njoints)
            if self._model.joints[i].nq != self._model.joints[i].nv
        ]
        if bad:
            raise UnsupportedJointError(
                f"joints {bad} have nq != nv (continuous, spherical or free-flyer joints); "
                "the observers treat q as a plain coordinate vector. Give them limits as "
                "revolute joints in the URDF, or lock them.",
                bad,
            )
        if self._model.nv == 0:
            raise UnsupportedJointError("the model has no movable joint", [])

    # --------------------------------------------------------------- properties
    @property
    def model(self) -> pin.Model:
        """The underlying Pinocchio model (the library's own copy)."""
        return self._model

    @property
    def nq(self) -> int:
        """Number of configuration coordinates."""
        return self._model.nq

    @property
    def nv(self) -> int:
        """Number of joints (velocity coordinates)."""
        return self._model.nv

    @property
    def axes(self) -> tuple[str, ...]:
        """Selected task axes, in the order of task vectors."""
        return self._axes

    @property
    def task_dim(self) -> int:
        """Number of selected task axes ``m``."""
        return len(self._axes)

    @property
    def task_rows(self) -> np.ndarray:
        """Rows of the 6D world-aligned quantities that form the task."""
        return self._rows.copy()

    @property
    def has_rotation(self) -> bool:
        """Whether any rotational axis is selected."""
        return self._has_rotation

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
    def joint_names(self) -> list[str]:
        """Names of the controlled joints."""
        return list(self._model.names)[1:]

    @property
    def lower_limits(self) -> np.ndarray:
        """Lower joint position limits [rad or m]."""
        return self._model.lowerPositionLimit.copy()

    @property
    def upper_limits(self) -> np.ndarray:
        """Upper joint position limits [rad or m]."""
        return self._model.upperPositionLimit.copy()

    @property
    def velocity_limits(self) -> np.ndarray:
        """Joint velocity limits [rad/s or m/s]."""
        return self._model.velocityLimit.copy()

    @property
    def effort_limits(self) -> np.ndarray:
        """Joint effort limits [N·m or N]."""
        return self._model.effortLimit.copy()

    @property
    def source(self) -> dict:
        """Where the model came from (URDF path, package dirs, locked joints)."""
        return dict(self._source)

    def neutral(self) -> np.ndarray:
        """Neutral configuration."""
        return pin.neutral(self._model)

    def __repr__(self) -> str:
        return (
            f"RobotModel(nv={self.nv}, ee_frame={self._ee_frame!r}, axes={self._axes}, "
            f"urdf={self._source.get('urdf')!r})"
        )

    # ------------------------------------------------------------- validation
    def check_q(self, q: object, name: str = "q") -> np.ndarray:
        """Return ``q`` as a new float vector of length ``nq`` or raise."""
        return as_vector(q, self._model.nq, name)

    def check_v(self, v: object, name: str = "v") -> np.ndarray:
        """Return ``v`` as a new float vector of length ``nv`` or raise."""
        return as_vector(v, self._model.nv, name)

    # ----------------------------------------------------------- computations
    def compute(self, q: object, v: object) -> RobotState:
        """Compute every quantity of a control step at ``(q, v)``, once.

        One ``computeAllTerms`` pass gives M, the non-linear effects, the joint
        Jacobians and the kinematics with zero joint acceleration (hence
        ``J̇ v`` as the classical acceleration of the frame); a sparse Cholesky
        of M gives its inverse.
        """
        return self._compute(self.check_q(q), self.check_v(v), minv=True)

    def _compute(self, q: np.ndarray, v: np.ndarray, minv: bool = False) -> RobotState:
        """:meth:`compute` without input checks (the hot path); ``Minv`` only on request."""
        model, data, fid = self._model, self._data, self._fid
        pin.computeAllTerms(model, data, q, v)
        if minv:
            pin.cholesky.decompose(model, data)
            Minv = pin.cholesky.computeMinv(model, data).copy()
        else:
            Minv = None
        oMf = pin.updateFramePlacement(model, data, fid)
        J6 = pin.getFrameJacobian(model, data, fid, _LWA)
        a6 = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector
        if self._all_rows:
            J, Jdot_v = J6, a6
        else:
            J, Jdot_v = J6[self._rows], a6[self._rows]
        gram = J @ J.T + self._lam2_eye
        J_pinv = eigenpy.LLT(gram).solve(J).T  # SPD solve, less overhead than numpy's
        return RobotState(
            q,
            v,
            data.M.copy(),
            Minv,
            data.nle.copy(),
            J,
            J_pinv,
            Jdot_v,
            oMf.translation.copy(),
            oMf.rotation.copy(),
        )

    def mass_matrix(self, q: object) -> np.ndarray:
        """Joint-space inertia matrix ``M(q)`` [kg·m²]."""
        M = pin.crba(self._model, self._data, self.check_q(q))
        return np.triu(M) + np.triu(M, 1).T

    def inverse_mass_matrix(self, q: object) -> np.ndarray:
        """``M(q)⁻¹`` [1/(kg·m²)]."""
        return self._minv(self.check_q(q))

    def _minv(self, q: np.ndarray) -> np.ndarray:
        Minv = pin.computeMinverse(self._model, self._data, q)
        return np.triu(Minv) + np.triu(Minv, 1).T

    def coriolis_matrix(self, q: object, v: object) -> np.ndarray:
        """Coriolis matrix ``C(q, v)`` with ``Ṁ − 2C`` skew-symmetric [N·m·s]."""
        return pin.computeCoriolisMatrix(
            self._model, self._data, self.check_q(q), self.check_v(v)
        ).copy()

    def gravity(self, q: object) -> np.ndarray:
        """Generalized gravity ``G(q)`` [N·m]."""
        return pin.computeGeneralizedGravity(self._model, self._data, self.check_q(q)).copy()

    def nonlinear_effects(self, q: object, v: object) -> np.ndarray:
        """``C(q, v) v + G(q)`` [N·m]."""
        return pin.nonLinearEffects(
            self._model, self._data, self.check_q(q), self.check_v(v)
        ).copy()

    def frame_jacobian(self, q: object) -> np.ndarray:
        """Full 6 x n world-aligned end-effector Jacobian."""
        return pin.computeFrameJacobian(
            self._model, self._data, self.check_q(q), self._fid, _LWA
        ).copy()

    def jacobian(self, q: object) -> np.ndarray:
        """Task Jacobian (selected rows of :meth:`frame_jacobian`)."""
        return self.frame_jacobian(q)[self._rows]

    def jacobian_dot_times_v(self, q: object, v: object) -> np.ndarray:
        """``J̇(q, v) v`` for the task rows [m/s², rad/s²]."""
        q, v = self.check_q(q), self.check_v(v)
        pin.forwardKinematics(self._model, self._data, q, v, np.zeros(self._model.nv))
        a6 = pin.getFrameClassicalAcceleration(self._model, self._data, self._fid, _LWA).vector
        return a6[self._rows].copy()

    def ee_pose(self, q: object) -> pin.SE3:
        """End-effector placement in the world frame."""
        pin.framesForwardKinematics(self._model, self._data, self.check_q(q))
        return pin.SE3(self._data.oMf[self._fid])

    def ee_motion(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """End-effector position (3,), rotation (3x3) and world-aligned twist (6,).

        The twist is ``[linear velocity of the frame origin, angular velocity]``
        in world axes. Inputs are not checked (used by the simulator).
        """
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, q, v)
        oMf = pin.updateFramePlacement(model, data, self._fid)
        twist = pin.getFrameVelocity(model, data, self._fid, _LWA).vector
        return oMf.translation.copy(), oMf.rotation.copy(), twist.copy()

    def external_torque(self, q: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        """Joint torque ``J6(q)ᵀ w`` of a world-aligned wrench at the end effector."""
        J6 = pin.computeFrameJacobian(self._model, self._data, q, self._fid, _LWA)
        return J6.T @ wrench

    def forward_dynamics_unchecked(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, wrench: np.ndarray
    ) -> np.ndarray:
        """:meth:`forward_dynamics` without input checks (the simulator's hot path)."""
        J6 = pin.computeFrameJacobian(self._model, self._data, q, self._fid, _LWA)
        return pin.aba(self._model, self._data, q, v, tau + J6.T @ wrench).copy()

    def copy(self) -> RobotModel:
        """An independent model with the same frame, axes and damping (own ``pin.Data``)."""
        return RobotModel(
            self._model, self._ee_frame, self._axes, pinv_damping=self._damping, source=self._source
        )

    def forward_dynamics(
        self, q: object, v: object, tau: object, wrench: object | None = None
    ) -> np.ndarray:
        r"""Joint acceleration under torque ``tau`` and an end-effector wrench.

        .. math:: \ddot q = M^{-1}\,(\tau + J_6^T w - C \dot q - G)

        Args:
            q: Joint positions.
            v: Joint velocities.
            tau: Joint torques [N·m].
            wrench: Optional 6D wrench ``[f, m]`` at the end-effector frame
                origin in world axes [N, N·m].
        """
        q, v = self.check_q(q), self.check_v(v)
        tau = as_vector(tau, self.nv, "tau")
        if wrench is not None:
            tau = tau + self.external_torque(q, as_vector(wrench, 6, "wrench"))
        return pin.aba(self._model, self._data, q, v, tau).copy()

    def task_error(
        self,
        position: np.ndarray,
        rotation: np.ndarray,
        position_ref: np.ndarray,
        rotation_ref: np.ndarray,
    ) -> np.ndarray:
        """Task-space error of a pose w.r.t. a reference pose, selected axes.

        Linear part ``p − p_ref`` [m]; angular part ``log(R R_refᵀ)`` [rad],
        the SO(3) logarithm in world axes (first-order consistent with the
        world-aligned angular velocity).
        """
        if self._has_rotation:
            err6 = np.concatenate((position - position_ref, pin.log3(rotation @ rotation_ref.T)))
        else:
            err6 = np.concatenate((position - position_ref, _ZEROS3))
        return err6 if self._all_rows else err6[self._rows]

    def difference(self, q0: object, q1: object) -> np.ndarray:
        """Tangent vector from ``q0`` to ``q1`` (``q1 − q0`` for plain joints)."""
        return pin.difference(self._model, self.check_q(q0, "q0"), self.check_q(q1, "q1"))

    def within_limits(self, q: object, margin: float = 0.0) -> bool:
        """Whether ``q`` lies within the joint position limits (minus ``margin``)."""
        q = self.check_q(q)
        lo, hi = self._model.lowerPositionLimit, self._model.upperPositionLimit
        return bool(np.all(q >= lo + margin) and np.all(q <= hi - margin))
