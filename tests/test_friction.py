"""Joint friction and payload in the model: values, the dynamics, the closed loop."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios

GAZ_PHI1 = [0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489]  # [N·m]
GAZ_PHI2 = [5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336]  # [s/rad]
GAZ_PHI3 = [0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526]  # [rad/s]


def test_viscous_coulomb_against_hand_computed_values():
    f = sa.friction.ViscousCoulomb(viscous=[0.5, 0.0], coulomb=[0.3, 1.0], offset=[0.1, 0.0],
                          velocity_scale=0.02)  # fmt: skip
    # joint 1 at 0.01 rad/s: 0.5 * 0.01 + 0.3 * tanh(0.5) + 0.1 = 0.2436351472 N·m
    # joint 2 at -1 rad/s: 1.0 * tanh(-50), -1 to double precision
    np.testing.assert_allclose(f.torque(np.array([0.01, -1.0])), [0.2436351472, -1.0], atol=1e-10)
    np.testing.assert_array_equal(f.torque(np.zeros(2)), [0.1, 0.0])  # the offset at rest


def test_sigmoid_friction_is_gaz_et_al_and_zero_at_rest():
    f = sa.friction.panda_friction()
    np.testing.assert_array_equal(f.phi1, GAZ_PHI1)
    np.testing.assert_array_equal(f.phi2, GAZ_PHI2)
    np.testing.assert_array_equal(f.phi3, GAZ_PHI3)
    v = np.zeros(7)
    np.testing.assert_allclose(f.torque(v), 0.0, atol=1e-15)
    # joint 1 at +0.5 and -0.2 rad/s, by hand:
    # 0.54615 / (1 + exp(-5.1181 (0.5 + 0.039533))) - 0.54615 / (1 + exp(-5.1181 * 0.039533))
    v[0] = 0.5
    assert f.torque(v)[0] == pytest.approx(0.2130757587, abs=1e-9)
    v[0] = -0.2
    assert f.torque(v)[0] == pytest.approx(-0.1337635398, abs=1e-9)
    # fast: saturates at phi1 minus the value at rest (both directions)
    fast = f.torque(np.full(7, 5.0)) - f.torque(np.full(7, -5.0))
    np.testing.assert_allclose(fast, GAZ_PHI1, rtol=1e-3)


@pytest.mark.parametrize(
    "friction",
    [
        sa.friction.ViscousCoulomb(0.3, 0.5, 0.05, velocity_scale=0.05, nv=7),
        sa.friction.panda_friction(),
    ],
    ids=["viscous_coulomb", "sigmoid"],
)
def test_friction_derivative_and_round_trip(friction):
    v = np.linspace(-1.0, 1.0, 7)
    h = 1e-6
    fd = (friction.torque(v + h) - friction.torque(v - h)) / (2 * h)
    np.testing.assert_allclose(friction.derivative(v), fd, rtol=1e-6, atol=1e-8)
    again = sa.friction.friction_from_dict(friction.to_dict())
    assert again == friction
    np.testing.assert_array_equal(again.torque(v), friction.torque(v))


def test_friction_errors():
    with pytest.raises(sa.exceptions.ParameterError):
        sa.friction.ViscousCoulomb(viscous=-1.0, nv=2)  # friction does not push
    with pytest.raises(sa.exceptions.ParameterError):
        sa.friction.ViscousCoulomb(viscous=0.1)  # how many joints?
    with pytest.raises(sa.exceptions.ShapeError):
        sa.friction.ViscousCoulomb(viscous=[0.1, 0.2], coulomb=[0.1, 0.2, 0.3])
    with pytest.raises(sa.exceptions.ParameterError):
        sa.friction.ViscousCoulomb(coulomb=0.1, velocity_scale=0.0, nv=2)
    with pytest.raises(sa.exceptions.ParameterError):
        sa.friction.friction_from_dict({"model": "lugre"})


def test_a_robot_carries_its_friction(panda, planar):
    rough = panda.with_friction(sa.friction.panda_friction())
    assert rough.friction == sa.friction.panda_friction() and panda.friction is None
    assert rough.with_axes(("z",)).friction == rough.friction  # kept by every copy
    assert rough.singularity_threshold == panda.singularity_threshold
    with pytest.raises(sa.exceptions.ShapeError):
        planar.with_friction(sa.friction.panda_friction())
    q, v = scenarios.PANDA_Q0, np.linspace(-0.5, 0.5, 7)
    tau_f = sa.friction.panda_friction().torque(v)
    # the model term everywhere: the step's state, the single quantity, the plant
    np.testing.assert_allclose(rough.compute(q, v).nle, panda.compute(q, v).nle + tau_f,
                               atol=1e-12)  # fmt: skip
    dyn, plain = rough.dynamics(), panda.dynamics()
    np.testing.assert_allclose(dyn.nonlinear_effects(q, v),
                               plain.nonlinear_effects(q, v) + tau_f, atol=1e-12)  # fmt: skip
    tau = np.full(7, 2.0)
    np.testing.assert_allclose(dyn.forward_dynamics(q, v, tau),
                               plain.forward_dynamics(q, v, tau - tau_f), atol=1e-9)  # fmt: skip
    np.testing.assert_allclose(sa.simulation.Plant(rough).acceleration(0.0, q, v, tau),
                               plain.forward_dynamics(q, v, tau - tau_f), atol=1e-9)  # fmt: skip
    np.testing.assert_allclose(dyn.momentum_terms(q, v), plain.momentum_terms(q, v) - tau_f,
                               atol=1e-12)  # fmt: skip


def test_a_payload_weighs_its_mass_at_its_centre_of_mass(panda):
    mass, com = 0.5, np.array([0.02, -0.01, 0.1])  # in the TCP frame [kg, m]
    loaded = panda.with_payload(mass, com)
    q = scenarios.PANDA_Q0 + 0.1
    # closed form: G_payload - G = J_p^T (m g e_z), J_p the Jacobian of the payload's point
    st = panda.compute(q, np.zeros(7))
    r = st.rotation @ com  # TCP to the centre of mass, world axes
    J6 = panda.dynamics().frame_jacobian(q)
    J_p = J6[:3] - pin.skew(r) @ J6[3:]
    expected = J_p.T @ np.array([0.0, 0.0, mass * 9.81])
    np.testing.assert_allclose(loaded.gravity(q) - panda.gravity(q), expected, atol=1e-10)
    # the same payload on the hand's parent frame, expressed there, is the same model
    hand = panda.model.frames[panda.ee_frame_id]
    parent = panda.model.frames[hand.parentFrame]
    in_parent = parent.placement.inverse() * hand.placement  # both placements in the joint
    via_parent = panda.with_payload(mass, in_parent.act(com), frame=parent.name)
    np.testing.assert_allclose(via_parent.gravity(q), loaded.gravity(q), atol=1e-10)
    # an inertia adds to M, not to G
    spun = panda.with_payload(mass, com, inertia=np.diag([0.01, 0.02, 0.03]))
    np.testing.assert_allclose(spun.gravity(q), loaded.gravity(q), atol=1e-12)
    assert np.linalg.norm(spun.mass_matrix(q) - loaded.mass_matrix(q)) > 1e-3
    with pytest.raises(sa.exceptions.ParameterError):
        panda.with_payload(-1.0, com)
    with pytest.raises(sa.exceptions.FrameNotFoundError):
        panda.with_payload(mass, com, frame="no_such_frame")
    with pytest.raises(sa.exceptions.ParameterError):
        panda.with_payload(mass, com, inertia=-np.eye(3))


def _free_motion_force_error(controller_robot, plant_robot, duration=2.0):
    """RMS of the force estimate in a free-motion run (the true force is zero) [N]."""
    ctrl = scenarios.panda_controller(controller_robot)
    start = controller_robot.compute(scenarios.PANDA_Q0, np.zeros(7)).position

    def reference(t):
        w = 2 * np.pi * 0.5  # a 0.5 Hz circle of 5 cm radius in the x-y plane
        s = 1.0 - np.exp(-t / 0.2)  # faded in
        return {
            "position": start + s * 0.05 * np.array([np.sin(w * t), 1.0 - np.cos(w * t), 0.0]),
        }

    log = sa.simulation.Simulator(ctrl, plant=plant_robot).run(duration, scenarios.PANDA_Q0,
                                                    reference=reference)  # fmt: skip
    tail = log.t > 0.5
    return float(np.sqrt(np.mean(np.sum(log.wrench_est[tail, :3] ** 2, axis=1))))


def test_a_model_with_the_plant_friction_removes_its_force_error(panda):
    rough = panda.with_friction(sa.friction.panda_friction())
    blind = _free_motion_force_error(panda, rough)
    told = _free_motion_force_error(rough, rough)
    ideal = _free_motion_force_error(panda, panda)
    # measured: 2.19 N RMS when the controller does not know the friction, 0.030 N when it
    # does, 0.026 N for an arm without friction (the estimate's lag while moving)
    assert blind > 1.0  # [N] the friction shows up as a contact force
    assert told < 0.05  # [N]
    assert told < 1.5 * ideal  # what is left is the observer's own error, not friction


def test_tare_zeroes_an_unknown_payload_and_a_push_still_reads_right(panda):
    # an unknown 0.5 kg payload reads as a 4.9 N push down and the hand sags 4.9 mm
    plant = sa.simulation.Plant(panda.with_payload(0.5, [0.0, 0.0, 0.1]))
    ctrl = scenarios.panda_controller(panda)
    q, v = scenarios.PANDA_Q0.copy(), np.zeros(7)
    tau = ctrl.reset(q)
    home = ctrl.reference.position.copy()

    def run(seconds, push=0.0):
        nonlocal q, v, tau
        plant.environment = sa.simulation.StepForce([0.0, 0.0, push], time=0.0)
        for _ in range(int(seconds / 1e-3)):
            q, v = plant.integrate(0.0, q, v, tau, 1e-4, 10)
            tau = ctrl.step(q)

    run(1.0)
    assert ctrl.wrench[2] == pytest.approx(-0.5 * 9.81, abs=0.02)  # [N]
    assert ctrl.estimate.state.position[2] - home[2] == pytest.approx(-4.9e-3, abs=2e-4)  # [m]
    bias = ctrl.tare()
    assert np.linalg.norm(bias) > 0.5 and np.array_equal(ctrl.tare_torque, bias)  # [N·m]
    run(1.0)
    assert np.abs(ctrl.wrench).max() < 0.05  # [N] the payload no longer reads as a force
    np.testing.assert_allclose(ctrl.estimate.state.position, home, atol=2e-4)  # back [m]
    run(1.0, push=-10.0)
    assert ctrl.wrench[2] == pytest.approx(-10.0, abs=0.2)  # a push still reads right [N]
    ctrl.untare()
    assert ctrl.tare_torque is None
    v = np.full(7, 0.3)  # knocked: moving at 0.3 rad/s, no tare
    run(0.02)
    assert np.abs(ctrl.estimate.velocity).max() > 0.01
    with pytest.raises(sa.exceptions.NotAtRestError):
        ctrl.tare()
    with pytest.raises(sa.exceptions.NotResetError):
        scenarios.panda_controller(panda).tare()


def test_dry_friction_holds_a_joint_below_its_static_level_and_slides_above(panda):
    dry = sa.friction.DryFriction(static=0.3, coulomb=0.2, nv=7)
    plant = sa.simulation.Plant(panda.with_friction(dry))
    q0 = scenarios.PANDA_Q0.copy()

    def push_first_joint(extra, seconds=0.5):
        q, v = q0.copy(), np.zeros(7)
        for _ in range(int(seconds / 1e-3)):
            tau = panda.gravity(q)
            tau[0] += extra
            q, v = plant.integrate(0.0, q, v, tau, 1e-4, 10)
        return q, v

    q, v = push_first_joint(0.29)  # below the 0.3 N·m static level: it holds
    assert np.abs(q - q0).max() < 1e-9 and np.abs(v).max() < 1e-9
    q, v = push_first_joint(0.4)  # above: it slides against the 0.2 N·m Coulomb level
    assert v[0] > 0.01
    # sliding, joint 1 alone moves: M11 q̈1 ≈ 0.4 − 0.2 at the start (the others held)
    M11 = panda.mass_matrix(q0)[0, 0]
    a0 = plant.acceleration(0.0, q0, np.array([1e-2, 0, 0, 0, 0, 0, 0]), panda.gravity(q0)
                            + np.array([0.4, 0, 0, 0, 0, 0, 0]))  # fmt: skip
    assert a0[0] == pytest.approx((0.4 - 0.2) / M11, rel=1e-3)
    assert sa.friction.friction_from_dict(dry.to_dict()) == dry
    # as a model term it is smooth: the most a function of the velocity can say
    np.testing.assert_allclose(dry.torque(np.array([1.0] * 7)), 0.2, rtol=1e-6)


def test_scaled_masses_scale_gravity_and_inertia(panda):
    heavy = panda.with_scaled_masses(1.1)
    q = scenarios.PANDA_Q0
    np.testing.assert_allclose(heavy.gravity(q), 1.1 * panda.gravity(q), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(heavy.mass_matrix(q), 1.1 * panda.mass_matrix(q), rtol=1e-12)
    with pytest.raises(sa.exceptions.ParameterError):
        panda.with_scaled_masses(0.0)


@pytest.mark.parametrize("observer", sa.available_observers())
def test_set_payload_takes_the_weight_off_the_estimate_without_a_torque_bump(panda, observer):
    com = [0.0, 0.0, 0.1]
    plant = sa.simulation.Plant(panda.with_payload(0.5, com))
    ctrl = scenarios.panda_controller(panda, observer)
    q, v = scenarios.PANDA_Q0.copy(), np.zeros(7)
    tau = ctrl.reset(q)
    taus = []
    for k in range(1500):
        if k == 1000:  # at rest, the payload read as a 4.9 N push: now the model has it
            assert ctrl.wrench[2] == pytest.approx(-4.905, abs=0.05)
            model = ctrl.set_payload(0.5, com)
            assert ctrl.robot is model and model.gravity(q)[3] != panda.gravity(q)[3]
        q, v = plant.integrate(0.0, q, v, tau, 1e-4, 10)
        tau = ctrl.step(q)
        taus.append(tau.copy())
    jump = np.abs(np.diff(taus, axis=0))[995:1005].max()
    steady = np.abs(np.diff(taus, axis=0))[900:995].max()
    assert jump < max(10 * steady, 0.02)  # [N·m] per step: no bump at the switch
    assert np.abs(ctrl.wrench[:3]).max() < 0.05  # the weight no longer reads as a force [N]
    assert ctrl.set_payload(0.0) is panda  # removed: back to the model it was built on


def test_set_payload_after_a_tare_leaves_the_admittance_input_alone(panda):
    plant = sa.simulation.Plant(panda.with_payload(0.5, [0.0, 0.0, 0.1]))
    ctrl = scenarios.panda_controller(panda)
    q, v = scenarios.PANDA_Q0.copy(), np.zeros(7)
    tau = ctrl.reset(q)
    wrenches = []
    for k in range(1800):
        if k == 1000:
            ctrl.tare()
        if k == 1500:
            ctrl.set_payload(0.5, [0.0, 0.0, 0.1])
            assert np.abs(ctrl.tare_torque).max() < 0.02  # the model explains it now [N·m]
        q, v = plant.integrate(0.0, q, v, tau, 1e-4, 10)
        tau = ctrl.step(q)
        wrenches.append(ctrl.wrench[:3].copy())
    step = np.abs(np.diff(wrenches, axis=0))[1490:1510].max()
    assert step < 0.005  # [N per period] the admittance input does not jump at the switch
    assert np.abs(wrenches[1500:]).max() < 0.05  # [N]


def test_rebase_refuses_another_arm(panda, planar):
    obs = sa.NonlinearObserver(panda, 250.0)
    with pytest.raises(sa.exceptions.NotResetError):
        obs.rebase(panda.with_payload(1.0, [0, 0, 0.1]), np.zeros(7))
    obs.reset(scenarios.PANDA_Q0)
    with pytest.raises(sa.exceptions.ModelMismatchError):
        obs.rebase(planar, np.zeros(2))
    with pytest.raises(sa.exceptions.ModelMismatchError):
        obs.rebase(panda.with_axes(("z",)), np.zeros(7))
    est = obs.rebase(panda.with_payload(1.0, [0, 0, 0.1]), panda.gravity(scenarios.PANDA_Q0))
    # at rest under the URDF's gravity torque, the heavier model sees the missing weight
    assert est.wrench[2] == pytest.approx(9.81, abs=0.01)  # [N] pushing up, as it were
