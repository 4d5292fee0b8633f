"""The rigid-body quantities of one control step, computed once into a record.

:class:`RobotDynamics` owns one ``pin.Data`` for one
:class:`~sensorless_admittance.RobotModel`; whoever computes dynamics in a
loop (an observer, a plant) owns one, so parts sharing a model never share
scratch memory. :meth:`RobotDynamics.compute` runs one ``computeAllTerms``
pass and returns an immutable :class:`RobotState`.
"""

from __future__ import annotations

from typing import NamedTuple

import eigenpy
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ._validation import as_vector
from .robot import RobotModel

__all__ = ["RobotDynamics", "RobotState"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class RobotState(NamedTuple):
    """Everything a control step needs at one ``(q, v)``, computed once.

    Attributes:
        q: Joint positions [rad or m].
        v: Joint velocities used for the velocity-dependent terms [rad/s].
        M: Joint-space inertia matrix ``M(q)`` (n x n) [kg·m²].
        nle: The model term ``C(q, v) v + G(q) + τ_f(v)`` (n,) [N·m]
            (``τ_f``: the robot's joint friction, if it has one).
        J: Task Jacobian, selected rows (m x n).
        J_pinv: Damped pseudo-inverse ``Jᵀ (J Jᵀ + λ² I)⁻¹`` (n x m).
        Jdot_v: ``J̇(q, v) v`` for the selected rows (m,) [m/s², rad/s²].
        position: End-effector position in the world frame (3,) [m].
        rotation: End-effector orientation, world from frame (3 x 3).
        sigma_min: Smallest singular value of ``J`` (the distance from a
            singularity); ``J_pinv`` is damped more below the robot's
            ``singularity_threshold``.
    """

    q: np.ndarray
    v: np.ndarray
    M: np.ndarray
    nle: np.ndarray
    J: np.ndarray
    J_pinv: np.ndarray
    Jdot_v: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    sigma_min: float

    def solve_mass(self, x: np.ndarray) -> np.ndarray:
        """``M⁻¹ x`` for a joint vector ``x`` (Cholesky solve, no inverse formed)."""
        return np.asarray(eigenpy.LLT(self.M).solve(x)).reshape(-1)

    def acceleration(self, tau: np.ndarray) -> np.ndarray:
        """Joint acceleration ``M⁻¹ (τ − C v − G − τ_f)`` under torque ``tau`` and no contact."""
        return self.solve_mass(tau - self.nle)

    def smallest_singular_value(self) -> float:
        """``σ_min(J)``, the distance of the task from a singularity [m/rad or 1]."""
        return self.sigma_min


class RobotDynamics:
    """The rigid-body algorithms for one robot, on its own ``pin.Data``.

    :meth:`compute` is the control step's one call (inputs not checked); the
    other methods compute one quantity each from checked inputs, for analysis
    and tests. Not thread-safe itself (one instance per thread, as per loop);
    many instances may share one :class:`~sensorless_admittance.RobotModel`.

    Args:
        robot: The robot model.
    """

    def __init__(self, robot: RobotModel):
        self._robot = robot
        self._model = robot.model
        self._data = robot.model.createData()
        self._fid = robot.ee_frame_id
        self._task = robot.task
        self._eye = np.eye(robot.task_dim)
        self._lam2 = robot.pinv_damping**2
        self._sigma2_thr = robot.singularity_threshold**2
        self._lam2_max = robot.max_pinv_damping**2
        # eigenpy returns a one-column (or one-row) matrix as a 1-D array: reshape
        self._shape_J6 = (6, robot.nv)
        self._shape_pinv = (robot.task_dim, robot.nv)
        self._friction = robot.friction

    @property
    def robot(self) -> RobotModel:
        """The robot model."""
        return self._robot

    def compute(self, q: np.ndarray, v: np.ndarray) -> RobotState:
        """All the quantities of a control step at ``(q, v)``.

        One ``computeAllTerms`` pass gives M, the non-linear effects, the joint
        Jacobians and the kinematics with zero joint acceleration (hence
        ``J̇ v`` as the classical acceleration of the frame). Inputs are not
        checked: float vectors of length ``nq`` and ``nv``, as
        :meth:`RobotModel.check_q` returns them, which the state keeps (not
        copied) and marks read-only, like all its arrays.
        """
        model, data, fid = self._model, self._data, self._fid
        pin.computeAllTerms(model, data, q, v)
        oMf = pin.updateFramePlacement(model, data, fid)
        J6 = pin.getFrameJacobian(model, data, fid, _LWA).reshape(self._shape_J6)
        a6 = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector
        task = self._task
        J, Jdot_v = task.select_rows(J6), task.select(a6)
        gram = J @ J.T
        # σ_min², watched every step (eigenpy: a third of numpy's overhead)
        sigma2 = max(float(eigenpy.SelfAdjointEigenSolver(gram).eigenvalues()[0]), 0.0)
        lam2 = self._lam2
        if sigma2 < self._sigma2_thr:  # variable damping near a singularity
            lam2 += (1.0 - sigma2 / self._sigma2_thr) * self._lam2_max
        # SPD solve, less overhead than numpy's
        J_pinv = eigenpy.LLT(gram + lam2 * self._eye).solve(J).reshape(self._shape_pinv).T
        nle = data.nle.copy() if self._friction is None else data.nle + self._friction.torque(v)
        state = RobotState(
            q,
            v,
            data.M.copy(),
            nle,
            J,
            J_pinv,
            Jdot_v,
            oMf.translation.copy(),
            oMf.rotation.copy(),
            float(np.sqrt(sigma2)),
        )
        for arr in state[:-1]:  # the record is immutable: its arrays too
            arr.setflags(write=False)
        return state

    def momentum_terms(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``Cᵀ(q, v) v − G(q) − τ_f(v)`` [N·m], the momentum drift (inputs not checked)."""
        model, data = self._model, self._data
        C = pin.computeCoriolisMatrix(model, data, q, v)
        beta = C.T @ v - pin.computeGeneralizedGravity(model, data, q)
        return beta if self._friction is None else beta - self._friction.torque(v)

    # ------------------------------------------------------- single quantities
    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """Joint-space inertia matrix ``M(q)`` [kg·m²]."""
        M = pin.crba(self._model, self._data, self._robot.check_q(q))
        return np.triu(M) + np.triu(M, 1).T

    def inverse_mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """``M(q)⁻¹`` [1/(kg·m²)]."""
        Minv = pin.computeMinverse(self._model, self._data, self._robot.check_q(q))
        return np.triu(Minv) + np.triu(Minv, 1).T

    def coriolis_matrix(self, q: ArrayLike, v: ArrayLike) -> np.ndarray:
        """Coriolis matrix ``C(q, v)`` with ``Ṁ − 2C`` skew-symmetric [N·m·s]."""
        robot = self._robot
        return np.array(
            pin.computeCoriolisMatrix(self._model, self._data, robot.check_q(q), robot.check_v(v))
        )

    def gravity(self, q: ArrayLike) -> np.ndarray:
        """Generalized gravity ``G(q)`` [N·m]."""
        return np.array(
            pin.computeGeneralizedGravity(self._model, self._data, self._robot.check_q(q))
        )

    def nonlinear_effects(self, q: ArrayLike, v: ArrayLike) -> np.ndarray:
        """The model term ``C(q, v) v + G(q) + τ_f(v)`` [N·m] (friction, if the robot has it)."""
        robot = self._robot
        q_, v_ = robot.check_q(q), robot.check_v(v)
        nle = np.array(pin.nonLinearEffects(self._model, self._data, q_, v_))
        return nle if self._friction is None else nle + self._friction.torque(v_)

    def friction_torque(self, v: ArrayLike) -> np.ndarray:
        """Joint friction ``τ_f(v)`` [N·m] (zeros when the robot has none)."""
        v_ = self._robot.check_v(v)
        return np.zeros_like(v_) if self._friction is None else self._friction.torque(v_)

    def frame_jacobian(self, q: ArrayLike) -> np.ndarray:
        """Full 6 x n world-aligned end-effector Jacobian."""
        q_ = self._robot.check_q(q)
        J6 = pin.computeFrameJacobian(self._model, self._data, q_, self._fid, _LWA)
        return np.array(J6).reshape(self._shape_J6)

    def jacobian(self, q: ArrayLike) -> np.ndarray:
        """Task Jacobian (selected rows of :meth:`frame_jacobian`)."""
        return self._task.select_rows(self.frame_jacobian(q))

    def jacobian_dot_times_v(self, q: ArrayLike, v: ArrayLike) -> np.ndarray:
        """``J̇(q, v) v`` for the task rows [m/s², rad/s²]."""
        robot, model, data = self._robot, self._model, self._data
        pin.forwardKinematics(model, data, robot.check_q(q), robot.check_v(v), np.zeros(robot.nv))
        a6 = pin.getFrameClassicalAcceleration(model, data, self._fid, _LWA).vector
        return np.array(self._task.select(a6))

    def ee_pose(self, q: ArrayLike) -> pin.SE3:
        """End-effector placement in the world frame."""
        pin.forwardKinematics(self._model, self._data, self._robot.check_q(q))
        return pin.SE3(pin.updateFramePlacement(self._model, self._data, self._fid))

    def forward_dynamics(
        self, q: ArrayLike, v: ArrayLike, tau: ArrayLike, wrench: ArrayLike | None = None
    ) -> np.ndarray:
        r"""Joint acceleration under torque ``tau`` and an end-effector wrench.

        .. math:: \ddot q = M^{-1}\,(\tau + J_6^T w - C \dot q - G - \tau_f(\dot q))

        Args:
            q: Joint positions.
            v: Joint velocities.
            tau: Joint torques [N·m].
            wrench: Optional 6D wrench ``[f, m]`` at the end-effector frame
                origin in world axes [N, N·m].
        """
        robot = self._robot
        q_, v_ = robot.check_q(q), robot.check_v(v)
        tau_ = as_vector(tau, robot.nv, "tau")
        if wrench is not None:
            J6 = pin.computeFrameJacobian(self._model, self._data, q_, self._fid, _LWA)
            tau_ = tau_ + J6.reshape(self._shape_J6).T @ as_vector(wrench, 6, "wrench")
        if self._friction is not None:
            tau_ = tau_ - self._friction.torque(v_)
        return np.array(pin.aba(self._model, self._data, q_, v_, tau_))
