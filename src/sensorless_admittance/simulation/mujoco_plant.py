"""MuJoCo as the plant: the same robot, integrated by a physics engine the library did not write.

:func:`mjcf_from_robot` writes an MJCF model from a :class:`RobotModel`: one body
per joint, placed and oriented as Pinocchio's joint placements, with the same
inertias (fixed links already merged by Pinocchio), hinge or slide joints along
the same axes, the same gravity. The two mass matrices agree to rounding
(tested). :class:`MujocoPlant` has :class:`~sensorless_admittance.Plant`'s
interface, so the :class:`~sensorless_admittance.Simulator` runs on either
(``Simulator(..., engine="mujoco")``).

With a :class:`MujocoTable` or :class:`MujocoWall`, the URDF's collision
geometry (meshes as MuJoCo meshes, whose convex hulls collide; boxes, spheres,
cylinders, capsules as primitives) touches a box through MuJoCo's soft contact
constraints (its ``solref`` and ``solimp`` set how stiff:
:func:`contact_stiffness` says in N/m and N·s/m); the true contact wrench on
the end effector's body goes into the log. The links do not collide with one
another. :class:`MujocoPush` pushes at a point of any body, applied by MuJoCo.
The library's environments still act as a wrench at the end effector
(``Jᵀ w``, applied as a generalized force), and the robot's smooth friction
models as passive joint torques. :class:`~sensorless_admittance.DryFriction`
becomes MuJoCo's ``frictionloss`` (its static level) and ``damping`` (its
viscous part).
Requires ``mujoco`` (``pip install "sensorless-admittance[mujoco]"``).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import as_vector, positive_real
from ..exceptions import (
    ModelLoadError,
    OptionalDependencyError,
    ParameterError,
    UnsupportedJointError,
)
from ..friction import DryFriction
from ..robot import RobotModel, find_frame
from .environments import Environment, NoContact
from .plant import EndEffectorMotion, Plant

__all__ = [
    "MujocoPlant",
    "MujocoPush",
    "MujocoTable",
    "MujocoWall",
    "collision_model",
    "contact_stiffness",
    "impedance",
    "mjcf_from_robot",
]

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


_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)  # MuJoCo's default impedance


def _check_contact(solref: tuple[float, float], solimp: tuple[float, ...], friction: float) -> None:
    if len(solref) != 2 or not all(np.isfinite(solref)) or min(solref) <= 0:
        raise ParameterError("solref", solref, "(time constant > 0 [s], damping ratio > 0)")
    if len(solimp) != 5 or not all(np.isfinite(solimp)):
        raise ParameterError("solimp", solimp, "five numbers (dmin, dmax, width, midpoint, power)")
    dmin, dmax, width, mid, power = solimp
    if not (0 < dmin <= dmax < 1) or width <= 0 or not (0 < mid < 1) or power < 1:
        raise ParameterError(
            "solimp", solimp, "0 < dmin <= dmax < 1, width > 0, 0 < midpoint < 1, power >= 1"
        )
    if not np.isfinite(friction) or friction < 0:
        raise ParameterError("friction", friction, "finite and >= 0")


@dataclass(frozen=True)
class MujocoWall:
    """A flat obstacle as MuJoCo geometry: a box whose face passes through ``point``.

    Attributes:
        point: World point at the centre of the face the robot touches [m].
        normal: The face's normal, into free space (normalised here).
        half_size: Half the face's width (horizontal) and height [m] (see :meth:`axes`).
        thickness: The box's depth behind the face [m].
        solref: MuJoCo's ``(time constant [s], damping ratio)`` of the contact;
            0.02 s is MuJoCo's default, smaller is stiffer
            (:func:`contact_stiffness` gives the N/m and N·s/m).
        solimp: MuJoCo's impedance ``(dmin, dmax, width [m], midpoint, power)``.
        friction: Sliding friction coefficient.
    """

    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    half_size: tuple[float, float] = (0.2, 0.2)
    thickness: float = 0.1
    solref: tuple[float, float] = (0.02, 1.0)
    solimp: tuple[float, float, float, float, float] = _SOLIMP
    friction: float = 1.0

    def __post_init__(self) -> None:
        n = np.asarray(self.normal, dtype=float)
        norm = float(np.linalg.norm(n)) if n.shape == (3,) else 0.0
        if not np.isfinite(norm) or norm < 1e-12:
            raise ParameterError("normal", self.normal, "a non-zero vector (3,)")
        object.__setattr__(self, "normal", tuple(float(x) for x in n / norm))
        if np.asarray(self.point, float).shape != (3,):
            raise ParameterError("point", self.point, "a point (3,) [m]")
        positive_real(self.thickness, "thickness")
        for h in self.half_size:
            positive_real(h, "half_size")
        _check_contact(self.solref, self.solimp, self.friction)

    def axes(self) -> np.ndarray:
        """The face's frame (3 x 3, columns): width, height, normal.

        The width is horizontal (world x for a face looking up or down), the
        height is in the vertical plane of the normal (world y for a table).
        """
        n = np.asarray(self.normal)
        across = np.cross([0.0, 0.0, 1.0], n)
        norm = float(np.linalg.norm(across))
        width = across / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
        return np.column_stack((width, np.cross(n, width), n))

    def geom(self, name: str) -> str:
        """The MJCF ``<geom>`` of the box (it decides the contact's parameters)."""
        n = np.asarray(self.normal)
        pos = np.asarray(self.point, float) - 0.5 * self.thickness * n
        q = pin.Quaternion(self.axes())
        size = [*self.half_size, 0.5 * self.thickness]
        return (
            f'<geom name="{name}" type="box" pos="{_numbers(pos)}" '
            f'quat="{_numbers([q.w, q.x, q.y, q.z])}" size="{_numbers(size)}" '
            f'contype="0" conaffinity="1" priority="1" solref="{_numbers(self.solref)}" '
            f'solimp="{_numbers(self.solimp)}" friction="{self.friction:.17g} 0.005 0.0001"/>'
        )


@dataclass(frozen=True)
class MujocoTable:
    """A table as MuJoCo geometry: a box whose top face is at ``height``.

    Attributes:
        height: World z of the top face [m].
        center: World (x, y) of its centre [m].
        half_size: Half its width and depth [m].
        solref: MuJoCo's ``(time constant [s], damping ratio)`` of the contact;
            0.02 s is MuJoCo's default, smaller is stiffer
            (:func:`contact_stiffness` gives the N/m and N·s/m).
        friction: Sliding friction coefficient.
        solimp: MuJoCo's impedance ``(dmin, dmax, width [m], midpoint, power)``.
    """

    height: float
    center: tuple[float, float] = (0.5, 0.0)
    half_size: tuple[float, float] = (0.4, 0.4)
    solref: tuple[float, float] = (0.02, 1.0)
    friction: float = 1.0
    solimp: tuple[float, float, float, float, float] = _SOLIMP

    def wall(self) -> MujocoWall:
        """The table as a :class:`MujocoWall` facing up."""
        cx, cy = self.center
        return MujocoWall((cx, cy, self.height), (0.0, 0.0, 1.0), self.half_size, 0.1,
                          self.solref, self.solimp, self.friction)  # fmt: skip

    def geom(self, name: str) -> str:
        """The MJCF ``<geom>`` of the box."""
        return self.wall().geom(name)


def impedance(solimp: tuple[float, ...], depth: float) -> float:
    """MuJoCo's constraint impedance ``d`` at a penetration ``depth`` [m] (0 < d < 1).

    From ``dmin`` at zero depth to ``dmax`` at ``width`` and beyond, along
    MuJoCo's polynomial sigmoid (``midpoint``, ``power``).
    """
    dmin, dmax, width, mid, power = solimp
    x = min(max(depth / width, 0.0), 1.0)
    if x >= 1.0:
        return dmax
    if power == 1.0:
        y = x
    elif x <= mid:
        y = x**power / mid ** (power - 1)
    else:
        y = 1.0 - (1.0 - x) ** power / (1.0 - mid) ** (power - 1)
    return dmin + y * (dmax - dmin)


def contact_stiffness(
    solref: tuple[float, float],
    solimp: tuple[float, ...],
    inverse_weight: float,
    depth: float | None = None,
) -> tuple[float, float]:
    r"""What a MuJoCo contact's ``solref``/``solimp`` mean in N/m and N·s/m.

    MuJoCo's soft contact asks the penetration ``r`` for the reference
    acceleration ``−b ṙ − k r``, with ``b = 2 / (d_max τ)`` and
    ``k = d / (d_max² τ² ζ²)`` (``τ, ζ = solref``, ``d`` the impedance at the
    depth, :func:`impedance`), and regularises the constraint by
    ``R = (1 − d) / d · Â``, with ``Â`` MuJoCo's approximation of the contact's
    inverse inertia (``body_invweight0``, taken at the model's zero
    configuration). The contact force then obeys

    .. math::

        f = K r + C \dot r \quad	ext{with}\quad K = k / R,\; C = b / R

    and the contact adds the inertia ``1 / R`` along its normal: the arm
    pressed on it moves as a mass–spring–damper of time constant about τ,
    whatever its mass. At a depth beyond ``width``
    ``K = 1 / (Â (1 − d_max) τ² ζ²)`` and ``C = 2 / (Â (1 − d_max) τ)``: with
    MuJoCo's defaults (τ = 0.02 s, ζ = 1, d_max = 0.95) that is
    ``5·10⁴ / Â`` N/m and ``2000 / Â`` N·s/m.

    Args:
        solref: ``(τ [s], ζ)``.
        solimp: ``(dmin, dmax, width [m], midpoint, power)``.
        inverse_weight: ``Â`` [1/kg] (:meth:`MujocoPlant.inverse_weight`).
        depth: Penetration [m]; ``None``: beyond the width (``d = d_max``).

    Returns:
        ``(K [N/m], C [N·s/m])``.
    """
    tau, zeta = solref
    dmax = solimp[1]
    d = dmax if depth is None else impedance(solimp, depth)
    k = d / (dmax**2 * tau**2 * zeta**2)
    b = 2.0 / (dmax * tau)
    r = (1.0 - d) / d * inverse_weight
    return k / r, b / r


def _mujoco_model(mj: Any, xml: str) -> Any:
    """MuJoCo's model of ``xml``; a mesh it cannot read is a :class:`ModelLoadError`."""
    try:
        return mj.MjModel.from_xml_string(xml)
    except ValueError as exc:
        found = re.search(r"no decoder found for mesh file '([^']+)'", str(exc))
        if found is None:
            raise
        path = found.group(1)
        raise ModelLoadError(
            f"MuJoCo cannot read the mesh {path} (it reads STL, OBJ and MSH): convert the "
            "robot's collision meshes, or use the library's plant (engine=\"pinocchio\") "
            "for contact with surfaces",
            path,
        ) from exc


def collision_model(robot: RobotModel) -> pin.GeometryModel:
    """The robot's collision geometry from its URDF, reduced like the robot.

    Raises:
        ModelLoadError: The robot was not loaded from a URDF, or its meshes are missing.
    """
    return robot.geometry_model("collision")


def _geoms(geometry: pin.GeometryModel) -> tuple[dict[int, list[str]], list[str]]:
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
            f'<geom name="{obj.name}" {form} {where} contype="1" conaffinity="0"/>'
        )
    return per_joint, assets


def mjcf_from_robot(
    robot: RobotModel,
    timestep: float = 1e-4,
    geometry: pin.GeometryModel | None = None,
    surfaces: Sequence[MujocoTable | MujocoWall] = (),
    *,
    armature: ArrayLike | None = None,
    damping: ArrayLike | None = None,
    frictionloss: ArrayLike | None = None,
) -> str:
    """An MJCF model of ``robot``: kinematic tree and inertias, optional collision geometry.

    Args:
        robot: The robot model.
        timestep: MuJoCo's step [s] (its RK4 integrator is used).
        geometry: Collision geometry (:func:`collision_model`); ``None``: none,
            and contacts are off.
        surfaces: Tables and walls to touch (need ``geometry``). Each decides
            the parameters of its contacts (``priority``); the links collide
            with them only, not with one another.
        armature: Rotor inertia per joint [kg·m²] (scalar or per joint);
            ``None``: the Pinocchio model's ``armature``.
        damping: Viscous joint damping [N·m·s/rad]; ``None``: a
            :class:`~sensorless_admittance.DryFriction`'s viscous part, else 0.
        frictionloss: Dry joint friction [N·m]; ``None``: a ``DryFriction``'s
            static level, else 0.
    """
    model = robot.model
    geoms, assets = _geoms(geometry) if geometry is not None else ({}, [])
    dry = robot.friction if isinstance(robot.friction, DryFriction) else None
    nv = model.nv

    def per_joint(value: ArrayLike | None, default: np.ndarray, name: str) -> np.ndarray:
        if value is None:
            return default
        arr = np.array(np.broadcast_to(np.asarray(value, dtype=float), (nv,)))
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise ParameterError(name, value, "finite and >= 0, scalar or per joint")
        return arr

    zero = np.zeros(nv)
    rotor = per_joint(armature, np.asarray(model.armature, dtype=float), "armature")
    viscous = per_joint(damping, dry.viscous if dry is not None else zero, "damping")
    static = per_joint(frictionloss, dry.static if dry is not None else zero, "frictionloss")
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
        j = model.joints[i].idx_v
        extra = (
            f' armature="{rotor[j]:.17g}" frictionloss="{static[j]:.17g}"'
            f' damping="{viscous[j]:.17g}"'
        )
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
    for k, surface in enumerate(surfaces):
        world.append(f"    {surface.geom(f'surface{k}')}")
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


@dataclass(frozen=True)
class MujocoPush:
    """A scripted push at a point of one of the robot's bodies, applied by MuJoCo.

    Attributes:
        profile: The push over time (e.g. a
            :class:`~sensorless_admittance.ScriptedPush`): its force, and its
            moment if any, in world axes; it is evaluated at the point's
            position with the frame's orientation and the point's twist.
        frame: A frame of the robot model (a link, a joint, the end effector)
            the point is fixed to.
        point: The point in that frame [m].
    """

    profile: Environment
    frame: str
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)


class MujocoPlant:
    """The arm integrated by MuJoCo, with :class:`~sensorless_admittance.Plant`'s interface.

    Args:
        robot: The robot model (its friction included, see the module docstring).
        environment: What pushes on the end effector (as a generalized force
            ``Jᵀ w``).
        timestep: MuJoCo's step [s]; :meth:`integrate` must be called with it.
        table: A table to touch (:class:`MujocoTable`).
        walls: Walls to touch (:class:`MujocoWall`).
        pushes: Pushes at points of the robot's bodies (:class:`MujocoPush`).
            Those on the end effector's body are part of :meth:`wrench`;
            those elsewhere are not (they are no wrench at the end effector),
            and the observer sees them only as much as they move the arm.
        armature, damping, frictionloss: MuJoCo's joint properties, scalar or
            per joint (see :func:`mjcf_from_robot`): what the controller's
            model may lack.

    Raises:
        ParameterError: A push names a frame the robot does not have.
    """

    def __init__(
        self,
        robot: RobotModel,
        environment: Environment | None = None,
        timestep: float = 1e-4,
        *,
        table: MujocoTable | None = None,
        walls: Sequence[MujocoWall] = (),
        pushes: Sequence[MujocoPush] = (),
        armature: ArrayLike | None = None,
        damping: ArrayLike | None = None,
        frictionloss: ArrayLike | None = None,
    ):
        mj = _mujoco()
        self.robot = robot
        self.environment = environment if environment is not None else NoContact()
        self.timestep = positive_real(timestep, "timestep")
        self.table = table
        self.walls = tuple(walls)
        self.surfaces: tuple[MujocoTable | MujocoWall, ...] = (
            *(() if table is None else (table,)),
            *self.walls,
        )
        geometry = collision_model(robot) if self.surfaces else None
        self._joints = {"armature": armature, "damping": damping, "frictionloss": frictionloss}
        self.xml = mjcf_from_robot(robot, self.timestep, geometry, self.surfaces, **self._joints)
        self.model = _mujoco_model(mj, self.xml)
        self.data = mj.MjData(self.model)
        self._mj = mj
        names = robot.model.names
        # contacts that act on the end effector: on its parent joint's body
        ee_joint = robot.model.frames[robot.ee_frame_id].parentJoint
        self._ee_body = int(mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_BODY, names[ee_joint]))
        self._contact = np.zeros(6)  # the contact wrench at the end effector, last step
        self._f6 = np.zeros(6)
        self._kinematics = Plant(robot.with_friction(None))  # end-effector motion only
        smooth = robot.friction is not None and not isinstance(robot.friction, DryFriction)
        self._friction = robot.friction if smooth else None
        self.pushes = tuple(pushes)
        self._push_at: list[tuple[int, int, int, np.ndarray]] = []  # frame, joint, body, point
        for push in self.pushes:
            fid = find_frame(robot.model, push.frame)
            joint = int(robot.model.frames[fid].parentJoint)
            body = int(mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_BODY, names[joint]))
            self._push_at.append((fid, joint, body, as_vector(push.point, 3, "point")))
        self._pin_data = robot.model.createData()
        self._qfrc = np.zeros(self.model.nv)

    def inverse_weight(self) -> float:
        """MuJoCo's inverse inertia ``Â`` of the end effector's body [1/kg].

        Its translational ``body_invweight0``, computed by MuJoCo at the
        zero configuration: the ``Â`` of :func:`contact_stiffness` for a
        contact between the end effector's body and a fixed surface.
        """
        return float(self.model.body_invweight0[self._ee_body, 0])

    def contact_stiffness(
        self, surface: MujocoTable | MujocoWall, depth: float | None = None
    ) -> tuple[float, float]:
        """``(K [N/m], C [N·s/m])`` of the end effector on ``surface``.

        See :func:`contact_stiffness`; ``depth`` as there.
        """
        return contact_stiffness(surface.solref, surface.solimp, self.inverse_weight(), depth)

    def clearance(self, q: np.ndarray, surface: int = 0) -> float:
        """Smallest distance between the robot's collision geometry and a surface at ``q`` [m].

        Negative when they overlap (by as much as the deepest overlap MuJoCo
        finds). Use it to place a table or a wall a given gap from the arm.

        Args:
            q: Joint positions.
            surface: Index in :attr:`surfaces` (the table first, then the walls).
        """
        mj, model, data = self._mj, self.model, self.data
        if not 0 <= surface < len(self.surfaces):
            raise ParameterError("surface", surface, f"an index below {len(self.surfaces)}")
        data.qpos[:] = self.robot.check_q(q)
        mj.mj_forward(model, data)
        target = int(mj.mj_name2id(model, mj.mjtObj.mjOBJ_GEOM, f"surface{surface}"))
        robot_geoms = np.flatnonzero(model.geom_contype == 1)
        far = 10.0
        return min(float(mj.mj_geomDistance(model, data, int(g), target, far, None))
                   for g in robot_geoms)  # fmt: skip

    def place_surface(self, index: int, q: np.ndarray, gap: float) -> MujocoTable | MujocoWall:
        """Move a surface along its normal until it is ``gap`` from the arm at ``q``; return it.

        MuJoCo's distance between a mesh and a box is inexact far from
        contact, so the surface is moved and measured again until the gap is
        within 1e-7 m (a few iterations). The plant's model is rebuilt with
        the surface where it ends.

        Args:
            index: Index in :attr:`surfaces` (the table first, then the walls).
            q: Joint positions.
            gap: Distance wanted [m]; negative overlaps.
        """
        mj, model = self._mj, self.model
        surface = self.surfaces[index] if 0 <= index < len(self.surfaces) else None
        if surface is None:
            raise ParameterError("index", index, f"an index below {len(self.surfaces)}")
        wall = surface.wall() if isinstance(surface, MujocoTable) else surface
        geom = int(mj.mj_name2id(model, mj.mjtObj.mjOBJ_GEOM, f"surface{index}"))
        normal = np.asarray(wall.normal)
        shift = 0.0
        for _ in range(50):
            error = self.clearance(q, index) - gap
            if abs(error) < 1e-7:
                break
            shift += error
            model.geom_pos[geom] += error * normal
        else:  # pragma: no cover - converges geometrically (ratio about 0.03 on the Panda)
            raise ParameterError("gap", gap, "a gap the surface can be placed at")
        x, y, z = (float(c) for c in np.asarray(wall.point) + shift * normal)
        placed: MujocoTable | MujocoWall
        if isinstance(surface, MujocoTable):
            self.table = table = replace(surface, height=z)
            placed = table
        else:
            placed = replace(surface, point=(x, y, z))
            self.walls = tuple(placed if w is surface else w for w in self.walls)
        surfaces = list(self.surfaces)
        surfaces[index] = placed
        self.surfaces = tuple(surfaces)
        self.xml = mjcf_from_robot(self.robot, self.timestep, collision_model(self.robot),
                                   self.surfaces, **self._joints)  # fmt: skip
        self.model = _mujoco_model(mj, self.xml)
        self.data = mj.MjData(self.model)
        return placed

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
        """True wrench (6,) at the end effector [N, N·m]: environment, contacts, pushes on it.

        The contact part is that of the last MuJoCo step (world axes, moments
        about the end-effector frame origin).
        """
        motion = self._kinematics.ee_motion(q, v)
        total = self.environment.wrench(t, *motion) + self._contact
        for push, (_, joint, _, _), world in zip(
            self.pushes, self._push_at, self._push_points(q, v), strict=True
        ):
            if joint == self.robot.model.frames[self.robot.ee_frame_id].parentJoint:
                w = push.profile.wrench(t, *world)
                total[:3] += w[:3]
                total[3:] += w[3:] + np.cross(world[0] - motion.position, w[:3])
        return total

    def _push_points(
        self, q: np.ndarray, v: np.ndarray
    ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per push: its point's world position, its frame's rotation, the point's twist."""
        if not self._push_at:
            return []
        model, data = self.robot.model, self._pin_data
        pin.forwardKinematics(model, data, q, v)
        out = []
        for fid, _, _, point in self._push_at:
            pose = pin.updateFramePlacement(model, data, fid)
            world = pose.act(point)
            twist = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            lin = twist.linear + np.cross(twist.angular, world - pose.translation)
            out.append((world, pose.rotation.copy(), np.concatenate((lin, twist.angular))))
        return out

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
            if self.pushes:  # mj_applyFT reads MuJoCo's kinematics: bring them to qj
                mj.mj_kinematics(model, data)
                mj.mj_comPos(model, data)
            for push, (_, _, body, _), world in zip(
                self.pushes, self._push_at, self._push_points(qj, vj), strict=True
            ):
                wp = push.profile.wrench(t + j * h, *world)
                if wp.any():
                    self._qfrc[:] = 0.0
                    mj.mj_applyFT(model, data, wp[:3], wp[3:], world[0], body, self._qfrc)
                    force += self._qfrc
            data.qfrc_applied[:] = force
            mj.mj_step(model, data)
        if self.surfaces:
            self._contact = self._contact_on_hand(kin.ee_motion(data.qpos, data.qvel).position)
        return np.array(data.qpos), np.array(data.qvel)
