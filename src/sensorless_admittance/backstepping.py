"""The inner position loop: backstepping on the commanded task trajectory."""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ._jit import kernel, layout, take, take2
from ._validation import as_gain_matrix, as_vector, readonly
from .dynamics import DynamicsState, RobotState
from .exceptions import ParameterWarning
from .robot import RobotModel


class InnerParams(NamedTuple):
    """The loop's gains.

    Attributes:
        k1, k2: (m x m) [1/s].
        k_sum, k_prod: Their diagonals' sum and product (m,) (for diagonal gains).
        kn, dn: The posture's stiffness [1/s²] and damping [1/s] per joint (n,).
        flags: ``[diagonal, redundant]`` (2,) (int).
        sigma_thr: The singularity threshold, below which the posture term acts (1,).
    """

    k1: np.ndarray
    k2: np.ndarray
    k_sum: np.ndarray
    k_prod: np.ndarray
    kn: np.ndarray
    dn: np.ndarray
    flags: np.ndarray
    sigma_thr: np.ndarray


class InnerState(NamedTuple):
    """The posture, and the loop's terms of the last step.

    Attributes:
        posture: The joint posture of the null-space term (n,).
        rhs: What the task asks of ``J q̈``, ``α̇1 − J̇ x̂2 − k2 ẑ2`` (m,).
        qdd0: The posture term ``q̈0`` (n,), zero where it is not used.
        qdd: The commanded joint acceleration, the disturbance cancelled (n,).
        tau: The torque ``n + M q̈`` before the limits (n,).
        dx, tm: Scratch (m,).
    """

    posture: np.ndarray
    rhs: np.ndarray
    qdd0: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    dx: np.ndarray
    tm: np.ndarray


@layout
def inner_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, n: int, m: int
) -> tuple[InnerParams, InnerState, int, int]:
    """The loop's records in the step's buffers."""
    k1, ob = take2(B, ob, m, m)
    k2, ob = take2(B, ob, m, m)
    k_sum, ob = take(B, ob, m)
    k_prod, ob = take(B, ob, m)
    kn, ob = take(B, ob, n)
    dn, ob = take(B, ob, n)
    flags, oi = take(ints, oi, 2)
    sigma_thr, ob = take(B, ob, 1)
    posture, ob = take(B, ob, n)
    rhs, ob = take(B, ob, m)
    qdd0, ob = take(B, ob, n)
    qdd, ob = take(B, ob, n)
    tau, ob = take(B, ob, n)
    dx, ob = take(B, ob, m)
    tm, ob = take(B, ob, m)
    ip = InnerParams(k1, k2, k_sum, k_prod, kn, dn, flags, sigma_thr)
    return ip, InnerState(posture, rhs, qdd0, qdd, tau, dx, tm), ob, oi


@kernel
def torque_of(ds: DynamicsState, qdd: np.ndarray, out: np.ndarray) -> None:
    """``out ← n + M q̈`` (the torque that commands ``q̈``)."""
    n = qdd.size
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += ds.M[i, j] * qdd[j]
        out[i] = ds.nle[i] + s


@kernel
def inner(
    ip: InnerParams,
    ist: InnerState,
    ds: DynamicsState,
    dist: np.ndarray,
    z1: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
    hand: np.ndarray,
) -> None:
    """The torque of eq. (14) into ``ist.tau`` (see :class:`BacksteppingLoop`).

    ``z1`` the task error ``x − x_c``, ``vel`` and ``acc`` the commanded task
    velocity and acceleration, ``hand`` the hand's task velocity ``J x̂2``.
    """
    n, m = ds.v.size, z1.size
    dx, rhs = ist.dx, ist.rhs
    for a in range(m):
        dx[a] = hand[a] - vel[a]  # ẑ2 = dx + k1 z1
    if ip.flags[0]:
        # α̇1 − J̇x̂2 − k2 ẑ2 = ẍc − (k1 + k2) dx − k2 k1 z1 − J̇x̂2
        for a in range(m):
            rhs[a] = acc[a] - ip.k_sum[a] * dx[a] - ip.k_prod[a] * z1[a] - ds.jdot_v[a]
    else:
        for a in range(m):  # tm ← dx + k1 z1
            s = 0.0
            for b in range(m):
                s += ip.k1[a, b] * z1[b]
            ist.tm[a] = dx[a] + s
        for a in range(m):
            s1 = 0.0
            s2 = 0.0
            for b in range(m):
                s1 += ip.k1[a, b] * dx[b]
                s2 += ip.k2[a, b] * ist.tm[b]
            rhs[a] = acc[a] - s1 - s2 - ds.jdot_v[a]
    if ip.flags[1] or ds.sigma[0] < ip.sigma_thr[0]:
        # redundant arm, or near a singularity: there the damped J⁺J falls short of I
        # in the directions the task no longer controls, and the posture term damps
        # them (otherwise the arm coasts through the singular pose)
        # J⁺ rhs + (I − J⁺J) q̈0 = J⁺ (rhs − J q̈0) + q̈0: one pseudo-inverse product
        for j in range(n):
            ist.qdd0[j] = -ip.kn[j] * (ds.q[j] - ist.posture[j]) - ip.dn[j] * ds.v[j]
        for a in range(m):
            s = 0.0
            for j in range(n):
                s += ds.J[a, j] * ist.qdd0[j]
            ist.tm[a] = rhs[a] - s
        for j in range(n):
            s = 0.0
            for a in range(m):
                s += ds.J_pinv[j, a] * ist.tm[a]
            ist.qdd[j] = s + ist.qdd0[j] - dist[j]
    else:
        for j in range(n):
            ist.qdd0[j] = 0.0
            s = 0.0
            for a in range(m):
                s += ds.J_pinv[j, a] * rhs[a]
            ist.qdd[j] = s - dist[j]
    torque_of(ds, ist.qdd, ist.tau)


class InnerLoopOutput(NamedTuple):
    """What the inner loop commands for one period.

    Attributes:
        torque: Joint torque ``u`` of eq. (14) (n,) [N·m].
        acceleration: The joint acceleration it commands,
            ``M⁻¹(u − C x̂2 − G)`` (n,) [rad/s²]: the observer's model term
            for the next period, exact as long as ``u`` is applied unchanged.
    """

    torque: np.ndarray
    acceleration: np.ndarray


class BacksteppingLoop:
    r"""Makes the end effector follow the commanded trajectory (paper eq. 14).

    With ``z1 = x − x_c``, ``α1 = ẋ_c − k1 z1``, ``ẑ2 = J x̂2 − α1`` and
    ``α̇1 = ẍ_c − k1 (J x̂2 − ẋ_c)``:

    .. math::

        u = -M\hat d + C(q, \hat x_2)\hat x_2 + G(q)
            + M\big[J^{+}(\dot\alpha_1 - \dot J \hat x_2 - k_2 \hat z_2)
            + (I - J^{+}J)\,\ddot q_0\big]

    where ``J⁺`` is the damped pseudo-inverse of the robot model and
    ``q̈0 = −K_n (q − q_posture) − D_n x̂2`` is a joint-space posture term acting
    only in the null space of the task (redundant arms, ``m < n``; the paper
    does not treat this). Near a singularity (``σ_min(J)`` below the robot's
    ``singularity_threshold``) the term is used for any arm: the damped
    ``I − J⁺J`` is then the direction the task has lost, and the posture term
    keeps the arm from coasting through the singular pose.

    ``−M d̂`` cancels the estimated disturbance, contact
    force included, so all compliance comes from the outer loop.

    Args:
        robot: The robot model.
        k1: Position-error gain [1/s] (scalar, per-axis vector or matrix).
        k2: Velocity-error gain [1/s].
        null_stiffness: Posture stiffness ``K_n`` [1/s²] (scalar or per joint).
        null_damping: Posture damping ``D_n`` [1/s] (scalar or per joint).
    """

    def __init__(
        self,
        robot: RobotModel,
        k1: ArrayLike,
        k2: ArrayLike,
        null_stiffness: ArrayLike = 25.0,
        null_damping: ArrayLike = 10.0,
    ):
        m, n = robot.task_dim, robot.nv
        self._k1 = as_gain_matrix(k1, m, "k1")
        self._k2 = as_gain_matrix(k2, m, "k2")
        self._kn = np.diag(
            as_gain_matrix(null_stiffness, n, "null_stiffness", positive=False)
        ).copy()
        self._dn = np.diag(as_gain_matrix(null_damping, n, "null_damping", positive=False)).copy()
        for name, gain, bound in (("k1", self._k1, 0.5), ("k2", self._k2, 1.0)):
            lowest = float(np.linalg.eigvalsh(0.5 * (gain + gain.T)).min())
            if lowest <= bound:
                warnings.warn(
                    f"{name} has an eigenvalue {lowest:g} <= {bound:g}: Theorem 2's condition "
                    f"({name} > {bound:g}) fails, the tracking error is not guaranteed to shrink",
                    ParameterWarning,
                    stacklevel=3,
                )
        diagonal = not (
            np.any(self._k1 - np.diag(np.diag(self._k1)))
            or np.any(self._k2 - np.diag(np.diag(self._k2)))
        )
        self.params = InnerParams(
            readonly(self._k1),
            readonly(self._k2),
            readonly(np.diag(self._k1) + np.diag(self._k2)),
            readonly(np.diag(self._k1) * np.diag(self._k2)),
            readonly(self._kn),
            readonly(self._dn),
            readonly(np.array([diagonal, m < n], np.int64)),
            readonly(np.array([robot.singularity_threshold])),
        )
        self.state = InnerState(
            robot.neutral(), np.zeros(m), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(m),
            np.zeros(m),
        )  # fmt: skip

    @property
    def k1(self) -> np.ndarray:
        """``k1`` (m x m)."""
        return self._k1.copy()

    @property
    def k2(self) -> np.ndarray:
        """``k2`` (m x m)."""
        return self._k2.copy()

    @property
    def posture(self) -> np.ndarray:
        """Joint posture of the null-space term."""
        return self.state.posture.copy()

    def set_posture(self, q: ArrayLike) -> None:
        """Set the posture the null-space term pulls towards (copied)."""
        self.state.posture[:] = as_vector(q, self.state.posture.size, "posture")

    def torque(
        self,
        state: RobotState,
        disturbance: np.ndarray,
        z1: np.ndarray,
        xc_dot: np.ndarray,
        xc_ddot: np.ndarray,
    ) -> InnerLoopOutput:
        """Joint torque of eq. (14) at ``state`` (computed at ``q`` and ``x̂2``).

        Args:
            state: Robot state at the measured ``q`` and the velocity estimate.
            disturbance: ``d̂`` [rad/s²].
            z1: Task error ``x − x_c`` [m, rad].
            xc_dot: Commanded task velocity ``ẋ_c``.
            xc_ddot: Commanded task acceleration ``ẍ_c``.

        Returns the torque and the joint acceleration it commands.
        """
        ds = DynamicsState(
            state.q, state.v, state.M, state.nle, state.J, state.J_pinv, state.J_pinv,
            state.Jdot_v, state.position, state.rotation, np.array([state.sigma_min]), np.zeros(0),
        )  # fmt: skip
        f = [np.asarray(x, float) for x in (disturbance, z1, xc_dot, xc_ddot)]
        inner(self.params, self.state, ds, f[0], f[1], f[2], f[3], state.J @ state.v)
        return InnerLoopOutput(readonly(self.state.tau.copy()), readonly(self.state.qdd.copy()))
