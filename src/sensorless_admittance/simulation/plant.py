r"""The simulated arm and its encoders.

The plant integrates

.. math:: M(q)\ddot q + C(q,\dot q)\dot q + G(q) + \tau_f(\dot q) = u + J_6(q)^T w_{env}

with classical fixed-step RK4, the environment wrench evaluated at every
stage, the torque held over the step. A robot with :class:`DryFriction` sticks
and slips (Karnopp): a joint slower than the stick velocity is held (its
velocity driven to zero within a millisecond) while the torque that takes stays
below its static friction; beyond, it slides against its Coulomb level. The
encoders report the true position plus optional seeded Gaussian noise,
quantised to their resolution.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .._validation import positive_real
from ..friction import DryFriction
from ..robot import RobotModel
from .environments import Environment, NoContact

__all__ = ["Encoder", "EndEffectorMotion", "Plant"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class EndEffectorMotion(NamedTuple):
    """Where the end effector is and how it moves.

    Attributes:
        position: Frame origin in the world frame (3,) [m].
        rotation: Orientation, world from frame (3 x 3).
        twist: ``[linear velocity of the origin, angular velocity]``, world axes (6,)
            [m/s, rad/s].
    """

    position: np.ndarray
    rotation: np.ndarray
    twist: np.ndarray


class Plant:
    """Rigid-body plant with an environment, integrated with classical RK4.

    It owns its Pinocchio data, so it may share its robot model with the
    controller (or be given a different model, for model-error studies).

    Args:
        robot: Robot model of the plant.
        environment: What pushes on the end effector.
    """

    def __init__(self, robot: RobotModel, environment: Environment | None = None):
        self.robot = robot
        self.environment = environment if environment is not None else NoContact()
        self._model = robot.model
        self._data = robot.model.createData()
        self._fid = robot.ee_frame_id
        self._shape_J6 = (6, robot.nv)  # eigenpy gives a 6 x 1 Jacobian as a 1-D array
        self._friction = robot.friction

    def ee_motion(self, q: np.ndarray, v: np.ndarray) -> EndEffectorMotion:
        """End-effector pose and twist at ``(q, v)`` (inputs not checked)."""
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, q, v)
        oMf = pin.updateFramePlacement(model, data, self._fid)
        twist = pin.getFrameVelocity(model, data, self._fid, _LWA).vector
        return EndEffectorMotion(oMf.translation.copy(), oMf.rotation.copy(), twist.copy())

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """The end-effector frame Jacobian at ``q``, world-aligned (6 x n; inputs not checked)."""
        J6 = pin.computeFrameJacobian(self._model, self._data, q, self._fid, _LWA)
        return np.array(J6).reshape(self._shape_J6)

    def wrench(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Environment wrench (6,) at time ``t`` and state ``(q, v)`` [N, N·m]."""
        return self.environment.wrench(t, *self.ee_motion(q, v))

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``q̈`` under ``tau`` and the environment wrench at time ``t``."""
        w = self.wrench(t, q, v)
        J6 = pin.computeFrameJacobian(self._model, self._data, q, self._fid, _LWA)
        u = tau + J6.reshape(self._shape_J6).T @ w
        friction = self._friction
        if isinstance(friction, DryFriction):
            return self._stick_slip(q, v, u, friction)
        if friction is not None:
            u = u - friction.torque(v)
        return np.array(pin.aba(self._model, self._data, q, v, u))

    _STICK_TIME = 1e-3  # time over which a stuck joint's residual velocity is driven to zero [s]

    def _stick_slip(
        self, q: np.ndarray, v: np.ndarray, u: np.ndarray, friction: DryFriction
    ) -> np.ndarray:
        """``q̈`` with the joints in the stick window held while their static friction can."""
        model, data = self._model, self._data
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        b = u - pin.nonLinearEffects(model, data, q, v)
        stuck = np.abs(v) < friction.stick_velocity
        f = friction.sliding(v)
        a = np.zeros_like(v)
        for _ in range(v.size + 1):
            free = ~stuck
            a[:] = 0.0
            a[stuck] = -v[stuck] / self._STICK_TIME
            if free.any():
                rhs = b[free] - f[free] - M[np.ix_(free, stuck)] @ a[stuck]
                a[free] = np.linalg.solve(M[np.ix_(free, free)], rhs)
            if not stuck.any():
                break
            held = b[stuck] - M[stuck] @ a  # the friction it takes to hold them
            ratio = np.abs(held) / np.maximum(friction.static[stuck], 1e-12)
            if ratio.max() <= 1.0:
                break
            k = int(np.flatnonzero(stuck)[int(np.argmax(ratio))])  # the first to break free
            stuck[k] = False
            f[k] = friction.coulomb[k] * np.sign(held[int(np.argmax(ratio))])
        return a

    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One RK4 step of length ``h`` with ``tau`` held; returns ``(q, v)`` at ``t + h``."""
        acc = self.acceleration
        a1 = acc(t, q, v, tau)
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
        a2 = acc(t + 0.5 * h, q2, v2, tau)
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
        a3 = acc(t + 0.5 * h, q3, v3, tau)
        q4, v4 = q + h * v3, v + h * a3
        a4 = acc(t + h, q4, v4, tau)
        return (
            q + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4),
            v + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4),
        )

    def integrate(
        self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, steps: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """``steps`` RK4 steps of length ``h`` from time ``t`` (one control period)."""
        for j in range(steps):
            q, v = self.step(t + j * h, q, v, tau, h)
        return q, v


class Encoder:
    """Joint-position sensor: true position, optional Gaussian noise, quantisation.

    Args:
        noise: Standard deviation of the noise on q [rad].
        resolution: Quantisation step [rad]; 0 for none.
        seed: Seed of the noise generator.
    """

    def __init__(self, noise: float = 0.0, resolution: float = 0.0, seed: int | None = 0):
        self.noise = positive_real(noise, "encoder_noise", allow_zero=True)
        self.resolution = positive_real(resolution, "encoder_resolution", allow_zero=True)
        self._rng = np.random.default_rng(seed)

    def measure(self, q: np.ndarray) -> np.ndarray:
        """What the encoders report for the true position ``q``."""
        out = q
        if self.noise > 0:
            out = out + self._rng.normal(0.0, self.noise, q.shape)
        if self.resolution > 0:
            out = np.round(out / self.resolution) * self.resolution
        return out
