"""Exact discretisation helpers against closed forms."""

from __future__ import annotations

import numpy as np

from sensorless_admittance._discrete import expm, foh_zoh, zoh


def test_expm_matches_closed_forms():
    w = 3.0
    rot = expm(np.array([[0.0, -w], [w, 0.0]]))
    np.testing.assert_allclose(rot, [[np.cos(w), -np.sin(w)], [np.sin(w), np.cos(w)]], atol=1e-13)
    jordan = expm(np.array([[-2.0, 1.0], [0.0, -2.0]]) * 0.7)
    np.testing.assert_allclose(
        jordan, np.exp(-1.4) * np.array([[1.0, 0.7], [0.0, 1.0]]), atol=1e-14
    )
    big = expm(np.diag([-500.0, 20.0]))
    np.testing.assert_allclose(np.diag(big), [np.exp(-500.0), np.exp(20.0)], rtol=1e-12)


def test_zoh_of_first_order_lag():
    a, h = 5.0, 0.1
    phi, gamma = zoh(np.array([[-a]]), np.array([[a]]), h)
    assert phi[0, 0] == np.exp(-a * h) or abs(phi[0, 0] - np.exp(-a * h)) < 1e-15
    assert abs(gamma[0, 0] - (1 - np.exp(-a * h))) < 1e-15


def test_foh_integrates_a_ramp_exactly():
    # y' = x(t), x linear from x0 to x1 over h: y1 = y0 + h (x0 + x1) / 2
    phi, g_prev, g_next, g_a = foh_zoh(np.zeros((1, 1)), np.array([1.0]), np.array([0.0]), 0.2)
    assert abs(phi[0, 0] - 1) < 1e-15
    np.testing.assert_allclose([g_prev[0], g_next[0], g_a[0]], [0.1, 0.1, 0.0], atol=1e-15)
