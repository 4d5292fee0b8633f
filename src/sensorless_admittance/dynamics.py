"""The rigid-body quantities of one control step, computed once into a record.

:class:`RobotDynamics` owns one ``pin.Data`` for one
:class:`~sensorless_admittance.RobotModel`; whoever computes dynamics in a
loop (an observer, a plant) owns one, so parts sharing a model never share
scratch memory. :meth:`RobotDynamics.compute` runs one ``computeAllTerms``
pass and returns an immutable :class:`RobotState`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import eigenpy
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ._jit import kernel, layout, take, take2
from ._linalg import chol_solve, cholesky, copy2, lowest_eigenvalue, matmul3
from ._validation import as_vector
from .friction import FrictionParams, add_friction
from .robot import RobotModel
from .task import TaskParams

__all__ = ["RobotDynamics", "RobotState"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_WORLD = pin.Convention.WORLD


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
        self._zero = np.zeros(robot.nv)
        self._joint = robot.model.frames[robot.ee_frame_id].parentJoint
        self._records = records(robot)

    @property
    def robot(self) -> RobotModel:
        """The robot model."""
        return self._robot

    def compute(self, q: np.ndarray, v: np.ndarray) -> RobotState:
        """All the quantities of a control step at ``(q, v)``.

        Pinocchio's ``rnea`` (``C v + G``, the kinematics with zero joint
        acceleration) and ``crba`` (``M``, the joint Jacobians), then the
        step's own kernel (:func:`dynamics_update`): the frame's pose, its
        task Jacobian, ``J̇ v``, ``σ_min(J)`` and the damped pseudo-inverse.
        Inputs are not checked: float vectors of length ``nq`` and ``nv``, as
        :meth:`RobotModel.check_q` returns them, which the state keeps (not
        copied) and marks read-only, like all its arrays.
        """
        dp, fp, task, ds, dw = self._records
        pin.rnea(self._model, self._data, q, v, self._zero)
        pin.crba(self._model, self._data, q, _WORLD)
        ds.q[:], ds.v[:] = q, v
        dynamics_update(dp, fp, task, ds, dw, pinocchio_views(self._data, self._joint))
        nle = ds.nle.copy()
        if self._friction is not None and fp.form[0] == 0:  # a friction the kernel cannot
            nle += self._friction.torque(v)  # evaluate (a plant's): here, in Python
        state = RobotState(
            q,
            v,
            ds.M.copy(),
            nle,
            ds.J.copy(),
            ds.J_pinv.copy(),
            ds.jdot_v.copy(),
            ds.pos.copy(),
            ds.rot.copy(),
            float(ds.sigma[0]),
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


# ------------------------------------------------------------ the step's kernel
class DynamicsParams(NamedTuple):
    """What the model fixes for the step's dynamics.

    Attributes:
        R_f: The frame's rotation in its parent joint (3 x 3).
        p_f: The frame's position in its parent joint (3,) [m].
        grav: Gravity, world (3,) [m/s²].
        chain: 1 for the joints that carry the frame, 0 for the others (n,).
        lam: ``[λ0, λ0², λ_max, λ_max²]``: the pseudo-inverse's damping (4,).
        sigma_thr: ``[σ_t, σ_t²]``: the singularity threshold (2,).
        wrench_weight: Per task axis (m,), ``w_a ≥ 1``: below ``σ_t`` the force
            estimate's damping is ``λ0² + w_a (1 − σ²/σ_t²) λ_max²`` on each axis,
            more where the admittance moves most for a given force (``F_pinv``);
            all 1 for a model on its own (then ``F_pinv = J_pinv``).
    """

    R_f: np.ndarray
    p_f: np.ndarray
    grav: np.ndarray
    chain: np.ndarray
    lam: np.ndarray
    sigma_thr: np.ndarray
    wrench_weight: np.ndarray


class DynamicsState(NamedTuple):
    """The robot state at ``(q, x̂2)`` (:class:`RobotState`'s arrays), and a warm start.

    Attributes:
        F_pinv: The force estimate's pseudo-inverse, ``F̂ = F_pinvᵀ τ̂_ext`` (n x m):
            ``J_pinv`` but below ``σ_t``, where the damping's singular part is
            weighted per axis (``DynamicsParams.wrench_weight``).
        lowest: ``J Jᵀ``'s lowest eigenvector at the last step (m,).
    """

    q: np.ndarray
    v: np.ndarray
    M: np.ndarray
    nle: np.ndarray
    J: np.ndarray
    J_pinv: np.ndarray
    F_pinv: np.ndarray
    jdot_v: np.ndarray
    pos: np.ndarray
    rot: np.ndarray
    sigma: np.ndarray
    lowest: np.ndarray


class DynamicsWork(NamedTuple):
    """Scratch of the dynamics kernel."""

    J6: np.ndarray
    gram: np.ndarray
    chol_m: np.ndarray
    chol_n: np.ndarray
    tm: np.ndarray
    eigvec: np.ndarray
    eig_s: np.ndarray
    eig_y: np.ndarray
    R_i: np.ndarray
    a6: np.ndarray


class PinocchioViews(NamedTuple):
    """What the kernels read of a ``pin.Data`` after ``rnea`` and ``crba`` (column-major).

    ``Mt``, ``Jt``, ``Rt`` and ``Ct`` are the transposes of ``M``, the world
    Jacobians, the frame's parent joint's rotation and ``C``, read row-major;
    ``nle`` is ``rnea``'s ``C v + G``, ``t_i`` the joint's position, ``v_i``
    and ``a_i`` its (local) velocity and bias acceleration with gravity, ``g``
    the generalized gravity (``Ct`` and ``g``: the momentum observer's).
    """

    Mt: np.ndarray
    nle: np.ndarray
    Jt: np.ndarray
    Rt: np.ndarray
    t_i: np.ndarray
    v_i: np.ndarray
    a_i: np.ndarray
    Ct: np.ndarray
    g: np.ndarray


def pinocchio_views(data: pin.Data, joint: int) -> PinocchioViews:
    """Views of the data's own memory (valid for the data's life), as :class:`PinocchioViews`."""
    views = (
        data.M, data.tau, data.J, data.oMi[joint].rotation, data.oMi[joint].translation,
        data.v[joint].vector, data.a_gf[joint].vector, data.C, data.g,
    )  # fmt: skip
    n = data.M.shape[0] if data.M.ndim else 1
    shapes = ((n, n), (n,), (6, n), (3, 3), (3,), (6,), (6,), (n, n), (n,))
    out = []
    for view, shape in zip(views, shapes, strict=True):
        if not (view.flags.f_contiguous and not view.flags.owndata):  # pragma: no cover
            raise RuntimeError("Pinocchio's data is not laid out as the kernels read it")
        # (eigenpy hands a one-column matrix over as a vector: the shape, column-major)
        shaped = view.reshape(shape, order="F")
        if not np.shares_memory(shaped, view):  # pragma: no cover
            raise RuntimeError("Pinocchio's data is not laid out as the kernels read it")
        out.append(shaped.T)
    return PinocchioViews(*out)


def pinocchio_addresses(data: pin.Data, joint: int) -> tuple[list[int], list[np.ndarray]]:
    """The addresses of :func:`pinocchio_views` and the views that keep them valid."""
    views = list(pinocchio_views(data, joint))
    return [int(view.ctypes.data) for view in views], views


def params(robot: RobotModel) -> tuple[DynamicsParams, FrictionParams]:
    """The records a model fixes."""
    model = robot.model
    frame = model.frames[robot.ee_frame_id]
    n = robot.nv
    chain = np.zeros(n)
    supports = set(model.supports[frame.parentJoint])
    for j in range(1, model.njoints):
        if j in supports:
            idx = model.joints[j].idx_v
            chain[idx : idx + model.joints[j].nv] = 1.0
    lam0, lam_max, thr = robot.pinv_damping, robot.max_pinv_damping, robot.singularity_threshold
    dp = DynamicsParams(
        np.array(frame.placement.rotation),
        np.array(frame.placement.translation),
        np.array(model.gravity.linear),
        chain,
        np.array([lam0, lam0**2, lam_max, lam_max**2]),
        np.array([thr, thr**2]),
        np.ones(robot.task_dim),
    )
    friction = robot.friction.params() if robot.friction is not None else None
    fp = FrictionParams(np.zeros(1, np.int64), np.zeros((4, n))) if friction is None else friction
    return dp, fp


def records(
    robot: RobotModel,
) -> tuple[DynamicsParams, FrictionParams, TaskParams, DynamicsState, DynamicsWork]:
    """Records of their own for ``robot`` (a buffer of their own)."""
    n, m = robot.nv, robot.task_dim
    B = np.zeros(dynamics_views(np.empty(1 << 18), 0, n, robot.nq, m)[2])
    ds, dw, _ = dynamics_views(B, 0, n, robot.nq, m)
    ds.lowest[0] = 1.0
    dp, fp = params(robot)
    task, _ = robot.task.records()
    return dp, fp, task, ds, dw


@layout
def dynamics_views(
    B: np.ndarray, ob: int, n: int, nq: int, m: int
) -> tuple[DynamicsState, DynamicsWork, int]:
    """The state and scratch records in a float buffer."""
    q, ob = take(B, ob, nq)
    v, ob = take(B, ob, n)
    M, ob = take2(B, ob, n, n)
    nle, ob = take(B, ob, n)
    J, ob = take2(B, ob, m, n)
    J_pinv, ob = take2(B, ob, n, m)
    F_pinv, ob = take2(B, ob, n, m)
    jdot_v, ob = take(B, ob, m)
    pos, ob = take(B, ob, 3)
    rot, ob = take2(B, ob, 3, 3)
    sigma, ob = take(B, ob, 1)
    lowest, ob = take(B, ob, m)
    J6, ob = take2(B, ob, 6, n)
    gram, ob = take2(B, ob, m, m)
    chol_m, ob = take2(B, ob, m, m)
    chol_n, ob = take2(B, ob, n, n)
    tm, ob = take(B, ob, m)
    eigvec, ob = take2(B, ob, m, m)
    eig_s, ob = take2(B, ob, m, m)
    eig_y, ob = take(B, ob, m)
    R_i, ob = take2(B, ob, 3, 3)
    a6, ob = take(B, ob, 6)
    ds = DynamicsState(q, v, M, nle, J, J_pinv, F_pinv, jdot_v, pos, rot, sigma, lowest)
    dw = DynamicsWork(J6, gram, chol_m, chol_n, tm, eigvec, eig_s, eig_y, R_i, a6)
    return ds, dw, ob


@layout
def dynamics_param_views(B: np.ndarray, ob: int, n: int, m: int) -> tuple[DynamicsParams, int]:
    """The settings record in a float buffer."""
    R_f, ob = take2(B, ob, 3, 3)
    p_f, ob = take(B, ob, 3)
    grav, ob = take(B, ob, 3)
    chain, ob = take(B, ob, n)
    lam, ob = take(B, ob, 4)
    sigma_thr, ob = take(B, ob, 2)
    wrench_weight, ob = take(B, ob, m)
    return DynamicsParams(R_f, p_f, grav, chain, lam, sigma_thr, wrench_weight), ob


@kernel
def dynamics_update(
    dp: DynamicsParams,
    fp: FrictionParams,
    task: TaskParams,
    ds: DynamicsState,
    dw: DynamicsWork,
    pv: PinocchioViews,
) -> None:
    """The robot state at ``(ds.q, ds.v)`` from ``rnea(q, v, 0)`` and ``crba(q, WORLD)``.

    ``M`` and ``C v + G + τ_f(v)``; the frame's pose, its world-aligned task
    Jacobian ``J`` and ``J̇ v`` (its classical acceleration at zero joint
    acceleration), from the parent joint's placement, velocity and bias
    acceleration (``a_gf`` less gravity); ``σ_min(J)`` and the damped
    pseudo-inverse ``J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹``, ``λ² = λ0² + (1 − σ²/σ_t²) λ_max²``
    below the threshold ``σ_t``; and the force estimate's, ``Jᵀ (J Jᵀ + λ0² I +
    (1 − σ²/σ_t²) λ_max² W)⁻¹`` with ``W = diag(wrench_weight)`` (``J⁺`` above ``σ_t``).
    """
    n, m = ds.v.size, ds.J.shape[0]
    M, Mt = ds.M, pv.Mt
    for i in range(n):  # crba fills the upper triangle
        for j in range(i, n):
            M[i, j] = Mt[j, i]
            M[j, i] = Mt[j, i]
        ds.nle[i] = pv.nle[i]
    if fp.form[0]:
        add_friction(fp, ds.v, ds.nle)
    # the frame: oMf = oMi · iMf
    R_f, p_f = dp.R_f, dp.p_f
    R_i, Rt = dw.R_i, pv.Rt
    for i in range(3):
        for j in range(3):
            R_i[i, j] = Rt[j, i]
    matmul3(R_i, R_f, ds.rot)
    t_i = pv.t_i
    for i in range(3):
        ds.pos[i] = R_i[i, 0] * p_f[0] + R_i[i, 1] * p_f[1] + R_i[i, 2] * p_f[2] + t_i[i]
    # world Jacobian to LOCAL_WORLD_ALIGNED at the frame: linear rows − [p]× angular rows
    px, py, pz = ds.pos[0], ds.pos[1], ds.pos[2]
    J6, Jt = dw.J6, pv.Jt
    for j in range(n):
        if dp.chain[j] == 0.0:  # not a joint of the frame's chain
            for r in range(6):
                J6[r, j] = 0.0
            continue
        wx, wy, wz = Jt[j, 3], Jt[j, 4], Jt[j, 5]
        J6[0, j] = Jt[j, 0] - (py * wz - pz * wy)
        J6[1, j] = Jt[j, 1] - (pz * wx - px * wz)
        J6[2, j] = Jt[j, 2] - (px * wy - py * wx)
        J6[3, j], J6[4, j], J6[5, j] = wx, wy, wz
    # J̇ v: the frame point's classical acceleration, from the joint's (local) motion
    g, v_i, a_i = dp.grav, pv.v_i, pv.a_i
    vl0, vl1, vl2, om0, om1, om2 = v_i[0], v_i[1], v_i[2], v_i[3], v_i[4], v_i[5]
    al0 = a_i[0] + R_i[0, 0] * g[0] + R_i[1, 0] * g[1] + R_i[2, 0] * g[2]
    al1 = a_i[1] + R_i[0, 1] * g[0] + R_i[1, 1] * g[1] + R_i[2, 1] * g[2]
    al2 = a_i[2] + R_i[0, 2] * g[0] + R_i[1, 2] * g[1] + R_i[2, 2] * g[2]
    aa0, aa1, aa2 = a_i[3], a_i[4], a_i[5]
    f0, f1, f2 = p_f[0], p_f[1], p_f[2]
    vp0 = vl0 + (om1 * f2 - om2 * f1)
    vp1 = vl1 + (om2 * f0 - om0 * f2)
    vp2 = vl2 + (om0 * f1 - om1 * f0)
    ap0 = al0 + (aa1 * f2 - aa2 * f1) + (om1 * vp2 - om2 * vp1)
    ap1 = al1 + (aa2 * f0 - aa0 * f2) + (om2 * vp0 - om0 * vp2)
    ap2 = al2 + (aa0 * f1 - aa1 * f0) + (om0 * vp1 - om1 * vp0)
    a6 = dw.a6
    for i in range(3):
        a6[i] = R_i[i, 0] * ap0 + R_i[i, 1] * ap1 + R_i[i, 2] * ap2
        a6[3 + i] = R_i[i, 0] * aa0 + R_i[i, 1] * aa1 + R_i[i, 2] * aa2
    J = ds.J
    for a in range(m):
        row = task.rows[a]
        ds.jdot_v[a] = a6[row]
        for j in range(n):
            J[a, j] = J6[row, j]
    # σ_min and the damped pseudo-inverse Jᵀ (J Jᵀ + λ² I)⁻¹
    gram = dw.gram
    for a in range(m):
        for b in range(a, m):
            s = 0.0
            for j in range(n):
                s += J[a, j] * J[b, j]
            gram[a, b] = s
            gram[b, a] = s
    sigma2 = max(
        lowest_eigenvalue(gram, ds.lowest, dw.eigvec, dw.eig_s, dw.chol_m, dw.eig_y, m), 0.0
    )
    lam2 = dp.lam[1]
    if sigma2 < dp.sigma_thr[1]:
        lam2 += (1.0 - sigma2 / dp.sigma_thr[1]) * dp.lam[3]
    for a in range(m):
        gram[a, a] += lam2
    cholesky(gram, dw.chol_m, m)
    pinv_rows(J, dw.chol_m, dw.tm, ds.J_pinv)
    for a in range(m):  # gram back to J Jᵀ (it is scratch, but keep it meaningful)
        gram[a, a] -= lam2
    ds.sigma[0] = math.sqrt(sigma2)
    force_pinv(dp, ds, dw)


@kernel
def force_pinv(dp: DynamicsParams, ds: DynamicsState, dw: DynamicsWork) -> None:
    """``ds.F_pinv`` from ``J``, ``σ`` and ``J Jᵀ`` (``dw.gram``) as the update leaves them.

    ``J_pinv`` itself where the weights cannot act (``σ ≥ σ_t``, all weights 1).
    """
    m = ds.J.shape[0]
    sigma2 = ds.sigma[0] * ds.sigma[0]
    singular = 0.0  # the damping's singular part
    if sigma2 < dp.sigma_thr[1]:
        singular = (1.0 - sigma2 / dp.sigma_thr[1]) * dp.lam[3]
    weighted = False
    if singular > 0.0:
        for a in range(m):
            if dp.wrench_weight[a] != 1.0:
                weighted = True
    if not weighted:
        copy2(ds.J_pinv, ds.F_pinv)
        return
    gram = dw.gram
    for a in range(m):
        gram[a, a] += dp.lam[1] + singular * dp.wrench_weight[a]
    cholesky(gram, dw.chol_m, m)
    for a in range(m):  # gram back to J Jᵀ (the factor holds the weighted one)
        gram[a, a] -= dp.lam[1] + singular * dp.wrench_weight[a]
    pinv_rows(ds.J, dw.chol_m, dw.tm, ds.F_pinv)


@kernel
def pinv_rows(J: np.ndarray, chol: np.ndarray, tm: np.ndarray, out: np.ndarray) -> None:
    """``out ← Jᵀ (L Lᵀ)⁻¹`` (n x m), row by row, ``L`` the Cholesky factor in ``chol``."""
    m, n = J.shape[0], J.shape[1]
    for j in range(n):
        for a in range(m):
            tm[a] = J[a, j]
        chol_solve(chol, tm, m)
        for a in range(m):
            out[j, a] = tm[a]


@kernel
def solve_mass(ds: DynamicsState, dw: DynamicsWork, x: np.ndarray) -> None:
    """``x ← M⁻¹ x``; factors M into ``dw.chol_n``."""
    n = x.size
    cholesky(ds.M, dw.chol_n, n)
    chol_solve(dw.chol_n, x, n)


@kernel
def pinv_damping_at(dp: DynamicsParams, sigma: float) -> float:
    """The pseudo-inverse's damping at ``σ``: ``√(λ0² + (1 − (σ/σ_t)²) λ_max²)`` below σ_t."""
    ratio = min(sigma / dp.sigma_thr[0], 1.0)
    return math.sqrt(dp.lam[0] ** 2 + (1.0 - ratio * ratio) * dp.lam[2] ** 2)


@kernel
def hand_velocity(ds: DynamicsState, out: np.ndarray) -> None:
    """``out ← J v``: the hand's task velocity at the state."""
    n = ds.v.size
    for a in range(out.size):
        acc = 0.0
        for j in range(n):
            acc += ds.J[a, j] * ds.v[j]
        out[a] = acc
