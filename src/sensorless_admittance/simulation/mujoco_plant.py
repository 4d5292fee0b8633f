"""MuJoCo as the plant: the same robot, integrated by a physics engine the library did not write.

:func:`mjcf_from_robot` writes an MJCF model from a :class:`RobotModel`: one body
per joint, placed and oriented as Pinocchio's joint placements, with the same
inertias (fixed links already merged by Pinocchio), hinge or slide joints along
the same axes, the same gravity. The two mass matrices agree to rounding
(tested). :class:`MujocoPlant` has :class:`~sensorless_admittance.Plant`'s
interface, so the :class:`~sensorless_admittance.Simulator` runs on either
(``Simulator(..., engine="mujoco")``).

This first version has no collision geometry: the environments act as they do on
the library's plant, as a wrench at the end effector (``Jᵀ w``, applied as a
generalized force), and the robot's smooth friction models act as passive joint
torques. :class:`~sensorless_admittance.DryFriction` becomes MuJoCo's
``frictionloss`` (its static level) and ``damping`` (its viscous part).
Requires ``mujoco`` (``pip install "sensorless-admittance[mujoco]"``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from .._validation import positive_real
from ..exceptions import OptionalDependencyError, UnsupportedJointError
from ..friction import DryFriction
from ..robot import RobotModel
from .environments import Environment, NoContact
from .plant import EndEffectorMotion, Plant

__all__ = ["MujocoPlant", "mjcf_from_robot"]

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - the extra is installed in the suite
        raise OptionalDependencyError("mujoco", "mujoco") from exc
    return mujoco


def _joint(model: pin.Model, i: int) -> tuple[str, tuple[float, ...]]:
    """MuJoCo joint type and axis of Pinocchio joint ``i``."""
    name = model.joints[i].shortname()
    for kind, mj in (("JointModelR", "hinge"), ("JointModelP", "slide")):
        if name in (kind + "X", kind + "Y", kind + "Z"):
            return mj, _AXES[name[-1]]
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        axis = tuple(float(a) for a in model.joints[i].extract().axis)
        return ("hinge" if "Revolute" in name else "slide"), axis
    raise UnsupportedJointError(f"joint {model.names[i]} ({name}) has no MuJoCo equivalent here",
                                [model.names[i]])  # fmt: skip


def _numbers(values: Any) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.ravel(values))


def mjcf_from_robot(robot: RobotModel, timestep: float = 1e-4) -> str:
    """An MJCF model of ``robot``'s kinematic tree and inertias (no geometry, no contacts).

    Args:
        robot: The robot model.
        timestep: MuJoCo's step [s] (its RK4 integrator is used).
    """
    model = robot.model
    dry = robot.friction if isinstance(robot.friction, DryFriction) else None
    children: dict[int, list[int]] = {}
    for i in range(1, model.njoints):
        children.setdefault(int(model.parents[i]), []).append(i)

    def body(i: int, depth: int) -> list[str]:
        pad = "  " * depth
        placement = model.jointPlacements[i]
        quat = pin.Quaternion(placement.rotation)
        kind, axis = _joint(model, i)
        inertia = model.inertias[i]
        full = inertia.inertia
        six = [full[0, 0], full[1, 1], full[2, 2], full[0, 1], full[0, 2], full[1, 2]]
        extra = ""
        if dry is not None:
            j = model.joints[i].idx_v
            extra = f' frictionloss="{dry.static[j]:.17g}" damping="{dry.viscous[j]:.17g}"'
        lines = [
            f'{pad}<body name="{model.names[i]}" pos="{_numbers(placement.translation)}" '
            f'quat="{_numbers([quat.w, quat.x, quat.y, quat.z])}">',
            f'{pad}  <joint name="{model.names[i]}" type="{kind}" axis="{_numbers(axis)}" '
            f'limited="false"{extra}/>',
            f'{pad}  <inertial pos="{_numbers(inertia.lever)}" mass="{inertia.mass:.17g}" '
            f'fullinertia="{_numbers(six)}"/>',
        ]  # fmt: skip
        for c in children.get(i, []):
            lines += body(c, depth + 1)
        lines.append(f"{pad}</body>")
        return lines

    g = model.gravity.linear
    tree = [line for c in children.get(0, []) for line in body(c, 2)]
    return "\n".join(
        [
            f'<mujoco model="{robot.ee_frame}">',
            '  <compiler angle="radian" balanceinertia="false"/>',
            f'  <option timestep="{timestep:.17g}" integrator="RK4" gravity="{_numbers(g)}">',
            '    <flag contact="disable"/>',
            "  </option>",
            "  <worldbody>",
            *tree,
            "  </worldbody>",
            "</mujoco>",
        ]
    )


class MujocoPlant:
    """The arm integrated by MuJoCo, with :class:`~sensorless_admittance.Plant`'s interface.

    Args:
        robot: The robot model (its friction included, see the module docstring).
        environment: What pushes on the end effector.
        timestep: MuJoCo's step [s]; :meth:`integrate` must be called with it.
    """

    def __init__(
        self, robot: RobotModel, environment: Environment | None = None, timestep: float = 1e-4
    ):
        mj = _mujoco()
        self.robot = robot
        self.environment = environment if environment is not None else NoContact()
        self.timestep = positive_real(timestep, "timestep")
        self.xml = mjcf_from_robot(robot, self.timestep)
        self.model = mj.MjModel.from_xml_string(self.xml)
        self.data = mj.MjData(self.model)
        self._mj = mj
        self._kinematics = Plant(robot.with_friction(None))  # end-effector motion only
        smooth = robot.friction is not None and not isinstance(robot.friction, DryFriction)
        self._friction = robot.friction if smooth else None

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo's joint-space inertia matrix at ``q``."""
        mj, data = self._mj, self.data
        data.qpos[:] = q
        mj.mj_forward(self.model, data)
        M = np.zeros((self.model.nv, self.model.nv))
        mj.mj_fullM(self.model, data, M)
        return M

    def bias_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """MuJoCo's ``C(q, v) v + G(q)`` (``qfrc_bias``) at ``(q, v)``."""
        mj, data = self._mj, self.data
        data.qpos[:], data.qvel[:] = q, v
        mj.mj_forward(self.model, data)
        return np.array(data.qfrc_bias)

    def ee_motion(self, q: np.ndarray, v: np.ndarray) -> EndEffectorMotion:
        """End-effector pose and twist at ``(q, v)``."""
        return self._kinematics.ee_motion(q, v)

    def wrench(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Environment wrench (6,) at time ``t`` and state ``(q, v)`` [N, N·m]."""
        return self.environment.wrench(t, *self._kinematics.ee_motion(q, v))

    def integrate(
        self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, steps: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """``steps`` MuJoCo steps of ``h`` from time ``t`` with ``tau`` held."""
        if abs(h - self.timestep) > 1e-12 * self.timestep:
            raise ValueError(f"MujocoPlant steps by {self.timestep} s, asked for {h}")
        mj, model, data = self._mj, self.model, self.data
        kin = self._kinematics
        data.qpos[:], data.qvel[:] = q, v
        for j in range(steps):
            qj, vj = np.array(data.qpos), np.array(data.qvel)
            w = self.wrench(t + j * h, qj, vj)
            force = tau.copy()
            if w.any():
                force += kin.jacobian(qj).T @ w
            if self._friction is not None:
                force -= self._friction.torque(vj)
            data.qfrc_applied[:] = force
            mj.mj_step(model, data)
        return np.array(data.qpos), np.array(data.qvel)
