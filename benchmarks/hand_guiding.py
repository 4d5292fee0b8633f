"""Hand guiding towards the limits: 17 steady pushes, how many end in a FAULT.

The Panda presets with K = 0 and C = 50 N·s/m, 1 N·m·s/rad (a light hand
guiding: 15 N moves the hand at 0.3 m/s), 20-bit encoders, in the library's
simulator. Each push starts at 0.1 s and lasts 5 s: folding the arm towards its
base, stretching it out, twisting and tilting the hand, along and across. The
arm runs into its joint limits or its workspace boundary within a few seconds;
the joint-limit guard should hold it there (joints at 90 % of their velocity
limits at most), not a fault. Each row prints when the FAULT came (if one did),
the largest joint speed before it as a share of the limit, and the closest a
joint came to its position limit (``reliability.guide``, whose three rows in
the reliability table are the fold, the stretch at 15 N and the twist at 2 N·m).

``--no-rate-limit`` runs the same without the 1000 N·m/s torque-rate limit: the
difference is what the limit costs the guard.

    python benchmarks/hand_guiding.py [--no-rate-limit] [--only NAME]
"""

from __future__ import annotations

import argparse

from reliability import guide

from sensorless_admittance.app import scenarios

PUSHES: dict[str, list[float]] = {
    **{f"fold x{s}": [-15.0 * s, 0, -5.0 * s, 0, 0, 0] for s in (0.5, 0.75, 1.0, 1.5)},
    **{f"stretch {f:.0f} N": [f, 0, 0, 0, 0, 0] for f in (10.0, 15.0, 20.0, 30.0)},
    **{f"twist {m:.0f} N·m": [0, 0, 0, 0, 0, m] for m in (1.0, 2.0, 3.0, 4.0)},
    "side y 15 N": [0, 15.0, 0, 0, 0, 0],
    "up z 15 N": [0, 0, 15.0, 0, 0, 0],
    "down z 15 N": [0, 0, -15.0, 0, 0, 0],
    "tilt rx 2 N·m": [0, 0, 0, 2.0, 0, 0],
    "tilt ry 2 N·m": [0, 0, 0, 0, 2.0, 0],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-rate-limit", action="store_true", help="no torque-rate limit")
    parser.add_argument("--only", help="run the pushes whose name contains this")
    args = parser.parse_args()
    robot = scenarios.panda_robot()
    rate = None if args.no_rate_limit else 1000.0
    print(f"torque-rate limit: {'none' if rate is None else f'{rate:.0f} N·m/s'}")
    faults = runs = 0
    for name, wrench in PUSHES.items():
        if args.only and args.only not in name:
            continue
        row = guide(robot, wrench, rate)
        runs += 1
        faults += not row.startswith("FAULT none;")
        print(f"{name:16s} {row}", flush=True)
    print(f"{faults} of {runs} pushes end in a FAULT")


if __name__ == "__main__":
    main()
