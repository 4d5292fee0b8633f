"""MuJoCo as the plant: the same robot, integrated by a physics engine the library did not write."""

from __future__ import annotations

import numpy as np
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios
from sensorless_admittance.simulation.mujoco_plant import MujocoPlant, mjcf_from_robot

pytest.importorskip("mujoco")  # the test extra installs it; a bare install may not


@pytest.mark.parametrize("name", ["panda", "planar", "ur5", "kinova"])
def test_mass_matrices_and_bias_forces_agree_over_random_states(name):
    robot = {
        "panda": scenarios.panda_robot,
        "planar": scenarios.planar_robot,
        "ur5": lambda: sa.RobotModel.from_example_robot_data("ur5"),
        "kinova": lambda: sa.RobotModel.from_example_robot_data("kinova"),  # continuous joints
    }[name]()
    plant = MujocoPlant(robot)
    rng = np.random.default_rng(0)
    lo, hi = np.maximum(robot.lower_limits, -3 * np.pi), np.minimum(robot.upper_limits, 3 * np.pi)
    for _ in range(50):
        q, v = rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, robot.nv)
        np.testing.assert_allclose(plant.mass_matrix(q), robot.mass_matrix(q), atol=1e-10)
        nle = robot.dynamics().nonlinear_effects(q, v)
        np.testing.assert_allclose(plant.bias_forces(q, v), nle, atol=1e-10)


def test_joint_armature_damping_and_frictionloss_are_settable(panda):
    q = scenarios.PANDA_Q0
    plant = MujocoPlant(panda, armature=0.1, damping=[0.5] * 7, frictionloss=0.2)
    # MuJoCo's mass matrix gains the rotor inertia on its diagonal, as Pinocchio's does
    np.testing.assert_allclose(plant.mass_matrix(q), panda.mass_matrix(q) + 0.1 * np.eye(7),
                               atol=1e-10)  # fmt: skip
    np.testing.assert_allclose(plant.model.dof_damping, 0.5)
    np.testing.assert_allclose(plant.model.dof_frictionloss, 0.2)
    with pytest.raises(sa.exceptions.ParameterError, match="armature"):
        MujocoPlant(panda, armature=-1.0)


def test_the_closed_loop_on_mujoco_yields_force_over_stiffness():
    robot = scenarios.panda_robot()
    push = sa.simulation.StepForce([0.0, 0.0, -10.0], time=0.2)
    logs = {}
    for engine in ("pinocchio", "mujoco"):
        ctrl = scenarios.panda_controller(robot)
        logs[engine] = sa.simulation.Simulator(ctrl, push, engine=engine).run(
            2.0, scenarios.PANDA_Q0
        )
    log = logs["mujoco"]
    assert log.wrench_est[-1, 2] == pytest.approx(-10.0, rel=0.03)  # [N]
    sag = log.position[-1, 2] - log.position[0, 2]
    assert sag == pytest.approx(-10.0 / scenarios.PANDA_STIFFNESS[2], rel=0.05)  # F/K [m]
    # both integrators of one model agree closely; MuJoCo holds the push over each of its
    # 0.1 ms steps where the library's RK4 samples it at every stage (measured: 2.4e-6 rad
    # at most, just after the step in the push)
    np.testing.assert_allclose(log.q, logs["pinocchio"].q, atol=1e-5)  # [rad]


def test_meshes_mujoco_cannot_read_are_a_library_error_naming_the_file():
    # before: MuJoCo's bare ValueError "no decoder found for mesh file ...base.dae"
    from sensorless_admittance.simulation.mujoco_plant import MujocoPlant, MujocoWall

    kinova = sa.RobotModel.from_example_robot_data("kinova")  # Collada (.dae) meshes
    wall = MujocoWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.1, 0.1))
    with pytest.raises(sa.exceptions.ModelLoadError, match=r"\.dae.*STL") as info:
        MujocoPlant(kinova, walls=[wall])
    assert info.value.path.endswith(".dae")
    MujocoPlant(kinova)  # without a surface it needs no meshes


def test_dry_friction_becomes_frictionloss_and_smooth_friction_a_passive_torque(panda):
    xml = mjcf_from_robot(panda.with_friction(sa.friction.DryFriction(0.3, viscous=0.1, nv=7)))
    assert xml.count('frictionloss="0.29999999999999999"') == 7 and 'damping="0.1' in xml
    rough = panda.with_friction(sa.friction.panda_friction())
    plant = MujocoPlant(rough, timestep=1e-4)
    q, v = scenarios.PANDA_Q0.copy(), np.full(7, 0.3)
    tau = rough.gravity(q)
    q1, v1 = plant.integrate(0.0, q, v, tau, 1e-4, 1)
    lib = sa.simulation.Plant(rough)
    q2, v2 = lib.integrate(0.0, q, v, tau, 1e-4, 1)
    # one 0.1 ms step: MuJoCo holds the friction torque over its step, the library's RK4
    # evaluates it at every stage (measured: 7e-6 rad/s apart on joint 7)
    np.testing.assert_allclose(v1, v2, atol=2e-5)  # [rad/s]
    _, v0 = MujocoPlant(panda, timestep=1e-4).integrate(0.0, q, v, tau, 1e-4, 1)
    assert np.abs(v0 - v1).max() > 50 * 2e-5  # without the friction: far off [rad/s]
    with pytest.raises(sa.exceptions.ParameterError):
        sa.simulation.Simulator(scenarios.panda_controller(panda), engine="bullet")


def test_cli_runs_the_demo_on_mujoco(tmp_path, capsys):
    from sensorless_admittance.app import cli

    out = tmp_path / "mj"
    args = ["panda", "--plant", "mujoco", "--duration", "1.5", "--out", str(out)]
    assert cli.main([*args, "--no-replay", "--no-plots"]) == 0
    assert "contact force at rest (true)" in capsys.readouterr().out
    assert (out / "log.npz").is_file()


OBSERVERS = list(sa.available_observers())


@pytest.mark.parametrize("arm", ["panda", "planar"])
@pytest.mark.parametrize("observer", OBSERVERS)
def test_a_push_at_the_tcp_reads_and_yields_right_on_mujoco(arm, observer):
    # a 10 N step applied by MuJoCo at the end-effector frame (MujocoPush)
    sc = scenarios.mujoco_push(arm, observer)
    log = sc.run()
    iz = sc.robot.task.index("z")
    assert log.wrench[-1, 2] == pytest.approx(-10.0, abs=1e-12)  # in the log, the truth
    # measured: -10.000 N and 0.9999 F/K for every observer on both arms
    assert log.wrench_est[-1, iz] == pytest.approx(-10.0, rel=0.03)  # [N]
    sag = log.position[-1, 2] - log.position[0, 2]
    assert sag == pytest.approx(-10.0 / 1000.0, rel=0.05)  # F/K [m]


@pytest.mark.parametrize("arm", ["panda", "planar"])
@pytest.mark.parametrize("observer", OBSERVERS)
def test_resting_on_a_mujoco_table_reads_and_yields_right(arm, observer):
    # the URDF's collision geometry (the Panda's meshes, the 2-DOF arm's tip ball) on a box
    sc = scenarios.mujoco_table(arm, observer)
    log = sc.run()
    iz = sc.robot.task.index("z")
    force = log.wrench[:, 2]  # MuJoCo's contact force on the hand [N]
    touch = np.flatnonzero(force > 0.5)[0]
    assert np.all(force[touch:] > 1e-6)  # contact is never lost after touch-down
    tail = log.t > 2.5
    # measured: 19.98 N (Panda), 19.77 N (2-DOF), the estimate equal within 0.01 %
    assert log.wrench_est[tail, iz].mean() == pytest.approx(force[tail].mean(), rel=0.03)
    e = (log.commanded_position - log.reference_position)[tail, 2].mean()
    assert e == pytest.approx(force[tail].mean() / 1000.0, rel=0.05)  # F/K [m]
    assert np.ptp(force[tail]) < 0.1  # no limit cycle [N] (measured: 0.07 N at most, ESO)


@pytest.mark.parametrize("time_constant", [0.02, 0.01, 0.005])  # MuJoCo's default, stiffer
def test_the_panda_presets_rest_on_stiffer_mujoco_tables(time_constant):
    log = scenarios.mujoco_table("panda", time_constant=time_constant).run()
    force = log.wrench[:, 2]
    touch = np.flatnonzero(force > 0.5)[0]
    assert np.all(force[touch:] > 1e-6)  # no chatter
    tail = log.t > 2.5
    assert np.ptp(force[tail]) < 0.1  # the force settles, no limit cycle [N]
    assert log.wrench_est[tail, 2].mean() == pytest.approx(force[tail].mean(), rel=0.03)


@pytest.mark.parametrize("arm", ["panda", "ur5"])
@pytest.mark.parametrize("time_constant", [0.02, 0.01, 0.005])
def test_contact_stays_stable_with_the_mechanism_and_not_without(arm, time_constant):
    # gains tuned for free space (critically damped M_d = 2 kg, K_d = 800 N/m, omega = 100,
    # k1 = k2 = 100), the hand driven 20 mm into a MuJoCo surface at 20 mm/s
    lost, ripple = {}, {}
    for on in (False, True):
        stability = sa.ContactStability() if on else None
        log = scenarios.stiff_contact(arm, time_constant, contact_stability=stability).run()
        force = log.wrench[:, 2]
        touch = np.flatnonzero(force > 0.5)[0]
        lost[on] = int(np.sum(force[touch:] < 1e-6))  # [ms] without contact after touch-down
        ripple[on] = float(np.ptp(force[log.t > 2.5]))
        if on:
            # raised within 20 ms of the touch-down (the estimate lags), held in contact
            assert log.flagged(sa.Status.DAMPING_RAISED)[touch + 20 :].all()
            np.testing.assert_allclose(force[-1], 16.0, rtol=0.01)  # K_d x 20 mm [N]
    # measured without: 4 / 67 / 83 ms (Panda), 7 / 51 / 58 ms (UR5), and the Panda
    # limit-cycling at 6 N peak to peak on the stiffest; with: never, ripple < 1e-3 N
    assert lost[False] > 0
    assert lost[True] == 0 and ripple[True] < 0.1  # [N]


def test_solref_maps_to_the_stiffness_mujoco_shows():
    # the 2-DOF arm's tip ball pressed on a table: one contact point, its depth known
    from sensorless_admittance.simulation.mujoco_plant import contact_stiffness, impedance

    for time_constant in (0.02, 0.01, 0.005):
        sc = scenarios.mujoco_table("planar", time_constant=time_constant)
        log = sc.run()
        plant = sc.simulator.plant
        assert plant.data.ncon == 1
        depth = -float(plant.data.contact[0].dist)
        k, c = plant.contact_stiffness(plant.surfaces[0], depth)
        # measured: the force K(d) d equals MuJoCo's to 1e-4 (d = 0.18, 0.047, 0.012 mm)
        assert k * depth == pytest.approx(log.wrench[-1, 2], rel=1e-3)  # [N]
    # beyond solimp's width: K = 1 / (A (1 - d_max) tau^2 zeta^2), C = 2 / (A (1 - d_max) tau)
    k, c = contact_stiffness((0.02, 1.0), (0.9, 0.95, 0.001, 0.5, 2.0), 0.25)
    assert k == pytest.approx(1 / (0.25 * 0.05 * 0.02**2)) and c == pytest.approx(
        2 / (0.25 * 0.05 * 0.02)
    )
    assert impedance((0.9, 0.95, 0.001, 0.5, 2.0), 0.0) == 0.9
    assert impedance((0.9, 0.95, 0.001, 0.5, 2.0), 0.0005) == pytest.approx(0.925)


def test_a_push_at_a_body_point_is_mujocos_and_the_wall_is_where_it_was_placed(panda):
    from sensorless_admittance.simulation.mujoco_plant import MujocoPush, MujocoWall

    q0 = scenarios.PANDA_Q0
    push = sa.simulation.StepForce([0.0, 5.0, -10.0], time=0.0)
    # at the end-effector frame, MuJoCo's mj_applyFT and the library's J^T w agree
    a = MujocoPlant(panda, pushes=[MujocoPush(push, panda.ee_frame)])
    b = MujocoPlant(panda, push)
    tau = panda.gravity(q0)
    qa, va = a.integrate(0.0, q0, np.zeros(7), tau, 1e-4, 50)
    qb, vb = b.integrate(0.0, q0, np.zeros(7), tau, 1e-4, 50)
    np.testing.assert_allclose(va, vb, atol=1e-12)
    np.testing.assert_allclose(a.wrench(0.0, q0, np.zeros(7)), [0, 5.0, -10.0, 0, 0, 0], atol=1e-12)
    # on link 4 it moves the arm, and it is no wrench at the end effector
    elbow = MujocoPlant(panda, pushes=[MujocoPush(push, "panda_link4", (0.0, 0.0, 0.05))])
    _, ve = elbow.integrate(0.0, q0, np.zeros(7), tau, 1e-4, 50)
    assert np.abs(ve).max() > 1e-3 and not elbow.wrench(0.0, q0, np.zeros(7)).any()
    with pytest.raises(sa.exceptions.FrameNotFoundError, match="no_such_link"):
        MujocoPlant(panda, pushes=[MujocoPush(push, "no_such_link")])
    # a wall placed 10 mm from the hand is 10 mm from it; its face's width is horizontal
    p0 = panda.compute(q0, np.zeros(7)).position
    wall = MujocoWall(tuple(p0 + [0.2, 0.0, 0.02]), (-1.0, 0.0, 0.0), (0.1, 0.06))
    plant = MujocoPlant(panda, walls=[wall])
    placed = plant.place_surface(0, q0, 0.01)
    assert plant.clearance(q0) == pytest.approx(0.01, abs=1e-7)  # [m]
    assert placed.point[0] < wall.point[0] and placed.normal == (-1.0, 0.0, 0.0)
    np.testing.assert_allclose(wall.axes()[:, 0], [0.0, -1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(wall.axes()[:, 1], [0.0, 0.0, 1.0], atol=1e-12)
    with pytest.raises(sa.exceptions.ParameterError, match="normal"):
        MujocoWall((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(sa.exceptions.ParameterError, match="solref"):
        MujocoWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), solref=(-0.02, 1.0))
