"""Identification from joint positions and applied torques: excitation, recording, fit."""

from __future__ import annotations

import json

import numpy as np
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios

TWENTY_BITS = 2 * np.pi / 2**20  # [rad]
COM = np.array([0.02, -0.01, 0.08])  # in the TCP frame [m]


@pytest.fixture(scope="module")
def excited():
    """A Panda with Gaz friction and an unknown 0.5 kg payload, excited for 16 s."""
    robot = scenarios.panda_robot()
    traj = sa.identification.excitation_trajectory(robot, 16.0, seed=3, candidates=8)
    plant = robot.with_friction(sa.friction.panda_friction()).with_payload(0.5, COM)
    encoder = sa.simulation.Encoder(resolution=TWENTY_BITS)
    record = sa.identification.record_excitation(plant, robot, traj, substeps=4, encoder=encoder)
    return robot, traj, record


def test_excitation_stays_in_the_limits_and_starts_and_ends_at_rest(panda):
    traj = sa.identification.excitation_trajectory(panda, 12.0, seed=1, candidates=4)
    again = sa.identification.excitation_trajectory(panda, 12.0, seed=1, candidates=4)
    np.testing.assert_array_equal(traj.a, again.a)  # the seed fixes it
    t = np.linspace(0.0, 12.0, 12001)
    q, v, a = traj.sample(t)
    assert np.all(q >= panda.lower_limits + 0.05) and np.all(q <= panda.upper_limits - 0.05)
    assert np.all(np.abs(v) <= 0.5 * panda.velocity_limits * (1 + 1e-9))
    for k in (0, -1):  # at rest at both ends, on q0
        np.testing.assert_allclose(q[k], traj.q0, atol=1e-12)
        np.testing.assert_allclose(v[k], 0.0, atol=1e-12)
        np.testing.assert_allclose(a[k], 0.0, atol=1e-9)
    # v and a are the derivatives of q (central differences, 1 ms; the jerk jumps where
    # the window's ramps end, at 1 s and 11 s, so a is checked away from there)
    smooth = np.ones(t.size, dtype=bool)
    smooth[[0, -1]] = False
    for edge in (traj.ramp, 12.0 - traj.ramp):
        smooth &= np.abs(t - edge) > 2.5e-3
    np.testing.assert_allclose(np.gradient(q, t, axis=0)[1:-1], v[1:-1], atol=2e-5)
    np.testing.assert_allclose(np.gradient(v, t, axis=0)[smooth], a[smooth], atol=2e-4)
    assert 1.0 <= traj.condition_number < 50.0
    with pytest.raises(sa.exceptions.ParameterError):
        sa.identification.excitation_trajectory(panda, 1.0)  # shorter than its ramps and one period


def test_identification_recovers_the_payload_and_the_friction(excited):
    robot, _, record = excited
    result = sa.identification.identify(robot, record.t, record.q, record.tau, friction="sigmoid",
                         payload_frame=robot.ee_frame)  # fmt: skip
    # measured: 0.5000 kg, 0.005 mm, torque residual 0.2-0.9 mN·m, friction within
    # 0.3 mN·m of the truth over ±1 rad/s (16 s of excitation, 20-bit encoders); with the
    # torque taken as sampled, half a period early (held=False): 0.50005 kg, 0.82 mm,
    # 1.5-13 mN·m, 29 mN·m
    assert result.payload.mass == pytest.approx(0.5, rel=0.003)  # [kg]
    assert np.linalg.norm(result.payload.com - COM) < 0.0005  # [m]
    v = np.linspace(-1.0, 1.0, 201)[:, None] * np.ones(7)
    truth = sa.friction.panda_friction().torque(v)
    assert np.abs(result.friction.torque(v) - truth).max() < 0.005  # [N·m] over ±1 rad/s
    rep = result.report
    assert np.all(rep.rms_per_joint < 0.005) and np.all(rep.rms_per_joint < 0.1 * rep.rms_before)
    # the held-out series the RMS is of (the CLI plots them)
    assert rep.times.size == rep.samples[1] == rep.measured.shape[0] == rep.predicted.shape[0]
    np.testing.assert_allclose(np.sqrt(np.mean((rep.measured - rep.predicted) ** 2, axis=0)),
                               rep.rms_per_joint, rtol=1e-9)  # fmt: skip
    assert rep.condition_number < 50.0
    assert rep.standard_errors["payload_m"] < 0.005  # [kg]
    model = result.apply(robot)
    q = scenarios.PANDA_Q0
    truth_model = robot.with_friction(sa.friction.panda_friction()).with_payload(0.5, COM)
    np.testing.assert_allclose(model.gravity(q), truth_model.gravity(q), atol=0.02)  # [N·m]


def test_the_standard_errors_are_the_scatter_over_noise_draws(excited):
    """The same excitation with 1 % torque noise drawn 8 times: each parameter's standard
    error is what its estimates scatter by. The filtered residual is correlated over about
    1/cutoff, so errors that took its samples as independent were too small (measured:
    the scatter was 0.97-18.1 times them, 8.78 pooled); over 8 draws a calibrated error gives a
    ratio whose 98 % band is 0.42-1.62 (sqrt of χ²₇ / 7), and pooled over the 31
    parameters a tight one. Measured: pooled 1.13, each 0.58-2.05."""
    robot, _, record = excited
    est, errors = [], []
    for seed in range(8):
        noise = np.random.default_rng(seed).standard_normal(record.tau.shape)
        tau = record.tau * (1.0 + 0.01 * noise)
        result = sa.identification.identify(
            robot, record.t, record.q, tau, payload_frame=robot.ee_frame, min_speed=0.0
        )
        est.append(list(result.parameters.values()))
        errors.append(list(result.report.standard_errors.values()))
    ratio = np.std(est, axis=0, ddof=1) / np.mean(errors, axis=0)
    assert 0.8 < np.sqrt(np.mean(ratio**2)) < 1.4
    assert np.all((0.4 < ratio) & (ratio < 2.5))


def test_a_log_too_short_for_its_errors_says_so(excited):
    """The long-run covariance is biased low when its window is a large share of the
    samples (review: 1.7 times too small at 16 %); below 10 windows identify warns."""
    import warnings

    robot, _, record = excited
    with pytest.warns(RuntimeWarning, match="standard errors are too small"):
        sa.identification.identify(robot, record.t[:3000], record.q[:3000], record.tau[:3000],
                                   friction="viscous_coulomb", min_speed=0.0)  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        sa.identification.identify(robot, record.t, record.q, record.tau,
                                   friction="viscous_coulomb", min_speed=0.0)  # fmt: skip


def test_each_samples_score_sums_its_rows_and_a_sample_without_rows_scores_zero():
    from sensorless_admittance.identification.fit import _sample_scores

    rng = np.random.default_rng(5)
    sample = np.array([1, 1, 2, 4, 4, 4])  # samples 0, 3 and 5 have no rows (too slow)
    rows, e = rng.standard_normal((6, 3)), rng.standard_normal(6)
    want = np.zeros((6, 3))
    for i, k in enumerate(sample):
        want[k] += rows[i] * e[i]
    np.testing.assert_allclose(_sample_scores(rows, e, sample, 6), want, rtol=1e-14)
    assert not _sample_scores(rows[:0], e[:0], sample[:0], 4).any()


def test_the_long_run_covariance_is_the_bartlett_weighted_sum_of_lagged_products():
    from sensorless_admittance.identification.fit import _long_run_covariance

    s = np.random.default_rng(2).standard_normal((50, 3))
    lag = 4
    direct = s.T @ s
    for lag_ in range(1, lag + 1):
        gamma = s[lag_:].T @ s[:-lag_]
        direct += (1.0 - lag_ / (lag + 1)) * (gamma + gamma.T)
    np.testing.assert_allclose(_long_run_covariance(s, lag), direct, rtol=1e-12, atol=1e-12)


def test_viscous_coulomb_fit_and_errors(excited):
    robot, _, record = excited
    result = sa.identification.identify(
        robot, record.t, record.q, record.tau, friction="viscous_coulomb",
        payload_frame=robot.ee_frame, min_speed=0.0,
    )  # fmt: skip
    assert isinstance(result.friction, sa.friction.ViscousCoulomb)
    assert result.payload.mass == pytest.approx(0.5, rel=0.03)
    # a sigmoid seen as Coulomb + viscous + offset, every sample fitted: close, not exact
    # (measured: residual 0.03-0.09 N·m, 2-22 % of the error before; 0.49 kg; the sigmoid
    # fit: 0.2-0.9 mN·m)
    rep = result.report
    assert np.all(rep.rms_per_joint < 0.1) and np.all(rep.rms_per_joint < 0.25 * rep.rms_before)
    # by default the samples below 0.2 rad/s are left out of the fit (dry friction may
    # stick there), not out of the validation: where this plant's sigmoid is steepest the
    # straight line is not fitted (measured: residual 0.03-0.13 N·m)
    moving = sa.identification.identify(
        robot,
        record.t,
        record.q,
        record.tau,
        friction="viscous_coulomb",
        payload_frame=robot.ee_frame,
    )
    assert moving.report.rms_per_joint.max() > rep.rms_per_joint.max()
    none = sa.identification.identify(
        robot, record.t, record.q, record.tau, friction="viscous_coulomb"
    )
    assert none.payload is None
    with pytest.raises(sa.exceptions.ParameterError):
        sa.identification.identify(robot, record.t, record.q, record.tau, friction="lugre")
    with pytest.raises(sa.exceptions.ParameterError):
        sa.identification.identify(robot, record.t[:-1], record.q, record.tau)
    with pytest.raises(sa.exceptions.FrameNotFoundError):
        sa.identification.identify(robot, record.t, record.q, record.tau, payload_frame="nowhere")


def test_records_round_trip_and_bad_files(excited, tmp_path):
    _, _, record = excited
    path = record.save(tmp_path / "excitation.npz")
    again = sa.identification.ExcitationRecord.load(path)
    np.testing.assert_array_equal(again.q, record.q)
    np.testing.assert_array_equal(again.tau, record.tau)
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(sa.exceptions.LogFileError):
        sa.identification.ExcitationRecord.load(tmp_path / "junk.npz")
    with pytest.raises(sa.exceptions.LogFileError):
        sa.identification.ExcitationRecord.load(tmp_path / "missing.npz")


def test_the_sigmoid_fit_without_a_payload_recovers_the_friction(excited):
    robot, _, record = excited
    plain = robot.with_payload(0.5, COM)  # the payload known: only friction is left
    result = sa.identification.identify(plain, record.t, record.q, record.tau)
    assert result.payload is None and isinstance(result.friction, sa.friction.SigmoidFriction)
    rep = result.report
    assert np.all(rep.rms_per_joint < 0.05) and np.all(rep.rms_per_joint < 0.25 * rep.rms_before)


def _log(n=2, k=3000, dt=1e-3):
    t = np.arange(k) * dt
    q = np.column_stack([0.3 * np.sin((2 + j) * t) + 0.1 * j for j in range(n)])
    return t, q, np.column_stack([np.sin((1 + j) * t) for j in range(n)])


@pytest.mark.parametrize(
    ("change", "names"),
    [
        ({"robot": "planar"}, "robot"),
        ({"t": "t2d"}, "t"),
        ({"t": "short"}, "t"),
        ({"t": "reversed"}, "t"),
        ({"t": "one"}, "t"),
        ({"q": "1d"}, "q"),
        ({"tau": "transposed"}, "tau"),
        ({"tau": "text"}, "tau"),
        ({"q": "nan"}, "q"),
        ({"friction": "lugre"}, "friction"),
        ({"friction": 3}, "friction"),
        ({"holdout": "a"}, "holdout"),
        ({"holdout": 0.95}, "holdout"),
        ({"trim": -1.0}, "trim"),
        ({"trim": 2.0}, "trim"),
        ({"cutoff": 600.0}, "cutoff"),
        ({"velocity_scale": 0.0}, "velocity_scale"),
        ({"payload_frame": 3}, "payload_frame"),
        ({"q": "constant"}, "q"),
        ({"held": "yes"}, "held"),
        ({"min_speed": -1.0}, "min_speed"),
        ({"min_speed": 50.0}, "min_speed"),
        ({"links": 1}, "links"),
        ({"armature": "no"}, "armature"),
    ],
)
def test_every_bad_identify_call_is_a_library_error_saying_what_to_pass(change, names):
    robot = scenarios.planar_robot()
    t, q, tau = _log()
    args = {"robot": robot, "t": t, "q": q, "tau": tau}
    made = {
        "t2d": t[:, None], "short": t[:-1], "reversed": t[::-1], "one": t[:1], "1d": q[:, 0],
        "transposed": tau.T, "text": "x", "nan": np.where(t[:, None] > 1.0, np.nan, q),
        "constant": np.ones_like(q),
    }  # fmt: skip
    args.update({k: made.get(v, v) if isinstance(v, str) else v for k, v in change.items()})
    with pytest.raises(sa.SensorlessAdmittanceError) as info:
        sa.identification.identify(args.pop("robot"), args.pop("t"), args.pop("q"),
                                   args.pop("tau"), **args)  # fmt: skip
    assert names in str(info.value) and "must be" in str(info.value)


# ------------------------------------------------ the excitation through a robot interface
def _short(robot, q0=None, seed=2):
    return sa.identification.excitation_trajectory(
        robot, 6.0, seed=seed, q0=q0, frequency=0.25, candidates=2, harmonics=3
    )


def test_the_excitation_runs_through_the_interface_from_where_the_arm_is(panda):
    """The arm starts 0.3 rad from the trajectory's start: a quintic there at rest, then
    the excitation, tracked within 50 mrad on a plant with friction and 0.5 kg it lacks
    (measured 41 mrad);
    the torques within the limits and the rate limit; drives that add gravity are sent
    the torque less it, and the joints receive the same."""
    traj = _short(panda)
    start = traj.q0 + 0.3 * np.array([1, -1, 1, 1, -1, 1, -1])
    plant = panda.with_friction(sa.friction.panda_friction()).with_payload(0.5, COM)
    records = []
    for drives in (sa.hardware.Drives.NOTHING, sa.hardware.Drives.GRAVITY):
        arm = sa.simulation.SimulatedRobot(sa.simulation.Plant(plant), 1e-3, start, substeps=4,
                                           drives=drives)  # fmt: skip
        records.append(sa.identification.run_excitation(arm, panda, traj))
        assert arm.stopped
    rec = records[0]
    np.testing.assert_allclose(records[1].tau, rec.tau, atol=1e-9)  # what the joints received
    np.testing.assert_allclose(rec.t, np.arange(6001) * 1e-3, atol=1e-9)
    qd, _, _ = traj.sample(rec.t)
    assert np.abs(rec.q - qd).max() < 0.05  # [rad]
    assert np.all(np.abs(rec.tau) <= panda.effort_limits)
    assert np.abs(np.diff(rec.tau, axis=0)).max() <= 1.0 + 1e-9  # 1000 N·m/s at 1 ms
    result = sa.identification.identify(panda, rec.t, rec.q, rec.tau, friction="viscous_coulomb",
                                        payload_frame=panda.ee_frame)  # fmt: skip
    assert result.payload.mass == pytest.approx(0.5, rel=0.1)


def test_missed_periods_are_filled_on_the_nominal_grid(panda):
    """2 ms every 50th period (a missed cycle): the record is on the 1 ms grid, the torque
    held over the gap as the drives held it, and identify takes it."""
    traj = _short(panda)
    plant = panda.with_friction(sa.friction.panda_friction())
    arm = sa.simulation.SimulatedRobot(sa.simulation.Plant(plant), 1e-3, traj.q0, substeps=4,
                                       period=lambda k: 2e-3 if k % 50 == 49 else 1e-3)  # fmt: skip
    rec = sa.identification.run_excitation(arm, panda, traj)
    assert np.allclose(np.diff(rec.t), 1e-3) and rec.t[-1] == pytest.approx(6.0, abs=1.5e-3)
    held = np.flatnonzero(np.all(np.diff(rec.tau, axis=0) == 0.0, axis=1))
    assert held.size >= 100  # one held torque per gap (119 gaps in 6 s)
    result = sa.identification.identify(panda, rec.t, rec.q, rec.tau)  # (measured: 0.3-7 %,
    assert np.all(result.report.rms_per_joint < 0.1 * result.report.rms_before)  # as unbroken)


class _Bad(sa.simulation.Encoder):
    def __init__(self, after):
        super().__init__()
        self.after, self.k = after, 0

    def measure(self, q):
        self.k += 1
        return np.full_like(q, np.nan) if self.k > self.after else np.array(q, float)


def test_an_excitation_that_goes_wrong_stops_the_robot_and_keeps_its_samples(panda):
    traj = _short(panda)
    # a 4 kg load the model lacks, tracked within 5 mrad: too far behind, braked, stopped
    plant = panda.with_payload(4.0, COM)
    arm = sa.simulation.SimulatedRobot(sa.simulation.Plant(plant), 1e-3, traj.q0, substeps=4)
    with pytest.raises(sa.exceptions.ExcitationAborted, match="off the trajectory") as info:
        sa.identification.run_excitation(arm, panda, traj, tracking_limit=0.005)
    assert arm.stopped and info.value.record is not None
    assert np.linalg.norm(arm.truth().v) < 0.05  # braked to rest first [rad/s]
    rec = info.value.record
    assert rec.t[-1] == pytest.approx(info.value.time, abs=2e-3)
    # a reading that is not finite: stopped at once
    arm = sa.simulation.SimulatedRobot(sa.simulation.Plant(panda), 1e-3, traj.q0, substeps=4,
                                       encoder=_Bad(after=300))  # fmt: skip
    with pytest.raises(sa.exceptions.ExcitationAborted, match="not finite") as info:
        sa.identification.run_excitation(arm, panda, traj)
    assert arm.stopped and info.value.record.t.size == 300  # the 300 finite readings
    # an arm beyond its limits is refused, stopped; a trajectory beyond them before starting
    out = traj.q0.copy()
    out[3] = panda.upper_limits[3] + 0.02
    arm = sa.simulation.SimulatedRobot(sa.simulation.Plant(panda), 1e-3, out)
    with pytest.raises(sa.exceptions.LimitError, match="0.0200 above"):
        sa.identification.run_excitation(arm, panda, traj)
    assert arm.stopped
    narrow = panda.with_limits(lower=traj.q0 - 0.01, upper=traj.q0 + 0.01)
    arm = sa.simulation.SimulatedRobot(sa.simulation.Plant(panda), 1e-3, traj.q0)
    with pytest.raises(sa.exceptions.ParameterError, match="beyond the limits"):
        sa.identification.run_excitation(arm, narrow, traj)
    assert not arm.stopped  # never started
    with pytest.raises(sa.exceptions.InvalidArgumentError):
        sa.identification.run_excitation(object(), panda, traj)


def test_the_excitation_runs_on_mujoco_and_identifies_what_it_has(panda):
    """MuJoCo's Panda with rotor inertia 0.05-0.2 kg·m², dry friction 0.5 N·m and viscous
    0.3 N·m·s the model lacks: tracked, and the fit finds all three."""
    from sensorless_admittance.simulation.mujoco_plant import MujocoPlant

    traj = _short(panda)
    rotor = np.array([0.2, 0.15, 0.1, 0.1, 0.05, 0.08, 0.06])
    plant = MujocoPlant(panda, timestep=1e-4, armature=rotor, damping=0.3, frictionloss=0.5)
    arm = sa.simulation.SimulatedRobot(plant, 1e-3, traj.q0, substeps=10)
    rec = sa.identification.run_excitation(arm, panda, traj)
    qd, _, _ = traj.sample(rec.t)
    assert np.abs(rec.q - qd).max() < 0.05
    fits = [sa.identification.identify(panda, rec.t, rec.q, rec.tau, friction="viscous_coulomb",
                                       armature=a) for a in (False, True)]  # fmt: skip
    without, result = fits
    # measured: rotor inertia 3-8 % high (MuJoCo's dry friction is a soft constraint, not a
    # sign function; without it, 30 s of excitation find it within 2 %); held-out residual
    # 7-19 % of before (19-74 % without the rotor inertia); the friction curve within
    # 0.01-0.044 N·m of 0.5 + 0.3 v over 0.1-1 rad/s
    np.testing.assert_allclose(result.armature, rotor, rtol=0.1)
    rep = result.report
    assert np.all(rep.rms_per_joint < 0.25 * rep.rms_before)
    assert np.all(rep.rms_per_joint < without.report.rms_per_joint)
    v = np.linspace(0.1, 1.0, 10)[:, None] * np.ones(7)
    off = np.abs(result.friction.torque(v) - (0.5 + 0.3 * v)).max(axis=0)
    assert np.all(off < 0.06)  # [N·m]
    model = result.apply(panda)
    np.testing.assert_allclose(model.armature, result.armature)
    with pytest.raises(sa.exceptions.ParameterError, match="armature"):
        sa.identification.identify(panda, rec.t, rec.q, rec.tau, armature="yes")


class _Clock:
    """A simulated arm behind a clock far from 0 (a robot's own), that may stall once."""

    def __init__(self, arm, offset=1000.0, stall_at=None):
        self.arm, self.offset, self.stall_at, self.reads = arm, offset, stall_at, 0
        self.dt, self.drives = arm.dt, arm.drives

    def _shift(self, r):
        late = 0.01 if self.stall_at is not None and self.reads >= self.stall_at else 0.0
        return r._replace(time=r.time + self.offset + late)

    def start(self):
        return self._shift(self.arm.start())

    def read(self):
        self.reads += 1
        return self._shift(self.arm.read())

    def write(self, tau):
        self.arm.write(tau)

    def added(self, reading):
        return self.arm.added(reading)

    def stop(self):
        self.arm.stop()

    def truth(self):
        return self.arm.truth()


def test_on_a_clock_far_from_zero_every_sample_is_kept_and_a_stall_stops_the_run(panda):
    """After an approach on a clock at 1000 s the excitation's first sample (s = 0) is kept,
    not lost to rounding and filled with the next; a 10 ms stall is an abort."""
    traj = _short(panda)
    start = traj.q0 + 0.3
    sim = sa.simulation.SimulatedRobot(sa.simulation.Plant(panda), 1e-3, start, substeps=4)
    rec = sa.identification.run_excitation(_Clock(sim), panda, traj)
    assert rec.t.size == 6001 and not np.all(rec.tau[0] == rec.tau[1])
    sim = sa.simulation.SimulatedRobot(sa.simulation.Plant(panda), 1e-3, traj.q0, substeps=4)
    with pytest.raises(sa.exceptions.ExcitationAborted, match="a period of 11.0 ms") as info:
        sa.identification.run_excitation(_Clock(sim, stall_at=2000), panda, traj)
    assert sim.stopped and info.value.record.t.size == 2000


def _perturbed(robot, rng):
    """``robot``'s bodies, each mass (and inertia) off by up to 20 %, its centre of mass by
    up to 2 cm: physical bodies all."""
    import pinocchio as pin

    bodies = []
    for p in robot.inertial_parameters:
        inertia = pin.Inertia.FromDynamicParameters(p)
        scale = rng.uniform(0.8, 1.2)
        lever = inertia.lever + rng.uniform(-0.02, 0.02, 3)
        bodies.append(pin.Inertia(inertia.mass * scale, lever, inertia.inertia * scale)
                      .toDynamicParameters())  # fmt: skip
    return robot.with_inertial_parameters(np.array(bodies))


def _physical(bodies):
    """The smallest eigenvalue of each body's pseudo-inertia (> 0: a physical body)."""
    import pinocchio as pin

    return np.array([np.linalg.eigvalsh(pin.PseudoInertia.FromDynamicParameters(p).toMatrix())
                     .min() for p in bodies])  # fmt: skip


def test_the_bodies_parameters_are_found_on_a_perturbed_panda(panda, tmp_path):
    """A plant whose links' masses are off by up to 20 % and their centres of mass by up
    to 2 cm: with links=True the identified model's gravity and inertia are the plant's
    (measured over 50 configurations: gravity within 0.0007 N·m, where the URDF's is off by
    2.46 N·m; M within 0.01 % of its largest entry), every body a physical one (a convex fit
    keeping each pseudo-inertia positive definite; the unconstrained fit this replaced
    left 4 bodies unphysical). The torque record_excitation logs is held over the period
    after its sample: taken as sampled there (held=False), half a period early, the same
    fit's gravity was 0.090 N·m off (the unconstrained fit's 0.0086 N·m)."""
    import pinocchio as pin

    rng = np.random.default_rng(0)
    plant = _perturbed(panda, rng)
    traj = sa.identification.excitation_trajectory(panda, 16.0, seed=3, candidates=8)
    encoder = sa.simulation.Encoder(resolution=TWENTY_BITS)
    rec = sa.identification.record_excitation(plant, panda, traj, substeps=4, encoder=encoder)
    fits = {held: sa.identification.identify(panda, rec.t, rec.q, rec.tau, held=held,
                                             friction="viscous_coulomb", links=True)
            for held in (True, False)}  # fmt: skip
    result = fits[True]
    model, early = result.apply(panda), fits[False].apply(panda)
    data_m, data_p = model.model.createData(), plant.model.createData()
    worst_early = 0.0
    for _ in range(50):
        q = rng.uniform(panda.lower_limits + 0.1, panda.upper_limits - 0.1)
        np.testing.assert_allclose(model.gravity(q), plant.gravity(q), atol=0.002)  # [N·m]
        worst_early = max(worst_early, np.abs(early.gravity(q) - plant.gravity(q)).max())
        m_fit = np.triu(pin.crba(model.model, data_m, q))
        m_true = np.triu(pin.crba(plant.model, data_p, q))
        assert np.abs(m_fit - m_true).max() < 0.001 * np.abs(m_true).max()
    assert worst_early > 0.02  # [N·m] the torque half a period early
    for fit in fits.values():
        assert fit.unphysical == [] and np.all(_physical(fit.inertial) > 0.0)
    assert np.all(result.report.rms_per_joint < 0.005)  # [N·m] (measured 0.1-1 mN·m)
    # what no torque determines is the prior's: joint 1 turns about z, so its body's Ixx
    # is known as well as the URDF's value is, whatever the noise (review: it was the prior
    # shrunk by the noise's ratio of two fits)
    from sensorless_admittance.identification.fit import _prior_std

    prior = _prior_std(panda.inertial_parameters)
    names = [n for n in result.parameters if n.startswith("body_")]
    error = result.report.standard_errors["body_panda_joint1_Ixx"]
    assert error == pytest.approx(prior.ravel()[names.index("body_panda_joint1_Ixx")], rel=0.01)
    path = tmp_path / "parameters.json"
    path.write_text(json.dumps(result.to_dict()), encoding="utf-8")
    again = sa.identification.IdentificationResult.load(path)  # what identify writes, read
    np.testing.assert_allclose(again.inertial, result.inertial)
    assert again.report.times is None  # (the held-out series are not written)
    np.testing.assert_allclose(again.apply(panda).gravity(q), model.gravity(q))
    with pytest.raises(sa.exceptions.ShapeError):
        panda.with_inertial_parameters(np.zeros((3, 10)))


def test_with_the_bodies_the_payload_and_the_first_rotor_are_applied_once(excited):
    """The payload's columns are its body's, and joint 1's rotor inertia is its body's
    inertia about the axis: with links=True the payload is fitted as its body's parameters,
    the rotor against the body's prior, and apply() gives the plant's dynamics (review: a
    payload fitted at -0.54 kg was dropped by apply() and the gravity came out 4.6 N·m off;
    a negative rotor inertia was clipped, M[0, 0] 7 % off). Measured here: gravity within
    0.0008 N·m, M within 0.013 %, the payload 0.496 kg (before the torque was aligned with
    the accelerations it caused, 0.057 N·m and 0.8 %)."""
    import pinocchio as pin

    robot, _, record = excited
    result = sa.identification.identify(robot, record.t, record.q, record.tau, links=True,
                                        armature=True, payload_frame=robot.ee_frame)  # fmt: skip
    assert result.armature[0] < 0.002  # the plant has none (the prior holds body 1's)
    assert result.payload.mass == pytest.approx(0.5, rel=0.01)
    assert result.unphysical == [] and np.all(_physical(result.inertial) > 0.0)
    model = result.apply(robot)
    plant = robot.with_payload(0.5, COM)
    rng = np.random.default_rng(1)
    for _ in range(30):
        q = rng.uniform(robot.lower_limits + 0.1, robot.upper_limits - 0.1)
        np.testing.assert_allclose(model.gravity(q), plant.gravity(q), atol=0.005)  # [N·m]
        m_fit = pin.crba(model.model, model.model.createData(), q)
        m_true = pin.crba(plant.model, plant.model.createData(), q)
        assert np.abs(np.triu(m_fit - m_true)).max() < 0.001 * np.abs(np.triu(m_true)).max()
    # a body without mass (a URDF link without <inertial>) is rebuilt without NaN
    bodies = robot.inertial_parameters.copy()
    bodies[0, :4] = 0.0
    assert np.all(np.isfinite(robot.with_inertial_parameters(bodies).gravity(q)))
    bodies[0, 1] = 0.1  # a first moment without a mass: no body has that
    with pytest.raises(sa.exceptions.ParameterError, match="first moment"):
        robot.with_inertial_parameters(bodies)


def test_a_rotor_inertia_never_comes_out_below_zero_its_body_takes_the_rest():
    """Review: on the 2-DOF arm with body 1 lighter than the URDF's (0.7 times), no rotor,
    joint 1's rotor came out at -0.0011 kg·m² (its column is body 1's inertia about the
    axis, which has a prior, and the rotor none); clipped at 0, M[0, 0] was 1.6 % off.
    The fit now holds every rotor inertia at or above zero, and the body takes the rest."""
    import pinocchio as pin

    robot = scenarios.planar_robot()
    bodies = robot.inertial_parameters.copy()
    bodies[0] *= 0.7
    plant = robot.with_inertial_parameters(bodies)
    traj = sa.identification.excitation_trajectory(robot, 6.0, seed=2, frequency=0.25,
                                                   candidates=2, harmonics=3)  # fmt: skip
    encoder = sa.simulation.Encoder(resolution=TWENTY_BITS)
    rec = sa.identification.record_excitation(plant, robot, traj, substeps=4, encoder=encoder)
    result = sa.identification.identify(robot, rec.t, rec.q, rec.tau, friction="viscous_coulomb",
                                        links=True, armature=True)  # fmt: skip
    assert result.armature[0] == pytest.approx(0.0, abs=1e-9)
    assert result.parameters["joint1_armature"] >= 0.0
    model = result.apply(robot)
    rng = np.random.default_rng(1)
    for _ in range(30):
        q = rng.uniform(robot.lower_limits + 0.1, robot.upper_limits - 0.1)
        m_true = pin.crba(plant.model, plant.model.createData(), q)[0, 0]
        m_fit = pin.crba(model.model, model.model.createData(), q)[0, 0]
        assert abs(m_fit - m_true) < 0.01 * m_true


def test_the_physical_fit_is_the_constrained_minimum_an_independent_method_finds():
    """The bodies' fit within physical bodies is a convex program solved by ADMM. Checked on
    two bodies whose unconstrained minimum is unphysical (a negative mass, an inertia
    breaking the triangle inequality) and two bounded entries, against a minimisation
    over log-Cholesky parameters (Rucker and Wensing 2022: every value a physical body)
    from 8 starts: every body physical, and no lower cost than the best physical point that
    method finds (+1e-5 of its value). Feasibility bounds it from below, so the two together
    say the minimum; BFGS reaches a minimum on the boundary only asymptotically (on one of 6
    seeds it stopped 3e-4 above ADMM's), so it gives an upper bound, not an equality.
    The bodies are drawn from numpy's generator: pin.Inertia.Random draws from the process's
    std::rand, whose state depends on what ran before (a full run drew other bodies)."""
    import pinocchio as pin
    from scipy.optimize import minimize

    from sensorless_admittance.identification.fit import _physical_fit

    rng = np.random.default_rng(0)

    def body():  # a physical body: m > 0, principal moments of a real shape, turned at random
        mass, lever = rng.uniform(0.5, 3.0), rng.uniform(-0.1, 0.1, 3)
        turn = pin.exp3(rng.normal(0.0, 1.0, 3))
        inertia = turn @ np.diag(rng.uniform(0.01, 0.05, 3)) @ turn.T
        return pin.Inertia(mass, lever, inertia).toDynamicParameters()

    bodies = np.array([body() for _ in range(2)])
    A = rng.standard_normal((40, 22))
    H = A.T @ A
    target = np.concatenate(([-1.5], rng.normal(0, 0.1, 9), [0.0] * 4, [5.0, 0.0, -3.0],
                             [0.0] * 3, [-0.2, 0.3]))  # fmt: skip
    g = H @ target  # the unconstrained minimum is `target`
    lower = np.full(22, -np.inf)
    lower[20] = 0.0  # its -0.2 is held at 0
    x = _physical_fit(H, g, bodies, lower, tol=1e-9)

    def cost(v):
        return 0.5 * v @ H @ v - g @ v

    assert np.all(_physical(bodies + x[:20].reshape(2, 10)) > 0.0) and x[20] >= 0.0
    assert np.all(_physical(bodies + target[:20].reshape(2, 10)) <= 0.0)  # both unphysical

    def from_log_cholesky(z):
        v = np.empty(22)
        for i in range(2):
            v[10 * i : 10 * i + 10] = (pin.LogCholeskyParameters(z[10 * i : 10 * i + 10])
                                       .toDynamicParameters() - bodies[i])  # fmt: skip
        v[20], v[21] = z[20] ** 2, z[21]  # x[20] >= 0 as a square
        return v

    best = np.inf
    for _ in range(8):
        z0 = np.concatenate((rng.normal(0, 0.5, 20), rng.normal(0, 0.5, 2)))
        with np.errstate(over="ignore", invalid="ignore"):  # (BFGS's trial steps overflow exp)
            sol = minimize(lambda z: cost(from_log_cholesky(z)), z0, method="BFGS",
                           options={"gtol": 1e-10, "maxiter": 20000})  # fmt: skip
        best = min(best, sol.fun)
    # measured: -458.03925 against -458.03975 (the floor keeps each body a hair inside;
    # unconstrained -624.61)
    assert cost(x) <= best + 1e-5 * abs(best)


def test_the_force_static_friction_hides_is_the_largest_one_its_torques_hold(panda):
    """At rest each joint holds any torque within ±its static friction: a force whose joint
    torques Jᵀ F all stay within it moves nothing. hidden_force is the largest such force
    per axis: no feasible force exceeds it, and it is at most the J⁺ᵀ estimate's worst
    error over the box of held torques, equal to it on a square arm (review: the box value
    alone overstated it on the Panda: 1.61 N against 1.526 N along y at 0.3 N·m)."""
    q = scenarios.PANDA_Q0
    static = np.array([0.5, 0.6, 0.9, 0.9, 0.5, 0.7, 0.5])
    bound = sa.identification.hidden_force(panda, q, static)
    st = panda.compute(q, np.zeros(7))
    rng = np.random.default_rng(0)
    forces = rng.standard_normal((5000, 6))
    forces /= np.max(np.abs(forces @ st.J) / static, axis=1, keepdims=True)  # held, just
    assert np.all(np.abs(forces) <= bound * (1 + 1e-9))
    box = np.abs(np.linalg.pinv(st.J).T) @ static  # (undamped: F = J⁺ᵀ Jᵀ F exactly)
    assert np.all(bound <= box * (1 + 1e-9)) and np.any(bound < 0.97 * box)
    np.testing.assert_allclose(sa.identification.hidden_force(panda, q, 0.3)[:3],
                               [1.891, 1.526, 1.794], atol=0.0005)  # fmt: skip
    planar = scenarios.planar_robot()
    q2 = np.array([0.95, -1.27])
    box = np.abs(np.linalg.inv(planar.compute(q2, np.zeros(2)).J).T) @ np.full(2, 0.3)
    np.testing.assert_allclose(sa.identification.hidden_force(planar, q2, 0.3), box, rtol=1e-9)
    with pytest.raises(sa.exceptions.ShapeError):
        sa.identification.hidden_force(panda, q, [0.3, 0.3])
    with pytest.raises(sa.exceptions.ParameterError, match="static"):
        sa.identification.hidden_force(panda, q, -0.1)
