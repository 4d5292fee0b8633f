"""Force-sensorless admittance control of robot manipulators, on Pinocchio."""

from .robot import AXIS_NAMES, RobotModel, RobotState

__all__ = ["AXIS_NAMES", "RobotModel", "RobotState"]
