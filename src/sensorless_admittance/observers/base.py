"""The interface shared by every observer, and the estimate it returns."""

from __future__ import annotations

import warnings
import weakref
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .._discrete import foh_zoh
from .._validation import as_vector, positive_real, readonly
from ..dynamics import RobotDynamics, RobotState
from ..exceptions import (
    InvalidArgumentError,
    ModelMismatchError,
    NotResetError,
    OwnershipError,
    ParameterWarning,
)
from ..robot import RobotModel


class ObserverEstimate(NamedTuple):
    """What an observer knows after one update (immutable; arrays read-only).

    Attributes:
        velocity: Joint velocity estimate ``x̂2`` (n,) [rad/s].
        disturbance: Acceleration disturbance ``d̂ ≈ M⁻¹ Jᵀ F_c`` (n,) [rad/s²].
        torque: External joint torque ``τ̂_ext = M d̂`` (n,) [N·m].
        wrench: Task wrench ``F̂ = (Jᵀ)⁺ τ̂_ext`` for the selected axes, world
            axes at the end effector, ordered as ``robot.axes`` (m,) [N, N·m].
        state: The robot state at the measured ``q`` and ``x̂2``, which the
            controller reuses, so that a control step runs the rigid-body
            algorithms once.
    """

    velocity: np.ndarray
    disturbance: np.ndarray
    torque: np.ndarray
    wrench: np.ndarray
    state: RobotState

    def wrench_error(self, wrench_true: ArrayLike) -> float:
        """Euclidean norm of ``F̂ − F_true`` [N, N·m mixed]."""
        return float(np.linalg.norm(self.wrench - np.asarray(wrench_true, dtype=float)))

    def velocity_error(self, velocity_true: ArrayLike) -> float:
        """Euclidean norm of ``x̂2 − q̇`` [rad/s]."""
        return float(np.linalg.norm(self.velocity - np.asarray(velocity_true, dtype=float)))


class Observer(ABC):
    """Estimates joint velocity and external force from joint positions only.

    Use: ``reset(q0)`` once, then ``update(q, tau, dt)`` every control period
    with the measured joint positions and the torque applied over the period
    that just ended. No observer reads a velocity measurement.

    All observers share the model term ``a = M⁻¹(q) (u − C(q, x̂2) x̂2 − G(q))``
    (``g(x1) u + f(x1, x̂2)`` in the paper's notation). It is evaluated once per
    period at the start of the period, at the state of the previous estimate,
    and held over the period. A controller that computed ``u`` from that state
    knows ``a`` already and passes it to :meth:`advance`.

    Each observer owns its :class:`~sensorless_admittance.dynamics.RobotDynamics`
    (its own Pinocchio data): observers on one robot model are independent.

    Args:
        robot: The robot model.
    """

    def __init__(self, robot: RobotModel):
        if not isinstance(robot, RobotModel):
            raise InvalidArgumentError("robot", "a RobotModel", robot)
        self._robot = robot
        self._dynamics = RobotDynamics(robot)
        self._n = robot.nv
        self._estimate: ObserverEstimate | None = None
        self._dt: float | None = None
        self._owner: weakref.ReferenceType[object] | None = None

    @property
    def robot(self) -> RobotModel:
        """The robot model the observer uses."""
        return self._robot

    @property
    def estimate(self) -> ObserverEstimate:
        """The latest estimate.

        Raises:
            NotResetError: Before :meth:`reset`.
        """
        if self._estimate is None:
            raise NotResetError("observer")
        return self._estimate

    @property
    def state(self) -> RobotState:
        """Robot state at the last measured ``q`` and the velocity estimate."""
        return self.estimate.state

    def reset(self, q0: ArrayLike, v0: ArrayLike | None = None) -> ObserverEstimate:
        """Start from a measured configuration, velocity ``v0`` (default 0), no disturbance."""
        q = self._robot.check_q(q0, "q0")
        v = np.zeros(self._n) if v0 is None else self._robot.check_v(v0, "v0")
        self._reset(q, v)
        self._estimate = self._make_estimate(self._dynamics.compute(q, v), np.zeros(self._n))
        return self._estimate

    def update(self, q: ArrayLike, tau: ArrayLike, dt: float) -> ObserverEstimate:
        """Advance one period with the new measurement ``q`` and applied ``tau``.

        Args:
            q: Measured joint positions at the end of the period [rad].
            tau: Joint torque applied over the period [N·m].
            dt: Period length [s].

        Raises:
            NotResetError: Before :meth:`reset`.
        """
        tau_ = as_vector(tau, self._n, "tau")
        accel = self.estimate.state.acceleration(tau_)
        return self.advance(self._robot.check_q(q), tau_, accel, dt)

    def advance(
        self, q: np.ndarray, tau: np.ndarray, accel: np.ndarray, dt: float
    ) -> ObserverEstimate:
        """:meth:`update` for a caller that has checked its inputs and knows ``a``.

        Args:
            q: Measured joint positions, a float vector of length ``nq``
                (not checked, not copied: the estimate's state keeps it).
            tau: Torque applied over the period (n,) [N·m].
            accel: ``M⁻¹(tau − C x̂2 − G)`` at the previous estimate's state
                (n,) [rad/s²], e.g. ``estimate.state.acceleration(tau)``.
            dt: Period length [s].
        """
        if self._estimate is None:
            raise NotResetError("observer")
        if dt != self._dt:
            self.set_period(dt)
        self._estimate = self._update(q, tau, accel)
        return self._estimate

    def set_period(self, dt: float) -> None:
        """Prepare the discretisation for period ``dt`` [s] (done on demand by updates).

        Raises:
            ParameterError: ``dt`` is not positive, or the observer cannot run at it.

        Warns:
            ParameterWarning: ``bandwidth · dt`` exceeds 0.3, beyond the range the
                library's accuracy tests cover.
        """
        dt = positive_real(dt, "dt")
        self._set_period(dt)
        self._dt = dt
        product = self.bandwidth * dt
        if product > 0.3:
            warnings.warn(
                f"{type(self).__name__}: bandwidth x dt = {product:.2f} exceeds 0.3, the range "
                "the accuracy tests cover (0.05-0.3); lower the bandwidth or the period",
                ParameterWarning,
                stacklevel=2,
            )

    @property
    @abstractmethod
    def bandwidth(self) -> float:
        """The observer's bandwidth [rad/s] (``ω``, or ``K`` for the momentum observer)."""

    def claim(self, owner: object) -> None:
        """Record ``owner`` (a controller) as the only one that drives this observer.

        Raises:
            OwnershipError: Another live owner has claimed it.
        """
        current = self._owner() if self._owner is not None else None
        if current is not None and current is not owner:
            raise OwnershipError(
                "this observer already belongs to another controller: build one observer "
                "per controller (an observer carries the state of one arm)"
            )
        self._owner = weakref.ref(owner)

    # -------------------------------------------------------- for subclasses
    def rebase(self, robot: RobotModel, tau: ArrayLike) -> ObserverEstimate:
        """Switch to another model of the same arm without a jump in what it predicts.

        A payload now in the model, or friction identified: the model term
        changes, and the disturbance estimate takes what the model now explains,
        so that the joint acceleration predicted under ``tau`` (the torque being
        applied) stays the same: ``d̂' = d̂ + M⁻¹(τ − n) − M'⁻¹(τ − n')``. The
        velocity estimate is kept.

        Args:
            robot: The new model (same joints, same task).
            tau: The torque applied over the present period [N·m].

        Raises:
            NotResetError: Before :meth:`reset`.
            ModelMismatchError: ``robot`` has other joints or another task.
        """
        est = self.estimate
        if not isinstance(robot, RobotModel):
            raise InvalidArgumentError("robot", "a RobotModel", robot)
        old = self._robot
        if robot.nq != old.nq or robot.nv != old.nv or robot.task != old.task:
            raise ModelMismatchError(
                "rebase needs a model of the same arm: same joints and task axes"
            )
        tau_ = as_vector(tau, self._n, "tau")
        st = est.state
        total = est.disturbance + st.acceleration(tau_)  # what the old model predicts
        dynamics = RobotDynamics(robot)
        new = dynamics.compute(np.array(st.q), np.array(st.v))
        disturbance = total - new.acceleration(tau_)
        self._robot, self._dynamics = robot, dynamics
        self._estimate = self._rebased(new, disturbance - est.disturbance, disturbance)
        return self._estimate

    def _rebased(
        self, state: RobotState, shift: np.ndarray, disturbance: np.ndarray
    ) -> ObserverEstimate:
        """Move the internal disturbance state by ``shift`` [rad/s²]; the new estimate."""
        raise NotImplementedError(f"{type(self).__name__} cannot change its model on line")

    def _make_estimate(
        self, state: RobotState, disturbance: np.ndarray, torque: np.ndarray | None = None
    ) -> ObserverEstimate:
        """The estimate at ``state`` from ``d̂`` (and ``τ̂_ext = M d̂`` unless given)."""
        if torque is None:
            torque = state.M @ disturbance
        est = np.concatenate((torque, state.J_pinv.T @ torque))
        est.setflags(write=False)
        n = self._n
        if disturbance.flags.writeable:
            disturbance = readonly(disturbance)
        return ObserverEstimate(state.v, disturbance, est[:n], est[n:], state)

    @abstractmethod
    def _reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        """Initialise the internal state."""

    @abstractmethod
    def _set_period(self, dt: float) -> None:
        """Prepare the discretisation for period ``dt``."""

    @abstractmethod
    def _update(self, q: np.ndarray, tau: np.ndarray, accel: np.ndarray) -> ObserverEstimate:
        """Advance one period; return the new estimate (see :meth:`_make_estimate`)."""


class LinearObserver(Observer):
    """An observer whose correction is linear in ``x1 − x̂1``, identical per joint.

    Per joint, internal state ``y`` (order k) follows

        ẏ = L y + b_x x1(t) + b_a a,       [x̂2, d̂] = H [y; x1]

    It is discretised exactly with the measured ``x1`` interpolated linearly
    between samples (first-order hold) and ``a`` held (zero-order hold), so it
    is stable for every ``ω·dt`` (the eigenvalues of L are all ``−ω``) and its
    accuracy does not depend on Euler-type truncation.

    Args:
        robot: The robot model.
        omega: Observer bandwidth ω [rad/s].
    """

    def __init__(self, robot: RobotModel, omega: float):
        super().__init__(robot)
        self._omega = positive_real(omega, "omega")
        lin, b_x, b_a, h_out = self._continuous(self._omega)
        self._lin, self._bx, self._ba, self._h = lin, b_x, b_a, h_out
        self._k = lin.shape[0]
        self._buf = np.zeros((self._k + 3, self._n))  # [y; x_prev; x_new; a]
        self._gain = np.zeros((self._k, self._k + 3))
        self._out = np.zeros((2, self._k + 3))

    @property
    def omega(self) -> float:
        """Observer bandwidth ω [rad/s]."""
        return self._omega

    @property
    def bandwidth(self) -> float:
        """``ω`` [rad/s]."""
        return self._omega

    @staticmethod
    @abstractmethod
    def _continuous(omega: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return ``L (k x k), b_x (k), b_a (k), H (2 x (k+1))``."""

    @abstractmethod
    def _initial_state(self, q0: np.ndarray, v0: np.ndarray) -> np.ndarray:
        """Internal state (k x n) that reproduces ``x̂2 = v0`` and ``d̂ = 0`` at ``q0``."""

    def _reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        self._buf[:] = 0.0
        self._buf[: self._k] = self._initial_state(q0, v0)
        self._buf[self._k] = q0
        self._buf[self._k + 1] = q0

    def _set_period(self, dt: float) -> None:
        k = self._k
        phi, g_prev, g_next, g_a = foh_zoh(self._lin, self._bx, self._ba, dt)
        self._gain[:, :k] = phi
        self._gain[:, k] = g_prev
        self._gain[:, k + 1] = g_next
        self._gain[:, k + 2] = g_a
        self._out[:, :k] = self._h[:, :k]
        self._out[:, k + 1] = self._h[:, k]

    def _rebased(
        self, state: RobotState, shift: np.ndarray, disturbance: np.ndarray
    ) -> ObserverEstimate:
        # the state change that moves d̂ by the shift and leaves x̂2 alone (least norm):
        # for the paper's observer (k = 2) it is unique, for the ESO it is the x̂3 state
        c = np.linalg.pinv(self._h[:, : self._k]) @ np.array([0.0, 1.0])
        self._buf[: self._k] += np.outer(c, shift)
        return self._make_estimate(state, disturbance)

    def _update(self, q: np.ndarray, tau: np.ndarray, accel: np.ndarray) -> ObserverEstimate:
        buf, k = self._buf, self._k
        buf[k + 1] = q
        buf[k + 2] = accel
        buf[:k] = self._gain @ buf
        out = self._out @ buf
        out.setflags(write=False)  # its rows, x̂2 and d̂, become read-only views
        buf[k] = q
        return self._make_estimate(self._dynamics.compute(q, out[0]), out[1])
