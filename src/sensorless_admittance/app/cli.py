"""Command line: run the contact demo on the Panda or on any URDF.

    sensorless-admittance panda [options]
    sensorless-admittance simulate --urdf PATH --ee-frame NAME [--axes x,z] [options]
    sensorless-admittance simulate --robot NAME [options]
    sensorless-admittance identify [--log PATH] [--duration S] [--friction MODEL]

Both write ``replay.html``, PNG plots and ``log.npz`` into ``--out`` and
print a summary table; ``--live`` also plays the run in a meshcat viewer.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from types import FrameType

import numpy as np

from .. import robot_data
from ..controller import AdmittanceController
from ..exceptions import (
    DivergenceError,
    LimitError,
    OptionalDependencyError,
    ParameterError,
    SensorlessAdmittanceError,
    SimulationInterrupted,
)
from ..observers import available_observers
from ..robot import AXIS_NAMES, FRAME_TYPES, RobotModel
from ..simulation import SimulationLog
from ..stability import ContactStability
from . import franka_cmd, identify_cmd, metrics, outputs, scenarios
from .progress import ProgressBar


def _finite(text: str, *, allow_zero: bool) -> float:
    """A finite number > 0 (or >= 0 with ``allow_zero``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (np.isfinite(value) and (value >= 0 if allow_zero else value > 0)):
        raise argparse.ArgumentTypeError(
            f"must be finite and {'>=' if allow_zero else '>'} 0, got {text}"
        )
    return value


def _positive(text: str) -> float:
    """A finite number > 0."""
    return _finite(text, allow_zero=False)


def _non_negative(text: str) -> float:
    """A finite number >= 0."""
    return _finite(text, allow_zero=True)


def _count(text: str) -> int:
    """A whole number >= 1."""
    value = _periods(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def _periods(text: str) -> int:
    """A whole number >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def _bits(text: str) -> int:
    """An encoder resolution in bits, 8 to 32."""
    value = _periods(text)
    if not 8 <= value <= 32:
        raise argparse.ArgumentTypeError(f"must be between 8 and 32 bits, got {text}")
    return value


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.replace(" ", "").split(",") if x]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}"
        ) from None


def _common(p: argparse.ArgumentParser, out: str, out_note: str = "") -> None:
    p.add_argument(
        "--observer",
        choices=available_observers(),
        default="proposed",
        help="force/velocity observer (default: proposed, the paper's eq. 5)",
    )
    p.add_argument("--duration", type=_positive, default=6.0, help="simulated time [s] (default 6)")
    p.add_argument("--dt", type=_positive, default=1e-3, help="control period [s] (default 0.001)")
    p.add_argument(
        "--omega",
        type=_positive,
        default=scenarios.PANDA_OMEGA,
        help="bandwidth of the proposed, ESO and ESMO observers [rad/s] "
        f"(default {scenarios.PANDA_OMEGA:g})",
    )
    p.add_argument(
        "--kalman-omega",
        type=_positive,
        default=scenarios.KALMAN_OMEGA,
        help="bandwidth of the Kalman observer (its poles' radius) [rad/s] "
        f"(default {scenarios.KALMAN_OMEGA:g}: faster than the proposed observer at "
        f"{scenarios.PANDA_OMEGA:g}, with under half its encoder noise)",
    )
    p.add_argument(
        "--momentum-gain",
        type=_positive,
        default=scenarios.MOMENTUM_GAIN,
        help="residual gain K of the momentum observer [1/s] "
        f"(default {scenarios.MOMENTUM_GAIN:g})",
    )
    p.add_argument(
        "--out", type=Path, default=Path(out),
        help=f"output folder (default {out}{out_note}); a previous run's outputs there are "
        "replaced, and the command says so",
    )  # fmt: skip
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    p.add_argument(
        "--no-replay", action="store_true", help="do not write replay.html (no meshcat needed)"
    )
    p.add_argument(
        "--live",
        action="store_true",
        help="also play the run in a live meshcat viewer in real time (prints its URL)",
    )
    p.add_argument(
        "--encoder-noise",
        type=_non_negative,
        default=0.0,
        help="standard deviation of the joint-position noise [rad] (default 0)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the encoder noise (default 0)")
    p.add_argument(
        "--stiffness",
        type=_non_negative,
        default=float(scenarios.PANDA_STIFFNESS[0]),
        help="translational K_d [N/m] (default %(default)g)",
    )
    p.add_argument(
        "--rot-stiffness",
        type=_non_negative,
        default=float(scenarios.PANDA_STIFFNESS[3]),
        help="rotational K_d [N m/rad] (default %(default)g)",
    )
    p.add_argument(
        "--k",
        type=_positive,
        default=scenarios.PANDA_K,
        help="inner-loop gains k1 = k2 [1/s] (default %(default)g)",
    )
    p.add_argument(
        "--no-torque-limits",
        action="store_true",
        help="do not clip the torque to the URDF effort limits (they are on by default)",
    )
    p.add_argument(
        "--torque-rate-limit",
        type=_non_negative,
        default=1000.0,
        help="largest torque change [N m/s] (default 1000, as libfranka; 0 to switch off)",
    )
    p.add_argument(
        "--push", type=_non_negative, default=None,
        help="peak side push [N] (default 10, or the --robot's: 2 N on the SO-100)",
    )  # fmt: skip
    p.add_argument(
        "--null-damping", type=_non_negative, default=None,
        help="posture damping in the task's null space [1/s] (redundant arms; default 10, "
        "or the --robot's: 30 on the SO-100)",
    )  # fmt: skip
    p.add_argument(
        "--size", type=_positive, default=None,
        help="scale of the demo's motion: 1 moves 5 cm aside and 9 cm down, as for a Panda "
        "(default 1)",
    )  # fmt: skip
    p.add_argument(
        "--table-stiffness",
        type=_positive,
        default=5000.0,
        help="table stiffness [N/m] (default 5000)",
    )
    p.add_argument(
        "--damping-ratio",
        type=_positive,
        default=scenarios.PANDA_DAMPING_RATIO,
        help="damping ratio of the translational admittance axes (default "
        f"{scenarios.PANDA_DAMPING_RATIO:g}: no limit cycle on stiff walls)",
    )
    p.add_argument(
        "--no-contact-stability",
        action="store_true",
        help="keep the admittance damping as set: no contact-stability mechanism "
        "(ContactStability, on by default)",
    )
    p.add_argument(
        "--delay",
        type=_periods,
        default=0,
        help="actuation delay of the simulated arm [control periods] (default 0)",
    )
    p.add_argument(
        "--plant",
        choices=("pinocchio", "mujoco"),
        default="pinocchio",
        help="what integrates the simulated arm: the library's RK4 plant (default) "
        "or MuJoCo (needs the mujoco extra; the table is then a box the collision geometry "
        "touches, MuJoCo's default contact, and --table-stiffness does not apply)",
    )
    p.add_argument(
        "--substeps",
        type=_count,
        default=10,
        help="integration steps of the simulated arm per control period (default 10; 1 is "
        "the fastest, within 3e-6 rad of 10 on the Panda demo: docs/speed.md)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``sensorless-admittance`` command."""
    parser = argparse.ArgumentParser(
        prog="sensorless-admittance",
        description="Force-sensorless admittance control: run the contact demo "
        "(free motion, table contact, side push, release) and write a meshcat replay, "
        "plots and a log.",
        epilog="common options of both commands: --observer {"
        + ",".join(available_observers())
        + "}, --duration S, --out DIR, --live, --no-plots, --no-replay, --encoder-noise RAD, "
        "--delay N, --k K, --omega W, --no-torque-limits (see "
        "'sensorless-admittance panda --help'). Exit codes: 0 done, 2 bad input, "
        "3 diverged or the run did not do its job (the hand never on the table, most of "
        "the run at a joint limit or near a singularity; judged for runs of 6 s or more), "
        "130 interrupted.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser(
        "panda",
        help="the Franka Panda from example-robot-data, six axes at panda_hand_tcp",
        description="The Franka Panda demo (fingers locked, six axes at panda_hand_tcp).",
    )
    _common(p, "out/panda", "; out/panda-realistic with --realistic")
    p.add_argument(
        "--realistic",
        action="store_true",
        help="a plant the model does not match: the Panda's friction (Gaz et al.) and a "
        "0.5 kg payload the controller is not told about, 20-bit encoders; the run excites "
        "the arm, identifies both, then runs the demo on the identified model and prints "
        "the force error before and after",
    )
    p.add_argument(
        "--excitation",
        type=_positive,
        default=30.0,
        help="excitation length for --realistic [s] (default 30)",
    )
    s = sub.add_parser(
        "simulate",
        help="any fixed-base URDF, or any arm of example-robot-data",
        description="Run the contact demo on your own URDF (--urdf) or on an arm of "
        "example-robot-data (--robot: its meshes, gripper, tool frame and task known).",
    )
    which = s.add_mutually_exclusive_group(required=True)
    which.add_argument("--urdf", type=Path, help="robot description file")
    names = _robot_names()
    which.add_argument(
        "--robot",
        choices=names,
        metavar="NAME",
        help="a robot of example-robot-data: " + ", ".join(names),
    )
    s.add_argument(
        "--ee-frame",
        help="end-effector frame, a link or frame name (needed with --urdf; with --robot, "
        "default the robot's tool frame)",
    )
    s.add_argument(
        "--frame-type",
        choices=sorted(FRAME_TYPES),
        help="which frame --ee-frame is where several share its name (default: the link's)",
    )
    s.add_argument(
        "--axes",
        help="task axes, comma-separated from x,y,z,rx,ry,rz (default: all six, or the ones "
        "the --robot can hold)",
    )
    s.add_argument(
        "--locked-joints",
        help="comma-separated joints to lock at zero, e.g. grippers (default: none, or the "
        "--robot's gripper)",
    )
    s.add_argument(
        "--package-dir",
        action="append",
        default=[],
        type=Path,
        help="folder resolving package:// mesh URIs (repeatable; --robot needs none)",
    )
    s.add_argument(
        "--armature",
        type=_floats,
        default=None,
        help="rotor inertia per joint, one value or comma-separated [kg m^2] (default: the "
        "--robot's low estimate where its gears are known, 0.01 on the SO-100; else none)",
    )
    s.add_argument(
        "--q0",
        type=_floats,
        default=None,
        help="start configuration, comma-separated [rad] (default: the --robot's start, "
        "else the neutral configuration)",
    )
    _common(s, "out/simulate")
    identify_cmd.add_parser(sub, _positive, _bits)
    franka_cmd.add_parser(sub, _floats)
    return parser


def _robot_names() -> list[str]:
    """The robots ``--robot`` accepts (none where example-robot-data is missing)."""
    try:
        return robot_data.available_robots()
    except SensorlessAdmittanceError:
        return []


def _robot_and_start(args: argparse.Namespace) -> tuple[RobotModel, np.ndarray, str]:
    if args.command == "panda":
        return scenarios.panda_robot(), scenarios.PANDA_Q0.copy(), "Franka Panda"
    locked = None if args.locked_joints is None else [j for j in args.locked_joints.split(",") if j]
    rotor = args.armature
    armature = rotor[0] if rotor is not None and len(rotor) == 1 else rotor
    start = None
    if args.robot is not None:
        robot = RobotModel.from_example_robot_data(
            args.robot, args.ee_frame, args.axes, locked, frame_type=args.frame_type,
            armature=armature,
        )  # fmt: skip
        start = scenarios.START.get(args.robot)
        name = args.robot
    else:
        if args.ee_frame is None:
            raise ParameterError("--ee-frame", None, "the end-effector frame of the --urdf")
        robot = RobotModel.from_urdf(
            args.urdf, args.ee_frame, args.axes or AXIS_NAMES, locked or [],
            package_dirs=args.package_dir, frame_type=args.frame_type,
        )  # fmt: skip
        if armature is not None:
            robot = robot.with_armature(armature)
        name = Path(args.urdf).name
    if args.q0 is not None:
        start = args.q0
    q0 = robot.neutral() if start is None else robot.check_q(start, "--q0")
    sigma = robot.compute(q0, np.zeros(robot.nv)).smallest_singular_value()
    if sigma < robot.singularity_threshold:  # where the controller would warn, refuse
        suggestion = ",".join(f"{x:.2f}" for x in _regular_configuration(robot, q0))
        raise ParameterError(
            "--q0",
            q0.tolist(),
            f"a configuration where the task Jacobian is not singular (smallest singular value "
            f"{sigma:.1e} < {robot.singularity_threshold:g} there); for this robot, try "
            f"--q0={suggestion}",
        )
    return robot, q0, name


def _regular_configuration(robot: RobotModel, near: np.ndarray) -> np.ndarray:
    """A configuration near ``near``, within the limits, far from singularities (seeded)."""
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -np.pi)
    hi = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, np.pi)
    best, best_sigma = near, -1.0
    for scale in (0.3, 0.6, 1.0):
        for _ in range(30):
            q = np.clip(near + scale * rng.uniform(-1, 1, robot.nq) * (hi - lo) / 2, lo, hi)
            sigma = robot.compute(q, np.zeros(robot.nv)).smallest_singular_value()
            if sigma > best_sigma:
                best, best_sigma = q, sigma
        if best_sigma > 3 * robot.singularity_threshold:
            break
    return best


def _check_output_folder(out: Path) -> None:
    """Refuse an output folder that cannot be written, before anything runs."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ParameterError("--out", str(out), f"a folder that can be written ({exc})") from exc


def _setup(args: argparse.Namespace) -> tuple[RobotModel, AdmittanceController, np.ndarray, str]:
    robot, q0, name = _robot_and_start(args)
    return robot, _controller(args, robot), q0, name


def _controller(args: argparse.Namespace, robot: RobotModel) -> AdmittanceController:
    return scenarios.default_controller(
        robot,
        args.observer,
        args.dt,
        args.omega,
        k=args.k,
        stiffness=args.stiffness,
        rot_stiffness=args.rot_stiffness,
        momentum_gain=args.momentum_gain,
        kalman_omega=args.kalman_omega,
        torque_limits=None if args.no_torque_limits else "urdf",
        torque_rate_limit=args.torque_rate_limit or None,
        damping_ratio=args.damping_ratio,
        contact_stability=None if args.no_contact_stability else ContactStability(),
        null_damping=args.null_damping,
    )


def output_folder(args: argparse.Namespace) -> Path:
    """Where a command writes: ``--out``; the realistic demo's default is not the plain one's."""
    if getattr(args, "realistic", False) and args.out == Path("out/panda"):
        return Path("out/panda-realistic")
    return Path(args.out)


def run(args: argparse.Namespace) -> int:
    """Run the demo for parsed arguments."""
    args.out = output_folder(args)
    if (args.out / "log.npz").exists():
        print(f"replacing the previous run's outputs in {args.out}")
    _check_output_folder(args.out)
    if args.command == "identify":
        return identify_cmd.run(args)
    if args.command == "franka":  # a robot: its own demo and outputs
        return franka_cmd.run(args)
    preset = scenarios.DEMO.get(getattr(args, "robot", None) or "", {})
    for name, default in (("push", 10.0), ("size", 1.0), ("null_damping", 10.0)):
        if getattr(args, name) is None:
            setattr(args, name, preset.get(name, default))
    robot, ctrl, q0, name = _setup(args)
    if args.live or not args.no_replay:
        from ..visualization import visual_model

        visual_model(robot)  # missing meshes fail now, not after the run
    demo = {
        "duration": args.duration,
        "push_force": args.push,
        "size": args.size,
        "table_stiffness": args.table_stiffness,
        "encoder_noise": args.encoder_noise,
        "seed": args.seed,
        "delay": args.delay,
        "engine": args.plant,
        "substeps": args.substeps,
    }
    before = None
    if getattr(args, "realistic", False):
        plant, identified = identify_cmd.realistic(robot, args.excitation, args.seed)
        demo.update(plant=plant, encoder_resolution=identify_cmd.TWENTY_BITS)
        blind = scenarios.contact_demo(_controller(args, robot), q0, **demo)
        print("the demo on the URDF model (the plant has friction and a payload) ...")
        before = blind.run()
        ctrl = _controller(args, identified)
        name += " (realistic plant, identified model)"
    scenario = scenarios.contact_demo(ctrl, q0, **demo)
    gain = {
        "momentum": f"K {args.momentum_gain:g} 1/s",
        "kalman": f"omega {args.kalman_omega:g} rad/s",
    }.get(args.observer, f"omega {args.omega:g} rad/s")
    print(
        f"{name}: {robot.nv} joints, axes {','.join(robot.axes)} at {robot.ee_frame}, "
        f"observer {args.observer} ({gain}), {args.duration:g} s"
    )
    viewer = None
    callback = None
    if args.live:
        from ..visualization import Viewer

        viewer = Viewer(robot)
        viewer.draw_environment(scenario.environment)
        viewer.display(q0)
        print(f"live viewer: {viewer.url}  (plays in real time)")
        if sys.stdin.isatty():
            input("open it in a browser, then press Enter to start ")
        callback = outputs.live_callback(viewer)
    try:
        try:
            log = scenario.run(callback=callback, progress=None if args.live else ProgressBar())
        except (DivergenceError, SimulationInterrupted) as exc:
            partial = exc.log
            if isinstance(partial, SimulationLog) and len(partial.t):
                saved = partial.save(args.out / "log.npz")
                print(f"\nthe run so far (to t = {partial.t[-1]:.3f} s) is in {saved}")
            raise
        summary = metrics.contact_summary(scenario, log)
        print()
        print(summary.table())
        if before is not None:
            print(identify_cmd.before_after(before, log))
        counts = log.status_counts()
        if counts:
            steps = ", ".join(f"{name.replace('_', ' ')} {n}" for name, n in counts.items())
            print(f"safety flags (steps of {len(log.t)}): {steps}")
        written = outputs.write_outputs(
            scenario,
            log,
            args.out,
            plots=not args.no_plots,
            replay=not args.no_replay,
            title=f"{name}: sensorless admittance",
            label=f"{args.observer} observer",
        )
        print("\nwrote:")
        for p in written:
            print(f"  {p}")
        if viewer is not None and sys.stdin.isatty():
            input("\npress Enter to close the live viewer ")
    finally:
        if viewer is not None:
            viewer.close()
    # (the demo's phases are made for its default 6 s: a shorter run is a preview)
    verdict = metrics.contact_verdict(scenario, log) if args.duration >= 6.0 else None
    if verdict is not None:
        print(f"error: {verdict}", file=sys.stderr)
        return 3
    return 0


def _exit_on_signal(signum: int, frame: FrameType | None) -> None:
    """Turn SIGTERM/SIGHUP into SystemExit, so that ``finally`` stops the meshcat servers.

    The servers run in their own session and outlive a killed parent otherwise.
    """
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``sensorless-admittance`` command."""
    args = build_parser().parse_args(argv)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _exit_on_signal)
    try:
        return run(args)
    except OptionalDependencyError as exc:
        print(f"error: {exc}\n(or pass --no-replay to skip the meshcat replay)", file=sys.stderr)
        return 2
    except SimulationInterrupted as exc:
        print(f"interrupted at t = {exc.time:.3f} s", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except DivergenceError as exc:
        print(
            f"error: {exc}. On the command line: lower --k, raise --omega, or for the "
            "momentum observer lower --momentum-gain.",
            file=sys.stderr,
        )
        return 3
    except LimitError as exc:
        hint = {"effort": " On the command line: --no-torque-limits (no clipping at all)."}
        print(f"error: {exc}.{hint.get(exc.kind, '')}", file=sys.stderr)
        return 2
    except SensorlessAdmittanceError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
