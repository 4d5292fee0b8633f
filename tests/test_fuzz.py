"""Property-based fuzzing of the control step: finite torques within the limits, or a library error.

Random robots from the shipped set (the paper's arm, it with a locked elbow, the Panda, the
UR5), random task axes, states within the limits, references, gains, periods, glitches and
pushes. Every step must return finite torques within the effort limits, or raise a
``SensorlessAdmittanceError``; any other exception is a failure.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

import sensorless_admittance as sa

ROBOTS = {
    "planar": lambda: sa.RobotModel.from_urdf(sa.planar_2dof_urdf(), "ee", axes=("x", "z")),
    "one joint": lambda: sa.RobotModel.from_urdf(
        sa.planar_2dof_urdf(),
        "ee",
        axes=("x",),
        locked_joints=["joint2"],
        locked_configuration=[0.0, -1.27],
    ),  # fmt: skip
    "panda": lambda: sa.RobotModel.from_example_robot_data("panda"),
    "ur5": lambda: sa.RobotModel.from_example_robot_data("ur5"),
}


@pytest.fixture(scope="module")
def robots():
    return {name: make() for name, make in ROBOTS.items()}


finite = {"allow_nan": False, "allow_infinity": False}


@st.composite
def cases(draw):
    name = draw(st.sampled_from(sorted(ROBOTS)))
    axes_pool = ("x", "z") if name in ("planar", "one joint") else sa.AXIS_NAMES
    if name == "one joint":
        axes = ("x",)
    else:
        axes = tuple(a for a in axes_pool if draw(st.booleans())) or (axes_pool[0],)
    return {
        "robot": name,
        "axes": axes,
        "unit_q": draw(st.lists(st.floats(0.05, 0.95), min_size=7, max_size=7)),
        "observer": draw(st.sampled_from(sa.available_observers())),
        "omega": draw(st.floats(20.0, 300.0)),
        "k": draw(st.floats(1.0, 300.0)),
        "mass": draw(st.floats(0.1, 10.0)),
        "stiffness": draw(st.floats(0.0, 5000.0)),
        "damping": draw(st.floats(1.0, 500.0)),
        "dt": draw(st.sampled_from([5e-4, 1e-3, 2e-3])),
        "offset": draw(st.lists(st.floats(-0.2, 0.2, **finite), min_size=3, max_size=3)),
        "steps": draw(st.lists(st.floats(-0.02, 0.02, **finite), min_size=4, max_size=4)),
        "glitch": draw(st.sampled_from([0.0, 0.01, 1.0, 2 * np.pi, np.nan])),
        "glitch_at": draw(st.integers(0, 3)),
        "limits": draw(st.booleans()),
    }


@given(case=cases())
def test_every_step_gives_bounded_torques_or_a_library_error(robots, case):
    robot = robots[case["robot"]].with_axes(case["axes"])
    n = robot.nv
    lo = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -np.pi)
    hi = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, np.pi)
    q0 = lo + np.array(case["unit_q"][:n]) * (hi - lo)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sa.exceptions.SensorlessAdmittanceWarning)
            params = {"gain": case["omega"]} if case["observer"] == "momentum" else {
                "omega": case["omega"]}  # fmt: skip
            ctrl = sa.AdmittanceController(
                robot, sa.make_observer(case["observer"], robot, **params),
                mass=case["mass"], damping=case["damping"], stiffness=case["stiffness"],
                k1=case["k"], k2=case["k"], dt=case["dt"],
                torque_limits="urdf" if case["limits"] else None,
            )  # fmt: skip
            taus = [ctrl.reset(q0)]
            ctrl.set_reference(position=ctrl.target.position + np.array(case["offset"]))
            q = q0.copy()
            for i, dq in enumerate(case["steps"]):
                q = q + dq
                sample = q + (case["glitch"] if i == case["glitch_at"] else 0.0)
                taus.append(ctrl.step(sample))
    except sa.SensorlessAdmittanceError as exc:
        event(f"library error: {type(exc).__name__}")
        return  # a clear library error is an allowed outcome
    event("torques returned")
    effort = robot.effort_limits
    for tau in taus:
        assert np.all(np.isfinite(tau))
        if case["limits"]:
            limited = effort > 0
            assert np.all(np.abs(tau[limited]) <= effort[limited] * (1 + 1e-12))


@given(
    values=st.lists(
        st.floats(allow_nan=True, allow_infinity=True, width=64) | st.just(1.7e308),
        min_size=1,
        max_size=9,
    )
)
def test_the_quick_finite_check_agrees_with_numpy(values):
    from sensorless_admittance._validation import all_finite

    x = np.array(values)
    with np.errstate(over="ignore", invalid="ignore"):  # a sum beyond 1e308, ∞ − ∞
        assert all_finite(x) == bool(np.isfinite(x).all())
