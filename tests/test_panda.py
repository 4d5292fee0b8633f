"""The Panda in the loop: 7 joints, fingers locked, six axes at panda_hand_tcp."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios

PUSH = 10.0  # [N] along world x
T_STEP = 0.2  # [s]


@pytest.fixture(scope="module")
def run():
    sc = scenarios.panda_push("proposed", force=(PUSH, 0.0, 0.0), t_step=T_STEP)
    return sc, sc.run(1.5)  # the presets (damping ratio 2) settle in about 1 s


def test_model_is_the_arm(run):
    sc, _ = run
    assert sc.robot.nv == 7
    assert sc.robot.axes == ("x", "y", "z", "rx", "ry", "rz")
    assert "panda_finger_joint1" not in sc.robot.joint_names


def test_force_estimate_converges(run):
    _, log = run
    tail = log.t > log.t[-1] - 0.1
    np.testing.assert_allclose(log.wrench_est[tail, 0], PUSH, rtol=0.02)
    assert np.abs(log.wrench_est[tail, 1:]).max() < 0.02 * PUSH  # no phantom wrench


def test_displacement_is_force_over_stiffness(run):
    _, log = run
    tail = log.t > log.t[-1] - 0.1
    expected = PUSH / scenarios.PANDA_STIFFNESS[0]
    np.testing.assert_allclose(
        log.position[tail, 0] - log.reference_position[tail, 0], expected, rtol=0.02
    )
    assert np.abs(log.position[tail, 1:] - log.reference_position[tail, 1:]).max() < 0.02 * expected


# Largest transient tilt of the hand after a 10 N step. With the inner-loop gains at
# k = 300 it was 0.62 mrad (proposed); k = 150 and more limit-cycle against the default
# 1000 N·m/s torque-rate limit (measured: a 10 cm reference step and 1e-5 rad encoder noise
# both diverge), so the presets use k = 100, which tilts the hand more during the push:
# measured proposed 1.80-1.90, ESO 3.19, ESMO 2.21, momentum 0.3-0.7 mrad.
PROPOSED_TILT = 2.5e-3  # [rad]
BASELINE_TILT = 4e-3  # [rad]


def test_orientation_holds_and_limits_respected(run):
    sc, log = run
    assert log.orientation_error().max() < PROPOSED_TILT  # [rad], over the whole run
    lo, hi = sc.robot.lower_limits, sc.robot.upper_limits
    assert np.all(log.q >= lo) and np.all(log.q <= hi)


@pytest.mark.parametrize("observer", ["eso", "esmo", "momentum", "kalman"])
def test_every_observer_holds_the_panda(observer):
    sc = scenarios.panda_push(observer, force=(0.0, PUSH, 0.0), t_step=T_STEP)
    log = sc.run(1.5)
    tail = log.t > log.t[-1] - 0.1
    np.testing.assert_allclose(log.wrench_est[tail, 1], PUSH, rtol=0.02)
    expected = PUSH / scenarios.PANDA_STIFFNESS[1]
    np.testing.assert_allclose(
        log.position[tail, 1] - log.reference_position[tail, 1], expected, rtol=0.02
    )
    assert log.orientation_error().max() < BASELINE_TILT


def test_reference_step_of_10_cm_stays_within_effort_limits():
    # before shaping and limits: 32 kN·m (371 x the effort limits), 234 N phantom force
    robot = scenarios.panda_robot()
    ctrl = scenarios.panda_controller(robot)
    target = robot.compute(scenarios.PANDA_Q0, np.zeros(7)).position + [0.1, 0.0, 0.0]
    log = sa.simulation.Simulator(ctrl).run(
        0.8, scenarios.PANDA_Q0, reference=lambda t: {"position": target}
    )
    assert np.all(np.abs(log.tau) <= robot.effort_limits)
    assert np.abs(log.wrench_est[:, :3]).max() < 1.0  # phantom force [N]
    np.testing.assert_allclose(log.position[-1], target, atol=1e-4)  # [m]


@pytest.mark.parametrize(
    "offset", [[0.001, 0.0, 0.0], [0.0016, 0.04, 0.0], [-0.0016, 0.0433, -0.0148]]
)
def test_a_short_move_from_home_keeps_the_torque_within_its_rate_limit(offset):
    # before the reference's jerk limit its acceleration stepped by 2.5 m/s²: joint 2 asked
    # for 9 N·m in one period, the 1000 N·m/s rate limit clipped it joint by joint, the hand
    # turned off its path and the loop limit-cycled: rate-limited from the first periods,
    # FAULT at 0.39 s and 0.62 s and the run stopped as diverged at 0.45, 0.73 and 0.64 s
    robot = scenarios.panda_robot()
    ctrl = scenarios.panda_controller(robot)
    target = robot.compute(scenarios.PANDA_Q0, np.zeros(7)).position + offset
    log = sa.simulation.Simulator(ctrl).run(
        0.6, scenarios.PANDA_Q0, reference=lambda t: {"position": target}
    )
    assert not np.any(log.flagged(sa.Status.FAULT))
    assert not np.any(log.flagged(sa.Status.RATE_LIMITED)[1:])  # the first: from no torque
    assert np.abs(np.diff(log.tau, axis=0)).max() < 0.9  # [N·m] per period, of 1.0
    np.testing.assert_allclose(log.position[-1], target, atol=1e-5)  # [m]
    assert log.orientation_error().max() < 1e-3  # [rad]


def test_presets_hold_two_periods_of_actuation_delay():
    sc = scenarios.panda_push("proposed", force=(PUSH, 0.0, 0.0), t_step=T_STEP, delay=2)
    log = sc.run(1.0)
    assert np.all(np.abs(log.tau) <= sc.robot.effort_limits)
    np.testing.assert_allclose(log.wrench_est[-1, 0], PUSH, rtol=0.02)


def test_presets_hold_an_unknown_2_kg_payload():
    # the unknown payload is seen as a 19.6 N downward force: the hand yields F/K, stably
    robot = scenarios.panda_robot()
    heavy = scenarios.with_payload(robot, 2.0, offset=0.1)  # 10 cm past the TCP
    log = sa.simulation.Simulator(scenarios.panda_controller(robot), plant=heavy).run(
        1.5, scenarios.PANDA_Q0
    )
    assert np.all(np.abs(log.tau) <= robot.effort_limits)
    weight = 2.0 * 9.81  # [N]
    np.testing.assert_allclose(log.wrench_est[-1, 2], -weight, rtol=0.02)
    drop = log.position[0, 2] - log.position[-1, 2]
    np.testing.assert_allclose(drop, weight / scenarios.PANDA_STIFFNESS[2], rtol=0.02)  # [m]


def test_presets_press_a_stiff_wall_without_a_limit_cycle():
    # with critical damping the hand limit-cycled on walls of 1e5 N/m (30 N peak to peak)
    robot = scenarios.panda_robot()
    p0 = robot.compute(scenarios.PANDA_Q0, np.zeros(7)).position
    wall = sa.simulation.SpringDamperPlane(p0, [0, 0, 1.0], stiffness=1e5)  # touching the hand
    # the reference 5 mm into it at 20 mm/s (stepped there at the reference's limits it
    # peaks at 50 N, past the collision level, where it peaked at 30 N before the
    # contact-stability mechanism: damping raised in contact costs force, C_d v)
    press = lambda t: {"position": p0 - [0, 0, min(0.005, 0.02 * t)]}  # noqa: E731
    log = sa.simulation.Simulator(scenarios.panda_controller(robot), wall).run(
        1.5, scenarios.PANDA_Q0, reference=press
    )
    assert not log.flagged(sa.Status.COLLISION).any()
    tail = log.t > 1.0
    assert np.ptp(log.wrench[tail, 2]) < 0.01  # [N], no limit cycle
    # at rest K_d and the wall share the 5 mm: F = k_w K_d / (k_w + K_d) * 5 mm
    k_w, k_d = 1e5, scenarios.PANDA_STIFFNESS[2]
    np.testing.assert_allclose(log.wrench[-1, 2], k_w * k_d / (k_w + k_d) * 0.005, rtol=1e-3)
    np.testing.assert_allclose(log.wrench_est[-1, 2], log.wrench[-1, 2], rtol=0.01)


def test_a_reference_far_down_keeps_every_joint_inside_its_limits():
    # before: a reference 0.6 m down took a joint 0.055 rad past its limit (then diverged)
    robot = scenarios.panda_robot()
    target = robot.compute(scenarios.PANDA_Q0, np.zeros(7)).position - [0.0, 0.0, 0.6]
    log = sa.simulation.Simulator(scenarios.panda_controller(robot)).run(
        3.0, scenarios.PANDA_Q0, reference=lambda t: {"position": target}
    )
    inside = np.minimum(log.q - robot.lower_limits, robot.upper_limits - log.q).min()
    assert inside > 0.025  # [rad], at least half the 0.05 rad margin
    assert np.all(np.abs(log.tau) <= robot.effort_limits)
    np.testing.assert_allclose(log.position[-1], target, atol=1e-3)  # it is reachable [m]


def test_a_reference_turned_far_about_z_is_followed():
    # before: a reference turned 2.5 rad about z went unstable in the reference shaper and
    # the divergence monitor stopped the run at 1.15 s (tracking error)
    robot = scenarios.panda_robot()
    start = robot.compute(scenarios.PANDA_Q0, np.zeros(7))
    turned = pin.exp3(np.array([0.0, 0.0, 2.5])) @ start.rotation
    log = sa.simulation.Simulator(scenarios.panda_controller(robot)).run(
        3.0, scenarios.PANDA_Q0, reference=lambda t: {"rotation": turned}
    )
    final = log.rotation[-1].reshape(3, 3)
    assert np.linalg.norm(pin.log3(turned @ final.T)) < 1e-3  # [rad]
    assert np.all(np.abs(log.tau) <= robot.effort_limits)
    np.testing.assert_allclose(log.position[-1], start.position, atol=1e-3)  # [m]


@pytest.mark.parametrize("offset", [[0.5, 0.0, 0.0], [0.0, 0.6, 0.3]], ids=["out", "aside_up"])
def test_a_reference_out_of_reach_stops_the_hand_short_and_holds(offset):
    # before: towards the stretched arm the reference stopped and restarted with velocity
    # steps and the joint guard re-solved the task into the wrist; with the 1000 N·m/s
    # rate limit the arm then oscillated and the run was stopped (out: 1.9 s, aside_up: 1.6 s)
    robot = scenarios.panda_robot()
    target = robot.compute(scenarios.PANDA_Q0, np.zeros(7)).position + offset
    # (4 s: the guard now bounds the accelerations the rate limit could not take back in
    # time, and the arm settles later: aside_up at 1.1e-3 rad/s in (3.0, 3.25] s, 2.5e-5
    # in (3.5, 4.0]; the run was 3.5 s and its tail from 3.0 s before)
    log = sa.simulation.Simulator(scenarios.panda_controller(robot)).run(
        4.0, scenarios.PANDA_Q0, reference=lambda t: {"position": target}
    )
    assert log.flagged(sa.Status.REFERENCE_SATURATED)[-1]  # it is out of reach
    assert log.flagged(sa.Status.NEAR_SINGULAR).any()
    assert np.all(np.abs(log.tau) <= robot.effort_limits)
    assert np.all(np.abs(log.v) <= robot.velocity_limits)  # the guard holds 90 % of them
    inside = np.minimum(log.q - robot.lower_limits, robot.upper_limits - log.q).min()
    assert inside > 0.025  # [rad]
    tail = log.t > 3.5
    assert np.abs(log.v[tail]).max() < 1e-3  # it holds still, no limit cycle [rad/s]
    assert not log.flagged(sa.Status.RATE_LIMITED)[tail].any()
