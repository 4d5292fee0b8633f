"""MuJoCo as the plant: the same robot, integrated by a physics engine the library did not write.

:func:`mjcf_from_robot` writes an MJCF model from a :class:`RobotModel`: one body
per joint, placed and oriented as Pinocchio's joint placements, with the same
inertias (fixed links already merged by Pinocchio), hinge or slide joints along
the same axes, the same gravity. The two mass matrices agree to rounding
(tested). :class:`MujocoPlant` has :class:`~sensorless_admittance.Plant`'s
interface, so the :class:`~sensorless_admittance.Simulator` runs on either
(``Simulator(..., engine="mujoco")``).

With a :class:`MujocoTable`, the URDF's collision geometry (meshes as MuJoCo
meshes, whose convex hulls collide; boxes, spheres, cylinders, capsules as
primitives) touches a box through MuJoCo's soft contact constraints (its
``solref`` sets how stiff); the true contact wrench on the end effector's body
goes into the log. The links do not collide with one another. The library's
environments still act as a wrench at the end effector (``Jᵀ w``, applied as a
generalized force), and the robot's smooth friction models as passive joint
torques. :class:`~sensorless_admittance.DryFriction` becomes MuJoCo's
``frictionloss`` (its static level) and ``damping`` (its viscous part).
Requires ``mujoco`` (``pip install "sensorless-admittance[mujoco]"``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from .._validation import positive_real
from ..exceptions import OptionalDependencyError, UnsupportedJointError
from ..friction import DryFriction
from ..robot import RobotModel
from .environments import Environment, NoContact
from .plant import EndEffectorMotion, Plant

__all__ = ["MujocoPlant", "MujocoTable", "collision_model", "mjcf_from_robot"]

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


@dataclass(frozen=True)
class MujocoTable:
    """A table as MuJoCo geometry: a box whose top face is at ``height``.

    Attributes:
        height: World z of the top face [m].
        center: World (x, y) of its centre [m].
        half_size: Half its width and depth [m].
        solref: MuJoCo's ``(time constant [s], damping ratio)`` of the contact;
            0.02 s is MuJoCo's default, smaller is stiffer.
        friction: Sliding friction coefficient.
    """

    height: float
    center: tuple[float, float] = (0.5, 0.0)
    half_size: tuple[float, float] = (0.4, 0.4)
    solref: tuple[float, float] = (0.02, 1.0)
    friction: float = 1.0


def collision_model(robot: RobotModel) -> pin.GeometryModel:
    """The robot's collision geometry from its URDF, reduced like the robot.

    Raises:
        ModelLoadError: The robot was not loaded from a URDF, or its meshes are missing.
    """
    return robot.geometry_model("collision")


def _geoms(geometry: pin.GeometryModel, solref: str) -> tuple[dict[int, list[str]], list[str]]:
    """MJCF geoms per joint body, and the mesh assets they need."""
    per_joint: dict[int, list[str]] = {}
    assets: list[str] = []
    for k, obj in enumerate(geometry.geometryObjects):
        shape = obj.geometry
        quat = pin.Quaternion(obj.placement.rotation)
        where = (
            f'pos="{_numbers(obj.placement.translation)}" '
            f'quat="{_numbers([quat.w, quat.x, quat.y, quat.z])}"'
        )
        kind = type(shape).__name__
        if obj.meshPath and kind.startswith("BVHModel"):
            assets.append(f'    <mesh name="m{k}" file="{obj.meshPath}" '
                          f'scale="{_numbers(obj.meshScale)}"/>')  # fmt: skip
            form = f'type="mesh" mesh="m{k}"'
        elif kind == "Box":
            form = f'type="box" size="{_numbers(shape.halfSide)}"'
        elif kind == "Sphere":
            form = f'type="sphere" size="{shape.radius:.17g}"'
        elif kind in ("Cylinder", "Capsule"):
            form = f'type="{kind.lower()}" size="{shape.radius:.17g} {shape.halfLength:.17g}"'
        else:
            continue  # no MuJoCo equivalent: it does not collide
        per_joint.setdefault(int(obj.parentJoint), []).append(
            f'<geom name="{obj.name}" {form} {where} contype="1" conaffinity="0" '
            f'solref="{solref}"/>'
        )
    return per_joint, assets


def mjcf_from_robot(
    robot: RobotModel,
    timestep: float = 1e-4,
    geometry: pin.GeometryModel | None = None,
    table: MujocoTable | None = None,
) -> str:
    """An MJCF model of ``robot``: kinematic tree and inertias, optional collision geometry.

    Args:
        robot: The robot model.
        timestep: MuJoCo's step [s] (its RK4 integrator is used).
        geometry: Collision geometry (:func:`collision_model`); ``None``: none,
            and contacts are off.
        table: A table to touch (needs ``geometry``).
    """
    model = robot.model
    solref = _numbers(table.solref if table is not None else (0.02, 1.0))
    geoms, assets = _geoms(geometry, solref) if geometry is not None else ({}, [])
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
        lines += [f"{pad}  {g}" for g in geoms.get(i, [])]
        for c in children.get(i, []):
            lines += body(c, depth + 1)
        lines.append(f"{pad}</body>")
        return lines

    g = model.gravity.linear
    tree = [line for c in children.get(0, []) for line in body(c, 2)]
    world = [f"    {g_}" for g_ in geoms.get(0, [])]
    if table is not None:
        (cx, cy), (hx, hy) = table.center, table.half_size
        cz = table.height - 0.05
        world.append(
            f'    <geom name="table" type="box" pos="{cx:.17g} {cy:.17g} {cz:.17g}" '
            f'size="{hx:.17g} {hy:.17g} 0.05" contype="0" conaffinity="1" solref="{solref}" '
            f'friction="{table.friction:.17g} 0.005 0.0001"/>'
        )
    contact = "" if geometry is not None else '    <flag contact="disable"/>'
    return "\n".join(
        [
            f'<mujoco model="{robot.ee_frame}">',
            '  <compiler angle="radian" balanceinertia="false" inertiafromgeom="false"/>',
            f'  <option timestep="{timestep:.17g}" integrator="RK4" gravity="{_numbers(g)}">',
            *([contact] if contact else []),
            "  </option>",
            *(["  <asset>", *assets, "  </asset>"] if assets else []),
            "  <worldbody>",
            *world,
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
        self,
        robot: RobotModel,
        environment: Environment | None = None,
        timestep: float = 1e-4,
        *,
        table: MujocoTable | None = None,
    ):
        mj = _mujoco()
        self.robot = robot
        self.environment = environment if environment is not None else NoContact()
        self.timestep = positive_real(timestep, "timestep")
        geometry = collision_model(robot) if table is not None else None
        self.table = table
        self.xml = mjcf_from_robot(robot, self.timestep, geometry, table)
        self.model = mj.MjModel.from_xml_string(self.xml)
        self.data = mj.MjData(self.model)
        self._mj = mj
        # contacts that act on the end effector: on its parent joint's body
        ee_joint = robot.model.frames[robot.ee_frame_id].parentJoint
        self._ee_body = int(mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_BODY,
                                          robot.model.names[ee_joint]))  # fmt: skip
        self._contact = np.zeros(6)  # the contact wrench at the end effector, last step
        self._f6 = np.zeros(6)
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
        """True wrench (6,) at the end effector [N, N·m]: the environment's and MuJoCo's contacts.

        The contact part is that of the last MuJoCo step (world axes, moments
        about the end-effector frame origin).
        """
        return self.environment.wrench(t, *self._kinematics.ee_motion(q, v)) + self._contact

    def contact_wrench(self) -> np.ndarray:
        """The wrench MuJoCo's contacts put on the end effector in the last step [N, N·m]."""
        return self._contact.copy()

    def _contact_on_hand(self, p_ee: np.ndarray) -> np.ndarray:
        mj, model, data = self._mj, self.model, self.data
        total = np.zeros(6)
        for i in range(data.ncon):
            c = data.contact[i]
            b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
            if self._ee_body not in (b1, b2):
                continue
            mj.mj_contactForce(model, data, i, self._f6)
            frame = np.asarray(c.frame).reshape(3, 3)  # rows: normal, tangents (world)
            f = frame.T @ self._f6[:3]  # on geom2, from geom1
            if b1 == self._ee_body:
                f = -f
            total[:3] += f
            total[3:] += np.cross(np.asarray(c.pos) - p_ee, f)
        return total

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
            motion = kin.ee_motion(qj, vj)
            w = self.environment.wrench(t + j * h, *motion)
            force = tau.copy()
            if w.any():
                force += kin.jacobian(qj).T @ w
            if self._friction is not None:
                force -= self._friction.torque(vj)
            data.qfrc_applied[:] = force
            mj.mj_step(model, data)
        if self.table is not None:
            self._contact = self._contact_on_hand(kin.ee_motion(data.qpos, data.qvel).position)
        return np.array(data.qpos), np.array(data.qvel)
