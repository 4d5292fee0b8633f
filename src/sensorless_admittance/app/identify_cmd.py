"""``sensorless-admittance identify``: excite, record, fit, validate, write the parameters.

On a simulated Panda (default) the plant carries what the URDF lacks, the
published joint friction (Gaz et al. 2019) and a payload, and the encoders
quantise to ``--encoder-bits``; another arm (``--robot NAME`` or ``--urdf
PATH --ee-frame NAME``) gets viscous and Coulomb friction of 1 % of each
joint's effort limit (per rad/s, and at speed) instead. With ``--log PATH``
the procedure fits a recorded ``.npz`` (``t``, ``q``, ``tau``, as
``ExcitationRecord.save`` writes). ``--plant mujoco`` excites a MuJoCo plant
instead, which also has rotor inertia, dry friction and damping in its joints (no
URDF has them); ``--franka HOST`` excites a Franka through libfranka from where it
stands (give its URDF with its hand, ``--urdf`` and ``--ee-frame``). ``--fit-armature``
fits a rotor inertia per joint too, ``--fit-links`` the bodies' inertial
parameters (the URDF's as the prior).
It writes ``parameters.json`` (friction, payload, validation report),
``report.txt``, ``excitation.npz`` (when simulated) and ``identification.png``.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ParameterError
from ..friction import ViscousCoulomb, panda_friction
from ..hardware.interface import RobotInterface
from ..identification import (
    ExcitationRecord,
    IdentificationResult,
    excitation_trajectory,
    identify,
    record_excitation,
    run_excitation,
)
from ..robot import FRAME_TYPES, RobotModel
from ..simulation import Encoder
from . import scenarios

PAYLOAD_COM = (0.02, -0.01, 0.08)  # the simulated payload's centre of mass, TCP frame [m]
PAYLOAD_MASS = 0.5  # [kg]
TWENTY_BITS = 2 * np.pi / 2**20  # encoder resolution [rad]
# the MuJoCo plant's joints: what a geared arm has and its URDF does not
MUJOCO_ARMATURE = 0.1  # rotor inertia [kg·m²]
MUJOCO_FRICTIONLOSS = 0.5  # dry friction [N·m]
MUJOCO_DAMPING = 0.3  # viscous friction [N·m·s/rad]


def add_parser(sub: Any, positive: Callable[[str], float], bits: Callable[[str], int]) -> None:
    """Add the ``identify`` command to the CLI's sub-parsers."""
    p = sub.add_parser(
        "identify",
        help="identify joint friction and a payload from joint positions and torques",
        description=__doc__.split("\n\n")[1].replace("\n", " "),
    )
    which = p.add_mutually_exclusive_group()
    which.add_argument("--robot", metavar="NAME",
                       help="an arm of example-robot-data (default: the Panda)")  # fmt: skip
    which.add_argument("--urdf", type=Path, help="the arm's description file (with --ee-frame)")
    p.add_argument("--ee-frame", help="end-effector frame (needed with --urdf)")
    p.add_argument(
        "--frame-type",
        choices=sorted(FRAME_TYPES),
        help="which frame --ee-frame and --payload-frame are where names repeat",
    )
    source = p.add_mutually_exclusive_group()
    source.add_argument("--log", type=Path, default=None, help="fit this recorded .npz instead")
    source.add_argument(
        "--franka",
        metavar="HOST",
        help="excite a Franka at HOST through libfranka, from where it stands",
    )
    source.add_argument(
        "--plant", choices=("library", "mujoco"), default="library",
        help="the simulated arm: the library's plant (default) or MuJoCo with rotor inertia "
        f"{MUJOCO_ARMATURE:g} kg·m², dry friction {MUJOCO_FRICTIONLOSS:g} N·m and damping "
        f"{MUJOCO_DAMPING:g} N·m·s/rad per joint",
    )  # fmt: skip
    p.add_argument("--fit-armature", action="store_true",
                   help="also fit a rotor inertia per joint")  # fmt: skip
    p.add_argument(
        "--fit-links", action="store_true",
        help="also fit the bodies' inertial parameters (the URDF's as the prior)",
    )  # fmt: skip
    p.add_argument(
        "--sampled-torque", action="store_true",
        help="with --log: its torques were sampled at each time (a torque sensor's), not "
        "commands held over the period after it (what the library records)",
    )  # fmt: skip
    p.add_argument(
        "--min-speed", type=float, default=0.2,
        help="a joint's samples slower than this are left out of the fit, where dry friction "
        "may stick [rad/s] (default 0.2; 0 keeps every sample)",
    )  # fmt: skip
    p.add_argument(
        "--duration", type=positive, default=30.0, help="excitation length [s] (default 30)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the excitation (default 0)")
    p.add_argument(
        "--friction",
        choices=("sigmoid", "viscous_coulomb"),
        default="sigmoid",
        help="friction model fitted (default sigmoid, Gaz et al.)",
    )
    p.add_argument(
        "--payload-frame",
        help="frame of the payload to identify (default: the end-effector frame); 'none' for none",
    )
    p.add_argument(
        "--plant-payload",
        type=float,
        default=0.5,
        help=f"mass of the simulated payload [kg] at {PAYLOAD_COM} m in the payload frame "
        "(default 0.5)",
    )
    p.add_argument(
        "--encoder-bits", type=bits, default=20, help="simulated encoder resolution (default 20)"
    )
    p.add_argument("--out", type=Path, default=Path("out/identify"), help="output folder")
    p.add_argument("--no-plots", action="store_true", help="skip identification.png")


def run(args: argparse.Namespace) -> int:
    """Run the identification for parsed arguments; print the report."""
    if args.sampled_torque and args.log is None:
        raise ParameterError(
            "--sampled-torque", "without --log",
            "--log FILE: the torques this command records itself are held commands",
        )  # fmt: skip
    robot, name = _robot(args)
    chosen = args.payload_frame or robot.ee_frame
    frame = None if chosen.lower() == "none" else chosen
    args.out.mkdir(parents=True, exist_ok=True)
    truth = None
    if args.franka is not None:
        from ..hardware.franka import Franka

        record = _on_robot(Franka(args.franka, robot), robot, args, frame)
        print(f"  recorded {record.t.size} samples: {record.save(args.out / 'excitation.npz')}")
    elif args.log is None:
        if name == "Panda":
            plant, kind = robot.with_friction(panda_friction()), "Gaz friction"
        else:
            effort = np.where(np.isfinite(robot.effort_limits) & (robot.effort_limits > 0),
                              robot.effort_limits, 10.0)  # fmt: skip
            friction = ViscousCoulomb(0.01 * effort, 0.01 * effort, nv=robot.nv)
            plant, kind = robot.with_friction(friction), "viscous and Coulomb friction"
        if args.plant_payload > 0 and frame is not None:
            plant = plant.with_payload(args.plant_payload, PAYLOAD_COM, frame=frame,
                                       frame_type=args.frame_type)  # fmt: skip
        truth = plant
        traj = excitation_trajectory(robot, args.duration, seed=args.seed, payload_frame=frame)
        print(
            f"exciting a simulated {name} ({kind}, {args.plant_payload:g} kg payload, "
            f"{args.encoder_bits}-bit encoders) for {args.duration:g} s, "
            f"regressor condition number {traj.condition_number:.1f}"
        )
        enc = Encoder(resolution=2 * np.pi / 2**args.encoder_bits)
        if args.plant == "mujoco":
            from ..simulation.mujoco_plant import MujocoPlant
            from ..simulation.simulated_robot import SimulatedRobot

            print(f"  on MuJoCo, its joints with rotor inertia {MUJOCO_ARMATURE:g} kg·m², dry "
                  f"friction {MUJOCO_FRICTIONLOSS:g} N·m and damping {MUJOCO_DAMPING:g} "
                  "N·m·s/rad")  # fmt: skip
            mj = MujocoPlant(plant, timestep=1e-4, armature=MUJOCO_ARMATURE,
                             damping=MUJOCO_DAMPING, frictionloss=MUJOCO_FRICTIONLOSS)  # fmt: skip
            arm = SimulatedRobot(mj, 1e-3, traj.q0, substeps=10, encoder=enc)
            record = run_excitation(arm, robot, traj)
        else:
            record = record_excitation(plant, robot, traj, encoder=enc)
        print(f"  recorded {record.t.size} samples: {record.save(args.out / 'excitation.npz')}")
    else:
        record = ExcitationRecord.load(args.log)
        print(f"fitting {args.log} ({record.t.size} samples)")
    result = identify(robot, record.t, record.q, record.tau, friction=args.friction,
                      payload_frame=frame, armature=args.fit_armature,
                      links=args.fit_links, held=not args.sampled_torque,
                      min_speed=args.min_speed)  # fmt: skip
    text = report(result, truth, args.plant_payload if truth is not None else None)
    print(text)
    path = args.out / "parameters.json"
    path.write_text(json.dumps(result.to_dict(), indent=2) + "\n", encoding="utf-8")
    (args.out / "report.txt").write_text(text + "\n", encoding="utf-8")
    print(f"\nwrote:\n  {path}\n  {args.out / 'report.txt'}")
    if not args.no_plots:
        print(f"  {plot(result, robot, truth, args.out / 'identification.png')}")
    return 0


def _on_robot(arm: RobotInterface, robot: RobotModel, args: argparse.Namespace,
              frame: str | None) -> ExcitationRecord:  # fmt: skip
    """The excitation on a real robot, from the pose it stands in (read first)."""
    try:
        home = arm.start().q.copy()
    finally:  # stopped on the way out, whatever happens
        arm.stop()
    traj = excitation_trajectory(robot, args.duration, seed=args.seed, q0=home,
                                 payload_frame=frame)  # fmt: skip
    print(f"exciting the robot for {args.duration:g} s from where it stands, regressor "
          f"condition number {traj.condition_number:.1f}")  # fmt: skip
    return run_excitation(arm, robot, traj)


def _robot(args: argparse.Namespace) -> tuple[RobotModel, str]:
    """The arm ``identify`` works on, and what to call it."""
    if args.franka is not None:  # the arm's URDF with its hand, the fingers locked
        if args.urdf is None or args.ee_frame is None:
            raise ParameterError(
                "--franka", args.franka, "--urdf and --ee-frame too: the arm's URDF with its hand"
            )
        from .franka_cmd import model_of

        spec = argparse.Namespace(urdf=args.urdf, ee_frame=args.ee_frame, locked_joints=None,
                                  armature=None, frame_type=args.frame_type)  # fmt: skip
        return model_of(spec), args.urdf.name
    if args.urdf is not None:
        if args.ee_frame is None:
            raise ParameterError("--ee-frame", None, "the end-effector frame of the --urdf")
        robot = RobotModel.from_urdf(args.urdf, args.ee_frame, frame_type=args.frame_type)
        return robot, args.urdf.name
    if args.robot is not None and args.robot != "panda":
        robot = RobotModel.from_example_robot_data(
            args.robot, args.ee_frame, frame_type=args.frame_type
        )
        return robot, args.robot
    if args.ee_frame is not None:
        return RobotModel.from_example_robot_data("panda", args.ee_frame), "Panda"
    return scenarios.panda_robot(), "Panda"


def realistic(robot: RobotModel, duration: float, seed: int) -> tuple[RobotModel, RobotModel]:
    """A plant with Gaz friction and a 0.5 kg payload, and the model identified on it.

    Excites the plant for ``duration`` seconds (20-bit encoders), identifies
    sigmoid friction and the payload at the TCP, prints the report; returns
    ``(plant, identified model)``.
    """
    plant = robot.with_friction(panda_friction()).with_payload(PAYLOAD_MASS, PAYLOAD_COM)
    traj = excitation_trajectory(robot, duration, seed=seed)
    print(f"exciting the arm for {duration:g} s to identify its friction and payload ...")
    record = record_excitation(plant, robot, traj, encoder=Encoder(resolution=TWENTY_BITS))
    result = identify(robot, record.t, record.q, record.tau, payload_frame=robot.ee_frame)
    print(report(result, plant, PAYLOAD_MASS))
    return plant, result.apply(robot)


def before_after(before: Any, after: Any) -> str:
    """Force-estimate error of the demo on the URDF model and on the identified one."""

    def rms(log: Any, moving: bool) -> float:
        err = log.wrench_est[:, :3] - log.wrench[:, :3]
        sel = np.ones(len(log.t), dtype=bool) if moving else np.abs(log.wrench[:, 2]) > 0.5
        return float(np.sqrt(np.mean(np.sum(err[sel] ** 2, axis=1))))

    rows = [
        ("force-estimate error, whole run (RMS)", rms(before, True), rms(after, True)),
        ("force-estimate error, in contact (RMS)", rms(before, False), rms(after, False)),
    ]
    lines = ["", f"{'':40s} {'URDF model':>12s} {'identified':>12s}"]
    lines += [f"{name:40s} {a:10.3f} N {b:10.3f} N" for name, a, b in rows]
    return "\n".join(lines)


def report(result: IdentificationResult, truth: RobotModel | None, mass: float | None) -> str:
    """The fitted parameters and the validation, as text."""
    rep = result.report
    lines = [f"friction ({result.friction.to_dict()['model']}):"]
    for key, value in result.friction.to_dict().items():
        if isinstance(value, list):
            lines.append(f"  {key:15s} " + " ".join(f"{v:8.4f}" for v in value))
    if result.armature is not None:
        lines.append("  rotor inertia   " + " ".join(f"{v:8.4f}" for v in result.armature)
                     + "  [kg·m²]")  # fmt: skip
    if result.inertial is not None:
        line = "bodies: fitted, the URDF's as the prior"
        if result.unphysical:
            line += f" (as fitted, unphysical alone: {', '.join(result.unphysical)})"
        lines.append(line)
    if result.payload is not None:
        p = result.payload
        line = f"payload on {p.frame}: mass {p.mass:.4f} kg, com {np.round(p.com * 1e3, 2)} mm"
        if mass:
            err = np.linalg.norm(p.com - np.asarray(PAYLOAD_COM)) * 1e3
            line += f" (true {mass:g} kg, {100 * (p.mass / mass - 1):+.2f} %; com off {err:.2f} mm)"
        lines.append(line)
    lines.append(f"held-out samples {rep.samples[1]}, fitted on {rep.samples[0]}")
    lines.append("  torque RMS before [N·m] " + " ".join(f"{v:7.4f}" for v in rep.rms_before))
    lines.append("  torque RMS after  [N·m] " + " ".join(f"{v:7.4f}" for v in rep.rms_per_joint))
    lines.append(f"regressor condition number (columns normalised) {rep.condition_number:.1f}")
    return "\n".join(lines)


def plot(result: IdentificationResult, robot: RobotModel, truth: RobotModel | None,
         path: Path) -> Path:  # fmt: skip
    """Friction curves, held-out RMS bars, and measured against predicted torque.

    The friction per joint (identified, and the plant's when simulated); the torque of
    the joint the URDF got most wrong, on the held-out samples.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = robot.nv
    fig, axes = plt.subplots(3, 1, figsize=(9, 10), constrained_layout=True)
    v = np.linspace(-1.0, 1.0, 401)
    vv = v[:, None] * np.ones(n)
    fitted = result.friction.torque(vv)
    for j in range(n):
        (line,) = axes[0].plot(v, fitted[:, j], label=robot.joint_names_by_coordinate[j])
        if truth is not None and truth.friction is not None:
            axes[0].plot(v, truth.friction.torque(vv)[:, j], ":", color=line.get_color())
    axes[0].set_xlabel("joint velocity [rad/s]")
    axes[0].set_ylabel("friction torque [N·m]")
    title = "identified friction (solid)" + (", plant's (dotted)" if truth is not None else "")
    axes[0].set_title(title)
    axes[0].legend(fontsize=7, ncol=4)
    axes[0].grid(True, alpha=0.3)
    x = np.arange(n)
    rep = result.report
    axes[1].bar(x - 0.2, rep.rms_before, 0.4, label="URDF model")
    axes[1].bar(x + 0.2, rep.rms_per_joint, 0.4, label="identified")
    axes[1].set_yscale("log")
    axes[1].set_xticks(x, robot.joint_names_by_coordinate, fontsize=7)
    axes[1].set_ylabel("held-out torque RMS error [N·m]")
    axes[1].legend()
    axes[1].grid(True, axis="y", alpha=0.3)
    if rep.times is not None and rep.measured is not None and rep.predicted is not None:
        j = int(np.argmax(rep.rms_before))
        axes[2].plot(rep.times, rep.measured[:, j], "k", lw=2.0, label="measured (filtered)")
        axes[2].plot(rep.times, rep.predicted[:, j], "--", lw=1.2, label="identified model")
        axes[2].set_xlabel("t [s]")
        name = robot.joint_names_by_coordinate[j]
        axes[2].set_ylabel(f"{name} torque [N·m]")
        axes[2].set_title(f"held-out samples, {name} (the URDF's worst joint)")
        axes[2].legend(fontsize=8)
        axes[2].grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
