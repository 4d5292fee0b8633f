"""The runs the golden logs hold: every observer, friction, limits, faults, reflex, guard,
tare and payload, shaping, stabilizer; the Panda demo and the paper scenario.

Each :class:`Case` drives a controller in closed loop to get its measured joint
positions; the golden log keeps those positions and what the step returned for
each of them (``record.py`` made the logs, with the numpy step of the library
before the one-step rewrite). ``test_golden.py`` replays the positions through
today's step and compares.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios

FOLDER = Path(__file__).resolve().parent


@dataclass
class Case:
    """A controller (built as Python or compiled), the world it runs in and what happens."""

    build: Callable[[bool], sa.AdmittanceController]
    q0: np.ndarray
    duration: float
    environment: Callable[[], sa.simulation.Environment | None] = lambda: None
    reference: Callable[[float], dict] | None = None
    events: dict[int, Callable[[sa.AdmittanceController], Any]] = field(default_factory=dict)
    glitches: dict[int, np.ndarray] = field(default_factory=dict)  # step: added to q
    flags: sa.Status = sa.Status(0)  # what the run must show, so that the case tests it

    def measured(self) -> np.ndarray:
        """The measured positions of a closed-loop run of the controller built as Python."""
        ctrl = self.build(False)
        env = self.environment()
        sim = sa.simulation.Simulator(ctrl, env, divergence=None)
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
    return lambda: sa.simulation.StepForce(force, time=time)


PAPER_Q0 = scenarios.planar_ik(0.4, 0.2)


def _cases() -> dict[str, Case]:
    panda_q0 = np.array(scenarios.PANDA_Q0, float)
    friction_robot = scenarios.panda_robot(sa.AXIS_NAMES).with_friction(
        sa.friction.panda_friction()
    )
    planar = scenarios.planar_robot()
    viscous = planar.with_friction(sa.friction.ViscousCoulomb(0.5, 0.3, 0.05, nv=2))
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
        obs = sa.observers.ExtendedSlidingModeObserver(robot, 100.0, mode="norm")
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

# what a golden log keeps of every step (StepRecord fields), besides the torque and status
SIGNALS = ("velocity", "wrench", "torque", "commanded_position", "displacement")
EVERY = 5  # the signals are kept for every fifth step
# what the closed-loop logs keep (SimulationLog fields), of every tenth step
LOOP_SIGNALS = ("q", "v", "tau", "wrench_est", "position", "displacement", "status")
LOOP_EVERY = 10


def replay(case: Case, qs: np.ndarray, compiled: bool) -> dict[str, np.ndarray]:
    """Every step's output for the measured positions ``qs`` (the first resets)."""
    ctrl = case.build(compiled)
    out: dict[str, list[Any]] = {"tau": [ctrl.reset(qs[0])], "status": [int(ctrl.status)]}
    for name in SIGNALS:
        out[name] = [np.array(getattr(ctrl.step_record(), name))]
    out["damping_scale"] = [1.0]
    dt = ctrl.dt
    for k in range(1, len(qs)):
        if case.reference is not None:
            ctrl.set_reference(**case.reference(k * dt))
        out["tau"].append(np.array(ctrl.step(qs[k])))
        rec = ctrl.step_record()
        out["status"].append(int(rec.status))
        for name in SIGNALS:
            out[name].append(np.array(getattr(rec, name)))
        out["damping_scale"].append(rec.damping_scale)
        if k in case.events:  # after the step, as the simulator's callback does
            case.events[k](ctrl)
    return {name: np.array(values) for name, values in out.items()}


def path(name: str) -> Path:
    """The golden log of case ``name``."""
    return FOLDER / f"{name}.npz"
