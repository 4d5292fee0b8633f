"""Shared fixtures: the robots the suite runs on, built from shipped files."""

from __future__ import annotations

from pathlib import Path

import pytest

from sensorless_admittance import RobotModel

ROOT = Path(__file__).resolve().parents[1]
PLANAR_URDF = ROOT / "robots" / "planar_2dof.urdf"


@pytest.fixture(scope="session")
def planar() -> RobotModel:
    return RobotModel.from_urdf(PLANAR_URDF, "ee", axes=("x", "z"))


@pytest.fixture(scope="session")
def panda() -> RobotModel:
    return RobotModel.from_example_robot_data("panda", "panda_hand_tcp")
