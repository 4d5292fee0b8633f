"""Simulator and log: contact with a wall, encoder model, save/load."""

from __future__ import annotations

import numpy as np
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios


def planar_controller(robot, observer=None):
    obs = observer or sa.NonlinearObserver(robot, 100.0)
    return sa.AdmittanceController(robot, obs, dt=1e-3, **scenarios.PAPER_GAINS)


def test_wall_contact_settles_at_admittance_equilibrium(planar):
    # reference 5 mm inside a wall of stiffness k_w: rest where K_d (p - p_d) = F_wall
    q0 = scenarios.planar_ik(0.46, 0.15)
    k_wall, k_d = 5e3, scenarios.PAPER_GAINS["stiffness"]
    wall = sa.simulation.SpringDamperPlane(
        [0.465, 0, 0], [-1, 0, 0], stiffness=k_wall, damping=20.0
    )
    # The paper's C_d = 50 N s/m limit-cycles against this wall: the observer's lag
    # (phase of omega^2/(s+omega)^2 at the contact frequency) acts as negative damping
    # of about k_w |H| sin(phase) / Omega ~ 60 N s/m. C_d = 200 N s/m is stable.
    gains = dict(scenarios.PAPER_GAINS, damping=200.0)
    ctrl = sa.AdmittanceController(planar, sa.NonlinearObserver(planar, 100.0), dt=1e-3, **gains)
    sim = sa.simulation.Simulator(ctrl, wall)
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
    q0 = scenarios.planar_ik(0.46, 0.15)
    logs = []
    for _ in range(2):
        sim = sa.simulation.Simulator(
            planar_controller(planar), encoder_noise=1e-5, encoder_resolution=1e-5, seed=4
        )
        logs.append(sim.run(0.05, q0))
    np.testing.assert_array_equal(logs[0].q_measured, logs[1].q_measured)
    steps = logs[0].q_measured / 1e-5
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert np.abs(logs[0].q_measured - logs[0].q).max() > 0


def test_log_round_trip(planar, tmp_path):
    log = sa.simulation.Simulator(
        planar_controller(planar), sa.simulation.StepForce([5, 0, 0], 0.01)
    ).run(0.03, scenarios.planar_ik(0.4, 0.1))
    path = log.save(tmp_path / "run.npz")
    back = sa.simulation.SimulationLog.load(path)
    assert back.axes == ("x", "z")
    for name in ("t", "q", "v", "v_est", "wrench", "wrench_est", "tau", "rotation", "step_time"):
        np.testing.assert_array_equal(getattr(back, name), getattr(log, name))
    assert back.info["observer"] == "NonlinearObserver"


def test_plant_dt_must_divide_control_period(planar):
    with pytest.raises(sa.exceptions.ParameterError, match="plant_dt"):
        sa.simulation.Simulator(planar_controller(planar), plant_dt=3e-4)


def test_record_fills_every_field_of_the_log(planar):
    # the field list is declared once; record() must write each of them
    ctrl = planar_controller(planar)
    target = [0.47, 0.0, 0.16]  # a step: the reference shaping flags it
    log = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([5, 0, 0], 0.01)).run(
        0.05, scenarios.planar_ik(0.46, 0.15), reference=lambda t: {"position": target}
    )
    for name in sa.simulation.SimulationLog.array_fields():
        assert np.any(getattr(log, name)[1:] != 0), f"{name} never recorded"
    assert log.status_counts()["reference_saturated"] > 0


def test_bad_log_files_give_a_library_error_naming_the_file(planar, tmp_path):
    log = sa.simulation.Simulator(planar_controller(planar)).run(
        0.01, scenarios.planar_ik(0.4, 0.1)
    )
    path = log.save(tmp_path / "run.npz")
    data = path.read_bytes()
    cases = {
        "truncated.npz": data[: len(data) // 2],
        "random.npz": np.random.default_rng(0).bytes(len(data)),
        "empty.npz": b"",
    }
    for name, content in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(sa.exceptions.LogFileError, match=name) as info:
            sa.simulation.SimulationLog.load(tmp_path / name)
        assert info.value.path.endswith(name)
    with pytest.raises(sa.exceptions.LogFileError, match="no such file"):
        sa.simulation.SimulationLog.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(sa.exceptions.LogFileError, match="missing"):
        sa.simulation.SimulationLog.load(tmp_path / "other.npz")
    log.tau = log.tau[:-3]  # inconsistent lengths: refused when written
    with pytest.raises(sa.exceptions.LogFileError, match="tau"):
        log.save(tmp_path / "bad.npz")
    arrays = dict(np.load(path))
    arrays["wrench_est"] = arrays["wrench_est"][:, :1]  # ... and when read
    np.savez(tmp_path / "edited.npz", **arrays)
    with pytest.raises(sa.exceptions.LogFileError, match="wrench_est"):
        sa.simulation.SimulationLog.load(tmp_path / "edited.npz")


def test_divergence_is_caught_with_what_when_and_a_hint(planar):
    q0 = scenarios.planar_ik(0.46, 0.15)
    # the arm cannot hold itself with 1 N·m (gravity needs 4 N·m): saturated for long
    weak = sa.AdmittanceController(
        planar, sa.NonlinearObserver(planar, 100.0), dt=1e-3, torque_limits=1.0,
        **scenarios.PAPER_GAINS,
    )  # fmt: skip
    monitor = sa.simulation.DivergenceMonitor(saturation_time=0.05, max_tracking_error=10.0)
    with pytest.raises(
        sa.exceptions.DivergenceError, match=r"t = 0\.05\d+ s: the torque has been"
    ) as info:
        sa.simulation.Simulator(weak, divergence=monitor).run(1.0, q0)
    err = info.value
    assert err.quantity == "torque saturation" and 0.05 < err.time < 0.06
    assert "k1, k2" in str(err)  # what to try
    assert isinstance(err.log, sa.simulation.SimulationLog) and err.log.t[-1] == pytest.approx(
        err.time
    )
    # the same arm falling, with the default bounds: its elbow passes 110 % of its 10 rad/s
    # (a FAULT, OVERSPEED), and the controlled stop cannot hold it either: the hand leaves
    # its command (before OVERSPEED: stopped as saturated for 0.5 s, at 0.5 s)
    weak2 = sa.AdmittanceController(
        planar, sa.NonlinearObserver(planar, 100.0), dt=1e-3, torque_limits=1.0,
        **scenarios.PAPER_GAINS,
    )  # fmt: skip
    with pytest.raises(sa.exceptions.DivergenceError, match="commanded position") as info:
        sa.simulation.Simulator(weak2).run(2.0, q0)
    assert info.value.quantity == "tracking error" and info.value.time < 0.5
    fault = np.flatnonzero(info.value.log.flagged(sa.Status.FAULT))
    assert fault.size and info.value.log.flagged(sa.Status.OVERSPEED)[fault[0]]
    # without the reference's lead limit the command runs away from the falling hand
    weak3 = sa.AdmittanceController(
        planar, sa.NonlinearObserver(planar, 100.0), dt=1e-3, torque_limits=1.0,
        reference_limits=None, **scenarios.PAPER_GAINS,
    )  # fmt: skip
    with pytest.raises(sa.exceptions.DivergenceError, match="from the commanded position") as info:
        sa.simulation.Simulator(weak3).run(2.0, q0)
    assert info.value.quantity == "tracking error"
    # an estimate beyond what any joint could hold
    strict = sa.simulation.DivergenceMonitor(max_torque_ratio=0.001)  # 0.2 N·m on a 200 N·m joint
    with pytest.raises(sa.exceptions.DivergenceError, match="external-torque estimate"):
        push = sa.simulation.StepForce([10, 0, 0], 0.01)
        sa.simulation.Simulator(planar_controller(planar), push, divergence=strict).run(0.2, q0)
    # a healthy run passes the default monitor
    log = sa.simulation.Simulator(
        planar_controller(planar), sa.simulation.StepForce([10, 0, 0], 0.1)
    ).run(0.5, q0)
    assert log.t[-1] == pytest.approx(0.5)


def test_divergence_watch_checks_each_bound_exactly(panda):
    ctrl = scenarios.panda_controller(panda)
    q = scenarios.PANDA_Q0.copy()
    ctrl.reset(q)
    pose = panda.compute(q, np.zeros(7))
    monitor = sa.simulation.DivergenceMonitor(max_rotation_error=0.5, max_torque_ratio=10.0)
    watch = monitor.watch(ctrl)
    effort = panda.effort_limits
    base = ctrl.step_record()

    def record(turn=0.0, offset=0.0, torque=None):
        R = pose.rotation @ pin_rotate_z(turn)
        return base._replace(
            commanded_position=pose.position + [offset, 0.0, 0.0],
            commanded_rotation=R,
            torque=np.zeros(7) if torque is None else torque,
            status=sa.Status(0),
        )

    def check(rec, qq=q, vv=None):
        watch.check(0.3, qq, np.zeros(7) if vv is None else vv, pose.position, pose.rotation, rec)

    check(record(turn=0.49, offset=0.099))  # within every bound
    with pytest.raises(sa.exceptions.DivergenceError, match="turned 0.510 rad") as info:
        check(record(turn=0.51))
    assert info.value.quantity == "orientation error"
    with pytest.raises(sa.exceptions.DivergenceError, match="0.101 m from the commanded"):
        check(record(offset=0.101))
    # every joint just below ten times its limit: |ratio|² is above 10², the bound is not
    check(record(torque=9.999 * effort))
    over = 9.999 * effort
    over[3] = -10.001 * effort[3]
    with pytest.raises(
        sa.exceptions.DivergenceError, match="panda_joint4 is -870 N·m, 10.0 x"
    ) as info:
        check(record(torque=over))
    assert info.value.quantity == "estimate"
    hidden = np.zeros(7)
    hidden[0], hidden[1] = np.nan, 100.0 * effort[1]  # a NaN hides no joint beyond its bound
    with pytest.raises(sa.exceptions.DivergenceError, match="panda_joint2"):
        check(record(torque=hidden))
    bad = q.copy()
    bad[2] = np.nan
    with pytest.raises(sa.exceptions.DivergenceError, match="not finite"):
        check(record(), qq=bad)
    with (
        pytest.raises(sa.exceptions.DivergenceError, match="not finite"),
        np.errstate(invalid="ignore"),
    ):
        check(record(), vv=np.array([0, 0, np.inf, -np.inf, 0, 0, 0]))  # (∞ − ∞ in the sum)
    huge = np.full(7, 1e308)  # finite, though its sum overflows
    with np.errstate(over="ignore"):
        check(record(), vv=huge)
    # the one-off check is the watch's, and takes lists
    args = (list(q), [0.0] * 7, list(pose.position), pose.rotation.tolist(), ctrl, None)
    assert monitor.check(0.3, *args) is None
    # a position task: a row outside it (here an infinite one) is not looked at
    xz = scenarios.panda_controller(panda.with_axes(("x", "z", "rz")))
    xz.reset(q)
    far = xz.step_record()._replace(commanded_position=pose.position + [0.2, np.inf, 0.0])
    with pytest.raises(sa.exceptions.DivergenceError, match="0.200 m from the commanded"):
        monitor.watch(xz).check(0.3, q, np.zeros(7), pose.position, pose.rotation, far)


def pin_rotate_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_simulation_interrupted_is_not_an_exception():
    # Ctrl-C during a run must get through `except Exception:` (and the library's base)
    try:
        raise sa.exceptions.SimulationInterrupted(0.5, None)
    except Exception:  # noqa: BLE001 - what is being checked
        pytest.fail("SimulationInterrupted was caught by `except Exception:`")
    except KeyboardInterrupt:
        pass
    assert issubclass(sa.exceptions.SimulationInterrupted, KeyboardInterrupt)
    assert not issubclass(sa.exceptions.SimulationInterrupted, sa.SensorlessAdmittanceError)


def test_ctrl_c_in_a_run_is_a_simulation_interrupted_with_the_run_so_far(planar):
    def ctrl_c(t, q, wrench, ctrl):
        if t >= 0.01:
            raise KeyboardInterrupt

    sim = sa.simulation.Simulator(planar_controller(planar))
    with pytest.raises(sa.exceptions.SimulationInterrupted) as info:
        try:
            sim.run(0.1, scenarios.planar_ik(0.46, 0.15), callback=ctrl_c)
        except Exception:  # noqa: BLE001 - what is being checked
            pytest.fail("the interrupt was caught by `except Exception:`")
    assert info.value.time == pytest.approx(0.01)
    assert len(info.value.log.t) == 10 and "interrupted at t = 0.010 s" in str(info.value)
