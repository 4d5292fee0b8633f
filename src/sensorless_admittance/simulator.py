r"""Closed-loop simulation: Pinocchio forward dynamics, environment, controller.

The plant integrates

.. math:: M(q)\ddot q + C(q,\dot q)\dot q + G(q) = u + J_6(q)^T w_{env}

with classical fixed-step RK4 at ``plant_dt`` (the environment wrench is
evaluated at every RK4 stage). The controller runs every ``controller.dt``
(an integer multiple of ``plant_dt``) with zero-order hold on its torque and
sees only the measured joint positions: the true position plus optional
seeded Gaussian encoder noise, then quantised to the encoder resolution.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ._validation import positive_real
from .controller import AdmittanceController
from .environments import Environment, NoContact
from .exceptions import ParameterError
from .robot import AXIS_NAMES, RobotModel


@dataclass
class SimulationLog:
    """Arrays recorded at every control step (N samples).

    Attributes:
        t: Time (N,) [s].
        q: True joint positions (N, nq).
        q_measured: Positions the controller saw (N, nq).
        v: True joint velocities (N, nv).
        v_est: Observer velocity estimate (N, nv).
        wrench: True environment wrench, 6D world axes at the end effector (N, 6).
        wrench_est: Estimated task wrench in axis order (N, m).
        tau: Torque computed at the step, applied over the next period (N, nv).
        position, rotation: Actual end-effector pose (N, 3), (N, 3, 3).
        commanded_position, commanded_rotation: ``x_c`` (N, 3), (N, 3, 3).
        reference_position, reference_rotation: ``x_d`` (N, 3), (N, 3, 3).
        displacement: Admittance displacement ``e = x_c − x_d`` (N, m).
        step_time: Wall-clock time of each controller step (N,) [s].
        axes: Task axes.
        info: Free-form metadata (observer name, gains, ...).
    """

    t: np.ndarray
    q: np.ndarray
    q_measured: np.ndarray
    v: np.ndarray
    v_est: np.ndarray
    wrench: np.ndarray
    wrench_est: np.ndarray
    tau: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    commanded_position: np.ndarray
    commanded_rotation: np.ndarray
    reference_position: np.ndarray
    reference_rotation: np.ndarray
    displacement: np.ndarray
    step_time: np.ndarray
    axes: tuple[str, ...]
    info: dict = field(default_factory=dict)

    @property
    def task_rows(self) -> np.ndarray:
        """Rows of the 6D quantities that form the task."""
        return np.array([AXIS_NAMES.index(a) for a in self.axes])

    @property
    def wrench_task(self) -> np.ndarray:
        """True wrench in task-axis order (N, m)."""
        return self.wrench[:, self.task_rows]

    def orientation_error(self, target: str = "reference") -> np.ndarray:
        """Angle between the actual and the reference (or commanded) orientation (N,) [rad]."""
        other = self.reference_rotation if target == "reference" else self.commanded_rotation
        rel = np.einsum("nij,nkj->nik", self.rotation, other)
        cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
        return np.arccos(cos)

    def window(self, t0: float = 0.0, t1: float = float("inf")) -> SimulationLog:
        """The samples with ``t0 <= t <= t1`` as a new log (arrays copied)."""
        keep = (self.t >= t0) & (self.t <= t1)
        arrays = {
            f.name: getattr(self, f.name)[keep].copy()
            for f in fields(self)
            if f.name not in ("axes", "info")
        }
        return SimulationLog(**arrays, axes=self.axes, info=dict(self.info))

    def save(self, path: str | Path) -> Path:
        """Write the log to a ``.npz`` file; return its path."""
        path = Path(path)
        arrays = {
            f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("axes", "info")
        }
        arrays["axes"] = np.array(self.axes)
        arrays["info_keys"] = np.array(list(self.info.keys()), dtype=str)
        arrays["info_values"] = np.array([str(v) for v in self.info.values()], dtype=str)
        np.savez_compressed(path, **arrays)
        return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> SimulationLog:
        """Read a log written by :meth:`save` (``info`` values come back as strings)."""
        with np.load(Path(path), allow_pickle=False) as z:
            kwargs = {f.name: z[f.name] for f in fields(cls) if f.name not in ("axes", "info")}
            axes = tuple(str(a) for a in z["axes"])
            info = dict(
                zip(
                    (str(k) for k in z["info_keys"]),
                    (str(v) for v in z["info_values"]),
                    strict=True,
                )
            )
        return cls(**kwargs, axes=axes, info=info)


class Plant:
    """Rigid-body plant with an environment, integrated with classical RK4.

    Args:
        robot: Robot model of the plant (its own ``pin.Data`` is used).
        environment: What pushes on the end effector.
    """

    def __init__(self, robot: RobotModel, environment: Environment | None = None):
        self.robot = robot
        self.environment = environment if environment is not None else NoContact()

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``q̈`` under ``tau`` and the environment wrench at time ``t``."""
        pos, rot, twist = self.robot.ee_motion(q, v)
        w = self.environment.wrench(t, pos, rot, twist)
        return self.robot.forward_dynamics_unchecked(q, v, tau, w)

    def wrench(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Environment wrench (6,) at the current state [N, N·m]."""
        pos, rot, twist = self.robot.ee_motion(q, v)
        return self.environment.wrench(t, pos, rot, twist)

    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One RK4 step of length ``h`` with ``tau`` held; returns ``(q, v)`` at ``t + h``."""
        acc = self.acceleration
        a1 = acc(t, q, v, tau)
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
        a2 = acc(t + 0.5 * h, q2, v2, tau)
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
        a3 = acc(t + 0.5 * h, q3, v3, tau)
        q4, v4 = q + h * v3, v + h * a3
        a4 = acc(t + h, q4, v4, tau)
        return (
            q + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4),
            v + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4),
        )


ReferenceFn = Callable[[float], dict]
"""``reference(t)`` returns keyword arguments of ``AdmittanceController.set_reference``."""


class Simulator:
    """Closes the loop between a controller and a simulated robot (:class:`Plant`).

    Args:
        controller: The controller; its robot model is also the plant model
            unless ``plant`` is given (a separate model for mismatch studies).
        environment: What pushes on the end effector (default: nothing).
        plant_dt: RK4 step [s]; default ``controller.dt / 10``.
        encoder_noise: Standard deviation of Gaussian noise on q [rad].
        encoder_resolution: Quantisation step of q [rad]; 0 for none.
        seed: Seed of the noise generator.
        plant: Optional robot model for the plant.
    """

    def __init__(
        self,
        controller: AdmittanceController,
        environment: Environment | None = None,
        *,
        plant_dt: float | None = None,
        encoder_noise: float = 0.0,
        encoder_resolution: float = 0.0,
        seed: int | None = 0,
        plant: RobotModel | None = None,
    ):
        self.controller = controller
        robot = controller.robot
        plant_robot = plant if plant is not None else robot.copy()
        if plant_robot.nv != robot.nv:
            raise ParameterError("plant", plant_robot, f"a model with nv={robot.nv}")
        self.plant = Plant(plant_robot, environment)
        dt = controller.dt
        plant_dt = dt / 10 if plant_dt is None else positive_real(plant_dt, "plant_dt")
        ratio = dt / plant_dt
        self.substeps = int(round(ratio))
        if self.substeps < 1 or abs(ratio - self.substeps) > 1e-9 * ratio:
            raise ParameterError("plant_dt", plant_dt, f"a divisor of the control period {dt}")
        self.plant_dt = dt / self.substeps
        self.encoder_noise = positive_real(encoder_noise, "encoder_noise", allow_zero=True)
        self.encoder_resolution = positive_real(
            encoder_resolution, "encoder_resolution", allow_zero=True
        )
        self._rng = np.random.default_rng(seed)

    def measure(self, q: np.ndarray) -> np.ndarray:
        """What the encoders report for the true position ``q``."""
        out = q
        if self.encoder_noise > 0:
            out = out + self._rng.normal(0.0, self.encoder_noise, q.shape)
        if self.encoder_resolution > 0:
            out = np.round(out / self.encoder_resolution) * self.encoder_resolution
        return out

    def run(
        self,
        duration: float,
        q0: object,
        v0: object | None = None,
        *,
        reference: ReferenceFn | None = None,
        progress: Callable[[float], None] | None = None,
        callback: Callable[[float, np.ndarray, np.ndarray, AdmittanceController], None]
        | None = None,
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
        """
        ctrl, robot = self.controller, self.controller.robot
        duration = positive_real(duration, "duration")
        q = robot.check_q(q0, "q0")
        v = np.zeros(robot.nv) if v0 is None else robot.check_v(v0, "v0")
        dt = ctrl.dt
        n_steps = int(round(duration / dt)) + 1
        m = robot.task_dim
        log = {
            "t": np.zeros(n_steps),
            "q": np.zeros((n_steps, robot.nq)),
            "q_measured": np.zeros((n_steps, robot.nq)),
            "v": np.zeros((n_steps, robot.nv)),
            "v_est": np.zeros((n_steps, robot.nv)),
            "wrench": np.zeros((n_steps, 6)),
            "wrench_est": np.zeros((n_steps, m)),
            "tau": np.zeros((n_steps, robot.nv)),
            "position": np.zeros((n_steps, 3)),
            "rotation": np.zeros((n_steps, 3, 3)),
            "commanded_position": np.zeros((n_steps, 3)),
            "commanded_rotation": np.zeros((n_steps, 3, 3)),
            "reference_position": np.zeros((n_steps, 3)),
            "reference_rotation": np.zeros((n_steps, 3, 3)),
            "displacement": np.zeros((n_steps, m)),
            "step_time": np.zeros(n_steps),
        }
        every = max(1, n_steps // 100)
        tau = None
        for k in range(n_steps):
            t = k * dt
            q_meas = self.measure(q)
            if k == 0:
                t0 = time.perf_counter()
                tau = ctrl.reset(q_meas)
                if reference is not None:
                    ctrl.set_reference(**reference(t))
                elapsed = time.perf_counter() - t0
            else:
                if reference is not None:
                    ctrl.set_reference(**reference(t))
                t0 = time.perf_counter()
                tau = ctrl.step(q_meas)
                elapsed = time.perf_counter() - t0
            pos, rot, twist = self.plant.robot.ee_motion(q, v)
            est, cmd, ref = ctrl.estimate, ctrl.commanded, ctrl.reference
            log["t"][k] = t
            log["q"][k] = q
            log["q_measured"][k] = q_meas
            log["v"][k] = v
            log["v_est"][k] = est.velocity
            log["wrench"][k] = self.plant.environment.wrench(t, pos, rot, twist)
            log["wrench_est"][k] = est.wrench
            log["tau"][k] = tau
            log["position"][k] = pos
            log["rotation"][k] = rot
            log["commanded_position"][k] = cmd.position
            log["commanded_rotation"][k] = cmd.rotation
            log["reference_position"][k] = ref.position
            log["reference_rotation"][k] = ref.rotation
            log["displacement"][k] = ctrl.admittance.displacement
            log["step_time"][k] = elapsed
            if callback is not None:
                callback(t, q, log["wrench"][k], ctrl)
            if progress is not None and k % every == 0:
                progress(k / n_steps)
            if k == n_steps - 1:
                break
            for j in range(self.substeps):
                q, v = self.plant.step(t + j * self.plant_dt, q, v, tau, self.plant_dt)
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
                raise FloatingPointError(f"simulation diverged at t = {t:.4f} s")
        if progress is not None:
            progress(1.0)
        info = {
            "observer": type(ctrl.observer).__name__,
            "dt": dt,
            "plant_dt": self.plant_dt,
            "robot": repr(robot),
        }
        return SimulationLog(**log, axes=robot.axes, info=info)
