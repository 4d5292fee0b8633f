"""What the control loop (``sa.run``) costs besides the controller step and the robot's calls.

The Panda contact demo (6 s, the presets) is first simulated; then ``sa.run``
drives two robots with the same compiled controller, ``--repeats`` times each:

- ``replay``: a robot interface that hands back the recorded encoder samples
  with their time stamps and takes the torques (a real robot's path: no truth
  to log, the hand pose from the controller's model);
- ``simulated``: the demo itself, the plant behind a ``SimulatedRobot``.

Per step it prints the loop's whole time, the controller step (timed inside
the loop, ``log.step_time``), the robot's calls (read, write, added, truth,
timed alone over the same steps), the reference (the demo's ``reference(t)``
and ``set_reference``, timed alone) and what is left: the loop's own
bookkeeping (logging, checks), each with its ratio to the controller step
measured in the same run. Median of the repeats.

    python benchmarks/loop_cost.py [--repeats 5] [--duration 6]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios
from sensorless_admittance.hardware import Drives, Reading
from sensorless_admittance.simulation import SimulatedRobot


class Replay:
    """Recorded encoder samples behind the robot interface (a robot that costs nothing)."""

    dt = 1e-3
    drives = Drives.NOTHING

    def __init__(self, log: sa.simulation.SimulationLog):
        pairs = zip(log.t, log.q_measured, strict=True)
        self.readings = [Reading(float(t), q.copy()) for t, q in pairs]
        self.zero = np.zeros(log.tau.shape[1])
        self.k = 0

    def start(self) -> Reading:
        """The first sample."""
        self.k = 0
        return self.readings[0]

    def read(self) -> Reading:
        """The next sample."""
        self.k += 1
        return self.readings[self.k]

    def write(self, tau: np.ndarray) -> None:
        """Nothing: the samples are recorded."""

    def added(self, reading: Reading) -> np.ndarray:
        """Nothing is added."""
        return self.zero

    def stop(self) -> None:
        """Nothing to stop."""

    def truth(self) -> None:
        """A robot's: none."""
        return None


def calls(robot: Replay | SimulatedRobot, taus: np.ndarray) -> float:
    """The robot's own calls of a run, alone (seconds per step)."""
    clock = time.perf_counter
    reading = robot.start()
    t0 = clock()
    for tau in taus[:-1]:
        robot.truth()
        robot.write(tau - robot.added(reading))
        reading = robot.read()
    robot.truth()
    return (clock() - t0) / len(taus)


def reference_cost(ctrl: sa.AdmittanceController, reference, times: np.ndarray) -> float:
    """The demo's reference function and ``set_reference`` alone (seconds per step)."""
    clock = time.perf_counter
    t0 = clock()
    for t in times:
        ctrl.set_reference(**reference(t))
    return (clock() - t0) / len(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--duration", type=float, default=6.0, help="run length [s]")
    args = parser.parse_args()
    ctrl = scenarios.panda_controller(scenarios.panda_robot())
    demo = scenarios.contact_demo(ctrl, scenarios.PANDA_Q0, duration=args.duration)
    recorded = demo.run()
    sim = demo.simulator
    print(f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; the {args.duration:g} s "
          f"Panda contact demo, {len(recorded.t)} steps, {args.repeats} runs each")  # fmt: skip

    def simulated() -> SimulatedRobot:
        return SimulatedRobot(sim.plant, ctrl.dt, demo.q0, substeps=sim.substeps,
                              encoder=sa.simulation.Encoder())  # fmt: skip

    rows = []
    for name, make in (("replay", lambda: Replay(recorded)), ("simulated", simulated)):
        totals, steps, robots, refs = [], [], [], []
        for _ in range(args.repeats):
            robot = make()
            t0 = time.perf_counter()
            log = sa.run(ctrl, robot, args.duration, reference=demo.reference)
            totals.append((time.perf_counter() - t0) / len(log.t))
            steps.append(float(np.mean(log.step_time)))
            robots.append(calls(make(), log.tau))
            refs.append(reference_cost(ctrl, demo.reference, log.t))
        total, step, robot_cost, ref = (
            float(np.median(x)) * 1e6 for x in (totals, steps, robots, refs)
        )
        rows.append((name, total, step, robot_cost, ref, total - step - robot_cost - ref))
    print(f"\n{'robot':10s} {'loop':>7s} {'step':>7s} {'robot':>7s} {'refer.':>7s} "
          f"{'rest':>7s}  refer./step  rest/step  (refer.+rest)/step   [us per step]")  # fmt: skip
    for name, total, step, robot_cost, ref, rest in rows:
        print(f"{name:10s} {total:7.1f} {step:7.1f} {robot_cost:7.1f} {ref:7.1f} {rest:7.1f}  "
              f"{ref / step:11.2f}  {rest / step:9.2f}  {(ref + rest) / step:18.2f}")  # fmt: skip
    print(
        "(rest: the loop's own bookkeeping, logging and checks; refer.: the demo's "
        "reference(t) and set_reference every step)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
