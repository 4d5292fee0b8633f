"""Record the golden logs: ``python tests/golden/record.py [CASE ...]``.

Made once, with the numpy step of the library before the one-step rewrite
(commit 6ac92fa, where this script ran with ``SENSORLESS_ADMITTANCE_STEP=numpy``):
every later step is compared with them. Recording again now uses the step's
kernels run as Python; do it only for a change of behaviour that is meant, and
say why in the commit.
"""

from __future__ import annotations

import os
import sys

import numpy as np
from cases import CASES, EVERY, FOLDER, LOOP_EVERY, LOOP_SIGNALS, SIGNALS, path, replay


def closed_loop() -> None:
    """The Panda demo and the paper scenario in closed loop, and the tables they print."""
    import sensorless_admittance as sa
    from sensorless_admittance.app import metrics, scenarios

    sys.path.insert(0, str(FOLDER.parents[1] / "examples"))
    import paper_2dof

    panda = scenarios.default_controller(scenarios.panda_robot(sa.AXIS_NAMES))
    demo = scenarios.contact_demo(panda, scenarios.PANDA_Q0, duration=6.0)
    log = demo.run()
    paper = {label: paper_2dof.run(name, 1.0, 1e-3) for name, label in paper_2dof.LABELS.items()}
    for label, run in (("demo", log), *paper.items()):
        every = {s: getattr(run, s)[::LOOP_EVERY] for s in LOOP_SIGNALS}
        np.savez_compressed(path(f"loop-{label.lower()}"), **every)
    stiffness = paper_2dof.GAINS["stiffness"] * np.eye(2)
    rows = [(label, metrics.step_metrics(run, paper_2dof.T_STEP, stiffness))
            for label, run in paper.items()]  # fmt: skip
    tables = metrics.contact_summary(demo, log).table() + "\n\n" + metrics.format_table(rows)
    (FOLDER / "tables.txt").write_text(tables + "\n")
    print(tables)


def horizon(log: dict[str, np.ndarray], other: dict[str, np.ndarray]) -> int:
    """Steps a step that rounds otherwise reproduces: before any signal is 1e-10 off.

    (Of its scale, at least 1.) Replayed without its plant, the loop of
    observer and controller may amplify rounding (the ESMO on the Panda:
    tenfold every 12 steps), or meet a tie (the hand-guided joint-limit run,
    at the rate limit): past the horizon two correct implementations part ways.
    """
    off = other["status"] != log["status"]
    for signal, values in log.items():
        scale = max(float(np.abs(values).max()), 1.0)
        diff = np.abs(other[signal] - values).reshape(len(values), -1).max(axis=1) > 1e-10 * scale
        off |= diff
    return int(np.argmax(off)) if off.any() else len(off)


def main(names: list[str]) -> None:
    os.environ["SENSORLESS_ADMITTANCE_STEP"] = "python"
    if not names:
        closed_loop()
    for name in names or sorted(CASES):
        case = CASES[name]
        qs = case.measured()
        log = replay(case, qs, compiled=False)
        log["horizon"] = np.array(horizon(log, replay(case, qs, compiled=True)))
        for signal in SIGNALS:  # the torque and status of every step, the rest of every fifth
            log[signal] = log[signal][::EVERY]
        np.savez_compressed(path(name), q=qs, **log)
        size = path(name).stat().st_size / 1e3
        print(f"{name}: {len(qs)} steps, horizon {int(log['horizon'])}, {size:.0f} kB")


if __name__ == "__main__":
    assert SIGNALS  # the signals recorded besides tau and status
    main(sys.argv[1:])
