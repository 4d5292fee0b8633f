"""The control loop (sa.run) behind the robot interface: measured periods, drives, faults."""

import numpy as np
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios
from sensorless_admittance.hardware import Drives, Reading, RobotInterface
from sensorless_admittance.simulation import Encoder, Plant, SimulatedRobot, StepForce


@pytest.fixture(scope="module")
def panda():
    return scenarios.panda_robot()


def _circle(robot, radius=0.08, omega=3.0, fade=0.2):
    """A circle in the x-y plane at radius·omega (0.24 m/s), faded in."""
    start = robot.compute(scenarios.PANDA_Q0, np.zeros(7)).position

    def reference(t):
        s, ds = 1.0 - np.exp(-t / fade), np.exp(-t / fade) / fade
        p = radius * np.array([np.sin(omega * t), 1.0 - np.cos(omega * t), 0.0])
        v = radius * omega * np.array([np.cos(omega * t), np.sin(omega * t), 0.0])
        return {"position": start + s * p, "velocity": np.r_[s * v + ds * p, np.zeros(3)]}

    return reference


def _jitter(seed=1):
    """0.8-1.2 ms periods, and 2 ms every 100th (a missed cycle)."""
    rng = np.random.default_rng(seed)
    return lambda k: 2e-3 if k % 100 == 99 else rng.uniform(0.8e-3, 1.2e-3)


def test_the_simulated_robot_is_a_robot_interface(panda):
    robot = SimulatedRobot(Plant(panda), 1e-3, scenarios.PANDA_Q0)
    assert isinstance(robot, RobotInterface)


def test_jitter_and_missed_cycles_give_no_phantom_force_on_a_moving_panda(panda):
    """Periods of 0.8-1.2 ms and a 2 ms one every 100, measured: the estimate stays < 2 N."""
    ctrl = scenarios.panda_controller(panda)
    sim = sa.simulation.Simulator(ctrl, period=_jitter())
    log = sim.run(2.0, scenarios.PANDA_Q0, reference=_circle(panda))
    periods = np.diff(log.t)
    assert periods.min() < 0.81e-3 and periods.max() > 1.99e-3  # the jitter was there
    speed = np.linalg.norm(np.diff(log.position, axis=0), axis=1) / periods
    assert speed[log.t[1:] > 1.0].max() == pytest.approx(0.24, rel=0.05)
    phantom = np.linalg.norm(log.wrench_est[:, :3], axis=1)
    assert phantom.max() < 2.0
    assert not np.any(log.flagged(sa.Status.COLLISION) | log.flagged(sa.Status.FAULT))
    assert not np.any(log.flagged(sa.Status.TORQUE_SATURATED))


def test_a_measured_period_is_exact_as_a_nominal_one(panda):
    """Stepped at 1.2 ms measured, a 1 ms controller gives the torques of one built for it."""
    built = scenarios.panda_controller(panda, dt=1.2e-3, compiled=False)
    measured = scenarios.panda_controller(panda, dt=1e-3, compiled=False)
    plant = Plant(panda, StepForce([0.0, 8.0, 0.0], time=0.02))
    q, v = scenarios.PANDA_Q0.copy(), np.zeros(7)
    built.reset(q)
    measured.reset(q)
    worst = 0.0
    for k in range(150):
        tau = built.tau
        q, v = plant.integrate(k * 1.2e-3, q, v, tau, 1.2e-4, 10)
        a, b = built.step(q), measured.step(q, 1.2e-3)
        worst = max(worst, float(np.abs(a - b).max()))
    assert np.linalg.norm(built.estimate.wrench[:3]) > 6.0  # pushed: the estimate moved
    assert worst < 1e-9
    assert measured.period == 1.2e-3 and measured.dt == 1e-3


def test_a_gap_longer_than_three_periods_is_a_fault_and_a_controlled_stop(panda):
    ctrl = scenarios.panda_controller(panda)
    sim = sa.simulation.Simulator(ctrl, period=lambda k: 3.5e-3 if k == 300 else 1e-3)
    log = sim.run(1.0, scenarios.PANDA_Q0)
    first = np.flatnonzero(log.flagged(sa.Status.FAULT))[0]
    assert log.flagged(sa.Status.PERIOD)[first]
    assert log.t[first] == pytest.approx(0.3035, abs=1e-9)
    assert log.t[-1] < 0.35  # at rest already: the run ends there, the robot stopped
    moved = np.linalg.norm(log.position[-1] - log.position[0])
    assert moved < 1e-3


class _Garbage(Encoder):
    """Encoders that return noise from the given sample on."""

    def __init__(self, after):
        super().__init__()
        self.after, self.k = after, 0

    def measure(self, q):
        self.k += 1
        if self.k > self.after:
            return q + np.random.default_rng(self.k).uniform(-1.0, 1.0, q.shape)
        return q


def _cruise(robot, speed=0.25, accel_time=0.5):
    start = robot.compute(scenarios.PANDA_Q0, np.zeros(7)).position

    def reference(t):
        x = speed * t * t / (2 * accel_time) if t < accel_time else speed * (t - accel_time / 2)
        v = speed * min(t / accel_time, 1.0)
        return {"position": start + np.array([x, 0.0, 0.0]), "velocity": np.r_[v, np.zeros(5)]}

    return reference


@pytest.mark.parametrize("moving", [True, False], ids=["at 0.25 m/s", "at rest"])
def test_an_encoder_failure_ends_in_a_controlled_stop_within_20_mm(panda, moving):
    """Garbage from the encoders: no torque held, the hand stops within 20 mm, at rest."""
    ctrl = scenarios.panda_controller(panda)
    sim = sa.simulation.Simulator(ctrl, divergence=None)
    sim.encoder = _Garbage(after=700)
    log = sim.run(3.0, scenarios.PANDA_Q0, reference=_cruise(panda) if moving else None)
    first = np.flatnonzero(log.flagged(sa.Status.FAULT))[0]
    speed = np.linalg.norm(np.diff(log.position, axis=0), axis=1) / np.diff(log.t)
    assert speed[first - 1] == pytest.approx(0.25 if moving else 0.0, abs=0.005)
    moved = np.linalg.norm(log.position[-1] - log.position[first])
    assert moved < 0.020
    assert np.abs(log.v[-1]).max() < 0.02  # at rest when the robot is stopped
    assert log.t[-1] < log.t[first] + 0.5  # the stop took less than half a second
    assert ctrl.faulted and ctrl.stopped


class _Recorder(SimulatedRobot):
    """A simulated robot that fails on a given read, and records its stop."""

    def __init__(self, *args, fail_at=None, **kwargs):
        super().__init__(*args, **kwargs)
        self.fail_at, self.reads = fail_at, 0

    def read(self) -> Reading:
        self.reads += 1
        if self.reads == self.fail_at:
            raise RuntimeError("the network went away")
        return super().read()


def test_an_exception_in_the_loop_stops_the_robot_and_keeps_the_log(panda):
    ctrl = scenarios.panda_controller(panda)
    robot = _Recorder(Plant(panda), 1e-3, scenarios.PANDA_Q0, fail_at=50)
    with pytest.raises(RuntimeError, match="network") as info:
        sa.run(ctrl, robot, 1.0)
    assert robot.stopped
    assert len(info.value.log.t) == 50


def test_drives_that_add_gravity_are_sent_the_torque_less_gravity(panda):
    """A Franka's convention: the joints receive the same torque, the same run."""
    runs = {}
    for drives in (Drives.NOTHING, Drives.GRAVITY):
        ctrl = scenarios.panda_controller(panda)
        sim = sa.simulation.Simulator(ctrl, StepForce([0.0, 10.0, 0.0], time=0.1), drives=drives)
        runs[drives] = sim.run(0.5, scenarios.PANDA_Q0)
    a, b = runs[Drives.NOTHING], runs[Drives.GRAVITY]
    assert np.abs(a.q - b.q).max() < 1e-9
    assert a.wrench_est[-1, 1] == pytest.approx(10.0, abs=0.5)


def test_the_loop_refuses_a_robot_at_another_period(panda):
    ctrl = scenarios.panda_controller(panda, dt=1.2e-3)
    robot = SimulatedRobot(Plant(panda), 1e-3, scenarios.PANDA_Q0)
    with pytest.raises(sa.exceptions.ModelMismatchError, match="period"):
        sa.run(ctrl, robot, 0.1)


@pytest.mark.parametrize("period", [0.5e-3, 3e-3])
def test_from_half_to_three_nominal_periods_a_push_reads_the_same(panda, period):
    """A 1 ms controller stepped at 0.5 or 3 ms measured reads a 10 N push as 10 N."""
    ctrl = scenarios.panda_controller(panda)
    sim = sa.simulation.Simulator(
        ctrl, StepForce([0.0, 10.0, 0.0], time=0.1), period=lambda k: period
    )
    log = sim.run(1.0, scenarios.PANDA_Q0)
    assert np.diff(log.t) == pytest.approx(period)
    assert ctrl.period == pytest.approx(period)
    assert log.wrench_est[log.t > 0.8, 1].mean() == pytest.approx(10.0, abs=0.1)
    assert not np.any(log.flagged(sa.Status.FAULT))


@pytest.mark.parametrize("dt", [float("nan"), -1e-3, 0.0, 3.001e-3, float("inf")])
def test_a_period_that_cannot_be_is_a_fault(panda, dt):
    ctrl = scenarios.panda_controller(panda)
    ctrl.reset(scenarios.PANDA_Q0)
    ctrl.step(scenarios.PANDA_Q0, 1e-3)
    assert not ctrl.faulted
    tau = ctrl.step(scenarios.PANDA_Q0, dt)
    assert ctrl.status & sa.Status.PERIOD and ctrl.faulted
    gravity = panda.compute(scenarios.PANDA_Q0, np.zeros(7)).nle
    np.testing.assert_allclose(tau, gravity, atol=0.05)  # the controlled stop, at rest


def test_the_controlled_stop_keeps_compensating_a_load_the_model_lacks(panda):
    """2 kg in the hand the model does not have: garbage samples, the hand stops within 20 mm."""
    ctrl = scenarios.panda_controller(panda)
    plant = panda.with_payload(2.0, [0.0, 0.0, 0.0])
    sim = sa.simulation.Simulator(ctrl, plant=plant, divergence=None)
    sim.encoder = _Garbage(after=1000)
    log = sim.run(3.0, scenarios.PANDA_Q0)
    first = np.flatnonzero(log.flagged(sa.Status.FAULT))[0]
    assert log.wrench_est[first - 1, 2] == pytest.approx(-19.6, abs=1.0)  # the load, read
    moved = np.linalg.norm(log.position[-1] - log.position[first])
    assert moved < 0.020
    assert np.abs(log.v[-1]).max() < 0.05


def test_a_stalled_loop_is_a_fault_and_the_arm_is_braked_on_what_it_measures(panda):
    """A 10 ms gap at 0.25 m/s: the encoders are fine, the stop uses them: at rest for real."""
    ctrl = scenarios.panda_controller(panda)
    sim = sa.simulation.Simulator(ctrl, period=lambda k: 10e-3 if k == 700 else 1e-3)
    log = sim.run(3.0, scenarios.PANDA_Q0, reference=_cruise(panda))
    first = np.flatnonzero(log.flagged(sa.Status.FAULT))[0]
    assert (
        log.flagged(sa.Status.PERIOD)[first] and not log.flagged(sa.Status.SAMPLE_REJECTED)[first]
    )
    moved = np.linalg.norm(log.position[-1] - log.position[first])
    assert moved < 0.020
    assert np.abs(log.v[-1]).max() < 0.02  # the true arm, not the model
    assert log.t[-1] < log.t[first] + 1.0


def test_a_fault_just_before_the_end_is_stopped_past_it(panda):
    ctrl = scenarios.panda_controller(panda)
    sim = sa.simulation.Simulator(ctrl, period=lambda k: 10e-3 if k == 780 else 1e-3)
    log = sim.run(0.8, scenarios.PANDA_Q0, reference=_cruise(panda))
    assert ctrl.faulted and ctrl.stopped
    assert log.t[-1] > 0.85  # past the run's 0.8 s, to the stop's end
    assert np.abs(log.v[-1]).max() < 0.02


def test_in_a_fault_no_sample_can_raise(panda):
    ctrl = scenarios.panda_controller(panda)
    ctrl.reset(scenarios.PANDA_Q0)
    ctrl.step(scenarios.PANDA_Q0, float("nan"))  # a clock that broke: a fault
    tau = ctrl.step(np.full(7, np.nan))  # then the encoders: ignored, the stop goes on
    assert ctrl.faulted and np.all(np.isfinite(tau))
    fresh = scenarios.panda_controller(panda)  # out of a fault: a rejected sample
    fresh.reset(scenarios.PANDA_Q0)
    tau = fresh.step(np.full(7, np.nan))
    assert fresh.status & sa.Status.SAMPLE_REJECTED and not fresh.faulted
    assert np.all(np.isfinite(tau))


def test_an_observer_that_cannot_run_at_a_period_makes_it_a_fault(panda):
    observer = sa.observers.ExtendedSlidingModeObserver(panda, 100.0, eps=0.01, max_substeps=2)
    ctrl = sa.AdmittanceController(panda, observer, mass=2.0, damping=200.0, stiffness=1000.0,
                                   k1=100.0, k2=100.0, dt=1e-3)  # fmt: skip
    ctrl.reset(scenarios.PANDA_Q0)
    ctrl.step(scenarios.PANDA_Q0, 2.5e-3)  # needs more sub-steps than it may take
    assert ctrl.status & sa.Status.PERIOD and ctrl.faulted


def test_periods_switched_and_back_leave_the_nominal_step_as_built(panda):
    """Random measured periods, then the nominal one: the step is a fresh controller's."""
    rng = np.random.default_rng(3)
    used, fresh = scenarios.panda_controller(panda), scenarios.panda_controller(panda)
    plant = Plant(panda, StepForce([0.0, 8.0, 0.0], time=0.02))
    q, v = scenarios.PANDA_Q0.copy(), np.zeros(7)
    used.reset(q)
    for k in range(200):
        dt = rng.uniform(0.6e-3, 2.5e-3)
        q, v = plant.integrate(k * 1e-3, q, v, used.tau, dt / 10, 10)
        used.step(q, dt)
    assert used.observer.dt == used.period
    qs = []
    for k in range(100):
        q, v = plant.integrate(k * 1e-3, q, v, used.tau, 1e-4, 10)
        qs.append(q)
    used.reset(qs[0])
    fresh.reset(qs[0])
    worst = max(float(np.abs(used.step(qk) - fresh.step(qk)).max()) for qk in qs[1:])
    assert worst == 0.0 and used.observer.dt == 1e-3


@pytest.mark.parametrize("bad", ["position", "velocity", "acceleration"])
def test_a_non_finite_reference_is_refused_and_the_target_kept(panda, bad):
    ctrl = scenarios.panda_controller(panda)
    ctrl.reset(scenarios.PANDA_Q0)
    good = {"position": ctrl.target.position + 0.01, "velocity": np.full(6, 0.001),
            "acceleration": np.zeros(6)}  # fmt: skip
    ctrl.set_reference(**good)
    before = ctrl.target
    wrong = {k: v.copy() for k, v in good.items()}
    wrong[bad][1] = np.nan
    wrong["position"] = wrong["position"] + 0.02 if bad != "position" else wrong["position"]
    with pytest.raises(sa.exceptions.NonFiniteError, match=bad):
        ctrl.set_reference(**wrong)
    after = ctrl.target
    for field in ("position", "rotation", "velocity", "acceleration"):
        np.testing.assert_array_equal(getattr(after, field), getattr(before, field))


@pytest.mark.parametrize("enabled", [True, False], ids=["collector on", "collector off"])
def test_the_garbage_collector_is_off_while_the_loop_runs_and_as_it_was_after(panda, enabled):
    """A full collection in a long-lived process takes tens to hundreds of milliseconds
    (0.7 s for 3 million objects measured here): missed periods at 1 kHz. CI saw one: the
    simulated Franka's first period after a restart measured 79 ms, a FAULT."""
    import gc

    seen = []
    ctrl = scenarios.panda_controller(panda)
    robot = _Recorder(Plant(panda), 1e-3, scenarios.PANDA_Q0, fail_at=50)
    was = gc.isenabled()
    try:
        (gc.enable if enabled else gc.disable)()
        log = sa.run(ctrl, SimulatedRobot(Plant(panda), 1e-3, scenarios.PANDA_Q0), 0.02,
                     callback=lambda *_: seen.append(gc.isenabled()))  # fmt: skip
        assert len(log.t) == 21 and not any(seen)
        assert gc.isenabled() == enabled
        with pytest.raises(RuntimeError, match="network"):  # and on the way out of a failure
            sa.run(ctrl, robot, 1.0, callback=lambda *_: seen.append(gc.isenabled()))
        assert gc.isenabled() == enabled and len(seen) == 21 + 50 and not any(seen)
    finally:
        (gc.enable if was else gc.disable)()
