"""Ready-made set-ups: the paper's 2-DOF study and a Panda.

Shared by the examples, the tests and the benchmarks, so that all of them run
the same scenario with the same gains.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .controller import AdmittanceController
from .environments import Environment, StepForce
from .exceptions import ModelLoadError, ParameterError
from .observers import (
    ExtendedSlidingModeObserver,
    ExtendedStateObserver,
    MomentumObserver,
    NonlinearObserver,
    Observer,
)
from .robot import RobotModel
from .simulator import Simulator

OBSERVERS = ("proposed", "eso", "esmo", "momentum")
"""Names accepted by :func:`make_observer`."""

PAPER_OMEGA = 100.0  # [rad/s], all three observers
MOMENTUM_GAIN = 100.0  # [1/s], residual gain of the momentum observer (not in the paper)
PAPER_GAINS = {"mass": 2.0, "damping": 50.0, "stiffness": 1000.0, "k1": 200.0, "k2": 200.0}
PAPER_ESMO = {"eta": 2.0, "eps": 0.01}
PAPER_TARGET = (0.46, 0.15)  # end-effector (x, z) [m], near the paper's Fig. 4
PAPER_FORCE = (10.0, 0.0, 10.0)  # step force in x and z [N]: 0.01 m against K_d = 1000 N/m
PAPER_T_STEP = 0.2  # [s]
PAPER_DURATION = 1.0  # [s]

PANDA_Q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
"""The Panda's usual 'ready' configuration [rad]."""

PANDA_STIFFNESS = np.array([1000.0, 1000.0, 1000.0, 100.0, 100.0, 100.0])  # [N/m, N·m/rad]
PANDA_MASS = np.array([2.0, 2.0, 2.0, 0.1, 0.1, 0.1])  # [kg, kg·m²]
PANDA_DAMPING = 2.0 * np.sqrt(PANDA_STIFFNESS * PANDA_MASS)  # critical [N·s/m, N·m·s/rad]
PANDA_OMEGA = 250.0  # [rad/s]
PANDA_K = 300.0  # k1 = k2 [1/s]


def planar_urdf() -> Path:
    """Path of ``robots/planar_2dof.urdf`` in the project tree."""
    path = Path(__file__).resolve().parents[2] / "robots" / "planar_2dof.urdf"
    if not path.is_file():
        raise ModelLoadError(
            "robots/planar_2dof.urdf not found next to the package; install the project "
            "from its source tree (pip install -e .)",
            str(path),
        )
    return path


def make_observer(
    name: str, robot: RobotModel, omega: float, momentum_gain: float = MOMENTUM_GAIN
) -> Observer:
    """Build an observer by name (``proposed``, ``eso``, ``esmo``, ``momentum``).

    ``omega`` is the bandwidth of the proposed observer, the ESO and the ESMO
    (the ESMO with the paper's η = 2, ε = 0.01). The momentum observer takes
    its own residual gain ``momentum_gain`` [1/s]: with the finite-difference
    velocity it needs, K = 250 1/s made the Panda demo (k1 = k2 = 300) diverge
    when the arm started to move, K = 100 1/s did not.
    """
    if name in ("proposed", "nonlinear"):
        return NonlinearObserver(robot, omega)
    if name == "eso":
        return ExtendedStateObserver(robot, omega)
    if name == "esmo":
        return ExtendedSlidingModeObserver(robot, omega, **PAPER_ESMO)
    if name == "momentum":
        return MomentumObserver(robot, momentum_gain)
    raise ParameterError("observer", name, f"one of {OBSERVERS}")


@dataclass
class Scenario:
    """A robot, its controller and a simulator, ready to run.

    Attributes:
        robot: Robot model.
        controller: The controller.
        simulator: Simulator with the scenario's environment.
        q0: Initial configuration.
        duration: Suggested run length [s].
        t_step: Time of the force step [s] (``nan`` if none).
    """

    robot: RobotModel
    controller: AdmittanceController
    simulator: Simulator
    q0: np.ndarray
    duration: float
    t_step: float

    def run(self, duration: float | None = None, **kwargs):
        """Run the simulation; returns a :class:`~sensorless_admittance.SimulationLog`."""
        return self.simulator.run(
            self.duration if duration is None else duration, self.q0, **kwargs
        )


def planar_ik(x: float, z: float, l1: float = 0.3, l2: float = 0.3) -> np.ndarray:
    """Elbow-down inverse kinematics of the planar arm for tip ``(x, z)`` [m]."""
    c2 = (x * x + z * z - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if abs(c2) > 1:
        raise ParameterError("target", (x, z), "within reach of the arm")
    q2 = -np.arccos(c2)
    q1 = np.arctan2(z, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.array([q1, q2])


def paper_2dof(
    observer: str = "proposed", dt: float = 1e-3, omega: float = PAPER_OMEGA, **sim_kwargs
) -> Scenario:
    """The paper's Section IV: 2-DOF arm, constant reference, step force in x and z."""
    robot = RobotModel.from_urdf(planar_urdf(), "ee", axes=("x", "z"))
    ctrl = AdmittanceController(robot, make_observer(observer, robot, omega), dt=dt, **PAPER_GAINS)
    env = StepForce(PAPER_FORCE, time=PAPER_T_STEP)
    sim = Simulator(ctrl, env, **sim_kwargs)
    return Scenario(robot, ctrl, sim, planar_ik(*PAPER_TARGET), PAPER_DURATION, PAPER_T_STEP)


def panda_robot(axes=("x", "y", "z", "rx", "ry", "rz")) -> RobotModel:
    """The Panda from example-robot-data, fingers locked, task at ``panda_hand_tcp``."""
    return RobotModel.from_example_robot_data("panda", "panda_hand_tcp", axes=axes)


def default_controller(
    robot: RobotModel,
    observer: str = "proposed",
    dt: float = 1e-3,
    omega: float = PANDA_OMEGA,
    *,
    k: float = PANDA_K,
    stiffness: float = PANDA_STIFFNESS[0],
    rot_stiffness: float = PANDA_STIFFNESS[3],
    mass: float = PANDA_MASS[0],
    rot_mass: float = PANDA_MASS[3],
    momentum_gain: float = MOMENTUM_GAIN,
    torque_limits: object | None = None,
) -> AdmittanceController:
    """An admittance controller for any robot with critically damped task axes.

    Args:
        robot: Robot model (its axes select the gains).
        observer: Observer name (see :func:`make_observer`).
        dt: Control period [s].
        omega: Observer bandwidth [rad/s].
        k: Inner-loop gains ``k1 = k2`` [1/s].
        stiffness: Translational ``K_d`` [N/m].
        rot_stiffness: Rotational ``K_d`` [N·m/rad].
        mass: Translational ``M_d`` [kg].
        rot_mass: Rotational ``M_d`` [kg·m²].
        momentum_gain: Residual gain of the momentum observer [1/s].
        torque_limits: See :class:`AdmittanceController`.
    """
    rows = robot.task_rows
    K = np.where(rows < 3, stiffness, rot_stiffness).astype(float)
    M = np.where(rows < 3, mass, rot_mass).astype(float)
    return AdmittanceController(
        robot,
        make_observer(observer, robot, omega, momentum_gain),
        mass=M,
        damping=2.0 * np.sqrt(K * M),
        stiffness=K,
        k1=k,
        k2=k,
        dt=dt,
        torque_limits=torque_limits,
    )


def panda_controller(
    robot: RobotModel,
    observer: str = "proposed",
    dt: float = 1e-3,
    omega: float = PANDA_OMEGA,
    momentum_gain: float = MOMENTUM_GAIN,
) -> AdmittanceController:
    """A Panda admittance controller with the library's tuned Panda gains."""
    return default_controller(robot, observer, dt, omega, momentum_gain=momentum_gain)


def panda_push(
    observer: str = "proposed",
    force=(10.0, 0.0, 0.0),
    t_step: float = 0.2,
    environment: Environment | None = None,
    dt: float = 1e-3,
    **sim_kwargs,
) -> Scenario:
    """The Panda holding its pose while a step force pushes the hand."""
    robot = panda_robot()
    ctrl = panda_controller(robot, observer, dt)
    env = environment if environment is not None else StepForce(force, time=t_step)
    return Scenario(robot, ctrl, Simulator(ctrl, env, **sim_kwargs), PANDA_Q0.copy(), 1.0, t_step)
