"""Environments: the wrench they apply."""

from __future__ import annotations

import numpy as np
import pytest

import sensorless_admittance as sa

R = np.eye(3)
STILL = np.zeros(6)


def test_step_force_switches_on_and_off():
    env = sa.simulation.StepForce([1.0, 2.0, 3.0], time=0.5, duration=1.0)
    assert np.all(env.wrench(0.49, np.zeros(3), R, STILL) == 0)
    np.testing.assert_array_equal(env.wrench(0.5, np.zeros(3), R, STILL), [1, 2, 3, 0, 0, 0])
    assert np.all(env.wrench(1.5, np.zeros(3), R, STILL) == 0)


def test_plane_is_unilateral_spring_damper():
    wall = sa.simulation.SpringDamperPlane(
        point=[0.5, 0, 0], normal=[-2.0, 0, 0], stiffness=1e4, damping=50.0
    )
    np.testing.assert_allclose(wall.normal, [-1, 0, 0])
    assert np.all(wall.wrench(0, np.array([0.49, 0, 0]), R, STILL) == 0)  # free space
    w = wall.wrench(0, np.array([0.502, 0, 0]), R, STILL)  # 2 mm inside
    np.testing.assert_allclose(w, [-20.0, 0, 0, 0, 0, 0])
    moving_in = np.array([0.1, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(wall.wrench(0, np.array([0.502, 0, 0]), R, moving_in)[0], -25.0)
    leaving_fast = np.array([-1.0, 0, 0, 0, 0, 0])  # damping would pull: it never does
    assert np.all(wall.wrench(0, np.array([0.502, 0, 0]), R, leaving_fast) == 0)


def test_scripted_push_interpolates_and_environments_add():
    push = sa.simulation.ScriptedPush.trapezoid(
        [0, 5.0, 0], start=1.0, rise=0.5, hold=1.0, fall=0.5
    )
    np.testing.assert_allclose(push.wrench(1.25, np.zeros(3), R, STILL)[:3], [0, 2.5, 0])
    np.testing.assert_allclose(push.wrench(2.0, np.zeros(3), R, STILL)[:3], [0, 5.0, 0])
    assert np.all(push.wrench(3.5, np.zeros(3), R, STILL) == 0)
    both = push + sa.simulation.StepForce([1.0, 0, 0])
    np.testing.assert_allclose(both.wrench(2.0, np.zeros(3), R, STILL)[:3], [1.0, 5.0, 0])
    assert len((both + sa.simulation.NoContact()).parts) == 3


def test_bad_environment_parameters():
    with pytest.raises(sa.exceptions.ParameterError):
        sa.simulation.SpringDamperPlane([0, 0, 0], [0, 0, 0], 1e4)
    with pytest.raises(sa.exceptions.ParameterError):
        sa.simulation.SpringDamperPlane([0, 0, 0], [0, 0, 1], -1.0)
    with pytest.raises(sa.exceptions.ParameterError):
        sa.simulation.ScriptedPush([0.0, 0.0], [[0, 0, 0], [1, 0, 0]])
    with pytest.raises(sa.exceptions.ShapeError):
        sa.simulation.StepForce([1.0, 2.0])
