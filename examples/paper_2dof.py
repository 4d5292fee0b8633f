"""Reproduce the paper's 2-DOF study (Dao, Kwak & Ahn, ICMT 2022, Section IV).

The paper's arm holds a constant pose; at t = 0.2 s a 10 N step force pushes
its tip in x and in z. Each observer (the proposed one, the ESO, the ESMO and
the generalized momentum observer) estimates that force from joint positions
only, and the admittance controller yields F/K_d = 10 mm along it. Prints a
metrics table and writes the paper's three figures as PNGs.

    python examples/paper_2dof.py [--out out/paper_2dof] [--duration 1.0] [--no-plots]
                                  [--plant {pinocchio,mujoco}]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import sensorless_admittance as sa
from sensorless_admittance.app.metrics import format_table, step_metrics
from sensorless_admittance.app.scenarios import planar_ik

LABELS = {"proposed": "Proposed", "eso": "ESO", "esmo": "ESMO", "momentum": "GMO"}
GAINS = {"mass": 2.0, "damping": 50.0, "stiffness": 1000.0, "k1": 200.0, "k2": 200.0}
FORCE, T_STEP = (10.0, 0.0, 10.0), 0.2  # step force in world x and z [N], at [s]


def run(
    name: str, duration: float, dt: float, plant: str = "pinocchio"
) -> sa.simulation.SimulationLog:
    """One observer on the paper's scenario (``plant``: ``"pinocchio"`` or ``"mujoco"``)."""
    robot = sa.RobotModel.from_urdf(sa.planar_2dof_urdf(), "ee", axes=("x", "z"))
    params = {"gain": 100.0} if name == "momentum" else {"omega": 100.0}  # [1/s], [rad/s]
    observer = sa.make_observer(name, robot, **params)
    ctrl = sa.AdmittanceController(
        robot, observer, dt=dt, torque_limits=None, torque_rate_limit=None,
        contact_stability=None, **GAINS,
    )  # fmt: skip  # the paper has no torque limits, nor a contact-stability mechanism
    sim = sa.simulation.Simulator(
        ctrl, sa.simulation.StepForce(FORCE, time=T_STEP), engine=plant
    )  # RK4 at dt / 10
    return sim.run(duration, q0=planar_ik(0.46, 0.15))  # tip at x = 0.46 m, z = 0.15 m


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("out/paper_2dof"), help="output folder")
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time [s]")
    parser.add_argument("--dt", type=float, default=1e-3, help="control period [s]")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument(
        "--plant",
        choices=("pinocchio", "mujoco"),
        default="pinocchio",
        help="the simulated arm: the library's RK4 plant, or MuJoCo (needs the mujoco extra)",
    )
    args = parser.parse_args(argv)

    logs = {label: run(name, args.duration, args.dt, args.plant) for name, label in LABELS.items()}
    stiffness = GAINS["stiffness"] * np.eye(2)
    print(
        f"Paper 2-DOF study: step force {FORCE[0]:g} N in x and {FORCE[2]:g} N in z at "
        f"t = {T_STEP} s, omega = 100 rad/s, dt = {args.dt * 1e3:g} ms"
    )
    print(
        format_table([(label, step_metrics(log, T_STEP, stiffness)) for label, log in logs.items()])
    )
    args.out.mkdir(parents=True, exist_ok=True)
    written = [log.save(args.out / f"log_{label.lower()}.npz") for label, log in logs.items()]
    if not args.no_plots:
        from sensorless_admittance.app import plotting

        paper = {k: logs[k] for k in ("ESO", "ESMO", "Proposed")}
        written.append(plotting.plot_forces(paper, args.out / "fig3_force_estimation.png"))
        written.append(plotting.plot_positions(paper, args.out / "fig4_position_tracking.png"))
        written.append(plotting.plot_torques(paper, args.out / "fig5_control_torques.png"))
        written.append(plotting.plot_velocity_error(logs, args.out / "velocity_error.png"))
    print("\nwrote:\n" + "\n".join(f"  {p}" for p in written))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
