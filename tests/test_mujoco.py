"""MuJoCo as the plant: the same robot, integrated by a physics engine the library did not write."""

from __future__ import annotations

import numpy as np
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios
from sensorless_admittance.simulation.mujoco_plant import MujocoPlant, mjcf_from_robot

pytest.importorskip("mujoco")  # the test extra installs it; a bare install may not


@pytest.mark.parametrize("name", ["panda", "planar", "ur5"])
def test_mass_matrices_and_bias_forces_agree_over_random_states(name):
    robot = {
        "panda": scenarios.panda_robot,
        "planar": scenarios.planar_robot,
        "ur5": lambda: sa.RobotModel.from_example_robot_data("ur5"),
    }[name]()
    plant = MujocoPlant(robot)
    rng = np.random.default_rng(0)
    lo, hi = np.maximum(robot.lower_limits, -np.pi), np.minimum(robot.upper_limits, np.pi)
    for _ in range(50):
        q, v = rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, robot.nv)
        np.testing.assert_allclose(plant.mass_matrix(q), robot.mass_matrix(q), atol=1e-10)
        nle = robot.dynamics().nonlinear_effects(q, v)
        np.testing.assert_allclose(plant.bias_forces(q, v), nle, atol=1e-10)


def test_the_closed_loop_on_mujoco_yields_force_over_stiffness():
    robot = scenarios.panda_robot()
    push = sa.StepForce([0.0, 0.0, -10.0], time=0.2)
    logs = {}
    for engine in ("pinocchio", "mujoco"):
        ctrl = scenarios.panda_controller(robot)
        logs[engine] = sa.Simulator(ctrl, push, engine=engine).run(2.0, scenarios.PANDA_Q0)
    log = logs["mujoco"]
    assert log.wrench_est[-1, 2] == pytest.approx(-10.0, rel=0.03)  # [N]
    sag = log.position[-1, 2] - log.position[0, 2]
    assert sag == pytest.approx(-10.0 / scenarios.PANDA_STIFFNESS[2], rel=0.05)  # F/K [m]
    # both integrators of one model agree closely; MuJoCo holds the push over each of its
    # 0.1 ms steps where the library's RK4 samples it at every stage (measured: 2.4e-6 rad
    # at most, just after the step in the push)
    np.testing.assert_allclose(log.q, logs["pinocchio"].q, atol=1e-5)  # [rad]


def test_dry_friction_becomes_frictionloss_and_smooth_friction_a_passive_torque(panda):
    xml = mjcf_from_robot(panda.with_friction(sa.DryFriction(0.3, viscous=0.1, nv=7)))
    assert xml.count('frictionloss="0.29999999999999999"') == 7 and 'damping="0.1' in xml
    rough = panda.with_friction(sa.panda_friction())
    plant = MujocoPlant(rough, timestep=1e-4)
    q, v = scenarios.PANDA_Q0.copy(), np.full(7, 0.3)
    tau = rough.gravity(q)
    q1, v1 = plant.integrate(0.0, q, v, tau, 1e-4, 1)
    lib = sa.Plant(rough)
    q2, v2 = lib.integrate(0.0, q, v, tau, 1e-4, 1)
    # one 0.1 ms step: MuJoCo holds the friction torque over its step, the library's RK4
    # evaluates it at every stage (measured: 7e-6 rad/s apart on joint 7)
    np.testing.assert_allclose(v1, v2, atol=2e-5)  # [rad/s]
    _, v0 = MujocoPlant(panda, timestep=1e-4).integrate(0.0, q, v, tau, 1e-4, 1)
    assert np.abs(v0 - v1).max() > 50 * 2e-5  # without the friction: far off [rad/s]
    with pytest.raises(sa.ParameterError):
        sa.Simulator(scenarios.panda_controller(panda), engine="bullet")


def test_cli_runs_the_demo_on_mujoco(tmp_path, capsys):
    from sensorless_admittance.app import cli

    out = tmp_path / "mj"
    args = ["panda", "--plant", "mujoco", "--duration", "1.5", "--out", str(out)]
    assert cli.main([*args, "--no-replay", "--no-plots"]) == 0
    assert "contact force at rest (true)" in capsys.readouterr().out
    assert (out / "log.npz").is_file()


@pytest.mark.parametrize("time_constant", [0.02, 0.01, 0.005])  # MuJoCo's default, stiffer
def test_the_panda_rests_on_a_mujoco_table(time_constant):
    # real contact between the URDF's collision meshes and a box, MuJoCo's constraint solver
    from sensorless_admittance.simulation.mujoco_plant import MujocoTable

    robot = scenarios.panda_robot()
    p0 = robot.compute(scenarios.PANDA_Q0, np.zeros(7)).position
    table = MujocoTable(height=p0[2] - 0.03, center=(p0[0], p0[1]), half_size=(0.1, 0.1),
                        solref=(time_constant, 1.0))  # fmt: skip
    plant = MujocoPlant(robot, table=table)
    ctrl = scenarios.panda_controller(robot)
    down = lambda t: {"position": p0 - [0.0, 0.0, min(0.04, 0.02 * t)]}  # noqa: E731
    log = sa.Simulator(ctrl, engine=plant).run(3.0, scenarios.PANDA_Q0, reference=down)
    force = log.wrench[:, 2]  # MuJoCo's contact force on the hand [N]
    touch = np.flatnonzero(force > 0.5)[0]
    assert np.all(force[touch + 50 :] > 0.5)  # contact is not lost after touch-down
    tail = log.t > 2.5
    assert np.ptp(force[tail]) < 0.1  # no limit cycle [N]
    # measured: 19.48-19.50 N, the estimate equal to 0.01 N
    assert log.wrench_est[tail, 2].mean() == pytest.approx(force[tail].mean(), rel=0.03)
    e = (log.commanded_position - log.reference_position)[tail, 2].mean()
    assert e == pytest.approx(force[tail].mean() / scenarios.PANDA_STIFFNESS[2], rel=0.05)
