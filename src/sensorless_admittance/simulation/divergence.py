"""Divergence detection: a run that has gone wrong stops with a message, not a normal log.

Finite numbers are not enough: a loop can saturate its torques for seconds, or
leave its commanded pose far behind, and still produce finite logs. The
:class:`DivergenceMonitor` watches each control step for

- a non-finite joint state;
- the torque saturated (clipped to the limits) for longer than ``saturation_time``;
- the end effector farther than ``max_tracking_error`` from the commanded position
  (or ``max_rotation_error`` from the commanded orientation);
- an external-torque estimate beyond ``max_torque_ratio`` times a joint's effort
  limit, more than any joint could hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validation import all_finite, positive_real
from ..controller import AdmittanceController, StepRecord
from ..exceptions import DivergenceError
from ..status import Status

_SATURATED = int(Status.TORQUE_SATURATED)


@dataclass(frozen=True)
class DivergenceMonitor:
    """Bounds beyond which a simulated run counts as diverged.

    Attributes:
        saturation_time: Longest stretch of saturated torque [s].
        max_tracking_error: Largest ``|p − p_c|`` [m].
        max_rotation_error: Largest angle between the actual and commanded orientation [rad].
        max_torque_ratio: Largest external-torque estimate, as a multiple of the effort limit.
    """

    saturation_time: float = 0.5
    max_tracking_error: float = 0.1
    max_rotation_error: float = 0.5
    max_torque_ratio: float = 10.0

    def __post_init__(self) -> None:
        for name in ("saturation_time", "max_tracking_error", "max_rotation_error"):
            positive_real(getattr(self, name), name)
        positive_real(self.max_torque_ratio, "max_torque_ratio")

    def check(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        position: np.ndarray,
        rotation: np.ndarray,
        controller: AdmittanceController,
        saturated_since: float | None,
    ) -> float | None:
        """Raise :class:`DivergenceError` if the step at ``t`` diverged.

        Returns the time the current stretch of saturation started (``None``
        when the torque is not saturated), to pass back at the next step.
        (A loop that checks every step is quicker with :meth:`watch`.)
        """
        watch = self.watch(controller)
        watch.saturated_since = saturated_since
        q, v, position, rotation = (np.asarray(x, dtype=float) for x in (q, v, position, rotation))
        watch.check(t, q, v, position, rotation)
        return watch.saturated_since

    def watch(self, controller: AdmittanceController) -> DivergenceWatch:
        """These bounds on one controller's run, for a check at every step."""
        return DivergenceWatch(self, controller)


_HINT = (
    "lower the inner-loop gains k1, k2 or the observer bandwidth, raise the "
    "admittance damping, or reduce the load (docs/tuning.md)"
)


class DivergenceWatch:
    """A :class:`DivergenceMonitor`'s bounds on one controller, checked step by step.

    What the bounds need of the controller (its task's linear rows, its
    effort limits) is read once; the stretch of saturation is kept here.

    Args:
        monitor: The bounds.
        controller: The controller whose steps are checked.
    """

    def __init__(self, monitor: DivergenceMonitor, controller: AdmittanceController):
        self.monitor = monitor
        self.controller = controller
        robot = controller.robot
        self.saturated_since: float | None = None  #: when the current stretch began [s]
        rows = robot.task.rows[robot.task.linear]  # the task's position rows
        self._linear: np.ndarray | slice | None = (
            None if rows.size == 0 else slice(None) if rows.size == 3 else rows.copy()
        )
        self._rotation = robot.task.has_rotation
        self._max_err2 = monitor.max_tracking_error**2
        # the angle of R R_cᵀ beyond the bound: its trace below 1 + 2 cos(bound)
        angle = monitor.max_rotation_error
        self._min_trace = 1.0 + 2.0 * math.cos(angle) if angle < math.pi else -math.inf
        effort = robot.effort_limits
        self._inv_effort = np.where(effort > 0, 1.0 / np.where(effort > 0, effort, 1.0), 0.0)

    def check(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        position: np.ndarray,
        rotation: np.ndarray,
        record: StepRecord | None = None,
    ) -> None:
        """Raise :class:`DivergenceError` if the step at ``t`` diverged.

        Args:
            t: Time of the step [s].
            q: The true joint positions.
            v: The true joint velocities.
            position: The true end-effector position.
            rotation: The true end-effector orientation.
            record: The controller's :meth:`~AdmittanceController.step_record`
                of the step, if the caller has it already.
        """
        monitor, ctrl = self.monitor, self.controller
        if not (all_finite(q) and all_finite(v)):
            raise DivergenceError(
                f"simulation diverged at t = {t:.4f} s: the joint state is not finite; {_HINT}",
                t,
                "joint state",
            )
        rec = ctrl.step_record() if record is None else record  # (copies nothing)
        if int(rec.status) & _SATURATED:  # (the enum's own & takes a microsecond)
            start = t if self.saturated_since is None else self.saturated_since
            self.saturated_since = start
            if t - start > monitor.saturation_time:
                raise DivergenceError(
                    f"simulation diverged at t = {t:.4f} s: the torque has been saturated "
                    f"since t = {start:.4f} s (more than {monitor.saturation_time:g} s); the "
                    f"task asks more than the joints can give: {_HINT}",
                    t,
                    "torque saturation",
                )
        else:
            self.saturated_since = None
        if self._linear is not None:
            d = (position - rec.commanded_position)[self._linear]
            err2 = float(d.dot(d))
            if err2 > self._max_err2:
                raise DivergenceError(
                    f"simulation diverged at t = {t:.4f} s: the end effector is "
                    f"{math.sqrt(err2):.3f} m from the commanded position (bound "
                    f"{monitor.max_tracking_error:g} m); {_HINT}",
                    t,
                    "tracking error",
                )
        if self._rotation:
            trace = float(rotation.ravel().dot(rec.commanded_rotation.ravel()))  # tr(R R_cᵀ)
            if trace < self._min_trace:
                angle = math.acos(min(max((trace - 1.0) / 2.0, -1.0), 1.0))
                raise DivergenceError(
                    f"simulation diverged at t = {t:.4f} s: the hand is turned {angle:.3f} rad "
                    f"from the commanded orientation (bound {monitor.max_rotation_error:g} "
                    f"rad); {_HINT}",
                    t,
                    "orientation error",
                )
        ratio = rec.torque * self._inv_effort
        bound = monitor.max_torque_ratio
        # |ratio|² ≤ bound² bounds every entry (and is quicker than a max); NaN goes on
        if not ratio.dot(ratio) <= bound * bound and np.any(np.abs(ratio) > bound):
            j = int(np.nanargmax(np.abs(ratio)))  # (a NaN entry is not the one beyond)
            raise DivergenceError(
                f"simulation diverged at t = {t:.4f} s: the external-torque estimate on joint "
                f"{ctrl.robot.joint_names[j]} is {rec.torque[j]:.3g} N·m, "
                f"{abs(ratio[j]):.1f} x its effort limit; {_HINT}",
                t,
                "estimate",
            )
