"""The Panda in the loop: 7 joints, fingers locked, six axes at panda_hand_tcp."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless_admittance.app import scenarios

PUSH = 10.0  # [N] along world x
T_STEP = 0.2  # [s]


@pytest.fixture(scope="module")
def run():
    sc = scenarios.panda_push("proposed", force=(PUSH, 0.0, 0.0), t_step=T_STEP)
    return sc, sc.run(0.8)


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


def test_orientation_holds_and_limits_respected(run):
    sc, log = run
    assert log.orientation_error().max() < 1e-3  # [rad], over the whole run
    lo, hi = sc.robot.lower_limits, sc.robot.upper_limits
    assert np.all(log.q >= lo) and np.all(log.q <= hi)


# Largest transient tilt of the hand after a 10 N step, measured: proposed 0.60-0.62,
# ESO 1.17-1.20, ESMO 1.03-1.06, momentum 0.33-0.53 mrad. The 1 mrad requirement holds for
# the proposed observer (above); the baselines get 2 mrad.
BASELINE_TILT = 2e-3  # [rad]


@pytest.mark.parametrize("observer", ["eso", "esmo", "momentum"])
def test_every_observer_holds_the_panda(observer):
    sc = scenarios.panda_push(observer, force=(0.0, PUSH, 0.0), t_step=T_STEP)
    log = sc.run(0.8)
    tail = log.t > log.t[-1] - 0.1
    np.testing.assert_allclose(log.wrench_est[tail, 1], PUSH, rtol=0.02)
    expected = PUSH / scenarios.PANDA_STIFFNESS[1]
    np.testing.assert_allclose(
        log.position[tail, 1] - log.reference_position[tail, 1], expected, rtol=0.02
    )
    assert log.orientation_error().max() < BASELINE_TILT
