"""A simulated arm behind the robot interface: plant, encoders, drives, clock."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import all_finite, positive_real
from ..exceptions import DivergenceError, ParameterError
from ..hardware.interface import Drives, Reading, Truth
from .mujoco_plant import MujocoPlant
from .plant import Encoder, Plant

__all__ = ["PeriodFn", "SimulatedRobot"]

PeriodFn = Callable[[int], float]
"""``period(k)``: the length of the k-th period [s] (k = 0 the first), a loop's timing."""


class SimulatedRobot:
    """A plant behind the robot interface (:class:`~sensorless_admittance.hardware.RobotInterface`).

    Each :meth:`read` integrates the plant over one period under the torque
    the drives apply (the last one written, ``delay`` periods late, plus
    what the drives add), then returns what the encoders report with the
    simulated clock's time stamp.

    Args:
        plant: The simulated arm (:class:`Plant` or :class:`MujocoPlant`).
        dt: Nominal period [s].
        q0: Initial joint positions.
        v0: Initial joint velocities (default zero): an arm already moving.
        substeps: Integration steps per nominal period (a longer period takes
            proportionally more, of the same length or shorter).
        encoder: What the encoders report (default: the true positions).
        delay: Actuation delay in periods (see :class:`Simulator`).
        drives: What the simulated drives add to the torque written:
            ``Drives.GRAVITY`` adds the plant's own gravity torque, as a Franka's do.
        period: Optional ``period(k)``: the length of each period [s] (jitter,
            missed cycles); default always ``dt``.
    """

    def __init__(
        self,
        plant: Plant | MujocoPlant,
        dt: float,
        q0: ArrayLike,
        v0: ArrayLike | None = None,
        *,
        substeps: int = 10,
        encoder: Encoder | None = None,
        delay: int = 0,
        drives: Drives = Drives.NOTHING,
        period: PeriodFn | None = None,
    ):
        self.plant = plant
        robot = plant.robot
        self.dt = positive_real(dt, "dt")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ParameterError("substeps", substeps, "a whole number >= 1")
        self.substeps = substeps
        self._h = self.dt / substeps
        if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
            raise ParameterError("delay", delay, "a whole number of periods >= 0")
        self.delay = delay
        if drives is Drives.GRAVITY_AND_FRICTION:
            raise ParameterError("drives", drives, "Drives.NOTHING or Drives.GRAVITY")
        if not isinstance(drives, Drives):
            raise ParameterError("drives", drives, "a Drives")
        self.drives: Drives = drives
        self.encoder = Encoder() if encoder is None else encoder
        self.period = period
        self._q = robot.check_q(q0, "q0").copy()
        self._v = np.zeros(robot.nv) if v0 is None else robot.check_v(v0, "v0").copy()
        self._data = robot.model.createData()
        self._pending: deque[np.ndarray] = deque()
        self._k = 0
        self._t = 0.0
        self._zero = np.zeros(robot.nv)
        self.stopped = False

    # ---------------------------------------------------------- the interface
    def start(self) -> Reading:
        """The first reading, at time 0."""
        self._k, self._t, self.stopped = 0, 0.0, False
        self._pending.clear()
        return Reading(0.0, self.encoder.measure(self._q))

    def write(self, tau: np.ndarray) -> None:
        """The torque for the coming period (the first is held until delayed ones arrive)."""
        tau = np.array(tau)  # (the loop's may be a view of the controller's)
        if not self._pending and self._k == 0:
            self._pending.extend([tau] * self.delay)
        self._pending.append(tau)

    def read(self) -> Reading:
        """One period of the plant, then the encoders.

        Raises:
            DivergenceError: The plant's state is no longer finite.
        """
        tau = self._pending.popleft() if self._pending else self._zero
        if self.drives is Drives.GRAVITY:
            tau = tau + self._gravity(self._q)
        k, t = self._k, self._t
        if self.period is None:
            length, steps, h = self.dt, self.substeps, self._h
        else:
            length = positive_real(self.period(k), "period")
            steps = max(1, round(length / self._h))
            h = length / steps
            if isinstance(self.plant, MujocoPlant) and abs(h - self._h) > 1e-9 * self._h:
                raise ParameterError(
                    "period", length, f"a whole number of the MuJoCo plant's {self._h:g} s steps"
                )
        q, v = self.plant.integrate(t, self._q, self._v, tau, h, steps)
        if not (all_finite(q) and all_finite(v)):
            raise DivergenceError(
                f"simulation diverged at t = {t:.4f} s (non-finite joint state)", t, "joint state"
            )
        self._q, self._v = q, v
        self._k = k + 1
        # the clock: whole periods as k·dt (the sums of a fixed period drift)
        self._t = self._k * self.dt if self.period is None else t + length
        return Reading(self._t, self.encoder.measure(q))

    def added(self, reading: Reading) -> np.ndarray:
        """The plant's own gravity torque at its state for ``Drives.GRAVITY``, else zeros."""
        if self.drives is Drives.GRAVITY:
            return self._gravity(self._q)
        return self._zero

    def stop(self) -> None:
        """Record the stop (the simulated arm has no brakes: a run ends with it)."""
        self.stopped = True

    def truth(self) -> Truth:
        """The plant's state, its hand's pose and the environment's wrench now."""
        q, v = self._q, self._v
        motion = self.plant.ee_motion(q, v)
        return Truth(q, v, motion.position, motion.rotation, self.plant.wrench(self._t, q, v))

    # ------------------------------------------------------------------ more
    @property
    def q(self) -> np.ndarray:
        """The true joint positions now."""
        return self._q.copy()

    @property
    def v(self) -> np.ndarray:
        """The true joint velocities now."""
        return self._v.copy()

    def _gravity(self, q: np.ndarray) -> np.ndarray:
        return pin.computeGeneralizedGravity(self.plant.robot.model, self._data, q).copy()
