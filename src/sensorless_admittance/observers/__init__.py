"""Observers of joint velocity and external force from joint positions only.

Plant, in the paper's state form with ``x1 = q`` and ``x2 = q̇``:

    ẋ1 = x2,    ẋ2 = g(x1) u + f(x1, x2) + d,
    g = M⁻¹,  f = −M⁻¹ (C(q, q̇) q̇ + G(q)),  d = M⁻¹ Jᵀ F_c

Each observer returns ``x̂2``, ``d̂``, ``τ̂_ext = M d̂`` and the task wrench
``F̂ = (Jᵀ)⁺ τ̂_ext`` (damped pseudo-inverse, paper eq. 12), with the robot
state it computed them at.
"""

from .base import Observer, ObserverEstimate
from .esmo import ExtendedSlidingModeObserver
from .eso import ExtendedStateObserver
from .kalman import KalmanObserver
from .linear import LinearObserver
from .momentum import MomentumObserver
from .nonlinear import NonlinearObserver
from .registry import OBSERVERS, available_observers, make_observer

__all__ = [
    "OBSERVERS",
    "ExtendedSlidingModeObserver",
    "ExtendedStateObserver",
    "KalmanObserver",
    "LinearObserver",
    "MomentumObserver",
    "NonlinearObserver",
    "Observer",
    "ObserverEstimate",
    "available_observers",
    "make_observer",
]
