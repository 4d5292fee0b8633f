"""Franka Panda under force-sensorless admittance control, shown in meshcat.

The Panda (example-robot-data, arm joints only, fingers locked) controls all
six axes at ``panda_hand_tcp`` from joint positions alone. Scenario (about
6 s): hold still, move in free motion, come down onto a table (a
spring-damper plane) and rest on it, take a push from the side, release.

Headless by default: writes ``replay.html`` (a self-contained meshcat replay
that opens in any browser, no server needed), PNG plots and ``log.npz`` into
the output folder, and prints a summary table. ``--live`` also shows the run
in a live meshcat viewer, in real time.

    python examples/panda_admittance.py [--observer proposed] [--live] [--out out/panda]
"""

from __future__ import annotations

import sys

from sensorless_admittance import cli


def main(argv: list[str] | None = None) -> int:
    """Run the Panda demo (same options as ``sensorless-admittance panda``)."""
    return cli.main(["panda", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    raise SystemExit(main())
