"""Force-sensorless admittance control of robot manipulators, on Pinocchio.

The plant ``M(q) q̈ + C(q, q̇) q̇ + G(q) = u + Jᵀ F_c`` is observed from joint
positions only: an observer returns the velocity ``x̂2`` and the disturbance
``d̂ ≈ M⁻¹ Jᵀ F_c``, hence ``F̂_c = (Jᵀ)⁺ M d̂``. An outer admittance loop
``M_d (ẍ_c − ẍ_d) + C_d (ẋ_c − ẋ_d) + K_d (x_c − x_d) = F̂_c`` turns that
estimate into a commanded trajectory ``x_c``; an inner backstepping loop
makes the end effector follow it (Dao, Kwak & Ahn, ICMT 2022).

The top level holds what a control loop needs: the robot model, the
controller and its settings, an observer (by name, or the paper's), the
status and the targets, and the loop itself (:func:`run`, which drives a
robot behind an interface: :mod:`~sensorless_admittance.hardware`). The
rest is in its module: the observers
(:mod:`~sensorless_admittance.observers`), errors
(:mod:`~sensorless_admittance.exceptions`), friction models
(:mod:`~sensorless_admittance.friction`), identification
(:mod:`~sensorless_admittance.identification`), simulation
(:mod:`~sensorless_admittance.simulation`), the parts of the step
(:mod:`~sensorless_admittance.pipeline` lists them) and the meshcat viewer
(:mod:`~sensorless_admittance.visualization`, optional);
:mod:`sensorless_admittance.app` holds the scenarios, summaries, plots and the
command line, and is not loaded by ``import sensorless_admittance``.
"""

import logging

from . import admittance as admittance  # the modules the rest is reached through
from . import backstepping as backstepping
from . import detection as detection
from . import dynamics as dynamics
from . import exceptions as exceptions
from . import friction as friction
from . import hardware as hardware
from . import identification as identification
from . import observers as observers
from . import pipeline as pipeline
from . import simulation as simulation
from . import stability as stability
from . import task as task
from . import tuning as tuning
from .controller import AdmittanceController
from .detection import CollisionThresholds
from .exceptions import SensorlessAdmittanceError
from .loop import run
from .observers import NonlinearObserver, ObserverEstimate, available_observers, make_observer
from .reference import ReferenceLimits, TaskTarget
from .robot import RobotModel
from .robot_data import planar_2dof_urdf
from .stability import ContactStability
from .status import Status
from .task import AXIS_NAMES
from .tuning import ObserverTuning, tune_observer

logging.getLogger(__name__).addHandler(logging.NullHandler())

__version__ = "0.1.0"

__all__ = [
    "AXIS_NAMES",
    "AdmittanceController",
    "CollisionThresholds",
    "ContactStability",
    "NonlinearObserver",
    "ObserverEstimate",
    "ObserverTuning",
    "ReferenceLimits",
    "RobotModel",
    "SensorlessAdmittanceError",
    "Status",
    "TaskTarget",
    "available_observers",
    "make_observer",
    "planar_2dof_urdf",
    "run",
    "tune_observer",
]
