"""The interface shared by every observer, the estimate it returns, and its kernels.

An observer is two kernels, registered for its parameter record's type:

- ``observer_update(op, os, q, acc, v, dist)``, at the start of a step: the
  measured ``q`` and the acceleration ``acc`` the applied torque commanded
  over the period give the velocity estimate ``v`` (and ``d̂`` into ``dist``
  where the observer has it before the dynamics);
- ``observer_residual(op, os, ds, dw, fp, est, tau, pv)``, once the robot state at
  ``(q, x̂2)`` is known: the external torque ``est.torque`` (and ``est.dist``).

:func:`estimate` then gives the wrench. Its layout function (``views``) cuts
its parameter and state records from the step's buffers. A new observer is one
module with those three functions and its class (see docs/architecture.md).
"""

from __future__ import annotations

import warnings
import weakref
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._jit import dispatch, kernel, layout, take
from .._validation import as_vector, positive_real, readonly
from ..dynamics import (
    DynamicsState,
    DynamicsWork,
    PinocchioViews,
    RobotState,
    dynamics_update,
    pinocchio_views,
    records,
    solve_mass,
)
from ..exceptions import (
    InvalidArgumentError,
    ModelMismatchError,
    NotResetError,
    OwnershipError,
    ParameterError,
    ParameterWarning,
)
from ..friction import FrictionParams, require_model_term
from ..robot import RobotModel

observer_update = dispatch("observer_update")
"""``(op, os, q, acc, v, dist)``: the velocity estimate from the measured ``q``."""

observer_residual = dispatch("observer_residual")
"""``(op, os, ds, dw, fp, est, tau, pv)``: the external torque at the new robot state."""

_WORLD = pin.Convention.WORLD


def joint_samples(q: ArrayLike) -> np.ndarray:
    """``q`` as a new vector of one joint's samples, or a :class:`ParameterError`."""
    try:
        out = np.array(q, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError("q", repr(q)[:40], "a finite vector of samples (k,)") from None
    if out.ndim != 1 or out.size == 0:
        raise ParameterError("q", f"shape {out.shape}", "a finite vector of samples (k,)")
    if not np.all(np.isfinite(out)):
        raise ParameterError("q", "a sample not finite", "a finite vector of samples (k,)")
    return out


class EstimateState(NamedTuple):
    """The force estimate of the last step.

    Attributes:
        dist: ``d̂`` (n,) [rad/s²].
        torque: ``τ̂_ext`` (n,) [N·m].
        wrench: ``F̂ = (Jᵀ)⁺ τ̂_ext`` in task order (m,) [N, N·m].
    """

    dist: np.ndarray
    torque: np.ndarray
    wrench: np.ndarray


@layout
def estimate_views(B: np.ndarray, ob: int, n: int, m: int) -> tuple[EstimateState, int]:
    """The estimate's record in a float buffer."""
    dist, ob = take(B, ob, n)
    torque, ob = take(B, ob, n)
    wrench, ob = take(B, ob, m)
    return EstimateState(dist, torque, wrench), ob


@kernel
def estimate(
    op: Any,
    os: Any,
    ds: DynamicsState,
    dw: DynamicsWork,
    fp: FrictionParams,
    est: EstimateState,
    tau: np.ndarray,
    pv: PinocchioViews,
) -> None:
    """``τ̂_ext`` (the observer's residual) and ``F̂ = J⁺ᵀ τ̂_ext`` at the new state (eq. 12).

    (``ds.F_pinv``: ``J⁺`` but near a singularity in a controller, see
    :class:`~sensorless_admittance.dynamics.DynamicsParams`.)
    """
    observer_residual(op, os, ds, dw, fp, est, tau, pv)
    n, m = ds.v.size, est.wrench.size
    for a in range(m):
        s = 0.0
        for j in range(n):
            s += ds.F_pinv[j, a] * est.torque[j]
        est.wrench[a] = s


@kernel
def torque_of_disturbance(ds: DynamicsState, est: EstimateState) -> None:
    """``τ̂_ext ← M d̂`` (the observers that estimate ``d̂`` first)."""
    n = ds.v.size
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += ds.M[i, j] * est.dist[j]
        est.torque[i] = s


class ObserverEstimate(NamedTuple):
    """What an observer knows after one update (immutable; arrays read-only).

    Attributes:
        velocity: Joint velocity estimate ``x̂2`` (n,) [rad/s].
        disturbance: Acceleration disturbance ``d̂ ≈ M⁻¹ Jᵀ F_c`` (n,) [rad/s²].
        torque: External joint torque ``τ̂_ext = M d̂`` (n,) [N·m].
        wrench: Task wrench ``F̂ = (Jᵀ)⁺ τ̂_ext`` for the selected axes, world
            axes at the end effector, ordered as ``robot.axes`` (m,) [N, N·m]
            (in a controller, near a singularity, ``(Jᵀ)⁺`` is damped by the
            admittance's mobility: ``state.J_pinv`` is the inner loop's).
        state: The robot state at the measured ``q`` and ``x̂2``.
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


def robot_state(ds: DynamicsState) -> RobotState:
    """A read-only copy of the robot state record."""
    state = RobotState(
        readonly(ds.q.copy()),
        readonly(ds.v.copy()),
        readonly(ds.M.copy()),
        readonly(ds.nle.copy()),
        readonly(ds.J.copy()),
        readonly(ds.J_pinv.copy()),
        readonly(ds.jdot_v.copy()),
        readonly(ds.pos.copy()),
        readonly(ds.rot.copy()),
        float(ds.sigma[0]),
    )
    return state


class Observer(ABC):
    """Estimates joint velocity and external force from joint positions only.

    Use: ``reset(q0)`` once, then ``update(q, tau, dt)`` every control period
    with the measured joint positions and the torque applied over the period
    that just ended. No observer reads a velocity measurement.

    All observers share the model term ``a = M⁻¹(q) (u − C(q, x̂2) x̂2 − G(q))``
    (``g(x1) u + f(x1, x̂2)`` in the paper's notation). It is evaluated once per
    period at the start of the period, at the state of the previous estimate,
    and held over the period.

    The observer's state is a record of arrays; a controller that takes the
    observer keeps that record in its own buffers, and the observer then reads
    and changes the controller's (nothing is copied back and forth).

    Args:
        robot: The robot model.
    """

    #: The observer's layout kernel ``(B, I, ob, oi, n, order) -> (op, os, ob, oi)``.
    views: Callable[..., Any]

    def __init__(self, robot: RobotModel):
        if not isinstance(robot, RobotModel):
            raise InvalidArgumentError("robot", "a RobotModel", robot)
        self._robot = robot
        self._n = robot.nv
        self._dt: float | None = None
        self._owner: weakref.ReferenceType[object] | None = None
        self._started = False
        self._own_model()
        size, int_size = self._cut(np.empty(1 << 18), np.empty(1 << 10, np.int64))[3:]
        self._buffers = (np.zeros(size), np.zeros(int_size, np.int64))
        self._op, self._os, self._est, _, _ = self._cut(*self._buffers)

    # --------------------------------------------------------------- records
    def _own_model(self) -> None:
        """Pinocchio data and dynamics records of the observer's own (reset, update)."""
        robot = self._robot
        require_model_term(robot.friction)
        self._data = robot.model.createData()
        self._joint = robot.model.frames[robot.ee_frame_id].parentJoint
        self._pv = pinocchio_views(self._data, self._joint)
        self._dp, self._fp, self._task, self._ds, self._dw = records(robot)

    def _cut(self, B: np.ndarray, ints: np.ndarray) -> tuple[Any, Any, EstimateState, int, int]:
        """The observer's own records in buffers of its own."""
        op, os, ob, oi = self.layout(B, ints, 0, 0)
        est, ob = estimate_views(B, ob, self._n, self._robot.task_dim)
        return op, os, est, ob, oi

    def layout(
        self, B: np.ndarray, ints: np.ndarray, ob: int, oi: int
    ) -> tuple[Any, Any, int, int]:
        """The observer's parameter and state records in the buffers ``B`` and ``ints``."""
        return type(self).views(B, ints, ob, oi, self._n, self.order)

    @property
    def order(self) -> int:
        """Rows of internal state per joint (the layout's size parameter)."""
        return 1

    def attach(self, op: Any, os: Any, est: EstimateState, ds: DynamicsState, dw: Any) -> None:
        """Keep the state in these records (a controller's) from now on, values copied in."""
        for mine, theirs in ((self._op, op), (self._os, os), (self._est, est)):
            for a, b in zip(mine, theirs, strict=True):
                b[...] = a
        for a, b in zip(self._ds, ds, strict=True):
            b[...] = a
        self._op, self._os, self._est, self._ds, self._dw = op, os, est, ds, dw

    @property
    def records(self) -> tuple[Any, Any, EstimateState, DynamicsState]:
        """The parameter, state, estimate and robot-state records the observer steps."""
        return self._op, self._os, self._est, self._ds

    # ----------------------------------------------------------------- public
    @property
    def robot(self) -> RobotModel:
        """The robot model the observer uses."""
        return self._robot

    @property
    def estimate(self) -> ObserverEstimate:
        """The latest estimate (read-only copies).

        Raises:
            NotResetError: Before :meth:`reset`.
        """
        if not self._started:
            raise NotResetError("observer")
        est = self._est
        return ObserverEstimate(
            readonly(self._ds.v.copy()),
            readonly(est.dist.copy()),
            readonly(est.torque.copy()),
            readonly(est.wrench.copy()),
            robot_state(self._ds),
        )

    @property
    def state(self) -> RobotState:
        """Robot state at the last measured ``q`` and the velocity estimate."""
        if not self._started:
            raise NotResetError("observer")
        return robot_state(self._ds)

    def _compute(self, q: np.ndarray, v: np.ndarray) -> None:
        """The robot state at ``(q, v)`` into the state record (Pinocchio on the own data)."""
        model, data = self._robot.model, self._data
        pin.rnea(model, data, q, v, np.zeros(self._n))
        pin.crba(model, data, q, _WORLD)
        ds = self._ds
        ds.q[:], ds.v[:] = q, v
        dynamics_update(self._dp, self._fp, self._task, ds, self._dw, self._pv)

    def reset(self, q0: ArrayLike, v0: ArrayLike | None = None) -> ObserverEstimate:
        """Start from a measured configuration, velocity ``v0`` (default 0), no disturbance."""
        q = self._robot.check_q(q0, "q0")
        v = np.zeros(self._n) if v0 is None else self._robot.check_v(v0, "v0")
        self._ds.lowest[:] = 0.0  # the warm start of σ_min's eigen-solver: a unit vector
        self._ds.lowest[0] = 1.0
        if self.needs_coriolis:  # before rnea: these overwrite the kinematics it leaves
            pin.computeCoriolisMatrix(self._robot.model, self._data, q, v)
            pin.computeGeneralizedGravity(self._robot.model, self._data, q)
        self._compute(q, v)
        for arr in self._est:
            arr[:] = 0.0
        self._reset(q, v)
        self._started = True
        return self.estimate

    def update(self, q: ArrayLike, tau: ArrayLike, dt: float) -> ObserverEstimate:
        """Advance one period with the new measurement ``q`` and applied ``tau``.

        Args:
            q: Measured joint positions at the end of the period [rad].
            tau: Joint torque applied over the period [N·m].
            dt: Period length [s].

        Raises:
            NotResetError: Before :meth:`reset`.
        """
        if not self._started:
            raise NotResetError("observer")
        tau_ = as_vector(tau, self._n, "tau")
        q_ = self._robot.check_q(q)
        if dt != self._dt:
            self.set_period(dt)
        ds, dw = self._ds, self._dw
        acc = tau_ - ds.nle  # the model term at the previous state
        solve_mass(ds, dw, acc)
        v = np.empty(self._n)
        observer_update(self._op, self._os, q_, acc, v, self._est.dist)
        model, data = self._robot.model, self._data
        if self.needs_coriolis:  # before rnea: these overwrite the kinematics it leaves
            pin.computeCoriolisMatrix(model, data, q_, v)
            pin.computeGeneralizedGravity(model, data, q_)
        self._compute(q_, v)
        estimate(self._op, self._os, ds, dw, self._fp, self._est, tau_, self._pv)
        return self.estimate

    #: Whether :func:`observer_residual` reads ``C`` and ``G`` (computed for it each step).
    needs_coriolis = False

    #: Whether ``d̂`` is linear in the samples (its noise is its impulse response's energy).
    linear_in_q = True

    def disturbance_response(self, q: ArrayLike, dt: float) -> np.ndarray:
        """``d̂`` of one joint fed the samples ``q`` from rest, the model's acceleration 0.

        The per-joint filter alone, as :func:`~sensorless_admittance.tune_observer`
        measures it: ``q = ½ d t²`` gives the response to a step ``d`` in the
        disturbance, a unit sample the impulse response its noise is made of. Runs
        on records of its own: the observer's state (a controller's) is untouched.

        Args:
            q: The joint's samples from rest at 0 (k,) [rad], one per period.
            dt: The period [s].

        Returns:
            The estimate after each sample (k,) [rad/s²].
        """
        q_ = joint_samples(q)
        h = positive_real(dt, "dt")
        kept = self._op, self._os, self._dt
        fresh = tuple(np.zeros_like(b) for b in self._buffers)
        op, self._os = self._cut(*fresh)[:2]
        for mine, copy_ in zip(self._op, op, strict=True):  # its parameters, then the period's
            copy_[...] = mine
        self._op = op
        try:
            self._set_period(h)
            zero = np.zeros(self._n)
            self._reset(zero, zero)
            # the update kernels run over the joints of the vectors they are given: one
            qk, acc, v, dist = (np.zeros(1) for _ in range(4))
            out = np.empty(q_.size)
            for k in range(q_.size):
                qk[0] = q_[k]
                observer_update(self._op, self._os, qk, acc, v, dist)
                out[k] = dist[0]
            return out
        finally:
            self._op, self._os, self._dt = kept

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
    def dt(self) -> float | None:
        """The period the parameters are set for [s] (``None`` before the first)."""
        return self._dt

    def note_period(self, dt: float) -> None:
        """Record that the parameter record is now the one for ``dt``.

        For an owner that keeps the records :meth:`set_period` wrote for
        several periods and copies one back (a controller's measured periods).
        """
        self._dt = positive_real(dt, "dt")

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
        require_model_term(robot.friction)  # (before anything changes)
        st = est.state
        total = est.disturbance + st.acceleration(tau_)  # what the old model predicts
        ds, dw = self._ds, self._dw
        self._robot = robot
        self._own_model()
        self._ds, self._dw = ds, dw  # the records stay where they are (a controller's)
        q, v = np.array(st.q), np.array(st.v)
        if self.needs_coriolis:  # before rnea, as in a step
            pin.computeCoriolisMatrix(robot.model, self._data, q, v)
            pin.computeGeneralizedGravity(robot.model, self._data, q)
        self._compute(q, v)
        disturbance = total - robot_state(ds).acceleration(tau_)
        self._rebased(disturbance - est.disturbance, disturbance)
        self._est.dist[:] = disturbance
        torque_of_disturbance(ds, self._est)
        self._est.wrench[:] = ds.F_pinv.T @ self._est.torque
        return self.estimate

    # -------------------------------------------------------- for subclasses
    def _rebased(self, shift: np.ndarray, disturbance: np.ndarray) -> None:
        """Move the internal disturbance state by ``shift`` [rad/s²] (the new model's now)."""
        raise NotImplementedError(f"{type(self).__name__} cannot change its model on line")

    @abstractmethod
    def _reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        """Initialise the internal state record."""

    @abstractmethod
    def _set_period(self, dt: float) -> None:
        """Write the parameter record for period ``dt``."""
