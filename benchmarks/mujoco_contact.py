"""MuJoCo against the library's own plant: pushes, resting on a table, stiff contact, wall time.

1. Per arm (the Panda, the paper's 2-DOF arm) and observer, the presets:
   a 10 N step push at the TCP (applied by MuJoCo at the end-effector frame;
   the library's plant: ``Jᵀ w``), the steady estimate and the displacement
   against F/K; coming down 20 mm past a table's top at 20 mm/s and resting on
   it (MuJoCo: a box the URDF's collision geometry touches, ``solref`` 0.02 s;
   the library: a spring-damper plane of the stiffness and damping that
   ``solref`` means, :func:`contact_stiffness`), the steady estimate against the
   true contact force, the displacement against F/K, and the force-estimate
   error over the 0.2 s after touch-down (RMS), side by side.
2. The stiff-contact study: gains tuned for free space (critically damped
   M_d = 2 kg, K_d = 800 N/m, ω = 100, k1 = k2 = 100), the hand driven 20 mm
   into a MuJoCo surface at 20 mm/s, on a Panda and a UR5, at ``solref``
   0.02 / 0.01 / 0.005 s, without and with the contact-stability mechanism:
   how long contact is lost after touch-down, the force ripple once settled,
   the peak force.
3. The wall time per simulated second of both plants.

    python benchmarks/mujoco_contact.py
"""

from __future__ import annotations

import time

import numpy as np

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios

OBSERVERS = ("proposed", "eso", "esmo", "momentum")


def library_table(arm: str, observer: str) -> tuple[scenarios.Scenario, float]:
    """The MuJoCo table scenario on the library's plant: the plane where MuJoCo's table is."""
    mj = scenarios.mujoco_table(arm, observer)
    plant = mj.simulator.plant
    k, c = plant.contact_stiffness(plant.surfaces[0])
    p0 = mj.robot.compute(mj.q0, np.zeros(mj.robot.nv)).position
    plane = sa.simulation.SpringDamperPlane(
        p0 - [0.0, 0.0, 0.01], [0.0, 0.0, 1.0], k, c
    )  # 10 mm below
    ctrl = scenarios.default_controller(
        mj.robot, observer, damping_ratio=scenarios.PANDA_DAMPING_RATIO
    )
    sim = sa.simulation.Simulator(ctrl, plane)
    return scenarios.Scenario(mj.name, sim, mj.q0, mj.duration, mj.reference), k


def table_numbers(sc: scenarios.Scenario) -> tuple[float, float, float, float]:
    """Estimate error [%], e / (F/K), ripple [N], touch-down RMS [N]."""
    log = sc.run()
    iz = sc.robot.task.index("z")
    force = log.wrench[:, 2]
    tail = log.t > 2.5
    f, fe = force[tail].mean(), log.wrench_est[tail, iz].mean()
    e = (log.commanded_position - log.reference_position)[tail, 2].mean()
    touch = np.flatnonzero(force > 0.5)[0]
    window = slice(touch, touch + 200)
    rms = float(np.sqrt(np.mean((log.wrench_est[window, iz] - force[window]) ** 2)))
    return 100 * (fe / f - 1), e / (f / 1000.0), float(np.ptp(force[tail])), rms


def push_numbers(sc: scenarios.Scenario) -> tuple[float, float]:
    """Estimate error [%] and displacement / (F/K) of the 10 N push."""
    log = sc.run()
    iz = sc.robot.task.index("z")
    sag = log.position[-1, 2] - log.position[0, 2]
    return 100 * (log.wrench_est[-1, iz] / -10.0 - 1), sag / (-10.0 / 1000.0)


def main() -> int:
    print("1. the presets, MuJoCo | the library's plant")
    print(f"{'arm':6s} {'observer':9s} {'push err':>9s} {'x/(F/K)':>8s} | {'push err':>9s} "
          f"{'x/(F/K)':>8s} || {'rest err':>9s} {'e/(F/K)':>8s} {'ripple':>8s} "
          f"{'touch RMS':>10s} | {'rest err':>9s} {'e/(F/K)':>8s} {'touch RMS':>10s}")  # fmt: skip
    for arm in ("panda", "planar"):
        for observer in OBSERVERS:
            mj_push = scenarios.mujoco_push(arm, observer)
            pm = push_numbers(mj_push)
            ctrl = scenarios.default_controller(
                mj_push.robot, observer, damping_ratio=scenarios.PANDA_DAMPING_RATIO
            )
            sim = sa.simulation.Simulator(
                ctrl, sa.simulation.StepForce([0.0, 0.0, -10.0], time=0.2)
            )
            lib_push = scenarios.Scenario("push", sim, mj_push.q0, mj_push.duration)
            pl = push_numbers(lib_push)
            tm = table_numbers(scenarios.mujoco_table(arm, observer))
            lib, k = library_table(arm, observer)
            tl = table_numbers(lib)
            print(f"{arm:6s} {observer:9s} {pm[0]:+8.2f}% {pm[1]:8.4f} | {pl[0]:+8.2f}% "
                  f"{pl[1]:8.4f} || {tm[0]:+8.2f}% {tm[1]:8.4f} {tm[2]:7.1e}N {tm[3]:8.3f} N | "
                  f"{tl[0]:+8.2f}% {tl[1]:8.4f} {tl[3]:8.3f} N")  # fmt: skip
        print(f"       (the library's table: {k:.3g} N/m, as solref 0.02 s means for this arm)")

    print("\n2. stiff contact, gains tuned for free space (M_d 2 kg, K_d 800 N/m, critical, "
          "omega 100, k 100)")  # fmt: skip
    print(f"{'arm':6s} {'solref':>7s} | {'lost':>7s} {'ripple':>8s} {'peak':>7s} | with "
          f"ContactStability: {'lost':>7s} {'ripple':>8s} {'peak':>7s}")  # fmt: skip
    for arm in ("panda", "ur5"):
        for tc in (0.02, 0.01, 0.005):
            row = []
            for stability in (None, sa.ContactStability()):
                log = scenarios.stiff_contact(arm, tc, contact_stability=stability).run()
                force = log.wrench[:, 2]
                touch = np.flatnonzero(force > 0.5)[0]
                lost = int(np.sum(force[touch:] < 1e-6))
                row.append(f"{lost:4d} ms {np.ptp(force[log.t > 2.5]):7.1e}N {force.max():6.1f}N")
            print(f"{arm:6s} {tc:7.3f} | {row[0]} |                    {row[1]}")

    print("\n3. wall time per simulated second (Panda presets)")
    for engine in ("pinocchio", "mujoco"):
        ctrl = scenarios.panda_controller(scenarios.panda_robot())
        sim = sa.simulation.Simulator(ctrl, engine=engine)
        t0 = time.perf_counter()
        sim.run(2.0, scenarios.PANDA_Q0)
        wall = (time.perf_counter() - t0) / 2.0
        print(f"  free motion, {engine:9s} plant: {wall:.2f} s")
    for name, sc in (("mujoco", scenarios.mujoco_table("panda")),
                     ("pinocchio", library_table("panda", "proposed")[0])):  # fmt: skip
        t0 = time.perf_counter()
        sc.run()
        print(f"  on the table, {name:9s} plant: {(time.perf_counter() - t0) / sc.duration:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
