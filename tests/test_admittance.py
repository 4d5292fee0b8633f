"""AdmittanceFilter: the desired dynamics, exactly."""

from __future__ import annotations

import numpy as np
import pytest

import sensorless_admittance as sa


def test_static_displacement_is_f_over_k():
    filt = sa.AdmittanceFilter(mass=[2, 2], damping=[50, 50], stiffness=[1000, 400], dim=2)
    f = np.array([10.0, -4.0])
    for _ in range(3000):
        e = filt.step(f, 1e-3).displacement
    np.testing.assert_allclose(e, [0.01, -0.01], rtol=1e-9)
    np.testing.assert_allclose(filt.static_displacement(f), [0.01, -0.01], rtol=1e-12)
    np.testing.assert_allclose(filt.velocity, 0.0, atol=1e-12)


def test_step_response_matches_analytic_solution():
    m, c, k, f = 2.0, 50.0, 1000.0, 10.0
    filt = sa.AdmittanceFilter(m, c, k, 1)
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
    filt = sa.AdmittanceFilter(np.eye(2), 80.0 * np.eye(2), k, 2)
    f = np.array([3.0, 1.0])
    for _ in range(5000):
        filt.step(f, 1e-3)
    np.testing.assert_allclose(filt.displacement, np.linalg.solve(k, f), rtol=1e-9)


def test_bad_gains():
    with pytest.raises(sa.ParameterError, match="positive definite"):
        sa.AdmittanceFilter(2.0, 50.0, [1000.0, -1.0], 2)
    with pytest.raises(sa.ParameterError, match="symmetric"):
        sa.AdmittanceFilter(2.0, 50.0, [[1.0, 2.0], [0.0, 1.0]], 2)
    with pytest.raises(sa.ShapeError):
        sa.AdmittanceFilter([1.0, 2.0, 3.0], 50.0, 1000.0, 2)
    with pytest.raises(sa.NonFiniteError):
        sa.AdmittanceFilter(np.nan, 50.0, 1000.0, 2)
