"""The paper's Section IV scenario, closed loop: the physics and the comparison."""

from __future__ import annotations

import numpy as np
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios
from sensorless_admittance.app.metrics import step_metrics

K_D = scenarios.PAPER_GAINS["stiffness"]
F_STEP = np.array(scenarios.PAPER_FORCE)[[0, 2]]


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in sa.available_observers():
        log = scenarios.paper_2dof(name).run()
        out[name] = (log, step_metrics(log, scenarios.PAPER_T_STEP, K_D * np.eye(2)))
    return out


@pytest.mark.parametrize("name", sa.available_observers())
def test_force_estimate_converges(runs, name):
    _, m = runs[name]
    assert m.steady_force_error < 0.01  # 1 % of |F|


@pytest.mark.parametrize("name", sa.available_observers())
def test_steady_displacement_is_force_over_stiffness(runs, name):
    log, _ = runs[name]
    tail = log.t > log.t[-1] - 0.1
    disp = log.commanded_position[tail][:, [0, 2]] - log.reference_position[tail][:, [0, 2]]
    np.testing.assert_allclose(disp, np.broadcast_to(F_STEP / K_D, disp.shape), rtol=0.01)


@pytest.mark.parametrize("name", sa.available_observers())
def test_end_effector_tracks_command_at_rest(runs, name):
    log, _ = runs[name]
    tail = log.t > log.t[-1] - 0.1
    err = np.abs(log.position[tail] - log.commanded_position[tail]).max()
    assert err < 1e-3  # [m]
    assert np.abs(log.v[tail]).max() < 1e-3  # really at rest [rad/s]


def test_before_contact_nothing_moves(runs):
    log, _ = runs["proposed"]
    pre = log.t < scenarios.PAPER_T_STEP
    assert np.abs(log.wrench_est[pre]).max() < 1e-6  # [N]
    assert np.abs(log.position[pre] - log.reference_position[pre]).max() < 1e-9  # [m]


def test_paper_ordering(runs):
    """Qualitative ordering of the paper's Section IV, as it comes out of the run."""
    rms = {k: m.rms_force_error for k, (_, m) in runs.items()}
    peak = {k: m.peak_torque for k, (_, m) in runs.items()}
    track = {k: m.peak_tracking_error for k, (_, m) in runs.items()}
    paper3 = ("proposed", "eso", "esmo")
    assert rms["eso"] == max(rms[k] for k in paper3), rms  # ESO worst transient
    assert rms["proposed"] <= 1.05 * rms["esmo"], rms  # proposed within 5 % of ESMO or better
    assert peak["proposed"] == min(peak[k] for k in paper3), peak  # smallest control peak
    assert track["eso"] == max(track[k] for k in paper3), track  # ESO tracks worst
