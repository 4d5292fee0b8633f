"""Simulator and log: contact with a wall, encoder model, save/load."""

from __future__ import annotations

import numpy as np
import pytest

import sensorless_admittance as sa
from sensorless_admittance import presets


def planar_controller(robot, observer=None):
    obs = observer or sa.NonlinearObserver(robot, 100.0)
    return sa.AdmittanceController(robot, obs, dt=1e-3, **presets.PAPER_GAINS)


def test_wall_contact_settles_at_admittance_equilibrium(planar):
    # reference 5 mm inside a wall of stiffness k_w: rest where K_d (p - p_d) = F_wall
    q0 = presets.planar_ik(0.46, 0.15)
    k_wall, k_d = 5e3, presets.PAPER_GAINS["stiffness"]
    wall = sa.SpringDamperPlane([0.465, 0, 0], [-1, 0, 0], stiffness=k_wall, damping=20.0)
    # The paper's C_d = 50 N s/m limit-cycles against this wall: the observer's lag
    # (phase of omega^2/(s+omega)^2 at the contact frequency) acts as negative damping
    # of about k_w |H| sin(phase) / Omega ~ 60 N s/m. C_d = 200 N s/m is stable.
    gains = dict(presets.PAPER_GAINS, damping=200.0)
    ctrl = sa.AdmittanceController(planar, sa.NonlinearObserver(planar, 100.0), dt=1e-3, **gains)
    sim = sa.Simulator(ctrl, wall)
    log = sim.run(
        1.0, q0, reference=lambda t: {"position": [0.46 + 0.01 * min(t / 0.3, 1.0), 0, 0.15]}
    )
    # p_d = 0.47, wall at 0.465: x_rest = (k_w 0.465 + k_d 0.47) / (k_w + k_d)
    x_rest = (k_wall * 0.465 + k_d * 0.47) / (k_wall + k_d)
    assert log.position[-1, 0] == pytest.approx(x_rest, abs=1e-6)  # [m]
    f_wall = k_wall * (log.position[-1, 0] - 0.465)
    assert log.wrench[-1, 0] == pytest.approx(-f_wall, rel=1e-3)
    assert log.wrench_est[-1, 0] == pytest.approx(log.wrench[-1, 0], rel=0.01)


def test_encoder_noise_is_seeded_and_quantised(planar):
    q0 = presets.planar_ik(0.46, 0.15)
    logs = []
    for _ in range(2):
        sim = sa.Simulator(
            planar_controller(planar), encoder_noise=1e-5, encoder_resolution=1e-5, seed=4
        )
        logs.append(sim.run(0.05, q0))
    np.testing.assert_array_equal(logs[0].q_measured, logs[1].q_measured)
    steps = logs[0].q_measured / 1e-5
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert np.abs(logs[0].q_measured - logs[0].q).max() > 0


def test_log_round_trip(planar, tmp_path):
    log = sa.Simulator(planar_controller(planar), sa.StepForce([5, 0, 0], 0.01)).run(
        0.03, presets.planar_ik(0.4, 0.1)
    )
    path = log.save(tmp_path / "run.npz")
    back = sa.SimulationLog.load(path)
    assert back.axes == ("x", "z")
    for name in ("t", "q", "v", "v_est", "wrench", "wrench_est", "tau", "rotation", "step_time"):
        np.testing.assert_array_equal(getattr(back, name), getattr(log, name))
    assert back.info["observer"] == "NonlinearObserver"


def test_plant_dt_must_divide_control_period(planar):
    with pytest.raises(sa.ParameterError, match="plant_dt"):
        sa.Simulator(planar_controller(planar), plant_dt=3e-4)


def test_controller_state_is_not_aliased(planar):
    ctrl = planar_controller(planar)
    q = presets.planar_ik(0.46, 0.15)
    tau0 = ctrl.reset(q)
    with pytest.raises(ValueError):
        tau0[0] = 0.0  # read-only
    ref = np.array([0.46, 0.0, 0.16])
    ctrl.set_reference(position=ref)
    ref[2] = 9.0
    assert ctrl.reference.position[2] == pytest.approx(0.16)


def test_controller_errors(planar, panda):
    with pytest.raises(sa.SensorlessAdmittanceError, match="reset"):
        planar_controller(planar).step([0.0, 0.0])
    with pytest.raises(sa.SensorlessAdmittanceError, match="different RobotModel"):
        sa.AdmittanceController(
            planar, sa.NonlinearObserver(planar.copy(), 100.0), dt=1e-3, **presets.PAPER_GAINS
        )
    ctrl = planar_controller(planar)
    ctrl.reset(presets.planar_ik(0.46, 0.15))
    with pytest.raises(sa.ShapeError):
        ctrl.set_reference(velocity=[0.0, 0.0, 0.0])
    with pytest.raises(sa.SensorlessAdmittanceError, match="rotation"):
        ctrl.set_reference(rotation=2 * np.eye(3))


def test_torque_limits_clip_and_the_observer_still_converges(planar):
    q0 = presets.planar_ik(0.46, 0.15)
    free = planar_controller(planar)
    log_free = sa.Simulator(free, sa.StepForce([10, 0, 10], 0.2)).run(0.6, q0)
    peak = np.abs(log_free.tau).max(axis=0)
    limits = 0.9 * peak  # tighter than what the unlimited controller used
    obs = sa.NonlinearObserver(planar, 100.0)
    ctrl = sa.AdmittanceController(
        planar, obs, dt=1e-3, torque_limits=limits, **presets.PAPER_GAINS
    )
    log = sa.Simulator(ctrl, sa.StepForce([10, 0, 10], 0.2)).run(1.0, q0)
    assert np.all(np.abs(log.tau) <= limits + 1e-12)
    assert np.any(np.isclose(np.abs(log.tau), limits)), "the limits never bit"
    np.testing.assert_allclose(log.wrench_est[-1], [10.0, 10.0], rtol=0.01)
    with pytest.raises(sa.ParameterError):
        sa.AdmittanceController(planar, sa.NonlinearObserver(planar, 100.0), dt=1e-3,
                                torque_limits="max", **presets.PAPER_GAINS)  # fmt: skip
    urdf = sa.AdmittanceController(planar, sa.NonlinearObserver(planar, 100.0), dt=1e-3,
                                   torque_limits="urdf", **presets.PAPER_GAINS)  # fmt: skip
    np.testing.assert_array_equal(urdf.torque_limits, planar.effort_limits)
