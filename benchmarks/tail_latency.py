"""Tail latency of the control step in a paced 1 kHz loop, with and without the GC.

The Panda contact demo (6 task axes, the presets, safety on) is recorded once;
its measured joint positions are then replayed through a fresh controller in a
loop paced at 1 kHz by ``loop_rate_limiters.RateLimiter``, for ``--seconds``
(60 by default), twice: with Python's garbage collector active, and with it
frozen and disabled for the loop (``gc.freeze(); gc.disable()``). It prints the
median, p99, p99.9 and worst step, and how many periods overran 1 ms, for the
compiled step (default) or the numpy step (``--step numpy``).

    python benchmarks/tail_latency.py [--seconds 60] [--step compiled|numpy]
"""

from __future__ import annotations

import argparse
import gc
import os
import time

import numpy as np
from loop_rate_limiters import RateLimiter

from sensorless_admittance.app import scenarios


def recorded_positions() -> np.ndarray:
    """The joint positions of one 6 s Panda contact demo, one row per period."""
    robot = scenarios.panda_robot()
    demo = scenarios.contact_demo(scenarios.panda_controller(robot), scenarios.PANDA_Q0)
    return demo.run().q_measured


def paced(q: np.ndarray, seconds: float, collector: bool, compiled: bool) -> np.ndarray:
    """Step times [s] of a loop paced at 1 kHz over the recorded positions, cycled."""
    ctrl = scenarios.panda_controller(scenarios.panda_robot(), compiled=compiled)
    n = int(seconds * 1000)
    times = np.empty(n)
    rate = RateLimiter(frequency=1000.0, warn=False)
    if not collector:
        gc.collect()
        gc.freeze()
        gc.disable()
    try:
        k = 0
        for i in range(n):
            if k == 0:
                ctrl.reset(q[0])
                k = 1
            t0 = time.perf_counter()
            ctrl.step(q[k])
            times[i] = time.perf_counter() - t0
            k = (k + 1) % len(q)
            rate.sleep()
    finally:
        if not collector:
            gc.enable()
            gc.unfreeze()
    return times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--step", choices=("compiled", "numpy"), default="compiled")
    args = parser.parse_args()
    q = recorded_positions()
    print(
        f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; {args.seconds:g} s per run, "
        f"the {args.step} step"
    )
    print(f"{'garbage collector':22s} {'p50':>8s} {'p99':>8s} {'p99.9':>8s} {'worst':>8s} "
          f"{'p99/p50':>8s} {'> 1 ms':>7s}")  # fmt: skip
    for collector in (True, False):
        t = paced(q, args.seconds, collector, args.step == "compiled") * 1e6
        p50, p99, p999 = np.percentile(t, [50, 99, 99.9])
        name = "active" if collector else "frozen, disabled"
        print(f"{name:22s} {p50:7.1f}u {p99:7.1f}u {p999:7.1f}u {t.max():7.1f}u "
              f"{p99 / p50:8.2f} {int(np.sum(t > 1000)):7d}")  # fmt: skip
    print(f"load after: {os.getloadavg()[0]:.2f}  (u = microseconds)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
