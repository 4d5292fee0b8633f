"""Force-sensorless admittance controller: observer + outer admittance + inner backstepping."""

from __future__ import annotations

import os
import warnings
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ._validation import as_vector, positive_real, readonly
from .admittance import AdmittanceFilter
from .backstepping import BacksteppingLoop, InnerLoopOutput
from .compiled import CompiledStep, unsupported
from .detection import CollisionDetector, CollisionThresholds
from .dynamics import RobotState
from .exceptions import (
    InvalidArgumentError,
    ModelMismatchError,
    NotAtRestError,
    NotResetError,
    ParameterError,
    ParameterWarning,
    ShapeError,
    SingularityWarning,
)
from .limits import JointLimitGuard
from .observers.base import Observer, ObserverEstimate
from .reference import ReferenceLimits, ReferenceShaper, TaskTarget
from .robot import RobotModel
from .stability import ContactStability, ContactStabilizer
from .status import Status
from .supervision import MeasurementSupervisor


class StepRecord(NamedTuple):
    """What a log keeps of one step (:meth:`AdmittanceController.step_record`).

    Read-only arrays, valid until the next step (they may be views of the
    compiled step's buffers: copy what is kept).

    Attributes:
        velocity: Joint velocity estimate ``x̂2`` (n,) [rad/s].
        wrench: Task wrench estimate ``F̂`` (m,) [N, N·m] (untared).
        torque: External joint torque estimate ``τ̂_ext`` (n,) [N·m].
        commanded_position: ``x_c`` position (3,) [m].
        commanded_rotation: ``x_c`` orientation (3 x 3).
        reference_position: ``x_d`` position (3,) [m].
        reference_rotation: ``x_d`` orientation (3 x 3).
        displacement: The admittance's ``e = x_c − x_d`` (m,) [m, rad].
        damping_scale: The factor on the admittance damping in use.
        status: The step's :class:`Status`.
        tau: The torque the step returned (n,) [N·m].
    """

    velocity: np.ndarray
    wrench: np.ndarray
    torque: np.ndarray
    commanded_position: np.ndarray
    commanded_rotation: np.ndarray
    reference_position: np.ndarray
    reference_rotation: np.ndarray
    displacement: np.ndarray
    damping_scale: float
    status: Status
    tau: np.ndarray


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
        torque_limits: ``"urdf"`` (default) for the model's effort limits on
            the joints where the URDF gives a positive one, per-joint limits
            [N·m] (``inf`` for none), or ``None`` to opt out (as in the paper).
            The torque is clipped to ``±limit``.
        torque_rate_limit: Largest torque change per second [N·m/s], scalar
            or per joint; default 1000 (as libfranka enforces); ``None`` to
            opt out. It applies between steps (not to the torque of ``reset``).
        reference_limits: Largest task velocity and acceleration of the
            reference (:class:`ReferenceLimits`); a new reference is reached
            along a path within them, so no reference change asks the inner
            loop for a step. ``None`` follows every reference at once.
        max_jump: Largest believable deviation of a joint-position sample from
            its prediction [rad] (see
            :class:`~sensorless_admittance.supervision.MeasurementSupervisor`;
            default: half the velocity limit over a period). A rejected sample
            is replaced by the prediction.
        max_rejections: Rejected samples in a row that put the controller in
            a fault: it then holds its last torque, stops the admittance
            motion and reports :attr:`Status.FAULT` until :meth:`reset`.
        joint_limit_margin: Distance kept from every joint position limit
            [rad]; joints slow down smoothly before it
            (:class:`~sensorless_admittance.limits.JointLimitGuard`). ``None``
            switches the guard off.
        collision_thresholds: Contact (flag) and collision (reflex) levels on
            the force estimate (:class:`~sensorless_admittance.CollisionThresholds`,
            Franka's by default); ``None`` switches detection off. A collision
            stops the task where the hand is caught (the reference goes there
            and stays, whatever :meth:`set_reference` asks) until
            :meth:`resume`; the hand stays compliant.
        deadband: Per task axis [N, N·m]: what is below it in the force
            estimate does not move the arm (the rest passes, less the band);
            default none.
        contact_stability: Raises the admittance damping while the force
            estimate oscillates in contact, and holds it until the contact
            ends (:class:`~sensorless_admittance.ContactStability`; on by
            default); ``None`` keeps the damping as given.
        compiled: ``True`` steps with the compiled kernels
            (:class:`~sensorless_admittance.compiled.CompiledStep`, numba:
            the same numbers, several times faster), compiled here, never
            inside a step; ``False`` with the numpy step, the readable
            reference; ``None`` (default) compiled where numba is installed
            and the controller's parts have kernels (every observer and
            friction model of the library), numpy otherwise, or as the
            environment variable ``SENSORLESS_ADMITTANCE_STEP`` says
            (``numpy`` or ``compiled``), to compare the two on a program
            unchanged.

    Whatever the limits change, the observer is told the torque actually
    applied, so its estimates stay consistent. :attr:`status` says after each
    step which limit acted.
    """

    _TARE_WINDOW = 0.05  # time constant of the residual's mean that tare() takes [s]
    _REST_SPEED = 0.01  # joint speed below which the arm counts as at rest [rad/s]
    _REFLEX_LEAD = 0.03  # share of the lead the command keeps from the hand in the reflex
    _HANDOVER = 0.5  # time over which a model change reaches the admittance [s]

    def __init__(
        self,
        robot: RobotModel,
        observer: Observer,
        *,
        mass: ArrayLike,
        damping: ArrayLike,
        stiffness: ArrayLike,
        k1: ArrayLike,
        k2: ArrayLike,
        dt: float,
        null_stiffness: ArrayLike = 25.0,
        null_damping: ArrayLike = 10.0,
        torque_limits: ArrayLike | str | None = "urdf",
        torque_rate_limit: ArrayLike | None = 1000.0,
        reference_limits: ReferenceLimits | None = ReferenceLimits(),  # noqa: B008 - frozen
        max_jump: ArrayLike | None = None,
        max_rejections: int = 5,
        joint_limit_margin: float | None = 0.05,
        collision_thresholds: CollisionThresholds | None = CollisionThresholds(),  # noqa: B008
        deadband: ArrayLike | None = None,
        contact_stability: ContactStability | None = ContactStability(),  # noqa: B008 - frozen
        compiled: bool | None = None,
    ):
        if not isinstance(observer, Observer):
            raise InvalidArgumentError("observer", "an Observer", observer)
        if observer.robot is not robot:
            raise ModelMismatchError(
                "observer was built on a different RobotModel: build both on the same one"
            )
        self._robot = robot
        self._base_robot = robot  # the model before any set_payload
        self._task = robot.task
        self._dt = positive_real(dt, "dt")
        observer.claim(self)
        observer.set_period(self._dt)  # refuses a period the observer cannot run at, now
        self._observer = observer
        self._admittance = AdmittanceFilter(mass, damping, stiffness, robot.task_dim)
        self._inner = BacksteppingLoop(robot, k1, k2, null_stiffness, null_damping)
        k_dt = max(float(np.abs(self._inner.k1).max()), float(np.abs(self._inner.k2).max())) * dt
        if k_dt > 0.3:
            warnings.warn(
                f"inner-loop gain x dt = {k_dt:.2f} exceeds 0.3, beyond the range the tests "
                "cover (0.1-0.3): lower k1, k2 or the period",
                ParameterWarning,
                stacklevel=2,
            )
        self._limits = self._torque_limits(robot, torque_limits)
        self._rate_limit = self._rate(robot, torque_rate_limit)
        self._max_change = None if self._rate_limit is None else self._rate_limit * self._dt
        self._status = Status(0)
        if reference_limits is not None and not isinstance(reference_limits, ReferenceLimits):
            raise InvalidArgumentError(
                "reference_limits", "a ReferenceLimits or None", reference_limits
            )
        self._shaper = ReferenceShaper(self._task, reference_limits, self._dt)
        self._supervisor = MeasurementSupervisor(robot, self._dt, max_jump, max_rejections)
        self._joint_guard = (
            None
            if joint_limit_margin is None
            else JointLimitGuard(robot, joint_limit_margin, dt=self._dt)
        )
        self._target: TaskTarget | None = None  # what set_reference asked for
        self._ref: TaskTarget | None = None  # the shaped reference of the last step
        self._cmd: TaskTarget | None = None
        self._applied: InnerLoopOutput | None = None  # torque of the last step, as applied
        self._sigma_anchor = np.inf  # σ_min(J) where its trend last changed
        self._sigma_falling = False  # σ_min(J) has been falling since then
        self._sigma_band = 1e-3 * robot.singularity_threshold
        self._held_back = False  # the reference was held back by the lead last period
        self._tare: np.ndarray | None = None  # joint-space zero of the estimate
        if collision_thresholds is not None and not isinstance(
            collision_thresholds, CollisionThresholds
        ):
            raise InvalidArgumentError(
                "collision_thresholds", "a CollisionThresholds or None", collision_thresholds
            )
        self._detector = (
            None if collision_thresholds is None else CollisionDetector(robot, collision_thresholds)
        )
        self._reflex = False  # the collision reflex holds the task
        self._reflex_target: TaskTarget | None = None  # where the hand was caught
        self._handover = np.zeros(robot.nv)  # estimate change of a set_payload, fading in
        self._handover_left = 0.0
        self._zero_task = readonly(np.zeros(robot.task_dim))
        self._deadband = None
        if deadband is not None:
            band = np.array(np.broadcast_to(np.asarray(deadband, float), (robot.task_dim,)))
            if np.any(~np.isfinite(band)) or np.any(band < 0):
                raise ParameterError("deadband", deadband, "finite and >= 0 per task axis")
            self._deadband = readonly(band)
        if contact_stability is not None and not isinstance(contact_stability, ContactStability):
            raise InvalidArgumentError(
                "contact_stability", "a ContactStability or None", contact_stability
            )
        self._stabilizer = (
            None
            if contact_stability is None
            else ContactStabilizer(contact_stability, self._task, self._dt)
        )
        self._damping_asked = 1.0  # the factor the stabilizer last asked for
        self._torque_mean = np.zeros(robot.nv)  # short-time mean of the residual τ̂_ext
        self._mean_gain = self._dt / (self._TARE_WINDOW + self._dt)
        self._wrench = np.zeros(robot.task_dim)  # what the admittance was given last
        # the compiled step: its buffers hold the state while it steps (see compiled.py)
        self._engine: CompiledStep | None = None
        if compiled is None:
            chosen = os.environ.get("SENSORLESS_ADMITTANCE_STEP", "")
            if chosen not in ("", "numpy", "compiled"):
                raise ParameterError(
                    "SENSORLESS_ADMITTANCE_STEP", chosen, '"numpy", "compiled" or unset'
                )
            compiled = chosen == "compiled" or (chosen == "" and unsupported(self) is None)
        if compiled:
            self._use_compiled_step()

    def _use_compiled_step(self) -> None:
        """Step with a :class:`CompiledStep` of the present settings and model.

        The engine's ``step`` becomes this controller's: ``step`` then costs
        no Python call of its own.
        """
        engine = CompiledStep(self)
        engine.reload = self._load_and_step
        old = self._engine
        if old is not None:  # a loop that kept ``ctrl.step`` is sent on to the new engine's
            old.mark_stale()
            old.reload = self._forward
        self._engine = engine
        self.__dict__["step"] = engine.step  # ahead of the class's step, the numpy one

    def _forward(self, q: ArrayLike) -> np.ndarray:
        """A replaced engine's step: the controller's present one."""
        return self.step(q)

    def _load_and_step(self, q: ArrayLike) -> np.ndarray:
        """The buffers take the Python objects, then the compiled step runs."""
        engine = self._engine
        assert engine is not None
        if self._applied is None or self._target is None:
            raise NotResetError("controller")
        engine.load(self)
        return engine.step(q)

    @staticmethod
    def _torque_limits(robot: RobotModel, limits: ArrayLike | str | None) -> np.ndarray | None:
        if limits is None:
            return None
        if isinstance(limits, str):
            if limits != "urdf":
                raise ParameterError("torque_limits", limits, 'None, "urdf" or per-joint limits')
            effort = robot.effort_limits
            if not np.any(effort > 0):
                return None  # the URDF gives none
            return readonly(np.where(effort > 0, effort, np.inf))
        arr = np.array(np.broadcast_to(np.asarray(limits, float), (robot.nv,)))
        if np.any(np.isnan(arr)) or np.any(arr <= 0):
            raise ParameterError("torque_limits", limits, "positive (inf for no limit)")
        return readonly(arr)

    @staticmethod
    def _rate(robot: RobotModel, rate: ArrayLike | None) -> np.ndarray | None:
        if rate is None:
            return None
        arr = np.array(np.broadcast_to(np.asarray(rate, float), (robot.nv,)))
        if np.any(np.isnan(arr)) or np.any(arr <= 0):
            raise ParameterError("torque_rate_limit", rate, "positive [N·m/s] (inf for none)")
        return readonly(arr)

    # ---------------------------------------------------------------- access
    @property
    def robot(self) -> RobotModel:
        """The robot model."""
        return self._robot

    @property
    def torque_limits(self) -> np.ndarray | None:
        """Per-joint torque limits [N·m] (``inf``: none on that joint), or ``None``."""
        return self._limits

    @property
    def torque_rate_limit(self) -> np.ndarray | None:
        """Per-joint torque rate limits [N·m/s], or ``None``."""
        return self._rate_limit

    @property
    def compiled(self) -> bool:
        """Whether the controller steps with the compiled kernels (see ``compiled``)."""
        return self._engine is not None

    @property
    def compiled_step(self) -> CompiledStep | None:
        """The compiled step, its buffers up to date (``None`` on the numpy step)."""
        engine = self._engine
        if engine is not None and engine.stale and self._applied is not None:
            engine.load(self)
        return engine

    def _python_state(self) -> None:
        """Bring the Python objects up to date with the compiled step's buffers."""
        if self._engine is not None and self._engine.ahead:
            self._engine.store(self)

    def _python_changes(self) -> None:
        """Up to date, and to be changed through the Python objects: the next step reads them."""
        self._python_state()
        if self._engine is not None:
            self._engine.mark_stale()

    @property
    def status(self) -> Status:
        """What the limits did in the last ``reset`` or ``step`` (see :class:`Status`)."""
        if self._engine is not None and self._engine.ahead:
            return self._engine.status
        return self._status

    @property
    def saturated(self) -> bool:
        """Whether the last torque was clipped to the torque limits."""
        return bool(self.status & Status.TORQUE_SATURATED)

    @property
    def observer(self) -> Observer:
        """The observer (up to date; what is changed on it counts from the next step)."""
        self._python_changes()
        return self._observer

    @property
    def admittance(self) -> AdmittanceFilter:
        """The outer admittance filter (up to date, as :attr:`observer`)."""
        self._python_changes()
        return self._admittance

    @property
    def inner_loop(self) -> BacksteppingLoop:
        """The inner backstepping loop (up to date, as :attr:`observer`)."""
        self._python_changes()
        return self._inner

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self._dt

    @property
    def estimate(self) -> ObserverEstimate:
        """Latest observer estimate (``.velocity``, ``.wrench`` in axis order, ``.state``)."""
        self._python_state()
        return self._observer.estimate

    @property
    def reference(self) -> TaskTarget:
        """The reference ``x_d`` used by the last step (the target, shaped)."""
        self._python_state()
        if self._ref is None:
            raise NotResetError("controller")
        return self._ref

    @property
    def target(self) -> TaskTarget:
        """The reference last asked for with :meth:`set_reference`."""
        if self._engine is not None and self._engine.ahead:
            return self._engine.target()  # no whole sync: set_reference reads it every step
        if self._target is None:
            raise NotResetError("controller")
        return self._target

    @property
    def supervisor(self) -> MeasurementSupervisor:
        """The measurement supervisor (bounds, rejections so far)."""
        self._python_changes()
        return self._supervisor

    @property
    def faulted(self) -> bool:
        """Whether the controller is in its fault state (until :meth:`reset`)."""
        return bool(self.status & Status.FAULT)

    @property
    def reference_limits(self) -> ReferenceLimits | None:
        """The limits of the reference shaping (``None``: off)."""
        return self._shaper.limits

    @property
    def commanded(self) -> TaskTarget:
        """The commanded ``x_c`` produced by the last step."""
        self._python_state()
        if self._cmd is None:
            raise NotResetError("controller")
        return self._cmd

    def step_record(self) -> StepRecord:
        """What a log keeps of the last step, without bringing the Python objects up to date.

        A simulator calls it every step: through :attr:`estimate`,
        :attr:`commanded` and :attr:`admittance` a compiled controller would
        copy its whole state out and back every step.

        Raises:
            NotResetError: Before :meth:`reset`.
        """
        engine = self._engine
        if engine is not None and engine.ahead:
            return engine.record()
        est, cmd, ref = self.estimate, self.commanded, self.reference
        adm = self._admittance
        return StepRecord(
            est.velocity, est.wrench, est.torque, cmd.position, cmd.rotation, ref.position,
            ref.rotation, adm.displacement, adm.damping_scale, self._status, self.tau,
        )  # fmt: skip

    @property
    def tau(self) -> np.ndarray:
        """The torque returned by the last step (to be applied over the next period)."""
        if self._engine is not None and self._engine.ahead:
            return self._engine.tau
        if self._applied is None:
            raise NotResetError("controller")
        return self._applied.torque

    # -------------------------------------------------------------- commands
    def reset(self, q0: ArrayLike, v0: ArrayLike | None = None) -> np.ndarray:
        """Start at ``q0``: hold the current pose; return the first torque.

        The reference becomes the current end-effector pose with zero velocity,
        the posture of the null-space term becomes ``q0``.

        Warns:
            SingularityWarning: The task Jacobian is near-singular at ``q0``.
        """
        self._python_changes()
        est = self._observer.reset(q0, v0)
        st = est.state
        sigma_min = st.smallest_singular_value()
        if sigma_min < self._robot.singularity_threshold:
            warnings.warn(
                f"the task Jacobian is near-singular at the start (smallest singular value "
                f"{sigma_min:.1e} < {self._robot.singularity_threshold:g}): the force estimate "
                "and the task motion are poorly defined there",
                SingularityWarning,
                stacklevel=2,
            )
        zeros = readonly(np.zeros(self._task.dim))
        self._ref = TaskTarget(
            readonly(st.position.copy()), readonly(st.rotation.copy()), zeros, zeros
        )
        self._target = self._ref
        self._shaper.reset(self._ref)
        self._supervisor.reset()
        self._inner.set_posture(st.q)
        self._admittance.reset()
        self._cmd = self._ref
        z1 = self._task.pose_error(st.position, st.rotation, st.position, st.rotation)
        self._status = Status(0)
        self._sigma_anchor, self._sigma_falling = st.sigma_min, False
        self._held_back = False
        self._torque_mean = np.array(est.torque, dtype=float)
        self._wrench = np.zeros(self._task.dim)
        self._reflex = False
        self._handover_left = 0.0
        if self._stabilizer is not None:
            self._stabilizer.reset()
            self._admittance.set_damping_scale(1.0)
        self._damping_asked = 1.0
        out = self._inner.torque(st, est.disturbance, z1, zeros, zeros)
        self._applied = self._apply(out, st, None)
        return self._applied.torque

    def set_payload(
        self,
        mass: float,
        com: ArrayLike = (0.0, 0.0, 0.0),
        inertia: ArrayLike | None = None,
        frame: str | None = None,
    ) -> RobotModel:
        """Tell the controller about a payload now, without a torque bump; return the model.

        The model becomes the one the controller was built on with this
        payload (``mass = 0`` removes it; see :meth:`RobotModel.with_payload`).
        The observer takes the new model with :meth:`Observer.rebase
        <sensorless_admittance.observers.Observer.rebase>`: the disturbance
        estimate gives up what the model now explains, so the torque stays
        continuous and the payload's weight stops reading as a force (a tare
        taken before is corrected by the same amount).

        Raises:
            NotResetError: Before :meth:`reset`.
        """
        self._python_changes()
        applied = self._applied
        if applied is None:
            raise NotResetError("controller")
        base = self._base_robot
        robot = base if mass == 0 else base.with_payload(mass, com, inertia, frame)
        before = self._observer.estimate.torque
        est = self._observer.rebase(robot, applied.torque)
        self._robot = robot
        # the observer's model term for the coming period, on the new model
        self._applied = InnerLoopOutput(applied.torque, est.state.acceleration(applied.torque))
        change = before - est.torque  # what the estimate gave up to the model
        if self._tare is not None:  # the tare held it: it gives it up instead, no change
            self._tare = readonly(self._tare - change)
        else:
            # the admittance sees the change fade in over _HANDOVER seconds: a step in its
            # input would step its acceleration (ΔF / M_d), and the torque with it
            self._handover = change
            self._handover_left = self._HANDOVER
        if self._engine is not None:  # the model's numbers are settings of the kernels
            self._use_compiled_step()
        return robot

    def tare(self) -> np.ndarray:
        """Take the present residual as the zero of the force estimate; return it [N·m].

        The joint-space residual ``τ̂_ext`` (its mean over about the last
        50 ms) becomes the estimate's zero: what the model still lacks at rest
        (an unknown payload, a bias) no longer moves the arm. The inner loop
        still cancels the whole estimate, so the arm holds the payload. The
        zero is a joint torque: away from where it was taken, a payload's
        weight changes in joint space and the tare is no longer exact; tare
        again, or identify the payload (:func:`~sensorless_admittance.identify`).
        It stays through :meth:`reset` until :meth:`untare`.

        Raises:
            NotResetError: Before :meth:`reset`.
            NotAtRestError: The arm is moving (a joint faster than 0.01 rad/s).
        """
        self._python_changes()
        if self._applied is None:
            raise NotResetError("controller")
        speed = float(np.abs(self._observer.estimate.velocity).max())
        if speed > self._REST_SPEED:
            raise NotAtRestError(speed, self._REST_SPEED)
        self._tare = readonly(self._torque_mean.copy())
        return self._tare

    def untare(self) -> None:
        """Forget the zero set by :meth:`tare`."""
        self._python_changes()
        self._tare = None

    @property
    def tare_torque(self) -> np.ndarray | None:
        """The joint-space zero set by :meth:`tare` [N·m], or ``None``."""
        return self._tare

    @property
    def wrench(self) -> np.ndarray:
        """The wrench the admittance was given in the last step: the estimate, tared."""
        self._python_state()
        return readonly(self._wrench.copy())

    def set_reference(
        self,
        position: ArrayLike | pin.SE3 | None = None,
        rotation: ArrayLike | None = None,
        velocity: ArrayLike | None = None,
        acceleration: ArrayLike | None = None,
    ) -> None:
        """Set the reference ``x_d`` (the target the shaped reference moves to).

        A pose part left ``None`` keeps its value; velocity and acceleration
        left ``None`` become zero. The controller reaches the target along a
        path within :attr:`reference_limits`; a smooth path within them is
        followed exactly.

        Args:
            position: World position (3,) [m].
            rotation: Orientation as a 3 x 3 rotation matrix, or a ``pin.SE3``
                given as ``position`` sets both.
            velocity: Task velocity in axis order (m,).
            acceleration: Task acceleration in axis order (m,).
        """
        if self._target is None:
            raise NotResetError("controller")
        if isinstance(position, pin.SE3):
            pose: pin.SE3 = position
            position, rotation = pose.translation, pose.rotation
        if position is None or rotation is None:
            ref = self.target  # what the parts left None keep
        pos = ref.position if position is None else as_vector(position, 3, "position")
        if rotation is None:
            rot = ref.rotation
        else:
            rot = np.array(rotation, dtype=float)
            if rot.shape != (3, 3):
                raise ShapeError("rotation", (3, 3), rot.shape)
            if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
                raise ParameterError("rotation", rotation, "a rotation matrix")
        m = self._task.dim
        vel = np.zeros(m) if velocity is None else as_vector(velocity, m, "velocity")
        acc = np.zeros(m) if acceleration is None else as_vector(acceleration, m, "acceleration")
        self._target = TaskTarget(readonly(pos), readonly(rot), readonly(vel), readonly(acc))
        if self._engine is not None and not self._engine.stale:
            self._engine.set_target(self._target)  # and the buffers, without a whole sync

    def step(self, q: ArrayLike) -> np.ndarray:
        """One control period: measured ``q`` in, joint torque out [N·m]."""
        if self._engine is not None:  # (a compiled controller's own step is the engine's)
            return self._engine.step(q)
        applied, target = self._applied, self._target
        if applied is None or target is None:
            raise NotResetError("controller")
        q_meas = self._robot.check_q(q)
        if self._status & Status.FAULT:  # hold the last safe torque until reset
            return applied.torque
        self._status = Status(0)
        q_used, rejected = self._supervisor.check(
            q_meas, self._observer.estimate, applied.acceleration
        )
        if rejected:
            self._status |= Status.SAMPLE_REJECTED
            if self._supervisor.faulted:
                self._status |= Status.FAULT
                return applied.torque
        est = self._observer.advance(q_used, applied.torque, applied.acceleration, self._dt)
        st = est.state
        wrench = self._admittance_input(est)
        hand = st.J @ st.v  # the hand's task velocity, J x̂2
        if self._stabilizer is not None:
            factor = self._stabilizer.update(wrench, hand)
            if factor != self._damping_asked:
                self._damping_asked = factor
                if self._admittance.set_damping_scale(factor) > 1.0:
                    self._status |= Status.DAMPING_RAISED
            elif self._admittance.damping_scale > 1.0:
                self._status |= Status.DAMPING_RAISED
        threshold = self._robot.singularity_threshold
        near_singular = st.sigma_min < threshold
        # near a singularity the reference slows down and may lead the hand less, as
        # (σ/σ_t)² (joint speeds then fall as σ does: no coasting through the singular
        # pose), and it stops while σ keeps falling; it can always move back out
        scale = max((st.sigma_min / threshold) ** 2, 0.01) if near_singular else 1.0
        # whether σ is falling, with a hysteresis of 0.1 % of the threshold: σ's own ripple
        # must not start and stop the reference every period (each start is a step in the
        # feedforward acceleration, amplified by 1/σ there)
        if st.sigma_min < self._sigma_anchor - self._sigma_band:
            self._sigma_falling, self._sigma_anchor = True, st.sigma_min
        elif st.sigma_min > self._sigma_anchor + self._sigma_band:
            self._sigma_falling, self._sigma_anchor = False, st.sigma_min
        approaching = near_singular and self._sigma_falling
        # held back (out of reach): it stops, until the hand is within half its lead again
        stop = approaching or self._held_back
        if self._reflex and self._reflex_target is not None:  # to where the hand was caught
            target = self._target = self._reflex_target
        ref, held = self._shaper.step(target, 0.0 if stop else scale)
        if held:
            self._status |= Status.REFERENCE_SATURATED
        self._ref = ref
        adm = self._admittance.step(wrench, self._dt)
        pos_c, rot_c = self._task.displace(ref.position, ref.rotation, adm.displacement)
        cmd = TaskTarget(
            pos_c, rot_c, ref.velocity + adm.velocity, ref.acceleration + adm.acceleration
        )
        z1 = self._task.pose_error(st.position, st.rotation, pos_c, rot_c)
        # in the collision reflex the reference follows the hand closely while it stops
        lead_scale = scale * self._REFLEX_LEAD if self._reflex else scale
        excess = self._shaper.lead_excess(z1, lead_scale)
        if excess is None and self._held_back:  # held until the hand is back within half
            self._held_back = self._shaper.lead_ratio(z1, lead_scale) > 0.5
        else:
            self._held_back = excess is not None
        if excess is not None:  # out of reach: hold the reference back, the hand stops
            self._ref = held_ref = self._shaper.hold_back(excess)
            pos_c, rot_c = self._task.displace(pos_c, rot_c, excess)
            cmd = TaskTarget(
                pos_c,
                rot_c,
                held_ref.velocity + adm.velocity,
                held_ref.acceleration + adm.acceleration,
            )
            z1 = z1 - excess
            self._status |= Status.REFERENCE_SATURATED
        self._cmd = cmd
        if near_singular:
            self._status |= Status.NEAR_SINGULAR
        out, terms = self._inner.command(
            st, est.disturbance, z1, cmd.velocity, cmd.acceleration, hand
        )
        if self._joint_guard is not None:
            out, active = self._joint_guard.apply(out, st, est.disturbance, terms)
            if active:
                self._status |= Status.JOINT_LIMIT
        self._applied = self._apply(out, st, applied.torque)
        return self._applied.torque

    def _admittance_input(self, est: ObserverEstimate) -> np.ndarray:
        """The wrench the admittance is given: tared, checked for contact, deadbanded."""
        # the residual's short-time mean, for tare()
        self._torque_mean += self._mean_gain * (est.torque - self._torque_mean)
        offset = self._tare
        if self._handover_left > 0.0:  # a model change fading in (set_payload)
            self._handover_left = max(self._handover_left - self._dt, 0.0)
            fading = -self._handover * (self._handover_left / self._HANDOVER)
            offset = fading if offset is None else offset + fading
        if offset is None:
            torque, wrench = est.torque, est.wrench
        else:
            torque = est.torque - offset
            wrench = est.wrench - est.state.J_pinv.T @ offset
        if self._detector is not None:
            contact, collision = self._detector.check(torque, wrench)
            if contact:
                self._status |= Status.CONTACT
            if collision and not self._reflex:
                self._enter_reflex(est.state)
        if self._reflex:
            self._status |= Status.COLLISION
        if self._deadband is not None:
            wrench = np.sign(wrench) * np.maximum(np.abs(wrench) - self._deadband, 0.0)
        self._wrench = wrench
        return wrench

    def _enter_reflex(self, state: RobotState) -> None:
        """Stop the task where the hand is caught, and stay compliant.

        The commanded pose stays continuous: the reference restarts at
        ``hand ⊖ e`` (``e`` the admittance's displacement, ``x_c = x_d ⊕ e``),
        at the hand's speed less ``ė``, and goes within its limits to the pose
        where the hand was caught, where it stops. The admittance keeps
        yielding to the force estimate. Holding the hand still instead (the
        admittance stopped, the estimate still cancelled) is an integrator
        against an obstacle: each newton the obstacle pushes back with is
        echoed by the compensation, and a UR5 pinned on a MuJoCo wall was
        pushing 420 N after 1.3 s. Pinned, the arm now lets go to the force
        the reference leaves (none once it is back at the caught pose); pushed
        in free space, it yields ``F/K`` from there.
        """
        adm = self._admittance.state
        back = -np.asarray(adm.displacement)
        position, rotation = self._task.displace(state.position, state.rotation, back)
        hand_velocity = state.J @ state.v
        start = TaskTarget(
            readonly(position),
            readonly(rotation),
            readonly(hand_velocity - adm.velocity),
            self._zero_task,
        )
        self._ref = start
        self._shaper.reset(start)
        self._reflex_target = TaskTarget(
            readonly(state.position.copy()),
            readonly(state.rotation.copy()),
            self._zero_task,
            self._zero_task,
        )
        self._reflex = True

    def resume(self) -> None:
        """Leave the collision reflex: the reference follows :meth:`set_reference` again.

        The reference is at the pose where the reflex caught the hand; the
        target stays there until a new :meth:`set_reference`.
        """
        self._python_changes()
        self._reflex = False

    @property
    def in_collision(self) -> bool:
        """Whether the collision reflex holds the task (until :meth:`resume`)."""
        self._python_state()
        return self._reflex

    @property
    def contact_stabilizer(self) -> ContactStabilizer | None:
        """The contact-stability mechanism (``None``: off); its ``factor`` is the damping's."""
        self._python_changes()
        return self._stabilizer

    @property
    def collision_detector(self) -> CollisionDetector | None:
        """The contact and collision detector (``None``: off)."""
        return self._detector

    def _apply(
        self, out: InnerLoopOutput, state: RobotState, previous: np.ndarray | None
    ) -> InnerLoopOutput:
        """The command as it will be applied: within the limits, torque read-only.

        A limited torque no longer produces the commanded acceleration; the
        observer is told the acceleration of the torque actually applied.
        """
        tau, lim, change = out.torque, self._limits, self._max_change
        clipped = False
        if lim is not None and (np.abs(tau) > lim).any():
            tau = np.clip(tau, -lim, lim)
            self._status |= Status.TORQUE_SATURATED
            clipped = True
        if change is not None and previous is not None and (np.abs(tau - previous) > change).any():
            tau = np.clip(tau, previous - change, previous + change)
            self._status |= Status.RATE_LIMITED
            clipped = True
        if clipped:
            out = InnerLoopOutput(tau, state.acceleration(tau))
        out.torque.setflags(write=False)
        return out
