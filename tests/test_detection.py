"""Contact and collision detection on the force estimate; the admittance deadband."""

from __future__ import annotations

import numpy as np
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios


def test_thresholds_default_to_frankas(panda, planar):
    det = sa.CollisionDetector(panda, sa.CollisionThresholds())
    below = np.array(sa.FRANKA_JOINT_THRESHOLDS) - 0.1
    assert det.check(below, np.full(6, 19.9)) == (False, False)
    assert det.check(np.r_[20.5, np.zeros(6)], np.zeros(6)) == (True, False)  # joint 1 contact
    assert det.check(np.zeros(7), np.r_[0, 0, 41.0, 0, 0, 0]) == (True, True)  # 41 N > 2 x 20
    assert det.check(np.zeros(7), np.r_[0, 0, 0, 0, 0, 30.0]) == (True, False)  # 30 > 25 N·m
    two = sa.CollisionDetector(planar, sa.CollisionThresholds())
    assert two.check(np.array([1e3, 1e3]), np.zeros(2)) == (False, False)  # no joint levels
    with pytest.raises(sa.ParameterError):
        sa.CollisionDetector(planar, sa.CollisionThresholds(joint_contact=(1.0, 2.0, 3.0)))
    with pytest.raises(sa.ParameterError):
        sa.CollisionThresholds(collision_factor=1.0)


def _push(force, seconds=1.5, deadband=None):
    robot = scenarios.panda_robot()
    ctrl = scenarios.panda_controller(robot)
    if deadband is not None:
        ctrl = sa.AdmittanceController(
            robot, sa.NonlinearObserver(robot, scenarios.PANDA_OMEGA), dt=1e-3,
            mass=ctrl.admittance.mass, damping=ctrl.admittance.damping,
            stiffness=ctrl.admittance.stiffness, k1=100.0, k2=100.0, deadband=deadband,
        )  # fmt: skip
    env = sa.StepForce([0.0, 0.0, force], time=0.2)
    return ctrl, sa.Simulator(ctrl, env).run(seconds, scenarios.PANDA_Q0)


def test_a_contact_is_flagged_and_the_hand_yields():
    ctrl, log = _push(-30.0)  # past the 20 N contact level, below the 40 N collision level
    assert log.flagged(sa.Status.CONTACT).any() and not log.flagged(sa.Status.COLLISION).any()
    sag = log.position[-1, 2] - log.position[0, 2]
    assert sag == pytest.approx(-30.0 / scenarios.PANDA_STIFFNESS[2], rel=0.02)  # F/K [m]
    assert not ctrl.in_collision


def test_a_collision_stops_the_admittance_until_resume():
    robot = scenarios.panda_robot()
    ctrl = scenarios.panda_controller(robot)
    # a push growing to 60 N over 1 s: past 40 N the reflex holds the arm where it is
    ramp = sa.ScriptedPush([0.2, 1.2, 2.5], [np.zeros(6), [0, 0, -60.0, 0, 0, 0],
                                            [0, 0, -60.0, 0, 0, 0]])  # fmt: skip
    sim = sa.Simulator(ctrl, ramp)
    log = sim.run(2.0, scenarios.PANDA_Q0)
    hit = np.flatnonzero(log.flagged(sa.Status.COLLISION))[0]
    assert log.flagged(sa.Status.COLLISION)[hit:].all() and ctrl.in_collision
    assert np.abs(log.wrench[hit, 2]) == pytest.approx(40.0, abs=3.0)  # [N]
    held = log.position[hit:, 2]
    # measured: it stops 0.6 mm past where the reflex caught it, 32 mm down, and stays;
    # the admittance would have yielded 60 mm
    assert np.ptp(held) < 2e-3  # [m]
    assert log.position[-1, 2] - log.position[0, 2] > -0.04  # [m]
    ctrl.resume()
    assert not ctrl.in_collision


def test_an_impact_past_the_collision_level_is_held():
    # a 60 N step: the reflex acts within 10 ms, while the impact still moves the hand; the
    # reference follows it within 3 % of the lead until it stops (held 1 cm ahead of the
    # hand the Panda diverged; held 1 mm ahead it stayed in a rate-limited limit cycle)
    ctrl, log = _push(-60.0, seconds=2.5)
    assert log.flagged(sa.Status.COLLISION).any() and ctrl.in_collision
    assert np.abs(log.position[:, 2] - log.position[0, 2]).max() < 0.015  # [m]
    tail = log.t > 2.0
    assert np.abs(log.v[tail]).max() < 1e-3  # it holds still [rad/s]
    assert not log.flagged(sa.Status.RATE_LIMITED)[tail].any()


def test_a_deadband_keeps_a_small_force_from_moving_the_arm():
    _, log = _push(-1.5, seconds=1.0, deadband=2.0)
    assert np.abs(log.position[-1] - log.position[0]).max() < 1e-5  # [m] 1.5 N < 2 N band
    _, log = _push(-10.0, seconds=1.5, deadband=2.0)
    sag = log.position[-1, 2] - log.position[0, 2]
    assert sag == pytest.approx(-(10.0 - 2.0) / scenarios.PANDA_STIFFNESS[2], rel=0.02)
    with pytest.raises(sa.ParameterError):
        _push(-1.0, deadband=-1.0)
