"""The Panda presets on MuJoCo: resting on a table of real contact geometry, per observer.

The hand is lowered 40 mm at 20 mm/s onto a box 30 mm below the TCP (the URDF's
collision meshes touch it; MuJoCo's soft contact, ``solref`` time constant
0.02 s, MuJoCo's default, then 0.01 s and 0.005 s). Printed per observer and
stiffness: the steady estimate against MuJoCo's contact force, the admittance
displacement against F/K, the force ripple once settled, the force-estimate error
in the 0.2 s after touch-down (RMS), and the wall time per simulated second of
the MuJoCo plant against the library's own (free motion).

    python benchmarks/mujoco_contact.py
"""

from __future__ import annotations

import time

import numpy as np

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios
from sensorless_admittance.simulation.mujoco_plant import MujocoPlant, MujocoTable


def main() -> int:
    robot = scenarios.panda_robot()
    p0 = robot.compute(scenarios.PANDA_Q0, np.zeros(7)).position
    k = scenarios.PANDA_STIFFNESS[2]

    def down(t: float) -> dict[str, np.ndarray]:
        return {"position": p0 - [0.0, 0.0, min(0.04, 0.02 * t)]}

    print(f"{'observer':9s} {'solref':>7s} {'F MuJoCo':>9s} {'F est':>8s} {'est err':>8s} "
          f"{'e / (F/K)':>9s} {'ripple':>9s} {'touch-down RMS':>15s}")  # fmt: skip
    for observer in ("proposed", "eso", "esmo", "momentum"):
        for tc in (0.02, 0.01, 0.005):
            table = MujocoTable(height=p0[2] - 0.03, center=(p0[0], p0[1]),
                                half_size=(0.1, 0.1), solref=(tc, 1.0))  # fmt: skip
            ctrl = scenarios.panda_controller(robot, observer)
            sim = sa.Simulator(ctrl, engine=MujocoPlant(robot, table=table))
            try:
                log = sim.run(3.0, scenarios.PANDA_Q0, reference=down)
            except sa.DivergenceError as exc:
                print(f"{observer:9s} {tc:7.3f} diverged at {exc.time:.2f} s ({exc.quantity})")
                continue
            force, est = log.wrench[:, 2], log.wrench_est[:, 2]
            tail = log.t > 2.5
            f, fe = force[tail].mean(), est[tail].mean()
            e = (log.commanded_position - log.reference_position)[tail, 2].mean()
            touch = np.flatnonzero(force > 0.5)[0]
            window = slice(touch, touch + 200)
            rms = np.sqrt(np.mean((log.wrench_est[window, :3] - log.wrench[window, :3]) ** 2))
            print(f"{observer:9s} {tc:7.3f} {f:8.3f}N {fe:7.3f}N {100 * (fe / f - 1):+7.2f}% "
                  f"{e / (f / k):9.4f} {np.ptp(force[tail]):8.1e}N {rms:13.3f} N")  # fmt: skip

    print()
    for engine in ("pinocchio", "mujoco"):
        ctrl = scenarios.panda_controller(robot)
        sim = sa.Simulator(ctrl, engine=engine)
        t0 = time.perf_counter()
        sim.run(2.0, scenarios.PANDA_Q0)
        wall = (time.perf_counter() - t0) / 2.0
        print(f"wall time per simulated second, free, {engine:9s} plant: {wall:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
