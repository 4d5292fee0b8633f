"""Identification of what the model lacks (joint friction, a payload) from a log.

From joint positions and applied torques only: :func:`excitation_trajectory`
makes a trajectory that excites every joint, :func:`run_excitation` follows it
on a robot through its interface (:func:`record_excitation` on a simulated
arm), :func:`identify` fits the parameters and validates them on held-out
samples. :func:`hidden_force` is what no fit changes: the force static friction
hides at rest.
"""

from .excitation import (
    ExcitationRecord,
    ExcitationTrajectory,
    excitation_trajectory,
    record_excitation,
    run_excitation,
)
from .fit import IdentificationResult, IdentifiedPayload, ValidationReport, identify
from .stiction import hidden_force

__all__ = [
    "ExcitationRecord",
    "ExcitationTrajectory",
    "IdentificationResult",
    "IdentifiedPayload",
    "ValidationReport",
    "excitation_trajectory",
    "hidden_force",
    "identify",
    "record_excitation",
    "run_excitation",
]
