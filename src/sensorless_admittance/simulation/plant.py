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

Where numba is installed, the joints are revolute or prismatic, the friction
is smooth (or none) and the environment is built from the library's own
(:meth:`Environment.compiled_form`), the whole integration runs in compiled
kernels (:mod:`~sensorless_admittance.simulation._plant_kernels`), which
compute the rigid-body dynamics themselves; the Python implementation below,
on Pinocchio's ``aba``, is the reference they are tested against, and the
fallback. The kernels read the model (inertias, armature, gravity) when the
plant is built.
"""

from __future__ import annotations

import operator
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from .._validation import positive_real
from ..exceptions import ParameterError, SensorlessAdmittanceError, ShapeError
from ..friction import DryFriction
from ..robot import RobotModel
from .environments import CompiledForm, CompositeEnvironment, Environment, NoContact

__all__ = ["Encoder", "EndEffectorMotion", "Plant"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_WORLD = pin.Convention.WORLD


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
        compiled: ``None`` (default): integrate with the compiled kernels
            where they can (numba installed, smooth friction or none, an
            environment with a compiled form), in Python elsewhere; ``True``:
            the kernels or a :class:`ParameterError` saying why not;
            ``False``: Python, the reference.
    """

    def __init__(
        self,
        robot: RobotModel,
        environment: Environment | None = None,
        *,
        compiled: bool | None = None,
    ):
        if compiled not in (None, True, False):
            raise ParameterError("compiled", compiled, "None, True or False")
        self.robot = robot
        self._model = robot.model
        self._data = robot.model.createData()
        self._fid = robot.ee_frame_id
        self._shape_J6 = (6, robot.nv)  # eigenpy gives a 6 x 1 Jacobian as a 1-D array
        self._friction = robot.friction
        self._want = compiled
        self._robot_reason = self._robot_unsupported()
        self._kernels: _CompiledPlant | None = None
        self._seen = -1  # the generation of its environment when it was last read
        self.environment = environment if environment is not None else NoContact()

    @property
    def environment(self) -> Environment:
        """What pushes on the end effector (may be replaced)."""
        return self._environment

    @environment.setter
    def environment(self, environment: Environment) -> None:
        if not isinstance(environment, Environment):
            raise ParameterError("environment", environment, "an Environment")
        previous = getattr(self, "_environment", None)
        self._environment = environment
        try:
            self._configure()
        except SensorlessAdmittanceError:  # refused (no kernel, a bad attribute): keep the last
            if previous is not None:
                self._environment = previous
            raise

    @property
    def compiled(self) -> bool:
        """Whether the plant integrates with the compiled kernels."""
        self._refresh()
        return self._kernels is not None

    def unsupported(self) -> str | None:
        """Why the plant cannot use the compiled kernels, or ``None`` if it can.

        (Whatever ``compiled`` asked: a ``compiled=False`` plant may be able to.)
        """
        if self._robot_reason is not None:
            return self._robot_reason
        env = self._environment
        if env.compiled_form() is None:
            parts = env.parts if isinstance(env, CompositeEnvironment) else ()
            culprit = next((p for p in parts if p.compiled_form() is None), env)
            return f"{type(culprit).__name__} has no compiled form"
        return None

    def _robot_unsupported(self) -> str | None:
        """Why the kernels cannot integrate this robot (any environment), or ``None``."""
        from .._jit import numba_available

        if not numba_available():
            return "numba is not installed"
        if isinstance(self._friction, DryFriction):
            return "stick-slip friction (DryFriction) is integrated in Python"
        if self._friction is not None and self._friction.compiled_form() is None:
            return f"the compiled plant cannot evaluate {type(self._friction).__name__}"
        return _joint_unsupported(self.robot)

    def _configure(self) -> None:
        """Give the kernels the environment (or choose Python), per ``compiled``."""
        seen = self._environment.generation()
        if self._want is not False:
            reason = self.unsupported()
            if reason is not None:
                if self._want:  # (raised again at the next call, until mended)
                    raise ParameterError("compiled", True, f"possible here: {reason}")
                self._kernels = None
            else:
                form = self._environment.compiled_form()
                assert form is not None
                if self._kernels is None:
                    self._kernels = _CompiledPlant(self.robot, form)
                else:
                    self._kernels.set_environment(form)
        self._seen = seen

    def _refresh(self) -> None:
        """Read the environment again if one of its attributes (or its parts') was set since."""
        if self._environment.generation() != self._seen:
            self._configure()

    def ee_motion(self, q: np.ndarray, v: np.ndarray) -> EndEffectorMotion:
        """End-effector pose and twist at ``(q, v)``."""
        self._refresh()
        if self._kernels is not None:
            return self._kernels.ee_motion(q, v)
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
        self._refresh()
        if self._kernels is not None:
            return self._kernels.wrench(t, q, v)
        return self.environment.wrench(t, *self.ee_motion(q, v))

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``q̈`` under ``tau`` and the environment wrench at time ``t``."""
        self._refresh()
        if self._kernels is not None:
            return self._kernels.acceleration(t, q, v, tau)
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
        return self.integrate(t, q, v, tau, h, 1)

    def integrate(
        self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, steps: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """``steps`` RK4 steps of length ``h`` from time ``t`` (one control period)."""
        self._refresh()
        if self._kernels is not None:
            return self._kernels.integrate(t, q, v, tau, h, steps)
        for j in range(steps):
            q, v = self._rk4(t + j * h, q, v, tau, h)
        return q, v

    def _rk4(
        self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One RK4 step in Python (the reference of the kernels' ``integrate``)."""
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


_JOINTS = {
    "JointModelRX": (0, (1.0, 0.0, 0.0)),
    "JointModelRY": (0, (0.0, 1.0, 0.0)),
    "JointModelRZ": (0, (0.0, 0.0, 1.0)),
    "JointModelPX": (1, (1.0, 0.0, 0.0)),
    "JointModelPY": (1, (0.0, 1.0, 0.0)),
    "JointModelPZ": (1, (0.0, 0.0, 1.0)),
    "JointModelRevoluteUnaligned": (0, None),
    "JointModelPrismaticUnaligned": (1, None),
}  # the joints the kernels integrate: kind (0 revolute, 1 prismatic) and axis


def _joint_unsupported(robot: RobotModel) -> str | None:
    """Why the kernels cannot integrate this robot's joints, or ``None``."""
    model = robot.model
    for j in range(1, model.njoints):
        name = model.joints[j].shortname()
        if name not in _JOINTS:
            return f"the compiled plant has no kernel for {name} (joint {model.names[j]})"
    if model.frames[robot.ee_frame_id].parentJoint == 0:
        return "the end-effector frame is fixed to the world"
    return None


class _CompiledPlant:
    """The plant's dynamics, environment and RK4 on the kernels (see ``_plant_kernels``).

    The model is read once into one float buffer, beside the kernels'
    workspace; a whole integration over a control period is one call.
    """

    def __init__(self, robot: RobotModel, form: CompiledForm):
        from . import _plant_kernels as kern

        self._kern = kern
        self._motion, self._wrench, self._acc, self._integrate = kern.compiled()
        model = robot.model
        self._n = n = robot.nv
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        parents, kinds = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        axes, placements = np.zeros((n, 3)), []
        inertias = []
        for j in range(1, model.njoints):  # one coordinate each (_joint_unsupported checked)
            i = model.joints[j].idx_v
            kind, axis = _JOINTS[model.joints[j].shortname()]
            if axis is None:  # unaligned: the axis is the motion subspace's
                S = np.array(data.joints[j].S).ravel()
                axes[i] = S[3:] if kind == 0 else S[:3]
            else:
                axes[i] = axis
            parent = model.parents[j]
            parents[i] = model.joints[parent].idx_v if parent > 0 else -1
            kinds[i] = kind
            placements.append(model.jointPlacements[j])
            inertias.append(model.inertias[j])
        frame = model.frames[robot.ee_frame_id]
        self._fixed: dict[str, Any] = {
            "axis": axes,
            "Rj": [pl.rotation.ravel() for pl in placements],
            "pj": [pl.translation for pl in placements],
            "mass": [inertia.mass for inertia in inertias],
            "com": [inertia.lever for inertia in inertias],
            "inertia": [inertia.inertia.ravel() for inertia in inertias],
            "armature": model.armature.copy(),  # (the model's own arrays are live views)
            "R_f": frame.placement.rotation.copy(),
            "p_f": frame.placement.translation.copy(),
            "grav": model.gravity.vector.copy(),
        }
        self._ints_fixed = {
            "frame": model.joints[frame.parentJoint].idx_v,
            "parents": parents,
            "kinds": kinds,
        }
        friction = robot.friction
        self._friction_kind = 0
        if friction is not None:
            f_form = friction.compiled_form()
            assert f_form is not None  # Plant.unsupported checked
            self._friction_kind, self._fixed["fric"] = f_form
        self._layout: list[tuple[int, int]] | None = None  # the environment's parts' kinds, sizes
        self._w: Any = None  # the named views of the float buffer (set_environment)
        self.set_environment(form)

    def set_environment(self, form: CompiledForm) -> None:
        """This environment's parameters; new buffers if its parts are others."""
        kern, n = self._kern, self._n
        env = np.concatenate([p for _, p in form]) if form else np.zeros(0)
        layout = [(kind, params.size) for kind, params in form]
        if layout == self._layout:  # the same parts: new numbers only
            self._w.env[:] = env
            return
        self._layout = layout
        ints = np.zeros(kern.I_TABLE + 2 * n + 2 * len(form), dtype=np.int64)
        ints[kern.I_N], ints[kern.I_FRICTION] = n, self._friction_kind
        ints[kern.I_PARTS], ints[kern.I_ENV_SIZE] = len(form), env.size
        ints[kern.I_FRAME] = self._ints_fixed["frame"]
        ints[kern.I_TABLE : kern.I_TABLE + n] = self._ints_fixed["parents"]
        ints[kern.I_TABLE + n : kern.I_TABLE + 2 * n] = self._ints_fixed["kinds"]
        table = kern.I_TABLE + 2 * n
        offset = 0
        for i, (kind, params) in enumerate(form):
            ints[table + 2 * i], ints[table + 2 * i + 1] = kind, offset
            offset += params.size
        bound = 64 + 100 * n + 2 * n * n + env.size  # more than the views take (never read)
        size = kern.views(np.empty(bound), n, env.size)[1]
        F = np.zeros(size)
        w = kern.views(F, n, env.size)[0]
        for name, value in self._fixed.items():
            getattr(w, name)[:] = value
        w.env[:] = env
        self._F, self._ints, self._w = F, ints, w

    def _vector(self, x: Any, name: str) -> np.ndarray:
        """``x`` as the C-contiguous float vector of n the kernels take."""
        if not (type(x) is np.ndarray and x.dtype == np.float64 and x.flags.c_contiguous):
            x = np.ascontiguousarray(x, dtype=float)
        if x.shape != (self._n,):
            raise ShapeError(name, (self._n,), x.shape)
        return x

    def ee_motion(self, q: Any, v: Any) -> EndEffectorMotion:
        self._motion(self._vector(q, "q"), self._vector(v, "v"), self._F, self._ints)
        w = self._w
        return EndEffectorMotion(w.pos.copy(), w.rot.copy(), w.twist.copy())

    def wrench(self, t: float, q: Any, v: Any) -> np.ndarray:
        self._wrench(float(t), self._vector(q, "q"), self._vector(v, "v"), self._F, self._ints)
        return self._w.wrench.copy()

    def acceleration(self, t: float, q: Any, v: Any, tau: Any) -> np.ndarray:
        q, v, tau = self._vector(q, "q"), self._vector(v, "v"), self._vector(tau, "tau")
        try:
            self._acc(float(t), q, v, tau, self._F, self._ints)
        except ZeroDivisionError:  # a singular mass matrix: what aba gives, NaN
            return np.full(self._n, np.nan)
        return self._w.qdd.copy()

    def integrate(
        self, t: float, q: Any, v: Any, tau: Any, h: float, steps: int
    ) -> tuple[np.ndarray, np.ndarray]:
        q, v, tau = self._vector(q, "q"), self._vector(v, "v"), self._vector(tau, "tau")
        steps = operator.index(steps)
        if steps < 1:
            return q.copy(), v.copy()
        try:
            self._integrate(float(t), float(h), steps, q, v, tau, self._F, self._ints)
        except ZeroDivisionError:  # a singular mass matrix: the state is lost, as with aba
            nan = np.full(self._n, np.nan)
            return nan, nan.copy()
        return self._w.qs.copy(), self._w.vs.copy()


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
