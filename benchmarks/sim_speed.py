"""How fast the simulator runs the Panda contact demo, and how exactly.

The 6 s contact demo (the Panda presets, table, side push; what
``examples/panda_admittance.py`` runs) is simulated

- with the Python plant at ten RK4 sub-steps per control period: the
  reference (before the compiled plant, the simulator's default), and
- with the compiled plant (the default where numba is installed) at 10, 5, 2
  and 1 sub-steps (``Simulator(substeps=...)``),

each ``--repeats`` times, interleaved. It prints simulated seconds per wall
second (median and best of the repeats), the largest joint-position
difference from the reference over the whole run, and the machine's load.
The compiled controller step is used throughout. ``--breakdown`` then times
the parts of a simulated step (one RK4 step per period), in the simulator's
order.

    python benchmarks/sim_speed.py [--repeats 3] [--duration 6] [--breakdown]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios


def demo(substeps: int, compiled: bool, duration: float) -> scenarios.Scenario:
    """The contact demo on the Panda presets, its plant as asked."""
    ctrl = scenarios.panda_controller(scenarios.panda_robot())
    sc = scenarios.contact_demo(ctrl, scenarios.PANDA_Q0, duration=duration, substeps=substeps)
    sc.simulator.plant = sa.simulation.Plant(ctrl.robot, sc.environment, compiled=compiled)
    return sc


def breakdown(duration: float) -> None:
    """The simulator's loop written out, each part timed (one RK4 step per period)."""
    sc = demo(1, True, duration)
    sim, ctrl = sc.simulator, sc.controller
    plant, watch = sim.plant, sim.divergence.watch(ctrl)
    n, dt = round(duration / ctrl.dt) + 1, ctrl.dt
    names = (
        "reference(t)", "set_reference", "controller step", "plant.ee_motion", "plant.wrench",
        "step_record + log", "divergence check", "plant.integrate",
    )  # fmt: skip
    spent = np.zeros(len(names))
    q, v = sc.q0.copy(), np.zeros(ctrl.robot.nv)
    log = sa.simulation.SimulationLog.for_robot(n, ctrl.robot)
    ctrl.reset(q)
    clock = time.perf_counter
    for k in range(n):
        t = k * dt
        t0 = clock()
        target = sc.reference(t)
        t1 = clock()
        ctrl.set_reference(**target)
        t2 = clock()
        if k:
            ctrl.step(q)
        t3 = clock()
        motion = plant.ee_motion(q, v)
        t4 = clock()
        wrench = plant.wrench(t, q, v)
        t5 = clock()
        rec = ctrl.step_record()
        log.record_step(k, t, q, v, q, motion.position, motion.rotation, wrench, rec, t3 - t2)
        t6 = clock()
        watch.check(t, q, v, motion.position, motion.rotation, rec)
        t7 = clock()
        q, v = plant.integrate(t, q, v, ctrl.tau, dt, 1)
        t8 = clock()
        spent += np.diff([t0, t1, t2, t3, t4, t5, t6, t7, t8])
    per_step = spent / n * 1e6
    print(f"\nparts of a simulated step, one RK4 step per period (mean over {n} steps) [us]")
    for name, value in zip(names, per_step, strict=True):
        print(f"  {name:20s} {value:6.1f}")
    print(f"  {'sum':20s} {per_step.sum():6.1f}  ({1e3 / per_step.sum():.1f}x real time)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=6.0, help="simulated time [s]")
    parser.add_argument("--breakdown", action="store_true", help="time the parts of a step")
    args = parser.parse_args()
    cases = [("python", 10, False)] + [("compiled", s, True) for s in (10, 5, 2, 1)]
    runs = {case: demo(case[1], case[2], args.duration) for case in cases}
    for sc in runs.values():  # compile and warm up
        sc.run(0.05)
    print(f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; the {args.duration:g} s "
          f"Panda contact demo, {args.repeats} runs each, interleaved")  # fmt: skip
    walls: dict[tuple, list[float]] = {case: [] for case in cases}
    logs: dict[tuple, sa.simulation.SimulationLog] = {}
    for _ in range(args.repeats):
        for case, sc in runs.items():
            t0 = time.perf_counter()
            logs[case] = sc.run()
            walls[case].append(time.perf_counter() - t0)
    ref = logs[cases[0]].q
    print("plant     sub-steps  real time (median, best)  max |q - q_ref| [rad]")
    for case in cases:
        plant, sub, _ = case
        median, best = np.median(walls[case]), min(walls[case])
        err = float(np.abs(logs[case].q - ref).max())
        label = "(the reference)" if case == cases[0] else f"{err:.2e}"
        print(f"{plant:9s} {sub:9d}  {args.duration / median:8.2f}x  {args.duration / best:8.2f}x"
              f"        {label}")  # fmt: skip
    if args.breakdown:
        breakdown(args.duration)
    print(f"load after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
