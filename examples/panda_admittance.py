"""Franka Panda under force-sensorless admittance control: the control loop, written out.

The Panda (example-robot-data, fingers locked) controls all six axes at
``panda_hand_tcp`` from joint positions alone: it holds still, moves, comes
down onto a table and rests on it, takes a push from the side, and leaves.
A simulated arm stands in for the real one; on a robot, the loop is the same
with ``q`` read from the encoders and ``tau`` sent to the drives.

Headless by default: prints a summary, writes ``replay.html`` (self-contained
meshcat replay), PNG plots and ``log.npz`` into ``--out``. ``--live`` also
plays the run in a meshcat viewer in real time.

    python examples/panda_admittance.py [--observer proposed] [--live] [--out out/panda]
                                        [--plant {pinocchio,mujoco}] [--substeps 10]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import sensorless_admittance as sa
from sensorless_admittance.app import metrics, outputs, scenarios
from sensorless_admittance.visualization import Viewer


def main(argv: list[str] | None = None) -> int:
    """Run the demo; return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--observer", choices=sa.available_observers(), default="proposed")
    parser.add_argument("--duration", type=float, default=6.0, help="simulated time [s]")
    parser.add_argument("--out", type=Path, default=Path("out/panda"), help="output folder")
    parser.add_argument("--live", action="store_true", help="also play it in a live viewer")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument(
        "--plant",
        choices=("pinocchio", "mujoco"),
        default="pinocchio",
        help="the simulated arm: the library's RK4 plant, or MuJoCo (a table of real contact "
        "geometry; needs the mujoco extra)",
    )
    parser.add_argument(
        "--substeps",
        type=int,
        default=10,
        help="RK4 steps of the simulated arm per control period (1: fastest, within 3e-6 rad)",
    )
    args = parser.parse_args(argv)
    if args.substeps < 1:
        parser.error("--substeps must be >= 1")
    dt = 1e-3  # control period [s]

    # The robot model, an observer that sees joint positions only, and the controller.
    robot = sa.RobotModel.from_example_robot_data("panda")  # six axes at panda_hand_tcp
    # (the momentum observer has a gain, not a bandwidth; the Kalman observer's 290 rad/s
    # rises faster than the proposed observer's 250 with under half its encoder noise)
    params = {"momentum": {"gain": 100.0}, "kalman": {"omega": 290.0}}.get(
        args.observer, {"omega": 250.0}
    )
    observer = sa.make_observer(args.observer, robot, **params)
    K = np.array([1000.0, 1000.0, 1000.0, 100.0, 100.0, 100.0])  # stiffness [N/m, N·m/rad]
    M = np.array([2.0, 2.0, 2.0, 0.1, 0.1, 0.1])  # mass [kg, kg·m²]
    zeta = np.array([2.0, 2.0, 2.0, 1.0, 1.0, 1.0])  # damping ratios: no limit cycle on walls
    C = 2 * zeta * np.sqrt(K * M)  # damping [N·s/m, N·m·s/rad]
    ctrl = sa.AdmittanceController(
        robot, observer, mass=M, damping=C, stiffness=K, k1=100, k2=100, dt=dt
    )  # torque limits (URDF) and a 1000 N·m/s rate limit are on by default

    # The world: a table, a side push and a reference path; a simulated Panda in it.
    demo = scenarios.contact_demo(ctrl, scenarios.PANDA_Q0, duration=args.duration,
                                  engine=args.plant)  # fmt: skip
    plant = demo.simulator.plant  # sa.simulation.Plant, or a MujocoPlant
    n = round(args.duration / dt) + 1
    log = sa.simulation.SimulationLog.for_robot(n, robot, {"observer": args.observer})
    viewer = Viewer(robot) if args.live else None
    show = outputs.live_callback(viewer) if viewer else None  # draws frames at real-time pace
    if viewer:
        viewer.draw_environment(demo.environment, surfaces=demo.surfaces)
        print(f"live viewer: {viewer.url}")
        if sys.stdin.isatty():
            input("open it in a browser, then press Enter ")

    q, v = demo.q0.copy(), np.zeros(robot.nv)  # the true state; the controller sees q only
    h = dt / args.substeps  # the simulated arm's integration step
    wall = time.perf_counter()
    for k in range(n):  # the control loop, one period per pass
        t, step_time = k * dt, 0.0
        if k == 0:
            ctrl.reset(q)  # hold the current pose
            ctrl.set_reference(**demo.reference(t))
        else:
            ctrl.set_reference(**demo.reference(t))
            t0 = time.perf_counter()
            ctrl.step(q)  # measured joint positions in, joint torque out (ctrl.tau)
            step_time = time.perf_counter() - t0
        motion = plant.ee_motion(q, v)
        wrench = plant.wrench(t, q, v)  # the truth (contacts, push), for the log only
        log.record(k, t, q, v, q, motion, wrench, ctrl, step_time)
        if show:
            show(t, q, wrench, ctrl)
        q, v = plant.integrate(t, q, v, ctrl.tau, h, args.substeps)  # tau over one period
    wall = time.perf_counter() - wall
    if viewer:
        viewer.close()  # stops its meshcat server

    print(metrics.contact_summary(demo, log).table())
    if not viewer:
        speed = args.duration / wall
        print(f"\nsimulated {args.duration:g} s in {wall:.2f} s ({speed:.1f}x real time)")
    written = outputs.write_outputs(demo, log, args.out, plots=not args.no_plots)
    print("\nwrote:\n" + "\n".join(f"  {p}" for p in written))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
