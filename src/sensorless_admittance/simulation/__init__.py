"""Simulation: the plant (rigid-body dynamics and encoders), environments, the loop, its log.

Nothing here is needed to run the controller on a real arm; it closes the
loop in simulation with Pinocchio's forward dynamics.
"""

from .divergence import DivergenceMonitor, DivergenceWatch
from .environments import (
    CompositeEnvironment,
    Environment,
    NoContact,
    ScriptedPush,
    SpringDamperPlane,
    StepForce,
)
from .log import SimulationLog
from .plant import Encoder, EndEffectorMotion, Plant
from .simulated_robot import PeriodFn, SimulatedRobot
from .simulator import ReferenceFn, Simulator, StepCallback
from .sweep import SweepCaseError, SweepResult, grid, sweep

__all__ = [
    "CompositeEnvironment",
    "DivergenceMonitor",
    "DivergenceWatch",
    "Encoder",
    "EndEffectorMotion",
    "Environment",
    "NoContact",
    "PeriodFn",
    "Plant",
    "ReferenceFn",
    "ScriptedPush",
    "SimulatedRobot",
    "SimulationLog",
    "Simulator",
    "SpringDamperPlane",
    "StepCallback",
    "StepForce",
    "SweepCaseError",
    "SweepResult",
    "grid",
    "sweep",
]
