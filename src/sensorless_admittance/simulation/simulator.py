r"""Closed-loop simulation: a controller, a simulated arm, its encoders.

The controller runs every ``controller.dt``; the plant integrates the rigid-body
dynamics (:class:`~sensorless_admittance.simulation.Plant`, RK4 at
``plant_dt``, an integer divisor of the period) with zero-order hold on the
torque. The controller sees only what the encoders report
(:class:`~sensorless_admittance.simulation.Encoder`).
"""

from __future__ import annotations

from collections.abc import Callable

from numpy.typing import ArrayLike

from .._validation import positive_real
from ..controller import AdmittanceController
from ..exceptions import ParameterError
from ..hardware.interface import Drives
from ..loop import ReferenceFn, StepCallback, run
from ..robot import RobotModel
from .divergence import DivergenceMonitor
from .environments import Environment
from .log import SimulationLog
from .mujoco_plant import MujocoPlant
from .plant import Encoder, Plant
from .simulated_robot import PeriodFn, SimulatedRobot

__all__ = ["ReferenceFn", "Simulator", "StepCallback"]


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
        drives: What the simulated drives add to the torque sent
            (:class:`~sensorless_admittance.hardware.Drives`; ``GRAVITY``: the
            plant's gravity, as a Franka's drives do; the loop sends less).
        period: Optional ``period(k)``, the length of the k-th period [s]: a
            loop's jitter and missed cycles, which the controller measures.
            Default: every period ``controller.dt``.

    The loop is :func:`sensorless_admittance.run`, the one that drives a real
    robot, with the plant behind a
    :class:`~sensorless_admittance.simulation.SimulatedRobot`.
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
        drives: Drives = Drives.NOTHING,
        period: PeriodFn | None = None,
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
        self.drives = drives
        self.period = period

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
        robot = SimulatedRobot(
            self.plant, self.controller.dt, q0, v0, substeps=self.substeps,
            encoder=self.encoder, delay=self.delay, drives=self.drives, period=self.period,
        )  # fmt: skip
        info = {"plant_dt": self.plant_dt}
        return run(self.controller, robot, duration, reference=reference, progress=progress,
                   callback=callback, divergence=self.divergence, info=info)  # fmt: skip
