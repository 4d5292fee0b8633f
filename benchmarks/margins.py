"""Stability margins of the Panda presets, per observer: delay, encoders, payload, walls.

Each cell is one closed-loop run of the Panda with the library's presets
(``app.scenarios.panda_controller``) and the default safety settings:

- actuation delay of 0-3 control periods, a 10 N push: the steady force estimate;
- encoders of 16-24 bits per turn, with and without 1e-5 rad Gaussian noise, holding
  still: the standard deviation of the force estimate and of the torque;
- an unknown payload of 0-3 kg, 10 cm past the TCP: the force estimate (its weight);
- a table of 1e3-1e6 N/m touching the hand, the reference 5 mm into it: the contact
  force peak to peak over the last 0.5 s (a limit cycle shows as a large one).

A run the divergence monitor stops is printed ``diverged@t`` (the time [s]), one the
controller faults on ``FAULT@t`` with the reason (the simulator stops soon after).

The cells run through ``sa.simulation.sweep`` (a local process pool, one process per core).

    python benchmarks/margins.py [--observers proposed,eso] [--markdown]
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable

import numpy as np

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios

Q0 = scenarios.PANDA_Q0


def guarded(fn: Callable[[], str]) -> str:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return fn()
    except sa.exceptions.DivergenceError as exc:
        return f"diverged@{exc.time:.2f}"


def fault_of(log: sa.simulation.SimulationLog) -> str | None:
    """``FAULT@t (REASON)`` if the controller faulted, else None."""
    fault = np.flatnonzero(log.flagged(sa.Status.FAULT))
    if not fault.size:
        return None
    k = fault[0]
    reasons = (sa.Status.LIMIT_CYCLE, sa.Status.OVERSPEED, sa.Status.PERIOD,
               sa.Status.SAMPLE_FROZEN, sa.Status.SAMPLE_REJECTED)  # fmt: skip
    why = [s.name for s in reasons if log.flagged(s)[k]]
    return f"FAULT@{log.t[k]:.2f} ({', '.join(why) or 'rejected samples'})"


def delay_cell(observer: str, periods: int) -> str:
    def run() -> str:
        ctrl = scenarios.panda_controller(scenarios.panda_robot(), observer)
        sim = sa.simulation.Simulator(
            ctrl, sa.simulation.StepForce([10.0, 0, 0], 0.2), delay=periods
        )
        log = sim.run(1.0, Q0)
        return fault_of(log) or f"{log.wrench_est[-1, 0]:.2f} N"

    return guarded(run)


def encoder_cell(observer: str, bits: int, noise: float) -> str:
    def run() -> str:
        ctrl = scenarios.panda_controller(scenarios.panda_robot(), observer)
        sim = sa.simulation.Simulator(
            ctrl, encoder_resolution=2 * np.pi / 2**bits, encoder_noise=noise, seed=1
        )
        log = sim.run(0.8, Q0)
        if fault := fault_of(log):
            return fault
        tail = log.t > 0.3
        f_std = log.wrench_est[tail, :3].std(axis=0).max()
        t_std = log.tau[tail].std(axis=0).max()
        return f"{f_std:.3g} N / {t_std:.3g} N·m"

    return guarded(run)


def payload_cell(observer: str, mass: float) -> str:
    def run() -> str:
        robot = scenarios.panda_robot()
        ctrl = scenarios.panda_controller(robot, observer)
        plant = scenarios.with_payload(robot, mass) if mass > 0 else None
        log = sa.simulation.Simulator(ctrl, plant=plant).run(1.5, Q0)
        return fault_of(log) or f"{log.wrench_est[-1, 2]:.2f} N"

    return guarded(run)


def wall_cell(observer: str, stiffness: float) -> str:
    def run() -> str:
        robot = scenarios.panda_robot()
        ctrl = scenarios.panda_controller(robot, observer)
        p0 = robot.compute(Q0, np.zeros(7)).position
        # a table touching the hand; the reference goes 5 mm into it (shaped, as any)
        wall = sa.simulation.SpringDamperPlane(p0, [0, 0, 1.0], stiffness=stiffness)
        press = {"position": p0 - [0, 0, 0.005]}
        log = sa.simulation.Simulator(ctrl, wall).run(1.5, Q0, reference=lambda t: press)
        if fault := fault_of(log):
            return fault
        tail = log.t > 1.0
        return f"{np.ptp(log.wrench[tail, 2]):.3g} N (mean {log.wrench[tail, 2].mean():.3g})"

    return guarded(run)


CELLS: dict[str, Callable[..., str]] = {
    "delay": delay_cell,
    "encoder": encoder_cell,
    "payload": payload_cell,
    "wall": wall_cell,
}

ROWS: list[tuple[str, str, tuple]] = [
    *[(f"delay {d} periods: F_est of 10 N", "delay", (d,)) for d in range(4)],
    *[
        (f"{b}-bit encoders{' + 1e-5 rad' if n else ''}: F / tau std", "encoder", (b, n))
        for b in (16, 20, 24)
        for n in (0.0, 1e-5)
    ],
    *[(f"payload {m:g} kg: F_est z", "payload", (m,)) for m in (0, 1, 2, 3)],
    *[(f"wall {k:.0e} N/m: F peak to peak", "wall", (k,)) for k in (1e3, 1e4, 1e5, 1e6)],
]


def cell(case: dict) -> dict:
    """One cell of the table: a case of the sweep."""
    return {"cell": CELLS[case["kind"]](case["observer"], *case["args"])}


def main(argv: list[str] | None = None) -> int:
    """Print the margins table (cells through ``sa.simulation.sweep``: a process per core)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--observers", default=",".join(sa.available_observers()))
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    parser.add_argument("--only", help="only the rows whose label contains this text")
    args = parser.parse_args(argv)
    observers = [o for o in args.observers.split(",") if o]
    rows = [r for r in ROWS if not args.only or args.only in r[0]]
    cases = [{"kind": kind, "args": params, "observer": o}
             for _, kind, params in rows for o in observers]  # fmt: skip
    values = sa.simulation.sweep(cell, cases).column("cell")
    if args.markdown:
        print("| case | " + " | ".join(observers) + " |")
        print("|---" * (len(observers) + 1) + "|")
    else:
        print(f"{'case':<40}" + "".join(f"{o:>26}" for o in observers))
    n = len(observers)
    for i, (label, _, _) in enumerate(rows):
        row = values[i * n : (i + 1) * n]
        if args.markdown:
            print(f"| {label} | " + " | ".join(row) + " |")
        else:
            print(f"{label:<40}" + "".join(f"{v:>26}" for v in row))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
