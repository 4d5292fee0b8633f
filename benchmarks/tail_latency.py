"""Tail latency of the control step in a paced 1 kHz loop, and what reduces it.

The Panda contact demo (6 task axes, the presets, safety on) is recorded once;
its measured joint positions and its reference are then replayed through a
fresh controller (the reference set before each timed step, as the demo does)
in a loop paced at 1 kHz for ``--seconds`` (60 by default) per way of running it:

- ``sleep``: ``loop_rate_limiters.RateLimiter`` sleeps out each period, with
  Python's garbage collector active, then frozen and disabled for the loop
  (``gc.freeze(); gc.disable()``);
- ``spin``: the loop sleeps until ``--spin`` seconds (0.2 ms) before the next
  period and spins on the clock for the rest, GC frozen: the core never idles;
- ``spin, pinned``: the same on one core (``os.sched_setaffinity``) with
  ``SCHED_FIFO`` priority where the process may take it;
- ``rnea + crba alone``: the compiled step's two Pinocchio calls, paced as
  ``sleep, GC frozen``: what the machine makes of a few microseconds of work
  that waits a millisecond between runs.

It prints the median, p99, p99.9 and worst step and how many periods overran
1 ms, for the compiled step (default) or the same kernels run as Python (``--step python``).

    python benchmarks/tail_latency.py [--seconds 60] [--step compiled|python] [--spin 2e-4]
"""

from __future__ import annotations

import argparse
import gc
import os
import time

import numpy as np
import pinocchio as pin
from loop_rate_limiters import RateLimiter

from sensorless_admittance.app import scenarios

PERIOD = 1e-3


def recorded() -> tuple[np.ndarray, list[dict]]:
    """The joint positions and reference of one 6 s Panda contact demo, one per period."""
    robot = scenarios.panda_robot()
    demo = scenarios.contact_demo(scenarios.panda_controller(robot), scenarios.PANDA_Q0)
    q = demo.run().q_measured
    assert demo.reference is not None
    return q, [demo.reference(k * PERIOD) for k in range(len(q))]


class RigidBodyFloor:
    """The compiled step's Pinocchio calls alone, with a controller's interface."""

    def __init__(self) -> None:
        robot = scenarios.panda_robot()
        self.model, self.data = robot.model, robot.model.createData()
        self.zero = np.zeros(robot.nv)

    def reset(self, q0: np.ndarray) -> None:  # noqa: D102 - as the controller's
        pass

    def set_reference(self, **kwargs: object) -> None:  # noqa: D102 - as the controller's
        pass

    def step(self, q: np.ndarray) -> None:  # noqa: D102 - as the controller's
        pin.rnea(self.model, self.data, q, self.zero, self.zero)
        pin.crba(self.model, self.data, q, pin.Convention.WORLD)


def paced(record, seconds: float, step: str, collector: bool, spin: float) -> np.ndarray:
    """Step times [s] of a loop paced at 1 kHz over the recorded run, cycled.

    ``spin`` 0 sleeps with a ``RateLimiter``; otherwise the loop sleeps until
    ``spin`` seconds before each period and spins the rest.
    """
    q, reference = record
    if step == "floor":
        ctrl = RigidBodyFloor()
    else:
        ctrl = scenarios.panda_controller(scenarios.panda_robot(), compiled=step == "compiled")
    n = int(seconds / PERIOD)
    times = np.empty(n)
    rate = RateLimiter(frequency=1.0 / PERIOD, warn=False)
    clock = time.perf_counter
    if not collector:
        gc.collect()
        gc.freeze()
        gc.disable()
    try:
        k = 0
        deadline = clock()
        for i in range(n):
            if k == 0:
                ctrl.reset(q[0])
                k = 1
            ctrl.set_reference(**reference[k])
            t0 = clock()
            ctrl.step(q[k])
            times[i] = clock() - t0
            k = (k + 1) % len(q)
            if spin <= 0.0:
                rate.sleep()
                continue
            deadline += PERIOD
            rest = deadline - clock() - spin
            if rest > 0.0:
                time.sleep(rest)
            while clock() < deadline:
                pass
    finally:
        if not collector:
            gc.enable()
            gc.unfreeze()
    return times


def pin_to_one_core() -> str:
    """Run on the last core, at real-time priority where allowed; what was done."""
    done = []
    if hasattr(os, "sched_setaffinity"):
        core = max(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
        done.append(f"core {core}")
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
        done.append("SCHED_FIFO 50")
    except (AttributeError, PermissionError, OSError):
        done.append("no SCHED_FIFO (not permitted)")
    return ", ".join(done)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--step", choices=("compiled", "python"), default="compiled")
    parser.add_argument("--spin", type=float, default=2e-4, help="spun before each period [s]")
    args = parser.parse_args()
    record = recorded()
    print(
        f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; {args.seconds:g} s per run, "
        f"the {args.step} step"
    )
    print(f"{'way':30s} {'p50':>8s} {'p99':>8s} {'p99.9':>8s} {'worst':>8s} "
          f"{'p99/p50':>8s} {'> 1 ms':>7s}")  # fmt: skip
    ways = [
        ("sleep, GC active", args.step, True, 0.0),
        ("sleep, GC frozen", args.step, False, 0.0),
        (f"spin {args.spin * 1e3:g} ms, GC frozen", args.step, False, args.spin),
        ("rnea + crba alone", "floor", False, 0.0),
        ("spin, pinned", args.step, False, args.spin),
    ]
    for name, step, collector, spin in ways:
        if name == "spin, pinned":
            print(f"  ({pin_to_one_core()})")
        t = paced(record, args.seconds, step, collector, spin) * 1e6
        p50, p99, p999 = np.percentile(t, [50, 99, 99.9])
        print(f"{name:30s} {p50:7.1f}u {p99:7.1f}u {p999:7.1f}u {t.max():7.1f}u "
              f"{p99 / p50:8.2f} {int(np.sum(t > 1000)):7d}")  # fmt: skip
    print(f"load after: {os.getloadavg()[0]:.2f}  (u = microseconds)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
