"""AdmittanceFilter: the desired dynamics, exactly."""

from __future__ import annotations

import numpy as np
import pytest

import sensorless_admittance as sa


def test_static_displacement_is_f_over_k():
    filt = sa.admittance.AdmittanceFilter(
        mass=[2, 2], damping=[50, 50], stiffness=[1000, 400], dim=2
    )
    f = np.array([10.0, -4.0])
    for _ in range(3000):
        e = filt.step(f, 1e-3).displacement
    np.testing.assert_allclose(e, [0.01, -0.01], rtol=1e-9)
    np.testing.assert_allclose(filt.static_displacement(f), [0.01, -0.01], rtol=1e-12)
    np.testing.assert_allclose(filt.velocity, 0.0, atol=1e-12)


def test_step_response_matches_analytic_solution():
    m, c, k, f = 2.0, 50.0, 1000.0, 10.0
    filt = sa.admittance.AdmittanceFilter(m, c, k, 1)
    dt = 1e-3
    wn, zeta = np.sqrt(k / m), c / (2 * np.sqrt(k * m))
    wd = wn * np.sqrt(1 - zeta**2)
    for i in range(1, 200):
        e = filt.step(np.array([f]), dt).displacement[0]
        t = i * dt
        exact = (
            f
            / k
            * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t)))
        )
        assert abs(e - exact) < 1e-12  # exact ZOH discretisation


def test_coupled_matrix_gains():
    k = np.array([[1000.0, 200.0], [200.0, 800.0]])
    filt = sa.admittance.AdmittanceFilter(np.eye(2), 80.0 * np.eye(2), k, 2)
    f = np.array([3.0, 1.0])
    for _ in range(5000):
        filt.step(f, 1e-3)
    np.testing.assert_allclose(filt.displacement, np.linalg.solve(k, f), rtol=1e-9)


def test_bad_gains():
    with pytest.raises(
        sa.exceptions.ParameterError, match="stiffness must be positive semi-definite"
    ):
        sa.admittance.AdmittanceFilter(
            2.0, 50.0, [1000.0, -1.0], 2
        )  # (zero is allowed: hand guiding)
    with pytest.raises(sa.exceptions.ParameterError, match="symmetric"):
        sa.admittance.AdmittanceFilter(2.0, 50.0, [[1.0, 2.0], [0.0, 1.0]], 2)
    with pytest.raises(sa.exceptions.ShapeError):
        sa.admittance.AdmittanceFilter([1.0, 2.0, 3.0], 50.0, 1000.0, 2)
    with pytest.raises(sa.exceptions.NonFiniteError):
        sa.admittance.AdmittanceFilter(np.nan, 50.0, 1000.0, 2)


def test_zero_stiffness_is_hand_guiding_a_constant_force_moves_at_f_over_c():
    # stiffness 0 on an axis was refused ("must be positive definite")
    filt = sa.admittance.AdmittanceFilter(
        mass=2.0, damping=[50.0, 50.0], stiffness=[0.0, 1000.0], dim=2
    )
    f = np.array([5.0, 10.0])
    for _ in range(2000):
        st = filt.step(f, 1e-3)
    np.testing.assert_allclose(st.velocity[0], 5.0 / 50.0, rtol=1e-9)  # F / C_d [m/s]
    np.testing.assert_allclose(st.displacement[1], 0.01, rtol=1e-9)  # F / K_d [m]
    with pytest.raises(sa.exceptions.ParameterError, match="rest displacement"):
        filt.static_displacement(f)
    with pytest.raises(sa.exceptions.ParameterError, match="semi-definite"):
        sa.admittance.AdmittanceFilter(2.0, 50.0, [-1.0, 1000.0], 2)
    with pytest.raises(sa.exceptions.ParameterError, match="damping"):
        sa.admittance.AdmittanceFilter(2.0, [0.0, 50.0], [0.0, 1000.0], 2)  # nothing holds x
    with pytest.raises(sa.exceptions.ParameterError, match="mass"):
        sa.admittance.AdmittanceFilter([0.0, 2.0], 50.0, 1000.0, 2)


def test_hand_guiding_the_2dof_arm(planar):
    from sensorless_admittance.app import scenarios

    ctrl = sa.AdmittanceController(
        planar, sa.NonlinearObserver(planar, 100.0), dt=1e-3,
        mass=2.0, damping=100.0, stiffness=[0.0, 1000.0], k1=200.0, k2=200.0,
    )  # fmt: skip
    log = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([5.0, 0, 0], 0.1)).run(
        1.3, scenarios.planar_ik(0.46, 0.15)
    )
    # a push in free space is no impact: the damping stays the user's (ContactStability;
    # before, the push's step raised it for 0.7 s)
    assert np.all(log.damping_scale == 1.0)
    tail = log.t > 0.4
    speed = np.polyfit(log.t[tail], log.position[tail, 0], 1)[0]
    assert speed == pytest.approx(5.0 / 100.0, rel=0.02)  # F / C_d [m/s]
    assert abs(log.position[-1, 2] - log.position[0, 2]) < 1e-4  # z stays put [m]
