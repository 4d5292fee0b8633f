"""AdmittanceController and BacksteppingLoop: the control law, its inputs and its limits."""

from __future__ import annotations

import sys
import threading

import numpy as np
import pinocchio as pin
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios


def planar_controller(robot, observer=None):
    obs = observer or sa.NonlinearObserver(robot, 100.0)
    return sa.AdmittanceController(robot, obs, dt=1e-3, **scenarios.PAPER_GAINS)


def test_inner_loop_commands_the_backstepping_task_acceleration(planar):
    # eq. (14) with d̂ = 0 gives q̈ = J⁻¹(α̇1 − J̇x̂2 − k2 ẑ2): check J q̈ + J̇ q̇ against it
    rng = np.random.default_rng(11)
    k1, k2 = 200.0, 150.0
    loop = sa.backstepping.BacksteppingLoop(planar, k1, k2)
    for _ in range(20):
        q = scenarios.planar_ik(0.46, 0.15) + rng.normal(0, 0.2, 2)
        v = rng.normal(0, 1, 2)
        st = planar.compute(q, v)
        z1, xc_dot, xc_ddot = rng.normal(0, 0.01, 2), rng.normal(0, 0.1, 2), rng.normal(0, 1, 2)
        u, qdd = loop.torque(st, np.zeros(2), z1, xc_dot, xc_ddot)
        np.testing.assert_allclose(
            sa.dynamics.RobotDynamics(planar).forward_dynamics(q, v, u), qdd, atol=1e-9
        )
        alpha_dot = xc_ddot - k1 * (st.J @ v - xc_dot)
        z2 = st.J @ v - (xc_dot - k1 * z1)
        sigma_min = np.linalg.svd(st.J, compute_uv=False).min()
        target = alpha_dot - k2 * z2
        # damped least squares: |J J⁺ r − r| <= (λ/σ_min)² |r|
        bias = 2 * planar.pinv_damping**2 / sigma_min**2 * np.linalg.norm(target)
        np.testing.assert_allclose(st.J @ qdd + st.Jdot_v, target, atol=bias)


def test_disturbance_compensation_cancels_a_known_wrench(planar):
    q, v = scenarios.planar_ik(0.46, 0.15), np.array([0.3, -0.2])
    st = planar.compute(q, v)
    loop = sa.backstepping.BacksteppingLoop(planar, 200.0, 200.0)
    f = np.array([7.0, -3.0])  # world x, z [N]
    d = np.linalg.solve(st.M, st.J.T @ f)  # what a perfect observer would report
    u0, qdd0 = loop.torque(st, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
    u1, _ = loop.torque(st, d, np.zeros(2), np.zeros(2), np.zeros(2))
    wrench = np.array([f[0], 0, f[1], 0, 0, 0])
    np.testing.assert_allclose(
        sa.dynamics.RobotDynamics(planar).forward_dynamics(q, v, u1, wrench), qdd0, atol=1e-9
    )


def test_null_space_term_leaves_the_task_alone(panda):
    q = scenarios.PANDA_Q0 + 0.3
    v = np.linspace(-0.3, 0.3, 7)
    st = panda.compute(q, v)
    args = (st, np.zeros(7), np.full(6, 1e-3), np.zeros(6), np.zeros(6))
    free = sa.backstepping.BacksteppingLoop(
        panda, 100.0, 100.0, null_stiffness=0.0, null_damping=0.0
    )
    held = sa.backstepping.BacksteppingLoop(
        panda, 100.0, 100.0, null_stiffness=50.0, null_damping=20.0
    )
    held.set_posture(scenarios.PANDA_Q0)
    _, qdd_free = free.torque(*args)
    _, qdd_held = held.torque(*args)
    assert np.abs(qdd_held - qdd_free).max() > 0.1  # the posture term acts [rad/s^2]
    sigma_min = np.linalg.svd(st.J, compute_uv=False).min()
    tol = 10 * panda.pinv_damping**2 / sigma_min**2 * np.abs(qdd_held - qdd_free).max()
    np.testing.assert_allclose(
        st.J @ qdd_held, st.J @ qdd_free, atol=tol
    )  # ...only in the null space


def test_reference_moves_the_end_effector(planar):
    ctrl = planar_controller(planar)
    sim = sa.simulation.Simulator(ctrl)
    target = np.array([0.44, 0.0, 0.17])
    log = sim.run(0.8, scenarios.planar_ik(0.46, 0.15), reference=lambda t: {"position": target})
    np.testing.assert_allclose(log.position[-1], target, atol=1e-5)  # [m]
    np.testing.assert_allclose(log.wrench_est[-1], 0.0, atol=1e-3)  # no phantom force [N]


def test_rotation_reference_with_se3(panda):
    ctrl = scenarios.panda_controller(panda)
    sim = sa.simulation.Simulator(ctrl)
    start = sa.dynamics.RobotDynamics(panda).ee_pose(scenarios.PANDA_Q0)
    turned = pin.SE3(pin.exp3(np.array([0.0, 0.0, 0.05])) @ start.rotation, start.translation)
    log = sim.run(0.8, scenarios.PANDA_Q0, reference=lambda t: {"position": turned})
    err = pin.log3(log.rotation[-1] @ turned.rotation.T)
    assert np.linalg.norm(err) < 1e-4  # [rad]


def test_controller_state_is_not_aliased(planar):
    ctrl = planar_controller(planar)
    q = scenarios.planar_ik(0.46, 0.15)
    tau0 = ctrl.reset(q)
    with pytest.raises(ValueError):
        tau0[0] = 0.0  # read-only
    ref = np.array([0.46, 0.0, 0.16])
    ctrl.set_reference(position=ref)
    ref[2] = 9.0
    assert ctrl.target.position[2] == pytest.approx(0.16)


def test_controller_errors(planar, panda):
    with pytest.raises(sa.exceptions.NotResetError, match="reset"):
        planar_controller(planar).step([0.0, 0.0])
    for compiled in (True, False):  # a whole pose before reset too (reset would drop it)
        fresh = scenarios.paper_controller(planar, compiled=compiled)
        with pytest.raises(sa.exceptions.NotResetError, match="reset"):
            fresh.set_reference(position=[0.46, 0.0, 0.15], rotation=np.eye(3))
    with pytest.raises(sa.exceptions.ModelMismatchError, match="different RobotModel"):
        sa.AdmittanceController(
            planar, sa.NonlinearObserver(planar.copy(), 100.0), dt=1e-3, **scenarios.PAPER_GAINS
        )
    ctrl = planar_controller(planar)
    ctrl.reset(scenarios.planar_ik(0.46, 0.15))
    with pytest.raises(sa.exceptions.ShapeError):
        ctrl.set_reference(velocity=[0.0, 0.0, 0.0])
    with pytest.raises(sa.exceptions.ParameterError, match="rotation"):
        ctrl.set_reference(rotation=2 * np.eye(3))


def test_torque_limits_clip_and_the_observer_still_converges(planar):
    q0 = scenarios.planar_ik(0.46, 0.15)
    free = planar_controller(planar)
    log_free = sa.simulation.Simulator(free, sa.simulation.StepForce([10, 0, 10], 0.2)).run(0.6, q0)
    peak = np.abs(log_free.tau).max(axis=0)
    limits = 0.9 * peak  # tighter than what the unlimited controller used
    obs = sa.NonlinearObserver(planar, 100.0)
    ctrl = sa.AdmittanceController(
        planar, obs, dt=1e-3, torque_limits=limits, **scenarios.PAPER_GAINS
    )
    log = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([10, 0, 10], 0.2)).run(1.0, q0)
    assert np.all(np.abs(log.tau) <= limits + 1e-12)
    assert np.any(np.isclose(np.abs(log.tau), limits)), "the limits never bit"
    np.testing.assert_allclose(log.wrench_est[-1], [10.0, 10.0], rtol=0.01)
    with pytest.raises(sa.exceptions.ParameterError):
        sa.AdmittanceController(planar, sa.NonlinearObserver(planar, 100.0), dt=1e-3,
                                torque_limits="max", **scenarios.PAPER_GAINS)  # fmt: skip
    urdf = sa.AdmittanceController(planar, sa.NonlinearObserver(planar, 100.0), dt=1e-3,
                                   torque_limits="urdf", **scenarios.PAPER_GAINS)  # fmt: skip
    np.testing.assert_array_equal(urdf.torque_limits, planar.effort_limits)


def test_near_singular_start_warns(planar):
    ctrl = planar_controller(planar)
    with pytest.warns(sa.exceptions.SingularityWarning, match="near-singular"):
        ctrl.reset([0.0, 0.0])  # arm stretched out along x
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        planar_controller(planar).reset(scenarios.planar_ik(0.46, 0.15))  # no warning


def test_estimate_diagnostics(planar):
    log = sa.simulation.Simulator(
        planar_controller(planar), sa.simulation.StepForce([4.0, 0, 0], 0.05)
    ).run(0.6, scenarios.planar_ik(0.46, 0.15))
    ctrl = planar_controller(planar)
    ctrl.reset(log.q[0])
    for q in log.q[1:]:
        ctrl.step(q)
    est = ctrl.estimate
    assert est.wrench_error([4.0, 0.0]) < 0.04  # [N]
    assert est.velocity_error(log.v[-1]) == pytest.approx(np.linalg.norm(est.velocity - log.v[-1]))


def test_controllers_sharing_one_robot_model_in_two_threads_match_a_solo_run(panda):
    # A RobotModel is a description; every observer owns its Pinocchio data. Before that,
    # two threads on one model gave torques wrong by up to 1157 N·m.
    qs = scenarios.panda_push().run(0.3).q_measured

    def replay(ctrl, out):
        out.append(ctrl.reset(qs[0]).copy())
        for q in qs[1:]:
            out.append(ctrl.step(q).copy())

    solo: list = []
    replay(scenarios.panda_controller(panda), solo)
    runs: list[list] = [[], []]
    threads = [
        threading.Thread(target=replay, args=(scenarios.panda_controller(panda), r)) for r in runs
    ]
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as the interpreter allows
    try:
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    finally:
        sys.setswitchinterval(interval)
    for run in runs:
        np.testing.assert_array_equal(np.array(run), np.array(solo))  # bit for bit


def one_joint_arm():
    """The paper's arm with its elbow locked at -1.27 rad: one joint, task axis x."""
    return sa.RobotModel.from_urdf(
        sa.planar_2dof_urdf(), "ee", axes=("x",), locked_joints=["joint2"],
        locked_configuration=[0.0, -1.27],
    )  # fmt: skip


def test_every_axis_subset_runs_on_the_panda(panda):
    # a task with one axis crashed in reset() (a 1 x n solve returned a 1-D array)
    import itertools

    for n in range(1, 7):
        for axes in itertools.combinations(sa.AXIS_NAMES, n):
            ctrl = scenarios.panda_controller(panda.with_axes(axes))
            tau = ctrl.reset(scenarios.PANDA_Q0)
            for _ in range(3):
                tau = ctrl.step(scenarios.PANDA_Q0 + 1e-4)
            assert tau.shape == (7,) and np.all(np.isfinite(tau)), axes
            assert ctrl.estimate.wrench.shape == (n,)


def test_one_axis_task_yields_force_over_stiffness(panda):
    robot = panda.with_axes(("z",))
    ctrl = scenarios.panda_controller(robot)
    # 1.5 s: the force step raises the damping for about 0.7 s (ContactStability)
    log = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([0.0, 0.0, 10.0], time=0.1)).run(
        1.5, scenarios.PANDA_Q0
    )
    assert log.wrench_est[-1, 0] == pytest.approx(10.0, rel=0.02)  # [N]
    assert log.displacement[-1, 0] == pytest.approx(10.0 / 1000.0, rel=0.02)  # F/K [m]


def test_one_joint_robot_yields_force_over_stiffness():
    robot = one_joint_arm()
    assert robot.nv == 1
    ctrl = sa.AdmittanceController(
        robot, sa.NonlinearObserver(robot, 100.0), dt=1e-3, **scenarios.PAPER_GAINS
    )
    log = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([5.0, 0.0, 0.0], time=0.1)).run(
        1.0, [0.95]
    )
    assert log.wrench_est[-1, 0] == pytest.approx(5.0, rel=0.01)  # [N]
    assert log.displacement[-1, 0] == pytest.approx(5.0 / 1000.0, rel=0.01)  # [m]
    dyn = sa.dynamics.RobotDynamics(robot)
    assert dyn.frame_jacobian([0.95]).shape == (6, 1)
    assert dyn.jacobian([0.95]).shape == (1, 1)


def test_torque_safety_is_on_by_default_and_reported(planar):
    ctrl = planar_controller(planar)
    np.testing.assert_array_equal(ctrl.torque_limits, planar.effort_limits)  # URDF: 200 N·m
    np.testing.assert_array_equal(ctrl.torque_rate_limit, [1000.0, 1000.0])  # [N·m/s]
    q0 = scenarios.planar_ik(0.46, 0.15)
    ctrl.reset(q0)
    tau0 = ctrl.step(q0).copy()  # (at rest: a first step that moved would be a takeover)
    assert ctrl.status == sa.Status(0)
    tau1 = ctrl.step(q0 + 0.003)  # a 3 mrad jump asks for a large torque change
    assert ctrl.status & sa.Status.RATE_LIMITED
    np.testing.assert_allclose(np.abs(tau1 - tau0).max(), 1000.0 * 1e-3, rtol=1e-12)
    off = sa.AdmittanceController(
        planar, sa.NonlinearObserver(planar, 100.0), dt=1e-3, torque_limits=None,
        torque_rate_limit=None, **scenarios.PAPER_GAINS,
    )  # fmt: skip
    assert off.torque_limits is None and off.torque_rate_limit is None


def test_a_reference_step_is_shaped_not_a_torque_step(planar):
    # the tutorial's 5 cm step gave 705 N·m on an arm with 200 N·m effort limits
    ctrl = planar_controller(planar)
    target = np.array([0.51, 0.0, 0.15])
    log = sa.simulation.Simulator(ctrl).run(0.8, scenarios.planar_ik(0.46, 0.15),
                                 reference=lambda t: {"position": target})  # fmt: skip
    assert np.abs(log.tau).max() < 0.1 * planar.effort_limits.min()  # [N·m]
    np.testing.assert_allclose(log.position[-1], target, atol=1e-5)  # [m]
    speed = np.linalg.norm(np.diff(log.reference_position, axis=0), axis=1) / 1e-3
    assert speed.max() <= sa.ReferenceLimits().velocity * (1 + 1e-9)  # [m/s]
    assert np.abs(log.wrench_est).max() < 1.0  # no phantom force [N]


def test_a_smooth_path_within_the_limits_passes_unshaped(planar):
    # the measurement stays at q0 while the reference moves: the estimate reads the lag as
    # a force (21 N at the end) and collision detection would stop the motion; it is off
    obs = sa.NonlinearObserver(planar, 100.0)
    ctrl = sa.AdmittanceController(planar, obs, dt=1e-3, collision_thresholds=None,
                                   **scenarios.PAPER_GAINS)  # fmt: skip
    q0 = scenarios.planar_ik(0.46, 0.15)
    ctrl.reset(q0)
    p0 = ctrl.reference.position.copy()
    for k in range(1, 200):
        s = k / 200
        ctrl.set_reference(position=p0 + [0.01 * s * s, 0, 0], velocity=[0.02 * s / 0.2, 0])
        ctrl.step(q0)
        assert not ctrl.status & sa.Status.REFERENCE_SATURATED
        assert ctrl.landed  # followed exactly: the reference is the target


@pytest.mark.parametrize("glitch", [0.01, 1.0, 2 * np.pi])  # [rad]; the last is a wrap-around
def test_an_encoder_glitch_is_rejected_and_predicted_through(planar, glitch):
    # before supervision, +0.01 rad gave 256 N·m and a 33 N phantom force; 2 pi gave NaN
    ctrl = planar_controller(planar)
    q0 = scenarios.planar_ik(0.46, 0.15)
    tau0 = ctrl.reset(q0).copy()
    taus, flags = [], []
    for k in range(100):
        taus.append(ctrl.step(q0 + (glitch if k == 50 else 0.0)))
        flags.append(ctrl.status)
        assert np.abs(ctrl.estimate.wrench).max() < 1e-6  # no phantom force [N]
    assert flags[50] & sa.Status.SAMPLE_REJECTED
    assert not any(f & sa.Status.SAMPLE_REJECTED for i, f in enumerate(flags) if i != 50)
    np.testing.assert_allclose(np.array(taus), np.tile(tau0, (100, 1)), atol=1e-6)  # [N·m]


def test_repeated_rejections_fault_until_reset(planar):
    ctrl = planar_controller(planar)
    q0 = scenarios.planar_ik(0.46, 0.15)
    ctrl.reset(q0)
    for _ in range(10):
        ctrl.step(q0)
    held = ctrl.tau.copy()
    for k in range(ctrl.supervisor.max_rejections):
        tau = ctrl.step(q0 + 0.5)  # the encoder is stuck far away
        assert not ctrl.faulted if k < ctrl.supervisor.max_rejections - 1 else ctrl.faulted
    assert ctrl.status & sa.Status.FAULT
    # the controlled stop of an arm at rest: the torque that held it, gravity at q0 [N·m]
    gravity = planar.compute(q0, np.zeros(2)).nle
    np.testing.assert_allclose(tau, held, atol=1e-6)
    np.testing.assert_allclose(tau, gravity, atol=1e-6)
    assert ctrl.stopped
    held, e_before = tau.copy(), ctrl.admittance.displacement.copy()
    for _ in range(20):  # whatever comes now: the same torque, no admittance motion
        tau = ctrl.step(q0 + 0.01)
        np.testing.assert_allclose(tau, held, atol=1e-9)
    np.testing.assert_array_equal(ctrl.admittance.displacement, e_before)
    ctrl.reset(q0)
    assert not ctrl.faulted and ctrl.status == sa.Status(0)
    ctrl.step(q0)
    assert not ctrl.status & sa.Status.SAMPLE_REJECTED


def test_no_sample_is_rejected_in_normal_runs(planar):
    log = scenarios.paper_2dof("proposed").run()
    assert not log.flagged(sa.Status.SAMPLE_REJECTED).any()
    ctrl = scenarios.default_controller(planar)
    q0, bits20 = scenarios.planar_ik(0.46, 0.15), 2 * np.pi / 2**20
    demo = scenarios.contact_demo(
        ctrl, q0, duration=3.0, encoder_noise=1e-5, encoder_resolution=bits20
    )
    log = demo.run()
    assert not log.flagged(sa.Status.SAMPLE_REJECTED).any()
    assert log.status_counts().get("fault", 0) == 0


def test_parameter_sanity_warnings_and_errors(planar):
    gains = dict(scenarios.PAPER_GAINS)
    with pytest.warns(sa.exceptions.ParameterWarning, match="k1 has an eigenvalue 0.4"):
        sa.backstepping.BacksteppingLoop(planar, 0.4, 200.0)  # Theorem 2 needs k1 > 1/2
    with pytest.warns(sa.exceptions.ParameterWarning, match="k2 has an eigenvalue 1"):
        sa.backstepping.BacksteppingLoop(planar, 200.0, 1.0)  # ... and k2 > 1
    with pytest.warns(sa.exceptions.ParameterWarning, match="bandwidth x dt = 0.50"):
        sa.AdmittanceController(planar, sa.NonlinearObserver(planar, 500.0), dt=1e-3, **gains)
    with pytest.warns(sa.exceptions.ParameterWarning, match="inner-loop gain x dt = 0.40"):
        sa.AdmittanceController(planar, sa.NonlinearObserver(planar, 100.0), dt=2e-3, **gains)
    # the ESMO with a thin boundary layer took 200,000 sub-steps (2 s) per 1 ms step
    with pytest.raises(sa.exceptions.ParameterError, match=r"eps must be at least about 2\.0e-05"):
        sa.AdmittanceController(
            planar,
            sa.observers.ExtendedSlidingModeObserver(planar, 100.0, eps=1e-7),
            dt=1e-3,
            **gains,
        )


def test_one_observer_cannot_drive_two_controllers(planar):
    obs = sa.NonlinearObserver(planar, 100.0)
    first = sa.AdmittanceController(planar, obs, dt=1e-3, **scenarios.PAPER_GAINS)
    with pytest.raises(sa.exceptions.OwnershipError, match="another controller"):
        sa.AdmittanceController(planar, obs, dt=1e-3, **scenarios.PAPER_GAINS)
    del first  # once its controller is gone, the observer may serve another
    import gc

    gc.collect()
    sa.AdmittanceController(planar, obs, dt=1e-3, **scenarios.PAPER_GAINS)


def test_a_reference_out_of_reach_saturates_at_the_boundary(planar):
    # before: diverged after 10 ms (no torque limits) / 0.56 s (caught as divergence)
    ctrl = planar_controller(planar)
    target = [0.8, 0.0, 0.15]  # the arm reaches 0.6 m
    log = sa.simulation.Simulator(ctrl).run(1.5, scenarios.planar_ik(0.46, 0.15),
                                 reference=lambda t: {"position": target})  # fmt: skip
    reach = np.linalg.norm(log.position[-200:][:, [0, 2]], axis=1)
    assert np.all(np.abs(reach - 0.6) < 2e-3)  # at rest on the boundary [m]
    assert np.abs(log.tau).max() < 0.1 * planar.effort_limits.min()  # [N·m]
    assert log.flagged(sa.Status.REFERENCE_SATURATED)[-1]
    assert log.flagged(sa.Status.NEAR_SINGULAR)[-1]


def test_passing_near_the_stretched_pose_stays_bounded(planar):
    # before: 3.6 kN·m and the elbow spun through 43 rad
    ctrl = planar_controller(planar)
    target = [0.599, 0.0, 0.0]
    log = sa.simulation.Simulator(ctrl).run(1.5, scenarios.planar_ik(0.46, 0.15),
                                 reference=lambda t: {"position": target})  # fmt: skip
    assert np.abs(log.tau).max() < 0.1 * planar.effort_limits.min()  # [N·m]
    assert np.all(log.q[:, 1] < 0.15)  # the elbow does not flip over [rad]
    assert np.linalg.norm(log.position[-1] - target) < 0.01  # close to it [m]
    assert log.flagged(sa.Status.NEAR_SINGULAR).any()


def test_joints_stay_inside_their_limits_with_a_margin(panda):
    # hand guiding about z (no stiffness, 1 N·m·s/rad of damping) under a 1 N·m twist turns
    # the hand at 1 rad/s until the last joint (limit -2.897 rad) reaches its limit
    ctrl = scenarios.hand_guiding_controller(panda, "rz")
    twist = sa.simulation.StepForce([0, 0, 0, 0, 0, 1.0], time=0.1)  # moment about world z [N·m]
    # the joint stops at 6.1 s (the twist's step raised the damping for its first 0.7 s) and
    # holds 0.05 rad from its limit while the twist goes on (before: past 5.3 s the
    # held-back reference, the guard and the saturated wrist started an oscillation the
    # divergence monitor stopped at 5.6 s)
    log = sa.simulation.Simulator(ctrl, twist).run(8.5, scenarios.PANDA_Q0)
    margin = np.minimum(log.q - panda.lower_limits, panda.upper_limits - log.q).min()
    assert margin > 0.5 * 0.05  # never closer than half the 0.05 rad margin [rad]
    assert log.flagged(sa.Status.JOINT_LIMIT).any()
    assert np.all(np.abs(log.tau) <= panda.effort_limits)
    assert np.abs(log.v[-2000:, 6]).max() < 0.05  # the last joint stays stopped [rad/s]
    assert log.damping_scale[-1] == 1.0


@pytest.mark.parametrize("axis", [[0.0, 0.0, 1.0], [0.3, -0.2, 1.0]])
def test_a_large_rotation_is_shaped_stably_onto_its_target(axis):
    # before: turning the reference 2.5 rad about z, the shaper's per-axis steps did not
    # commute with the rotation error; its x, y components grew from rounding (1e-19) to
    # 6e-4 rad in 0.2 s and the Panda reference diverged (stopped by the monitor at 1.15 s)
    from sensorless_admittance import reference as shaping

    task = sa.task.TaskSpace(("x", "y", "z", "rx", "ry", "rz"))
    limits = sa.ReferenceLimits()
    params, rs, _, _ = shaping.reference_views(np.zeros(4096), np.zeros(64, np.int64), 0, 0, 6)
    for value, view in zip(
        shaping.reference_params(task, limits, 1e-3, 0.03, 0.0), params, strict=True
    ):
        view[...] = value
    task_params, task_work = task.records()
    r0 = pin.exp3(np.array([2.9, 0.4, -0.3]))  # rounding seeds every component
    axis = np.asarray(axis) / np.linalg.norm(axis)
    rs.ref.rot[:], rs.target.rot[:] = r0, pin.exp3(2.5 * axis) @ r0
    rs.ids[:] = (1, 2, 0, 2)  # the reference is not the target
    previous, remaining = r0, np.inf
    for _ in range(4000):
        shaping.shape(params, rs, task_params, task_work, 1.0)
        ref = rs.ref.rot.copy()
        error = pin.log3(rs.target.rot @ ref.T)  # still to turn [rad]
        assert np.linalg.norm(error) <= remaining + 1e-12  # never turns away from it
        remaining = np.linalg.norm(error)
        if axis[0] == 0.0:  # about z: exactly about z, x and y stay at rounding level
            assert np.abs(pin.log3(ref @ r0.T)[:2]).max() < 1e-9  # [rad]
        omega = pin.log3(ref @ previous.T) / 1e-3  # [rad/s]
        assert np.linalg.norm(omega) <= np.sqrt(3) * limits.angular_velocity * (1 + 1e-9)
        previous = ref
    assert rs.ids[0] == rs.ids[1] and np.array_equal(rs.ref.rot, rs.target.rot)  # landed
