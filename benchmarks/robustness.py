"""Hard and bad inputs, one row each: what the library does with them, in numbers.

Each case runs a short closed loop (or a single call) with the library's
defaults and prints one line: the figure that says whether it is safe (peak
torque against the effort limits, phantom force, divergence, the error
raised). Run it on two commits to compare before and after a change.

    python benchmarks/robustness.py [--only NAME]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios

Q0_2DOF = scenarios.planar_ik(0.46, 0.15)
Q0_PANDA = scenarios.PANDA_Q0


def planar_ctrl(**kw) -> sa.AdmittanceController:
    robot = scenarios.planar_robot()
    gains = dict(scenarios.PAPER_GAINS, **kw)
    return sa.AdmittanceController(robot, sa.NonlinearObserver(robot, 100.0), dt=1e-3, **gains)


def panda_ctrl(robot=None) -> sa.AdmittanceController:
    return scenarios.panda_controller(robot or scenarios.panda_robot())


def torque_figure(log: sa.simulation.SimulationLog, robot: sa.RobotModel) -> str:
    peak = np.abs(log.tau).max()
    ratio = (np.abs(log.tau) / robot.effort_limits).max()
    return f"peak |tau| {peak:.3g} N·m ({ratio:.2f} x effort limit)"


def run_guarded(fn: Callable[[], str]) -> str:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return fn()
    except Exception as exc:  # noqa: BLE001 - the exception is the figure
        return f"raised {type(exc).__name__}: {str(exc)[:90]}"


# ------------------------------------------------------------------- cases
def one_axis() -> str:
    robot = scenarios.panda_robot(("z",))
    log = sa.simulation.Simulator(
        panda_ctrl(robot), sa.simulation.StepForce([0, 0, 10.0], 0.1)
    ).run(0.5, Q0_PANDA)
    return f"F_est {log.wrench_est[-1, 0]:.3f} N, e {log.displacement[-1, 0] * 1e3:.3f} mm"


def one_joint() -> str:
    robot = sa.RobotModel.from_urdf(
        sa.planar_2dof_urdf(), "ee", axes=("x",), locked_joints=["joint2"],
        locked_configuration=[0.0, -1.27],
    )  # fmt: skip
    ctrl = sa.AdmittanceController(
        robot, sa.NonlinearObserver(robot, 100.0), dt=1e-3, **scenarios.PAPER_GAINS
    )
    log = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([5.0, 0, 0], 0.1)).run(0.5, [0.95])
    return f"F_est {log.wrench_est[-1, 0]:.3f} N"


def glitch(size: float) -> Callable[[], str]:
    def case() -> str:
        ctrl = planar_ctrl()
        ctrl.reset(Q0_2DOF)
        taus, forces = [], []
        for k in range(200):
            q = Q0_2DOF + (size if k == 100 else 0.0)
            taus.append(ctrl.step(q))
            forces.append(ctrl.estimate.wrench)
        taus, forces = np.array(taus), np.array(forces)
        return (
            f"peak |tau| {np.abs(taus).max():.3g} N·m, "
            f"peak phantom |F| {np.abs(forces).max():.3g} N"
        )

    return case


def reference_step_2dof() -> str:
    ctrl = planar_ctrl()
    target = [0.46 + 0.05, 0.0, 0.15]
    log = sa.simulation.Simulator(ctrl).run(0.6, Q0_2DOF, reference=lambda t: {"position": target})
    err = np.linalg.norm(log.position[-1] - target)
    return f"{torque_figure(log, ctrl.robot)}, final error {err * 1e3:.3f} mm"


def reference_step_panda() -> str:
    ctrl = panda_ctrl()
    p0 = ctrl.robot.compute(Q0_PANDA, np.zeros(7)).position
    target = p0 + [0.1, 0.0, 0.0]
    log = sa.simulation.Simulator(ctrl).run(0.8, Q0_PANDA, reference=lambda t: {"position": target})
    phantom = np.abs(log.wrench_est[:, :3]).max()
    err = np.linalg.norm(log.position[-1] - target)
    return f"{torque_figure(log, ctrl.robot)}, phantom {phantom:.3g} N, error {err * 1e3:.2f} mm"


def out_of_reach() -> str:
    ctrl = planar_ctrl()
    target = [0.8, 0.0, 0.15]  # the arm reaches 0.6 m
    log = sa.simulation.Simulator(ctrl).run(1.0, Q0_2DOF, reference=lambda t: {"position": target})
    return f"{torque_figure(log, ctrl.robot)}, reach {np.linalg.norm(log.position[-1]):.3f} m"


def through_singularity() -> str:
    ctrl = planar_ctrl()
    target = [0.599, 0.0, 0.0]  # just short of the stretched pose
    log = sa.simulation.Simulator(ctrl).run(1.5, Q0_2DOF, reference=lambda t: {"position": target})
    return f"{torque_figure(log, ctrl.robot)}, final q2 {log.q[-1, 1]:.3f} rad"


def joint_limits() -> str:
    ctrl = panda_ctrl()
    robot = ctrl.robot
    p0 = robot.compute(Q0_PANDA, np.zeros(7)).position
    target = p0 - [0.0, 0.0, 0.6]
    log = sa.simulation.Simulator(ctrl).run(2.0, Q0_PANDA, reference=lambda t: {"position": target})
    over = np.maximum(log.q - robot.upper_limits, robot.lower_limits - log.q).max()
    return f"largest excursion past a joint limit {over:.4f} rad ({torque_figure(log, robot)})"


def panda_out_of_reach(offset: list[float]) -> Callable[[], str]:
    def case() -> str:
        ctrl = panda_ctrl()
        robot = ctrl.robot
        target = robot.compute(Q0_PANDA, np.zeros(7)).position + offset
        log = sa.simulation.Simulator(ctrl).run(
            3.5, Q0_PANDA, reference=lambda t: {"position": target}
        )
        short = np.linalg.norm(log.position[-1] - target)
        still = np.abs(log.v[log.t > 3.0]).max()
        return f"{torque_figure(log, robot)}, {short * 1e3:.0f} mm short, |v| {still:.1e} rad/s"

    return case


def panda_turn() -> str:
    ctrl = panda_ctrl()
    robot = ctrl.robot
    start = robot.compute(Q0_PANDA, np.zeros(7)).rotation
    turned = pin.exp3(np.array([0.0, 0.0, 2.5])) @ start
    log = sa.simulation.Simulator(ctrl).run(3.0, Q0_PANDA, reference=lambda t: {"rotation": turned})
    left = np.linalg.norm(pin.log3(turned @ log.rotation[-1].reshape(3, 3).T))
    return f"{torque_figure(log, robot)}, {left * 1e3:.2f} mrad from the target"


def twist_into_joint_limit() -> str:
    robot = scenarios.panda_robot()
    ctrl = scenarios.hand_guiding_controller(robot, "rz")
    twist = sa.simulation.StepForce([0, 0, 0, 0, 0, 1.0], time=0.1)
    log = sa.simulation.Simulator(ctrl, twist).run(8.0, Q0_PANDA)
    inside = np.minimum(log.q - robot.lower_limits, robot.upper_limits - log.q).min()
    return f"{torque_figure(log, robot)}, closest to a limit {inside:.4f} rad over 8 s"


def big_push(robot_name: str) -> Callable[[], str]:
    def case() -> str:
        if robot_name == "panda":
            ctrl, q0, f = panda_ctrl(), Q0_PANDA, [1000.0, 0, 0]
        else:
            ctrl, q0, f = planar_ctrl(), Q0_2DOF, [1e4, 0, 0]
        log = sa.simulation.Simulator(ctrl, sa.simulation.StepForce(f, 0.1)).run(1.0, q0)
        return torque_figure(log, ctrl.robot)

    return case


def payload() -> str:
    ctrl = panda_ctrl()
    log = sa.simulation.Simulator(
        ctrl, plant=scenarios.with_payload(scenarios.panda_robot(), 2.0)
    ).run(2.0, Q0_PANDA)
    drop = np.linalg.norm(log.position[-1] - log.position[0])
    return f"{torque_figure(log, ctrl.robot)}, hand moved {drop * 1e3:.1f} mm"


def delay(periods: int) -> Callable[[], str]:
    def case() -> str:
        ctrl = panda_ctrl()
        sim = sa.simulation.Simulator(
            ctrl, sa.simulation.StepForce([10.0, 0, 0], 0.2), delay=periods
        )
        log = sim.run(1.0, Q0_PANDA)
        return f"{torque_figure(log, ctrl.robot)}, F_est {log.wrench_est[-1, 0]:.2f} N"

    return case


def noise(bits: int, extra: float) -> Callable[[], str]:
    def case() -> str:
        ctrl = panda_ctrl()
        sim = sa.simulation.Simulator(
            ctrl, encoder_resolution=2 * np.pi / 2**bits, encoder_noise=extra, seed=1
        )
        log = sim.run(1.0, Q0_PANDA)
        tail = log.t > 0.3
        f_std = log.wrench_est[tail, :3].std(axis=0).max()
        t_std = log.tau[tail].std(axis=0).max()
        return f"force-estimate std {f_std:.3g} N, torque std {t_std:.3g} N·m"

    return case


def wall(stiffness: float) -> Callable[[], str]:
    def case() -> str:
        ctrl = panda_ctrl()
        p0 = ctrl.robot.compute(Q0_PANDA, np.zeros(7)).position
        env = sa.simulation.SpringDamperPlane(p0, [0, 0, 1.0], stiffness=stiffness)  # touching
        ref = {"position": p0 - [0.0, 0.0, 0.005]}  # pressed 5 mm into it
        log = sa.simulation.Simulator(ctrl, env).run(1.5, Q0_PANDA, reference=lambda t: ref)
        tail = log.t > 1.0
        p2p = np.ptp(log.wrench[tail, 2])
        return f"contact force peak-to-peak over the last 0.5 s {p2p:.3g} N"

    return case


def zero_stiffness() -> str:
    robot = scenarios.planar_robot()
    ctrl = sa.AdmittanceController(
        robot, sa.NonlinearObserver(robot, 100.0), dt=1e-3,
        mass=2.0, damping=100.0, stiffness=[0.0, 1000.0], k1=200.0, k2=200.0,
    )  # fmt: skip
    log = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([5.0, 0, 0], 0.1)).run(1.0, Q0_2DOF)
    speed = np.gradient(log.position[:, 0], log.t)[-100:].mean()
    return f"hand speed along x {speed:.4f} m/s (F / C_d = 0.05)"


def esmo_tiny_eps() -> str:
    robot = scenarios.planar_robot()
    obs = sa.observers.ExtendedSlidingModeObserver(robot, 100.0, eps=1e-7)
    obs.reset(Q0_2DOF)
    t0 = time.perf_counter()
    obs.update(Q0_2DOF, robot.gravity(Q0_2DOF), 1e-3)
    return f"{obs.substeps} sub-steps, one update took {time.perf_counter() - t0:.3f} s"


def shared_observer() -> str:
    robot = scenarios.planar_robot()
    obs = sa.NonlinearObserver(robot, 100.0)
    first = sa.AdmittanceController(robot, obs, dt=1e-3, **scenarios.PAPER_GAINS)
    second = sa.AdmittanceController(robot, obs, dt=1e-3, **scenarios.PAPER_GAINS)
    return f"accepted ({first is not second})"


def bad_log(kind: str) -> Callable[[], str]:
    def case() -> str:
        log = sa.simulation.Simulator(planar_ctrl()).run(0.01, Q0_2DOF)
        with tempfile.TemporaryDirectory() as tmp:
            path = log.save(Path(tmp) / "log.npz")
            data = path.read_bytes()
            if kind == "truncated":
                path.write_bytes(data[: len(data) // 2])
            elif kind == "random":
                path.write_bytes(np.random.default_rng(0).bytes(len(data)))
            else:
                log.tau = log.tau[:-3]
                log.save(path)
            sa.simulation.SimulationLog.load(path)
        return "loaded without error"

    return case


CASES: dict[str, Callable[[], str]] = {
    "one task axis (Panda, z)": one_axis,
    "one joint": one_joint,
    "glitch +0.01 rad (2-DOF)": glitch(0.01),
    "glitch +1 rad (2-DOF)": glitch(1.0),
    "glitch 2 pi wrap (2-DOF)": glitch(2 * np.pi),
    "reference step 5 cm (2-DOF)": reference_step_2dof,
    "reference step 10 cm (Panda)": reference_step_panda,
    "reference out of reach (2-DOF)": out_of_reach,
    "reference to the stretched pose (2-DOF)": through_singularity,
    "reference 0.6 m down (Panda)": joint_limits,
    "reference 0.5 m out, out of reach (Panda)": panda_out_of_reach([0.5, 0.0, 0.0]),
    "reference 0.6 m aside, 0.3 m up (Panda)": panda_out_of_reach([0.0, 0.6, 0.3]),
    "reference turned 2.5 rad about z (Panda)": panda_turn,
    "hand-guiding twist into a joint limit, 8 s": twist_into_joint_limit,
    "1 kN push (Panda)": big_push("panda"),
    "10 kN push (2-DOF)": big_push("2dof"),
    "2 kg payload 10 cm past the TCP (Panda)": payload,
    "2 periods of delay (Panda)": delay(2),
    "20-bit encoders (Panda)": noise(20, 0.0),
    "20-bit + 1e-5 rad noise (Panda)": noise(20, 1e-5),
    "wall 1e4 N/m (Panda presets)": wall(1e4),
    "wall 1e5 N/m (Panda presets)": wall(1e5),
    "wall 1e6 N/m (Panda presets)": wall(1e6),
    "stiffness 0 on x (2-DOF)": zero_stiffness,
    "ESMO eps = 1e-7": esmo_tiny_eps,
    "one observer, two controllers": shared_observer,
    "truncated log file": bad_log("truncated"),
    "random-bytes log file": bad_log("random"),
    "log with inconsistent lengths": bad_log("inconsistent"),
}


def main(argv: list[str] | None = None) -> int:
    """Run the cases and print one line each."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", help="run only the cases whose name contains this text")
    args = parser.parse_args(argv)
    width = max(len(n) for n in CASES)
    for name, case in CASES.items():
        if args.only and args.only not in name:
            continue
        print(f"{name:<{width}}  {run_guarded(case)}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
