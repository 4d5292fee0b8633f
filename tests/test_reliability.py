"""When things go wrong on a real arm: each failure is detected, each reaction a controlled stop.

One test per row of the reliability table (docs/robustness.md, produced by
benchmarks/reliability.py): the case that went wrong, and the bound it now keeps.
"""

import numpy as np
import pinocchio as pin
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios
from sensorless_admittance.exceptions import LimitError

Q0 = scenarios.PANDA_Q0


@pytest.fixture(scope="module")
def panda():
    return scenarios.panda_robot()


def _with_model_limits(robot, effort=None, velocity=None):
    """``robot`` with some URDF limits overwritten on the Pinocchio model (as a URDF gives them)."""
    model = pin.Model(robot.model)
    if effort is not None:
        model.effortLimit = np.array(effort, float)
    if velocity is not None:
        model.velocityLimit = np.array(velocity, float)
    return sa.RobotModel(model, robot.ee_frame)


def _ctrl(robot, observer="proposed", **kw):
    """The Panda presets (scenarios.panda_controller), with any constructor argument changed."""
    gains = dict(
        mass=scenarios.PANDA_MASS, damping=scenarios.PANDA_DAMPING,
        stiffness=scenarios.PANDA_STIFFNESS, k1=scenarios.PANDA_K, k2=scenarios.PANDA_K, dt=1e-3,
    )  # fmt: skip
    gains.update(kw)
    obs = scenarios.scenario_observer(observer, robot, scenarios.PANDA_OMEGA,
                                      scenarios.MOMENTUM_GAIN)  # fmt: skip
    return sa.AdmittanceController(robot, obs, **gains)


# ------------------------------------------------------- no silent holes in the limits
@pytest.mark.parametrize("value", [0.0, -1.0, np.inf])
def test_an_effort_limit_of_zero_negative_or_missing_is_an_error_naming_the_joint(panda, value):
    effort = panda.effort_limits.copy()
    effort[4] = value
    robot = _with_model_limits(panda, effort=effort)
    with pytest.raises(LimitError, match="panda_joint5") as info:
        _ctrl(robot)
    assert info.value.kind == "effort" and info.value.joints == ("panda_joint5",)
    assert "torque_limits=" in str(info.value)


def test_explicit_torque_limits_replace_a_missing_one_and_clip_there(panda):
    effort = panda.effort_limits.copy()
    effort[4] = 0.0
    robot = _with_model_limits(panda, effort=effort)
    limits = panda.effort_limits  # given by hand
    ctrl = _ctrl(robot, torque_limits=limits)
    np.testing.assert_array_equal(ctrl.torque_limits, limits)
    fixed = robot.with_limits(effort=limits)  # or on the model
    np.testing.assert_array_equal(_ctrl(fixed).torque_limits, limits)


@pytest.mark.parametrize("value", [0.0, -2.0, np.nan])
def test_a_velocity_limit_of_zero_is_an_error_unless_max_jump_is_given(panda, value):
    velocity = panda.velocity_limits.copy()
    velocity[2] = value
    robot = _with_model_limits(panda, velocity=velocity)
    with pytest.raises(LimitError, match="panda_joint3") as info:
        _ctrl(robot)
    assert info.value.kind == "velocity" and "max_jump=" in str(info.value)
    ctrl = _ctrl(robot, max_jump=1e-3)
    np.testing.assert_allclose(ctrl.supervisor.max_jump, 1e-3)


def test_reset_beyond_a_position_limit_is_refused_saying_by_how_much(panda):
    ctrl = _ctrl(panda)
    q = Q0.copy()
    q[3] = panda.lower_limits[3] - 0.02
    with pytest.raises(LimitError, match=r"panda_joint4 .* 0\.0200 below its lower limit") as info:
        ctrl.reset(q)
    assert info.value.kind == "position" and info.value.joints == ("panda_joint4",)
    # within the tolerance a sample gets (max_jump), at the limit: accepted
    q[3] = panda.lower_limits[3] - 0.5 * float(ctrl.supervisor.max_jump[3])
    ctrl.reset(q)
    assert not ctrl.faulted


def test_reset_faster_than_the_arm_can_move_is_refused_saying_by_how_much(panda):
    # before: reset(q, v0) took 30 rad/s on every joint; on NaN samples the stop's model
    # then coasted from there and its velocity grew to 1e224 rad/s: NaN torque 114 periods on
    ctrl = _ctrl(panda)
    v0 = np.zeros(7)
    v0[1] = 1.5 * panda.velocity_limits[1]
    with pytest.raises(LimitError, match=r"panda_joint2 at \+3\.2625 rad/s is 1\.50 x") as info:
        ctrl.reset(Q0, v0)
    assert info.value.kind == "velocity" and info.value.joints == ("panda_joint2",)
    v0[1] = 1.05 * panda.velocity_limits[1]  # within the 110 % the controller faults at
    ctrl.reset(Q0, v0)
    assert not ctrl.faulted


def test_the_stop_on_no_sample_never_coasts_faster_than_the_arm_can_move(panda):
    # the model carries the stop's state on when no sample is trusted (semi-implicit Euler
    # on M⁻¹ (τ - C v - G)); past the limits that grows without bound (from 4.6 x the
    # limits: 304 rad/s in 5 s). One period from 3 x the limits, pushed on at 1000 rad/s²,
    # and one from 0.5 mrad inside the lower limit of joint 4 at -1 rad/s: the velocity is
    # held to the speed the supervisor faults at, the position to the sample's range,
    # where the joint stops.
    from types import SimpleNamespace

    from sensorless_admittance import pipeline

    sp = sa.supervision.MeasurementSupervisor(panda, 1e-3).params
    ds = SimpleNamespace(q=Q0.copy(), v=3.0 * panda.velocity_limits)
    ctl = SimpleNamespace(dt=np.array([1e-3]), acc=np.full(7, 1000.0))
    pipeline.coast(ds, ctl, np.zeros(7), sp)
    np.testing.assert_allclose(ds.v, sp.fast, rtol=0, atol=0)
    np.testing.assert_allclose(ds.q, Q0 + 1e-3 * sp.fast, rtol=0, atol=1e-15)
    ds.q[3], ds.v[3], ctl.acc[:] = sp.lower[3] + 5e-4, -1.0, 0.0
    pipeline.coast(ds, ctl, np.zeros(7), sp)
    assert ds.q[3] == sp.lower[3] and ds.v[3] == 0.0


# ------------------------------------------------------------ every sensor failure a FAULT
TWENTY_BITS = 2 * np.pi / 2**20


class _Failing(sa.simulation.Encoder):
    """20-bit encoders that fail from sample ``start`` for ``length`` samples, as ``how``."""

    def __init__(self, how, start=700, length=2000, resolution=TWENTY_BITS):
        super().__init__(resolution=resolution)
        self.how, self.start, self.length, self.k, self.last = how, start, length, 0, None

    def measure(self, q):
        self.k += 1
        good = super().measure(q)
        if not self.start < self.k <= self.start + self.length:
            self.last = good
            return good
        if self.how == "freeze":
            return self.last.copy()
        bad = good.copy()
        bad[self.k % q.size] = {"nan": np.nan, "inf": np.inf}[self.how]
        return bad


def _cruise(robot, speed=0.25, accel_time=0.5):
    """The hand along +x, at ``speed`` after ``accel_time`` (0.25 m/s from 0.5 s)."""
    start = robot.compute(Q0, np.zeros(7)).position

    def reference(t):
        x = speed * t * t / (2 * accel_time) if t < accel_time else speed * (t - accel_time / 2)
        v = speed * min(t / accel_time, 1.0)
        return {"position": start + np.array([x, 0.0, 0.0]), "velocity": np.r_[v, np.zeros(5)]}

    return reference


@pytest.mark.parametrize("how", ["freeze", "nan", "inf"])
def test_a_failing_encoder_while_moving_is_a_fault_in_20_ms_and_a_stop_in_20_mm(panda, how):
    """Freeze (the same sample every period) or NaN/inf from one encoder at 0.25 m/s.

    Before: a frozen encoder was never rejected (no FAULT in 2 s, a phantom
    114 N, the hand 334 mm away after 0.5 s); NaN raised NonFiniteError at
    every step, with nothing to send (the arm fell 1,133 mm).
    """
    ctrl = _ctrl(panda)
    sim = sa.simulation.Simulator(ctrl, divergence=None)
    sim.encoder = _Failing(how)
    log = sim.run(1.5, Q0, reference=_cruise(panda))
    failed = 700  # the first bad sample is the 701st reading: log row 700
    speed = np.linalg.norm(log.position[failed] - log.position[failed - 1]) / 1e-3
    assert speed == pytest.approx(0.25, abs=0.005)
    first = np.flatnonzero(log.flagged(sa.Status.FAULT))[0]
    assert log.t[first] - log.t[failed] <= 0.020
    assert log.flagged(sa.Status.SAMPLE_REJECTED)[failed]
    assert log.flagged(sa.Status.SAMPLE_FROZEN)[failed] == (how == "freeze")
    moved = np.linalg.norm(log.position[-1] - log.position[failed])
    assert moved <= 0.020
    assert np.abs(log.v[-1]).max() < 0.02 and ctrl.stopped
    assert np.all(np.isfinite(log.tau))


@pytest.mark.parametrize("bits", [20, 14])
def test_repeated_samples_of_an_arm_at_rest_or_moving_slowly_are_no_freeze(panda, bits):
    """Encoders repeat their count at rest and, coarse ones, in slow motion: that is real."""
    ctrl = _ctrl(panda)
    sim = sa.simulation.Simulator(ctrl, divergence=None)
    sim.encoder = sa.simulation.Encoder(resolution=2 * np.pi / 2**bits)
    log = sim.run(1.5, Q0, reference=_cruise(panda, speed=0.02))  # ~0.05 rad/s joints
    repeated = np.all(np.diff(log.q_measured, axis=0) == 0.0, axis=1)
    assert repeated.sum() > (10 if bits == 14 else 0)  # (14 bits: many; 20 bits: at rest)
    assert not np.any(log.flagged(sa.Status.FAULT))
    assert not np.any(log.flagged(sa.Status.SAMPLE_FROZEN))


class _StaleClock(sa.simulation.SimulatedRobot):
    """A robot that repeats its last time stamp on one reading (a stale state)."""

    def read(self):
        reading = super().read()
        self.reads = getattr(self, "reads", 0) + 1
        if self.reads == 700:
            return sa.hardware.Reading(self.last, reading.q)
        self.last = reading.time
        return reading


def test_stale_time_stamps_are_a_fault_at_once(panda):
    """A time stamp that does not advance is a period of 0: a fault of that step."""
    ctrl = _ctrl(panda)
    robot = _StaleClock(sa.simulation.Plant(panda), 1e-3, Q0)
    log = sa.run(ctrl, robot, 1.5, reference=_cruise(panda))
    first = np.flatnonzero(log.flagged(sa.Status.FAULT))[0]
    assert first == 700 and log.flagged(sa.Status.PERIOD)[first]
    assert np.linalg.norm(log.position[-1] - log.position[first]) <= 0.020
    assert ctrl.stopped


# ------------------------------------------------------------- taking over a moving arm
SIGNS = np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0])


def _takeover(panda, speed, known):
    """The arm moving at ``speed`` rad/s on every joint when the controller takes it."""
    ctrl = _ctrl(panda)
    v0 = speed * SIGNS
    robot = sa.simulation.SimulatedRobot(
        sa.simulation.Plant(panda), 1e-3, Q0, v0=v0, encoder=sa.simulation.Encoder(
            resolution=TWENTY_BITS))  # fmt: skip
    if not known:
        return ctrl, sa.run(ctrl, robot, 1.0)
    log = sa.simulation.SimulationLog.for_robot(1001, panda, {})
    reading = robot.start()
    ctrl.reset(reading.q, v0)
    for k in range(1001):
        if k:
            ctrl.step(reading.q)
        rec = ctrl.step_record()
        robot.write(rec.tau)
        q, v, position, rotation, wrench = robot.truth()
        log.record_step(k, 1e-3 * k, q, v, reading.q, position, rotation, wrench, rec, 0.0)
        reading = robot.read()
    return ctrl, log


@pytest.mark.parametrize("known", [False, True], ids=["reset(q)", "reset(q, v0)"])
@pytest.mark.parametrize("speed", [0.5, 1.5])
def test_taking_over_a_moving_arm_gives_no_phantom_force_no_reflex_and_no_fault(
    panda, speed, known
):
    """Before: reset(q) at 0.5 rad/s read a phantom 270 N and tripped the reflex in 1 ms; at
    1.5 rad/s a FAULT in 5 ms; reset(q, v0) diverged (a hold reference at rest)."""
    ctrl, log = _takeover(panda, speed, known)
    force = np.linalg.norm(log.wrench_est[:, :3], axis=1)
    assert force.max() <= 5.0
    for flag in (sa.Status.COLLISION, sa.Status.FAULT, sa.Status.SAMPLE_REJECTED):
        assert not np.any(log.flagged(flag)), flag
    taking = np.flatnonzero(log.flagged(sa.Status.TAKEOVER))  # measured, braked: one block
    assert taking[0] == (0 if known else 1) and np.all(np.diff(taking) == 1)
    assert log.t[taking[-1]] < 0.3  # then held
    assert np.abs(np.diff(log.tau, axis=0)).max() <= 1.0 + 1e-9  # within the rate limit
    assert np.all(np.abs(log.v) <= panda.velocity_limits)
    assert np.abs(log.v[-1]).max() < 0.01  # taken over: brought to rest, held
    assert panda.within_limits(log.q[-1])


def test_taking_over_an_arm_near_its_velocity_limits_is_braked_not_a_fault(panda):
    # 0.9 of every joint's limit: the arm, its gravity held while its motion is measured,
    # passes its limits (measured: 1.37 x) before braking brings it down; that braking is
    # the controlled stop's own, and OVERSPEED (which first stopped it at 21 ms) waits for it
    speed = 0.9 * panda.velocity_limits.min() / np.abs(SIGNS).max()
    ctrl, log = _takeover(panda, speed, False)
    assert not np.any(log.flagged(sa.Status.FAULT))
    assert np.abs(log.v[-1]).max() < 0.01  # brought to rest, held
    assert np.linalg.norm(log.wrench_est[:, :3], axis=1).max() <= 5.0  # no phantom [N]


def test_taking_over_an_arm_at_rest_is_the_plain_reset(panda):
    """At rest the first sample shows no motion: no measuring window, the same run."""
    a, b = _ctrl(panda), _ctrl(panda)
    a.reset(Q0)
    b.reset(Q0, np.zeros(7))
    for _ in range(20):
        np.testing.assert_array_equal(a.step(Q0), b.step(Q0))
    assert not a.status & sa.Status.TAKEOVER


# ---------------------------------------------------------- hand guiding feels like its parameters
@pytest.mark.parametrize("arm", ["planar", "panda"])
def test_hand_guiding_moves_the_hand_at_f_over_c_from_the_start_of_a_push(panda, arm):
    """K = 0, C = 50 N·s/m, a steady 5 N: 100 mm/s. Before: the push's step raised the
    damping (contact stability) for 0.5 s in free space: 50 mm/s, then 58 mm/s."""
    if arm == "planar":
        robot, q0 = scenarios.planar_robot(), scenarios.planar_ik(0.46, 0.15)
        ctrl = sa.AdmittanceController(robot, sa.NonlinearObserver(robot, 100.0), dt=1e-3,
                                       mass=2.0, damping=50.0, stiffness=0.0, k1=200.0,
                                       k2=200.0)  # fmt: skip
    else:
        robot, q0 = panda, Q0
        damping = np.r_[50.0, 50.0, 50.0, scenarios.PANDA_DAMPING[3:]]
        stiffness = np.r_[0.0, 0.0, 0.0, scenarios.PANDA_STIFFNESS[3:]]
        ctrl = _ctrl(panda, damping=damping, stiffness=stiffness)
    log = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([5.0, 0, 0], 0.1)).run(1.0, q0)
    moving = (log.t >= 0.3) & (log.t <= 1.0)  # from 5 M/C = 0.2 s after the push
    speed = np.diff(log.position[:, 0])[moving[1:]] / np.diff(log.t)[moving[1:]]
    assert np.all(np.abs(speed - 0.1) <= 0.05 * 0.1)
    assert not np.any(log.flagged(sa.Status.DAMPING_RAISED))


@pytest.mark.parametrize(
    "wrench", [[-15.0, 0, -5.0, 0, 0, 0], [15.0, 0, 0, 0, 0, 0]], ids=["fold", "stretch"]
)
def test_light_hand_guiding_into_the_limits_for_5_s_is_held_by_the_guard_not_a_fault(panda, wrench):
    """Every axis free (K = 0, C = 50 N·s/m and 1 N·m·s/rad), 20-bit encoders, 1000 N·m/s:
    folding the arm to its base (15 N), stretching it out to its boundary (15 N). Before:
    FAULT at 3.57 / 2.34 s, joints at 777 / 350 % of their limits (the stretch still at
    1.83 s, 115 %, until the force estimate near the stretched pose was damped by the
    admittance's mobility: evenly damped, it flapped the wrist). (The 2 N·m twist into
    joint 7's limit is still open: docs/robustness.md.)"""
    ctrl = _ctrl(panda, stiffness=np.zeros(6), damping=np.array([50.0, 50, 50, 1, 1, 1]),
                 torque_rate_limit=1000.0)  # fmt: skip
    sim = sa.simulation.Simulator(ctrl, sa.simulation.StepForce(wrench, 0.1), divergence=None)
    sim.encoder = sa.simulation.Encoder(resolution=TWENTY_BITS)
    log = sim.run(5.0, Q0)
    assert not np.any(log.flagged(sa.Status.FAULT))
    assert np.all(np.abs(log.v) <= panda.velocity_limits)  # the bound: 100 %
    assert np.all((log.q >= panda.lower_limits) & (log.q <= panda.upper_limits))
    assert np.any(log.flagged(sa.Status.JOINT_LIMIT))  # it got to the limits


def _guiding(panda, **kw):
    """Hand guiding on the Panda: translation free (K = 0, C = 50 N·s/m), orientation held."""
    damping = np.r_[50.0, 50.0, 50.0, scenarios.PANDA_DAMPING[3:]]
    stiffness = np.r_[0.0, 0.0, 0.0, scenarios.PANDA_STIFFNESS[3:]]
    return _ctrl(panda, damping=damping, stiffness=stiffness, **kw)


def test_a_weight_grasped_during_hand_guiding_is_flagged_and_held(panda):
    """1 kg at the hand from 0.5 s (9.81 N down), the controller not told. Before: followed
    down at F/C for ever (196 mm/s), no flag."""
    ctrl = _guiding(panda)
    sim = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([0.0, 0.0, -9.81], 0.5))
    sim.encoder = sa.simulation.Encoder(resolution=TWENTY_BITS)
    log = sim.run(2.5, Q0)
    held = np.flatnonzero(log.flagged(sa.Status.WEIGHT_HELD))
    assert held.size and log.t[held[0]] - 0.5 <= 0.2
    assert np.all(log.flagged(sa.Status.WEIGHT_HELD)[held[0] :])  # until told otherwise
    sink = log.position[500, 2] - log.position[:, 2].min()  # over the 2 s after [m]
    assert sink <= 0.030 and ctrl.weight_held  # (measured: 23 mm, held 0.12 s after)
    ctrl.set_payload(1.0)  # told: the model holds it, the watch starts again
    assert not ctrl.weight_held


@pytest.mark.parametrize("push", [[5.0, 0.0, 0.0], [4.0, 0.0, -6.0]], ids=["across", "slanted"])
def test_a_push_with_a_horizontal_part_is_followed_not_held(panda, push):
    ctrl = _guiding(panda)
    log = sa.simulation.Simulator(ctrl, sa.simulation.StepForce(push, 0.1)).run(1.0, Q0)
    assert not np.any(log.flagged(sa.Status.WEIGHT_HELD))
    speed = np.linalg.norm(log.position[-1] - log.position[-101]) / 0.1
    assert speed == pytest.approx(np.linalg.norm(push) / 50.0, rel=0.05)  # F / C


def test_the_weight_watch_can_be_switched_off(panda):
    ctrl = _guiding(panda, weight_hold=None)
    log = sa.simulation.Simulator(ctrl, sa.simulation.StepForce([0.0, 0.0, -9.81], 0.1)).run(
        1.0, Q0
    )
    assert not np.any(log.flagged(sa.Status.WEIGHT_HELD))
    speed = (log.position[-101, 2] - log.position[-1, 2]) / 0.1
    assert speed == pytest.approx(9.81 / 50.0, rel=0.05)  # followed down at F / C


def test_taking_over_a_continuous_joint_turning_across_its_wrap(tmp_path):
    """A turntable joint read in (-π, π] crossing π while it is taken over: one motion."""
    from pathlib import Path

    planar = scenarios.planar_robot()
    urdf = Path(planar.source["urdf"]).read_text()
    urdf = urdf.replace('name="joint1" type="revolute"', 'name="joint1" type="continuous"')
    (tmp_path / "cont.urdf").write_text(urdf)
    robot = sa.RobotModel.from_urdf(tmp_path / "cont.urdf", "ee", axes="x,z")

    class Wrapping(sa.simulation.Encoder):
        def measure(self, q):
            out = q.copy()
            out[0] = (out[0] + np.pi) % (2 * np.pi) - np.pi
            return out

    ctrl = sa.AdmittanceController(robot, sa.NonlinearObserver(robot, 100.0), dt=1e-3,
                                   **scenarios.PAPER_GAINS)  # fmt: skip
    q0 = np.array([np.pi - 0.0025, -1.0])
    arm = sa.simulation.SimulatedRobot(sa.simulation.Plant(robot), 1e-3, q0, v0=[1.0, 0.0],
                                       encoder=Wrapping())  # fmt: skip
    log = sa.run(ctrl, arm, 0.5)
    assert not np.any(log.flagged(sa.Status.FAULT) | log.flagged(sa.Status.SAMPLE_REJECTED))
    assert np.abs(log.v_est[15:30, 0] - log.v[15:30, 0]).max() < 0.05  # fitted across the wrap
    assert np.abs(log.v[-1]).max() < 0.01


def test_explicit_limits_are_finite(panda):
    for kind in ("effort", "velocity"):
        with pytest.raises(sa.exceptions.ParameterError, match="finite"):
            panda.with_limits(**{kind: np.inf})


def test_a_reference_left_as_it_is_during_a_takeover_is_no_target_given(panda):
    """set_reference() with nothing (the pose kept) every step while the arm is taken over,
    then a 5 cm move: reached. Before the fix the pose the takeover had set was taken for a
    target given, restored when the arm was held, and the move ended in a FAULT."""
    ctrl = _ctrl(panda)
    arm = sa.simulation.SimulatedRobot(sa.simulation.Plant(panda), 1e-3, Q0, v0=0.3 * SIGNS)
    reading = arm.start()
    ctrl.reset(reading.q)
    seen = 0
    for _ in range(300):
        ctrl.set_reference()
        arm.write(ctrl.tau)
        ctrl.step(arm.read().q)
        seen |= int(ctrl.status)
    assert seen & sa.Status.TAKEOVER
    target = arm.truth().position + np.array([0.0, 0.05, 0.0])
    for _ in range(1700):
        ctrl.set_reference(position=target)
        arm.write(ctrl.tau)
        ctrl.step(arm.read().q)
        seen |= int(ctrl.status)
    assert not seen & sa.Status.FAULT
    assert np.linalg.norm(arm.truth().position - target) < 1e-6


# ------------------------------------------------------------ collision levels for the arm at hand
def _arm(name):
    """A shipped arm at its start pose, or a UR10 / UR3 of example-robot-data (held out)."""
    if name in ("ur10", "ur3"):
        folder = sa.robot_data.robots_dir() / "ur_description" / "urdf"
        return sa.RobotModel.from_urdf(folder / f"{name}_robot.urdf", "tool0"), scenarios.UR5_Q0
    if name == "panda":
        return scenarios.panda_robot(), Q0
    return sa.RobotModel.from_example_robot_data(name), scenarios.START[name]


@pytest.mark.parametrize("name", ["panda", "ur5", "ur10", "ur3", "kinova", "so100"])
def test_a_touch_at_20_mm_s_onto_a_stiff_surface_keeps_contact_on_every_arm(name):
    """The presets bring the hand down at 20 mm/s onto a 10⁵ N/m surface 10 mm below, 20 mm
    past it. Before: the UR10 faulted at 318 ms with the Panda's collision levels (contact
    lost for 15 ms, 10.1 N at 3 s); the SO-100 faulted at 570 ms, its model without the
    rotor inertia of its servos (the wrist roll, 6.5e-5 kg·m², spun by the touch)."""
    robot, q0 = _arm(name)
    extra = {"null_damping": scenarios.DEMO[name]["null_damping"]} if name in scenarios.DEMO else {}
    ctrl = scenarios.default_controller(robot, momentum_gain=scenarios.MOMENTUM_GAIN,
                                        damping_ratio=scenarios.PANDA_DAMPING_RATIO,
                                        **extra)  # fmt: skip
    p0 = robot.compute(q0, np.zeros(robot.nv)).position
    surface = sa.simulation.SpringDamperPlane(p0 - [0, 0, 0.01], [0, 0, 1.0], 1e5, 300.0)
    rest = np.zeros(robot.task.dim - 3)

    def reference(t):
        down = -0.02 if 0.05 < t < 1.55 else 0.0
        return {"position": p0 - [0.0, 0.0, min(0.02 * max(t - 0.05, 0.0), 0.03)],
                "velocity": np.r_[0.0, 0.0, down, rest]}  # fmt: skip

    sim = sa.simulation.Simulator(ctrl, surface, divergence=None)
    sim.encoder = sa.simulation.Encoder(resolution=TWENTY_BITS)
    log = sim.run(3.0, q0, reference=reference)
    force = log.wrench[:, 2]
    touch = np.flatnonzero(force > 0.5)[0]
    assert np.all(force[touch:] > 1e-6)  # contact never lost after touch-down
    assert not np.any(log.flagged(sa.Status.FAULT) | log.flagged(sa.Status.COLLISION))
    assert force[-1] == pytest.approx(20.0, abs=1.0)  # 20 mm past it at the presets' 1000 N/m


# ------------------------------------------------------- friction the model lacks, at rest
def _at_rest_with_stribeck(panda, ratio, seconds, model=None, swings=None):
    """The presets hold home with 20-bit encoders; the plant has Stribeck friction.

    ``swings``: a list given the supervisor's count of each joint's swings at the end."""
    coulomb = sa.friction.panda_friction().torque(np.ones(7))  # Gaz et al. at 1 rad/s
    friction = sa.friction.StribeckFriction(
        static=ratio * coulomb, coulomb=coulomb, stribeck_velocity=0.05, velocity_scale=0.01
    )
    sim = sa.simulation.Simulator(
        scenarios.panda_controller(model or panda), plant=panda.with_friction(friction),
        divergence=None,
        encoder_resolution=2 * np.pi / 2**20,
    )  # fmt: skip
    log = sim.run(seconds, Q0)
    if swings is not None:
        swings.extend(int(k) for k in sim.controller.supervisor.state.swings)
    return log


def test_a_limit_cycle_at_rest_from_friction_the_model_lacks_is_caught_and_stopped(panda):
    # before: with static friction twice its Coulomb level the arm at rest self-oscillated
    # from 1.0 s (the URDF model; from 0.46 s with the shipped friction model), nothing
    # caught it until the samples were rejected at 2.3 s (1.21 s), joints at 25 (42) rad/s
    shipped = panda.with_friction(sa.friction.panda_friction())  # no static peak in it
    log = _at_rest_with_stribeck(panda, 2.0, 3.0, model=shipped)
    fault = np.flatnonzero(log.flagged(sa.Status.FAULT))
    assert fault.size and log.flagged(sa.Status.LIMIT_CYCLE)[fault[0]]
    assert log.t[fault[0]] < 1.0  # [s] (measured: 0.58 s)
    assert np.abs(log.v).max() < 0.1 * panda.velocity_limits.min()  # (measured: 0.111 rad/s)
    travel = np.linalg.norm(log.position - log.position[0], axis=1).max()
    assert travel < 3e-3  # [m], the stop included (measured: 1.0 mm)
    # the URDF model's oscillation (the elbow at 4 Hz) swings less regularly than the force
    # estimate's count asks, and below its band: the joints' swings stop it (1.385 s), the
    # guard holding them within their velocity limits. OVERSPEED stopped it (1.32 s) before
    # the guard counted on the rate limit, the joints past the limits; with that alone,
    # nothing did: the guard held the oscillation at 60-89 % of them
    swings = []
    log = _at_rest_with_stribeck(panda, 2.0, 2.0, swings=swings)
    fault = np.flatnonzero(log.flagged(sa.Status.FAULT))
    assert fault.size and log.flagged(sa.Status.LIMIT_CYCLE)[fault[0]]
    assert max(swings) >= sa.supervision.SWINGS  # the joints' count, not the force's
    assert log.t[fault[0]] < 1.6  # [s] (measured: 1.385 s)
    assert (np.abs(log.v) / panda.velocity_limits).max() < 0.7  # (measured: 0.52)


def test_encoder_noise_is_no_limit_cycle(panda):
    # a first detector counted any swing past the threshold: 1e-5 rad of noise on 20-bit
    # encoders, in the band, faulted the presets at rest in 0.09 s
    ctrl = _ctrl(panda)
    sim = sa.simulation.Simulator(ctrl, divergence=None)
    sim.encoder = sa.simulation.Encoder(1e-5, resolution=TWENTY_BITS, seed=3)
    log = sim.run(2.0, Q0)
    assert not log.flagged(sa.Status.FAULT).any()


def test_friction_the_damping_holds_leaves_the_arm_still(panda):
    log = _at_rest_with_stribeck(panda, 1.5, 3.0)  # static 1.5 x Coulomb: stable
    assert not log.flagged(sa.Status.FAULT).any()
    assert np.abs(log.v).max() < 0.02  # [rad/s] (measured: 0.008)
    assert np.ptp(log.position, axis=0).max() < 1e-4  # [m] (measured: 0.02 mm)


def test_stribeck_friction_is_its_formula_and_refuses_a_coulomb_above_static():
    f = sa.friction.StribeckFriction(static=2.0, coulomb=1.0, viscous=0.1, stribeck_velocity=0.05,
                                     velocity_scale=0.01, nv=1)  # fmt: skip
    v = np.array([-0.3, -0.05, 0.0, 0.01, 0.05, 0.3])
    expected = (1.0 + np.exp(-((v / 0.05) ** 2))) * np.tanh(v / 0.01) + 0.1 * v
    np.testing.assert_allclose(f.torque(v), expected, rtol=1e-14)
    h = 1e-7  # the derivative against central differences
    np.testing.assert_allclose(f.derivative(v), (f.torque(v + h) - f.torque(v - h)) / (2 * h),
                               rtol=1e-6, atol=1e-6)  # fmt: skip
    assert f.derivative(np.array([0.04]))[0] < 0.0  # the falling (Stribeck) stretch
    assert sa.friction.friction_from_dict(f.to_dict()) == f
    with pytest.raises(sa.exceptions.ParameterError, match="coulomb"):
        sa.friction.StribeckFriction(static=1.0, coulomb=2.0, nv=1)


def test_a_limit_cycle_that_grows_fast_is_caught_by_the_joints_swings(panda):
    # static friction three times its Coulomb level: the oscillation grows within a few
    # cycles, faster than the force estimate's band shows it; first: LIMIT_CYCLE only at
    # 1.02 s, with joints at 12 rad/s (five times their limits); then OVERSPEED at 0.857 s,
    # joints at 135 % of their limits; now the joints' swings stop it within the limits
    swings = []
    log = _at_rest_with_stribeck(panda, 3.0, 1.5, swings=swings)
    fault = np.flatnonzero(log.flagged(sa.Status.FAULT))
    assert fault.size and log.flagged(sa.Status.LIMIT_CYCLE)[fault[0]]
    assert max(swings) >= sa.supervision.SWINGS  # the joints' count, not the force's
    assert log.t[fault[0]] < 1.0  # [s] (measured: 0.781 s)
    before = np.abs(log.v[: fault[0] + 1]) / panda.velocity_limits
    assert before.max() < 0.7  # (measured: 0.42)


def test_a_joint_swinging_at_speed_is_a_limit_cycle_and_a_slow_or_small_one_is_not(panda):
    sup = sa.supervision.MeasurementSupervisor(panda, 1e-3)
    swing = sa.supervision.SWING_SPEED * panda.velocity_limits
    np.testing.assert_allclose(sup.params.swing_speed, swing)
    h = 1e-3

    def run(amplitude, hz, seconds, decay=1.0):
        """Joint 2 at amplitude · its swing speed, a sine at hz, its amplitude times decay each
        half-cycle; the period of the verdict."""
        for arr in (sup.state.side, sup.state.since, sup.state.swings, sup.state.peak,
                    sup.state.last_peak):  # fmt: skip
            arr[:] = 0
        for k in range(int(seconds / h)):
            v = np.zeros(7)
            v[1] = amplitude * decay ** (2 * hz * k * h) * swing[1] * np.sin(2 * np.pi * hz * k * h)
            if sa.supervision.swinging(sup.params, sup.state, v, h):
                return k
        return None

    # 4 Hz at twice the swing speed: past it one way from 1/12 of a cycle (20.8 ms) on, the
    # other way half a cycle (0.125 s, within 0.15 s) later; the fourth swing 3/2 cycles on
    k = run(2.0, 4.0, 2.0)
    assert k is not None and abs(k * h - (1 / 12 + 1.5) / 4.0) < 2e-3, k
    assert run(0.9, 4.0, 2.0) is None  # below the swing speed: noise, a tremor
    # 3 Hz (half-cycles of 0.167 s), or 1 Hz at five times the swing speed: a hand's pace
    assert run(2.0, 3.0, 5.0) is None
    assert run(5.0, 1.0, 5.0) is None
    # a ring dying out, each swing at 60 % of the one before (a folded Panda's elbow, hand
    # guided without the rate limit, swung from 90 % of its limit to 53 % to 44 %)
    assert run(8.0, 4.0, 2.0, decay=0.6) is None
    assert run(8.0, 4.0, 2.0, decay=0.9) is not None  # (not dying out fast: a limit cycle)
    # coarse encoders: swings count past 3 steps a period too (14-bit: 1.15 rad/s, 53 % of
    # joint 2's limit); at twice the swing speed (0.435 rad/s) that is none
    quantum = 2 * np.pi / 2**14
    sup.state.quantum[1] = quantum  # (run() leaves the learnt step as it is)
    assert run(2.0, 4.0, 1.0) is None
    assert 3 * quantum / h > 2.0 * swing[1]
    # the count reads its thresholds from the params: keeping 50 % of the swing before is
    # enough, the 60 % ring is a limit cycle; a step a period, the coarse encoders' swing too
    sup.state.quantum[1] = 0.0
    sup.params = sup.params._replace(swing=np.array([0.15, 4.0, 3.0, 0.5]))
    assert run(8.0, 4.0, 2.0, decay=0.6) is not None
    sup.state.quantum[1] = quantum
    sup.params = sup.params._replace(swing=np.array([0.15, 4.0, 1.0, 0.8]))
    assert run(2.0, 4.0, 1.0) is not None  # (1 step a period: 0.38 rad/s < 0.435 rad/s)


def test_out_of_control_counts_periods_past_the_speed_in_a_row(panda):
    sup = sa.supervision.MeasurementSupervisor(panda, 1e-3)
    np.testing.assert_allclose(sup.params.fast, 1.1 * panda.velocity_limits)
    fast = 1.2 * panda.velocity_limits * np.eye(7)[3]  # joint 4 at 120 %
    for _ in range(4):
        assert not sa.supervision.out_of_control(sup.params, sup.state, fast)
    assert not sa.supervision.out_of_control(sup.params, sup.state, np.zeros(7))  # a gap
    assert [sa.supervision.out_of_control(sup.params, sup.state, fast) for _ in range(5)] == [
        False, False, False, False, True,
    ]  # fmt: skip
