"""A Franka under force-sensorless admittance control: the robot loop on the public API.

Connects to a Franka (FR3 or Panda) through libfranka (``pip install
sensorless-admittance[franka]``), holds the hand where it is for six seconds
and yields to a push on it, then prints what it read. Try it on the
simulated FR3 first: ``make franka-sim`` in one terminal (it pushes 10 N
along +y from 2 to 4 s), then

    python examples/franka_admittance.py --host 127.0.0.1 --urdf path/to/fr3.urdf

On a real arm: the user stop in reach, the arm clear, a start pose away
from its limits (README, "On a Franka").
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import sensorless_admittance as sa
from sensorless_admittance.hardware import Franka


def main() -> int:
    """Run the hold-push-release on the robot; 3 if the controller faulted."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--host", required=True, help="the robot's address")
    parser.add_argument("--urdf", type=Path, required=True, help="the arm's URDF, with its hand")
    parser.add_argument("--ee-frame", default="fr3_hand_tcp", help="the hand's frame")
    parser.add_argument("--duration", type=float, default=6.0, help="run length [s]")
    args = parser.parse_args()

    # the model: the arm with its hand, fingers locked, and the rotor inertias a URDF
    # lacks (here the simulated FR3's; identify a real arm's)
    robot = sa.RobotModel.from_urdf(
        args.urdf, args.ee_frame, locked_joints=["fr3_finger_joint1", "fr3_finger_joint2"]
    ).with_armature([0.195] * 4 + [0.074] * 3)
    # 1000 N/m and 2 kg per translational axis, damping ratio 2 (1 gives the dry friction
    # a stick-slip cycle to feed); 100 N·m/rad and 0.1 kg·m² per rotation, critically damped
    stiff = np.array([1000.0, 1000.0, 1000.0, 100.0, 100.0, 100.0])
    mass = np.array([2.0, 2.0, 2.0, 0.1, 0.1, 0.1])
    ratio = np.array([2.0, 2.0, 2.0, 1.0, 1.0, 1.0])
    ctrl = sa.AdmittanceController(
        robot, sa.NonlinearObserver(robot, omega=250.0),
        mass=mass, damping=2.0 * ratio * np.sqrt(stiff * mass), stiffness=stiff,
        k1=100.0, k2=100.0, dt=Franka.dt,
    )  # fmt: skip

    # the loop: reset from the first state, the measured period every step, tau - g sent
    # (the drives add gravity), a controlled stop on a fault; the robot stopped on any exit
    with Franka(args.host, robot) as arm:
        log = sa.run(ctrl, arm, args.duration)

    push = log.mask(3.0, 4.0)
    rest = log.mask(1.0, 2.0)
    print(f"force read during the push: {np.round(log.wrench_est[push, :3].mean(axis=0), 2)} N")
    moved = 1e3 * (log.position[push].mean(axis=0) - log.position[rest].mean(axis=0))
    print(f"the hand yielded {np.round(moved, 1)} mm (F/K: 1 mm per N)")
    print(f"status flags over the run: {log.status_counts() or 'none'}")
    return 3 if ctrl.faulted else 0


if __name__ == "__main__":
    raise SystemExit(main())
