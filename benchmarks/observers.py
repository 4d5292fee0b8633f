"""The five observers at one force bandwidth, on a Panda whose model is exact.

Each observer's gains come from ``sa.tune_observer`` for the rise time of the
proposed observer at ω = 250 rad/s (the 10–90 % rise time of its per-joint estimate
after a step in the force, at 1 kHz), for each encoder:

- 20-bit: quantised to 2π/2²⁰;
- 16-bit: quantised to 2π/2¹⁶;
- 20-bit, σ 1e-5: 20-bit with Gaussian noise of 1e-5 rad on each joint.

The Panda presets otherwise; three runs of 3 s (the cases of
``benchmarks/identification.py``): free motion (a 5 cm circle at 0.5 Hz, RMS of the
estimate's error after 0.5 s), at rest (|mean| and RMS after 2.5 s) and a 10 N push
down from 1 s (|mean error| after 2.5 s); beside them the 10–90 % rise time of the estimate after
the push, measured in the same run without encoder error (no observer wins by being
slower). A run whose controller faults (it then stops) says when.

``--trade`` also sweeps the rise time and prints, per observer, the free-motion error
at each (20-bit), and with ``--plot PATH`` draws it (docs/images/observer_tuning.png).

    python benchmarks/observers.py [--observers proposed,kalman] [--trade] [--plot PNG]
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np
from identification import case_error, case_inputs  # (this folder's benchmark)

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios
from sensorless_admittance.tuning import TWENTY_BITS, observer_response, rise_time_of

ENCODERS = {
    "20-bit": (TWENTY_BITS, 0.0),
    "16-bit": (2 * np.pi / 2**16, 0.0),
    "20-bit, σ 1e-5": (TWENTY_BITS, 1e-5),
}
PUSH = 10.0  # [N], down from 1 s
RISE_TIMES = (0.006, 0.008, 0.010, 0.0137, 0.020, 0.030, 0.045)  # [s], the --trade sweep


def proposed(robot: sa.RobotModel) -> sa.tuning.ObserverTuning:
    """The proposed observer at the Panda presets' ω, as the table's reference."""
    rise, noise = observer_response(sa.NonlinearObserver(robot, scenarios.PANDA_OMEGA))
    return sa.tuning.ObserverTuning("proposed", {"omega": scenarios.PANDA_OMEGA}, rise, noise,
                                    1e-3, robot)  # fmt: skip


def run(robot: sa.RobotModel, tuning: sa.tuning.ObserverTuning, case: str,
        encoder: tuple[float, float]) -> sa.simulation.SimulationLog:  # fmt: skip
    """One 3 s run of the Panda presets with the tuned observer (``case_inputs``' cases)."""
    env, reference = case_inputs(robot, case)
    with warnings.catch_warnings():  # bandwidth x dt above 0.3 (the ESO): measured all the same
        warnings.simplefilter("ignore", sa.exceptions.ParameterWarning)
        ctrl = scenarios.panda_controller(robot, tuning.make())
    resolution, noise = encoder
    sim = sa.simulation.Simulator(ctrl, env, encoder_resolution=resolution, encoder_noise=noise)
    return sim.run(3.0, scenarios.PANDA_Q0, reference=reference)


def fault_time(log: sa.simulation.SimulationLog) -> float | None:
    """When the run's controller faulted (it then stops), or ``None``."""
    faults = np.flatnonzero(log.status & int(sa.Status.FAULT))
    return float(log.t[faults[0]]) if faults.size else None


def rise_time(robot: sa.RobotModel, tuning: sa.tuning.ObserverTuning) -> float:
    """10–90 % rise time of the estimate's push [s], in the push run without encoder error."""
    log = run(robot, tuning, "push", (0.0, 0.0))
    after = log.t >= 1.0
    return rise_time_of(-log.wrench_est[after, 2], float(log.t[1] - log.t[0]), PUSH)


def measure(robot: sa.RobotModel, tuning: sa.tuning.ObserverTuning,
            encoder: tuple[float, float]) -> dict[str, float | str]:  # fmt: skip
    """Free RMS, rest bias and RMS, push error [N] (or when the run faulted)."""
    out: dict[str, float | str] = {}
    for case in ("free", "rest", "push"):
        log = run(robot, tuning, case, encoder)
        fault = fault_time(log)
        if fault is not None:
            out[case] = out[f"{case} rms"] = f"FAULT {fault:.2f} s"
            continue
        out[case] = case_error(log, case)
        if case != "free":  # and the scatter about it, over the same last 0.5 s
            tail = log.t > 2.5
            err = (log.wrench_est[:, :3] - log.wrench[:, :3])[tail]
            out[f"{case} rms"] = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    return out


def cell(value: float | str) -> str:
    return f"{value:13.4f}" if isinstance(value, float) else f"{value:>13s}"


def matched(robot: sa.RobotModel, name: str, target: float, per_joint: float,
            encoder: tuple[float, float]) -> tuple[sa.tuning.ObserverTuning, float]:  # fmt: skip
    """The tuning of ``name`` whose push rise time in closed loop is ``target`` or shorter.

    ``tune_observer`` meets a rise time on one joint; in the loop the arm yields under
    the push and the rise differs a little, so the per-joint target is corrected until
    the loop's is within 0.3 % below ``target``.
    """
    goal = per_joint
    for _ in range(8):
        tuning = sa.tune_observer(robot, name, rise_time=goal, encoder_resolution=encoder[0],
                                  encoder_noise=encoder[1])  # fmt: skip
        rise = rise_time(robot, tuning)
        if 0.997 * target <= rise <= target:
            break
        goal *= 0.9985 * target / rise
    return tuning, rise


def table(robot: sa.RobotModel, names: list[str]) -> None:
    cols = ("rise [ms]", "free RMS [N]", "rest bias [N]", "rest RMS [N]", "push err [N]")
    reference = proposed(robot)
    per_joint = reference.rise_time
    target = rise_time(robot, reference)
    print(f"the proposed observer at ω = {scenarios.PANDA_OMEGA:g} rad/s: rise time "
          f"{1e3 * per_joint:.3f} ms per joint, {1e3 * target:.3f} ms in the push; every "
          "observer is tuned to the push's, or shorter")  # fmt: skip
    for label, encoder in ENCODERS.items():
        print(f"\n{label} encoder")
        print(f"{'observer':10s} {'gains':38s} " + " ".join(f"{c:>13s}" for c in cols))
        for name in names:
            if name == "proposed":
                tuning, rise = reference, target
            else:
                tuning, rise = matched(robot, name, target, per_joint, encoder)
            gains = ", ".join(f"{k} {v:.1f}" for k, v in tuning.params.items())
            m = measure(robot, tuning, encoder)
            values = (1e3 * rise, m["free"], m["rest"], m["rest rms"], m["push"])
            print(f"{name:10s} {gains:38s} " + " ".join(cell(v) for v in values))


def trade(robot: sa.RobotModel, names: list[str], plot: Path | None) -> None:
    print("\nfree-motion error [N] against the estimate's rise time (20-bit, tuned per point)")
    print(f"{'observer':10s} " + " ".join(f"{1e3 * r:>8.1f}" for r in RISE_TIMES) + "  [ms]")
    curves: dict[str, list[tuple[float, float]]] = {}
    for name in names:
        row, points = [], []
        for target in RISE_TIMES:
            try:
                tuning = sa.tune_observer(robot, name, rise_time=target)
            except sa.exceptions.ParameterError:  # faster than it reaches at this period
                row.append("       -")
                continue
            free = measure(robot, tuning, ENCODERS["20-bit"])["free"]
            if not isinstance(free, float):
                row.append("   FAULT")
                continue
            row.append(f"{free:8.4f}")
            points.append((rise_time(robot, tuning), free))
        curves[name] = points
        print(f"{name:10s} " + " ".join(row))
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4.5))
        for name, points in curves.items():
            if points:
                r, e = np.array(points).T
                ax.loglog(1e3 * r, e, "o-", label=name)
        reference = proposed(robot)
        ax.axvline(1e3 * rise_time(robot, reference), color="0.6", ls="--", lw=1)
        ax.text(1e3 * rise_time(robot, reference), ax.get_ylim()[1], " proposed at ω = 250",
                va="top", color="0.4", fontsize=8)  # fmt: skip
        ticks = [6, 8, 10, 14, 20, 30, 45]
        ax.set_xticks(ticks)
        ax.set_xticklabels([str(t) for t in ticks])
        ax.minorticks_off()
        ax.set_xlabel("rise time of the estimate after a 10 N step, measured [ms]")
        ax.set_ylabel("free-motion force error, RMS [N]")
        ax.set_title("Panda, exact model, 20-bit encoders: error against speed")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(plot, dpi=110)
        print(f"wrote {plot}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--observers", default=",".join(sa.available_observers()))
    parser.add_argument("--trade", action="store_true", help="also sweep the rise time")
    parser.add_argument("--plot", type=Path, default=None, help="draw the sweep here (PNG)")
    args = parser.parse_args(argv)
    robot = scenarios.panda_robot()
    names = args.observers.split(",")
    t0 = time.perf_counter()
    table(robot, names)
    if args.trade or args.plot is not None:
        trade(robot, names, args.plot)
    print(f"\n({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
