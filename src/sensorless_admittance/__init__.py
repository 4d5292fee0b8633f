"""Force-sensorless admittance control of robot manipulators, on Pinocchio.

The plant ``M(q) q̈ + C(q, q̇) q̇ + G(q) = u + Jᵀ F_c`` is observed from joint
positions only: an observer returns the velocity ``x̂2`` and the disturbance
``d̂ ≈ M⁻¹ Jᵀ F_c``, hence ``F̂_c = (Jᵀ)⁺ M d̂``. An outer admittance loop
``M_d (ẍ_c − ẍ_d) + C_d (ẋ_c − ẋ_d) + K_d (x_c − x_d) = F̂_c`` turns that
estimate into a commanded trajectory ``x_c``; an inner backstepping loop
makes the end effector follow it (Dao, Kwak & Ahn, ICMT 2022).

Layout: the control core at the top level (robot model, task space,
dynamics, observers, admittance, backstepping, controller);
:mod:`sensorless_admittance.simulation` closes the loop in simulation;
:mod:`sensorless_admittance.visualization` draws it in meshcat (optional);
:mod:`sensorless_admittance.app` holds the scenarios, summaries, plots and the
command line, and is not loaded by ``import sensorless_admittance``.
"""

import logging

from .admittance import AdmittanceFilter, AdmittanceState
from .backstepping import BacksteppingLoop, InnerLoopOutput
from .controller import AdmittanceController
from .detection import FRANKA_JOINT_THRESHOLDS, CollisionDetector, CollisionThresholds
from .dynamics import RobotDynamics, RobotState
from .exceptions import (
    DivergenceError,
    FrameNotFoundError,
    InvalidArgumentError,
    InvalidAxisError,
    LogFileError,
    ModelLoadError,
    ModelMismatchError,
    NonFiniteError,
    NotAtRestError,
    NotResetError,
    OptionalDependencyError,
    OwnershipError,
    ParameterError,
    ParameterWarning,
    SensorlessAdmittanceError,
    SensorlessAdmittanceWarning,
    ShapeError,
    SimulationInterrupted,
    SingularityWarning,
    UnsupportedJointError,
    ViewerError,
)
from .friction import (
    DryFriction,
    Friction,
    SigmoidFriction,
    ViscousCoulomb,
    friction_from_dict,
    panda_friction,
)
from .identification import (
    ExcitationRecord,
    ExcitationTrajectory,
    IdentificationResult,
    IdentifiedPayload,
    ValidationReport,
    excitation_trajectory,
    identify,
    record_excitation,
)
from .observers import (
    OBSERVERS,
    ExtendedSlidingModeObserver,
    ExtendedStateObserver,
    MomentumObserver,
    NonlinearObserver,
    Observer,
    ObserverEstimate,
    available_observers,
    make_observer,
)
from .reference import ReferenceLimits, TaskTarget
from .robot import RobotModel
from .robot_data import planar_2dof_urdf
from .simulation import (
    CompositeEnvironment,
    DivergenceMonitor,
    DivergenceWatch,
    Encoder,
    Environment,
    NoContact,
    Plant,
    ScriptedPush,
    SimulationLog,
    Simulator,
    SpringDamperPlane,
    StepForce,
    SweepCaseError,
    SweepResult,
    grid,
    sweep,
)
from .stability import ContactStability, ContactStabilizer
from .status import Status
from .task import AXIS_NAMES, TaskSpace

logging.getLogger(__name__).addHandler(logging.NullHandler())

__version__ = "0.1.0"

__all__ = [
    "AXIS_NAMES",
    "FRANKA_JOINT_THRESHOLDS",
    "OBSERVERS",
    "AdmittanceController",
    "AdmittanceFilter",
    "AdmittanceState",
    "BacksteppingLoop",
    "CollisionDetector",
    "CollisionThresholds",
    "CompositeEnvironment",
    "ContactStability",
    "ContactStabilizer",
    "DivergenceError",
    "DivergenceMonitor",
    "DivergenceWatch",
    "DryFriction",
    "Encoder",
    "Environment",
    "ExcitationRecord",
    "ExcitationTrajectory",
    "ExtendedSlidingModeObserver",
    "ExtendedStateObserver",
    "FrameNotFoundError",
    "Friction",
    "IdentificationResult",
    "IdentifiedPayload",
    "InnerLoopOutput",
    "InvalidArgumentError",
    "InvalidAxisError",
    "LogFileError",
    "ModelLoadError",
    "ModelMismatchError",
    "MomentumObserver",
    "NoContact",
    "NonFiniteError",
    "NonlinearObserver",
    "NotAtRestError",
    "NotResetError",
    "Observer",
    "ObserverEstimate",
    "OptionalDependencyError",
    "OwnershipError",
    "ParameterError",
    "ParameterWarning",
    "Plant",
    "ReferenceLimits",
    "RobotDynamics",
    "RobotModel",
    "RobotState",
    "ScriptedPush",
    "SensorlessAdmittanceError",
    "SensorlessAdmittanceWarning",
    "ShapeError",
    "SigmoidFriction",
    "SimulationInterrupted",
    "SimulationLog",
    "Simulator",
    "SingularityWarning",
    "SpringDamperPlane",
    "Status",
    "StepForce",
    "SweepCaseError",
    "SweepResult",
    "TaskSpace",
    "TaskTarget",
    "UnsupportedJointError",
    "ValidationReport",
    "ViewerError",
    "ViscousCoulomb",
    "available_observers",
    "excitation_trajectory",
    "friction_from_dict",
    "grid",
    "identify",
    "make_observer",
    "panda_friction",
    "planar_2dof_urdf",
    "record_excitation",
    "sweep",
]
