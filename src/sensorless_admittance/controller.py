"""Force-sensorless admittance controller: observer + outer admittance + inner backstepping.

The controller builds the parts (:mod:`~sensorless_admittance.pipeline` lists
them in the order they run), keeps every part's state in two flat buffers and
steps them with the pipeline's kernels, compiled or as Python. The Python
objects a user reads (``ctrl.observer``, ``ctrl.admittance``, ``ctrl.estimate``,
``ctrl.status``) are views of that state: nothing is synchronised.
"""

from __future__ import annotations

import math
import os
import warnings
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from . import pipeline
from ._jit import numba_available
from ._validation import all_finite, as_sample, as_vector, positive_real, readonly
from .admittance import LEVELS_PER_OCTAVE, AdmittanceFilter
from .backstepping import BacksteppingLoop
from .detection import CollisionDetector, CollisionThresholds
from .dynamics import force_pinv, pinocchio_views
from .dynamics import params as dynamics_params
from .exceptions import (
    InvalidArgumentError,
    LimitError,
    ModelMismatchError,
    NonFiniteError,
    NotAtRestError,
    NotResetError,
    ParameterError,
    ParameterWarning,
    ShapeError,
    SingularityWarning,
)
from .friction import require_model_term
from .limits import JointLimitGuard, limiter_params, rate_of, torque_limits_of
from .observers.base import Observer, ObserverEstimate
from .reference import (
    REF,
    REFLEX,
    TARGET,
    Pose,
    ReferenceLimits,
    TaskTarget,
    new_id,
    reference_params,
    stop_distance,
    target_of,
)
from .robot import RobotModel
from .stability import ContactStability, ContactStabilizer
from .status import Status
from .supervision import OVERSPEED, MeasurementSupervisor
from .tare import TareParams
from .task import displace

_WORLD = pin.Convention.WORLD
_FLOAT = np.dtype(np.float64)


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
        position: The hand position at the joint positions the step used (3,) [m]
            (the model's forward kinematics: what a real robot's log shows).
        rotation: The hand orientation there (3 x 3).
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
    position: np.ndarray
    rotation: np.ndarray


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
        torque_limits: ``"urdf"`` (default) for the model's effort limits
            (a joint whose URDF limit is 0, negative or missing is an error,
            :class:`~sensorless_admittance.exceptions.LimitError`, not a joint
            left unclipped), per-joint limits [N·m] (``inf`` for none), or
            ``None`` to opt out (as in the paper). The torque is clipped to
            ``±limit``.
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
            default: half the velocity limit over a period, and a joint
            without a positive velocity limit is a ``LimitError``). A rejected
            sample is replaced by the prediction.
        max_rejections: Rejected samples in a row that put the controller in
            a fault: it then commands a controlled stop and reports
            :attr:`Status.FAULT` until :meth:`reset` (see ``stop_rate``).
        joint_limit_margin: Distance kept from every joint position limit
            [rad]; joints slow down smoothly before it
            (:class:`~sensorless_admittance.limits.JointLimitGuard`). ``None``
            switches the guard off.
        collision_thresholds: Contact (flag) and collision (reflex) levels on
            the force estimate (:class:`~sensorless_admittance.CollisionThresholds`,
            Franka's scaled to the arm by default); ``None`` switches detection off. A collision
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
        stop_rate: The rate [1/s] of the controlled stop a fault starts: the
            controller commands gravity, the modelled friction, the
            disturbance it estimated when the fault came (a load the model
            lacks) and the deceleration ``−rate · v``, within the torque and
            rate limits, on the observed state while the samples are trusted
            (a fault of the period) and on the last trusted state carried on
            by the model once none is: joint velocities fall as
            ``exp(−rate t)``, the hand stops within its speed over the rate
            (12.5 mm from 0.25 m/s at the default 20), and the torque that
            holds it there stays.
        weight_hold: Hand guiding (no stiffness along gravity): a steady
            downward force above this level [N] (its 20 ms mean, its
            horizontal part under a quarter of it, steady within a quarter
            for 60 ms) is taken as a payload's weight, not a push, and tared:
            the arm holds it where it is rather than following it down (a
            1 kg load grasped at C = 50 N·s/m sinks about 20 mm, not at
            0.2 m/s for ever), and :attr:`Status.WEIGHT_HELD` says so until
            :meth:`untare`, :meth:`tare`, :meth:`set_payload` or
            :meth:`reset`. A person pressing the hand straight down as
            steadily is held too: ``None`` switches the watch off. Default
            3 N.
        compiled: ``True`` steps with the step's kernels compiled by numba
            (:mod:`~sensorless_admittance.pipeline`: the same functions, the
            same numbers, tens of times faster), compiled here, never inside
            a step; ``False`` runs the very same functions as Python (slow,
            for reading and debugging); ``None`` (default) compiled where
            numba is installed, Python otherwise, or as the environment
            variable ``SENSORLESS_ADMITTANCE_STEP`` says (``python`` or
            ``compiled``). Both evaluate the model's friction through its
            compiled form: a model whose friction has none is refused
            (``ParameterError``, :func:`~sensorless_admittance.friction.require_model_term`).

    Whatever the limits change, the observer is told the torque actually
    applied, so its estimates stay consistent. :attr:`status` says after each
    step which limit acted.
    """

    _TARE_WINDOW = 0.05  # time constant of the residual's mean that tare() takes [s]
    _REST_SPEED = 0.01  # joint speed below which the arm counts as at rest [rad/s]
    _REFLEX_LEAD = 0.03  # share of the lead the command keeps from the hand in the reflex
    _HANDOVER = 0.5  # time over which a model change reaches the admittance [s]
    _WEIGHT_WINDOW = 0.02  # time constant of the means the weight watch takes [s]
    _WEIGHT_STEADY = 0.06  # how long a downward force is steady before it is a weight [s]
    _MAX_PERIOD = 3.0  # the longest period a step takes, in nominal periods (longer: a fault)
    _MAX_GAP = 20.0  # the longest after which a sample is still taken (in a fault), in periods
    _PERIODS_KEPT = 1024  # periods whose records are kept (a microsecond each)
    _CAUGHT_SPEED = 0.05  # joint speed below which an arm taken over is held [rad/s]
    _MOVING_SPEED = 0.02  # joint speed at the reset above which an arm is taken over [rad/s]
    TAKEOVER = 0.01
    """How long a moving arm's motion is measured after ``reset(q0)`` [s] (then taken over)."""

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
        stop_rate: float = 20.0,
        weight_hold: float | None = 3.0,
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
        self._limits = torque_limits_of(robot, torque_limits)
        self._rate_limit = None if torque_rate_limit is None else rate_of(robot, torque_rate_limit)
        if reference_limits is not None and not isinstance(reference_limits, ReferenceLimits):
            raise InvalidArgumentError(
                "reference_limits", "a ReferenceLimits or None", reference_limits
            )
        self._reference_limits = reference_limits
        self._max_jump = max_jump
        self._stop_rate = positive_real(stop_rate, "stop_rate")
        self._weight_level = None if weight_hold is None else positive_real(
            weight_hold, "weight_hold")  # fmt: skip
        self._supervisor = MeasurementSupervisor(robot, self._dt, max_jump, max_rejections)
        self._joint_guard = (
            None
            if joint_limit_margin is None
            else JointLimitGuard(robot, joint_limit_margin, dt=self._dt)
        )
        if collision_thresholds is not None and not isinstance(
            collision_thresholds, CollisionThresholds
        ):
            raise InvalidArgumentError(
                "collision_thresholds", "a CollisionThresholds or None", collision_thresholds
            )
        self._detector = (
            None if collision_thresholds is None else CollisionDetector(robot, collision_thresholds)
        )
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
        if compiled is None:
            chosen = os.environ.get("SENSORLESS_ADMITTANCE_STEP", "")
            if chosen not in ("", "python", "compiled"):
                raise ParameterError(
                    "SENSORLESS_ADMITTANCE_STEP", chosen, '"python", "compiled" or unset'
                )
            reason = unsupported(self)
            if chosen == "compiled" and reason is not None:
                raise ParameterError(
                    "SENSORLESS_ADMITTANCE_STEP", chosen, f'"python" or unset here: {reason}'
                )
            compiled = chosen == "compiled" or (chosen == "" and reason is None)
        elif compiled:
            reason = unsupported(self)
            if reason is not None:
                raise ParameterError("compiled", True, f"possible here: {reason}")
        self._compiled = bool(compiled)
        self._started = False
        self._taking_over = False
        self._watch: list[np.ndarray] | None = None
        self._times: list[float] = []
        self._moving = False
        self._kept: tuple[np.ndarray, ...] = ()
        self._held: tuple[np.ndarray, np.ndarray] = (np.zeros(3), np.eye(3))
        self._build()

    # --------------------------------------------------------------- building
    def _build(self) -> None:
        """The buffers, every part's records in them, and the step over them."""
        robot, obs = self._robot, self._observer
        n, m = robot.nv, robot.task_dim
        top = 1.0 if self._stabilizer is None else self._stabilizer.settings.max_factor
        self._admittance.set_period(self._dt, top, self._deadband)
        levels = self._admittance.params.ladder.shape[0]  # type: ignore[union-attr]
        header = [n, robot.nq, m, obs.order, levels, 0]
        big, ints = np.empty(1 << 18), np.zeros(1 << 12, np.int64)
        ints[: pipeline.HEADER] = header
        _, ob, oi = pipeline.step_views(big, ints)
        _, _, ob, oi = obs.layout(big, ints, ob, oi)
        B, ints = np.zeros(ob), np.zeros(oi + 9, np.int64)
        header[pipeline.H_PIN] = oi
        ints[: pipeline.HEADER] = header
        s, ob, oi = pipeline.step_views(B, ints)
        op, os_, _, _ = obs.layout(B, ints, ob, oi)
        self._B, self._I, self._s = B, ints, s
        # the settings: those of the period, then the others
        self._op, self._os = op, os_
        self._levels = levels
        for values, views in self._timed(self._dt, observer=False):
            _copy(values, views)
        task, _ = self._task.records()
        dp, fp = self._dynamics_params(robot)
        parts: list[tuple[Any, Any]] = [
            (task, s.task), (dp, s.dp), (fp, s.fp), (self._inner.params, s.ip),
        ]  # fmt: skip
        optional: list[tuple[Any, np.ndarray, Any]] = [
            (self._detector, s.det.on, s.det),
            (self._stabilizer, s.stp.on, None),
            (self._joint_guard, s.gp.on, s.gp),
        ]
        for part, on, views in optional:
            if part is None:
                on[0] = 0
            elif views is not None:
                parts.append((part.params, views))
        for values, views in parts:
            _copy(values, views)
        s.ds.lowest[0] = 1.0
        s.ctl.stop_rate[0] = self._stop_rate
        down, linear = self._down()
        s.wp.down[:], s.wp.linear[:] = down, linear
        free = float(down @ self._admittance.stiffness @ down) <= 1e-12
        s.wp.on[0] = int(self._weight_level is not None and down @ down > 0.25 and free)
        # the state: the parts keep theirs in the buffers from now on
        _copy(self._supervisor.state, s.ss)
        self._supervisor.state = s.ss
        _copy(self._admittance.record, s.ar)
        self._admittance.record = s.ar
        self._admittance.params = s.ap
        _copy(self._inner.state, s.ist)
        self._inner.state = s.ist
        if self._stabilizer is not None:
            _copy(self._stabilizer.state, s.sts)
            self._stabilizer.state = s.sts
        obs.attach(op, os_, s.est, s.ds, s.dw)
        timed = self._timed(self._dt, observer=True)  # the observer's too, in the buffers now
        self._period_views = [view for _, views in timed for view in views]
        self._nominal = [np.array(value) for values, _ in timed for value in values]
        self._period_box = [self._dt]  # the period the records are for (read by the step)
        self._nominal_key = round(self._dt * 1e6)
        self._max_key = round(self._MAX_PERIOD * self._dt * 1e6)
        self._max_gap_key = round(self._MAX_GAP * self._dt * 1e6)
        self._periods: dict[int, list[np.ndarray]] = {}
        self._pinned: dict[int, list[np.ndarray]] = {}
        for k in (2, 3):  # two and three periods, a Franka's missed cycles, ready
            key = round(k * self._dt * 1e6)
            try:
                self._pinned[key] = self._records_for(key / 1e6)
            except ParameterError:  # the observer cannot run at it: a fault then
                pass
        self._views()
        self._pinocchio()
        self._engine = pipeline.compile_step(type(obs).views) if self._compiled else None
        self._bind()

    def _down(self) -> tuple[np.ndarray, np.ndarray]:
        """The world's downward unit vector on each translational task axis; those axes."""
        gravity = np.array(self._robot.model.gravity.linear, dtype=float)
        norm = float(np.linalg.norm(gravity))
        rows = self._task.rows
        linear = (rows < 3).astype(float)
        down = np.zeros(rows.size)
        if norm > 0.0:
            down[rows < 3] = gravity[rows[rows < 3]] / norm
        return down, linear

    def _timed(self, dt: float, observer: bool) -> list[tuple[tuple[Any, ...], tuple[Any, ...]]]:
        """Every record of the step that depends on the period, for period ``dt``: values, views.

        (The observer's record is written by its ``set_period``, into the
        buffers once it is attached; the joint-limit guard and the inner loop
        are continuous-time.)
        """
        s, robot = self._s, self._robot
        top = 1.0 if self._stabilizer is None else self._stabilizer.settings.max_factor
        admittance = self._admittance.params_for(dt, top, self._deadband)
        if admittance.ladder.shape[0] != self._levels:
            raise ParameterError("dt", dt, "a period the damping ladder was built for")
        supervisor = (
            self._supervisor.params
            if dt == self._dt
            else MeasurementSupervisor(
                robot, dt, self._max_jump, self._supervisor.max_rejections
            ).params
        )
        tare = TareParams(
            np.array([dt / (self._TARE_WINDOW + dt), self._HANDOVER, dt, self._TARE_WINDOW])
        )
        level = 0.0 if self._weight_level is None else self._weight_level
        weight = np.array([dt / (self._WEIGHT_WINDOW + dt), level, 0.25, self._WEIGHT_STEADY, dt])
        sigma_band = 1e-3 * robot.singularity_threshold
        rp = reference_params(self._task, self._reference_limits, dt, self._REFLEX_LEAD,
                              sigma_band)  # fmt: skip
        lp = limiter_params(robot.nv, self._limits, self._rate_limit, dt)
        parts: list[tuple[tuple[Any, ...], tuple[Any, ...]]] = [
            (supervisor, s.sp), (tare, s.tp), ((weight,), (s.wp.s,)), (rp, s.rp),
            (admittance, s.ap), (lp, s.lp),
            ((np.array([dt]),), (s.ctl.dt,)),
        ]  # fmt: skip
        if self._stabilizer is not None:
            stabilizer = (
                self._stabilizer.params
                if dt == self._dt
                else ContactStabilizer(self._stabilizer.settings, self._task, dt).params
            )
            parts.append((stabilizer, s.stp))
        if observer:  # written into the buffers by its set_period: copies
            self._observer.set_period(dt)
            parts.append((tuple(field.copy() for field in self._op), self._op))
        return parts

    def _retime(self, dt: float) -> bool:
        """Make every record of the step exact for period ``dt``; ``False``: a period fault.

        Periods are taken to the microsecond; each one's records are computed
        once (exactly, as at the nominal period) and kept, those of two and
        three nominal periods (a Franka's missed cycles) from the start, so
        that a loop whose period wanders between a few values pays for each
        only the first time. A period longer than three nominal ones is a
        fault; the step still takes its sample, with the records of its
        period, up to twenty nominal periods (the loop stalled, the encoders
        did not); beyond, or for a period that cannot be (not positive, not a
        number), no sample is trusted any more.
        """
        key = round(dt * 1e6) if dt > 0.0 and dt < 1.0 else 0  # (NaN: 0)
        fault = not 0 < key <= self._max_key
        if fault:
            self._fault(Status.PERIOD)
            if not 0 < key <= self._max_gap_key:
                self._s.ss.rejections[0] = self._supervisor.max_rejections  # none trusted
                return False
        nominal = key == self._nominal_key
        period = self._dt if nominal else key / 1e6
        if period == self._period_box[0]:
            return not fault
        values = self._nominal if nominal else self._pinned.get(key) or self._periods.get(key)
        if values is None:
            try:
                values = self._records_for(period)
            except ParameterError:  # the observer cannot run at it (the ESMO's substeps)
                self._fault(Status.PERIOD)
                self._s.ss.rejections[0] = self._supervisor.max_rejections
                return False
            if len(self._periods) >= self._PERIODS_KEPT:  # the oldest goes
                del self._periods[next(iter(self._periods))]
            self._periods[key] = values
        for view, value in zip(self._period_views, values, strict=True):
            view[...] = value
        self._period_box[0] = period
        self._observer.note_period(period)
        return not fault

    def _records_for(self, period: float) -> list[np.ndarray]:
        """The values of every period record for ``period``, computed (see :meth:`_timed`)."""
        kept = [field.copy() for field in self._op]  # the observer writes its record in place
        try:
            with warnings.catch_warnings():  # a measured period, not a chosen one
                warnings.simplefilter("ignore", ParameterWarning)
                timed = self._timed(period, observer=True)
            return [np.array(value) for values, _ in timed for value in values]
        finally:
            for field, value in zip(self._op, kept, strict=True):
                field[...] = value
            self._observer.note_period(self._period_box[0])

    def _fault(self, cause: Status) -> None:
        """Enter the fault (the controlled stop) for ``cause``, from Python."""
        s = self._s
        if not s.ctl.status[0] & Status.FAULT:
            pipeline.hold_disturbance(s)  # what the controlled stop keeps compensating
        s.ctl.status[0] |= int(Status.FAULT | cause)

    def _views(self) -> None:
        """Read-only views of what a log reads every step (no copies)."""
        s = self._s
        m = self._task.dim
        ro = readonly
        self._record = (
            ro(s.ds.v.view()), ro(s.est.wrench.view()), ro(s.est.torque.view()),
            ro(s.rs.cmd.pos.view()), ro(s.rs.cmd.rot.view()), ro(s.rs.ref.pos.view()),
            ro(s.rs.ref.rot.view()), ro(s.ar.x[:m].view()),
        )  # fmt: skip
        self._tau = ro(s.ctl.tau.view())
        # the target's position, rotation, velocity and acceleration, one after the other
        target, B = s.rs.target, self._B
        first = (target.pos.ctypes.data - B.ctypes.data) // B.itemsize
        self._target_slab = B[first : first + 12 + 2 * m]
        assert np.shares_memory(self._target_slab, target.acc[-1:])
        self._hand = (ro(s.ds.pos.view()), ro(s.ds.rot.view()))

    def _pinocchio(self) -> None:
        """The step's own ``pin.Data``, and where the kernels read it."""
        robot = self._robot
        self._data = robot.model.createData()
        joint = robot.model.frames[robot.ee_frame_id].parentJoint
        self._pv = pinocchio_views(self._data, joint)
        start = int(self._I[pipeline.H_PIN])
        self._I[start:] = [int(view.ctypes.data) for view in self._pv]

    def _bind(self) -> None:
        """The step over the buffers, as a closure (no attribute look-ups in the step)."""
        robot, model, data = self._robot, self._robot.model, self._data
        s, op, os_, pv, B, ints = self._s, self._op, self._os, self._pv, self._B, self._I
        q_used, v = s.ds.q, s.ds.v
        zero, shape, n, nq = np.zeros(robot.nv), (robot.nq,), robot.nv, robot.nq
        coriolis = self._observer.needs_coriolis
        rnea, crba, empty, ndarray, f64 = pin.rnea, pin.crba, np.empty, np.ndarray, _FLOAT
        engine = self._engine
        nominal, period, retime = self._dt, self._period_box, self._retime

        def pinocchio() -> None:
            if coriolis:  # before rnea: these overwrite the kinematics it leaves
                pin.computeCoriolisMatrix(model, data, q_used, v)
                pin.computeGeneralizedGravity(model, data, q_used)
            rnea(model, data, q_used, v, zero)
            crba(model, data, q_used, _WORLD)

        if engine is not None:
            observe, control = engine.observe, engine.control

            def step(q: Any, dt: float | None = None) -> np.ndarray:
                if not (type(q) is ndarray and q.shape == shape and q.dtype == f64):
                    q = as_sample(q, nq, "q")
                if dt is not None or period[0] != nominal:  # a period fault: the stop
                    retime(nominal if dt is None else dt)
                observe(q, B, ints)
                pinocchio()
                out = empty(n)
                control(B, ints, out)
                out.setflags(write=False)
                return out

        else:
            py_observe, py_control = pipeline.observe, pipeline.control

            def step(q: Any, dt: float | None = None) -> np.ndarray:
                q = as_sample(q, nq, "q")
                if dt is not None or period[0] != nominal:
                    retime(nominal if dt is None else dt)
                py_observe(q, s, op, os_)
                pinocchio()
                out = empty(n)
                py_control(s, op, os_, pv, out)
                out.setflags(write=False)
                return out

        self._step = step
        if not self._started:
            self._run = self._not_reset
        elif self._taking_over:
            self._run = self._take_over
        else:
            self._run = step

    @staticmethod
    def _not_reset(q: Any, dt: float | None = None) -> np.ndarray:
        raise NotResetError("controller")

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
        """Whether the step runs compiled (see ``compiled``)."""
        return self._compiled

    @property
    def status(self) -> Status:
        """What the limits did in the last ``reset`` or ``step`` (see :class:`Status`)."""
        return _status(int(self._s.ctl.status[0]))

    @property
    def saturated(self) -> bool:
        """Whether the last torque was clipped to the torque limits."""
        return bool(self.status & Status.TORQUE_SATURATED)

    @property
    def observer(self) -> Observer:
        """The observer (its state is the controller's; a change counts from the next step)."""
        return self._observer

    @property
    def admittance(self) -> AdmittanceFilter:
        """The outer admittance filter (its state is the controller's)."""
        return self._admittance

    @property
    def inner_loop(self) -> BacksteppingLoop:
        """The inner backstepping loop (its posture is the controller's)."""
        return self._inner

    @property
    def dt(self) -> float:
        """The nominal control period [s]."""
        return self._dt

    @property
    def period(self) -> float:
        """The period the last step was exact for [s] (its measured one, or :attr:`dt`)."""
        return self._period_box[0]

    @property
    def estimate(self) -> ObserverEstimate:
        """Latest observer estimate (``.velocity``, ``.wrench`` in axis order, ``.state``)."""
        return self._observer.estimate

    def _pose(self, pose: Pose) -> TaskTarget:
        if not self._started:
            raise NotResetError("controller")
        return target_of(pose)

    @property
    def reference(self) -> TaskTarget:
        """The reference ``x_d`` used by the last step (the target, shaped)."""
        return self._pose(self._s.rs.ref)

    @property
    def target(self) -> TaskTarget:
        """The reference last asked for with :meth:`set_reference` (or the reflex's)."""
        return self._pose(self._s.rs.target)

    @property
    def commanded(self) -> TaskTarget:
        """The commanded ``x_c`` produced by the last step."""
        return self._pose(self._s.rs.cmd)

    @property
    def landed(self) -> bool:
        """Whether the shaped reference is the target itself (no limit shapes it)."""
        ids = self._s.rs.ids
        return bool(ids[TARGET] == ids[REF])

    @property
    def supervisor(self) -> MeasurementSupervisor:
        """The measurement supervisor (bounds, rejections so far)."""
        return self._supervisor

    @property
    def faulted(self) -> bool:
        """Whether the controller is in its fault state (until :meth:`reset`)."""
        return bool(self.status & Status.FAULT)

    @property
    def stopped(self) -> bool:
        """Whether the controlled stop of a fault has brought the arm to rest.

        As observed while the samples are trusted (a fault of the period); as
        modelled once none is (rejected samples): the last trusted state
        carried on by the model under the torque applied.
        """
        return self.faulted and float(np.abs(self._s.ds.v).max()) < self._REST_SPEED

    @property
    def reference_limits(self) -> ReferenceLimits | None:
        """The limits of the reference shaping (``None``: off)."""
        return self._reference_limits

    @property
    def contact_stabilizer(self) -> ContactStabilizer | None:
        """The contact-stability mechanism (``None``: off); its ``factor`` is the damping's."""
        return self._stabilizer

    @property
    def collision_detector(self) -> CollisionDetector | None:
        """The contact and collision detector (``None``: off)."""
        return self._detector

    @property
    def in_collision(self) -> bool:
        """Whether the collision reflex holds the task (until :meth:`resume`)."""
        return bool(self._s.rs.flags[REFLEX])

    @property
    def tau(self) -> np.ndarray:
        """The torque returned by the last step (to be applied over the next period)."""
        if not self._started:
            raise NotResetError("controller")
        return readonly(self._s.ctl.tau.copy())

    @property
    def wrench(self) -> np.ndarray:
        """The wrench the admittance was given in the last step: the estimate, tared."""
        return readonly(self._s.ctl.wrench.copy())

    @property
    def tare_torque(self) -> np.ndarray | None:
        """The joint-space zero set by :meth:`tare` [N·m], or ``None``."""
        ts = self._s.ts
        return readonly(ts.tare.copy()) if ts.has_tare[0] else None

    def step_record(self) -> StepRecord:
        """What a log keeps of the last step: read-only views, valid until the next step.

        Raises:
            NotResetError: Before :meth:`reset`.
        """
        if not self._started:
            raise NotResetError("controller")
        level = int(self._s.ar.level[0])
        return StepRecord(
            *self._record,
            2.0 ** (level / LEVELS_PER_OCTAVE),
            _status(int(self._s.ctl.status[0])),
            self._tau,
            *self._hand,
        )

    # -------------------------------------------------------------- commands
    def step(self, q: ArrayLike, dt: float | None = None) -> np.ndarray:
        """One control period: measured ``q`` in, joint torque out [N·m] (read-only).

        Args:
            q: The joint positions measured now. A sample that cannot be (not
                finite, a jump, beyond a limit, frozen: see
                :class:`~sensorless_admittance.supervision.MeasurementSupervisor`)
                is replaced by the prediction and flagged
                (:attr:`Status.SAMPLE_REJECTED`); ``max_rejections`` in a row
                are a fault. Only a sample of the wrong shape raises.
            dt: The time since the last sample [s], as measured (a robot's own
                time stamps): the observer, the admittance, the reference and
                the limits are exact for it (to the microsecond); ``None``: the
                nominal :attr:`dt`. A period longer than three nominal ones
                (to the microsecond), or not positive, is a fault
                (:attr:`Status.PERIOD`).
        """
        return self._run(q, dt)

    def reset(self, q0: ArrayLike, v0: ArrayLike | None = None) -> np.ndarray:
        """Start at ``q0`` (an arm at rest, or moving at ``v0``); return the first torque.

        At rest, the reference becomes the current end-effector pose with zero
        velocity, the posture of the null-space term ``q0``. An arm already
        moving is taken over (:attr:`Status.TAKEOVER`): the observer starts
        from its velocity (no velocity error, so no phantom force and no
        reflex), the controlled stop's braking (``stop_rate``, on the
        observed state, the disturbance estimate compensated, within the
        torque and rate limits) brings it to rest, and from below
        0.05 rad/s on every joint it is held where braking took it, as from
        rest (the reference starts with the hand's remaining velocity).

        Args:
            q0: The joint positions measured now.
            v0: The joint velocities if known; ``None``: unknown. The first
                step then tells: if no joint moved faster than 0.02 rad/s over
                the period (less what the reset's torque explains), the arm
                was at rest. Otherwise the controller holds the reset's torque
                (gravity) and measures: a parabola through the first three
                samples tells whether the arm was moving at the reset (faster
                than 0.05 rad/s on a joint) or was at rest and a force moves
                it (it goes on as from rest, the observer taking both periods
                in one step); a moving arm is measured until
                :attr:`TAKEOVER` seconds after the reset, its velocity fitted
                to those samples, and taken over from it.

        Raises:
            LimitError: A joint of ``q0`` lies beyond its position limits by
                more than the supervisor's ``max_jump`` (the tolerance a sample
                gets), or one of ``v0`` is past 110 % of its velocity limit (the
                speed the controller faults at); the message says which and by
                how much.

        Warns:
            SingularityWarning: The task Jacobian is near-singular at ``q0``.
        """
        q0 = self._robot.check_within_limits(q0, self._supervisor.max_jump, "q0")
        v = None if v0 is None else self._checked_v0(self._robot.check_v(v0, "v0"))
        moving = v is not None and bool(np.any(v != 0.0))
        self._start(q0, v, braking=moving, first=True)
        st = self._observer.estimate.state
        threshold = self._robot.singularity_threshold
        if st.sigma_min < threshold:
            warnings.warn(
                f"the task Jacobian is near-singular at the start (smallest singular value "
                f"{st.sigma_min:.1e} < {threshold:g}): the force estimate "
                "and the task motion are poorly defined there",
                SingularityWarning,
                stacklevel=2,
            )
        self._s.ss.quantum[:] = 0.0
        self._started = True
        # the steps to come: is the arm moving (v0 unknown)? or bring it to rest
        self._watch = [q0] if v is None else None
        self._times, self._moving = [0.0], False
        self._taking_over = v is None or moving
        self._bind()
        return self.tau

    def _checked_v0(self, v: np.ndarray) -> np.ndarray:
        """``v`` if no joint is past the speed the supervisor faults at; else LimitError."""
        fast = self._supervisor.params.fast
        over = np.flatnonzero(np.abs(v) > fast)
        if over.size:
            names = self._robot.joint_names_by_coordinate
            vlim = self._robot.velocity_limits
            out = [f"{names[j]} at {v[j]:+.4f} rad/s is {abs(v[j]) / vlim[j]:.2f} x its "
                   f"velocity limit {vlim[j]:.4f}" for j in over]  # fmt: skip
            raise LimitError(
                f"v0 is faster than the arm can move: {'; '.join(out)} (the controller faults "
                f"past {OVERSPEED:.2f} x; pass the arm's measured velocity, or v0=None for the "
                "controller to measure it)",
                "velocity",
                [names[j] for j in over],
            )
        return v

    def _start(self, q: np.ndarray, v: np.ndarray | None, braking: bool, first: bool) -> None:
        """Every part from the state ``(q, v)``; ``braking``: bring the arm to rest first.

        ``first``: no torque before this one (none to rate-limit from).
        """
        est = self._observer.reset(q, v)
        s = self._s
        s.ss.rejections[0] = s.ss.too_fast[0] = 0
        s.ss.side[:] = s.ss.since[:] = s.ss.swings[:] = s.ss.peak[:] = s.ss.last_peak[:] = 0
        s.ss.q_raw[:] = q
        s.ctl.status[0] = 0
        s.ts.torque_mean[:] = est.torque
        s.ts.age[0] = 0.0
        s.ctl.braking[0] = 1 if braking else 0
        self._hold()
        pipeline.start(s, first)

    def _hold(self, keep_target: bool = False) -> None:
        """The task from the observer's state: the reference at the hand, with its velocity.

        A hand still moving gets a reference that moves with it and comes to
        rest within the reference limits where braking at their acceleration
        stops it. ``keep_target``: a target given since the reset stays.
        """
        s = self._s
        rs, ds = s.rs, s.ds
        target = rs.target  # given since: a pose other than the one this set
        given = keep_target and not (
            np.array_equal(target.pos, self._held[0]) and np.array_equal(target.rot, self._held[1])
        )
        kept = [field.copy() for field in target] if given else None
        for pose in (rs.ref, rs.target, rs.cmd):
            pose.pos[:], pose.rot[:] = ds.pos, ds.rot
            pose.vel[:] = pose.acc[:] = 0.0
        rs.ids[:] = (1, 1, 0, 1)  # the reference is the target
        rs.flags[:] = 0
        rs.sigma_anchor[0] = ds.sigma[0]
        if not s.ctl.braking[0] and np.any(ds.v != 0.0):  # moving: the reference with the hand
            hand = ds.J @ ds.v
            rs.ref.vel[:] = rs.cmd.vel[:] = hand
            stop = np.zeros(hand.size)
            if self._reference_limits is not None:  # where braking at its limits ends
                _, a_max, _ = self._reference_limits.per_axis(self._task)
                jerk = self._reference_limits.per_axis_jerk(self._task)
                stop = np.array([
                    math.copysign(
                        w * w / (2.0 * a) if j == math.inf else stop_distance(abs(w), 0.0, j, a), w
                    )
                    for w, a, j in zip(hand, a_max, jerk, strict=True)
                ])  # fmt: skip
            displace(s.task, s.tw, ds.pos, ds.rot, stop, rs.target.pos, rs.target.rot)
            rs.ids[:] = (2, 1, 0, 2)
        if kept is not None:
            for field, value in zip(rs.target, kept, strict=True):
                field[...] = value
            rs.ids[TARGET] = new_id(rs)
        self._held = (rs.target.pos.copy(), rs.target.rot.copy())
        self._inner.set_posture(ds.q)
        self._admittance.reset()
        ws = s.ws  # the weight watch starts again (a weight held stays held, as its tare)
        ws.scalars[:] = ws.mean[:] = 0.0
        ws.torque[:] = s.est.torque
        s.ts.handover_left[0] = 0.0
        s.ctl.wrench[:] = 0.0
        if self._stabilizer is not None:
            self._stabilizer.reset()
            self._admittance.set_damping_scale(1.0)
        s.ar.asked[0] = 1.0

    def _take_over(self, q: Any, dt: float | None = None) -> np.ndarray:
        """The steps after ``reset``: is the arm moving? measure it, brake it, then hold it."""
        robot, s = self._robot, self._s
        q = as_sample(q, robot.nq, "q")
        watch = self._watch
        if watch is None:  # braking: held once slow (as the last step saw it)
            if s.ctl.status[0] & Status.FAULT:
                s.ctl.braking[0] = 0
                self._done_taking_over()
            elif np.abs(s.ds.v).max() < self._CAUGHT_SPEED:
                s.ctl.braking[0] = 0
                self._hold(keep_target=True)
                self._done_taking_over()
            return self._step(q, dt)
        h = self._dt if dt is None else float(dt)
        if not (all_finite(q) and 0.0 < h <= self._MAX_PERIOD * self._dt):
            self._resume(watch)  # not a sample to measure with: the plain step decides
            return self._step(q, dt)
        if len(watch) == 1:  # the first step: did it move? (what the torque explains aside)
            moved = self._turned(q - watch[0]) - 0.5 * h * h * s.ctl.acc
            if np.abs(moved).max() <= self._MOVING_SPEED * h:  # at rest: the plain step
                self._done_taking_over()
                return self._step(q, dt)
            ds = s.ds
            self._kept = (ds.q.copy(), ds.v.copy(), ds.pos.copy(), ds.rot.copy())
        watch.append(q)
        self._times.append(self._times[-1] + h)
        samples = self._unwrapped(watch)
        if len(watch) == 3 and not self._moving:  # moving at the reset, or a force since?
            start = np.polynomial.polynomial.polyfit(self._times, samples, 2)[1]
            if np.abs(start).max() < self._CAUGHT_SPEED:  # at rest then: the plain step
                both = self._times[-1]  # (over the two periods since the reset's sample)
                self._resume(watch)
                if round(both * 1e6) <= round(self._MAX_PERIOD * self._dt * 1e6):
                    return self._step(q, both)
                self._start(q, start, braking=False, first=False)  # (too long for one step)
                return self.tau
            self._moving = True
        if self._times[-1] >= self.TAKEOVER - 1e-9:  # measured: brake from the fitted motion
            times = np.array(self._times) - self._times[-1]
            fit = np.polynomial.polynomial.polyfit(times, samples, 2)
            self._watch = None
            off = samples - np.polynomial.polynomial.polyval(times, fit).T
            if np.any(np.abs(off) > self._supervisor.max_jump):  # a glitch among them
                self._resume(watch)
                self._fault(Status.SAMPLE_REJECTED)
                s.ss.rejections[0] = self._supervisor.max_rejections  # none trusted
                return self._step(q, dt)
            self._start(q, fit[1], braking=True, first=False)
            return self.tau
        # measuring: the reset's torque held (gravity), nothing estimated yet
        ds, model, data = s.ds, robot.model, self._data
        ds.q[:] = q
        ds.v[:] = self._turned(q - watch[-2]) / h  # (for the log)
        s.est.torque[:] = s.est.wrench[:] = s.ctl.wrench[:] = 0.0
        pin.framesForwardKinematics(model, data, q)
        frame = data.oMf[robot.ee_frame_id]
        ds.pos[:], ds.rot[:] = frame.translation, frame.rotation
        s.ctl.status[0] = int(Status.TAKEOVER)
        out = s.ctl.tau.copy()
        out.setflags(write=False)
        return out

    def _turned(self, dq: np.ndarray) -> np.ndarray:
        """``dq`` with each continuous joint's difference within half a turn."""
        cont = self._robot.continuous
        if np.any(cont):
            dq = dq.copy()
            dq[cont] = (dq[cont] + np.pi) % (2.0 * np.pi) - np.pi
        return dq

    def _unwrapped(self, watch: list[np.ndarray]) -> np.ndarray:
        """The samples, continuous joints unwrapped along them (k, n)."""
        samples = np.array(watch)
        cont = self._robot.continuous
        if np.any(cont):
            samples[:, cont] = np.unwrap(samples[:, cont], axis=0)
        return samples

    def _resume(self, watch: list[np.ndarray]) -> None:
        """Back to the plain step from the state the reset left (the measuring wrote over it)."""
        if len(watch) > 1:
            ds = self._s.ds
            ds.q[:], ds.v[:], ds.pos[:], ds.rot[:] = self._kept
        self._done_taking_over()

    def _done_taking_over(self) -> None:
        self._watch, self._taking_over = None, False
        self._bind()

    def _dynamics_params(self, robot: RobotModel) -> tuple[Any, Any]:
        """The model's records for the step, the force estimate weighted by the admittance.

        Near a singularity the joints cannot tell a force along the direction
        the hand cannot move; the damped estimate takes it away, and what it
        leaves in the other axes drives the admittance there. Hand guided out
        to the Panda's stretched pose at 15 N (C = 50 N·s/m, 1 N·m·s/rad), the
        even damping turned 9 N of the push into a 2.3 N·m pitch, the wrist
        flapped at 1.5 rad/s and a joint passed 110 % of its velocity limit.
        Damping the estimate more on the axes the admittance moves most (here
        the rotations, 50 times) leaves the push where the hand can follow it.
        """
        require_model_term(robot.friction)
        dp, fp = dynamics_params(robot)
        return dp._replace(wrench_weight=self._admittance.mobility_weight), fp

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
        if not self._started:
            raise NotResetError("controller")
        m = self._task.dim
        target = self._s.rs.target
        rot = None
        if (
            rotation is None
            and _plain(position, 3)
            and _plain(velocity, m)
            and _plain(acceleration, m)
        ):  # the control loop's path: float vectors written as they are, checked at once
            slab = self._target_slab
            kept = slab.copy()
            if position is not None:
                target.pos[:] = position
            target.vel[:] = 0.0 if velocity is None else velocity
            target.acc[:] = 0.0 if acceleration is None else acceleration
            if not all_finite(slab):
                slab[:] = kept
                given = (("position", position), ("velocity", velocity),
                         ("acceleration", acceleration))  # fmt: skip
                raise NonFiniteError(
                    next(n for n, x in given if x is not None and not all_finite(np.asarray(x)))
                )
            rs = self._s.rs
            rs.ids[TARGET] = new_id(rs)
            return
        if isinstance(position, pin.SE3):
            pose: pin.SE3 = position
            position, rotation = pose.translation, pose.rotation
        pos = None if position is None else as_vector(position, 3, "position")
        if rotation is not None:
            rot = np.array(rotation, dtype=float)
            if rot.shape != (3, 3):
                raise ShapeError("rotation", (3, 3), rot.shape)
            if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
                raise ParameterError("rotation", rotation, "a rotation matrix")
        vel = None if velocity is None else as_vector(velocity, m, "velocity")
        acc = None if acceleration is None else as_vector(acceleration, m, "acceleration")
        if pos is not None:  # a pose part left None keeps its value
            target.pos[:] = pos
        if rot is not None:
            target.rot[:] = rot
        target.vel[:] = 0.0 if vel is None else vel
        target.acc[:] = 0.0 if acc is None else acc
        rs = self._s.rs
        rs.ids[TARGET] = new_id(rs)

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
        if not self._started:
            raise NotResetError("controller")
        base = self._base_robot
        robot = base if mass == 0 else base.with_payload(mass, com, inertia, frame)
        s = self._s
        tau = s.ctl.tau.copy()
        before = s.est.torque.copy()
        est = self._observer.rebase(robot, tau)
        self._robot = robot
        dp, fp = self._dynamics_params(robot)  # the model's numbers are settings of the step
        _copy(dp, s.dp)
        _copy(fp, s.fp)
        # (the observer evaluated the new model with a model's own, even, weights)
        force_pinv(s.dp, s.ds, s.dw)
        s.est.wrench[:] = s.ds.F_pinv.T @ s.est.torque
        # the observer's model term for the coming period, on the new model
        s.ctl.acc[:] = est.state.acceleration(tau)
        change = before - est.torque  # what the estimate gave up to the model
        ts = s.ts
        if ts.has_tare[0]:  # the tare held it: it gives it up instead, no change
            ts.tare[:] -= change
        else:
            # the admittance sees the change fade in over _HANDOVER seconds: a step in its
            # input would step its acceleration (ΔF / M_d), and the torque with it
            ts.handover[:] = change
            ts.handover_left[0] = self._HANDOVER
        self._forget_weight()  # the model holds it now
        self._pinocchio()
        self._bind()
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
        if not self._started:
            raise NotResetError("controller")
        speed = float(np.abs(self._s.ds.v).max())
        if speed > self._REST_SPEED:
            raise NotAtRestError(speed, self._REST_SPEED)
        ts = self._s.ts
        ts.tare[:] = ts.torque_mean
        ts.has_tare[0] = 1
        self._forget_weight()  # the user's zero now
        return readonly(ts.tare.copy())

    def untare(self) -> None:
        """Forget the zero set by :meth:`tare` (or a weight held)."""
        self._s.ts.has_tare[0] = 0
        self._forget_weight()

    def _forget_weight(self) -> None:
        """No weight held; the watch starts again."""
        ws = self._s.ws
        ws.held[0] = 0
        ws.scalars[:] = ws.mean[:] = 0.0
        ws.torque[:] = self._s.est.torque

    @property
    def weight_held(self) -> bool:
        """Whether the weight watch has tared a weight (see ``weight_hold``)."""
        return bool(self._s.ws.held[0])

    def resume(self) -> None:
        """Leave the collision reflex: the reference follows :meth:`set_reference` again.

        The reference is at the pose where the reflex caught the hand; the
        target stays there until a new :meth:`set_reference`.
        """
        self._s.rs.flags[REFLEX] = 0


def _plain(x: Any, size: int) -> bool:
    """Whether ``x`` is ``None`` or a float vector of ``size`` (nothing to convert)."""
    return x is None or (type(x) is np.ndarray and x.shape == (size,) and x.dtype == _FLOAT)


def _copy(values: tuple[Any, ...], views: tuple[Any, ...]) -> None:
    """A record's values into its views in the buffers (field by field)."""
    for value, view in zip(values, views, strict=True):
        view[...] = value


_STATUSES: dict[int, Status] = {}


def _status(bits: int) -> Status:
    """``Status(bits)``, remembered (the enum's own constructor takes a microsecond)."""
    status = _STATUSES.get(bits)
    if status is None:
        status = _STATUSES[bits] = Status(bits)
    return status


def unsupported(controller: AdmittanceController) -> str | None:
    """Why ``controller`` cannot step compiled, or ``None`` if it can."""
    if not numba_available():
        return "numba is not installed"
    return None  # (a friction without a compiled form is refused when the model is set)
