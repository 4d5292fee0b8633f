"""The step's two speeds: the same kernels as Python and compiled, and what the step refuses.

The golden logs (test_golden.py) hold the numbers; here: the choice of the
speed, the SO(3) maps against Pinocchio's, the compile fallbacks, a refused
sample that changes nothing, and a log that copies nothing.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import sensorless_admittance as sa
from sensorless_admittance import _jit, _linalg
from sensorless_admittance._jit import is_layout, kernel
from sensorless_admittance.app import scenarios
from sensorless_admittance.observers.linear import linear_views


def test_log3_and_exp3_are_pinocchios():
    rng = np.random.default_rng(3)
    angles = [0.0, 1e-9, 1e-5, 1e-4, 2e-4, 0.1, 1.0, 2.5, np.pi - 0.02, np.pi - 1e-3,
              np.pi - 1e-6, np.pi]  # fmt: skip
    R, w = np.zeros((3, 3)), np.zeros(3)
    for angle in angles:
        for _ in range(20):
            axis = rng.normal(size=3)
            vec = angle * axis / np.linalg.norm(axis)
            _linalg.exp3(vec, R)
            assert np.abs(R - pin.exp3(vec)).max() < 1e-15
            _linalg.log3(R, w)
            # θ/sin θ scales the rounding of R's antisymmetric part; near π both use the
            # diagonal, whose precision is only √eps (as Pinocchio's source says)
            if angle > np.pi - 1e-5:  # ±w are the same turn there: compare the rotations
                assert np.abs(pin.exp3(w) - R).max() < 1e-7
                continue
            cond = angle / np.sin(angle) if angle > 0 else 1.0
            tol = 1e-13 * cond if angle < np.pi - 1e-2 else 1e-8
            assert np.abs(w - pin.log3(R)).max() < tol


def test_compiled_is_chosen_by_default_and_by_the_environment(monkeypatch):
    robot = scenarios.panda_robot(sa.AXIS_NAMES)
    monkeypatch.delenv("SENSORLESS_ADMITTANCE_STEP", raising=False)
    assert scenarios.default_controller(robot).compiled
    monkeypatch.setenv("SENSORLESS_ADMITTANCE_STEP", "python")
    assert not scenarios.default_controller(robot).compiled
    monkeypatch.setenv("SENSORLESS_ADMITTANCE_STEP", "fast")
    with pytest.raises(sa.exceptions.ParameterError, match="SENSORLESS_ADMITTANCE_STEP"):
        scenarios.default_controller(robot)
    # asked for where it cannot be: said so, as compiled=True does (review: it was not)
    monkeypatch.setenv("SENSORLESS_ADMITTANCE_STEP", "compiled")
    monkeypatch.setattr("sensorless_admittance.controller.numba_available", lambda: False)
    with pytest.raises(sa.exceptions.ParameterError, match="STEP.*numba is not installed"):
        scenarios.default_controller(robot)


@pytest.mark.parametrize("observer", sa.available_observers())
def test_both_speeds_step_alike(observer):
    # one controller each, the same samples: the same torques to rounding, every status
    robot = scenarios.panda_robot(sa.AXIS_NAMES)
    plain, fast = (scenarios.default_controller(robot, observer, compiled=c)
                   for c in (False, True))  # fmt: skip
    q0 = np.array(scenarios.PANDA_Q0, float)
    rng = np.random.default_rng(0)
    for ctrl in (plain, fast):
        ctrl.reset(q0)
    q = q0.copy()
    for _ in range(50):
        q = q + rng.normal(scale=2e-4, size=7)
        a, b = plain.step(q), fast.step(q)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, np.abs(a).max()))
        assert plain.status == fast.status


@kernel
def _views_not_marked_layout(B, ints, ob, oi, n, order):
    return linear_views(B, ints, ob, oi, n, order)


def test_an_observer_whose_views_are_no_layout_is_refused_before_numba_fails():
    """A layout kernel returns views, which numba compiles only with its runtime: an
    observer whose views are a plain ``@kernel`` failed deep in numba's type inference
    (the architecture page's own sketch did). Refused by name, at once; every shipped
    observer's views are layouts."""
    for cls in sa.observers.OBSERVERS.values():
        assert is_layout(cls.views), cls

    class Unmarked(sa.NonlinearObserver):
        views = staticmethod(_views_not_marked_layout)

    robot = scenarios.panda_robot(sa.AXIS_NAMES)
    with pytest.raises(sa.exceptions.ParameterError, match="@layout"):
        scenarios.default_controller(robot, Unmarked(robot, 250.0), compiled=True)
    # the plain step has no such need
    scenarios.default_controller(robot, Unmarked(robot, 250.0), compiled=False)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_a_friction_no_step_evaluates_is_refused_not_left_out(compiled):
    """Both steps evaluate the model's friction through its compiled form: the numpy step
    silently left one without it out (a StribeckFriction model read a circle's friction
    as 3.2 N, as the URDF did; a ViscousCoulomb one 0.05 N). Now the controller and the
    observers refuse it; a plant still carries it."""

    class Odd(sa.friction.Friction):  # a friction model of no compiled form
        nv = 2

        def torque(self, v):
            return 0.1 * v**3

        def derivative(self, v):
            return 0.3 * v**2

        def to_dict(self):
            return {"model": "odd"}

    plain_model = scenarios.planar_robot()
    robot = plain_model.with_friction(Odd())
    with pytest.raises(sa.exceptions.ParameterError, match="robot.friction must be .*Odd"):
        scenarios.default_controller(robot, compiled=compiled)
    for kind in (sa.observers.NonlinearObserver, sa.observers.MomentumObserver):
        with pytest.raises(sa.exceptions.ParameterError, match="robot.friction"):
            kind(robot, 100.0)
    plant = sa.simulation.Plant(robot)  # a plant carries it, in Python
    assert plant.robot.friction is robot.friction
    # and its dynamics have it (review: compute's nle, which run_excitation's feed-forward
    # uses, left it out)
    q, v = np.array([0.3, -0.5]), np.array([0.8, -0.6])
    np.testing.assert_allclose(robot.compute(q, v).nle, robot.dynamics().nonlinear_effects(q, v))
    assert np.abs(robot.compute(q, v).nle - plain_model.compute(q, v).nle).max() > 0.01
    # an observer refuses it on rebase too, changing nothing (review: it took the model first)
    observer = sa.observers.NonlinearObserver(plain_model, 100.0)
    observer.reset(q)
    with pytest.raises(sa.exceptions.ParameterError, match="robot.friction"):
        observer.rebase(robot, np.zeros(2))
    assert observer.robot is plain_model


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_a_sample_of_the_wrong_shape_is_refused_and_changes_nothing(compiled):
    robot = scenarios.panda_robot(sa.AXIS_NAMES)
    a, b = (scenarios.default_controller(robot, compiled=compiled) for _ in range(2))
    q0 = np.array(scenarios.PANDA_Q0, float)
    for ctrl in (a, b):
        ctrl.reset(q0)
        ctrl.step(q0 + 1e-4)
    for wrong in (q0[:3], "q", [[1.0] * 7]):
        with pytest.raises(sa.exceptions.ShapeError):
            a.step(wrong)
    tau = a.step(list(q0))  # any sequence of numbers is a sample
    assert np.array_equal(tau, b.step(q0))  # as if the refused samples had not come
    assert not tau.flags.writeable and np.array_equal(a.tau, tau)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_a_non_finite_sample_is_predicted_through_like_any_rejected_one(compiled):
    """NaN from one encoder: a torque all the same, the same as for a jump on that joint."""
    robot = scenarios.panda_robot(sa.AXIS_NAMES)
    a, b = (scenarios.default_controller(robot, compiled=compiled) for _ in range(2))
    q0 = np.array(scenarios.PANDA_Q0, float)
    for ctrl in (a, b):
        ctrl.reset(q0)
        ctrl.step(q0)  # at rest (a first step that moved would be a takeover)
    nan, jump = q0.copy(), q0.copy()
    nan[3], jump[3] = np.nan, q0[3] + 0.5
    tau = a.step(nan)
    assert a.status & sa.Status.SAMPLE_REJECTED and np.all(np.isfinite(tau))
    assert np.array_equal(tau, b.step(jump))


def test_entry_points_compile_where_nothing_can_be_written(monkeypatch, tmp_path):
    # no writable cache folder: the entry module is compiled in memory, uncached
    monkeypatch.setattr(_jit, "_cache_folder", lambda: None)
    source = '@njit("float64(float64)")\ndef twice(x):\n    return 2.0 * x\n'
    module = _jit.compile_entry(source, "probe")
    assert module.twice(3.0) == 6.0
    assert "<" in module.twice.py_func.__code__.co_filename  # not from a file


def test_a_changed_kernel_is_a_new_entry_module():
    # the entry's file is named after every kernel module's text: no stale cache
    source = '@njit("float64(float64)")\ndef thrice(x):\n    return 3.0 * x\n'
    first = _jit.compile_entry(source, "probe")
    assert _jit.compile_entry(source, "probe") is first
    assert _jit.compile_entry(source + "\n", "probe") is not first


def test_a_log_reads_a_step_without_copying_the_state():
    ctrl = scenarios.default_controller(scenarios.panda_robot(sa.AXIS_NAMES), compiled=True)
    q0 = np.array(scenarios.PANDA_Q0, float)
    ctrl.reset(q0)
    tau = ctrl.step(q0 + 1e-4)
    rec = ctrl.step_record()
    assert not rec.velocity.flags.writeable and np.array_equal(rec.tau, tau)
    assert np.shares_memory(rec.velocity, ctrl.step_record().velocity)  # views, not copies
    est, cmd = ctrl.estimate, ctrl.commanded
    assert np.array_equal(rec.velocity, est.velocity) and np.array_equal(rec.wrench, est.wrench)
    assert np.array_equal(rec.commanded_rotation, cmd.rotation)
    assert rec.status == ctrl.status and rec.damping_scale == ctrl.admittance.damping_scale
