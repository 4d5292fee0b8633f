"""Reproduce the paper's 2-DOF study (Dao, Kwak & Ahn, ICMT 2022, Section IV).

Runs the step-contact scenario with the proposed observer, the ESO, the ESMO
and the generalized momentum observer, writes the paper's three figures as
PNGs and prints a metrics table.

    python examples/paper_2dof.py [--out out/paper_2dof] [--duration 1.0] [--no-plots]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sensorless_admittance import presets
from sensorless_admittance.metrics import format_table, step_metrics

LABELS = {"proposed": "Proposed", "eso": "ESO", "esmo": "ESMO", "momentum": "GMO"}


def run(duration: float, dt: float) -> dict:
    """Run every observer on the paper's scenario; return the logs by label."""
    logs = {}
    for name, label in LABELS.items():
        logs[label] = presets.paper_2dof(name, dt=dt).run(duration)
    return logs


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("out/paper_2dof"), help="output folder")
    parser.add_argument(
        "--duration", type=float, default=presets.PAPER_DURATION, help="simulated time [s]"
    )
    parser.add_argument("--dt", type=float, default=1e-3, help="control period [s]")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    args = parser.parse_args(argv)

    logs = run(args.duration, args.dt)
    stiffness = presets.PAPER_GAINS["stiffness"] * __import__("numpy").eye(2)
    rows = [
        (label, step_metrics(log, presets.PAPER_T_STEP, stiffness)) for label, log in logs.items()
    ]
    print(
        f"Paper 2-DOF study: step force {presets.PAPER_FORCE[0]:g} N in x and "
        f"{presets.PAPER_FORCE[2]:g} N in z at t = {presets.PAPER_T_STEP} s, "
        f"omega = {presets.PAPER_OMEGA:g} rad/s, dt = {args.dt * 1e3:g} ms"
    )
    print(format_table(rows))
    args.out.mkdir(parents=True, exist_ok=True)
    written = []
    for label, log in logs.items():
        written.append(log.save(args.out / f"log_{label.lower()}.npz"))
    if not args.no_plots:
        from sensorless_admittance import plotting

        paper = {k: logs[k] for k in ("ESO", "ESMO", "Proposed")}
        written.append(plotting.plot_forces(paper, args.out / "fig3_force_estimation.png"))
        written.append(plotting.plot_positions(paper, args.out / "fig4_position_tracking.png"))
        written.append(plotting.plot_torques(paper, args.out / "fig5_control_torques.png"))
        written.append(plotting.plot_velocity_error(logs, args.out / "velocity_error.png"))
    print("\nwrote:")
    for p in written:
        print(f"  {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
