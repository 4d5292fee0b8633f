"""The compiled step computes what the numpy step computes.

One step from the very same state (the numpy controller's, read into the
compiled step's buffers) agrees to 1e-10 of each quantity's scale: the torque,
the status and the whole state after it. Over many steps the two drift apart
by their rounding, which the observer and the admittance integrate: each case
drives a numpy controller in closed loop to get its measured joint positions,
then replays them through two controllers built alike, one numpy (the
reference) and one compiled, and every torque, every status and the whole
state at chosen steps agree to 1e-8; closed-loop runs of the Panda demo and of
the paper's scenario agree to 1e-8 too.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
import pinocchio as pin
import pytest

import sensorless_admittance as sa
from sensorless_admittance import _kernels as kern
from sensorless_admittance.app import scenarios
from sensorless_admittance.compiled import CompiledStep

pytestmark = pytest.mark.skipif(
    not sa.compiled.numba_available(), reason="numba is part of the default install"
)

# the state in the buffers (the rest is scratch, or computed from the state)
STATE = [
    "q", "v", "M", "nle", "J", "J_pinv", "jdot_v", "pos", "rot", "sigma", "dist", "torque",
    "est_wrench", "obs", "tau", "acc", "torque_mean", "tare", "handover", "handover_left",
    "wrench", "damping_asked", "sigma_anchor", "posture", "tgt_pos", "tgt_rot", "tgt_vel",
    "tgt_acc", "ref_pos", "ref_rot", "ref_vel", "ref_acc", "cmd_pos", "cmd_rot", "cmd_vel",
    "cmd_acc", "adm", "st_last", "st_high", "st_band", "st_mean", "st_scalars",
]  # fmt: skip
FLAGS = [
    kern.I_STATUS, kern.I_REJECTIONS, kern.I_REFLEX, kern.I_HELD_BACK, kern.I_SIGMA_FALLING,
    kern.I_HAS_TARE, kern.I_LEVEL, kern.I_TOUCHED_DOWN, kern.I_PRIMED,
]  # fmt: skip
RTOL = 1e-10  # of each quantity's scale in the run, one step from the same state
DRIFT = 1e-8  # over many steps
ACCELERATIONS = ("acc", "dist")  # joint accelerations: compared as the torques M a


def buffers_of(ctrl: sa.AdmittanceController) -> tuple[Any, np.ndarray, int]:
    """The controller's state as the compiled step's buffers hold it, and its observer kind."""
    engine = ctrl.compiled_step
    if engine is None:
        engine = CompiledStep(ctrl)
        engine.load(ctrl)
    return engine.views, engine.flags, engine.observer_kind


def state_of(w: Any, kind: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The state's quantities and their scales.

    Joint accelerations are compared as the torques ``M a``, on the scale
    ``|M| |a|`` of that product: ``M⁻¹`` of an ill-conditioned ``M`` scales
    their rounding far beyond their own size.
    """
    M = np.array(w.M)
    out = {}
    for name in STATE:
        value = np.array(getattr(w, name), float)
        out[name] = (
            (M @ value, np.abs(M) @ np.abs(value))
            if name in ACCELERATIONS
            else (value, np.abs(value))
        )
    # the applied acceleration solves M a = τ − n: on the scale of τ and n too
    out["acc"] = (out["acc"][0], out["acc"][1] + np.abs(w.tau) + np.abs(w.nle))
    obs = out.pop("obs")[0]
    rows = {kern.OBS_LINEAR: [obs.shape[0] - 1], kern.OBS_ESMO: [2]}.get(kind, [])
    for r in range(obs.shape[0]):
        row = obs[r]
        out[f"obs[{r}]"] = (M @ row, np.abs(M) @ np.abs(row)) if r in rows else (row, np.abs(row))
    return out


class Agreement:
    """The largest difference and the largest value of each quantity over a run."""

    def __init__(self) -> None:
        self.error: dict[str, float] = {}
        self.scale: dict[str, float] = {}

    def add(self, name: str, a: np.ndarray, b: np.ndarray, scale: np.ndarray | None = None) -> None:
        a, b = np.asarray(a, float), np.asarray(b, float)
        scale = np.abs(a) if scale is None else scale
        assert np.array_equal(np.isinf(a), np.isinf(b)), name  # no limit: inf in both
        fin = np.isfinite(a)
        assert np.array_equal(a[~fin], b[~fin]), name
        err = float(np.abs(a[fin] - b[fin]).max(initial=0.0))
        self.error[name] = max(self.error.get(name, 0.0), err)
        self.scale[name] = max(self.scale.get(name, 0.0), float(scale[fin].max(initial=0.0)))

    def add_state(self, numpy_ctrl, compiled_ctrl) -> None:
        (wa, ia, kind), (wb, ib, _) = buffers_of(numpy_ctrl), buffers_of(compiled_ctrl)
        sa_, sb_ = state_of(wa, kind), state_of(wb, kind)
        for name, (value, scale) in sa_.items():
            self.add(name, value, sb_[name][0], scale)
        assert [ia[i] for i in FLAGS] == [ib[i] for i in FLAGS]
        for x, y in ((kern.I_TARGET_ID, kern.I_REF_ID), (kern.I_TARGET_ID, kern.I_REFLEX_ID)):
            assert (ia[x] == ia[y]) == (ib[x] == ib[y]), "which TaskTargets are one object"

    def check(self, rtol: float) -> None:
        worst = {n: e / max(1.0, self.scale[n]) for n, e in self.error.items()}
        bad = {n: f"{r:.2g}" for n, r in worst.items() if r > rtol}
        assert not bad, f"beyond {rtol:g} of their scale in the run: {bad}"


@dataclass
class Case:
    """A controller (built numpy or compiled), the world it runs in and what happens."""

    build: Callable[[bool], sa.AdmittanceController]
    q0: np.ndarray
    duration: float
    environment: Callable[[], sa.Environment | None] = lambda: None
    reference: Callable[[float], dict] | None = None
    events: dict[int, Callable[[sa.AdmittanceController], Any]] = field(default_factory=dict)
    glitches: dict[int, np.ndarray] = field(default_factory=dict)  # step: added to q
    flags: sa.Status = sa.Status(0)  # what the run must show, so that the case tests it

    def measured(self) -> np.ndarray:
        """The measured positions of a closed-loop run of the numpy controller."""
        ctrl = self.build(False)
        env = self.environment()
        sim = sa.Simulator(ctrl, env, divergence=None)
        # the events happen in the run too, at the step they happen in the replay
        steps = {"k": 0}

        def callback(t, q, wrench, c):
            steps["k"] += 1
            if steps["k"] in self.events:
                self.events[steps["k"]](c)

        log = sim.run(self.duration, self.q0, reference=self.reference, callback=callback)
        qs = log.q_measured.copy()
        for k, dq in self.glitches.items():
            qs[k] = qs[k] + dq
        return qs


# ---------------------------------------------------------------- the cases
def _paper(observer: str, **kwargs) -> Callable[[bool], sa.AdmittanceController]:
    robot = scenarios.planar_robot()

    def build(compiled: bool) -> sa.AdmittanceController:
        obs = scenarios.scenario_observer(observer, robot, scenarios.PAPER_OMEGA)
        params = {**scenarios.PAPER_GAINS, "torque_limits": None, "torque_rate_limit": None,
                  "contact_stability": None, **kwargs}  # fmt: skip
        return sa.AdmittanceController(robot, obs, dt=1e-3, compiled=compiled, **params)

    return build


def _panda(observer: str = "proposed", axes=sa.AXIS_NAMES, robot=None, **kwargs):
    robot = robot if robot is not None else scenarios.panda_robot(tuple(axes))

    def build(compiled: bool) -> sa.AdmittanceController:
        return scenarios.default_controller(robot, observer, compiled=compiled, **kwargs)

    return build


def _push(force, time=0.2):
    return lambda: sa.StepForce(force, time=time)


PAPER_Q0 = scenarios.planar_ik(0.4, 0.2)


def _cases() -> dict[str, Case]:
    panda_q0 = np.array(scenarios.PANDA_Q0, float)
    friction_robot = scenarios.panda_robot(sa.AXIS_NAMES).with_friction(sa.panda_friction())
    planar = scenarios.planar_robot()
    viscous = planar.with_friction(sa.ViscousCoulomb(0.5, 0.3, 0.05, nv=2))
    cases = {
        f"paper-{obs}": Case(_paper(obs), PAPER_Q0, 0.8, _push([10.0, 0, -5.0, 0, 0, 0], 0.3))
        for obs in ("proposed", "eso", "esmo", "momentum")
    }
    cases.update(
        {
            f"panda-{obs}": Case(_panda(obs), panda_q0, 0.8, _push([10.0, 0, 0, 0, 0, 0.5]))
            for obs in ("proposed", "eso", "esmo", "momentum")
        }
    )
    cases.update(
        {
            # three axes: a redundant arm, rows selected, no rotation in the task
            "panda-xyz-sigmoid-friction": Case(
                _panda("proposed", robot=friction_robot.with_axes(("x", "y", "z"))),
                panda_q0,
                0.8,
                _push([0.0, 8.0, -5.0]),
            ),
            "paper-viscous-coulomb-deadband-matrix-gains": Case(
                _paper(
                    "proposed",
                    deadband=[1.0, 0.5],
                    k1=[[60.0, 5.0], [5.0, 60.0]],
                    k2=[[100.0, 10.0], [10.0, 100.0]],
                ),
                PAPER_Q0,
                0.8,
                _push([10.0, 0, -5.0, 0, 0, 0], 0.3),
            ),
            "paper-esmo-norm": Case(
                _esmo_norm(planar),
                PAPER_Q0,
                0.6,
                _push([8.0, 0, 3.0, 0, 0, 0], 0.2),
            ),
            # the reflex: 100 N is past the 40 N collision level
            "panda-collision-reflex": Case(
                _panda(),
                panda_q0,
                1.0,
                _push([100.0, 0, 0, 0, 0, 0]),
                flags=sa.Status.COLLISION | sa.Status.CONTACT,
            ),
            # tight torque limits, the rate limit, and a glitch then a fault
            "panda-limits-glitches-fault": Case(
                _panda(torque_limits=[40, 40, 40, 22, 4, 4, 4], torque_rate_limit=200.0),
                panda_q0,
                0.9,
                _push([30.0, 0, -20.0, 0, 0, 0], 0.1),
                glitches={150: np.full(7, 0.02), **{k: np.full(7, 0.05) for k in range(700, 706)}},
                flags=sa.Status.TORQUE_SATURATED
                | sa.Status.RATE_LIMITED
                | sa.Status.SAMPLE_REJECTED
                | sa.Status.FAULT,
            ),
            # tare, a payload handed over, untare
            "paper-tare-payload": Case(
                _paper_with(viscous),
                PAPER_Q0,
                0.9,
                _push([5.0, 0, 0, 0, 0, 0], 0.6),
                events={
                    100: lambda c: c.tare(),
                    200: lambda c: c.set_payload(0.3),
                    500: lambda c: c.untare(),
                },  # fmt: skip
            ),
            # a reference out of reach past the stretched pose: shaping, lead, singularity
            "paper-out-of-reach": Case(
                _planar_reaching(planar),
                scenarios.planar_ik(0.46, 0.15),
                1.2,
                reference=lambda t: {"position": [0.599, 0.0, 0.0]},
                flags=sa.Status.NEAR_SINGULAR | sa.Status.REFERENCE_SATURATED,
            ),
            # the contact demo: the table, the moving reference, the stabilizer
            "panda-contact-demo": Case(
                _panda(),
                panda_q0,
                3.0,
                environment=_demo_environment,
                reference=_demo_reference(),
                flags=sa.Status.DAMPING_RAISED,
            ),
            # hand guiding into a joint limit: the joint-limit guard
            "panda-joint-limit": Case(
                _hand_guiding(),
                panda_q0,
                3.0,
                _push([0, 0, 0, 0, 0, 3.0], 0.1),
                flags=sa.Status.JOINT_LIMIT,
            ),
        }
    )
    return cases


def _esmo_norm(robot):
    def build(compiled: bool) -> sa.AdmittanceController:
        obs = sa.ExtendedSlidingModeObserver(robot, 100.0, mode="norm")
        return sa.AdmittanceController(robot, obs, dt=1e-3, compiled=compiled,
                                       **scenarios.PAPER_GAINS)  # fmt: skip

    return build


def _paper_with(robot):
    def build(compiled: bool) -> sa.AdmittanceController:
        obs = sa.NonlinearObserver(robot, scenarios.PAPER_OMEGA)
        return sa.AdmittanceController(robot, obs, dt=1e-3, compiled=compiled,
                                       **scenarios.PAPER_GAINS)  # fmt: skip

    return build


def _planar_reaching(robot):
    def build(compiled: bool) -> sa.AdmittanceController:
        obs = sa.NonlinearObserver(robot, 100.0)
        return sa.AdmittanceController(robot, obs, mass=1.0, damping=40.0, stiffness=400.0,
                                       k1=60.0, k2=60.0, dt=1e-3, compiled=compiled)  # fmt: skip

    return build


def _hand_guiding():
    robot = scenarios.panda_robot(sa.AXIS_NAMES)

    def build(compiled: bool) -> sa.AdmittanceController:
        return scenarios.hand_guiding_controller(robot, "rz", compiled=compiled)

    return build


def _demo_scenario():
    ctrl = scenarios.default_controller(scenarios.panda_robot(sa.AXIS_NAMES), compiled=False)
    return scenarios.contact_demo(ctrl, scenarios.PANDA_Q0, duration=3.0)


def _demo_environment():
    return _demo_scenario().environment


def _demo_reference():
    sc = _demo_scenario()
    return sc.reference


CASES = _cases()


@pytest.mark.parametrize("name", sorted(CASES))
def test_each_step_from_the_same_state(name):
    # at every fifth step of the run the compiled step takes the numpy controller's state
    # and both take the next step: the same torque, status and state after it
    case = CASES[name]
    qs = case.measured()
    ctrl = case.build(False)
    agreement = Agreement()
    agreement.add("reset torque", ctrl.reset(qs[0]), case.build(True).reset(qs[0]))
    engine = reader = robot = None
    seen, checked = sa.Status(0), 0
    dt = ctrl.dt
    for k in range(1, len(qs)):
        if case.reference is not None:
            ctrl.set_reference(**case.reference(k * dt))
        if k % 5:
            ctrl.step(qs[k])
        else:
            if ctrl.robot is not robot:  # the model is a setting of the kernels
                engine, reader, robot = CompiledStep(ctrl), CompiledStep(ctrl), ctrl.robot
            engine.load(ctrl)
            compiled_tau = engine.step(qs[k])
            agreement.add("torque", ctrl.step(qs[k]), compiled_tau)
            assert ctrl.status == engine.status, f"step {k}: {ctrl.status!r} / {engine.status!r}"
            seen |= ctrl.status
            reader.load(ctrl)  # the numpy state after the step, in the same layout
            kind = engine.observer_kind
            compiled_state = state_of(engine.views, kind)
            for part, (value, scale) in state_of(reader.views, kind).items():
                agreement.add(part, value, compiled_state[part][0], scale)
            checked += 1
        if k in case.events:  # after the step, as the simulator's callback does
            case.events[k](ctrl)
    assert checked > 100
    agreement.check(RTOL)
    assert seen & case.flags == case.flags, f"the checked steps did not show {case.flags!r}"


def test_closed_loop_runs_agree(monkeypatch):
    # the Panda demo and the paper's scenario, once with each step: 1e-8 of each signal
    runs = {}
    for mode in ("numpy", "compiled"):
        monkeypatch.setenv("SENSORLESS_ADMITTANCE_STEP", mode)
        panda = scenarios.default_controller(scenarios.panda_robot(sa.AXIS_NAMES))
        assert panda.compiled == (mode == "compiled")
        demo = scenarios.contact_demo(panda, scenarios.PANDA_Q0, duration=6.0)
        runs[mode] = (demo.run(), scenarios.paper_2dof("proposed").run())
    for a, b in zip(runs["numpy"], runs["compiled"], strict=True):
        agreement = Agreement()
        for signal in ("q", "v", "tau", "wrench_est", "position", "displacement"):
            agreement.add(signal, getattr(a, signal), getattr(b, signal))
        agreement.check(DRIFT)
        assert np.array_equal(a.status, b.status)


def test_a_new_model_mid_run_keeps_both_steps_together(planar):
    # set_payload from the simulator's callback builds a new engine; a loop that kept
    # ctrl.step (the simulator binds its methods once) is sent on to it
    def payload_at(t, q, wrench, ctrl):
        if abs(t - 0.1) < 1e-9:
            ctrl.set_payload(0.5)

    logs = {}
    for compiled in (False, True):
        ctrl = scenarios.paper_controller(planar, compiled=compiled)
        sim = sa.Simulator(ctrl, sa.StepForce([5.0, 0.0, -3.0], time=0.05))
        logs[compiled] = sim.run(0.3, [0.95, -1.27], callback=payload_at)
    agreement = Agreement()
    for signal in ("q", "tau", "wrench_est"):
        agreement.add(signal, logs[False].__dict__[signal], logs[True].__dict__[signal])
    agreement.check(DRIFT)
    # a loop of the user's own with the step kept in a variable
    runs = []
    for compiled in (False, True):
        ctrl = scenarios.paper_controller(planar, compiled=compiled)
        plant = sa.Plant(planar, sa.StepForce([5.0, 0.0, -3.0]))
        q, v = np.array([0.95, -1.27]), np.zeros(2)
        tau, step = ctrl.reset(q), ctrl.step
        for k in range(200):
            if k == 100:
                ctrl.set_payload(0.5)
            q, v = plant.integrate(k * 1e-3, q, v, tau, 1e-4, 10)
            tau = step(q)
        runs.append(q)
    np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=1e-8)


# ---------------------------------------------------------------- the parts
def test_log3_and_exp3_are_pinocchios():
    rng = np.random.default_rng(3)
    angles = [0.0, 1e-9, 1e-5, 1e-4, 2e-4, 0.1, 1.0, 2.5, np.pi - 0.02, np.pi - 1e-3,
              np.pi - 1e-6, np.pi]  # fmt: skip
    R, w = np.zeros((3, 3)), np.zeros(3)
    for angle in angles:
        for _ in range(20):
            axis = rng.normal(size=3)
            vec = angle * axis / np.linalg.norm(axis)
            kern.exp3(vec, R)
            assert np.abs(R - pin.exp3(vec)).max() < 1e-15
            kern.log3(R, w)
            # θ/sin θ scales the rounding of R's antisymmetric part; near π both use the
            # diagonal, whose precision is only √eps (as Pinocchio's source says)
            if angle > np.pi - 1e-5:  # ±w are the same turn there: compare the rotations
                assert np.abs(pin.exp3(w) - R).max() < 1e-7
                continue
            cond = angle / np.sin(angle) if angle > 0 else 1.0
            tol = 1e-13 * cond if angle < np.pi - 1e-2 else 1e-8
            assert np.abs(w - pin.log3(R)).max() < tol


def test_the_state_survives_a_round_trip(panda):
    # store then load gives the same buffers: nothing of the state is lost on the way
    ctrl = scenarios.default_controller(scenarios.panda_robot(sa.AXIS_NAMES), compiled=True)
    push = sa.StepForce([10.0, 0, 0, 0, 0, 0], time=0.1)
    log = sa.Simulator(ctrl, push).run(0.4, scenarios.PANDA_Q0)
    assert log.flagged(sa.Status.DAMPING_RAISED).any()
    engine = ctrl.compiled_step
    before = {name: np.array(getattr(engine.views, name)) for name in STATE}
    flags = engine.flags.copy()
    engine.store(ctrl)
    for name in STATE:
        getattr(engine.views, name)[...] = 0.0
    engine.flags[:] = 0
    engine.load(ctrl)
    for name in STATE:
        assert np.array_equal(before[name], getattr(engine.views, name)), name
    assert [flags[i] for i in FLAGS] == [engine.flags[i] for i in FLAGS]


def test_compiled_is_chosen_by_default_and_by_the_environment(panda, monkeypatch):
    robot = scenarios.panda_robot(sa.AXIS_NAMES)
    monkeypatch.delenv("SENSORLESS_ADMITTANCE_STEP", raising=False)
    assert scenarios.default_controller(robot).compiled
    monkeypatch.setenv("SENSORLESS_ADMITTANCE_STEP", "numpy")
    assert not scenarios.default_controller(robot).compiled
    monkeypatch.setenv("SENSORLESS_ADMITTANCE_STEP", "fast")
    with pytest.raises(sa.ParameterError, match="SENSORLESS_ADMITTANCE_STEP"):
        scenarios.default_controller(robot)


def test_a_part_without_a_kernel_keeps_the_numpy_step():
    class Odd(sa.Friction):  # a friction model of no compiled form
        nv = 2

        def torque(self, v):
            return 0.1 * v**3

        def derivative(self, v):
            return 0.3 * v**2

        def to_dict(self):
            return {"model": "odd"}

    robot = scenarios.planar_robot().with_friction(Odd())
    obs = sa.NonlinearObserver(robot, 100.0)
    ctrl = sa.AdmittanceController(robot, obs, dt=1e-3, **scenarios.PAPER_GAINS)
    assert not ctrl.compiled
    with pytest.raises(sa.ParameterError, match="cannot evaluate Odd"):
        sa.AdmittanceController(robot, sa.NonlinearObserver(robot, 100.0), dt=1e-3,
                                compiled=True, **scenarios.PAPER_GAINS)  # fmt: skip


def test_a_bad_sample_is_refused_and_changes_nothing():
    robot = scenarios.panda_robot(sa.AXIS_NAMES)
    a, b = (scenarios.default_controller(robot, compiled=True) for _ in range(2))
    q0 = np.array(scenarios.PANDA_Q0, float)
    for ctrl in (a, b):
        ctrl.reset(q0)
        ctrl.step(q0 + 1e-4)
    bad = q0.copy()
    bad[3] = np.nan
    with pytest.raises(sa.NonFiniteError):
        a.step(bad)
    with pytest.raises(sa.ShapeError):
        a.step(q0[:3])
    tau = a.step(list(q0))  # any sequence of numbers is a sample
    assert np.array_equal(tau, b.step(q0))  # as if the refused samples had not come
    assert not tau.flags.writeable and np.array_equal(a.tau, tau)


def test_the_kernels_compile_where_nothing_can_be_cached():
    # numba's cache=True raises where no cache folder is found: the kernels then compile
    # uncached (a function without a source file stands for a read-only install)
    namespace: dict[str, Any] = {}
    exec("def twice(x):\n    return 2.0 * x\n", namespace)
    with pytest.raises(RuntimeError, match="cannot cache"):
        numba.njit(cache=True)(namespace["twice"])
    twice = kern.jit(namespace["twice"])
    assert twice(3.0) == 6.0


def test_a_log_reads_a_step_without_copying_the_state():
    ctrl = scenarios.default_controller(scenarios.panda_robot(sa.AXIS_NAMES), compiled=True)
    q0 = np.array(scenarios.PANDA_Q0, float)
    ctrl.reset(q0)
    tau = ctrl.step(q0 + 1e-4)
    rec = ctrl.step_record()
    engine = ctrl.compiled_step
    assert engine.ahead and not engine.stale  # neither copied out nor to be copied back
    assert not rec.velocity.flags.writeable and np.array_equal(rec.tau, tau)
    est, cmd = ctrl.estimate, ctrl.commanded  # now copied out
    assert not engine.ahead
    assert np.array_equal(rec.velocity, est.velocity) and np.array_equal(rec.wrench, est.wrench)
    assert np.array_equal(rec.commanded_rotation, cmd.rotation)
    assert rec.status == ctrl.status and rec.damping_scale == ctrl.admittance.damping_scale
