"""Pinocchio on robots/planar_2dof.urdf against the closed-form 2-link dynamics."""

from __future__ import annotations

import numpy as np
import pytest

import sensorless_admittance as sa

M1 = M2 = 1.0  # [kg]
L1 = L2 = 0.3  # [m]
C1 = C2 = 0.15  # centre-of-mass distances [m]
I1 = I2 = M1 * L1**2 / 12  # [kg m^2]
GRAV = 9.81  # [m/s^2]
TOL = 1e-10
N_STATES = 120


def closed_form(q, dq):
    """Textbook 2-link planar arm in the vertical plane, written out by hand."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    c1, s1 = np.cos(q[0]), np.sin(q[0])
    c12, s12 = np.cos(q[0] + q[1]), np.sin(q[0] + q[1])
    m11 = M1 * C1**2 + M2 * (L1**2 + C2**2 + 2 * L1 * C2 * c2) + I1 + I2
    m12 = M2 * (C2**2 + L1 * C2 * c2) + I2
    m22 = M2 * C2**2 + I2
    mass = np.array([[m11, m12], [m12, m22]])
    h = -M2 * L1 * C2 * s2
    coriolis = np.array([[h * dq[1], h * (dq[0] + dq[1])], [-h * dq[0], 0.0]])
    gravity = np.array(
        [(M1 * C1 + M2 * L1) * GRAV * c1 + M2 * C2 * GRAV * c12, M2 * C2 * GRAV * c12]
    )
    pos = np.array([L1 * c1 + L2 * c12, L1 * s1 + L2 * s12])  # (x, z)
    jac = np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])
    w1, w12 = dq[0], dq[0] + dq[1]
    jdot_dq = np.array([-L1 * c1 * w1**2 - L2 * c12 * w12**2, -L1 * s1 * w1**2 - L2 * s12 * w12**2])
    mdot = np.array(
        [
            [-2 * M2 * L1 * C2 * s2 * dq[1], -M2 * L1 * C2 * s2 * dq[1]],
            [-M2 * L1 * C2 * s2 * dq[1], 0.0],
        ]
    )
    return mass, coriolis, gravity, pos, jac, jdot_dq, mdot


@pytest.fixture(scope="module")
def states():
    rng = np.random.default_rng(20221212)
    return [(rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5, 5, 2)) for _ in range(N_STATES)]


def test_dynamics_match_closed_form(planar, states):
    for q, dq in states:
        mass, coriolis, gravity, _, _, _, _ = closed_form(q, dq)
        st = planar.compute(q, dq)
        np.testing.assert_allclose(st.M, mass, rtol=0, atol=TOL)
        np.testing.assert_allclose(planar.mass_matrix(q), mass, rtol=0, atol=TOL)
        np.testing.assert_allclose(
            sa.dynamics.RobotDynamics(planar).inverse_mass_matrix(q) @ mass,
            np.eye(2),
            rtol=0,
            atol=TOL,
        )
        np.testing.assert_allclose(st.nle, coriolis @ dq + gravity, rtol=0, atol=TOL)
        np.testing.assert_allclose(planar.gravity(q), gravity, rtol=0, atol=TOL)
        np.testing.assert_allclose(
            sa.dynamics.RobotDynamics(planar).coriolis_matrix(q, dq) @ dq,
            coriolis @ dq,
            rtol=0,
            atol=TOL,
        )


def test_kinematics_match_closed_form(planar, states):
    for q, dq in states:
        _, _, _, pos, jac, jdot_dq, _ = closed_form(q, dq)
        st = planar.compute(q, dq)
        np.testing.assert_allclose(st.position[[0, 2]], pos, rtol=0, atol=TOL)
        assert abs(st.position[1]) < TOL  # the arm stays in the x-z plane
        np.testing.assert_allclose(st.J, jac, rtol=0, atol=TOL)
        np.testing.assert_allclose(
            sa.dynamics.RobotDynamics(planar).jacobian(q), jac, rtol=0, atol=TOL
        )
        np.testing.assert_allclose(st.Jdot_v, jdot_dq, rtol=0, atol=TOL)
        np.testing.assert_allclose(
            sa.dynamics.RobotDynamics(planar).jacobian_dot_times_v(q, dq), jdot_dq, rtol=0, atol=TOL
        )


def test_mdot_minus_2c_is_skew(planar, states):
    for q, dq in states:
        _, _, _, _, _, _, mdot = closed_form(q, dq)
        c = sa.dynamics.RobotDynamics(planar).coriolis_matrix(q, dq)
        n = mdot - 2 * c
        np.testing.assert_allclose(n, -n.T, rtol=0, atol=TOL)


def test_forward_dynamics_with_wrench_matches_closed_form(planar, states):
    rng = np.random.default_rng(7)
    for q, dq in states[:20]:
        mass, coriolis, gravity, _, jac, _, _ = closed_form(q, dq)
        tau = rng.normal(size=2)
        f_xz = rng.normal(size=2) * 10
        wrench = np.array([f_xz[0], 0.0, f_xz[1], 0.0, 0.0, 0.0])
        ddq = sa.dynamics.RobotDynamics(planar).forward_dynamics(q, dq, tau, wrench)
        expected = np.linalg.solve(mass, tau + jac.T @ f_xz - coriolis @ dq - gravity)
        np.testing.assert_allclose(ddq, expected, rtol=0, atol=1e-9)
