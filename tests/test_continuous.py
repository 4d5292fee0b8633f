"""Continuous joints (Pinocchio's nq ≠ nv): one angle per joint, any number of turns.

Checked against what the library does not compute: Pinocchio's own continuous
joints (the Kinova of example-robot-data), and a one-joint pendulum's closed
form.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import sensorless_admittance as sa

MASS, ARM, I_YY, G0 = 1.5, 0.4, 0.02, 9.81  # the pendulum [kg, m, kg·m², m/s²]

PENDULUM_URDF = """<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <link name="rod">
    <inertial>
      <origin xyz="{arm} 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="0.001" iyy="{inertia}" izz="{inertia}" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="tip"/>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="rod"/><axis xyz="{axis}"/>
    <limit effort="50" velocity="20"/>
  </joint>
  <joint name="tool" type="fixed">
    <parent link="rod"/><child link="tip"/><origin xyz="{tip} 0 0"/>
  </joint>
</robot>
"""


def pendulum_urdf(folder, axis):
    path = folder / f"pendulum_{axis.replace(' ', '')}.urdf"
    text = PENDULUM_URDF.format(arm=ARM, mass=MASS, inertia=I_YY, axis=axis, tip=2 * ARM)
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory):
    """Turning about y: gravity acts."""
    path = pendulum_urdf(tmp_path_factory.mktemp("urdf"), "0 1 0")
    return sa.RobotModel.from_urdf(path, "tip", axes="ry")


@pytest.fixture(scope="module")
def turntable(tmp_path_factory):
    """The same link turning about the vertical: no gravity torque."""
    path = pendulum_urdf(tmp_path_factory.mktemp("urdf"), "0 0 1")
    return sa.RobotModel.from_urdf(path, "tip", axes="rz")


@pytest.fixture(scope="module")
def kinova():
    return sa.RobotModel.from_example_robot_data("kinova")


def configuration(robot, q):
    """The Pinocchio configuration of the model as loaded: (cos, sin) of continuous joints."""
    full = pin.buildModelFromUrdf(robot.source["urdf"])
    c = np.zeros(full.nq)
    j = 0
    for i in range(1, full.njoints):
        row = full.joints[i].idx_q
        if full.joints[i].nq == 2:
            c[row], c[row + 1] = math.cos(q[j]), math.sin(q[j])
        else:
            c[row] = q[j]
        j += 1
    return full, c


def test_kinova_continuous_joints_are_angles_with_pinocchios_own_dynamics(kinova):
    assert kinova.continuous_joints == ("j2s6s200_joint_1", "j2s6s200_joint_4", "j2s6s200_joint_6")
    assert kinova.nq == kinova.nv == 6 and kinova.configuration_size == 9
    np.testing.assert_array_equal(kinova.continuous, [1, 0, 0, 1, 0, 1])
    assert np.all(np.isinf(kinova.lower_limits[kinova.continuous]))
    assert np.all(np.isinf(kinova.upper_limits[kinova.continuous]))
    assert np.all(np.isfinite(kinova.lower_limits[~kinova.continuous]))
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-9.0, 9.0, 6)  # continuous joints over several turns
        v = rng.normal(size=6)
        full, c = configuration(kinova, q)
        data = full.createData()
        st = kinova.compute(q, v)
        M = pin.crba(full, data, c)
        np.testing.assert_allclose(st.M, np.triu(M) + np.triu(M, 1).T, rtol=0, atol=1e-12)
        np.testing.assert_allclose(st.nle, pin.rnea(full, data, c, v, np.zeros(6)), atol=1e-12)
        pin.framesForwardKinematics(full, data, c)
        pose = data.oMf[full.getFrameId(kinova.ee_frame)]
        np.testing.assert_allclose(st.position, pose.translation, atol=1e-12)
        np.testing.assert_allclose(st.rotation, pose.rotation, atol=1e-12)
        wrapped = np.where(kinova.continuous, np.angle(np.exp(1j * q)), q)
        np.testing.assert_allclose(kinova.coordinates(c), wrapped, atol=1e-12)


def test_coordinates_need_a_configuration_of_the_loaded_model(kinova):
    with pytest.raises(sa.exceptions.ShapeError, match=r"\(9,\)"):
        kinova.coordinates(np.zeros(6))


def test_joints_of_several_coordinates_are_refused_naming_them():
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(joint, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", joint, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(sa.exceptions.UnsupportedJointError, match="ball") as info:
        sa.RobotModel(model, "tip")
    assert info.value.joints == ["ball"]


def test_pendulum_dynamics_are_its_closed_form_over_turns(pendulum):
    assert pendulum.continuous_joints == ("spin",)
    for theta in np.linspace(-4 * math.pi, 4 * math.pi, 23):
        st = pendulum.compute([theta], [0.0])
        # com at R_y(θ) (l, 0, 0) = (l cos θ, 0, −l sin θ): V = −m g l sin θ
        assert st.M[0, 0] == pytest.approx(I_YY + MASS * ARM**2, rel=1e-12)
        assert st.nle[0] == pytest.approx(-MASS * G0 * ARM * math.cos(theta), abs=1e-12)
        np.testing.assert_allclose(
            st.position, [2 * ARM * math.cos(theta), 0.0, -2 * ARM * math.sin(theta)], atol=1e-12
        )


TORQUE, DAMPING = 0.5, 0.1  # [N·m], [N·m·s/rad]: the hand turns at 5 rad/s


@pytest.mark.parametrize("compiled", [False, True])
def test_turntable_turns_at_the_admittance_rate_and_a_wrapping_encoder_changes_nothing(
    turntable, compiled
):
    pendulum = turntable
    ctrl = sa.AdmittanceController(
        pendulum, sa.NonlinearObserver(pendulum, 100.0), dt=1e-3, mass=0.01, damping=DAMPING,
        stiffness=0.0, k1=20.0, k2=20.0, compiled=compiled,
    )  # fmt: skip
    push = sa.simulation.StepForce([0, 0, 0, 0, 0, -TORQUE], 0.1)  # about −z
    log = sa.simulation.Simulator(ctrl, push).run(3.0, [3.0])
    assert ctrl.compiled == compiled
    late = log.t > 1.5
    # free space, no stiffness: the hand turns at F / C, the estimate is the push
    rate = np.gradient(log.q[late, 0], log.t[late])
    np.testing.assert_allclose(rate, -TORQUE / DAMPING, rtol=0.01)
    np.testing.assert_allclose(log.wrench_est[late, 0], log.wrench[late, 5], rtol=0.01)
    assert log.q[-1, 0] < 3.0 - 2.0 * 2.0 * math.pi  # more than two turns
    assert "fault" not in log.status_counts()
    # the same positions read by an encoder that wraps at ±π: the same torques
    replay = sa.AdmittanceController(
        pendulum, sa.NonlinearObserver(pendulum, 100.0), dt=1e-3, mass=0.01, damping=DAMPING,
        stiffness=0.0, k1=20.0, k2=20.0, compiled=compiled,
    )  # fmt: skip
    replay.reset(log.q_measured[0])
    taus = np.array([replay.step(np.angle(np.exp(1j * q))) for q in log.q_measured[1:]])
    np.testing.assert_allclose(taus, log.tau[1:], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("compiled", [False, True])
def test_kinova_push_is_estimated_whatever_turn_its_continuous_joints_are_on(kinova, compiled):
    q0 = np.array([0.3, 2.9, 1.3, -2.07, 1.4, 0.0])
    turns = np.where(kinova.continuous, 2.0 * math.pi * np.array([1, 0, 0, -1, 0, 2]), 0.0)
    logs = []
    for start in (q0, q0 + turns):
        ctrl = sa.AdmittanceController(
            kinova, sa.NonlinearObserver(kinova, 100.0), dt=1e-3, mass=2.0, damping=60.0,
            stiffness=300.0, k1=20.0, k2=20.0, compiled=compiled,
        )  # fmt: skip
        push = sa.simulation.StepForce([0, 0, -2.0, 0, 0, 0], 0.1)
        logs.append(sa.simulation.Simulator(ctrl, push).run(1.2, start))
    a, b = logs
    np.testing.assert_allclose(a.wrench_est[-1, :3], [0.0, 0.0, -2.0], atol=0.04)
    # the hand yields F / K = 6.7 mm (the admittance settles with a 0.16 s time constant)
    assert a.position[0, 2] - a.position[-1, 2] == pytest.approx(2.0 / 300.0, rel=0.05)
    np.testing.assert_allclose(b.tau, a.tau, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(b.q - a.q, np.broadcast_to(turns, a.q.shape), atol=1e-9)


def test_a_continuous_joint_on_any_axis_is_the_revolute_joint_it_turns_like(planar, tmp_path):
    urdf = Path(planar.source["urdf"]).read_text()  # joint2 turns about −y (unaligned)
    urdf = urdf.replace('name="joint2" type="revolute"', 'name="joint2" type="continuous"')
    (tmp_path / "cont.urdf").write_text(urdf)
    robot = sa.RobotModel.from_urdf(tmp_path / "cont.urdf", "ee", axes="x,z")
    assert robot.continuous_joints == ("joint2",)
    for q in ([0.3, 1.1], [-2.0, 4.0], [0.7, -8.5]):
        a, b = robot.compute(q, [0.4, -1.3]), planar.compute(q, [0.4, -1.3])
        for name in ("M", "nle", "J", "position", "rotation"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-12)
