r"""Closed-loop simulation: a controller, a simulated arm, its encoders.

The controller runs every ``controller.dt``; the plant integrates the rigid-body
dynamics (:class:`~sensorless_admittance.simulation.Plant`, RK4 at
``plant_dt``, an integer divisor of the period) with zero-order hold on the
torque. The controller sees only what the encoders report
(:class:`~sensorless_admittance.simulation.Encoder`).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import all_finite, positive_real
from ..controller import AdmittanceController
from ..exceptions import DivergenceError, ParameterError, SimulationInterrupted
from ..robot import RobotModel
from .divergence import DivergenceMonitor
from .environments import Environment
from .log import SimulationLog
from .mujoco_plant import MujocoPlant
from .plant import Encoder, Plant

__all__ = ["ReferenceFn", "Simulator", "StepCallback"]

ReferenceFn = Callable[[float], dict[str, Any]]
"""``reference(t)`` returns keyword arguments of ``AdmittanceController.set_reference``."""

StepCallback = Callable[[float, np.ndarray, np.ndarray, AdmittanceController], None]
"""``callback(t, q, wrench, controller)``, called after every control step."""


class Simulator:
    """Closes the loop between a controller and a simulated robot (:class:`Plant`).

    Args:
        controller: The controller; its robot model is also the plant model
            unless ``plant`` is given (a separate model for mismatch studies).
        environment: What pushes on the end effector (default: nothing).
        plant_dt: RK4 step [s]; default ``controller.dt / substeps``.
        substeps: RK4 steps per control period (instead of ``plant_dt``);
            default 10. Fewer are faster and less exact: on the Panda contact
            demo one step per period stays within 3e-6 rad of ten (docs/speed.md).
        encoder_noise: Standard deviation of Gaussian noise on q [rad].
        encoder_resolution: Quantisation step of q [rad]; 0 for none.
        seed: Seed of the noise generator.
        plant: Optional robot model for the plant.
        delay: Actuation delay in control periods: the torque computed at
            step k is applied over period k + delay (the controller does not
            know; real drives and field buses add one to three periods).
        divergence: When a run counts as diverged (:class:`DivergenceMonitor`);
            ``None`` stops only on non-finite numbers.
        engine: ``"pinocchio"`` (the library's RK4 plant, default),
            ``"mujoco"`` (:class:`~sensorless_admittance.simulation.mujoco_plant.MujocoPlant`:
            the same robot integrated by MuJoCo; needs the ``mujoco`` extra), or
            a plant set up by the caller: a ``MujocoPlant`` (with a table to
            touch) or a :class:`Plant` (``Plant(robot, compiled=False)``: the
            Python reference instead of the compiled kernels).
    """

    def __init__(
        self,
        controller: AdmittanceController,
        environment: Environment | None = None,
        *,
        plant_dt: float | None = None,
        substeps: int | None = None,
        encoder_noise: float = 0.0,
        encoder_resolution: float = 0.0,
        seed: int | None = 0,
        plant: RobotModel | None = None,
        delay: int = 0,
        divergence: DivergenceMonitor | None = DivergenceMonitor(),  # noqa: B008 - frozen
        engine: str | MujocoPlant | Plant = "pinocchio",
    ):
        self.controller = controller
        robot = controller.robot
        plant_robot = plant if plant is not None else robot
        if plant_robot.nv != robot.nv:
            raise ParameterError("plant", plant_robot, f"a model with nv={robot.nv}")
        dt = controller.dt
        if substeps is not None:
            if plant_dt is not None:
                raise ParameterError("substeps", substeps, "not given with plant_dt")
            if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
                raise ParameterError("substeps", substeps, "a whole number >= 1")
            plant_dt = dt / substeps
        plant_dt = dt / 10 if plant_dt is None else positive_real(plant_dt, "plant_dt")
        ratio = dt / plant_dt
        self.substeps = int(round(ratio))
        if self.substeps < 1 or abs(ratio - self.substeps) > 1e-9 * ratio:
            raise ParameterError("plant_dt", plant_dt, f"a divisor of the control period {dt}")
        self.plant_dt = dt / self.substeps
        if engine == "pinocchio":
            self.plant: Plant | MujocoPlant = Plant(plant_robot, environment)
        elif engine == "mujoco":
            self.plant = MujocoPlant(plant_robot, environment, timestep=self.plant_dt)
        elif isinstance(engine, MujocoPlant):  # a MuJoCo plant set up by the caller (a table)
            if abs(engine.timestep - self.plant_dt) > 1e-12 * self.plant_dt:
                raise ParameterError("plant_dt", plant_dt, f"the MuJoCo plant's {engine.timestep}")
            if environment is not None:
                engine.environment = environment
            self.plant = engine
        elif isinstance(engine, Plant):  # the library's plant set up by the caller
            if plant is not None:
                raise ParameterError("plant", plant, "not given with a Plant as engine")
            if engine.robot.nv != robot.nv:
                raise ParameterError("engine", engine, f"a plant of a model with nv={robot.nv}")
            if environment is not None:
                engine.environment = environment
            self.plant = engine
        else:
            raise ParameterError(
                "engine", engine, '"pinocchio", "mujoco", a MujocoPlant or a Plant'
            )
        self.engine = (
            engine
            if isinstance(engine, str)
            else ("mujoco" if isinstance(engine, MujocoPlant) else "pinocchio")
        )
        self.encoder = Encoder(encoder_noise, encoder_resolution, seed)
        if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
            raise ParameterError("delay", delay, "a whole number of periods >= 0")
        self.delay = delay
        self.divergence = divergence

    def measure(self, q: np.ndarray) -> np.ndarray:
        """What the encoders report for the true position ``q``."""
        return self.encoder.measure(q)

    def run(
        self,
        duration: float,
        q0: ArrayLike,
        v0: ArrayLike | None = None,
        *,
        reference: ReferenceFn | None = None,
        progress: Callable[[float], None] | None = None,
        callback: StepCallback | None = None,
    ) -> SimulationLog:
        """Simulate ``duration`` seconds from ``(q0, v0)``.

        The controller is reset with the first measurement and a zero velocity
        estimate (it never sees ``v0``).

        Args:
            duration: Simulated time [s].
            q0: Initial joint positions.
            v0: Initial joint velocities (default zero).
            reference: Optional ``reference(t) -> dict`` of
                :meth:`AdmittanceController.set_reference` arguments, called
                before every step; default: hold the initial pose.
            progress: Optional callback with the fraction done, called about
                100 times.
            callback: Optional ``callback(t, q, wrench, controller)`` after every
                control step, with the true joint positions and environment
                wrench (e.g. to update a live viewer).

        Raises:
            DivergenceError: The run diverged (see :class:`DivergenceMonitor`); its
                ``log`` attribute holds the run up to then.
            SimulationInterrupted: Ctrl-C (a ``KeyboardInterrupt``), with the run so far.
        """
        ctrl, robot, plant = self.controller, self.controller.robot, self.plant
        duration = positive_real(duration, "duration")
        q = robot.check_q(q0, "q0")
        v = np.zeros(robot.nv) if v0 is None else robot.check_v(v0, "v0")
        dt = ctrl.dt
        n_steps = int(round(duration / dt)) + 1
        info = {
            "observer": type(ctrl.observer).__name__,
            "dt": dt,
            "plant_dt": self.plant_dt,
        }
        log = SimulationLog.for_robot(n_steps, robot, info)
        every = max(1, n_steps // 100)
        pending: deque[np.ndarray] = deque()  # torques computed, not yet applied
        watch = None if self.divergence is None else self.divergence.watch(ctrl)
        measure, clock, h, substeps = self.measure, time.perf_counter, self.plant_dt, self.substeps
        # (the loop's methods, looked up once: a simulated step costs tens of microseconds;
        # not ctrl.step, which a compiled controller replaces when its model changes)
        set_reference, step_record = ctrl.set_reference, ctrl.step_record
        ee_motion, plant_wrench, integrate = plant.ee_motion, plant.wrench, plant.integrate
        record_step, push, pop = log.record_step, pending.append, pending.popleft
        k = 0
        try:
            for k in range(n_steps):
                t = k * dt
                q_meas = measure(q)
                if k == 0:
                    t0 = clock()
                    ctrl.reset(q_meas)
                    if reference is not None:
                        set_reference(**reference(t))
                    elapsed = clock() - t0
                else:
                    if reference is not None:
                        set_reference(**reference(t))
                    t0 = clock()
                    ctrl.step(q_meas)
                    elapsed = clock() - t0
                motion = ee_motion(q, v)
                wrench = plant_wrench(t, q, v)  # the true one (MuJoCo: its contacts too)
                rec = step_record()
                record_step(k, t, q, v, q_meas, motion, wrench, rec, elapsed)
                if watch is not None:
                    try:
                        watch.check(t, q, v, motion.position, motion.rotation, rec)
                    except DivergenceError as exc:
                        exc.log = log.head(k + 1)
                        raise
                if callback is not None:
                    callback(t, q, log.wrench[k], ctrl)
                if progress is not None and k % every == 0:
                    progress(k / n_steps)
                if k == n_steps - 1:
                    break
                tau = ctrl.tau  # (a copy: what the callback, if any, left)
                push(tau)
                if k == 0:  # the drives hold the first torque until the delayed ones arrive
                    pending.extend([tau] * self.delay)
                q, v = integrate(t, q, v, pop(), h, substeps)
                if not (all_finite(q) and all_finite(v)):
                    error = DivergenceError(
                        f"simulation diverged at t = {t:.4f} s (non-finite joint state)",
                        t,
                        "joint state",
                    )
                    error.log = log.head(k + 1)
                    raise error
        except KeyboardInterrupt:
            raise SimulationInterrupted(k * dt, log.head(k)) from None  # rows < k are whole
        if progress is not None:
            progress(1.0)
        return log
