"""Contact and collision detection on the force estimate; the admittance deadband."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios


def test_thresholds_default_to_frankas(panda, planar):
    det = sa.detection.CollisionDetector(panda, sa.CollisionThresholds())
    below = np.array(sa.detection.FRANKA_JOINT_THRESHOLDS) - 0.1
    assert det.check(below, np.full(6, 19.9)) == (False, False)
    assert det.check(np.r_[20.5, np.zeros(6)], np.zeros(6)) == (True, False)  # joint 1 contact
    assert det.check(np.zeros(7), np.r_[0, 0, 41.0, 0, 0, 0]) == (True, True)  # 41 N > 2 x 20
    assert det.check(np.zeros(7), np.r_[0, 0, 0, 0, 0, 30.0]) == (True, False)  # 30 > 25 N·m
    with pytest.raises(sa.exceptions.ParameterError):
        sa.detection.CollisionDetector(
            planar, sa.CollisionThresholds(joint_contact=(1.0, 2.0, 3.0))
        )
    with pytest.raises(sa.exceptions.ParameterError):
        sa.CollisionThresholds(collision_factor=1.0)


def test_default_levels_scale_with_the_arms_effort_limits(planar):
    # before: every arm had the Panda's 20 N / 25 N·m, and an arm of other than seven joints
    # no joint levels at all (a UR5 pressed by 100 N at its wrist: nothing per joint)
    ur5 = scenarios.ur5_robot()  # 150 x 3, 28 x 3 N·m: s = 534 / 384
    levels = sa.CollisionThresholds().for_robot(ur5)
    np.testing.assert_allclose(levels.joint_contact, np.array([150.0] * 3 + [28.0] * 3) * 20 / 87)
    assert levels.force_contact == pytest.approx(20.0 * 534 / 384)  # 27.8 N
    assert levels.torque_contact == pytest.approx(25.0 * 534 / 384)  # 34.8 N·m
    det = sa.detection.CollisionDetector(ur5, sa.CollisionThresholds())
    assert det.check(np.zeros(6), np.r_[0, 0, 27.0, 0, 0, 0]) == (False, False)
    assert det.check(np.zeros(6), np.r_[0, 0, 56.0, 0, 0, 0]) == (True, True)  # 2 x 27.8
    assert det.check(np.r_[0, 0, 0, 7.0, 0, 0], np.zeros(6)) == (True, False)  # 6.4 N·m wrist
    so100 = sa.RobotModel.from_example_robot_data("so100")  # 5 x 35 N·m in its file
    light = sa.CollisionThresholds().for_robot(so100)
    assert light.force_contact == 20.0 and light.torque_contact == 25.0  # not below Franka's
    np.testing.assert_allclose(light.joint_contact, 35.0 * 20 / 87)  # 8.0 N·m
    # a level given is kept; one left None is the arm's
    mixed = sa.CollisionThresholds(force_contact=5.0).for_robot(ur5)
    assert mixed.force_contact == 5.0 and mixed.torque_contact == pytest.approx(25 * 534 / 384)
    # no finite effort limits: the Franka's task levels, no joint levels
    model = pin.Model(planar.model)
    model.effortLimit = np.zeros(2)
    unrated = sa.RobotModel(model, planar.ee_frame, planar.axes)
    bare = sa.CollisionThresholds().for_robot(unrated)
    assert bare.force_contact == 20.0 and bare.joint_contact == (np.inf, np.inf)
    with pytest.raises(sa.exceptions.ParameterError):
        sa.CollisionThresholds(force_contact=0.0)


def _push(force, seconds=1.5, deadband=None):
    robot = scenarios.panda_robot()
    ctrl = scenarios.panda_controller(robot)
    if deadband is not None:
        ctrl = sa.AdmittanceController(
            robot, sa.NonlinearObserver(robot, scenarios.PANDA_OMEGA), dt=1e-3,
            mass=ctrl.admittance.mass, damping=ctrl.admittance.damping,
            stiffness=ctrl.admittance.stiffness, k1=100.0, k2=100.0, deadband=deadband,
        )  # fmt: skip
    env = sa.simulation.StepForce([0.0, 0.0, force], time=0.2)
    return ctrl, sa.simulation.Simulator(ctrl, env).run(seconds, scenarios.PANDA_Q0)


def test_a_contact_is_flagged_and_the_hand_yields():
    ctrl, log = _push(-30.0)  # past the 20 N contact level, below the 40 N collision level
    assert log.flagged(sa.Status.CONTACT).any() and not log.flagged(sa.Status.COLLISION).any()
    sag = log.position[-1, 2] - log.position[0, 2]
    assert sag == pytest.approx(-30.0 / scenarios.PANDA_STIFFNESS[2], rel=0.02)  # F/K [m]
    assert not ctrl.in_collision


def test_a_collision_stops_the_task_and_the_hand_stays_compliant():
    robot = scenarios.panda_robot()
    ctrl = scenarios.panda_controller(robot)
    # a push growing to 60 N over 1 s, held to 2.5 s: past 40 N the reflex stops the task
    ramp = sa.simulation.ScriptedPush([0.2, 1.2, 2.5], [np.zeros(6), [0, 0, -60.0, 0, 0, 0],
                                            [0, 0, -60.0, 0, 0, 0]])  # fmt: skip
    p0 = robot.compute(scenarios.PANDA_Q0, np.zeros(7)).position
    away = {"position": p0 + [0.1, 0.0, 0.0]}  # asked for during the reflex: ignored
    log = sa.simulation.Simulator(ctrl, ramp).run(
        4.0, scenarios.PANDA_Q0, reference=lambda t: away if t > 1.5 else {}
    )
    hit = np.flatnonzero(log.flagged(sa.Status.COLLISION))[0]
    assert log.flagged(sa.Status.COLLISION)[hit:].all() and ctrl.in_collision
    assert np.abs(log.wrench[hit, 2]) == pytest.approx(40.0, abs=3.0)  # [N]
    caught = log.position[hit]
    # the reference goes to where the hand was caught and stays
    np.testing.assert_allclose(log.reference_position[-1], caught, atol=1e-6)  # [m]
    # the hand yields F/K from there while the push lasts (measured: 60.0 mm), and comes
    # back when it ends
    pushed = (log.t > 2.0) & (log.t < 2.5)
    sag = log.position[pushed, 2] - caught[2]
    np.testing.assert_allclose(sag, -60.0 / scenarios.PANDA_STIFFNESS[2], rtol=0.02)  # [m]
    assert np.abs(log.position[-1] - caught).max() < 1e-3  # [m]
    ctrl.resume()
    assert not ctrl.in_collision


def test_an_impact_past_the_collision_level_yields_and_holds_still():
    # a 60 N step: the reflex acts within 10 ms; the hand yields F/K from where it was
    # caught and holds still (before the reflex stayed compliant it held the hand at the
    # catch, 1 cm ahead of it the Panda diverged, 1 mm ahead it limit-cycled)
    ctrl, log = _push(-60.0, seconds=2.5)
    hit = np.flatnonzero(log.flagged(sa.Status.COLLISION))[0]
    assert log.t[hit] < 0.2 + 0.01 and ctrl.in_collision
    sag = log.position[-1, 2] - log.position[hit, 2]
    assert sag == pytest.approx(-60.0 / scenarios.PANDA_STIFFNESS[2], rel=0.02)  # [m]
    tail = log.t > 2.0
    assert np.abs(log.v[tail]).max() < 1e-3  # it holds still [rad/s]
    assert not log.flagged(sa.Status.RATE_LIMITED)[tail].any()


def test_the_reflex_lets_go_of_what_pins_the_hand():
    # the reference driven 60 mm into a stiff wall at 50 mm/s: past 40 N the reflex stops
    # the task where the hand is; the reference goes back there and the hand, compliant,
    # no longer presses (before: it held the 40 N that caught it; on MuJoCo a UR5 held
    # still against a wall wound up to 420 N, test_mujoco.py)
    robot = scenarios.panda_robot()
    ctrl = scenarios.panda_controller(robot)
    p0 = robot.compute(scenarios.PANDA_Q0, np.zeros(7)).position
    wall = sa.simulation.SpringDamperPlane(p0 + [0.0, 0.0, -0.01], [0.0, 0.0, 1.0], 1e5, 100.0)
    down = lambda t: {"position": p0 - [0.0, 0.0, min(0.07, 0.05 * t)]}  # noqa: E731
    log = sa.simulation.Simulator(ctrl, wall).run(3.0, scenarios.PANDA_Q0, reference=down)
    hit = np.flatnonzero(log.flagged(sa.Status.COLLISION))[0]
    assert ctrl.in_collision and log.flagged(sa.Status.COLLISION)[hit:].all()
    force = log.wrench[:, 2]
    assert force[hit:].max() < 45.0  # [N]
    assert np.abs(force[log.t > 2.5]).max() < 1.0  # it lets go [N]


def test_a_deadband_keeps_a_small_force_from_moving_the_arm():
    _, log = _push(-1.5, seconds=1.0, deadband=2.0)
    assert np.abs(log.position[-1] - log.position[0]).max() < 1e-5  # [m] 1.5 N < 2 N band
    _, log = _push(-10.0, seconds=1.5, deadband=2.0)
    sag = log.position[-1, 2] - log.position[0, 2]
    assert sag == pytest.approx(-(10.0 - 2.0) / scenarios.PANDA_STIFFNESS[2], rel=0.02)
    with pytest.raises(sa.exceptions.ParameterError):
        _push(-1.0, deadband=-1.0)
