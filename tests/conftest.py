"""Shared fixtures: the robots the suite runs on, built from shipped files."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from sensorless_admittance import RobotModel

ROOT = Path(__file__).resolve().parents[1]
PLANAR_URDF = ROOT / "robots" / "planar_2dof.urdf"


@pytest.fixture(scope="session")
def planar() -> RobotModel:
    return RobotModel.from_urdf(PLANAR_URDF, "ee", axes=("x", "z"))


@pytest.fixture(scope="session")
def panda() -> RobotModel:
    return RobotModel.from_example_robot_data("panda", "panda_hand_tcp")


# Property-based tests: a few hundred cases per test by default, the full count in CI
# (.ci/run sets CI=true): FUZZ_PROFILE=ci selects it by hand.
settings.register_profile("default", max_examples=300, deadline=None)
settings.register_profile(
    "ci", max_examples=10_000, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(
    os.environ.get("FUZZ_PROFILE") or ("ci" if os.environ.get("CI") else "default")
)
