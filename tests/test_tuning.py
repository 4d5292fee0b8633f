"""The Kalman observer's gains, and observer gains chosen from the encoder and the period."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sensorless_admittance as sa
from sensorless_admittance.observers.kalman import kalman_gain
from sensorless_admittance.simulation import Plant, StepForce

Q0 = np.array([0.94797532, -1.26552124])
FORCE = np.array([6.0, 0.0, -4.0])  # [N] world x, y, z, from T_STEP
T_STEP = 0.05
H = 1e-3


@pytest.mark.parametrize("order", [3, 4])
def test_the_kalman_gain_is_the_covariance_recursions_fixed_point(order):
    """The steady-state gain against the filter's own recursion run to convergence
    (predict P⁻ = Φ P Φᵀ + Q, correct K = P⁻Cᵀ/(C P⁻ Cᵀ + r), P = (I − K C) P⁻), in
    units where the states are of one size, from a large P: no Riccati solver."""
    omega, h, k = 60.0, H, order
    phi, gamma, gain = kalman_gain(k, omega, h)
    taylor = [[h ** (j - i) / math.factorial(j - i) if j >= i else 0.0 for j in range(k)]
              for i in range(k)]  # fmt: skip
    np.testing.assert_allclose(phi, np.array(taylor), rtol=1e-12)
    np.testing.assert_allclose(gamma, [h * h / 2, h] + [0.0] * (k - 2), rtol=1e-12, atol=0)
    # the process noise of an order-fold integrator driven on its last state, exactly
    idx = np.arange(k)
    e = (k - 1 - idx[:, None]) + (k - 1 - idx[None, :]) + 1
    fact = np.array([math.factorial(k - 1 - i) for i in idx], float)
    noise = h**e / (e * np.outer(fact, fact)) * h * omega ** (2 * k)  # per unit r
    s = omega ** -idx.astype(float)  # states of one size
    phi_s, noise_s = phi * s[:, None] / s[None, :], noise * np.outer(s, s)
    p = np.eye(k) * 1e3
    for _ in range(200000):
        prior = phi_s @ p @ phi_s.T + noise_s
        kk = prior[:, 0] / (prior[0, 0] + 1.0)
        p_new = prior - np.outer(kk, prior[0])
        converged = np.abs(p_new - p).max() <= 1e-15 * np.abs(p).max()
        p = p_new
        if converged:
            break
    assert converged
    np.testing.assert_allclose(gain, kk / s, rtol=1e-7)


def test_the_kalman_observer_steps_as_the_textbook_filter_does(planar):
    """The gains written into the linear observers' record, stepped by their kernel,
    against ``x_k = (I − K C)(Φ x_{k−1} + Γ a_{k−1}) + K q_k`` written out, with a held
    acceleration and a sample that both change every period (a sample taken a period
    late, Γ without (I − K C), a gain 10 % off: each differed by more than 1e-3)."""
    for disturbance, k in (("random_walk", 3), ("integrated", 4)):
        obs = sa.observers.KalmanObserver(planar, 150.0, disturbance)
        phi, gamma, gain = kalman_gain(k, 150.0, H)
        rng = np.random.default_rng(1)
        q, a = np.cumsum(rng.normal(0, 1e-4, (300, 2)), axis=0), rng.normal(0, 3.0, (300, 2))
        obs.reset(np.zeros(2))
        obs.set_period(H)
        x = np.zeros((k, 2))
        c = np.eye(k)[0]
        for i in range(300):
            x = (np.eye(k) - np.outer(gain, c)) @ (phi @ x + np.outer(gamma, a[i]))
            x += np.outer(gain, q[i])
            v, dist = np.zeros(2), np.zeros(2)
            op, os_ = obs.records[:2]
            sa.observers.base.observer_update(op, os_, q[i], a[i], v, dist)
            np.testing.assert_allclose(v, x[1], rtol=1e-9, atol=1e-9 * np.abs(x[1]).max())
            np.testing.assert_allclose(dist, x[2], rtol=1e-9, atol=1e-9 * np.abs(x[2]).max())


def test_the_kalman_filters_poles_are_butterworths_at_omega():
    """For ω h small the steady-state filter of a triple integrator has the continuous
    poles ω e^{±i 2π/3} and −ω: the Butterworth pattern of radius ω (Kalman 1960's
    limit for an n-fold integrator, here n = 3)."""
    omega, h = 20.0, 1e-4
    phi, _, gain = kalman_gain(3, omega, h)
    closed = (np.eye(3) - np.outer(gain, [1.0, 0.0, 0.0])) @ phi
    poles = np.log(np.linalg.eigvals(closed).astype(complex)) / h
    want = omega * np.exp(1j * np.array([np.pi, 2 * np.pi / 3, -2 * np.pi / 3]))
    for p in want:
        assert np.min(np.abs(poles - p)) < 0.005 * omega, poles


def hold(robot, observer, encoder, duration, force=FORCE):
    """The arm held at Q0 by a soft PD on the true state and its gravity compensated;
    the force moves it (as an unknown force does). The observer sees the encoder's q
    and the applied torque. Returns t, its d̂, and the true d."""
    plant = Plant(robot.copy(), StepForce(force, time=T_STEP))
    dyn = sa.dynamics.RobotDynamics(robot)
    q, v = Q0.copy(), np.zeros(2)
    observer.reset(q)
    tau = robot.gravity(q)
    rows = []
    for k in range(int(round(duration / H))):
        t = k * H
        for j in range(10):
            q, v = plant.step(t + j * H / 10, q, v, tau, H / 10)
        est = observer.update(encoder.measure(q), tau, H)
        jac = dyn.jacobian(q)
        d_true = np.linalg.solve(robot.mass_matrix(q), jac.T @ plant.wrench(t + H, q, v)[[0, 2]])
        rows.append((t + H, est.disturbance.copy(), d_true))
        tau = robot.gravity(q) + 20.0 * (Q0 - q) - 2.0 * v
    return tuple(np.array([r[i] for r in rows]) for i in range(3))


@pytest.mark.parametrize("name", sa.available_observers())
def test_the_rise_time_promised_is_the_one_a_push_shows_in_closed_loop(panda, name):
    """tune_observer measures one joint alone with ``a = 0``; the Panda presets under a
    10 N push down, in closed loop (the arm yields, every joint's ``d`` moves through the
    real M): the estimate's 10-90 % rise time is the one promised. Measured at 13.7 ms:
    13.64 / 13.69 / 13.70 / 13.70 ms (proposed, ESO, ESMO, Kalman). The momentum
    observer's residual lags its finite-difference velocity only while the force
    accelerates the arm; held by the controller it is faster, 12.14 ms: never slower."""
    from sensorless_admittance.app import scenarios

    tuning = sa.tune_observer(panda, name, rise_time=0.0137)
    assert tuning.rise_time == pytest.approx(0.0137, rel=0.01)
    assert tuning.force_bandwidth == pytest.approx(0.35 / tuning.rise_time)
    if name == "eso":  # its ω x dt of 0.31 is past the range the accuracy tests cover
        with pytest.warns(sa.exceptions.ParameterWarning, match="0.31"):
            ctrl = scenarios.panda_controller(panda, tuning.make())
    else:
        ctrl = scenarios.panda_controller(panda, tuning.make())
    sim = sa.simulation.Simulator(ctrl, StepForce([0.0, 0.0, -10.0], time=0.2))
    log = sim.run(0.4, scenarios.PANDA_Q0)
    down, after = -log.wrench_est[:, 2] / 10.0, log.t >= 0.2
    rise = sa.tuning.rise_time_of(down[after], H, 1.0)
    if name == "momentum":
        assert 0.8 * tuning.rise_time < rise <= tuning.rise_time
    else:
        assert rise == pytest.approx(tuning.rise_time, rel=0.01)


@pytest.mark.parametrize("name", sa.available_observers())
def test_the_noise_promised_is_the_one_the_encoder_leaves(planar, name):
    """At rest under a Gaussian encoder noise of 2e-5 rad, the per-joint d̂ scatters by
    what tune_observer said (within 10 %: 2 s of samples)."""
    sigma = 2e-5
    tuning = sa.tune_observer(planar, name, rise_time=0.02, encoder_resolution=0.0,
                              encoder_noise=sigma)  # fmt: skip
    encoder = sa.simulation.Encoder(noise=sigma, seed=3)
    t, d_est, d_true = hold(planar, tuning.make(), encoder, 2.2, force=np.zeros(3))
    spread = d_est[t > 0.2].std(axis=0)
    np.testing.assert_allclose(spread, tuning.noise, rtol=0.1)


def test_at_one_bandwidth_the_kalman_observer_is_the_quietest_linear_one(planar):
    """The same rise time, the same encoder: the Kalman filter passes less of the
    quantisation than the ESO (a triple pole) and the proposed observer (whose d̂
    feeds q through): measured 0.0115 / 0.0327 / 0.0976 rad/s² at 13.7 ms, 20-bit."""
    noise = {n: sa.tune_observer(planar, n, rise_time=0.0137).noise
             for n in ("kalman", "eso", "proposed")}  # fmt: skip
    assert noise["kalman"] < 0.5 * noise["eso"] < 0.25 * noise["proposed"]


def test_tuning_refuses_what_it_cannot_choose(planar):
    with pytest.raises(sa.exceptions.ParameterError, match="observer"):
        sa.tune_observer(planar, "kalmann", rise_time=0.02)
    with pytest.raises(sa.exceptions.ParameterError, match="force_bandwidth"):
        sa.tune_observer(planar, "kalman")  # neither
    with pytest.raises(sa.exceptions.ParameterError, match="force_bandwidth"):
        sa.tune_observer(planar, "kalman", rise_time=0.02, force_bandwidth=20.0)  # both
    with pytest.raises(sa.exceptions.ParameterError, match="without either"):
        sa.tune_observer(planar, "kalman", rise_time=0.02, encoder_resolution=0.0)
    with pytest.raises(sa.exceptions.ParameterError, match="at least"):
        sa.tune_observer(planar, "proposed", rise_time=1e-4)  # faster than 1 kHz allows
    with pytest.raises(sa.exceptions.InvalidArgumentError):
        sa.tune_observer("panda", "kalman", rise_time=0.02)
    with pytest.raises(sa.exceptions.ParameterError, match="tuned by"):
        sa.tune_observer(planar, "kalman", rise_time=0.02, omega=100.0)  # what it tunes
    with pytest.raises(sa.exceptions.ParameterError, match="arguments esmo takes"):
        sa.tune_observer(planar, "esmo", rise_time=0.02, disturbance="integrated")
    integrated = sa.tune_observer(planar, "kalman", rise_time=0.02, disturbance="integrated")
    assert integrated.make().disturbance == "integrated"
    assert integrated.rise_time == pytest.approx(0.02, rel=0.01)
    with pytest.raises(sa.exceptions.ParameterError, match="at most 1 s"):
        sa.tune_observer(planar, "kalman", rise_time=5.0)
    with pytest.raises(sa.exceptions.ParameterError, match="disturbance"):
        sa.observers.KalmanObserver(planar, 100.0, disturbance="brownian")
    with pytest.raises(sa.exceptions.ParameterError, match="Riccati"):
        sa.observers.KalmanObserver(planar, 1e-9).set_period(1e-3)
    with pytest.raises(sa.exceptions.ParameterError, match="finite"):
        sa.NonlinearObserver(planar, 100.0).disturbance_response([0.0, np.nan], 1e-3)
    with pytest.raises(sa.exceptions.ParameterError, match="finite"):
        sa.NonlinearObserver(planar, 100.0).disturbance_response("abc", 1e-3)
