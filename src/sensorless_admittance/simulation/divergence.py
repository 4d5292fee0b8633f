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

from dataclasses import dataclass

import numpy as np

from .._validation import positive_real
from ..controller import AdmittanceController
from ..exceptions import DivergenceError
from ..status import Status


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
        """
        hint = (
            "lower the inner-loop gains k1, k2 or the observer bandwidth, raise the "
            "admittance damping, or reduce the load (docs/tuning.md)"
        )
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise DivergenceError(
                f"simulation diverged at t = {t:.4f} s: the joint state is not finite; {hint}",
                t,
                "joint state",
            )
        rec = controller.step_record()  # (no copy of a compiled controller's state)
        if rec.status & Status.TORQUE_SATURATED:
            start = t if saturated_since is None else saturated_since
            if t - start > self.saturation_time:
                raise DivergenceError(
                    f"simulation diverged at t = {t:.4f} s: the torque has been saturated "
                    f"since t = {start:.4f} s (more than {self.saturation_time:g} s); the task "
                    f"asks more than the joints can give: {hint}",
                    t,
                    "torque saturation",
                )
        else:
            start = None
        rows = controller.robot.task.linear
        lin = controller.robot.task.rows[rows]
        err = float(np.linalg.norm((position - rec.commanded_position)[lin])) if lin.size else 0.0
        if err > self.max_tracking_error:
            raise DivergenceError(
                f"simulation diverged at t = {t:.4f} s: the end effector is {err:.3f} m from "
                f"the commanded position (bound {self.max_tracking_error:g} m); {hint}",
                t,
                "tracking error",
            )
        if controller.robot.task.has_rotation:
            rel = rotation @ rec.commanded_rotation.T
            angle = float(np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0)))
            if angle > self.max_rotation_error:
                raise DivergenceError(
                    f"simulation diverged at t = {t:.4f} s: the hand is turned {angle:.3f} rad "
                    f"from the commanded orientation (bound {self.max_rotation_error:g} rad); "
                    f"{hint}",
                    t,
                    "orientation error",
                )
        effort = controller.robot.effort_limits
        torque = rec.torque
        ratio = np.abs(torque) / np.where(effort > 0, effort, np.inf)
        if np.any(ratio > self.max_torque_ratio):
            j = int(np.argmax(ratio))
            raise DivergenceError(
                f"simulation diverged at t = {t:.4f} s: the external-torque estimate on joint "
                f"{controller.robot.joint_names[j]} is {torque[j]:.3g} N·m, "
                f"{ratio[j]:.1f} x its effort limit; {hint}",
                t,
                "estimate",
            )
        return start
