"""Force-estimate error per observer when the plant is not the model, with and without it known.

Each row is a plant the URDF does not describe (the controller sees joint
positions only, exact encoders). Per observer, two numbers: the controller on
the URDF model, and on a model that knows the mismatch ("compensated": the
plant's own model; for dry friction the smooth model term, which is all a
function of the velocity can say). Two runs of 3 s each:

- free motion: the hand draws a 5 cm circle at 0.5 Hz: RMS of |F̂| [N];
- push: a 10 N push down from 1 s, at rest: |mean(F̂ − F)| over the last 0.5 s [N],
  and the hand's displacement against F/K.

    python benchmarks/model_mismatch.py [--markdown]
"""

from __future__ import annotations

import argparse

import numpy as np

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios

OBSERVERS = ("proposed", "eso", "esmo", "momentum")


def mismatches(robot: sa.RobotModel) -> dict[str, tuple[sa.RobotModel, sa.RobotModel]]:
    """Name -> (plant, compensated model)."""
    n = robot.nv
    gaz = robot.with_friction(sa.friction.panda_friction())
    visc = robot.with_friction(sa.friction.ViscousCoulomb(viscous=0.5, nv=n))
    coul = robot.with_friction(sa.friction.ViscousCoulomb(coulomb=0.5, velocity_scale=0.01, nv=n))
    dry = robot.with_friction(sa.friction.DryFriction(0.3, nv=n))
    light, heavy = robot.with_payload(0.5, [0, 0, 0.1]), robot.with_payload(2.0, [0, 0, 0.1])
    masses = robot.with_scaled_masses(1.1)
    return {
        "none (ideal)": (robot, robot),
        "Gaz friction (Panda, published)": (gaz, gaz),
        "viscous 0.5 N·m·s/rad": (visc, visc),
        "Coulomb 0.5 N·m (smooth)": (coul, coul),
        "dry 0.3 N·m (holds at rest)": (dry, dry),
        "payload 0.5 kg, 10 cm past the TCP": (light, light),
        "payload 2 kg, 10 cm past the TCP": (heavy, heavy),
        "link masses +10 %": (masses, masses),
    }


def measure(
    model: sa.RobotModel, plant: sa.RobotModel, observer: str
) -> tuple[float, float, float]:
    """(free-motion RMS [N], push error [N], displacement along the push [mm])."""
    start = model.compute(scenarios.PANDA_Q0, np.zeros(7)).position

    def circle(t: float) -> dict[str, np.ndarray]:
        w, s = 2 * np.pi * 0.5, 1.0 - np.exp(-t / 0.2)
        return {"position": start + s * 0.05 * np.array([np.sin(w * t), 1 - np.cos(w * t), 0])}

    ctrl = scenarios.panda_controller(model, observer)
    log = sa.simulation.Simulator(ctrl, plant=plant).run(3.0, scenarios.PANDA_Q0, reference=circle)
    tail = log.t > 0.5
    free = float(np.sqrt(np.mean(np.sum(log.wrench_est[tail, :3] ** 2, axis=1))))
    ctrl = scenarios.panda_controller(model, observer)
    env = sa.simulation.StepForce([0.0, 0.0, -10.0], time=1.0)
    log = sa.simulation.Simulator(ctrl, env, plant=plant).run(3.0, scenarios.PANDA_Q0)
    rest = log.t > 2.5
    push = float(np.linalg.norm((log.wrench_est[rest, :3] - log.wrench[rest, :3]).mean(axis=0)))
    moved = float((log.position[-1, 2] - log.position[int(0.9 / 1e-3), 2]) * 1e3)
    return free, push, moved


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = parser.parse_args(argv)
    robot = scenarios.panda_robot()
    k = scenarios.PANDA_STIFFNESS[2]
    header = ["plant has", *OBSERVERS]
    if args.markdown:
        print("| " + " | ".join(header) + " |")
        print("|" + "---|" * len(header))
    else:
        print(f"{header[0]:36s}" + "".join(f"{h:>34s}" for h in header[1:]))
    print_note = (
        f"cells: free-motion RMS / push error [N], displacement [mm] (F/K = {10 / k * 1e3:.1f})"
    )
    for name, (plant, known) in mismatches(robot).items():
        for label, model in (("URDF", robot), ("compensated", known)):
            if label == "compensated" and known is robot:
                continue
            cells = []
            for obs in OBSERVERS:
                try:
                    free, push, moved = measure(model, plant, obs)
                    cells.append(f"{free:.3g} / {push:.3g} N, {-moved:.2f} mm")
                except sa.exceptions.DivergenceError as exc:
                    cells.append(f"diverged@{exc.time:.2f}")
            row = f"{name} ({label})" if known is not robot else name
            if args.markdown:
                print("| " + " | ".join([row, *cells]) + " |")
            else:
                print(f"{row:36s}" + "".join(f"{c:>34s}" for c in cells))
    print(print_note)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
