"""The compiled plant against the Python plant (Pinocchio's aba, the environments in Python).

The kernels compute the rigid-body dynamics themselves (world-frame
Newton-Euler and composite inertias): every quantity is compared with
Pinocchio at random states, on the robots the library ships and on a
branching test robot with prismatic and unaligned joints; then the RK4
integration, the environments at their edges and a closed loop.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios

RNG = np.random.default_rng(7)


def tree_robot() -> sa.RobotModel:
    """A branching arm: an unaligned slider, then a revolute X with two branches.

    The end effector is on one branch (unaligned revolute, then RY); the other
    branch (RZ) moves nothing of the end effector but couples by gravity.
    """
    model = pin.Model()

    def body(mass: float, com: list[float]) -> pin.Inertia:
        inertia = np.diag([0.02, 0.03, 0.01]) * mass + 0.004 * np.ones((3, 3)) * mass
        return pin.Inertia(mass, np.array(com), inertia)

    axis = np.array([1.0, 1.0, 0.3]) / np.linalg.norm([1.0, 1.0, 0.3])
    place = pin.SE3(
        pin.utils.rotate("z", 0.3) @ pin.utils.rotate("x", 0.2), np.array([0.1, 0, 0.2])
    )
    j1 = model.addJoint(0, pin.JointModelPrismaticUnaligned(axis), place, "slide")
    model.appendBodyToJoint(j1, body(2.0, [0.05, 0.0, 0.1]), pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelRX(), pin.SE3(np.eye(3), np.array([0, 0, 0.3])), "rx")
    model.appendBodyToJoint(j2, body(1.5, [0.0, 0.1, 0.2]), pin.SE3.Identity())
    side = pin.SE3(pin.utils.rotate("y", 0.4), np.array([0.0, 0.2, 0.1]))
    j3 = model.addJoint(j2, pin.JointModelRZ(), side, "side")  # the other branch
    model.appendBodyToJoint(j3, body(0.8, [0.1, 0.0, 0.0]), pin.SE3.Identity())
    tilt = np.array([0.2, -1.0, 0.5]) / np.linalg.norm([0.2, -1.0, 0.5])
    j4 = model.addJoint(
        j2, pin.JointModelRevoluteUnaligned(tilt), pin.SE3(np.eye(3), np.array([0, 0, 0.4])), "tilt"
    )
    model.appendBodyToJoint(j4, body(1.0, [0.0, 0.0, 0.15]), pin.SE3.Identity())
    j5 = model.addJoint(j4, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0, 0, 0.3])), "ry")
    model.appendBodyToJoint(j5, body(0.5, [0.02, 0.0, 0.1]), pin.SE3.Identity())
    tool = pin.SE3(pin.utils.rotate("x", 0.5), np.array([0.01, 0.02, 0.2]))
    model.addFrame(pin.Frame("tool", j5, 0, tool, pin.FrameType.OP_FRAME))
    model.armature = np.array([0.0, 0.05, 0.0, 0.02, 0.01])
    for name, value in (("effortLimit", 50.0), ("velocityLimit", 3.0)):
        setattr(model, name, np.full(model.nv, value))
    model.lowerPositionLimit, model.upperPositionLimit = np.full(5, -3.0), np.full(5, 3.0)
    return sa.RobotModel(model, "tool")


def tree_robot_variant() -> sa.RobotModel:
    """The tree robot with its hand on a joint that has children, in a tilted gravity."""
    robot = tree_robot()
    model = pin.Model(robot.model)
    j2 = model.getJointId("rx")
    place = pin.SE3(pin.utils.rotate("y", -0.3), np.array([0.05, 0.1, 0.25]))
    model.addFrame(pin.Frame("mid", j2, 0, place, pin.FrameType.OP_FRAME))
    model.gravity = pin.Motion(np.array([1.5, -2.0, -9.5, 0.0, 0.0, 0.0]))
    return sa.RobotModel(model, "mid")


def robots(panda: sa.RobotModel, planar: sa.RobotModel) -> dict[str, sa.RobotModel]:
    return {
        "panda": panda,
        "panda, payload and sigmoid friction": panda.with_payload(
            1.2, [0.01, 0.02, 0.1]
        ).with_friction(sa.friction.SigmoidFriction([0.5] * 7, [30.0] * 7, [0.01] * 7)),
        "ur5, viscous-Coulomb": scenarios.ur5_robot().with_friction(
            sa.friction.ViscousCoulomb(viscous=0.3, coulomb=0.8, offset=0.05, nv=6)
        ),
        "2-DOF fixture": planar,
        "tree": tree_robot(),
        "tree, hand mid-chain, tilted gravity": tree_robot_variant(),
    }


def state(robot: sa.RobotModel) -> tuple[np.ndarray, ...]:
    n = robot.nv
    return RNG.uniform(-1.5, 1.5, n), RNG.normal(0.0, 1.5, n), RNG.normal(0.0, 20.0, n)


def touching(robot: sa.RobotModel, q: np.ndarray) -> sa.simulation.Environment:
    """A table 2 mm into the hand at ``q``, a step force and a side push: all in play."""
    p = robot.compute(q, np.zeros(robot.nv)).position
    return (
        sa.simulation.SpringDamperPlane(p + [0.0, 0.0, 0.002], [0.1, 0.0, 1.0], 5000.0, 50.0)
        + sa.simulation.StepForce(
            [1.0, -2.0, 3.0, 0.1, 0.2, -0.3], time=0.125, duration=0.125
        )  # to 0.25
        + sa.simulation.ScriptedPush([0.0, 0.05, 0.2], [[0, 0, 0], [4.0, 1.0, 0], [0, -3.0, 2.0]])
    )


def test_dynamics_equal_pinocchio_on_every_robot(panda, planar):
    for name, robot in robots(panda, planar).items():
        for _ in range(20):
            q, v, tau = state(robot)
            env = touching(robot, q)
            fast = sa.simulation.Plant(robot, env, compiled=True)
            ref = sa.simulation.Plant(robot, env, compiled=False)
            assert fast.compiled and not ref.compiled
            for got, want in zip(fast.ee_motion(q, v), ref.ee_motion(q, v), strict=True):
                np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=name)
            for t in (0.0, 0.03, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3):
                w = ref.wrench(t, q, v)
                np.testing.assert_allclose(fast.wrench(t, q, v), w, rtol=0, atol=1e-9)
                # M q̈ is the torque balance: compare it on its scale
                a_fast, a_ref = fast.acceleration(t, q, v, tau), ref.acceleration(t, q, v, tau)
                M = robot.mass_matrix(q)
                scale = np.abs(M).max() * np.abs(a_ref).max() + np.abs(tau).max() + 1.0
                err = np.abs(M @ (a_fast - a_ref)).max() / scale
                assert err < 1e-12, (name, t, err)


def test_rk4_equals_the_python_plant(panda, planar):
    for name, robot in robots(panda, planar).items():
        q, v, tau = state(robot)
        env = touching(robot, q)
        fast = sa.simulation.Plant(robot, env, compiled=True)
        ref = sa.simulation.Plant(robot, env, compiled=False)
        for steps, h in ((1, 1e-3), (10, 1e-4), (3, 2.5e-3)):
            qf, vf = fast.integrate(0.09, q, v, tau, h, steps)
            qr, vr = ref.integrate(0.09, q, v, tau, h, steps)
            np.testing.assert_allclose(qf, qr, rtol=0, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(vf, vr, rtol=0, atol=1e-9 * (1 + np.abs(vr).max()))
        qs, vs = fast.step(0.0, q, v, tau, 1e-3)
        np.testing.assert_array_equal(qs, fast.integrate(0.0, q, v, tau, 1e-3, 1)[0])
        q0, v0 = fast.integrate(0.0, q, v, tau, 1e-3, 0)  # no step: the state, copied
        assert np.array_equal(q0, q) and q0 is not q


def test_closed_loop_contact_demo_equals_the_python_plant(panda):
    runs = []
    for compiled in (True, False):
        ctrl = scenarios.panda_controller(panda)
        demo = scenarios.contact_demo(ctrl, scenarios.PANDA_Q0, duration=6.0)
        demo.simulator.plant = sa.simulation.Plant(panda, demo.environment, compiled=compiled)
        runs.append(demo.run(2.2))  # free motion, approach and touch-down
    fast, ref = runs
    assert np.abs(ref.wrench[:, 2]).max() > 5.0  # [N] it touched the table
    np.testing.assert_allclose(fast.q, ref.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.wrench, ref.wrench, rtol=0, atol=1e-6)
    np.testing.assert_allclose(fast.position, ref.position, rtol=0, atol=1e-9)


def test_substeps_option_and_its_accuracy(panda):
    """One RK4 step per period stays within 1e-5 rad of ten on the contact demo (2.6 s)."""
    logs = {}
    for substeps in (10, 1):
        demo = scenarios.contact_demo(
            scenarios.panda_controller(panda), scenarios.PANDA_Q0, substeps=substeps
        )
        assert demo.simulator.substeps == substeps
        assert demo.simulator.plant_dt == pytest.approx(1e-3 / substeps)
        logs[substeps] = demo.run(2.6)
    assert np.abs(logs[10].wrench[:, 2]).max() > 5.0
    assert np.abs(logs[1].q - logs[10].q).max() < 1e-5  # [rad]
    ctrl = scenarios.panda_controller(panda)
    for bad in (0, 1.5, True, -2):
        with pytest.raises(sa.exceptions.ParameterError, match="substeps"):
            sa.simulation.Simulator(ctrl, substeps=bad)
    with pytest.raises(sa.exceptions.ParameterError, match="substeps"):
        sa.simulation.Simulator(ctrl, substeps=2, plant_dt=5e-4)


def test_what_the_kernels_cannot_do_runs_in_python(panda):
    class Breeze(sa.simulation.Environment):  # the user's own environment
        def wrench(self, t, position, rotation, twist):
            return np.array([0.0, 0.0, 0.5 * t, 0.0, 0.0, 0.0])

    class SoftPlane(sa.simulation.SpringDamperPlane):  # a built-in with its wrench changed
        def wrench(self, t, position, rotation, twist):
            return 0.5 * super().wrench(t, position, rotation, twist)

    dry = panda.with_friction(sa.friction.DryFriction(static=0.3, coulomb=0.2, nv=7))
    plane = SoftPlane([0, 0, 0.3], [0, 0, 1], 1000.0)
    cases = {
        "Breeze has no compiled form": sa.simulation.Plant(panda, Breeze()),
        "SoftPlane has no compiled form": sa.simulation.Plant(
            panda, plane + sa.simulation.NoContact()
        ),
        "stick-slip friction": sa.simulation.Plant(dry),
    }
    q, v = scenarios.PANDA_Q0, np.zeros(7)
    for reason, plant in cases.items():
        assert not plant.compiled and reason in plant.unsupported()
        with pytest.raises(sa.exceptions.ParameterError, match=reason):
            sa.simulation.Plant(plant.robot, plant.environment, compiled=True)
    assert cases["Breeze has no compiled form"].wrench(2.0, q, v)[2] == pytest.approx(1.0)
    # an environment replaced by one the kernels know: compiled again
    plant = cases["Breeze has no compiled form"]
    plant.environment = sa.simulation.StepForce([0, 0, 1.0])
    assert plant.compiled
    with pytest.raises(sa.exceptions.ParameterError, match="Environment"):
        plant.environment = "table"
    with pytest.raises(sa.exceptions.ParameterError, match="compiled"):
        sa.simulation.Plant(panda, compiled="yes")


def test_environment_changes_reach_the_kernels(panda):
    q, v = scenarios.PANDA_Q0, np.zeros(7)
    p = panda.compute(q, v).position
    table = sa.simulation.SpringDamperPlane(p + [0, 0, 0.001], [0, 0, 1], 1000.0)
    push = sa.simulation.ScriptedPush([0.0, 1.0], [[0, 0, 0], [2.0, 0, 0]])
    plant = sa.simulation.Plant(panda, table + push)
    assert plant.compiled
    np.testing.assert_allclose(plant.wrench(0.5, q, v), [1.0, 0, 1.0, 0, 0, 0], atol=1e-9)
    before = plant.environment.generation()
    table.stiffness = 3000.0  # set on a part of the sum: the plant reads it again
    assert plant.environment.generation() != before
    np.testing.assert_allclose(plant.wrench(0.5, q, v), [1.0, 0, 3.0, 0, 0, 0], atol=1e-9)
    for arr in (
        table.point,
        table.normal,
        push.times,
        push.values,
        sa.simulation.StepForce([1, 0, 0]).value,
    ):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 1.0


def test_a_change_to_one_environment_is_not_one_to_another(panda):
    """Each environment counts its own changes: a plant re-reads only its own."""

    class Counted(
        sa.simulation.StepForce
    ):  # a built-in (compiled) that counts how often it is read
        reads = 0

        def compiled_form(self):
            type(self).reads += 1
            return super().compiled_form()

    q, v = scenarios.PANDA_Q0, np.zeros(7)
    mine = Counted([0, 0, 1.0])
    other = sa.simulation.StepForce([0, 0, 2.0])
    table = sa.simulation.SpringDamperPlane(
        [0, 0, -1.0], [0, 0, 1], 1000.0
    )  # far below: no contact
    plant = sa.simulation.Plant(panda, mine + table, compiled=True)
    neighbour = sa.simulation.Plant(panda, other, compiled=True)
    assert plant.wrench(0.0, q, v)[2] == pytest.approx(1.0)
    read, generation = Counted.reads, plant.environment.generation()
    for z in (3.0, 4.0, 5.0):
        other.value = np.array([0, 0, z, 0, 0, 0])  # another plant's environment
        assert neighbour.wrench(0.0, q, v)[2] == pytest.approx(z)  # which that plant sees
        assert plant.wrench(0.0, q, v)[2] == pytest.approx(1.0)
    assert Counted.reads == read and plant.environment.generation() == generation
    mine.time = 0.0  # its own part: read again, once
    assert plant.wrench(0.0, q, v)[2] == pytest.approx(1.0)
    assert plant.wrench(0.0, q, v)[2] == pytest.approx(1.0)
    assert Counted.reads > read and plant.environment.generation() > generation
    read = Counted.reads
    other.time = 1.0
    plant.integrate(0.0, q, v, np.zeros(7), 1e-4, 2)
    assert Counted.reads == read
    # new parts that counted fewer changes than the old ones: the sum's generation still grows
    composite = plant.environment
    before = composite.generation()
    composite.parts = (sa.simulation.StepForce([0, 0, 6.0]),)
    assert composite.generation() > before
    assert plant.wrench(0.0, q, v)[2] == pytest.approx(6.0)


def test_bad_states_are_refused_and_lists_accepted(panda):
    plant = sa.simulation.Plant(panda, sa.simulation.StepForce([0, 0, 1.0]))
    q = list(scenarios.PANDA_Q0)
    motion = plant.ee_motion(q, [0.0] * 7)
    np.testing.assert_allclose(motion.position, panda.compute(np.array(q), np.zeros(7)).position)
    with pytest.raises(sa.exceptions.ShapeError, match="q"):
        plant.ee_motion(np.zeros(6), np.zeros(7))
    with pytest.raises(sa.exceptions.ShapeError, match="tau"):
        plant.integrate(0.0, np.array(q), np.zeros(7), np.zeros(3), 1e-4, 10)
    # a non-contiguous view is taken as what it holds
    wide = np.zeros((7, 2))
    wide[:, 0] = q
    np.testing.assert_array_equal(
        plant.ee_motion(wide[:, 0], np.zeros(7)).position, motion.position
    )


def test_a_plant_given_to_the_simulator(panda):
    ctrl = scenarios.panda_controller(panda)
    plant = sa.simulation.Plant(panda, compiled=False)
    sim = sa.simulation.Simulator(
        ctrl, sa.simulation.StepForce([0, 0, -5.0], time=0.05), engine=plant
    )
    assert sim.plant is plant and sim.engine == "pinocchio" and not plant.compiled
    log = sim.run(0.2, scenarios.PANDA_Q0)
    assert log.wrench[-1, 2] == pytest.approx(-5.0)
    with pytest.raises(sa.exceptions.ParameterError, match="engine"):
        sa.simulation.Simulator(ctrl, engine=sa.simulation.Plant(scenarios.ur5_robot()))


def test_compiled_true_keeps_its_last_environment_when_refused(panda):
    class Breeze(sa.simulation.Environment):
        def wrench(self, t, position, rotation, twist):
            return np.zeros(6)

    q, v = scenarios.PANDA_Q0, np.zeros(7)
    step = sa.simulation.StepForce([0, 0, 2.0])
    plant = sa.simulation.Plant(panda, step + sa.simulation.NoContact(), compiled=True)
    with pytest.raises(sa.exceptions.ParameterError, match="Breeze has no compiled form"):
        plant.environment = Breeze()
    assert plant.environment.compiled_form() is not None and plant.compiled
    assert plant.wrench(0.0, q, v)[2] == pytest.approx(2.0)
    # a part swapped for one with no kernel: refused at every call until mended
    composite = plant.environment
    composite.parts = (step, Breeze())
    for _ in range(2):
        with pytest.raises(sa.exceptions.ParameterError, match="Breeze"):
            plant.wrench(0.0, q, v)
    composite.parts = (sa.simulation.StepForce([0, 0, 3.0]),)
    assert plant.wrench(0.0, q, v)[2] == pytest.approx(3.0)


def test_a_friction_model_whose_torque_was_changed_is_not_compiled(panda):
    class Stronger(sa.friction.ViscousCoulomb):
        def torque(self, v):
            return 10.0 * super().torque(v)

    robot = panda.with_friction(Stronger(viscous=1.0, coulomb=0.5, nv=7))
    plant = sa.simulation.Plant(robot)
    assert not plant.compiled and "Stronger" in plant.unsupported()
    # nor can any control step evaluate it as a model term: refused (it was left out)
    with pytest.raises(sa.exceptions.ParameterError, match="Stronger"):
        scenarios.panda_controller(robot)
    q, v = scenarios.PANDA_Q0, np.full(7, 0.5)
    ref = sa.simulation.Plant(
        panda.with_friction(sa.friction.ViscousCoulomb(viscous=10.0, coulomb=5.0, nv=7))
    )
    np.testing.assert_allclose(plant.acceleration(0.0, q, v, np.zeros(7)),
                               ref.acceleration(0.0, q, v, np.zeros(7)), atol=1e-9)  # fmt: skip


def test_environment_attributes_set_are_checked_and_used(panda):
    q, v = scenarios.PANDA_Q0, np.zeros(7)
    push = sa.simulation.ScriptedPush([0.0, 1.0], [[1.0, 0, 0], [2.0, 0, 0]])
    plant = sa.simulation.Plant(panda, push, compiled=True)
    push.times = np.array([0.0, 2.0, 4.0])  # a new script, not yet its values
    with pytest.raises(sa.exceptions.ShapeError, match="values"):
        plant.wrench(1.0, q, v)
    push.values = np.array([[0, 0, 0, 0, 0, 0], [4.0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]])
    assert plant.wrench(1.0, q, v)[0] == pytest.approx(2.0)
    push.times = np.arange(2_000_000.0)  # far more knots than values: refused, not read
    with pytest.raises(sa.exceptions.ShapeError):
        plant.wrench(1.5, q, v)
    step = sa.simulation.StepForce([0.0, 0.0, 1.0])
    plant.environment = sa.simulation.ScriptedPush([0.0, 1.0], [[0, 0, 0], [0, 0, 0]])  # mended
    plant.environment = step
    step.value = np.array([1.0, 2.0, 3.0, 4.0])
    with pytest.raises(sa.exceptions.ShapeError, match="value"):
        plant.wrench(0.0, q, v)
    step.value = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    for mode in (None, True):  # a bad one offered is refused, the last one kept
        plant = sa.simulation.Plant(panda, step, compiled=mode)
        bad = sa.simulation.SpringDamperPlane([0, 0, 0.3], [0, 0, 1], 1000.0)
        bad.point = np.array([0.0, 0.0, np.nan])
        with pytest.raises(sa.exceptions.NonFiniteError, match="point"):
            plant.environment = bad
        assert plant.environment is step and plant.wrench(0.0, q, v)[2] == pytest.approx(1.0)


def test_the_environments_edges_as_the_python_ones(panda):
    q, v = scenarios.PANDA_Q0, np.zeros(7)
    forever = sa.simulation.StepForce([0.0, 0.0, 1.0], time=0.5)
    steep = sa.simulation.ScriptedPush([0.0, 1.0, 2.0], [[-1e308, 0, 0], [1e308, 0, 0], [0, 0, 0]])
    for env in (forever, steep):
        fast, ref = (
            sa.simulation.Plant(panda, env, compiled=True),
            sa.simulation.Plant(panda, env, compiled=False),
        )
        for t in (0.0, 0.5, 1.0, 1.5, 2.0, np.inf):
            with np.errstate(over="ignore", invalid="ignore"):
                np.testing.assert_array_equal(fast.wrench(t, q, v), ref.wrench(t, q, v))
    with pytest.raises(TypeError):
        fast.integrate(0.0, q, v, np.zeros(7), 1e-3, 2.7)


def test_a_singular_mass_matrix_diverges_with_a_log(planar):
    model = pin.Model(planar.model)
    model.inertias[2] = pin.Inertia.Zero()  # the last link weighs nothing: M is singular
    robot = sa.RobotModel(model, "ee", axes=("x", "z"))
    for compiled in (True, False):
        plant = sa.simulation.Plant(robot, compiled=compiled)
        q, v = np.array([0.95, -1.27]), np.zeros(2)
        with np.errstate(all="ignore"):
            a = plant.acceleration(0.0, q, v, np.zeros(2))
        assert not np.all(np.isfinite(a))
    ctrl = scenarios.paper_controller(planar)
    sim = sa.simulation.Simulator(ctrl, engine=sa.simulation.Plant(robot))
    with (
        pytest.raises(sa.exceptions.DivergenceError, match="non-finite") as info,
        np.errstate(all="ignore"),
    ):
        sim.run(0.1, [0.95, -1.27])
    assert info.value.log.t.size >= 1
    with pytest.raises(sa.exceptions.ParameterError, match="plant"):
        sa.simulation.Simulator(ctrl, engine=sa.simulation.Plant(robot), plant=robot)
