"""Force-sensorless admittance controller: observer + outer admittance + inner backstepping."""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ._validation import as_vector, positive_real, readonly
from .admittance import AdmittanceFilter
from .backstepping import BacksteppingLoop
from .exceptions import (
    ParameterError,
    SensorlessAdmittanceError,
    SensorlessAdmittanceWarning,
    ShapeError,
)
from .observers.base import Observer, ObserverEstimate
from .robot import RobotModel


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


class AdmittanceController:
    """The paper's controller for any robot model and task-axis selection.

    Each :meth:`step` takes the measured joint positions and

    1. updates the observer with them and the torque applied over the last
       period, giving ``x̂2``, ``d̂`` and the wrench estimate ``F̂``;
    2. advances the admittance filter (:class:`AdmittanceFilter`), giving the
       commanded pose ``x_c = x_d + e`` (rotations: ``R_c = exp(e_r) R_d``);
    3. computes the joint torque of the backstepping loop
       (:class:`BacksteppingLoop`) at the observer's robot state.

    Args:
        robot: The robot model (defines the task axes).
        observer: Any :class:`~sensorless_admittance.observers.Observer` on ``robot``.
        mass: Desired mass ``M_d`` per task axis (scalar, vector or matrix).
        damping: Desired damping ``C_d``.
        stiffness: Desired stiffness ``K_d``.
        k1: Inner-loop position gain [1/s].
        k2: Inner-loop velocity gain [1/s].
        dt: Control period [s].
        null_stiffness: Null-space posture stiffness [1/s²] (redundant arms).
        null_damping: Null-space posture damping [1/s].
        torque_limits: ``None`` (no saturation, as in the paper), ``"urdf"``
            for the model's effort limits, or per-joint limits [N·m]. The
            torque is clipped to ``±limit`` and the observer is told the
            clipped torque, so its estimates stay consistent.
    """

    def __init__(
        self,
        robot: RobotModel,
        observer: Observer,
        *,
        mass: object,
        damping: object,
        stiffness: object,
        k1: object,
        k2: object,
        dt: float,
        null_stiffness: object = 25.0,
        null_damping: object = 10.0,
        torque_limits: object | None = None,
    ):
        if not isinstance(observer, Observer):
            raise TypeError(f"observer must be an Observer, got {type(observer).__name__}")
        if observer.robot is not robot:
            raise SensorlessAdmittanceError("observer was built on a different RobotModel")
        self._robot = robot
        self._observer = observer
        self._dt = positive_real(dt, "dt")
        m = robot.task_dim
        self._m = m
        self._admittance = AdmittanceFilter(mass, damping, stiffness, m)
        self._inner = BacksteppingLoop(robot, k1, k2, null_stiffness, null_damping)
        self._limits = self._torque_limits(robot, torque_limits)
        self._saturated = False
        self._rows = robot.task_rows
        self._all_rows = tuple(self._rows) == tuple(range(6))
        self._rot_sel = robot.has_rotation
        self._ref: TaskTarget | None = None
        self._cmd: TaskTarget | None = None
        self._tau: np.ndarray | None = None
        self._accel: np.ndarray | None = None  # M⁻¹(tau − nle) of the last step

    @staticmethod
    def _torque_limits(robot: RobotModel, limits: object | None) -> np.ndarray | None:
        if limits is None:
            return None
        if isinstance(limits, str):
            if limits != "urdf":
                raise ParameterError("torque_limits", limits, 'None, "urdf" or per-joint limits')
            limits = robot.effort_limits
        arr = as_vector(
            np.broadcast_to(np.asarray(limits, float), (robot.nv,)), robot.nv, "torque_limits"
        )
        if np.any(arr <= 0):
            raise ParameterError("torque_limits", limits, "positive")
        return readonly(arr)

    # ---------------------------------------------------------------- access
    @property
    def robot(self) -> RobotModel:
        """The robot model."""
        return self._robot

    @property
    def torque_limits(self) -> np.ndarray | None:
        """Per-joint torque limits [N·m], or ``None``."""
        return self._limits

    @property
    def saturated(self) -> bool:
        """Whether the last torque was clipped to the limits."""
        return self._saturated

    @property
    def observer(self) -> Observer:
        """The observer."""
        return self._observer

    @property
    def admittance(self) -> AdmittanceFilter:
        """The outer admittance filter."""
        return self._admittance

    @property
    def inner_loop(self) -> BacksteppingLoop:
        """The inner backstepping loop."""
        return self._inner

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self._dt

    @property
    def estimate(self) -> ObserverEstimate:
        """Latest observer estimate (``.velocity``, ``.wrench`` in axis order, ...)."""
        return self._observer.estimate

    @property
    def reference(self) -> TaskTarget:
        """The reference ``x_d`` used by the last step."""
        self._require_reset()
        return self._ref

    @property
    def commanded(self) -> TaskTarget:
        """The commanded ``x_c`` produced by the last step."""
        self._require_reset()
        return self._cmd

    @property
    def tau(self) -> np.ndarray:
        """The torque returned by the last step (to be applied over the next period)."""
        self._require_reset()
        return self._tau

    def _require_reset(self) -> None:
        if self._tau is None:
            raise SensorlessAdmittanceError("controller not reset: call reset(q0) first")

    # -------------------------------------------------------------- commands
    def reset(self, q0: object, v0: object | None = None) -> np.ndarray:
        """Start at ``q0``: hold the current pose; return the first torque.

        The reference becomes the current end-effector pose with zero velocity,
        the posture of the null-space term becomes ``q0``.
        """
        est = self._observer.reset(q0, v0)
        st = self._observer.state
        sigma_min = float(np.linalg.svd(st.J, compute_uv=False).min())
        if sigma_min < 10.0 * self._robot.pinv_damping:
            warnings.warn(
                f"the task Jacobian is near-singular at the start (smallest singular value "
                f"{sigma_min:.1e}, damping {self._robot.pinv_damping:g}): the force estimate "
                "and the task motion are poorly defined there",
                SensorlessAdmittanceWarning,
                stacklevel=2,
            )
        zeros = readonly(np.zeros(self._m))
        self._ref = TaskTarget(
            readonly(st.position.copy()), readonly(st.rotation.copy()), zeros, zeros
        )
        self._inner.set_posture(st.q)
        self._admittance.reset()
        self._cmd = self._ref
        z1 = self._robot.task_error(
            st.position, st.rotation, self._ref.position, self._ref.rotation
        )
        tau, self._accel = self._inner.torque(st, est.disturbance, z1, zeros, zeros)
        if self._limits is not None:
            self._clip(tau)
        self._tau = readonly(tau)
        return self._tau

    def set_reference(
        self,
        position: object | None = None,
        rotation: object | None = None,
        velocity: object | None = None,
        acceleration: object | None = None,
    ) -> None:
        """Set the reference ``x_d``.

        A pose part left ``None`` keeps its value; velocity and acceleration
        left ``None`` become zero.

        Args:
            position: World position (3,) [m].
            rotation: Orientation as a 3 x 3 rotation matrix, or a ``pin.SE3``
                given as ``position`` sets both.
            velocity: Task velocity in axis order (m,).
            acceleration: Task acceleration in axis order (m,).
        """
        self._require_reset()
        if isinstance(position, pin.SE3):
            position, rotation = position.translation, position.rotation
        pos = self._ref.position if position is None else as_vector(position, 3, "position")
        if rotation is None:
            rot = self._ref.rotation
        else:
            rot = np.array(rotation, dtype=float)
            if rot.shape != (3, 3):
                raise ShapeError("rotation", (3, 3), rot.shape)
            if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
                raise SensorlessAdmittanceError("rotation is not a rotation matrix")
        vel = np.zeros(self._m) if velocity is None else as_vector(velocity, self._m, "velocity")
        acc = (
            np.zeros(self._m)
            if acceleration is None
            else as_vector(acceleration, self._m, "acceleration")
        )
        self._ref = TaskTarget(readonly(pos), readonly(rot), readonly(vel), readonly(acc))

    def step(self, q: object) -> np.ndarray:
        """One control period: measured ``q`` in, joint torque out [N·m]."""
        if self._tau is None:
            self._require_reset()
        obs, adm, ref = self._observer, self._admittance, self._ref
        est = obs._advance(self._robot.check_q(q), self._tau, self._dt, self._accel)
        st = obs.state
        e = adm.step(est.wrench, self._dt)
        if self._all_rows:
            pos_c = ref.position + e[:3]
            rot_c = pin.exp3(e[3:]) @ ref.rotation
        else:
            e6 = np.zeros(6)
            e6[self._rows] = e
            pos_c = ref.position + e6[:3]
            rot_c = pin.exp3(e6[3:]) @ ref.rotation if self._rot_sel else ref.rotation
        vel_c = ref.velocity + adm._s[self._m :]
        acc_c = ref.acceleration + adm._acc
        self._cmd = TaskTarget(pos_c, rot_c, vel_c, acc_c)
        z1 = self._robot.task_error(st.position, st.rotation, pos_c, rot_c)
        tau, self._accel = self._inner.torque(st, est.disturbance, z1, vel_c, acc_c)
        if self._limits is not None:
            self._clip(tau)
        tau.flags.writeable = False
        self._tau = tau
        return tau

    def _clip(self, tau: np.ndarray) -> None:
        """Clip ``tau`` in place; a clipped torque no longer matches the commanded acceleration."""
        lim = self._limits
        self._saturated = bool(np.any(np.abs(tau) > lim))
        if self._saturated:
            np.clip(tau, -lim, lim, out=tau)
            self._accel = None  # the observer computes M⁻¹(tau − nle) itself
