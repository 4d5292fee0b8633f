"""One registry of the observers, by the names the command line and scenarios use."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

from ..exceptions import ParameterError
from ..robot import RobotModel
from .base import Observer
from .esmo import ExtendedSlidingModeObserver
from .eso import ExtendedStateObserver
from .kalman import KalmanObserver
from .momentum import MomentumObserver
from .nonlinear import NonlinearObserver

OBSERVERS: Mapping[str, type[Observer]] = MappingProxyType(
    {
        "proposed": NonlinearObserver,
        "eso": ExtendedStateObserver,
        "esmo": ExtendedSlidingModeObserver,
        "momentum": MomentumObserver,
        "kalman": KalmanObserver,
    }
)
"""Observer classes by name: the paper's proposed observer (eq. 5), its two
baselines, the generalized momentum observer and the Kalman disturbance observer."""


def available_observers() -> tuple[str, ...]:
    """The names :func:`make_observer` accepts, in the registry's order."""
    return tuple(OBSERVERS)


def make_observer(name: str, robot: RobotModel, **params: Any) -> Observer:
    """Build the observer registered as ``name`` on ``robot``.

    Args:
        name: One of :func:`available_observers`.
        robot: The robot model.
        **params: Constructor arguments of that class (``omega=`` for the
            proposed observer, the ESO, the ESMO and the Kalman observer;
            ``gain=`` for the momentum observer).

    Raises:
        ParameterError: Unknown name; the message lists the valid ones.
    """
    try:
        cls = OBSERVERS[name]
    except KeyError:
        raise ParameterError("observer", name, f"one of {list(OBSERVERS)}") from None
    return cls(robot, **params)
