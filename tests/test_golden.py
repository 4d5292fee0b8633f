"""Today's step against the golden logs of the numpy step it replaced.

``tests/golden/`` holds, for each run of ``golden/cases.py`` (every observer,
friction, limits, faults, the reflex, the joint-limit guard, tare and payload,
shaping, the stabilizer), the measured joint positions of a closed-loop run and
what the numpy step of the library returned for them, step by step (recorded
once, before the one-step rewrite). The positions are replayed through today's
step: every torque and every other signal agrees within ``RTOL`` of its largest
magnitude in the run, every status exactly. The Panda demo and the paper
scenario run in closed loop and print the same tables.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

import sensorless_admittance as sa

sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))
import cases as golden  # noqa: E402 - the folder's own module, after its path

FAULT = int(sa.Status.FAULT)
RTOL = 1e-9  # of each signal's largest magnitude in the run (at least 1), step by step
LOOP_RTOL = 1e-8  # closed loop: the plant integrates the rounding of both steps


def _agree(name: str, got: np.ndarray, want: np.ndarray, rtol: float) -> float:
    got, want = np.asarray(got, float), np.asarray(want, float)
    assert got.shape == want.shape, name
    assert np.array_equal(np.isfinite(got), np.isfinite(want)), name
    fin = np.isfinite(want)
    scale = max(float(np.abs(want[fin]).max(initial=0.0)), 1.0)
    err = float(np.abs(got[fin] - want[fin]).max(initial=0.0)) / scale
    assert err <= rtol, f"{name}: {err:.2g} of its scale"
    return err


def check_replay(name: str, compiled: bool) -> dict[str, float]:
    case = golden.CASES[name]
    want = dict(np.load(golden.path(name)))
    end = int(want.pop("horizon"))  # see record.horizon: rounding is amplified past it
    assert end > 200
    got = golden.replay(case, want.pop("q")[:end], compiled=compiled)
    # up to a fault: from there the old step held its last torque, today's commands the
    # controlled stop (issue 18; tests/test_loop.py checks it), in the fault to the end
    faulted = np.flatnonzero(want["status"][:end] & FAULT)
    cut = end if faulted.size == 0 else int(faulted[0])
    assert np.array_equal(got["status"][:cut], want["status"][:cut]), "the status of every step"
    assert np.all(got["status"][cut:end] & FAULT), "in the fault from where the old step was"
    shown = sa.Status(int(np.bitwise_or.reduce(got["status"])))
    assert shown & case.flags == case.flags, f"the run shows {case.flags!r}"
    errors = {}
    for signal, values in want.items():
        every = golden.EVERY if signal in golden.SIGNALS else 1
        mine = got[signal][:cut][::every]
        errors[signal] = _agree(signal, mine, values[: len(mine)], RTOL)
    return errors


@pytest.mark.parametrize("name", sorted(golden.CASES))
def test_replay_agrees_with_the_golden_log(name):
    check_replay(name, compiled=True)


@pytest.mark.parametrize("name", sorted(golden.CASES))
def test_the_plain_step_agrees_too(name):
    # the same kernels run as Python (about a millisecond a Panda step)
    check_replay(name, compiled=False)


def _without_times(text: str) -> str:
    """The tables less what a clock measured (compute time per step)."""
    lines = [line for line in text.splitlines() if "compute time" not in line]
    return "\n".join(re.sub(r"\s+\S+$", "", line) if "step [us]" in line or re.match(
        r"^\s*(Proposed|ESO|ESMO|GMO|-+)\s", line) else line for line in lines)  # fmt: skip


def _rows(text: str) -> list[str]:
    """The table's lines with their runs of spaces made one (a wider column changes no digit)."""
    return [" ".join(line.split()) for line in text.splitlines()]


def test_closed_loop_runs_agree_and_print_the_same_tables():
    sys.path.insert(0, str(golden.FOLDER.parents[1] / "examples"))
    import paper_2dof

    from sensorless_admittance.app import metrics, scenarios

    panda = scenarios.default_controller(scenarios.panda_robot(sa.AXIS_NAMES))
    demo = scenarios.contact_demo(panda, scenarios.PANDA_Q0, duration=6.0)
    log = demo.run()
    paper = {label: paper_2dof.run(name, 1.0, 1e-3) for name, label in paper_2dof.LABELS.items()}
    for label, run in (("demo", log), *paper.items()):
        want = np.load(golden.path(f"loop-{label.lower()}"))
        for signal in want.files:
            every = getattr(run, signal)[:: golden.LOOP_EVERY]
            if signal == "status":
                assert np.array_equal(every, want[signal]), label
            else:
                _agree(f"{label} {signal}", every, want[signal], LOOP_RTOL)
    stiffness = paper_2dof.GAINS["stiffness"] * np.eye(2)
    rows = [(label, metrics.step_metrics(run, paper_2dof.T_STEP, stiffness))
            for label, run in paper.items()]  # fmt: skip
    tables = metrics.contact_summary(demo, log).table() + "\n\n" + metrics.format_table(rows)
    want = (golden.FOLDER / "tables.txt").read_text().rstrip("\n")
    # every row the old step printed, digit for digit (columns may widen), and no other row
    # but the one added since: what the admittance makes of the push with the damping used
    rows, old = _rows(_without_times(tables)), _rows(_without_times(want))
    added = [row for row in rows if row not in old]
    assert [row for row in rows if row in old] == old
    assert len(added) == 1 and added[0].startswith("the admittance's own response"), added
