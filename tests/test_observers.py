"""Observers on an open-loop plant: the estimates converge to the truth."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import sensorless_admittance as sa
from sensorless_admittance.simulation import Plant, StepForce

Q0 = np.array([0.94797532, -1.26552124])  # tip near (0.46, 0.15) m
FORCE = np.array([6.0, 0.0, -4.0])  # [N] world x, y, z
FORCE_TOL = 0.01  # steady-state force error, fraction of |F|
VEL_TOL = 0.05  # steady-state velocity error, fraction of the peak joint speed


def make(name, robot, omega):
    return {
        "proposed": lambda: sa.NonlinearObserver(robot, omega),
        "eso": lambda: sa.observers.ExtendedStateObserver(robot, omega),
        "esmo": lambda: sa.observers.ExtendedSlidingModeObserver(robot, omega, eta=2.0, eps=0.01),
        "momentum": lambda: sa.observers.MomentumObserver(robot, omega),
        "kalman": lambda: sa.observers.KalmanObserver(robot, omega),
        "kalman-integrated": lambda: sa.observers.KalmanObserver(robot, omega, "integrated"),
    }[name]()


def drive(robot, observer, dt, duration=1.5, force=FORCE, t_force=0.3):
    """Arm held near Q0 by a PD on the TRUE state (the test's driver, not the observer),
    with gravity and the known force compensated and a slow torque wiggle on top.
    The observer sees q and the applied torque only."""
    plant = Plant(robot.copy(), StepForce(force, time=t_force))
    q, v = Q0.copy(), np.zeros(2)
    observer.reset(q)
    substeps = 10
    rows = []
    tau = robot.gravity(q)
    for k in range(int(round(duration / dt))):
        t = k * dt
        for j in range(substeps):
            q, v = plant.step(t + j * dt / substeps, q, v, tau, dt / substeps)
        est = observer.update(q, tau, dt)
        f_true = plant.wrench(t + dt, q, v)[[0, 2]]
        rows.append((t + dt, est.wrench.copy(), f_true, est.velocity.copy(), v.copy()))
        wiggle = 0.3 * np.array([np.sin(2 * np.pi * 1.0 * t), np.cos(2 * np.pi * 1.5 * t)])
        hold = 20.0 * (Q0 - q) - 2.0 * v
        comp = (
            sa.dynamics.RobotDynamics(robot).jacobian(q).T @ force[[0, 2]]
            if t + dt >= t_force
            else 0.0
        )
        tau = robot.gravity(q) - comp + hold + wiggle
    t = np.array([r[0] for r in rows])
    return t, *(np.array([r[i] for r in rows]) for i in range(1, 5))


@pytest.mark.parametrize(
    "name", ["proposed", "eso", "esmo", "momentum", "kalman", "kalman-integrated"]
)
@pytest.mark.parametrize("omega_dt", [0.05, 0.1, 0.2, 0.3])
def test_force_and_velocity_converge_over_omega_dt(planar, name, omega_dt):
    omega = 100.0
    dt = omega_dt / omega
    obs = make(name, planar, omega)
    t, f_est, f_true, v_est, v_true = drive(planar, obs, dt)
    tail = t > t[-1] - 0.3
    scale = np.linalg.norm(FORCE)
    f_err = np.linalg.norm(f_est[tail] - f_true[tail], axis=1).max()
    assert f_err < FORCE_TOL * scale, f"{name} at omega*dt={omega_dt}: force error {f_err:.4f} N"
    if name != "momentum":  # its velocity is a filtered finite difference, lagging by design
        v_err = np.abs(v_est[tail] - v_true[tail]).max()
        assert v_err < VEL_TOL * np.abs(v_true[tail]).max(), (
            f"{name} at omega*dt={omega_dt}: velocity error {v_err:.2e}"
        )
    assert np.all(np.isfinite(f_est))


def test_proposed_errors_shrink_with_omega(planar):
    # Theorem 1 bounds: |x̂2 − x2| ~ omega^(-3/2), |d̂ − d| ~ omega^(-1/2). Doubling omega
    # must shrink the velocity error by at least 2^1.5 and the force error by 2^0.5.
    v_errs, f_errs = [], []
    for omega in (50.0, 100.0, 200.0):
        t, f_est, f_true, v_est, v_true = drive(planar, sa.NonlinearObserver(planar, omega), 1e-3)
        tail = t > 1.2
        v_errs.append(np.abs(v_est[tail] - v_true[tail]).max())
        f_errs.append(np.linalg.norm(f_est[tail] - f_true[tail], axis=1).max())
    for a, b in zip(v_errs[:-1], v_errs[1:], strict=True):
        assert b < a / 2.0**1.5, v_errs
    for a, b in zip(f_errs[:-1], f_errs[1:], strict=True):
        assert b < a / 2.0**0.5, f_errs


def test_update_signature_has_no_velocity_input():
    for cls in (
        sa.NonlinearObserver,
        sa.observers.ExtendedStateObserver,
        sa.observers.ExtendedSlidingModeObserver,
        sa.observers.MomentumObserver,
    ):
        assert list(inspect.signature(cls.update).parameters) == ["self", "q", "tau", "dt"]


def test_estimate_is_read_only_and_not_aliased(planar):
    obs = sa.NonlinearObserver(planar, 100.0)
    q = Q0.copy()
    obs.reset(q)
    est = obs.update(q, planar.gravity(q), 1e-3)
    q[:] = 99.0  # the caller reuses its buffer
    assert np.all(obs.state.q != 99.0)
    for arr in (est.velocity, est.disturbance, est.torque, est.wrench):
        with pytest.raises(ValueError):
            arr[0] = 1.0


def test_torque_is_mass_times_disturbance_and_wrench_inverts_jt(planar):
    obs = sa.observers.ExtendedStateObserver(planar, 100.0)
    t, f_est, f_true, _, _ = drive(planar, obs, 1e-3, duration=0.6)
    st, est = obs.state, obs.estimate
    np.testing.assert_allclose(est.torque, st.M @ est.disturbance, rtol=1e-12, atol=1e-12)
    # damped least squares: relative bias of order lambda^2 / sigma_min(J)^2
    sigma_min = np.linalg.svd(st.J, compute_uv=False).min()
    bias = planar.pinv_damping**2 / sigma_min**2
    np.testing.assert_allclose(st.J.T @ est.wrench, est.torque, rtol=2 * bias, atol=1e-12)


def test_bad_input_is_refused(planar):
    obs = sa.NonlinearObserver(planar, 100.0)
    with pytest.raises(sa.exceptions.NotResetError, match="reset"):
        obs.update(Q0, np.zeros(2), 1e-3)
    obs.reset(Q0)
    with pytest.raises(sa.exceptions.ShapeError, match=r"q must have shape \(2,\)"):
        obs.update(np.zeros(3), np.zeros(2), 1e-3)
    with pytest.raises(sa.exceptions.NonFiniteError):
        obs.update(np.array([np.nan, 0.0]), np.zeros(2), 1e-3)
    with pytest.raises(sa.exceptions.ParameterError, match="dt"):
        obs.update(Q0, np.zeros(2), 0.0)
    with pytest.raises(sa.exceptions.ParameterError, match="omega"):
        sa.NonlinearObserver(planar, -1.0)
    with pytest.raises(sa.exceptions.ParameterError, match="mode"):
        sa.observers.ExtendedSlidingModeObserver(planar, 100.0, mode="max")
    with pytest.raises(sa.exceptions.InvalidArgumentError, match="robot must be a RobotModel"):
        sa.NonlinearObserver("not a robot", 100.0)
    assert issubclass(sa.exceptions.InvalidArgumentError, TypeError)


def test_esmo_norm_mode_converges(planar):
    obs = sa.observers.ExtendedSlidingModeObserver(planar, 100.0, mode="norm")
    t, f_est, f_true, _, _ = drive(planar, obs, 1e-3)
    tail = t > t[-1] - 0.3
    assert np.linalg.norm(f_est[tail] - f_true[tail], axis=1).max() < FORCE_TOL * np.linalg.norm(
        FORCE
    )
