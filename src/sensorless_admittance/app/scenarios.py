"""Ready-made scenarios: the paper's 2-DOF study, a Panda push, and the contact demo.

Shared by the examples, the command line, the tests and the benchmarks, so
that all of them run the same set-up with the same gains.

The contact demo's phases, as fractions of the duration (6 s by default):

======================  ==========  =============================================
phase                   share       what happens
======================  ==========  =============================================
hold                    0 – 8 %     stand still at the start pose
free motion             8 – 25 %    move 5 cm sideways and 5 cm down, no contact
approach                25 – 38 %   move down through the table surface (4 cm
                                    below), stopping 1 cm under it
contact                 38 – 50 %   rest on the table: ``p_c − p_d = K_d⁻¹ F``
push                    50 – 70 %   a scripted push from the side
contact again           70 – 78 %   rest on the table
release                 78 – 92 %   move back up 6 cm, leaving the table
hold free               92 – 100 %  stand still in free space
======================  ==========  =============================================
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import positive_real
from ..controller import AdmittanceController
from ..exceptions import ParameterError
from ..observers import NonlinearObserver, Observer, make_observer
from ..robot import RobotModel
from ..robot_data import planar_2dof_urdf
from ..simulation import (
    Environment,
    NoContact,
    ScriptedPush,
    SimulationLog,
    Simulator,
    SpringDamperPlane,
    StepForce,
)
from ..stability import ContactStability
from ..task import LINEAR_AXES

PAPER_OMEGA = 100.0  # [rad/s], all three observers
MOMENTUM_GAIN = 100.0  # [1/s], residual gain of the momentum observer (not in the paper)
PAPER_GAINS: dict[str, Any] = {
    "mass": 2.0,
    "damping": 50.0,
    "stiffness": 1000.0,
    "k1": 200.0,
    "k2": 200.0,
}
PAPER_TARGET = (0.46, 0.15)  # end-effector (x, z) [m], near the paper's Fig. 4
PAPER_FORCE = (10.0, 0.0, 10.0)  # step force in x and z [N]: 0.01 m against K_d = 1000 N/m
PAPER_T_STEP = 0.2  # [s]
PAPER_DURATION = 1.0  # [s]

PANDA_Q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
"""The Panda's usual 'ready' configuration [rad]."""

PANDA_STIFFNESS = np.array([1000.0, 1000.0, 1000.0, 100.0, 100.0, 100.0])  # [N/m, N·m/rad]
PANDA_MASS = np.array([2.0, 2.0, 2.0, 0.1, 0.1, 0.1])  # [kg, kg·m²]
PANDA_DAMPING_RATIO = 2.0
"""Translational damping ratio of the Panda presets: at 1 (critical) the hand pressed on a
wall of 1e5 N/m limit-cycles at 30 N peak to peak, 1e6 N/m at 92 N; at 2 neither does
(benchmarks/margins.py). The price: the hand yields more slowly in free space."""
PANDA_DAMPING = np.where(np.arange(6) < 3, 2.0 * PANDA_DAMPING_RATIO, 2.0) * np.sqrt(
    PANDA_STIFFNESS * PANDA_MASS
)  # [N·s/m, N·m·s/rad]: ratio 2 on translation, critical on rotation
PANDA_OMEGA = 250.0  # [rad/s]
# [rad/s], the Kalman observer's poles (its own, as the momentum observer has its gain):
# its estimate rises in 7.9 ms where the proposed observer's at PANDA_OMEGA does in
# 13.7, with under half its encoder noise (0.045 against 0.098 rad/s² per joint, 20-bit)
KALMAN_OMEGA = 290.0
PANDA_K = 100.0  # k1 = k2 [1/s]; 150 and more limit-cycle against the 1000 N·m/s rate limit

CONTACT_PHASES = {
    "hold": (0.0, 0.08),
    "free motion": (0.08, 0.25),
    "approach": (0.25, 0.38),
    "contact": (0.38, 0.50),
    "push": (0.50, 0.70),
    "contact again": (0.70, 0.78),
    "release": (0.78, 0.92),
    "hold free": (0.92, 1.0),
}
"""Phases of the contact demo, as fractions of its duration."""

ReferencePath = Callable[[float], dict[str, Any]]


@dataclass
class Scenario:
    """A controller in a simulated world, a start, a script and its phases: ready to run.

    Attributes:
        name: Short description.
        simulator: The closed loop (controller, plant with environment, encoders).
        q0: Start configuration.
        duration: Run length [s].
        reference: ``reference(t)`` → ``set_reference`` arguments, or ``None``
            to hold the start pose.
        phases: Named time intervals ``(t0, t1)`` of the script [s].
        directions: Task indices of the scenario's directions (``"normal"``,
            ``"push"``, ``"force"``), for its summary.
    """

    name: str
    simulator: Simulator
    q0: np.ndarray
    duration: float
    reference: ReferencePath | None = None
    phases: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    directions: Mapping[str, int] = field(default_factory=dict)

    @property
    def controller(self) -> AdmittanceController:
        """The controller under test."""
        return self.simulator.controller

    @property
    def robot(self) -> RobotModel:
        """The controller's robot model."""
        return self.simulator.controller.robot

    @property
    def environment(self) -> Environment:
        """What pushes on the end effector."""
        return self.simulator.plant.environment

    @property
    def surfaces(self) -> tuple[Any, ...]:
        """The MuJoCo tables and walls of the plant (none on the library's plant)."""
        return tuple(getattr(self.simulator.plant, "surfaces", ()))

    def phase(self, name: str) -> tuple[float, float]:
        """Start and end time of a phase [s]."""
        try:
            return self.phases[name]
        except KeyError:
            raise ParameterError("phase", name, f"one of {list(self.phases)}") from None

    def run(self, duration: float | None = None, **kwargs: Any) -> SimulationLog:
        """Simulate the scenario (``kwargs`` go to :meth:`Simulator.run`)."""
        return self.simulator.run(
            self.duration if duration is None else duration,
            self.q0,
            reference=self.reference,
            **kwargs,
        )


# --------------------------------------------------------------------- observers
def observer_params(
    name: str, omega: float, momentum_gain: float = MOMENTUM_GAIN,
    kalman_omega: float = KALMAN_OMEGA,
) -> dict:  # fmt: skip
    """Constructor arguments for observer ``name`` from the scenario's bandwidths.

    ``omega`` is the bandwidth of the proposed observer, the ESO and the ESMO
    (the ESMO keeps the paper's η = 2, ε = 0.01). The Kalman observer takes its own,
    ``kalman_omega`` (its poles' radius: at the same ω its estimate rises faster than
    the proposed observer's, 9.2 against 13.7 ms at 250 rad/s;
    :func:`~sensorless_admittance.tune_observer` matches them). The momentum observer takes
    its own residual gain ``momentum_gain`` [1/s]: with the finite-difference
    velocity it needs, K = 250 1/s made the Panda demo (k1 = k2 = 300) diverge
    when the arm started to move, K = 100 1/s did not.
    """
    if name == "momentum":
        return {"gain": momentum_gain}
    return {"omega": kalman_omega if name == "kalman" else omega}


def scenario_observer(
    name: str | Observer, robot: RobotModel, omega: float, momentum_gain: float = MOMENTUM_GAIN,
    kalman_omega: float = KALMAN_OMEGA,
) -> Observer:  # fmt: skip
    """The observer ``name`` with :func:`observer_params` (an observer itself is kept)."""
    if isinstance(name, Observer):
        return name
    params = observer_params(name, omega, momentum_gain, kalman_omega)
    return make_observer(name, robot, **params)


# ----------------------------------------------------------------------- robots
def planar_ik(x: float, z: float, l1: float = 0.3, l2: float = 0.3) -> np.ndarray:
    """Elbow-down inverse kinematics of the planar arm for tip ``(x, z)`` [m]."""
    c2 = (x * x + z * z - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if abs(c2) > 1:
        raise ParameterError("target", (x, z), "within reach of the arm")
    q2 = -np.arccos(c2)
    q1 = np.arctan2(z, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.array([q1, q2])


def planar_robot() -> RobotModel:
    """The paper's 2-DOF arm, task axes x and z at ``ee``."""
    return RobotModel.from_urdf(planar_2dof_urdf(), "ee", axes=("x", "z"))


def with_payload(robot: RobotModel, mass: float, offset: float = 0.1) -> RobotModel:
    """``robot`` with a point mass ``mass`` [kg] ``offset`` [m] past its end effector.

    The mass sits on the end-effector frame's z axis: a plant for model-error
    studies, while the controller keeps the robot without it.
    """
    model = pin.Model(robot.model)
    frame = model.frames[robot.ee_frame_id]
    com = frame.placement.act(np.array([0.0, 0.0, offset]))
    model.inertias[frame.parentJoint] += pin.Inertia(mass, com, np.eye(3) * 1e-6)
    return RobotModel(model, robot.ee_frame, robot.axes, source=robot.source)


UR5_Q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
"""A UR5 configuration with the tool pointing down, 0.49 m out and 0.43 m up [rad]."""


def ur5_robot() -> RobotModel:
    """The UR5 from example-robot-data, task at ``tool0``."""
    return RobotModel.from_example_robot_data("ur5")


START: dict[str, np.ndarray] = {
    "panda": PANDA_Q0,
    "ur5": UR5_Q0,
    "kinova": np.array([0.3, 2.9, 1.3, -2.07, 1.4, 0.0]),  # the hand 0.35 m out, clear
    "so100": np.array([-0.19, 0.79, -0.78, 0.46, 1.09]),
}
"""Where ``simulate --robot NAME`` starts: clear of limits and singularities [rad]."""

DEMO: dict[str, dict[str, float]] = {"so100": {"push": 2.0, "null_damping": 30.0}}
"""The contact demo fitted to an arm for ``simulate --robot`` (``push``, ``size``,
``null_damping``): the SO-100's wrist roll, light and free in the null space of its
position task, passed its 1 rad/s limit at touch-down under 10 /s of posture damping
(1.15 rad/s; 0.76 under 30) while its model had no rotor inertia; with the 0.01 kg·m²
it has now, 0.03 rad/s under either."""


def panda_robot(axes: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")) -> RobotModel:
    """The Panda from example-robot-data, fingers locked, task at ``panda_hand_tcp``."""
    return RobotModel.from_example_robot_data("panda", "panda_hand_tcp", axes=axes)


# ------------------------------------------------------------------- controllers
def default_controller(
    robot: RobotModel,
    observer: str | Observer = "proposed",
    dt: float = 1e-3,
    omega: float = PANDA_OMEGA,
    *,
    k: float = PANDA_K,
    stiffness: float = PANDA_STIFFNESS[0],
    rot_stiffness: float = PANDA_STIFFNESS[3],
    mass: float = PANDA_MASS[0],
    rot_mass: float = PANDA_MASS[3],
    momentum_gain: float = MOMENTUM_GAIN,
    kalman_omega: float = KALMAN_OMEGA,
    torque_limits: ArrayLike | str | None = "urdf",
    torque_rate_limit: ArrayLike | None = 1000.0,
    damping_ratio: float = 1.0,
    contact_stability: ContactStability | None = ContactStability(),  # noqa: B008 - frozen
    compiled: bool | None = None,
    null_damping: float = 10.0,
) -> AdmittanceController:
    """An admittance controller for any robot with critically damped task axes.

    Args:
        robot: Robot model (its axes select the gains).
        observer: Observer name (see :func:`~sensorless_admittance.available_observers`),
            or an observer (``omega`` and ``momentum_gain`` are then not used).
        dt: Control period [s].
        omega: Observer bandwidth [rad/s].
        k: Inner-loop gains ``k1 = k2`` [1/s].
        stiffness: Translational ``K_d`` [N/m].
        rot_stiffness: Rotational ``K_d`` [N·m/rad].
        mass: Translational ``M_d`` [kg].
        rot_mass: Rotational ``M_d`` [kg·m²].
        momentum_gain: Residual gain of the momentum observer [1/s].
        kalman_omega: Bandwidth of the Kalman observer [rad/s] (``omega`` is not its:
            see :func:`observer_params`). Neither is used for an observer given.
        torque_limits: See :class:`~sensorless_admittance.AdmittanceController`.
        torque_rate_limit: See :class:`~sensorless_admittance.AdmittanceController` [N·m/s].
        damping_ratio: Damping ratio of the translational axes (rotational ones
            are critically damped).
        contact_stability: See :class:`~sensorless_admittance.AdmittanceController`.
        compiled: See :class:`~sensorless_admittance.AdmittanceController`.
        null_damping: Null-space posture damping [1/s] (redundant arms).
    """
    rows = robot.task.rows
    lin = rows < 3
    K = np.where(lin, stiffness, rot_stiffness).astype(float)
    M = np.where(lin, mass, rot_mass).astype(float)
    zeta = np.where(lin, damping_ratio, 1.0)
    return AdmittanceController(
        robot,
        scenario_observer(observer, robot, omega, momentum_gain, kalman_omega),
        mass=M,
        damping=2.0 * zeta * np.sqrt(K * M),
        stiffness=K,
        k1=k,
        k2=k,
        dt=dt,
        torque_limits=torque_limits,
        torque_rate_limit=torque_rate_limit,
        contact_stability=contact_stability,
        compiled=compiled,
        null_damping=null_damping,
    )


def paper_controller(
    robot: RobotModel,
    observer: str | Observer = "proposed",
    dt: float = 1e-3,
    omega: float = PAPER_OMEGA,
    *,
    compiled: bool | None = None,
) -> AdmittanceController:
    """The paper's controller (Section IV gains) on ``robot``, without torque or rate limits.

    The paper's study has none; its momentum-observer run changes the torque
    by up to 1586 N·m/s, beyond the default rate limit. Nor has it the
    contact-stability mechanism: its step force would raise the damping.
    ``compiled``: see :class:`~sensorless_admittance.AdmittanceController`.
    """
    return AdmittanceController(
        robot,
        scenario_observer(observer, robot, omega),
        dt=dt,
        torque_limits=None,
        torque_rate_limit=None,
        contact_stability=None,
        compiled=compiled,
        **PAPER_GAINS,
    )


def panda_controller(
    robot: RobotModel,
    observer: str | Observer = "proposed",
    dt: float = 1e-3,
    omega: float = PANDA_OMEGA,
    momentum_gain: float = MOMENTUM_GAIN,
    *,
    compiled: bool | None = None,
) -> AdmittanceController:
    """A Panda admittance controller with the library's tuned Panda gains.

    ``observer``: a name or an observer (see :func:`default_controller`); ``compiled``:
    see :class:`~sensorless_admittance.AdmittanceController`.
    """
    return default_controller(
        robot,
        observer,
        dt,
        omega,
        momentum_gain=momentum_gain,
        damping_ratio=PANDA_DAMPING_RATIO,
        compiled=compiled,
    )


def hand_guiding_controller(
    robot: RobotModel, free_axis: str = "rz", *, compiled: bool | None = None
) -> AdmittanceController:
    """A Panda-gain controller that lets the hand turn freely about one task axis.

    Zero stiffness and 1 N·m·s/rad (or N·s/m) of damping on ``free_axis``;
    1000 N/m and 100 N·m/rad, critically damped, on the others; the proposed
    observer at ω = 250, k1 = k2 = 100. A constant moment ``F`` about the free
    axis turns the hand at ``F / 1`` rad/s. ``compiled``: see
    :class:`~sensorless_admittance.AdmittanceController`.
    """
    lin = robot.task.rows < 3
    K = np.where(lin, 1000.0, 100.0)
    M = np.where(lin, 2.0, 0.1)
    free = np.array([a == free_axis for a in robot.axes])
    K = np.where(free, 0.0, K)
    C = np.where(free, 1.0, 2.0 * np.sqrt(K * M))
    return AdmittanceController(
        robot, NonlinearObserver(robot, PANDA_OMEGA), mass=M, damping=C, stiffness=K,
        k1=PANDA_K, k2=PANDA_K, dt=1e-3, compiled=compiled,
    )  # fmt: skip


# --------------------------------------------------------------------- scenarios
def _step_scenario(
    name: str, ctrl: AdmittanceController, env: Environment, q0: np.ndarray, duration: float,
    t_step: float, force_axes: list[int], **sim_kwargs: Any,
) -> Scenario:  # fmt: skip
    return Scenario(
        name,
        Simulator(ctrl, env, **sim_kwargs),
        q0,
        duration,
        phases={"before the step": (0.0, t_step), "after the step": (t_step, duration)},
        directions={f"force {i}": a for i, a in enumerate(force_axes)},
    )


def paper_2dof(
    observer: str = "proposed", dt: float = 1e-3, omega: float = PAPER_OMEGA, **sim_kwargs: Any
) -> Scenario:
    """The paper's Section IV: 2-DOF arm, constant reference, step force in x and z."""
    robot = planar_robot()
    ctrl = paper_controller(robot, observer, dt, omega)
    env = StepForce(PAPER_FORCE, time=PAPER_T_STEP)
    return _step_scenario(
        "paper 2-DOF", ctrl, env, planar_ik(*PAPER_TARGET), PAPER_DURATION, PAPER_T_STEP, [0, 1],
        **sim_kwargs,
    )  # fmt: skip


def panda_push(
    observer: str = "proposed",
    force: ArrayLike = (10.0, 0.0, 0.0),
    t_step: float = 0.2,
    environment: Environment | None = None,
    dt: float = 1e-3,
    **sim_kwargs: Any,
) -> Scenario:
    """The Panda holding its pose while a step force pushes the hand."""
    robot = panda_robot()
    ctrl = panda_controller(robot, observer, dt)
    env = environment if environment is not None else StepForce(force, time=t_step)
    axes = [int(i) for i in np.flatnonzero(np.asarray(force, float)[:3])]
    return _step_scenario("Panda push", ctrl, env, PANDA_Q0.copy(), 1.0, t_step, axes, **sim_kwargs)


def _min_jerk(s: float) -> tuple[float, float, float]:
    """Position, velocity and acceleration of the 0→1 minimum-jerk profile at ``s``."""
    s = min(max(s, 0.0), 1.0)
    return (
        10 * s**3 - 15 * s**4 + 6 * s**5,
        30 * s**2 - 60 * s**3 + 30 * s**4,
        60 * s - 180 * s**2 + 120 * s**3,
    )


@dataclass
class Waypoints:
    """A piecewise minimum-jerk path through positions, holding between segments.

    Attributes:
        start: Position before the first move [m].
        segments: ``(t0, t1, start, end)`` per move [s, s, m, m].
    """

    start: np.ndarray
    segments: list[tuple[float, float, np.ndarray, np.ndarray]] = field(default_factory=list)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at ``t``."""
        pos = self.start
        for t0, t1, a, b in self.segments:
            if t < t0:
                break
            if t <= t1:
                T = t1 - t0
                s, ds, dds = _min_jerk((t - t0) / T)
                d = b - a
                return a + d * s, d * (ds / T), d * (dds / (T * T))
            pos = b
        return pos.copy(), np.zeros(3), np.zeros(3)


def contact_demo(
    controller: AdmittanceController,
    q0: ArrayLike,
    *,
    duration: float = 6.0,
    table_stiffness: float = 5000.0,
    table_damping: float = 50.0,
    push_force: float = 10.0,
    engine: str = "pinocchio",
    size: float = 1.0,
    **sim_kwargs: Any,
) -> Scenario:
    """The contact demo (see the module docstring) for any robot and controller.

    The table normal is world +z when ``z`` is a task axis, else the first
    linear task axis; the push acts along the next linear task axis.

    Args:
        controller: The controller (its robot defines the task axes).
        q0: Start configuration.
        duration: Run length [s].
        table_stiffness: Contact stiffness of the table [N/m].
        table_damping: Contact damping of the table [N·s/m].
        push_force: Peak side push [N].
        size: Scale of the motion (1: 5 cm aside and 9 cm down to 1 cm into a table
            4 cm below, as for a Panda; a small arm wants less).
        engine: ``"pinocchio"``: the library's plant, the table a
            :class:`~sensorless_admittance.SpringDamperPlane`; ``"mujoco"``: MuJoCo,
            the table a box the URDF's collision geometry touches (MuJoCo's
            default contact, ``solref`` 0.02 s; ``table_stiffness`` and
            ``table_damping`` do not apply), placed so that it touches when the
            end effector reaches the surface, and the push applied by MuJoCo at
            the end-effector frame (:class:`~sensorless_admittance.simulation.
            mujoco_plant.MujocoPush`). Needs a ``z`` task axis.
        **sim_kwargs: Passed to :class:`~sensorless_admittance.Simulator` (noise, substeps, ...).
    """
    robot = controller.robot
    task = robot.task
    q_start = robot.check_q(q0, "q0")
    lin = [a for a in robot.axes if a in LINEAR_AXES]
    if not lin:
        raise ParameterError(
            "axes", robot.axes, "including at least one linear axis for the contact demo"
        )
    normal_name = "z" if "z" in lin else lin[0]
    side_names = [a for a in ("y", "x", "z") if a in lin and a != normal_name]
    unit = {a: np.eye(3)[i] for i, a in enumerate(LINEAR_AXES)}
    normal = unit[normal_name]
    side = unit[side_names[0]] if side_names else None

    p0 = robot.compute(q_start, np.zeros(robot.nv)).position
    f = {name: (a * duration, b * duration) for name, (a, b) in CONTACT_PHASES.items()}
    size = positive_real(size, "size")
    p_free = p0 - 0.05 * size * normal + (0.05 * size * side if side is not None else 0.0)
    surface = p_free - 0.04 * size * normal
    p_contact = surface - 0.01 * normal  # (the press, F = K 1 cm, is the same at any size)
    p_up = p_contact + 0.06 * size * normal
    path = Waypoints(
        p0.copy(),
        [
            (*f["free motion"], p0, p_free),
            (*f["approach"], p_free, p_contact),
            (*f["release"], p_contact, p_up),
        ],
    )
    env: Environment = SpringDamperPlane(surface, normal, table_stiffness, table_damping)
    directions = {"normal": task.index(normal_name)}
    push: ScriptedPush | None = None
    if side is not None:
        t0, t1 = f["push"]
        ramp = 0.15 * (t1 - t0)
        push = ScriptedPush.trapezoid(push_force * side, t0, ramp, (t1 - t0) - 2 * ramp, ramp)
        env = env + push
        directions["push"] = task.index(side_names[0])
    if engine == "mujoco":
        if normal_name != "z":
            raise ParameterError("engine", engine, "a robot with a z task axis (a table)")
        from ..simulation.mujoco_plant import MujocoPlant, MujocoPush, MujocoTable

        dt_plant = sim_kwargs.get("plant_dt") or controller.dt / (sim_kwargs.get("substeps") or 10)
        plant = MujocoPlant(
            sim_kwargs.pop("plant", None) or robot,
            timestep=dt_plant,
            table=MujocoTable(surface[2], (p_contact[0], p_contact[1]), (0.15, 0.15)),
            pushes=[] if push is None else [MujocoPush(push, robot.ee_frame)],
        )
        # the collision geometry touches when the end effector reaches the surface
        plant.place_surface(0, q_start, float((p0 - surface) @ normal))
        simulator = Simulator(controller, engine=plant, **sim_kwargs)
    elif engine == "pinocchio":
        simulator = Simulator(controller, env, **sim_kwargs)
    else:
        raise ParameterError("engine", engine, '"pinocchio" or "mujoco"')

    def reference(t: float) -> dict[str, Any]:
        pos, vel, acc = path(t)
        v6, a6 = np.zeros(6), np.zeros(6)
        v6[:3], a6[:3] = vel, acc
        return {"position": pos, "velocity": task.select(v6), "acceleration": task.select(a6)}

    return Scenario(
        "contact demo",
        simulator,
        q_start,
        float(duration),
        reference,
        f,
        directions,
    )


STIFF_CONTACT_GAINS: dict[str, float] = {
    "mass": 2.0,
    "stiffness": 800.0,
    "omega": 100.0,
    "k": 100.0,
}
"""The gains of the stiff-contact study: critically damped ``M_d`` = 2 kg, ``K_d`` = 800 N/m,
observer bandwidth 100 rad/s, k1 = k2 = 100 1/s (tuned for free space)."""


def _press(
    robot: RobotModel, p0: np.ndarray, depth: float, speed: float, ramp: float = 0.1
) -> tuple[ReferencePath, float]:
    """A reference going ``depth`` straight down from ``p0`` at ``speed``; and when it stops.

    The speed is trapezoidal: up over ``ramp``, constant, down over ``ramp``
    (a reference that stops dead in stiff contact pulls the hand off it).
    """
    t_end = depth / speed + ramp
    iz = robot.task.index("z")
    a = speed / ramp

    def reference(t: float) -> dict[str, Any]:
        if t < ramp:
            s, v, acc = 0.5 * a * t * t, a * t, a
        elif t < t_end - ramp:
            s, v, acc = speed * (t - 0.5 * ramp), speed, 0.0
        elif t < t_end:
            r = t_end - t
            s, v, acc = depth - 0.5 * a * r * r, a * r, -a
        else:
            s, v, acc = depth, 0.0, 0.0
        vel, accel = np.zeros(robot.task_dim), np.zeros(robot.task_dim)
        vel[iz], accel[iz] = -v, -acc
        return {"position": p0 - np.array([0.0, 0.0, s]), "velocity": vel, "acceleration": accel}

    return reference, t_end


def _arm(arm: str) -> tuple[RobotModel, np.ndarray]:
    if arm == "panda":
        return panda_robot(), PANDA_Q0.copy()
    if arm == "ur5":
        return ur5_robot(), UR5_Q0.copy()
    if arm == "planar":
        return planar_robot(), planar_ik(*PAPER_TARGET)
    raise ParameterError("arm", arm, '"panda", "ur5" or "planar"')


def mujoco_table(
    arm: str, observer: str = "proposed", time_constant: float = 0.02, duration: float = 3.0
) -> Scenario:
    """The presets coming down onto a MuJoCo table and resting on it (needs ``mujoco``).

    ``arm``: ``"panda"``, ``"ur5"`` or ``"planar"`` (the 2-DOF arm, its tip ball),
    with the Panda presets (:func:`panda_controller`'s gains). The table's top
    is 10 mm below the collision geometry, of ``solref = (time_constant, 1)``;
    the reference goes down 30 mm at 20 mm/s, 20 mm past the top.
    """
    from ..simulation.mujoco_plant import MujocoPlant, MujocoTable

    robot, q0 = _arm(arm)
    ctrl = default_controller(
        robot, observer, momentum_gain=MOMENTUM_GAIN, damping_ratio=PANDA_DAMPING_RATIO
    )
    p0 = robot.compute(q0, np.zeros(robot.nv)).position
    table = MujocoTable(p0[2] - 0.05, (p0[0], p0[1]), (0.1, 0.1), solref=(time_constant, 1.0))
    return _press_onto(
        f"{arm} on a MuJoCo table, solref {time_constant:g} s",
        ctrl, MujocoPlant(robot, table=table), q0, p0, duration, "rest",
    )  # fmt: skip


def _press_onto(
    name: str, ctrl: AdmittanceController, plant: Any, q0: np.ndarray, p0: np.ndarray,
    duration: float, last: str,
) -> Scenario:  # fmt: skip
    """A scenario pressing the hand onto the plant's first surface.

    The surface is placed 10 mm below the arm's geometry; the hand is pressed
    20 mm past it at 20 mm/s (:func:`_press`).
    """
    plant.place_surface(0, q0, 0.01)
    reference, t_end = _press(ctrl.robot, p0, depth=0.03, speed=0.02)
    return Scenario(
        name,
        Simulator(ctrl, engine=plant),
        q0,
        duration,
        reference,
        {"approach": (0.0, 0.5), "press": (0.5, t_end), last: (t_end, duration)},
        {"normal": ctrl.robot.task.index("z")},
    )


def mujoco_push(
    arm: str, observer: str = "proposed", force: ArrayLike = (0.0, 0.0, -10.0), t_step: float = 0.2
) -> Scenario:
    """The presets holding their pose on MuJoCo while a step force pushes the TCP.

    The push is applied by MuJoCo at the end-effector frame's origin
    (:class:`~sensorless_admittance.simulation.mujoco_plant.MujocoPush`).
    """
    from ..simulation.mujoco_plant import MujocoPlant, MujocoPush

    robot, q0 = _arm(arm)
    ctrl = default_controller(
        robot, observer, momentum_gain=MOMENTUM_GAIN, damping_ratio=PANDA_DAMPING_RATIO
    )
    plant = MujocoPlant(robot, pushes=[MujocoPush(StepForce(force, time=t_step), robot.ee_frame)])
    axes = [int(i) for i in np.flatnonzero(np.asarray(force, float)[:3])]
    return _step_scenario(
        f"{arm} push on MuJoCo", ctrl, NoContact(), q0, 2.0, t_step, axes, engine=plant
    )


def stiff_contact(
    arm: str,
    time_constant: float,
    *,
    contact_stability: ContactStability | None = ContactStability(),  # noqa: B008 - frozen
    observer: str = "proposed",
    duration: float = 3.0,
) -> Scenario:
    """The hand driven 20 mm into a stiff MuJoCo surface at 20 mm/s (needs ``mujoco``).

    The Panda (``"panda"``, at :data:`PANDA_Q0`) or the UR5 (``"ur5"``, at
    :data:`UR5_Q0`) with :data:`STIFF_CONTACT_GAINS`; both tools point down,
    onto a box whose face is 10 mm below the tool's collision geometry
    (:meth:`MujocoPlant.place_surface`), of ``solref = (time_constant, 1)``.
    The reference goes down 30 mm at 20 mm/s (0.1 s to speed up, 0.1 s to
    stop: a reference that stops dead in stiff contact pulls the hand off it),
    then holds: 20 mm past the face.
    """
    from ..simulation.mujoco_plant import MujocoPlant, MujocoWall

    if arm not in ("panda", "ur5"):
        raise ParameterError("arm", arm, '"panda" or "ur5"')
    robot, q0 = _arm(arm)
    g = STIFF_CONTACT_GAINS
    ctrl = default_controller(
        robot, observer, omega=g["omega"], k=g["k"], stiffness=g["stiffness"], mass=g["mass"],
        damping_ratio=1.0, contact_stability=contact_stability,
    )  # fmt: skip
    p0 = robot.compute(q0, np.zeros(robot.nv)).position
    up = np.array([0.0, 0.0, 1.0])
    face = MujocoWall(tuple(p0 - 0.05 * up), tuple(up), (0.1, 0.1), solref=(time_constant, 1.0))
    return _press_onto(
        f"{arm} into a surface, solref {time_constant:g} s",
        ctrl, MujocoPlant(robot, walls=[face]), q0, p0, duration, "hold",
    )  # fmt: skip
