"""Robots behind an interface: the protocol the control loop drives, and a Franka.

:class:`RobotInterface` is what :func:`sensorless_admittance.run` needs of a
robot; :class:`~sensorless_admittance.simulation.SimulatedRobot` implements it
in simulation, :class:`Franka` (the ``franka`` extra: ``pylibfranka``) on a
Franka Research 3 or Panda.
"""

from .franka import Franka, RealtimeWarning
from .interface import Drives, Reading, RobotInterface, Truth

__all__ = ["Drives", "Franka", "Reading", "RealtimeWarning", "RobotInterface", "Truth"]
