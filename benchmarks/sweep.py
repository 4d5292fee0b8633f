"""A sweep of 64 Panda scenarios (2 s each), serial and on a local process pool.

The cases: the Panda presets under a step push, 4 observers x 16 push
directions and sizes. The same :func:`~sensorless_admittance.simulation.sweep.sweep`
runs them in one thread (``ThreadPoolExecutor(1)``) and on a process pool
(the default, one process per core); it prints both wall times, their ratio,
the machine's load, and whether the two tables are identical.

    python benchmarks/sweep.py [--cases 64]
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios


def push(case: dict) -> dict:
    """The Panda presets holding their pose under a step push; its steady numbers."""
    angle, size = case["angle"], case["force"]
    force = size * np.array([np.cos(angle), np.sin(angle), -0.5])
    sc = scenarios.panda_push(case["observer"], force=tuple(force), t_step=0.2)
    log = sc.run(2.0)
    return {
        "estimate error [N]": float(np.abs(log.wrench_est[-1, :3] - force).max()),
        "peak torque [N m]": float(np.abs(log.tau).max()),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=64)
    args = parser.parse_args()
    cases = sa.simulation.grid(
        observer=["proposed", "eso", "esmo", "momentum"],
        angle=list(np.linspace(0.0, 2 * np.pi, 8, endpoint=False)),
        force=[5.0, 10.0],
    )[: args.cases]
    print(f"{len(cases)} cases, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    t0 = time.perf_counter()
    serial = sa.simulation.sweep(push, cases, ThreadPoolExecutor(1))
    t_serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    pooled = sa.simulation.sweep(push, cases)  # a local process pool, one process per core
    t_pool = time.perf_counter() - t0
    print(f"serial: {t_serial:.1f} s, process pool: {t_pool:.1f} s, "
          f"pool / serial = {t_pool / t_serial:.3f} (1/{t_serial / t_pool:.2f})")  # fmt: skip
    print(f"identical results: {pooled.metrics == serial.metrics}")
    print(f"load after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
