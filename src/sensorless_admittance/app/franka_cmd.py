"""``sensorless-admittance franka``: the demo's hold, push, release on a real or simulated Franka.

It connects to the robot at ``--host`` through libfranka (the ``franka``
extra), holds the hand where it is for the run (6 s: a push on the hand is
expected from 2 to 4 s, by a person, or by ``make franka-sim``'s simulated
robot), prints what the controller read and how far the hand yielded, and
writes the log and plots. Safety first on a real arm: see the README's "On
a Franka".
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..loop import run as run_loop
from ..robot import FRAME_TYPES, RobotModel
from ..simulation import SimulationLog
from ..status import Status
from . import scenarios
from .progress import ProgressBar

HOLD, PUSH = (0.0, 2.0), (2.0, 4.0)  # the phases of the demo [s]; release from 4 s on


def add_parser(sub: Any, floats: Callable[[str], list[float]]) -> None:
    """Add the ``franka`` command to the CLI's sub-parsers."""
    p = sub.add_parser(
        "franka",
        help="hold, push, release on a Franka (FR3, Panda) through libfranka",
        description=__doc__.split("\n\n")[1].replace("\n", " "),
    )
    p.add_argument("--host", required=True,
                   help="the robot's address (127.0.0.1: make franka-sim's robot)")  # fmt: skip
    p.add_argument("--urdf", type=Path, required=True,
                   help="the arm's description file, with its hand")  # fmt: skip
    p.add_argument("--ee-frame", required=True, help="the hand's frame, e.g. fr3_hand_tcp")
    p.add_argument("--frame-type", choices=sorted(FRAME_TYPES),
                   help="which frame --ee-frame is where several share its name")  # fmt: skip
    p.add_argument(
        "--locked-joints",
        help="comma-separated joints to lock (default: the URDF's prismatic finger joints)",
    )
    p.add_argument(
        "--armature", type=floats, default=None,
        help="rotor inertia per joint, comma-separated [kg m^2] (the simulated FR3's: "
        "0.195,0.195,0.195,0.195,0.074,0.074,0.074; default none)",
    )  # fmt: skip
    p.add_argument(
        "--identified", type=Path, default=None, metavar="PARAMETERS_JSON",
        help="the model identify --franka found (its parameters.json: rotor inertia, "
        "friction, bodies, payload), applied to the URDF's",
    )  # fmt: skip
    p.add_argument("--duration", type=float, default=6.0, help="run length [s] (default 6)")
    p.add_argument("--out", type=Path, default=Path("out/franka"),
                   help="output folder (default out/franka)")  # fmt: skip
    p.add_argument("--no-plots", action="store_true", help="write the log only")


def model_of(args: argparse.Namespace) -> RobotModel:
    """The arm's model from the command line: its URDF, fingers locked, the rotor inertias."""
    import pinocchio as pin

    if args.locked_joints is None:
        full = pin.buildModelFromUrdf(str(args.urdf))
        locked = [
            full.names[i]
            for i in range(1, full.njoints)
            if full.joints[i].shortname().startswith("JointModelP") and "finger" in full.names[i]
        ]
    else:
        locked = [j for j in args.locked_joints.split(",") if j]
    robot = RobotModel.from_urdf(
        args.urdf, args.ee_frame, locked_joints=locked, frame_type=args.frame_type
    )
    robot = robot if args.armature is None else robot.with_armature(args.armature)
    if getattr(args, "identified", None) is not None:
        from ..identification import IdentificationResult

        robot = IdentificationResult.load(args.identified).apply(robot)
    return robot


def summary(log: SimulationLog, stiffness: float) -> list[str]:
    """What the run read and did, phase by phase: the lines printed."""
    hold = log.mask(*HOLD)
    base = log.position[hold].mean(axis=0) if hold.any() else log.position[0]
    lines = [f"{'phase':10s} {'force read [N]':>26s} {'|F| [N]':>8s} {'hand moved [mm]':>16s}"]
    for name, (t0, t1) in (("hold", HOLD), ("push", PUSH), ("release", (PUSH[1], np.inf))):
        m = log.mask(t0 + 0.5 * (t1 - t0 if np.isfinite(t1) else 1.0), t1)
        if not m.any():
            continue
        f = log.wrench_est[m, :3].mean(axis=0)
        moved = 1e3 * (log.position[m].mean(axis=0) - base)
        lines.append(
            f"{name:10s} {np.array2string(f, precision=2, suppress_small=True):>26s} "
            f"{np.linalg.norm(f):8.2f} {np.array2string(moved, precision=1):>16s}"
        )
    lines.append(f"(the second half of each phase; a push of F yields F/K = F/{stiffness:g} m)")
    return lines


def run(args: argparse.Namespace) -> int:
    """Run the demo on the robot; 3 if it ended in a fault."""
    from ..hardware import Franka

    robot = model_of(args)
    ctrl = scenarios.panda_controller(robot)
    print(f"{robot.nv} joints, axes {','.join(robot.axes)} at {robot.ee_frame}; connecting to "
          f"{args.host} ...")  # fmt: skip
    print(f"hold until {PUSH[0]:g} s, push the hand {PUSH[0]:g}-{PUSH[1]:g} s, then let go; "
          "the user stop in reach")  # fmt: skip
    with Franka(args.host, robot) as arm:
        log = run_loop(ctrl, arm, args.duration, progress=ProgressBar("running"))
    print()
    for line in summary(log, float(ctrl.admittance.stiffness[0, 0])):
        print(line)
    counts = log.status_counts()
    if counts:
        print("safety flags (steps of %d): " % len(log.t)
              + ", ".join(f"{k.replace('_', ' ')} {n}" for k, n in counts.items()))  # fmt: skip
    periods = np.diff(log.t)
    if periods.size:
        print(f"periods: {np.median(periods) * 1e3:.3g} ms median, {periods.max() * 1e3:.3g} ms "
              f"longest; step {np.median(log.step_time) * 1e6:.0f} us median")  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    written = [log.save(args.out / "log.npz")]
    if not args.no_plots:
        from . import plotting

        phases = {"hold": HOLD, "push": PUSH, "release": (PUSH[1], args.duration)}
        logs = {"proposed observer": log}
        written.append(plotting.plot_forces(logs, args.out / "forces.png", phases))
        written.append(plotting.plot_positions(logs, args.out / "positions.png", phases))
        written.append(plotting.plot_torques(logs, args.out / "torques.png", phases))
        written.append(plotting.plot_status(log, args.out / "status.png", phases))
    print("\nwrote:")
    for p in written:
        print(f"  {p}")
    if np.any(log.flagged(Status.FAULT)):
        t = log.t[np.flatnonzero(log.flagged(Status.FAULT))[0]]
        print(f"error: the controller faulted at t = {t:.3f} s and stopped the robot "
              f"({Status(int(log.status[-1]))})", file=sys.stderr)  # fmt: skip
        return 3
    return 0
