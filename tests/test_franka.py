"""The Franka interface through pylibfranka, against franky-sim's simulated FR3 on 127.0.0.1.

One server for the whole run (its ports are fixed), in a process of its own,
slowed so that a loaded machine's loop sees every state; the push is a force
it applies on the hand's TCP at given times after each torque motion starts.
"""

import multiprocessing as mp
import re
from pathlib import Path

import franky_sim
import mujoco
import numpy as np
import pinocchio as pin
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios
from sensorless_admittance.exceptions import ModelMismatchError
from sensorless_admittance.hardware import Franka, Reading, franka_sim

ASSETS = Path(franky_sim.__file__).parent / "assets"
# this machine has no real-time kernel: the warning is checked once, below
pytestmark = pytest.mark.filterwarnings("ignore::sensorless_admittance.hardware.RealtimeWarning")
REALTIME = 2.0  # wall-clock ms per simulated ms: a loaded 2-core machine keeps up
FINGERS = ["fr3_finger_joint1", "fr3_finger_joint2"]


class Server:
    """The simulated Franka's process and the push it applies."""

    def __init__(self):
        ctx = mp.get_context("spawn")
        self.push = ctx.Array("d", [0.0] * 5)
        self.ready, self.stop = ctx.Event(), ctx.Event()
        self.process = ctx.Process(
            target=franka_sim.serve,
            args=(self.push,),
            kwargs={
                "realtime": REALTIME,
                "lifetime": 1200.0,
                "ready": self.ready,
                "stop": self.stop,
            },  # fmt: skip
            daemon=True,
        )

    def start(self):
        # (ready is set once its ports are bound; a probe connection would take the
        # server's one client slot)
        self.process.start()
        assert self.ready.wait(120), "the simulated Franka did not start within 120 s"

    def set_push(self, t0=0.0, t1=0.0, force=(0.0, 0.0, 0.0)):
        self.push[:] = [t0, t1, *force]

    def close(self):
        self.stop.set()
        self.process.join(30)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(10)


@pytest.fixture(scope="session")
def server():
    srv = Server()
    srv.start()
    yield srv
    srv.close()


@pytest.fixture(scope="module")
def fr3():
    """The FR3 URDF with its hand (fingers locked), the simulator's rotor inertias given."""
    robot = sa.RobotModel.from_urdf(ASSETS / "fr3.urdf", "fr3_hand_tcp", locked_joints=FINGERS)
    return robot.with_armature(franka_sim.ARMATURE)


def _run(robot, duration, **kwargs):
    ctrl = scenarios.panda_controller(robot)
    with Franka(franka_sim.HOST, robot) as arm:
        return ctrl, arm, sa.run(ctrl, arm, duration, **kwargs)


def test_without_a_real_time_kernel_libfranka_is_told_so_and_warns(server, fr3):
    server.set_push()
    arm = Franka(franka_sim.HOST, fr3)
    assert arm.realtime == sa.hardware.franka.realtime_kernel()
    arm = Franka(franka_sim.HOST, fr3, realtime=False)
    with pytest.warns(sa.hardware.RealtimeWarning, match="real-time"), arm:
        reading = arm.start()
    assert reading.q.shape == (7,) and not arm.connected  # stopped on the way out


def test_connect_and_hold_still(server, fr3):
    server.set_push()
    ctrl, arm, log = _run(fr3, 1.0)
    periods = np.diff(log.t)
    assert log.t[-1] == pytest.approx(1.0, abs=2e-3)
    assert np.all(np.isclose(periods % 1e-3, 0.0, atol=1e-6) | np.isclose(periods % 1e-3, 1e-3))
    assert np.median(periods) == pytest.approx(1e-3)  # the robot's own clock, in ms
    drift = np.linalg.norm(log.position - log.position[0], axis=1).max()
    assert drift < 1e-3
    assert np.linalg.norm(log.wrench_est[:, :3], axis=1).max() < 1.0
    assert not np.any(log.flagged(sa.Status.FAULT))
    assert np.all(np.isfinite(log.v))  # the robot's measured velocities, logged


def test_a_10_N_push_on_the_hand_is_read_and_yielded_to(server, fr3):
    """2 s hold, 10 N along +y for 2 s, 2 s after: read >= 8.5 N, yield within 15 % of F/K."""
    server.set_push(2.0, 4.0, (0.0, 10.0, 0.0))
    ctrl, arm, log = _run(fr3, 6.0)
    assert not np.any(log.flagged(sa.Status.FAULT) | log.flagged(sa.Status.COLLISION))
    rest, pushed = log.mask(1.0, 2.0), log.mask(3.0, 4.0)
    force = log.wrench_est[pushed, 1].mean()
    assert force >= 8.5
    stiffness = ctrl.admittance.stiffness[1, 1]
    yielded = log.position[pushed, 1].mean() - log.position[rest, 1].mean()
    assert yielded == pytest.approx(10.0 / stiffness, rel=0.15)
    assert abs(log.wrench_est[log.mask(5.0, 6.0), 1].mean()) < 1.5  # let go


class _Failing:
    """A Franka whose readings turn bad: garbage positions, or an exception."""

    def __init__(self, arm, after, exception=False):
        self.arm, self.after, self.exception, self.reads = arm, after, exception, 0
        self.dt, self.drives, self.stopped = arm.dt, arm.drives, False

    def start(self):
        return self.arm.start()

    def read(self):
        r = self.arm.read()
        self.reads += 1
        if self.reads > self.after:
            if self.exception:
                raise RuntimeError("the application failed")
            noise = np.random.default_rng(self.reads).uniform(-0.5, 0.5, 7)
            return Reading(r.time, r.q + noise, r.v, r.tau, r.wrench, r.raw)
        return r

    def write(self, tau):
        self.arm.write(tau)

    def added(self, reading):
        return self.arm.added(reading)

    def stop(self):
        self.stopped = True
        self.arm.stop()

    def truth(self):
        return None


@pytest.mark.parametrize("exception", [False, True], ids=["fault", "exception"])
def test_a_fault_or_an_exception_in_the_loop_stops_the_robot(server, fr3, exception):
    server.set_push()
    ctrl = scenarios.panda_controller(fr3)
    failing = _Failing(Franka(franka_sim.HOST, fr3), after=500, exception=exception)
    if exception:
        with pytest.raises(RuntimeError, match="application failed"):
            sa.run(ctrl, failing, 2.0)
    else:
        log = sa.run(ctrl, failing, 2.0)
        assert ctrl.faulted and log.t[-1] < 1.0  # the controlled stop, then the robot's
    assert failing.stopped
    # the motion is over: the robot takes a new one at once, and holds still in it
    ctrl2, arm, log2 = _run(fr3, 0.2)
    assert not np.any(log2.flagged(sa.Status.FAULT))
    assert np.linalg.norm(log2.position[-1] - log2.position[0]) < 1e-3


def test_a_model_of_another_arm_is_refused(server, fr3):
    server.set_push()
    ur5 = sa.RobotModel.from_example_robot_data("ur5")
    with pytest.raises(ModelMismatchError, match="7 joints"):
        Franka(franka_sim.HOST, ur5)
    handless = sa.RobotModel.from_urdf(ASSETS / "fr3_clean.urdf", "link8")
    with pytest.raises(ModelMismatchError, match="gravity"):
        Franka(franka_sim.HOST, handless).start()
    ctrl, arm, log = _run(fr3, 0.1)  # and the robot still takes a motion
    assert len(log.t) > 50


def test_the_franka_command_runs_the_demo_on_the_simulated_robot(server, tmp_path, capsys):
    from sensorless_admittance.app import cli

    server.set_push(0.3, 3.0, (0.0, 5.0, 0.0))
    armature = ",".join(f"{a:g}" for a in franka_sim.ARMATURE)
    code = cli.main(["franka", "--host", franka_sim.HOST, "--urdf", str(ASSETS / "fr3.urdf"),
                     "--ee-frame", "fr3_hand_tcp", "--armature", armature, "--duration", "2",
                     "--out", str(tmp_path), "--no-plots"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0, out
    assert "force read [N]" in out and "wrote:" in out
    log = sa.simulation.SimulationLog.load(tmp_path / "log.npz")
    assert log.info["wrench"] == "robot's own estimate"
    # (dry friction holds part of the push at first: read over the last half second)
    assert log.wrench_est[log.mask(1.5, 2.0), 1].mean() == pytest.approx(5.0, abs=1.0)


@pytest.mark.parametrize(
    ("raised", "expected", "advice"),
    [
        ("ControlException", "RobotReflexError", "recover()"),
        ("NetworkException", "RobotCommunicationError", "FCI"),
        ("CommandException", "RobotError", "refused"),
    ],
)
def test_libfranka_errors_become_the_library_s_and_say_what_to_do(raised, expected, advice):
    import pylibfranka

    from sensorless_admittance.hardware.franka import _translated

    texts = {
        "ControlException": 'Motion aborted by reflex! ["cartesian_reflex"]',
        "NetworkException": "libfranka: Connection timeout",
        "CommandException": "libfranka: command rejected",
    }
    error = getattr(pylibfranka, raised)(texts[raised])
    with pytest.raises(getattr(sa.exceptions, expected), match=re.escape(advice)) as info:
        with _translated(pylibfranka, "reading the state"):
            raise error
    assert info.value.__cause__ is error and "reading the state" in str(info.value)


def test_an_excitation_runs_through_the_franka_and_identifies_its_friction(server, fr3):
    """6 s of excitation from where the arm is, through libfranka: tracked, on the robot's
    1 ms grid, and the friction no URDF has (MuJoCo's 0.25-1.14 N·m, 0.21 N·m·s) found."""
    server.set_push()
    arm = Franka(franka_sim.HOST, fr3)
    with arm:
        home = arm.start().q.copy()
    traj = sa.identification.excitation_trajectory(
        fr3, 6.0, seed=1, q0=home, frequency=0.25, harmonics=3, candidates=2,
        velocity_fraction=0.3,
    )  # fmt: skip
    arm = Franka(franka_sim.HOST, fr3)
    rec = sa.identification.run_excitation(arm, fr3, traj)
    assert not arm.connected  # stopped
    assert np.allclose(np.diff(rec.t), 1e-3) and rec.t[-1] == pytest.approx(6.0, abs=2e-3)
    qd, _, _ = traj.sample(rec.t)
    err = np.abs(rec.q - qd).max()
    result = sa.identification.identify(fr3, rec.t, rec.q, rec.tau, friction="viscous_coulomb")
    # measured: tracked within 20 mrad; held-out residual 8-17 % of the URDF's; Coulomb
    # 1.07 1.04 1.12 1.13 0.72 0.40 0.23 N·m (the simulator's 1.137 ... 0.248: within
    # 0.1 N·m); viscous 0.23-0.47 N·m·s (0.21)
    rep = result.report
    assert err < 0.05  # [rad]
    assert np.all(rep.rms_per_joint < 0.25 * rep.rms_before)
    np.testing.assert_allclose(result.friction.coulomb, franka_sim.FRICTION, atol=0.15)


def test_identified_through_the_franka_from_its_urdf_a_push_reads_its_size(server):
    """Issue 20's run: the URDF with its hand and nothing else (no rotor inertia, no
    friction), 20 s of excitation through libfranka, then rotor inertia, viscous-Coulomb
    friction and the bodies fitted within physical bodies; then hold 2 s, push 10 N along y
    for 2 s, let go. Measured: rotor inertia 0.79 0.87 0.99 1.04 1.06 0.97 1.02 times the
    simulator's (joint 1's is shared with its body: M is checked); Coulomb within 0.06 N·m;
    no FAULT, 9.76 N read over the push's second second, 0.51 N 0.5 s after release
    (4.45-4.55 s), 0.008 N at rest, the torque quiet
    (the true rotor inertia and a smooth friction of the right size: 9.78, 0.53, 0.02 N;
    the URDF alone: 9.10, 2.18, 0.03 N). Without the bodies the rotor inertia came out
    0.78-1.33 times the truth, taking the gravity the URDF's bodies get wrong at the
    excitation's 0.1 Hz for inertia, and the torque chattered at the rate limit in 90 %
    of the steps (a model with 1.3 times the rotor inertia: FAULT, a limit cycle)."""
    plain = sa.RobotModel.from_urdf(ASSETS / "fr3.urdf", "fr3_hand_tcp", locked_joints=FINGERS)
    server.set_push()
    arm = Franka(franka_sim.HOST, plain)
    with arm:
        home = arm.start().q.copy()
    traj = sa.identification.excitation_trajectory(plain, 20.0, seed=0, q0=home, candidates=8)
    rec = sa.identification.run_excitation(Franka(franka_sim.HOST, plain), plain, traj)
    result = sa.identification.identify(plain, rec.t, rec.q, rec.tau, friction="viscous_coulomb",
                                        armature=True, links=True)  # fmt: skip
    # joint 1's rotor and its body's inertia about the axis have one column: the sum is
    # what the data fix, checked as M against the simulator's own MuJoCo model (measured
    # along the excitation: within 1.2 % of its largest entry, the URDF's 11.8 %)
    np.testing.assert_allclose(result.armature[1:], franka_sim.ARMATURE[1:], rtol=0.1)
    xml = (ASSETS / "fr3.xml").read_text(encoding="utf-8")
    mj_model = mujoco.MjModel.from_xml_string(
        xml.replace('meshdir="assets"', f'meshdir="{ASSETS / "meshes"}"')
    )
    mj_data, identified = mujoco.MjData(mj_model), result.apply(plain)
    full = np.zeros((mj_model.nv, mj_model.nv))
    for q in rec.q[:: rec.t.size // 40]:
        mj_data.qpos[:] = 0.0
        mj_data.qpos[:7] = q
        mujoco.mj_forward(mj_model, mj_data)
        mujoco.mj_fullM(mj_model, mj_data, full)
        mass = pin.crba(identified.model, identified.model.createData(), q)
        truth = full[:7, :7]
        assert np.abs(np.triu(mass) - np.triu(truth)).max() < 0.03 * np.abs(truth).max()
    np.testing.assert_allclose(result.friction.coulomb, franka_sim.FRICTION, atol=0.03)
    server.set_push(2.0, 4.0, (0.0, 10.0, 0.0))
    for attempt in range(2):
        ctrl, arm, log = _run(result.apply(plain), 6.0)
        fault = np.flatnonzero(log.flagged(sa.Status.FAULT))
        if not fault.size:
            break
        flags = [f.name for f in sa.Status if int(log.status[fault[0]]) & int(f)]
        # a period this machine's scheduler stretched (PERIOD) is the loop's stall, not the
        # controller's: run again once; any other fault fails the test
        assert "PERIOD" in flags and not attempt, f"FAULT at {log.t[fault[0]]:.3f} s: {flags}"
    y = log.wrench_est[:, 1]
    assert abs(y[log.mask(3.0, 4.0)].mean() - 10.0) <= 0.5  # [N]
    assert np.abs(y[log.mask(4.45, 4.55)]).mean() <= 0.8  # 0.5 s after release
    assert np.abs(y[log.mask(1.0, 2.0)]).mean() <= 0.2  # at rest
    assert log.flagged(sa.Status.RATE_LIMITED).mean() < 0.05  # no chatter (measured 0 %)


def test_the_identify_command_excites_the_franka_and_the_demo_runs_on_what_it_found(
    server, tmp_path, capsys
):
    from sensorless_admittance.app import cli

    server.set_push()
    out = tmp_path / "id"
    code = cli.main(["identify", "--franka", franka_sim.HOST, "--urdf", str(ASSETS / "fr3.urdf"),
                     "--ee-frame", "fr3_hand_tcp", "--payload-frame", "none", "--fit-armature",
                     "--fit-links",
                     "--friction", "viscous_coulomb", "--duration", "12", "--out", str(out),
                     "--no-plots"])  # fmt: skip
    captured = capsys.readouterr()
    text = captured.out
    assert code == 0, captured.err
    assert "exciting the robot for 12 s from where it stands" in text and "rotor inertia" in text
    found = sa.identification.IdentificationResult.load(out / "parameters.json")
    assert found.armature.shape == (7,) and np.all(found.armature[2:] > 0.03)  # none in the URDF
    assert found.inertial.shape == (7, 10) and "bodies: fitted" in text
    server.set_push(0.3, 3.0, (0.0, 5.0, 0.0))
    code = cli.main(["franka", "--host", franka_sim.HOST, "--urdf", str(ASSETS / "fr3.urdf"),
                     "--ee-frame", "fr3_hand_tcp", "--identified", str(out / "parameters.json"),
                     "--duration", "2", "--out", str(tmp_path / "run"), "--no-plots"])  # fmt: skip
    assert code == 0, capsys.readouterr().out
    with pytest.raises(sa.exceptions.LogFileError):
        sa.identification.IdentificationResult.load(tmp_path / "missing.json")
