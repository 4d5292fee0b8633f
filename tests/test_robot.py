"""RobotModel: loading, task axes, consistency with finite differences, clear errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import sensorless_admittance as sa
from sensorless_admittance import robot_data
from sensorless_admittance.app import scenarios

PLANAR_URDF = sa.planar_2dof_urdf()

FD_TOL = 1e-6


def test_panda_loads_with_fingers_locked(panda):
    assert panda.nv == 7 and panda.nq == 7
    assert panda.ee_frame == "panda_hand_tcp"
    assert panda.task_dim == 6
    assert robot_data.urdf_path("panda").is_file()
    assert "panda" in robot_data.available_robots()


def test_axis_selection_picks_rows(panda):
    sub = sa.RobotModel.from_example_robot_data("panda", axes=("z", "x", "rz"))
    q = pin.randomConfiguration(panda.model)
    np.testing.assert_allclose(
        sa.dynamics.RobotDynamics(sub).jacobian(q),
        sa.dynamics.RobotDynamics(panda).frame_jacobian(q)[[2, 0, 5]],
        atol=1e-14,
    )
    sub2 = sa.RobotModel.from_example_robot_data("panda", axes="x,y,z")
    assert sub2.axes == ("x", "y", "z")


def test_jacobian_and_jdot_match_finite_differences(panda):
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(10):
        q = pin.randomConfiguration(panda.model)
        v = rng.normal(size=7)
        st = panda.compute(q, v)
        q_plus = pin.integrate(panda.model, q, v * h)
        p_plus = sa.dynamics.RobotDynamics(panda).ee_pose(q_plus)
        lin = (p_plus.translation - st.position) / h
        ang = pin.log3(p_plus.rotation @ st.rotation.T) / h
        np.testing.assert_allclose(st.J @ v, np.concatenate((lin, ang)), rtol=0, atol=FD_TOL * 10)
        st_plus = panda.compute(q_plus, v)
        jdot_v = (st_plus.J @ v - st.J @ v) / h
        np.testing.assert_allclose(st.Jdot_v, jdot_v, rtol=0, atol=1e-4)


def test_state_matches_individual_calls(panda):
    q = pin.randomConfiguration(panda.model)
    v = np.linspace(-1, 1, 7)
    st = panda.compute(q, v)
    np.testing.assert_allclose(st.M, panda.mass_matrix(q), atol=1e-12)
    np.testing.assert_allclose(
        sa.dynamics.RobotDynamics(panda).inverse_mass_matrix(q) @ st.M, np.eye(7), atol=1e-9
    )
    tau = np.linspace(2.0, -3.0, 7)
    np.testing.assert_allclose(
        st.acceleration(tau),
        sa.dynamics.RobotDynamics(panda).forward_dynamics(q, v, tau),
        atol=1e-9,
    )
    np.testing.assert_allclose(
        st.nle, sa.dynamics.RobotDynamics(panda).nonlinear_effects(q, v), atol=1e-12
    )
    np.testing.assert_allclose(
        st.nle,
        sa.dynamics.RobotDynamics(panda).coriolis_matrix(q, v) @ v + panda.gravity(q),
        atol=1e-10,
    )
    sigma = np.linalg.svd(st.J, compute_uv=False).min()
    assert st.sigma_min == pytest.approx(sigma, rel=1e-6, abs=1e-9)
    lam2 = panda.pinv_damping_at(sigma) ** 2  # variable damping below the threshold
    expected = st.J.T @ np.linalg.inv(st.J @ st.J.T + lam2 * np.eye(6))
    np.testing.assert_allclose(st.J_pinv, expected, rtol=1e-9, atol=1e-9)
    lam2 = panda.pinv_damping**2
    # at the ready pose J is well conditioned: J J+ = I up to the damping bias
    st0 = panda.compute(scenarios.PANDA_Q0, np.zeros(7))
    sigma_min = np.linalg.svd(st0.J, compute_uv=False).min()
    np.testing.assert_allclose(st0.J @ st0.J_pinv, np.eye(6), atol=2 * lam2 / sigma_min**2)


def test_callers_model_is_copied(planar):
    model = pin.buildModelFromUrdf(str(PLANAR_URDF))
    robot = sa.RobotModel(model, "ee", ("x", "z"))
    assert robot.model is not model
    model.gravity.linear[:] = 0.0
    assert robot.model.gravity.linear[2] == pytest.approx(-9.81)


def test_missing_urdf():
    with pytest.raises(sa.exceptions.ModelLoadError, match="not found"):
        sa.RobotModel.from_urdf("/no/such/robot.urdf", "ee")


def test_unparsable_urdf(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(sa.exceptions.ModelLoadError):
        sa.RobotModel.from_urdf(bad, "a")


def test_unknown_frame_lists_valid_ones():
    with pytest.raises(
        sa.exceptions.FrameNotFoundError, match='frame "tool0" not in model'
    ) as info:
        sa.RobotModel.from_urdf(PLANAR_URDF, "tool0")
    assert "ee" in info.value.valid
    assert "ee" in str(info.value)


def test_unknown_locked_joint():
    with pytest.raises(sa.exceptions.FrameNotFoundError, match="joint"):
        sa.RobotModel.from_urdf(PLANAR_URDF, "ee", locked_joints=["elbow"])


def test_locked_joint_reduces_model():
    r = sa.RobotModel.from_urdf(PLANAR_URDF, "ee", axes=("x",), locked_joints=["joint2"])
    assert r.nv == 1 and r.joint_names == ["joint1"]


def test_unknown_robot_name():
    with pytest.raises(sa.exceptions.ModelLoadError, match="robots are"):
        sa.RobotModel.from_example_robot_data("no_such_robot", "ee")


@pytest.mark.parametrize("axes", [("x", "w"), ("x", "x"), ()])
def test_bad_axes(axes):
    with pytest.raises(sa.exceptions.InvalidAxisError):
        sa.RobotModel.from_urdf(PLANAR_URDF, "ee", axes=axes)


def test_wrong_length_and_non_finite(planar):
    with pytest.raises(sa.exceptions.ShapeError, match=r"\(2,\)"):
        planar.compute(np.zeros(3), np.zeros(2))
    with pytest.raises(sa.exceptions.ShapeError):
        planar.compute(np.zeros(2), np.zeros(1))
    with pytest.raises(sa.exceptions.NonFiniteError):
        planar.compute(np.array([0.0, np.inf]), np.zeros(2))
    with pytest.raises(sa.exceptions.ShapeError):
        sa.dynamics.RobotDynamics(planar).forward_dynamics(
            np.zeros(2), np.zeros(2), np.zeros(2), wrench=np.zeros(5)
        )


def test_ints_accepted(planar):
    st = planar.compute([0, 0], [0, 0])
    np.testing.assert_allclose(st.position, [0.6, 0.0, 0.0], atol=1e-12)


def test_robot_data_folder_override(monkeypatch, tmp_path):
    monkeypatch.setenv(robot_data.ENV_VAR, str(tmp_path / "missing"))
    with pytest.raises(sa.exceptions.ModelLoadError, match="not a folder"):
        robot_data.robots_dir()
    monkeypatch.setenv(robot_data.ENV_VAR, str(tmp_path))
    assert robot_data.robots_dir() == tmp_path
    with pytest.raises(sa.exceptions.ModelLoadError, match="robots are"):
        robot_data.urdf_path("panda")  # not in the empty override folder


def test_the_package_ships_the_paper_urdf_and_it_equals_the_repository_copy():
    path = sa.planar_2dof_urdf()
    assert path.is_file() and path.name == "planar_2dof.urdf"
    repo = Path(__file__).resolve().parents[1] / "robots" / "planar_2dof.urdf"
    assert path.read_bytes() == repo.read_bytes()
    robot = sa.RobotModel.from_urdf(path, "ee", axes=("x", "z"))
    assert robot.nv == 2


def test_importing_the_package_loads_no_application_and_no_optional_dependency():
    code = (
        "import sys, sensorless_admittance\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'meshcat')"
        " or m.startswith('sensorless_admittance.app')]\n"
        "print(bad)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_every_public_error_derives_from_the_library_base():
    module = sa.exceptions
    errors = [getattr(module, n) for n in dir(module) if n.endswith("Error") and n[0] != "_"]
    assert len(errors) >= 12
    for cls in errors:
        assert issubclass(cls, sa.SensorlessAdmittanceError), cls
    assert issubclass(sa.exceptions.NotResetError, RuntimeError)
    assert issubclass(sa.exceptions.DivergenceError, FloatingPointError)


def test_robot_model_is_not_mutated_by_its_users(panda):
    limits = panda.effort_limits
    with pytest.raises(ValueError):
        limits[0] = 0.0  # read-only
    before = panda.model.lowerPositionLimit.copy()
    ctrl = scenarios.panda_controller(panda)
    ctrl.reset(scenarios.PANDA_Q0)
    ctrl.step(scenarios.PANDA_Q0 + 1e-4)
    np.testing.assert_array_equal(panda.model.lowerPositionLimit, before)


def test_damping_grows_near_a_singularity_and_the_pinv_stays_bounded(planar):
    thr, lam0, lam_max = planar.singularity_threshold, planar.pinv_damping, planar.max_pinv_damping
    assert planar.pinv_damping_at(2 * thr) == lam0
    assert planar.pinv_damping_at(0.0) == pytest.approx(np.hypot(lam0, lam_max))
    for x in (0.55, 0.59, 0.599, 0.6):  # towards the stretched pose
        q = scenarios.planar_ik(x, 0.0) if x < 0.6 else np.zeros(2)
        st = planar.compute(q, np.zeros(2))
        sigma = np.linalg.svd(st.J, compute_uv=False)
        lam = planar.pinv_damping_at(sigma.min())
        assert np.linalg.norm(st.J_pinv, 2) <= 1.0 / (2.0 * lam) * (1 + 1e-9)  # bounded gain


# --------------------------------------------------- frames that share a name (SO-100)
SO100 = "so_arm_description/urdf/so100.urdf"


def test_a_link_and_a_joint_of_one_name_resolve_to_the_link_or_as_asked():
    path = robot_data.robots_dir() / SO100  # joint "gripper" moves link "jaw"; link "gripper"
    body = sa.RobotModel.from_urdf(path, "gripper")
    frame = body.model.frames[body.ee_frame_id]
    assert frame.type == pin.FrameType.BODY and body.model.names[frame.parentJoint] == "wrist_roll"
    joint = sa.RobotModel.from_urdf(path, "gripper", frame_type="joint")
    frame = joint.model.frames[joint.ee_frame_id]
    assert frame.type == pin.FrameType.JOINT and joint.model.names[frame.parentJoint] == "gripper"
    # locked, the joint's frame keeps its name (Pinocchio's reduction alone fails on it)
    locked = sa.RobotModel.from_urdf(path, "jaw", locked_joints=["gripper"])
    assert locked.nv == 5 and "gripper" not in locked.joint_names
    fixed = sa.RobotModel.from_urdf(path, "gripper", locked_joints=["gripper"], frame_type="fixed")
    assert fixed.model.frames[fixed.ee_frame_id].type == pin.FrameType.FIXED_JOINT
    # the jaw's frame is where the gripper joint was
    np.testing.assert_allclose(
        locked.compute(np.zeros(5), np.zeros(5)).position,
        fixed.compute(np.zeros(5), np.zeros(5)).position,
        atol=1e-12,
    )


def test_frames_nothing_tells_apart_are_a_library_error_listing_each():
    model = pin.buildModelFromUrdf(str(robot_data.robots_dir() / SO100))
    jaw = model.frames[model.getFrameId("jaw")]
    model.addFrame(pin.Frame("wrist_roll", jaw.parentJoint, jaw.placement, pin.FrameType.OP_FRAME))
    with pytest.raises(sa.exceptions.AmbiguousFrameError, match="frame_type") as info:
        sa.RobotModel(model, "wrist_roll")
    assert info.value.candidates == [("joint", "wrist_roll"), ("op", "gripper")]
    assert sa.RobotModel(model, "wrist_roll", frame_type="op").ee_frame == "wrist_roll"
    with pytest.raises(sa.exceptions.FrameNotFoundError) as missing:
        sa.RobotModel(model, "hand")
    assert missing.value.valid.count("gripper") == 1  # a name listed once
    with pytest.raises(sa.exceptions.ParameterError, match="frame_type"):
        sa.RobotModel(model, "jaw", frame_type="link")


def test_the_so100_is_a_known_robot_with_its_gripper_locked_and_a_position_task():
    so100 = sa.RobotModel.from_example_robot_data("so100")
    assert so100.nv == 5 and so100.axes == ("x", "y", "z") and so100.ee_frame == "jaw"
    assert "so100" in robot_data.available_robots()
    payload = so100.with_payload(0.1, [0, 0, 0], frame="gripper")  # the link, not the joint
    st = payload.compute(np.zeros(5), np.zeros(5))
    assert st.nle[1] != pytest.approx(so100.compute(np.zeros(5), np.zeros(5)).nle[1])


def test_the_so100_has_its_servos_rotor_inertia_which_its_urdf_lacks():
    so100 = sa.RobotModel.from_example_robot_data("so100")
    np.testing.assert_array_equal(so100.armature, np.full(5, 0.01))  # a low estimate
    bare = sa.RobotModel.from_example_robot_data("so100", armature=0.0)
    np.testing.assert_array_equal(bare.armature, np.zeros(5))  # the URDF as it is
    q = np.zeros(5)
    M, M0 = so100.compute(q, q).M, bare.compute(q, q).M
    np.testing.assert_allclose(M - M0, 0.01 * np.eye(5), atol=1e-12)  # M + diag(armature)
    assert M0[4, 4] < 1e-4  # the wrist roll's link alone [kg·m²]: the rotor dominates
    given = sa.RobotModel.from_example_robot_data("so100", armature=[0.1, 0.1, 0.05, 0.05, 0.02])
    np.testing.assert_array_equal(given.armature, [0.1, 0.1, 0.05, 0.05, 0.02])
    panda = sa.RobotModel.from_example_robot_data("panda")
    np.testing.assert_array_equal(panda.armature, np.zeros(7))  # none known: the URDF's
    with pytest.raises(sa.exceptions.ParameterError, match="armature"):
        sa.RobotModel.from_example_robot_data("so100", armature=-1.0)
    with pytest.raises(sa.exceptions.ShapeError):  # zeros are checked too
        sa.RobotModel.from_example_robot_data("so100", armature=[0.0, 0.0, 0.0])


def test_the_so100_collision_geometry_is_reduced_like_the_robot():
    # before: Pinocchio's reduction raised its bare "Several frames match the filter" (the
    # gripper joint and link share a name), so MuJoCo had no surface for the SO-100's hand
    so100 = sa.RobotModel.from_example_robot_data("so100")
    geom = so100.geometry_model("collision")
    # every body where the full model puts it, the gripper at its locked (neutral) angle
    urdf = robot_data.urdf_path("so100")
    full = pin.buildModelFromUrdf(str(urdf))
    full_geom = pin.buildGeomFromUrdf(
        full, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(robot_data.package_dir())]
    )
    assert geom.ngeoms == full_geom.ngeoms > 0
    q = np.array([0.3, 1.2, -0.7, 0.4, 1.1])
    q_full = pin.neutral(full)
    for name, value in zip(so100.joint_names, q, strict=True):
        q_full[full.joints[full.getJointId(name)].idx_q] = value
    placements = {}
    for model, g, config in ((so100.model, geom, q), (full, full_geom, q_full)):
        data, gdata = model.createData(), pin.GeometryData(g)
        pin.updateGeometryPlacements(model, data, g, gdata, config)
        placements[id(g)] = {o.name: gdata.oMg[k] for k, o in enumerate(g.geometryObjects)}
    for name, placed in placements[id(geom)].items():
        assert placed.isApprox(placements[id(full_geom)][name], 1e-12)


# ------------------------------------------------------------- rotor inertia (armature)
def test_rotor_inertia_adds_to_the_mass_matrix_diagonal_in_every_part(planar):
    rotor = planar.with_armature([0.05, 0.02])
    np.testing.assert_array_equal(rotor.armature, [0.05, 0.02])
    np.testing.assert_array_equal(planar.armature, [0.0, 0.0])  # the original is untouched
    q, v, tau = np.array([0.4, -1.1]), np.array([0.3, -0.2]), np.array([2.0, -1.0])
    M0 = planar.mass_matrix(q)
    np.testing.assert_allclose(rotor.mass_matrix(q), M0 + np.diag([0.05, 0.02]), atol=1e-15)
    st = rotor.compute(q, v)  # the controller's and the observers' M
    np.testing.assert_allclose(st.M, M0 + np.diag([0.05, 0.02]), atol=1e-15)
    # the plants: Python (Pinocchio's aba), the compiled kernels, MuJoCo
    want = np.linalg.solve(
        M0 + np.diag([0.05, 0.02]), tau - planar.dynamics().nonlinear_effects(q, v)
    )
    for compiled in (False, True):
        plant = sa.simulation.Plant(rotor, compiled=compiled)
        np.testing.assert_allclose(plant.acceleration(0.0, q, v, tau), want, rtol=1e-12)
    from sensorless_admittance.simulation.mujoco_plant import MujocoPlant

    np.testing.assert_allclose(MujocoPlant(rotor).mass_matrix(q), rotor.mass_matrix(q), atol=1e-10)
    assert rotor.with_axes("x").armature.tolist() == [0.05, 0.02]  # kept by every rebuild
    np.testing.assert_array_equal(planar.with_armature(values=0.1).armature, [0.1, 0.1])
    with pytest.raises(sa.exceptions.ParameterError, match="armature"):
        planar.with_armature([0.1, -0.1])
    with pytest.raises(sa.exceptions.ShapeError):
        planar.with_armature([0.1, 0.1, 0.1])
    with pytest.raises(sa.exceptions.NonFiniteError):
        planar.with_armature([0.1, np.nan])


def test_a_model_that_knows_the_rotor_inertia_reads_the_push_a_model_without_misreads(planar):
    # a plant with rotor inertia, moving: the model without it reads M_rotor q̈ as force
    plant = planar.with_armature([0.05, 0.05])
    errors = {}
    for name, model in (("without", planar), ("with", plant)):
        ctrl = sa.AdmittanceController(model, sa.NonlinearObserver(model, 100.0), dt=1e-3,
                                       **scenarios.PAPER_GAINS)  # fmt: skip
        sim = sa.simulation.Simulator(ctrl, plant=plant)
        q0 = scenarios.planar_ik(0.46, 0.15)
        log = sim.run(
            1.5, q0, reference=lambda t: {"position": [0.46 + 0.05 * np.sin(3 * t), 0, 0.15]}
        )
        moving = log.t > 0.5
        errors[name] = float(np.abs(log.wrench_est[moving]).max())  # no contact: all error
    assert errors["with"] < 0.01 * errors["without"], errors
    assert errors["without"] > 0.1  # [N]: what the missing rotor inertia reads as
