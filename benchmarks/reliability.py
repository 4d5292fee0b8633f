"""When things go wrong on a real arm: one row per failure, the figure that says how it ends.

The reliability table of docs/robustness.md. Each case runs a closed loop in the
library's simulator with the Panda presets (20-bit encoders), or a single call,
and prints the figure its bound is about (time to FAULT, distance the hand
travelled, phantom force, joint speeds against their limits, the error
raised). Run it on two commits to compare before and after a change; a case
that uses an API the older commit lacks prints what it raised.

    python benchmarks/reliability.py [--only NAME]
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable

import numpy as np
import pinocchio as pin

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios

Q0 = scenarios.PANDA_Q0
TWENTY_BITS = 2 * np.pi / 2**20
SIGNS = np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0])


def panda() -> sa.RobotModel:
    return scenarios.panda_robot()


def controller(robot: sa.RobotModel, **kw) -> sa.AdmittanceController:
    """The Panda presets, with any constructor argument changed."""
    gains = dict(
        mass=scenarios.PANDA_MASS, damping=scenarios.PANDA_DAMPING,
        stiffness=scenarios.PANDA_STIFFNESS, k1=scenarios.PANDA_K, k2=scenarios.PANDA_K, dt=1e-3,
    )  # fmt: skip
    gains.update(kw)
    observer = scenarios.scenario_observer("proposed", robot, scenarios.PANDA_OMEGA,
                                           scenarios.MOMENTUM_GAIN)  # fmt: skip
    return sa.AdmittanceController(robot, observer, **gains)


def cruise(robot: sa.RobotModel, speed: float = 0.25, accel_time: float = 0.5):
    """The hand along +x at ``speed`` from ``accel_time`` on."""
    start = robot.compute(Q0, np.zeros(7)).position

    def reference(t):
        x = speed * t * t / (2 * accel_time) if t < accel_time else speed * (t - accel_time / 2)
        v = speed * min(t / accel_time, 1.0)
        return {"position": start + np.array([x, 0.0, 0.0]), "velocity": np.r_[v, np.zeros(5)]}

    return reference


class Failing(sa.simulation.Encoder):
    """20-bit encoders that freeze, or give NaN on one joint, from sample 700 on."""

    def __init__(self, how: str, start: int = 700, length: int = 2000):
        super().__init__(resolution=TWENTY_BITS)
        self.how, self.start, self.length, self.k, self.last = how, start, length, 0, None

    def measure(self, q):
        """The sample, or its failure."""
        self.k += 1
        good = super().measure(q)
        if not self.start < self.k <= self.start + self.length:
            self.last = good
            return good
        if self.how == "freeze":
            return self.last.copy()
        bad = good.copy()
        bad[self.k % q.size] = np.nan
        return bad


class Garbage(sa.simulation.Encoder):
    """Noise of ±0.05 rad on joint 4 from sample 100 on."""

    def __init__(self):
        super().__init__()
        self.k = 0

    def measure(self, q):
        """The sample, noisy on joint 4 from sample 100."""
        self.k += 1
        out = q.copy()
        if self.k > 100:
            out[3] += np.random.default_rng(self.k).uniform(-0.05, 0.05)
        return out


def first(log: sa.simulation.SimulationLog, flag: sa.Status) -> float | None:
    hits = np.flatnonzero(log.flagged(flag))
    return None if hits.size == 0 else float(log.t[hits[0]])


def phantom(log: sa.simulation.SimulationLog) -> float:
    return float(np.linalg.norm(np.nan_to_num(log.wrench_est[:, :3]), axis=1).max())


def ms(t: float | None) -> str:
    return "none" if t is None else f"{1e3 * t:.0f} ms"


# ------------------------------------------------------------------- cases
def encoder(how: str) -> Callable[[], str]:
    def case() -> str:
        robot = panda()
        ctrl = controller(robot)
        sim = sa.simulation.Simulator(ctrl, divergence=None)
        sim.encoder = Failing(how)
        log = sim.run(1.5, Q0, reference=cruise(robot))
        fault = first(log, sa.Status.FAULT)
        moved = np.linalg.norm(log.position[-1] - log.position[700])
        # the hand's distance from where it was when the encoder failed, 0.5 s later (or at
        # the end of the stop)
        k = min(len(log.t) - 1, 1200)
        away = np.linalg.norm(log.position[k] - log.position[700])
        return (f"FAULT {ms(None if fault is None else fault - 0.7)} after; hand moved "
                f"{1e3 * moved:.1f} mm in all ({1e3 * away:.0f} mm 0.5 s on); phantom "
                f"{phantom(log):.0f} N")  # fmt: skip

    return case


def takeover(speed: float, known: bool) -> Callable[[], str]:
    def case() -> str:
        robot = panda()
        ctrl = controller(robot)
        v0 = speed * SIGNS
        enc = sa.simulation.Encoder(resolution=TWENTY_BITS)
        sim_robot = sa.simulation.SimulatedRobot(sa.simulation.Plant(robot), 1e-3, Q0, v0=v0,
                                                 encoder=enc)  # fmt: skip
        if known:
            reset = ctrl.reset
            ctrl.reset = lambda q, v=None: reset(q, v0)  # type: ignore[method-assign]
        log = sa.run(ctrl, sim_robot, 1.0)
        travel = np.linalg.norm(np.diff(log.position, axis=0), axis=1).sum()
        ratio = float((np.abs(log.v) / robot.velocity_limits).max())
        return (f"phantom {phantom(log):.1f} N; reflex {ms(first(log, sa.Status.COLLISION))}; "
                f"FAULT {ms(first(log, sa.Status.FAULT))}; hand path {1e3 * travel:.0f} mm; "
                f"joint speed {100 * ratio:.0f} % of limit")  # fmt: skip

    return case


GUIDING = {"fold": [-15.0, 0, -5.0, 0, 0, 0], "stretch": [15.0, 0, 0, 0, 0, 0],
           "twist": [0, 0, 0, 0, 0, 2.0]}  # fmt: skip


def guide(robot: sa.RobotModel, wrench: list[float], rate_limit: float | None = 1000.0) -> str:
    """Hand guiding at K = 0, C = 50 N·s/m and 1 N·m·s/rad: a steady push from 0.1 s for 5 s."""
    ctrl = controller(robot, stiffness=np.zeros(6), damping=np.array([50.0, 50, 50, 1, 1, 1]),
                      torque_rate_limit=rate_limit)  # fmt: skip
    sim = sa.simulation.Simulator(ctrl, sa.simulation.StepForce(wrench, 0.1), divergence=None)
    sim.encoder = sa.simulation.Encoder(resolution=TWENTY_BITS)
    log = sim.run(5.0, Q0)
    fault = first(log, sa.Status.FAULT)
    before = log.t < (np.inf if fault is None else fault)
    ratio = float((np.abs(log.v[before]) / robot.velocity_limits).max())
    q = log.q[before]
    margin = np.minimum(q - robot.lower_limits, robot.upper_limits - q).min()
    return (f"FAULT {'none' if fault is None else f'at {fault:.2f} s'}; joint speed "
            f"{100 * ratio:.0f} % of limit before it; closest to a limit "
            f"{1e3 * margin:+.0f} mrad")  # fmt: skip


def guiding(push: str) -> Callable[[], str]:
    return lambda: guide(panda(), GUIDING[push])


def guiding_speed(arm: str) -> str:
    if arm == "planar":
        robot, q0 = scenarios.planar_robot(), scenarios.planar_ik(0.46, 0.15)
        ctrl = sa.AdmittanceController(robot, sa.NonlinearObserver(robot, 100.0), dt=1e-3,
                                       mass=2.0, damping=50.0, stiffness=0.0, k1=200.0,
                                       k2=200.0)  # fmt: skip
    else:
        robot, q0 = panda(), Q0
        damping = np.r_[50.0, 50.0, 50.0, scenarios.PANDA_DAMPING[3:]]
        stiffness = np.r_[0.0, 0.0, 0.0, scenarios.PANDA_STIFFNESS[3:]]
        ctrl = controller(robot, damping=damping, stiffness=stiffness)
    log = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([5.0, 0, 0], 0.1)).run(1.0, q0)
    speed = np.diff(log.position[:, 0]) / np.diff(log.t)
    at = [f"{1e3 * speed[int(t * 1000)]:.0f}" for t in (0.3, 0.5, 0.8)]
    return f"hand at {' / '.join(at)} mm/s at 0.3 / 0.5 / 0.8 s (F/C = 100)"


def weight() -> str:
    """1 kg at the hand (9.81 N down) from 0.5 s, hand guiding at C = 50 N·s/m."""
    robot = panda()
    ctrl = controller(robot, damping=np.r_[50.0, 50.0, 50.0, scenarios.PANDA_DAMPING[3:]],
                      stiffness=np.r_[0.0, 0.0, 0.0, scenarios.PANDA_STIFFNESS[3:]])  # fmt: skip
    sim = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([0.0, 0.0, -9.81], 0.5),
                                  divergence=None)  # fmt: skip
    sim.encoder = sa.simulation.Encoder(resolution=TWENTY_BITS)
    log = sim.run(2.5, Q0)
    flag = getattr(sa.Status, "WEIGHT_HELD", None)
    held = None if flag is None else first(log, flag)
    sink = [1e3 * (log.position[500, 2] - log.position[int(t * 1000), 2]) for t in (1.0, 2.5)]
    return (f"flagged {'never' if held is None else f'{1e3 * (held - 0.5):.0f} ms after'}; "
            f"sunk {sink[0]:.0f} mm at 0.5 s, {sink[1]:.0f} mm at 2 s")  # fmt: skip


def zero_limit(kind: str) -> str:
    robot = panda()
    model = pin.Model(robot.model)
    if kind == "effort":
        model.effortLimit = np.r_[robot.effort_limits[:3], 0.0, robot.effort_limits[4:]]
    else:
        model.velocityLimit = np.r_[robot.velocity_limits[:3], 0.0, robot.velocity_limits[4:]]
    broken = sa.RobotModel(model, robot.ee_frame)
    ctrl = controller(broken)
    sim = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([0.0, 0.0, -100.0], 0.1),
                                  divergence=None)  # fmt: skip
    if kind == "velocity":  # garbage on joint 4 from 0.1 s: nothing rejects it there
        sim = sa.simulation.Simulator(ctrl, divergence=None)
        sim.encoder = Garbage()
        log = sim.run(0.5, Q0)
        return (f"ran: phantom {phantom(log):.0f} N, FAULT {ms(first(log, sa.Status.FAULT))}, "
                f"joint speed {np.abs(log.v).max():.1f} rad/s")  # fmt: skip
    log = sim.run(0.5, Q0)
    return f"ran: joint 4 torque {np.abs(log.tau[:, 3]).max():.0f} N·m (limit 87)"


def reset_beyond() -> str:
    robot = panda()
    ctrl = controller(robot)
    q = Q0.copy()
    q[3] = robot.lower_limits[3] - 0.02
    sim = sa.simulation.Simulator(ctrl, divergence=None)
    log = sim.run(0.5, q)
    return f"ran: FAULT {ms(first(log, sa.Status.FAULT))}"


def reset_too_fast() -> str:
    """``reset(q, v0)`` with 30 rad/s on every joint, then NaN samples for 3 s."""
    ctrl = controller(panda())
    ctrl.reset(Q0, np.full(7, 30.0))
    nan = np.full(7, np.nan)
    fastest = 0.0
    for k in range(3000):
        tau = np.asarray(ctrl.step(nan))
        fastest = max(fastest, float(np.abs(ctrl.step_record().velocity).max()))
        if not np.all(np.isfinite(tau)):
            return (f"accepted; a non-finite torque {k + 1} periods on (coasted to "
                    f"{fastest:.3g} rad/s)")  # fmt: skip
    return f"accepted; torque finite for 3 s, coasted |v| at most {fastest:.3g} rad/s"


def short_move(offset: list[float]) -> Callable[[], str]:
    def case() -> str:
        robot = panda()
        target = robot.compute(Q0, np.zeros(7)).position + np.asarray(offset)
        sim = sa.simulation.Simulator(controller(robot), divergence=None)
        sim.encoder = sa.simulation.Encoder(resolution=TWENTY_BITS)
        log = sim.run(1.0, Q0, reference=lambda t: {"position": target})
        limited = int(log.flagged(sa.Status.RATE_LIMITED)[1:].sum())
        error = np.linalg.norm(log.position[-1] - target)
        return (f"FAULT {ms(first(log, sa.Status.FAULT))}; rate-limited {limited} periods; "
                f"largest torque step {np.abs(np.diff(log.tau, axis=0)).max():.2f} N·m; "
                f"hand {1e3 * error:.3f} mm from the target at 1 s")  # fmt: skip

    return case


def arm(name: str) -> tuple[sa.RobotModel, np.ndarray]:
    """A shipped arm at its start pose, or a UR10 / UR3 of example-robot-data (held out)."""
    if name in ("ur10", "ur3"):
        urdf = sa.robot_data.robots_dir() / "ur_description" / "urdf" / f"{name}_robot.urdf"
        return (sa.RobotModel.from_urdf(urdf, "tool0", package_dirs=[sa.robot_data.package_dir()]),
                scenarios.UR5_Q0.copy())  # fmt: skip
    robot = panda() if name == "panda" else sa.RobotModel.from_example_robot_data(name)
    return robot, scenarios.START[name].copy()


def touch(name: str, stiffness: float | None = None,
          solref: float | None = None) -> Callable[[], str]:  # fmt: skip
    """The presets bring the hand down at 20 mm/s onto a surface 10 mm below, 20 mm past it.

    A spring-damper plane of ``stiffness`` [N/m] under the hand, or with ``solref``
    [s] instead a MuJoCo table 10 mm below the arm's collision geometry (MuJoCo the plant).
    """
    if (stiffness is None) == (solref is None):
        raise ValueError("touch: give a stiffness or a solref, not both")

    def case() -> str:
        robot, q0 = arm(name)
        extra = (
            {"null_damping": scenarios.DEMO[name]["null_damping"]} if name in scenarios.DEMO else {}
        )
        ctrl = scenarios.default_controller(robot, momentum_gain=scenarios.MOMENTUM_GAIN,
                                            damping_ratio=scenarios.PANDA_DAMPING_RATIO,
                                            **extra)  # fmt: skip
        p0 = robot.compute(q0, np.zeros(robot.nv)).position
        if stiffness is not None:
            surface = sa.simulation.SpringDamperPlane(
                p0 - [0, 0, 0.01], [0, 0, 1.0], stiffness=stiffness, damping=300.0
            )
            sim = sa.simulation.Simulator(ctrl, surface, divergence=None)
        else:
            from sensorless_admittance.simulation.mujoco_plant import MujocoPlant, MujocoTable

            table = MujocoTable(p0[2] - 0.05, (p0[0], p0[1]), (0.1, 0.1), solref=(solref, 1.0))
            plant = MujocoPlant(robot, table=table)
            plant.place_surface(0, q0, 0.01)
            sim = sa.simulation.Simulator(ctrl, engine=plant, divergence=None)

        rest = np.zeros(robot.task.dim - 3)

        def reference(t):
            z = -min(0.02 * max(t - 0.05, 0.0), 0.03)
            down = -0.02 if 0.05 < t < 1.55 else 0.0
            return {"position": p0 + [0.0, 0.0, z], "velocity": np.r_[0, 0, down, rest]}

        sim.encoder = sa.simulation.Encoder(resolution=TWENTY_BITS)
        log = sim.run(3.0, q0, reference=reference)
        force = log.wrench[:, 2]
        down = np.flatnonzero(force > 0.5)
        if down.size == 0:
            return "never touched"
        lost = int(np.sum(force[down[0] :] < 1e-6))
        return (f"contact lost {lost} ms after touch-down; reflex "
                f"{ms(first(log, sa.Status.COLLISION))}; FAULT {ms(first(log, sa.Status.FAULT))}; "
                f"force at 3 s {force[-1]:.1f} N")  # fmt: skip

    return case


def identify_sigmoid() -> str:
    robot = scenarios.planar_robot()
    t = np.arange(3000) * 1e-3
    q = np.column_stack([0.3 * np.sin(2 * t) + 0.5, 0.4 * np.sin(3 * t) - 0.8])
    tau = np.column_stack([np.sin(t), np.cos(t)])
    result = sa.identification.identify(robot, t, q, tau, friction="sigmoid")
    return f"fitted ({type(result.friction).__name__})"


CASES: dict[str, Callable[[], str]] = {
    "encoder freezes at 0.25 m/s": encoder("freeze"),
    "encoder gives NaN at 0.25 m/s": encoder("nan"),
    "takeover at 0.5 rad/s, reset(q)": takeover(0.5, False),
    "takeover at 1.5 rad/s, reset(q)": takeover(1.5, False),
    "takeover at 1.5 rad/s, reset(q, v0)": takeover(1.5, True),
    "hand guiding, fold 15 N (C 50/1)": guiding("fold"),
    "hand guiding, stretch 15 N (C 50/1)": guiding("stretch"),
    "hand guiding, twist 2 N·m (C 50/1)": guiding("twist"),
    "hand guiding speed, 2-DOF, 5 N": lambda: guiding_speed("planar"),
    "hand guiding speed, Panda, 5 N": lambda: guiding_speed("panda"),
    "1 kg grasped in hand guiding (C 50)": weight,
    "URDF effort limit 0, 100 N push": lambda: zero_limit("effort"),
    "URDF velocity limit 0": lambda: zero_limit("velocity"),
    "reset 0.02 rad beyond a limit": reset_beyond,
    "reset(q, v0) at 30 rad/s, then NaN samples": reset_too_fast,
    "identify, sigmoid, no payload": identify_sigmoid,
    "1 mm move from home": short_move([0.001, 0.0, 0.0]),
    "4.6 cm move from home": short_move([-0.0016, 0.0433, -0.0148]),
    **{
        f"{name} onto a 1e{int(np.log10(k))} N/m surface at 20 mm/s": touch(name, k)
        for name in ("panda", "ur5", "ur10", "ur3", "kinova", "so100")
        for k in (1e5, 1e6)
    },
    # (the Kinova's meshes are COLLADA, which MuJoCo does not read)
    **{
        f"{name} onto a MuJoCo table, solref {tc:g} s": touch(name, solref=tc)
        for name in ("panda", "ur5", "ur10", "ur3")
        for tc in (0.02, 0.01, 0.005)
    },
}


def run_guarded(fn: Callable[[], str]) -> str:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return fn()
    except Exception as exc:  # noqa: BLE001 - the exception is the figure
        return f"raised {type(exc).__name__}: {str(exc)[:80]}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", help="run the cases whose name contains this")
    args = parser.parse_args(argv)
    width = max(len(name) for name in CASES)
    for name, fn in CASES.items():
        if args.only and args.only not in name:
            continue
        t0 = time.perf_counter()
        figure = run_guarded(fn)
        print(f"{name:<{width}}  {figure}  [{time.perf_counter() - t0:.0f} s]", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
