"""Force-sensorless admittance control of robot manipulators, on Pinocchio.

The plant ``M(q) q̈ + C(q, q̇) q̇ + G(q) = u + Jᵀ F_c`` is observed from joint
positions only: an observer returns the velocity ``x̂2`` and the disturbance
``d̂ ≈ M⁻¹ Jᵀ F_c``, hence ``F̂_c = (Jᵀ)⁺ M d̂``. An outer admittance loop
``M_d (ẍ_c − ẍ_d) + C_d (ẋ_c − ẋ_d) + K_d (x_c − x_d) = F̂_c`` turns that
estimate into a commanded trajectory ``x_c``; an inner backstepping loop
makes the end effector follow it (Dao, Kwak & Ahn, ICMT 2022).
"""

import logging

from .admittance import AdmittanceFilter
from .backstepping import BacksteppingLoop
from .controller import AdmittanceController, TaskTarget
from .environments import (
    CompositeEnvironment,
    Environment,
    NoContact,
    ScriptedPush,
    SpringDamperPlane,
    StepForce,
)
from .exceptions import (
    FrameNotFoundError,
    InvalidAxisError,
    ModelLoadError,
    NonFiniteError,
    OptionalDependencyError,
    ParameterError,
    SensorlessAdmittanceError,
    SensorlessAdmittanceWarning,
    ShapeError,
    UnsupportedJointError,
    ViewerError,
)
from .observers import (
    ExtendedSlidingModeObserver,
    ExtendedStateObserver,
    MomentumObserver,
    NonlinearObserver,
    Observer,
    ObserverEstimate,
)
from .robot import AXIS_NAMES, RobotModel, RobotState
from .simulator import Plant, SimulationLog, Simulator

logging.getLogger(__name__).addHandler(logging.NullHandler())

__version__ = "0.1.0"

__all__ = [
    "AXIS_NAMES",
    "AdmittanceController",
    "AdmittanceFilter",
    "BacksteppingLoop",
    "CompositeEnvironment",
    "Environment",
    "ExtendedSlidingModeObserver",
    "ExtendedStateObserver",
    "FrameNotFoundError",
    "InvalidAxisError",
    "ModelLoadError",
    "MomentumObserver",
    "NoContact",
    "NonFiniteError",
    "NonlinearObserver",
    "Observer",
    "ObserverEstimate",
    "OptionalDependencyError",
    "ParameterError",
    "Plant",
    "RobotModel",
    "RobotState",
    "ScriptedPush",
    "SensorlessAdmittanceError",
    "SensorlessAdmittanceWarning",
    "ShapeError",
    "SimulationLog",
    "Simulator",
    "SpringDamperPlane",
    "StepForce",
    "TaskTarget",
    "UnsupportedJointError",
    "ViewerError",
]
