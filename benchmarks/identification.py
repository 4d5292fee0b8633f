"""Force-estimate error on a Panda the model does not match, before and after identification.

The plant has the Panda's published joint friction (Gaz et al. 2019) and a 0.5 kg
payload 8 cm past the TCP, offset by 2 and -1 cm; every joint position is
quantised as by a 20-bit encoder. The controller sees joint positions only. The
script excites the arm for 30 s, identifies friction and payload, and prints,
per observer, the force-estimate error of three runs (3 s each):

- free motion: the hand draws a 5 cm circle at 0.5 Hz (no contact): RMS of |F̂|;
- at rest: the hand holds still: |mean F̂| over the last 0.5 s (the bias);
- push: a 10 N push down from 1 s, at rest: |mean (F̂ − F)| over the last 0.5 s;

for the URDF model (blind), the identified model and the plant's own model.

    python benchmarks/identification.py [--duration 30] [--observers proposed,eso]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios

TWENTY_BITS = 2 * np.pi / 2**20
PAYLOAD_MASS = 0.5  # [kg]
PAYLOAD_COM = np.array([0.02, -0.01, 0.08])  # in the TCP frame [m]


CASES = ("free", "rest", "push")


def case_inputs(model: sa.RobotModel, case: str) -> tuple[Any, Any]:
    """The environment and the reference of a case (``None`` where it has none)."""
    start = model.compute(scenarios.PANDA_Q0, np.zeros(7)).position

    def circle(t: float) -> dict[str, np.ndarray]:
        w, s = 2 * np.pi * 0.5, 1.0 - np.exp(-t / 0.2)
        return {"position": start + s * 0.05 * np.array([np.sin(w * t), 1 - np.cos(w * t), 0])}

    env = sa.simulation.StepForce([0.0, 0.0, -10.0], time=1.0) if case == "push" else None
    return env, (circle if case == "free" else None)


def case_error(log: sa.simulation.SimulationLog, case: str) -> float:
    """Free motion: RMS of the force-estimate error after 0.5 s; else |its mean| after 2.5 s."""
    err = log.wrench_est[:, :3] - log.wrench[:, :3]
    if case == "free":
        return float(np.sqrt(np.mean(np.sum(err[log.t > 0.5] ** 2, axis=1))))
    return float(np.linalg.norm(err[log.t > 2.5].mean(axis=0)))


def runs(model: sa.RobotModel, plant: sa.RobotModel, observer: str, omega: float) -> list[float]:
    """Free-motion RMS, rest bias and push error [N] for a controller built on ``model``."""
    out = []
    for case in CASES:
        ctrl = scenarios.panda_controller(model, observer, omega=omega)
        env, reference = case_inputs(model, case)
        sim = sa.simulation.Simulator(ctrl, env, plant=plant, encoder_resolution=TWENTY_BITS)
        out.append(case_error(sim.run(3.0, scenarios.PANDA_Q0, reference=reference), case))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--duration", type=float, default=30.0, help="excitation [s]")
    parser.add_argument("--observers", default="proposed@250,proposed@150,eso,esmo,momentum")
    args = parser.parse_args(argv)
    robot = scenarios.panda_robot()
    plant = robot.with_friction(sa.friction.panda_friction()).with_payload(
        PAYLOAD_MASS, PAYLOAD_COM
    )

    t0 = time.perf_counter()
    traj = sa.identification.excitation_trajectory(robot, args.duration, seed=0)
    record = sa.identification.record_excitation(
        plant, robot, traj, encoder=sa.simulation.Encoder(resolution=TWENTY_BITS)
    )
    t1 = time.perf_counter()
    result = sa.identification.identify(robot, record.t, record.q, record.tau, friction="sigmoid",
                         payload_frame=robot.ee_frame)  # fmt: skip
    t2 = time.perf_counter()
    identified = result.apply(robot)
    p = result.payload
    assert p is not None
    print(f"excitation {args.duration:g} s (simulated in {t1 - t0:.1f} s), fit in {t2 - t1:.1f} s, "
          f"regressor condition number {result.report.condition_number:.1f}")  # fmt: skip
    off = 100 * (p.mass / PAYLOAD_MASS - 1)
    print(f"payload mass {p.mass:.4f} kg (true {PAYLOAD_MASS}, {off:+.2f} %), "
          f"centre of mass {np.round(p.com * 1e3, 2)} mm "
          f"(error {np.linalg.norm(p.com - PAYLOAD_COM) * 1e3:.2f} mm)")  # fmt: skip
    print("held-out torque RMS per joint [N·m]: before", np.round(result.report.rms_before, 3),
          "after", np.round(result.report.rms_per_joint, 4))  # fmt: skip
    print()
    cols = ("free RMS [N]", "rest bias [N]", "push err [N]")
    print(f"{'observer':16s} {'model':11s} " + " ".join(f"{c:>14s}" for c in cols))
    for spec in args.observers.split(","):
        name, _, om = spec.partition("@")
        omega = float(om) if om else scenarios.PANDA_OMEGA
        for label, model in (("URDF", robot), ("identified", identified), ("plant's", plant)):
            try:
                free, rest, push = runs(model, plant, name, omega)
                print(f"{spec:16s} {label:11s} {free:14.3f} {rest:14.3f} {push:14.3f}")
            except sa.exceptions.DivergenceError as exc:
                print(f"{spec:16s} {label:11s} diverged at {exc.time:.2f} s ({exc.quantity})")
    dry_friction(robot)
    return 0


def dry_friction(robot: sa.RobotModel) -> None:
    """At rest, dry friction hides whatever torque it can hold: the least error there is."""
    dry = sa.friction.DryFriction(0.3, nv=robot.nv)
    plant = robot.with_friction(dry)
    # any joint torque within ±0.3 N·m is held without motion, so it cannot be seen:
    # per task axis the largest force it can hide is 0.3 Σ_j |(J⁺ᵀ)_ij|
    bound = sa.identification.hidden_force(robot, scenarios.PANDA_Q0, 0.3)
    print()
    print("dry friction 0.3 N·m per joint (holds at rest), 10 N push down from 1 s, at rest:")
    print("  the force it can hide, per axis x, y, z [N]:", np.round(bound[:3], 2))
    for label, model in (("URDF", robot), ("smooth dry model", plant)):
        ctrl = scenarios.panda_controller(model)
        env = sa.simulation.StepForce([0.0, 0.0, -10.0], time=1.0)
        sim = sa.simulation.Simulator(ctrl, env, plant=plant, encoder_resolution=TWENTY_BITS)
        log = sim.run(3.0, scenarios.PANDA_Q0)
        err = (log.wrench_est[:, :3] - log.wrench[:, :3])[log.t > 2.5].mean(axis=0)
        sag = (log.position[-1, 2] - log.position[0, 2]) * 1e3
        print(f"  {label:17s} estimate error {np.round(err, 3)} N, the hand yields {sag:.2f} mm "
              f"(F/K = {-10.0 / scenarios.PANDA_STIFFNESS[2] * 1e3:.2f} mm)")  # fmt: skip


if __name__ == "__main__":
    raise SystemExit(main())
