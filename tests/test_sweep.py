"""Sweeps: independent runs through any executor, the same table whatever the executor."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios
from sensorless_admittance.simulation.sweep import SweepCaseError, grid, sweep


def push(case):
    """The paper's 2-DOF arm under a 10 N push, at the case's stiffness and observer."""
    robot = scenarios.planar_robot()
    obs = sa.make_observer(
        case["observer"], robot, **scenarios.observer_params(case["observer"], 100.0)
    )
    ctrl = sa.AdmittanceController(robot, obs, mass=2.0, damping=100.0, stiffness=case["k"],
                                   k1=200.0, k2=200.0, dt=1e-3, contact_stability=None)  # fmt: skip
    log = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([10.0, 0.0, 0.0], time=0.1)).run(
        1.2, scenarios.planar_ik(*scenarios.PAPER_TARGET)
    )
    return {"displacement": float(log.displacement[-1, 0]), "force": float(log.wrench_est[-1, 0])}


def fails(case):
    if case["k"] > 1500:
        raise ValueError("too stiff")
    return {"k": case["k"]}


def test_grid_is_every_combination_the_last_name_fastest():
    assert grid(a=[1, 2], b=["x", "y"]) == [
        {"a": 1, "b": "x"}, {"a": 1, "b": "y"}, {"a": 2, "b": "x"}, {"a": 2, "b": "y"},
    ]  # fmt: skip
    assert grid() == [{}]


def test_a_process_pool_gives_the_table_a_serial_run_gives():
    cases = grid(observer=["proposed", "eso"], k=[500.0, 1000.0])
    pooled = sweep(push, cases, ProcessPoolExecutor(2))
    serial = sweep(push, cases, ThreadPoolExecutor(1))
    assert pooled.cases == tuple(cases) and pooled.metrics == serial.metrics  # identical
    # the physics: F/K (settled within 1 % after 1.1 s)
    np.testing.assert_allclose(pooled.column("displacement"), [0.02, 0.01, 0.02, 0.01], rtol=0.01)
    text = pooled.table()
    assert text.splitlines()[0].split() == ["observer", "k", "displacement", "force"]
    assert len(text.splitlines()) == 5 and "| observer | k |" in pooled.markdown()


def test_a_failing_case_is_named():
    with pytest.raises(SweepCaseError, match="'k': 2000") as info:
        sweep(fails, grid(k=[1000, 2000, 3000]), ThreadPoolExecutor(2))
    assert isinstance(info.value.__cause__, ValueError) and info.value.case == {"k": 2000}


def test_a_dask_cluster_runs_the_same_sweep():
    # a Dask cluster's executor, unchanged (the `dask` extra)
    from distributed import Client, LocalCluster

    cases = grid(observer=["proposed"], k=[500.0, 1000.0])
    # (workers in this process: they import this test module as it is)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:  # fmt: skip
        on_dask = sweep(push, cases, client.get_executor())
    assert on_dask.metrics == sweep(push, cases, ThreadPoolExecutor(1)).metrics
