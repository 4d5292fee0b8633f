"""The robot interface: what the control loop needs of a robot, real or simulated.

A robot interface reads the joint positions with the robot's own time stamp,
takes a joint torque, and stops. It says what its drives add to the torque
they are sent (a Franka adds gravity) and its nominal period. The library's
simulated arm (:class:`~sensorless_admittance.simulation.SimulatedRobot`) and
the Franka (:class:`~sensorless_admittance.hardware.Franka`) are two; anything
with these members is one (:class:`RobotInterface` is a protocol: no base
class to derive from).
"""

from __future__ import annotations

import enum
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np


class Drives(enum.Enum):
    """What a robot's drives add to the torque the loop sends them."""

    NOTHING = "nothing"
    """The joints receive the torque sent (a bare plant, most research arms' current mode)."""
    GRAVITY = "gravity"
    """The drives add the robot's own gravity torque (a Franka: libfranka's torques
    are "without gravity and friction")."""
    GRAVITY_AND_FRICTION = "gravity and friction"
    """The drives add gravity and compensate their own friction."""


class Reading(NamedTuple):
    """One state of the robot, as the loop reads it.

    Attributes:
        time: The robot's own time stamp [s] (differences are the measured periods).
        q: Joint positions (nq,) [rad or m]: the only thing the controller uses.
        v: Measured joint velocities (nv,), where the robot reports them: logged only.
        tau: Measured joint torques (nv,) [N·m], where the robot reports them: logged only.
        wrench: The hand wrench the robot itself estimates (6,), world axes [N, N·m]
            (a Franka's ``O_F_ext_hat_K``, from its joint-torque sensors): logged only,
            to compare with the library's estimate.
        raw: The robot's own state object, for the interface's :meth:`RobotInterface.added`.
    """

    time: float
    q: np.ndarray
    v: np.ndarray | None = None
    tau: np.ndarray | None = None
    wrench: np.ndarray | None = None
    raw: Any = None


class Truth(NamedTuple):
    """What a simulated robot knows that a real one does not (logged by the loop).

    Attributes:
        q: True joint positions (nq,).
        v: True joint velocities (nv,).
        position: True hand position (3,) [m].
        rotation: True hand orientation (3 x 3).
        wrench: True environment wrench on the hand, world axes (6,) [N, N·m].
    """

    q: np.ndarray
    v: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    wrench: np.ndarray


@runtime_checkable
class RobotInterface(Protocol):
    """A robot the control loop (:func:`~sensorless_admittance.run`) can drive.

    Attributes:
        dt: The nominal control period [s].
        drives: What the drives add to the torque sent (:class:`Drives`).
    """

    dt: float
    drives: Drives

    def start(self) -> Reading:
        """Connect and start torque control; return the first reading."""
        ...

    def read(self) -> Reading:
        """Wait for the robot's next state and return it."""
        ...

    def write(self, tau: np.ndarray) -> None:
        """Send a joint torque (nv,) [N·m], in the drives' convention (without what they add).

        ``tau`` may be a read-only view valid during the call only: keep a copy.
        """
        ...

    def added(self, reading: Reading) -> np.ndarray:
        """The torque the drives add at this state (nv,) [N·m] (zeros for ``Drives.NOTHING``)."""
        ...

    def stop(self) -> None:
        """End the motion, the arm held by its brakes (idempotent: called on every way out)."""
        ...

    def truth(self) -> Truth | None:
        """The true state now, for the log, if the robot is simulated; ``None`` otherwise."""
        ...
