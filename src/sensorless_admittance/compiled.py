"""The compiled control step: the controller's state in arrays, numba kernels over them.

:class:`CompiledStep` is what an
:class:`~sensorless_admittance.AdmittanceController` built with
``compiled=True`` (or by default) steps with. It computes what the numpy
step computes (the reference; tests compare the two to 1e-10 per step and
1e-8 over closed-loop runs), with the rigid-body algorithms reduced to
``rnea(q, x̂2, 0)`` and ``crba(q, WORLD)`` on its own ``pin.Data``, and the
rest in :mod:`sensorless_admittance._kernels`, on preallocated buffers.

The controller's state lives in the buffers while the controller steps;
whatever reads or changes it through the Python objects (the estimate, the
admittance, ``set_payload``, ``tare``) first brings the objects up to date
(:meth:`CompiledStep.store`), and the next step reads them back
(:meth:`CompiledStep.load`). Neither runs in a loop that only calls
``step``, ``set_reference``, ``tau`` and ``status``.

The kernels are compiled when the first step is built (``AdmittanceController``'s
construction imports them), never inside a ``step``. The first build on a machine takes
tens of seconds (44 s on the project's; ``benchmarks/step_time.py`` prints
it); numba caches the machine code where a cache folder is writable
(``__pycache__`` beside the library, or ``NUMBA_CACHE_DIR``), and later
processes load it in a fraction of a second. Where none is writable the
kernels are compiled in every process, and nothing fails. See docs/speed.md.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ._validation import readonly
from .admittance import AdmittanceState
from .backstepping import InnerLoopOutput
from .dynamics import RobotState
from .exceptions import NonFiniteError, NotResetError
from .observers.base import LinearObserver, ObserverEstimate
from .observers.esmo import ExtendedSlidingModeObserver
from .observers.momentum import MomentumObserver
from .reference import TaskTarget
from .status import Status

if TYPE_CHECKING:
    from .controller import AdmittanceController

__all__ = ["CompiledStep", "numba_available", "unsupported"]

_WORLD = pin.Convention.WORLD
_FLOAT = np.dtype(np.float64)


_STATUSES: dict[int, Status] = {}


def _status(bits: int) -> Status:
    """``Status(bits)``, remembered (the enum's own constructor takes a microsecond)."""
    status = _STATUSES.get(bits)
    if status is None:
        status = _STATUSES[bits] = Status(bits)
    return status


def numba_available() -> bool:
    """Whether numba can be imported (the compiled step needs it)."""
    return importlib.util.find_spec("numba") is not None


def unsupported(controller: AdmittanceController) -> str | None:
    """Why ``controller`` cannot use the compiled step, or ``None`` if it can."""
    if not numba_available():
        return "numba is not installed"
    robot = controller.robot
    if robot.nq != robot.nv:
        return "the compiled step needs nq == nv (no continuous or free joints)"
    obs = controller._observer
    if not isinstance(obs, (LinearObserver, ExtendedSlidingModeObserver, MomentumObserver)):
        return f"the compiled step has no kernel for {type(obs).__name__}"
    if robot.friction is not None and robot.friction.compiled_form() is None:
        return f"the compiled step cannot evaluate {type(robot.friction).__name__}"
    return None


def _numpy_views(buf: np.ndarray, views: Any) -> Any:
    """The kernels' views of ``buf`` as numpy views of it (they hold a reference to it)."""
    base = buf.ctypes.data
    out = []
    for view in views:
        start = (view.ctypes.data - base) // buf.itemsize
        out.append(buf[start : start + view.size].reshape(view.shape))
    return type(views)(*out)


class CompiledStep:
    """One controller's step, compiled (see the module docstring).

    Args:
        controller: The controller; its settings are read now, its state by
            :meth:`load`.

    Raises:
        ImportError: numba is not installed.
        ParameterError: The controller has a part with no kernel (see
            :func:`unsupported`).
    """

    #: ``step(q)``: the torque for the measured ``q`` (read-only). While the buffers wait for
    #: the controller's objects (:attr:`stale`) it calls :attr:`reload` instead.
    step: Callable[[Any], np.ndarray]

    #: ``reload(q)``: what ``step`` calls while :attr:`stale` (the controller loads, steps).
    reload: Callable[[Any], np.ndarray]

    def __init__(self, controller: AdmittanceController):
        from . import _kernels as kern

        reason = unsupported(controller)
        if reason is not None:
            from .exceptions import ParameterError

            raise ParameterError("compiled", True, f"possible here: {reason}")
        self._kern = kern
        # q is a float vector of nq (checked in the step), the buffers are the engine's own
        self._observe, self._control = (
            kern.entry_point(kern.observe),
            kern.entry_point(kern.control),
        )
        robot = controller.robot
        self._robot = robot
        n, m = robot.nv, robot.task_dim
        obs = controller._observer
        if isinstance(obs, LinearObserver):
            kind, order, rows = kern.OBS_LINEAR, obs._k, obs._k + 3
        elif isinstance(obs, ExtendedSlidingModeObserver):
            kind, order, rows = kern.OBS_ESMO, 1, 4
        else:
            kind, order, rows = kern.OBS_MOMENTUM, 1, 5
        self._kind = kind
        # two buffers: floats [state W | settings P] and integers [flags | settings k | A]
        self._ints = np.zeros(kern.I_SIZE + kern.K_SIZE + kern.A_SIZE, dtype=np.int64)
        self._I = self._ints[: kern.I_SIZE]
        k = self._ints[kern.I_SIZE : kern.I_SIZE + kern.K_SIZE]
        self._addresses = self._ints[kern.I_SIZE + kern.K_SIZE :]
        k[kern.K_N], k[kern.K_M], k[kern.K_ORDER] = n, m, order
        k[kern.K_OBSERVER], k[kern.K_OBS_ROWS] = kind, rows
        k[kern.K_ROWS : kern.K_ROWS + m] = robot.task.rows
        k[kern.K_FULL] = robot.task.is_full
        k[kern.K_ROTATION] = robot.task.has_rotation
        self._k = k
        _, size = kern.work_views(np.empty(1 << 16), n, m, rows)
        k[kern.K_W_SIZE] = size
        self._B = np.zeros(0)
        self._levels = self._ladder_size(controller)
        self._assemble(self._settings(controller))
        self._objects: dict[int, TaskTarget] = {}  # TaskTargets by their identity in the buffers
        self._w.lowest[0] = 1.0  # a unit vector to start the eigen-solver from
        # Pinocchio: its own data, and views of what the kernels read of it
        model = robot.model
        self._model, self._data = model, model.createData()
        data = self._data
        joint = model.frames[robot.ee_frame_id].parentJoint
        self._zero = np.zeros(n)
        pin.rnea(model, data, pin.neutral(model), self._zero, self._zero)
        pin.crba(model, data, pin.neutral(model), _WORLD)
        pin.computeCoriolisMatrix(model, data, pin.neutral(model), self._zero)
        pin.computeGeneralizedGravity(model, data, pin.neutral(model))
        views = (
            data.M, data.tau, data.J, data.oMi[joint].rotation, data.oMi[joint].translation,
            data.v[joint].vector, data.a_gf[joint].vector, data.C, data.g,
        )  # fmt: skip
        for view in views:  # views of the data's own memory, column-major
            assert view.flags.f_contiguous and not view.flags.owndata
        self._views = views  # they keep the addresses valid with the data
        self._addresses[:] = [view.ctypes.data for view in views]
        self._momentum = kind == kern.OBS_MOMENTUM
        self._shape, self._nv = (robot.nq,), n
        self.mark_stale()  # nothing loaded yet
        self.reload = self._unloaded
        self._bind()
        self._warm_up()

    # ------------------------------------------------------------ settings
    @staticmethod
    def _ladder_size(controller: AdmittanceController) -> int:
        """Damping levels to precompute: up to the stabilizer's top, and the one in use."""
        adm = controller._admittance
        top = 0
        stab = controller._stabilizer
        if stab is not None:
            top = round(adm._LEVELS_PER_OCTAVE * np.log2(stab.settings.max_factor))
        return max(top, adm._level) + 1

    def _settings(self, ctrl: AdmittanceController) -> np.ndarray:
        kern, k = self._kern, self._k
        robot = ctrl.robot
        n, m = robot.nv, robot.task_dim
        obs = ctrl._observer
        order = int(k[kern.K_ORDER])
        k[kern.K_LEVELS] = self._levels
        _, size = kern.param_views(np.empty(1 << 16), n, m, order, self._levels)
        P = np.zeros(size)
        p = _numpy_views(P, kern.param_views(P, n, m, order, self._levels)[0])
        s = p.s
        dt = ctrl.dt
        s[kern.S_DT] = dt
        sup = ctrl._supervisor
        s[kern.S_HALF_H2] = sup._half_h2
        p.jump[:], p.sup_lo[:], p.sup_hi[:] = sup._jump, sup._lower, sup._upper
        k[kern.K_MAX_REJECTIONS] = sup.max_rejections
        s[kern.S_LAM2] = robot.pinv_damping**2
        s[kern.S_SIGMA2_THR] = robot.singularity_threshold**2
        s[kern.S_LAM2_MAX] = robot.max_pinv_damping**2
        s[kern.S_LAM0], s[kern.S_LAM_MAX] = robot.pinv_damping, robot.max_pinv_damping
        s[kern.S_SIGMA_THR] = robot.singularity_threshold
        s[kern.S_SIGMA_BAND] = ctrl._sigma_band
        s[kern.S_MEAN_GAIN] = ctrl._mean_gain
        s[kern.S_HANDOVER], s[kern.S_REFLEX_LEAD] = ctrl._HANDOVER, ctrl._REFLEX_LEAD
        if ctrl.torque_limits is not None:
            k[kern.K_TORQUE_LIMITS], p.tlim[:] = 1, ctrl.torque_limits
        if ctrl._max_change is not None:
            k[kern.K_RATE_LIMIT], p.tchange[:] = 1, ctrl._max_change
        inner = ctrl._inner
        p.kn[:], p.dn[:] = inner._kn, inner._dn
        p.k_sum[:], p.k_prod[:] = inner._k_sum, inner._k_prod
        p.k1[:], p.k2[:] = inner._k1, inner._k2
        k[kern.K_DIAGONAL], k[kern.K_REDUNDANT] = inner._diagonal, inner._redundant
        guard = ctrl._joint_guard
        if guard is not None:
            k[kern.K_GUARD] = 1
            p.g_up[:], p.g_lo[:], p.g_vlim[:] = guard._upper, guard._lower, guard._vlim
            p.g_wup[:], p.g_wlo[:], p.g_slow[:] = (
                guard._watch_upper, guard._watch_lower, guard._slow,
            )  # fmt: skip
            s[kern.S_TWO_AB], s[kern.S_GUARD_GAIN] = guard._two_ab, guard._gain
        det = ctrl.collision_detector
        if det is not None:
            k[kern.K_DETECTOR] = 1
            p.jc[:], p.jcol[:] = det._joint_contact, det._joint_collision
            p.ac[:], p.acol[:] = det._axis_contact, det._axis_collision
        if ctrl._deadband is not None:
            k[kern.K_DEADBAND], p.band[:] = 1, ctrl._deadband
        shaper = ctrl._shaper
        if shaper.limits is not None:
            k[kern.K_SHAPER] = 1
            p.vmax[:], p.dv[:], p.two_ah2[:] = shaper._vmax, shaper._dv, shaper._two_over_ah2
            p.lead[:] = shaper._lead
        else:
            p.lead[:] = np.inf
        stab = ctrl._stabilizer
        p.linear[:] = robot.task.rows < 3
        if stab is not None:
            k[kern.K_STABILIZER] = 1
            s[kern.S_HP], s[kern.S_LP], s[kern.S_RELEASE] = stab._hp, stab._lp, stab._release
            s[kern.S_GROW], s[kern.S_TOP] = stab._grow, stab._top
            s[kern.S_CONTACT2], s[kern.S_ST_MEAN_GAIN] = stab._contact2, stab._mean_gain
            s[kern.S_APPROACH], s[kern.S_QUIET] = stab._approach, stab.settings.quiet
            p.st_weight[:] = stab._weight
        adm = ctrl._admittance
        for level in range(self._levels):
            p.ladder[level] = adm._step_matrix_for(level, dt)
        axis = np.arange(3 * m) % m
        k[kern.K_ADM_PER_AXIS] = not np.any(p.ladder[:, axis[:, None] != axis[None, :]])
        if isinstance(obs, LinearObserver):
            if obs._dt != dt:
                obs.set_period(dt)
            p.obs_gain[:], p.obs_out[:] = obs._gain, obs._out
        elif isinstance(obs, ExtendedSlidingModeObserver):
            if obs._dt != dt:
                obs.set_period(dt)
            s[kern.S_OMEGA], s[kern.S_ETA], s[kern.S_EPS] = obs.omega, obs._eta, obs._eps
            s[kern.S_SUB_H], k[kern.K_SUBSTEPS] = obs._h, obs.substeps
            k[kern.K_NORM_MODE] = obs._mode == "norm"
        else:
            assert isinstance(obs, MomentumObserver)
            if obs._dt != dt:
                obs.set_period(dt)
            s[kern.S_FILT], s[kern.S_LAG] = obs._filt, obs._lag
        friction = robot.friction
        if friction is not None:
            form = friction.compiled_form()
            assert form is not None  # unsupported() checked
            k[kern.K_FRICTION], p.fric[:] = form
        model = robot.model
        frame = model.frames[robot.ee_frame_id]
        p.R_f[:], p.p_f[:] = frame.placement.rotation, frame.placement.translation
        p.grav[:] = model.gravity.linear
        chain = set(model.supports[frame.parentJoint])
        for j in range(1, model.njoints):
            if j in chain:
                idx = model.joints[j].idx_v
                p.chain[idx : idx + model.joints[j].nv] = 1.0
        return P

    @staticmethod
    def _unloaded(q: Any) -> np.ndarray:
        raise NotResetError("compiled step")

    def _assemble(self, P: np.ndarray) -> None:
        """The float buffer ``[W | P]`` with these settings, the state kept."""
        kern, k = self._kern, self._k
        size = int(k[kern.K_W_SIZE])
        B = np.zeros(size + P.size)
        B[:size] = self._B[:size] if self._B.size else 0.0
        B[size:] = P
        self._B, self._W, self._P = B, B[:size], B[size:]
        views = kern.work_views(
            self._W, int(k[kern.K_N]), int(k[kern.K_M]), int(k[kern.K_OBS_ROWS])
        )
        self._w = _numpy_views(self._W, views[0])
        self._readonly = r = type(self._w)(*(readonly(view.view()) for view in self._w))
        self._record_views = (
            r.v, r.est_wrench, r.torque, r.cmd_pos, r.cmd_rot, r.ref_pos, r.ref_rot,
            r.adm[: r.adm.size // 3],
        )  # fmt: skip
        self._q, self._v = self._w.q, self._w.v  # what Pinocchio evaluates
        if hasattr(self, "_data"):  # not the first: the step's closure takes the new buffer
            self._bind()

    def _warm_up(self) -> None:
        """Run both kernels once on scratch copies of the buffers.

        (They were compiled, or loaded from numba's cache, when ``_kernels``
        was first imported: their signatures are given.)
        """
        B, ints = self._B.copy(), self._ints.copy()
        ints[self._kern.I_RELOAD] = 0
        self._observe(pin.neutral(self._model), B, ints)
        self._control(B, ints, np.zeros(self._nv))

    # ---------------------------------------------------------------- step
    def _bind(self) -> None:
        """Make :attr:`step` a closure over the buffers: no attribute lookups in the step."""
        observe, control, kern = self._observe, self._control, self._kern
        B, ints, w, robot = self._B, self._ints, self._w, self._robot
        model, data, qq, v, zero = self._model, self._data, self._q, self._v, self._zero
        shape, nv, momentum = self._shape, self._nv, self._momentum
        rnea, crba, empty, ndarray = pin.rnea, pin.crba, np.empty, np.ndarray

        def step(q: Any) -> np.ndarray:
            """One control period: measured ``q`` in, joint torque out [N·m] (compiled)."""
            if not (type(q) is ndarray and q.shape == shape and q.dtype == _FLOAT):
                q = robot.check_q(q)
            code = observe(q, B, ints)
            if code:  # not GO
                if code == kern.RELOAD:
                    return self.reload(q)
                if code == kern.NON_FINITE:
                    raise NonFiniteError("q")
                return readonly(w.tau.copy())
            if momentum:  # before rnea: these overwrite the kinematics it leaves
                pin.computeCoriolisMatrix(model, data, qq, v)
                pin.computeGeneralizedGravity(model, data, qq)
            rnea(model, data, qq, v, zero)
            crba(model, data, qq, _WORLD)
            out = empty(nv)
            control(B, ints, out)
            out.setflags(write=False)
            return out

        self.step = step

    @property
    def stale(self) -> bool:
        """Whether the controller's objects changed since :meth:`load` (the next step loads)."""
        return bool(self._I[self._kern.I_RELOAD])

    def mark_stale(self) -> None:
        """The controller's objects are to be changed: the next step loads them first."""
        self._I[self._kern.I_RELOAD] = 1

    @property
    def ahead(self) -> bool:
        """Whether a step ran since :meth:`store` or :meth:`load` (the objects are behind)."""
        return bool(self._I[self._kern.I_STEPPED])

    def record(self) -> Any:
        """The last step for a log (``StepRecord``), read-only views of the buffers."""
        from .controller import StepRecord

        flags, kern = self._I, self._kern
        return StepRecord(
            *self._record_views,
            2.0 ** (int(flags[kern.I_LEVEL]) / 8),
            _status(int(flags[kern.I_STATUS])),
            self._readonly.tau,
        )

    @property
    def views(self) -> Any:
        """Named views of the state buffer (``_kernels.Work``), for inspection and tests."""
        return self._w

    @property
    def flags(self) -> np.ndarray:
        """The integer state (``_kernels.I_*`` index it)."""
        return self._I

    @property
    def observer_kind(self) -> int:
        """Which observer kernel runs (``_kernels.OBS_*``)."""
        return int(self._k[self._kern.K_OBSERVER])

    @property
    def status(self) -> Status:
        """The status of the last step."""
        return _status(int(self._I[self._kern.I_STATUS]))

    @property
    def tau(self) -> np.ndarray:
        """The torque of the last step (a read-only copy)."""
        return readonly(self._w.tau.copy())

    # -------------------------------------------------------------- targets
    def _target_of(self, ident: int, pos: np.ndarray, rot: np.ndarray, vel: np.ndarray,
                   acc: np.ndarray | None) -> TaskTarget:  # fmt: skip
        known = self._objects.get(ident)
        if known is not None:
            return known
        m = vel.size
        target = TaskTarget(
            readonly(pos.copy()),
            readonly(rot.copy()),
            readonly(vel.copy()),
            readonly(np.zeros(m) if acc is None else acc.copy()),
        )
        self._objects[ident] = target
        return target

    def target(self) -> TaskTarget:
        """The target in the buffers (where a reflex may have moved it)."""
        w, kern = self._w, self._kern
        ident = int(self._I[kern.I_TARGET_ID])
        return self._target_of(ident, w.tgt_pos, w.tgt_rot, w.tgt_vel, w.tgt_acc)

    def set_target(self, target: TaskTarget) -> None:
        """A new target (``set_reference``), a new object."""
        w, kern, flags = self._w, self._kern, self._I
        w.tgt_pos[:], w.tgt_rot[:] = target.position, target.rotation
        w.tgt_vel[:], w.tgt_acc[:] = target.velocity, target.acceleration
        ident = int(flags[kern.I_NEXT_ID]) + 1
        flags[kern.I_NEXT_ID] = flags[kern.I_TARGET_ID] = ident
        objects = self._objects
        if len(objects) > 8:  # forget what is gone (now and then: it costs a microsecond)
            live = self._live_ids()
            self._objects = objects = {i: o for i, o in objects.items() if i in live}
        objects[ident] = target

    def _live_ids(self) -> set[int]:
        kern, flags = self._kern, self._I
        return {
            int(flags[kern.I_TARGET_ID]),
            int(flags[kern.I_REF_ID]),
            int(flags[kern.I_REFLEX_ID]),
        }

    # ---------------------------------------------------------- state sync
    def load(self, ctrl: AdmittanceController) -> None:
        """Copy the controller's state (its Python objects) into the buffers."""
        kern, w, flags = self._kern, self._w, self._I
        flags[kern.I_RELOAD] = flags[kern.I_STEPPED] = 0
        obs = ctrl._observer
        est = obs.estimate
        st = est.state
        w.q[:], w.v[:], w.M[:], w.nle[:] = st.q, st.v, st.M, st.nle
        w.J[:], w.J_pinv[:], w.jdot_v[:] = st.J, st.J_pinv, st.Jdot_v
        w.pos[:], w.rot[:], w.sigma[0] = st.position, st.rotation, st.sigma_min
        w.lowest[:] = 0.0  # the warm start of σ_min's eigen-solver: a unit vector
        w.lowest[0] = 1.0
        w.dist[:], w.torque[:], w.est_wrench[:] = est.disturbance, est.torque, est.wrench
        if isinstance(obs, LinearObserver):
            w.obs[:] = obs._buf
        elif isinstance(obs, ExtendedSlidingModeObserver):
            w.obs[:3], w.obs[3] = obs._x, obs._q_prev
        else:
            assert isinstance(obs, MomentumObserver)
            if obs._p_prev is None:  # its first update takes them at the previous state
                obs._p_prev, obs._beta_prev = obs._momentum_terms(st)
            w.obs[0], w.obs[1], w.obs[2] = obs._q_prev, obs._v, obs._r
            w.obs[3], w.obs[4] = obs._p_prev, obs._beta_prev
        applied = ctrl._applied
        assert applied is not None
        w.tau[:], w.acc[:] = applied.torque, applied.acceleration
        w.torque_mean[:] = ctrl._torque_mean
        flags[kern.I_HAS_TARE] = ctrl._tare is not None
        w.tare[:] = 0.0 if ctrl._tare is None else ctrl._tare
        w.handover[:], w.handover_left[0] = ctrl._handover, ctrl._handover_left
        w.wrench[:], w.damping_asked[0] = ctrl._wrench, ctrl._damping_asked
        w.sigma_anchor[0] = ctrl._sigma_anchor
        w.posture[:] = ctrl._inner._posture
        flags[kern.I_STATUS] = int(ctrl._status)
        flags[kern.I_REJECTIONS] = ctrl._supervisor.rejections
        flags[kern.I_REFLEX] = ctrl._reflex
        flags[kern.I_HELD_BACK] = ctrl._held_back
        flags[kern.I_SIGMA_FALLING] = ctrl._sigma_falling
        # the TaskTargets, and which are the same object
        target, ref, cmd, rfx = ctrl._target, ctrl._ref, ctrl._cmd, ctrl._reflex_target
        assert target is not None and ref is not None and cmd is not None
        ids: dict[int, int] = {}
        for obj in (target, ref, rfx):
            if obj is not None and id(obj) not in ids:
                ids[id(obj)] = len(ids) + 1
        flags[kern.I_TARGET_ID], flags[kern.I_REF_ID] = ids[id(target)], ids[id(ref)]
        flags[kern.I_REFLEX_ID] = 0 if rfx is None else ids[id(rfx)]
        flags[kern.I_NEXT_ID] = len(ids)
        self._objects = {ids[id(o)]: o for o in (target, ref, rfx) if o is not None}
        for obj, (pos, rot, vel, acc) in (
            (target, (w.tgt_pos, w.tgt_rot, w.tgt_vel, w.tgt_acc)),
            (ref, (w.ref_pos, w.ref_rot, w.ref_vel, w.ref_acc)),
            (cmd, (w.cmd_pos, w.cmd_rot, w.cmd_vel, w.cmd_acc)),
        ):
            pos[:], rot[:], vel[:], acc[:] = (
                obj.position,
                obj.rotation,
                obj.velocity,
                obj.acceleration,
            )
        if rfx is not None:
            w.rfx_pos[:], w.rfx_rot[:] = rfx.position, rfx.rotation
        adm = ctrl._admittance
        if adm._level >= self._levels:  # a damping scale set by hand, beyond the ladder
            self._levels = adm._level + 1
            self._assemble(self._settings(ctrl))
        state = adm.state
        m = ctrl.robot.task_dim
        w.adm[:m], w.adm[m : 2 * m], w.adm[2 * m :] = (
            state.displacement, state.velocity, state.acceleration,
        )  # fmt: skip
        flags[kern.I_LEVEL] = adm._level
        stab = ctrl._stabilizer
        if stab is not None:
            w.st_last[:], w.st_high[:], w.st_band[:] = stab._last, stab._high, stab._band
            w.st_mean[:] = stab._mean
            w.st_scalars[:] = stab.envelope, stab.octaves, stab._quiet
            flags[kern.I_TOUCHED_DOWN], flags[kern.I_PRIMED] = stab.touched_down, stab._primed

    def store(self, ctrl: AdmittanceController) -> None:
        """Copy the buffers' state into the controller's Python objects."""
        kern, w, flags = self._kern, self._w, self._I
        flags[kern.I_STEPPED] = 0
        n, m = w.q.size, w.adm.size // 3
        state = RobotState(
            readonly(w.q.copy()),
            readonly(w.v.copy()),
            readonly(w.M.copy()),
            readonly(w.nle.copy()),
            readonly(w.J.copy()),
            readonly(w.J_pinv.copy()),
            readonly(w.jdot_v.copy()),
            readonly(w.pos.copy()),
            readonly(w.rot.copy()),
            float(w.sigma[0]),
        )
        both = readonly(np.concatenate((w.torque, w.est_wrench)))
        estimate = ObserverEstimate(state.v, readonly(w.dist.copy()), both[:n], both[n:], state)
        obs = ctrl._observer
        obs._estimate = estimate
        if isinstance(obs, LinearObserver):
            obs._buf[:] = w.obs
        elif isinstance(obs, ExtendedSlidingModeObserver):
            obs._x[:] = w.obs[:3]
            obs._q_prev = w.obs[3].copy()
        else:
            assert isinstance(obs, MomentumObserver)
            obs._q_prev, obs._v, obs._r = w.obs[0].copy(), w.obs[1].copy(), w.obs[2].copy()
            obs._p_prev, obs._beta_prev = w.obs[3].copy(), w.obs[4].copy()
        ctrl._applied = InnerLoopOutput(readonly(w.tau.copy()), readonly(w.acc.copy()))
        ctrl._torque_mean = w.torque_mean.copy()
        ctrl._handover_left = float(w.handover_left[0])
        ctrl._wrench = w.wrench.copy()
        ctrl._damping_asked = float(w.damping_asked[0])
        ctrl._sigma_anchor = float(w.sigma_anchor[0])
        ctrl._status = Status(int(flags[kern.I_STATUS]))
        ctrl._supervisor._rejections = int(flags[kern.I_REJECTIONS])
        ctrl._reflex = bool(flags[kern.I_REFLEX])
        ctrl._held_back = bool(flags[kern.I_HELD_BACK])
        ctrl._sigma_falling = bool(flags[kern.I_SIGMA_FALLING])
        rfx_id = int(flags[kern.I_REFLEX_ID])
        if rfx_id:
            ctrl._reflex_target = self._target_of(rfx_id, w.rfx_pos, w.rfx_rot, w.rfx_vel, None)
        ctrl._target = self.target()
        ref = self._target_of(int(flags[kern.I_REF_ID]), w.ref_pos, w.ref_rot, w.ref_vel, w.ref_acc)
        ctrl._ref = ref
        ctrl._shaper._ref = ref
        ctrl._cmd = TaskTarget(
            readonly(w.cmd_pos.copy()),
            readonly(w.cmd_rot.copy()),
            readonly(w.cmd_vel.copy()),
            readonly(w.cmd_acc.copy()),
        )
        adm = ctrl._admittance
        out = readonly(w.adm.copy())
        adm._ev = out[: 2 * m]
        adm._state = AdmittanceState(out[:m], out[m : 2 * m], out[2 * m :])
        adm._level = int(flags[kern.I_LEVEL])
        stab = ctrl._stabilizer
        if stab is not None:
            stab._last[:], stab._high[:], stab._band[:] = w.st_last, w.st_high, w.st_band
            stab._mean[:] = w.st_mean
            stab.envelope, stab.octaves = float(w.st_scalars[0]), float(w.st_scalars[1])
            stab._quiet = float(w.st_scalars[2])
            stab.touched_down = bool(flags[kern.I_TOUCHED_DOWN])
            stab._primed = bool(flags[kern.I_PRIMED])
        self._objects = {i: o for i, o in self._objects.items() if i in self._live_ids()}
