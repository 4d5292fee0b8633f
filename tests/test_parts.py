"""Five parts of the step on their own (their kernels run as Python on records of arrays),
against numbers worked out by hand from their docstrings; each also on read-only params."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import sensorless_admittance as sa
from sensorless_admittance import admittance, dynamics, limits, reference, stability, supervision
from sensorless_admittance.app import scenarios
from sensorless_admittance.backstepping import BacksteppingLoop
from sensorless_admittance.status import RATE_LIMITED, TORQUE_SATURATED
from sensorless_admittance.task import TaskSpace

EXACT = 0.0  # the kernel copies or clips to the very number
ROUND = 1e-12  # a few roundings of numbers of order one
H = 1e-3  # the period [s]
NO_RATE = np.full(2, np.inf)  # no torque-rate limit on the planar arm
XYZ = ("x", "y", "z")


def close(actual, expected, tol):
    np.testing.assert_allclose(actual, expected, rtol=0.0, atol=tol)


def frozen(record):
    arrays = [np.array(a, copy=True) for a in record]
    for a in arrays:
        a.setflags(write=False)
    return type(record)(*arrays)


@pytest.fixture(scope="module")
def planar():
    return sa.RobotModel.from_urdf(sa.planar_2dof_urdf(), "ee", axes=("x", "z"))


# ------------------------------------------------------------------ reference shaper
def pose(m, pos=(0.0, 0.0, 0.0), rot=None):
    rot = np.eye(3) if rot is None else np.array(rot)
    return reference.Pose(np.array(pos, float), rot, np.zeros(m), np.zeros(m))


def ref_state(m, target, ref):
    # ids [target 1, reference 0, caught 0, last given 1]: a new target, not landed
    ids, flags, z = np.array([1, 0, 0, 1], np.int64), np.zeros(3, np.int64), np.zeros((4, m))
    return reference.ReferenceState(target, ref, pose(m), pose(m), ids, flags, np.zeros(1), *z)


def shaper(axes=XYZ, **lim):
    task = TaskSpace(axes)
    rp = reference.reference_params(task, reference.ReferenceLimits(**lim), H, 0.5, 1e-4)
    return rp, *task.records()


def test_shape_accelerates_cruises_at_v_max_and_lands_on_the_target():
    # without a jerk limit: the acceleration steps to a_max at once
    rp, task, tw = shaper(velocity=0.25, acceleration=2.5, jerk=math.inf)
    rs = ref_state(3, pose(3, (1.0, 0.0, 0.0)), pose(3))
    xs, vs = [0.0], [0.0]
    while reference.shape(rp, rs, task, tw, 1.0):
        xs.append(rs.ref.pos[0])
        vs.append(rs.ref.vel[0])
        if len(xs) == 2:  # the first period from rest: a_max h = 2.5e-3 m/s, x moves by v h
            close(rs.ref.vel, [2.5e-3, 0.0, 0.0], ROUND)
            close(rs.ref.pos, [2.5e-6, 0.0, 0.0], 1e-15)
            close(rs.ref.acc, [2.5, 0.0, 0.0], ROUND)
            assert rs.ids[1] != rs.ids[0]
        assert len(xs) < 6000
    # 0.1 s up to v_max (0.0125 m), 0.975 m at 0.25 m/s (3.9 s), 0.1 s down: 4100 periods
    assert abs(len(xs) - 1 - 4100) <= 1
    close(max(vs), 0.25, EXACT)  # saturates at exactly v_max, and cruises there
    close(vs[101:3900], 0.25, EXACT)
    close(np.max(np.abs(np.diff(vs))) / H, 2.5, ROUND)  # never beyond a_max
    assert np.all(np.diff(xs) >= -ROUND) and max(xs) <= 1.0 + ROUND  # monotone, no overshoot
    assert rs.ids[1] == rs.ids[0]  # landed: the reference is the target
    close(rs.ref.pos, [1.0, 0.0, 0.0], EXACT)
    close(rs.ref.vel, 0.0, EXACT)
    assert not reference.shape(rp, rs, task, tw, 1.0)
    close(rs.ref.rot, np.eye(3), EXACT)


def shaped_step(distance, **lim):
    """Positions, speeds and accelerations of a step of ``distance`` along x, shaped to landing."""
    rp, task, tw = shaper(**lim)
    rs = ref_state(3, pose(3, (distance, 0.0, 0.0)), pose(3))
    xs, vs, acc = [0.0], [0.0], [0.0]
    while reference.shape(rp, rs, task, tw, 1.0):
        xs.append(rs.ref.pos[0])
        vs.append(rs.ref.vel[0])
        acc.append(rs.ref.acc[0])
        assert len(xs) < 6000
    assert rs.ids[1] == rs.ids[0]  # landed: the reference is the target
    close(rs.ref.pos, [distance, 0.0, 0.0], EXACT)
    close([rs.ref.vel, rs.ref.acc], 0.0, EXACT)
    acc.append(0.0)  # after landing, the target's own acceleration
    return np.array(xs), np.array(vs), np.array(acc)


@pytest.mark.parametrize("distance", [1.0, 0.01, 1e-3, 1e-5])
def test_shape_with_a_jerk_limit_ramps_the_acceleration_and_lands_without_overshoot(distance):
    # the defaults: 0.25 m/s, 2.5 m/s², 100 m/s³ (the acceleration steps by j h = 0.1 m/s²)
    xs, vs, acc = shaped_step(distance)
    close(acc[1], 0.1, ROUND)  # the first period from rest: j h, not a_max
    assert np.abs(np.diff(acc)).max() <= 0.1 * (1 + 1e-9)  # never beyond j, landing included
    assert np.abs(acc).max() <= 2.5 * (1 + 1e-12) and vs.max() <= 0.25 * (1 + 1e-12)
    assert np.all(np.diff(xs) >= 0.0) and xs.max() <= distance  # monotone, no overshoot
    if distance == 1.0:
        # time-optimal: d/v + v/a + a/j = 4 + 0.1 + 0.025 s; the discrete stop, a little more
        assert 4125 <= len(xs) - 1 <= 4140
        close(vs[200:3990], 0.25, EXACT)  # cruises at exactly v_max, brakes from 4 s
        close(acc[26:100], 2.5, ROUND)  # at a_max from a / j = 25 ms, to the ease onto v_max


@pytest.mark.parametrize(
    ("w", "a"), [(0.25, 0.0), (0.01, 0.0), (0.1, 2.0), (0.2, -2.5), (0.01, -1.0)]
)
def test_stop_distance_is_the_distance_of_the_fastest_jerk_limited_stop(w, a):
    # against the stop integrated in 1 µs steps: bang-bang jerk, held at -a_max, eased off to
    # reach rest with no acceleration (the jerk switches where the speed left equals a² / 2j)
    jerk, a_max, dt = 100.0, 2.5, 1e-6
    x, v, acc = 0.0, w, a
    while v > 0.0:
        if v > acc * acc / (2 * jerk) or acc > 0.0:  # still braking harder
            acc = max(acc - jerk * dt, -a_max)
        else:
            acc = min(acc + jerk * dt, 0.0)
        v += acc * dt
        x += v * dt
    close(reference.stop_distance(w, a, jerk, a_max), x, 2e-6 * max(w, 0.01))  # [m]


def test_shape_with_speed_scale_zero_brakes_by_a_max_h_to_rest():
    rp, task, tw = shaper(velocity=0.25, acceleration=2.5)
    rs = ref_state(3, pose(3, (1.0, 0.0, 0.0)), pose(3))
    rs.ref.vel[0] = 0.1
    for k in range(1, 40):  # 0.1 m/s down by 2.5e-3 m/s a period: at rest after 40
        assert reference.shape(rp, rs, task, tw, 0.0)  # held
        close(rs.ref.vel[0], 0.1 - k * 2.5e-3, ROUND)
    assert reference.shape(rp, rs, task, tw, 0.0) and reference.shape(rp, rs, task, tw, 0.0)
    close(rs.ref.vel, 0.0, EXACT)  # at rest, not past it, and stays
    x = rs.ref.pos.copy()
    assert reference.shape(rp, rs, task, tw, 0.0)
    close(rs.ref.pos, x, EXACT)


def test_lead_excess_lead_ratio_and_hold_back():
    rp, _, _ = shaper(lead=0.01)
    excess = np.full(3, 7.0)
    assert not reference.lead_excess(rp, np.array([0.009, -0.01, 0.0]), 1.0, excess)
    close(excess, 7.0, EXACT)  # within the lead: untouched
    z1 = np.array([0.015, -0.002, 0.0])
    assert reference.lead_excess(rp, z1, 1.0, excess)
    close(excess, [0.005, 0.0, 0.0], ROUND)  # 0.015 - 0.01; the others within
    close(reference.lead_ratio(rp, z1, 1.0), 1.5, ROUND)  # 0.015 / 0.01
    close(reference.lead_ratio(rp, z1, 0.5), 3.0, ROUND)  # lead 0.5 · 0.01
    assert reference.lead_excess(rp, np.array([0.0, -0.007, 0.0]), 0.5, excess)
    close(excess, [0.0, -0.002, 0.0], ROUND)  # -0.007 + 0.005
    # hold_back: the reference moves by the excess and brakes (a_max h) on those axes only
    rp, task, tw = shaper(velocity=0.25, acceleration=2.5)
    rs = ref_state(3, pose(3, (1.0, 0.0, 0.0)), pose(3, (0.2, 0.1, 0.0)))
    rs.ref.vel[:] = [0.1, 0.001, 0.0]
    rs.excess[:] = [0.005, 0.0, 0.0]
    reference.hold_back(rp, rs, task, tw)
    close(rs.ref.pos, [0.205, 0.1, 0.0], ROUND)
    close(rs.ref.vel, [0.1 - 2.5e-3, 0.001, 0.0], ROUND)  # x brakes by a_max h, y goes on
    close(rs.ref.acc, [-2.5, 0.0, 0.0], 1e-9)


def test_shape_turns_about_z_within_the_angular_limits_and_lands():
    rp, task, tw = shaper(("x", "y", "z", "rz"), angular_jerk=math.inf)  # 1 rad/s, 10 rad/s²
    c, s = math.cos(0.5), math.sin(0.5)
    rs = ref_state(4, pose(4, rot=[[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), pose(4))
    angles, rates = [0.0], [0.0]
    while reference.shape(rp, rs, task, tw, 1.0):
        R = rs.ref.rot
        close([R[2], R[:, 2]], [[0.0, 0.0, 1.0]] * 2, 1e-15)  # about z it stays
        angles.append(math.atan2(R[1, 0], R[0, 0]))
        rates.append(rs.ref.vel[3])
        if len(angles) == 2:  # α_max h = 0.01 rad/s, turned by 1e-5 rad
            close(rs.ref.vel, [0.0, 0.0, 0.0, 0.01], ROUND)
            close(angles[1], 1e-5, 1e-15)
        assert len(angles) < 2000
    # 0.1 s up to 1 rad/s (0.05 rad), 0.4 rad at 1 rad/s, 0.1 s down: 600 periods
    assert abs(len(angles) - 1 - 600) <= 1
    close(max(rates), 1.0, EXACT)
    close(np.max(np.abs(np.diff(rates))) / H, 10.0, 1e-9)
    assert np.all(np.diff(angles) >= -ROUND) and max(angles) <= 0.5 + ROUND
    assert rs.ids[1] == rs.ids[0]
    close(rs.ref.rot, rs.target.rot, EXACT)


def test_reference_kernels_read_params_only():
    rp, task, tw = shaper(("x", "y", "z", "rz"))
    rp, task = frozen(rp), frozen(task)
    rs = ref_state(4, pose(4, (0.1, 0.0, 0.0)), pose(4))
    for scale in (1.0, 0.5, 0.0):
        assert reference.shape(rp, rs, task, tw, scale)
    z1 = np.array([0.02, 0.0, 0.0, 0.0])
    assert reference.lead_excess(rp, z1, 1.0, rs.excess)
    close(reference.lead_ratio(rp, z1, 1.0), 2.0, ROUND)
    reference.hold_back(rp, rs, task, tw)


# ------------------------------------------------------------------ joint-limit guard


def guard_case(robot, q, v, qdd, asked):
    """Dynamics at (q, v), the inner loop's q̈, a task asking J · asked, the guard's scratch."""
    dp, _, _, ds, _ = dynamics.records(robot)
    st = dynamics.RobotDynamics(robot).compute(np.array(q, float), np.array(v, float))
    names = ("q", "v", "M", "nle", "J", "J_pinv", "jdot_v", "pos", "rot")
    for name, value in zip(names, st[:-1], strict=True):
        getattr(ds, name)[...] = value
    ds.F_pinv[...] = st.J_pinv
    ds.sigma[0] = st.sigma_min
    ist = BacksteppingLoop(robot, 100.0, 100.0).state
    ist.qdd[:], ist.qdd0[:], ist.tau[:] = qdd, 0.0, 0.0
    ist.rhs[:] = st.J @ np.array(asked, float)
    n, m = robot.nv, robot.task.dim
    _, gw, _, _ = limits.guard_views(np.zeros(100000), np.zeros(100, np.int64), 0, 0, n, m)
    return dp, ds, ist, gw, st


def test_guard_far_from_the_limits_and_slow_changes_nothing(planar):
    close([planar.lower_limits, planar.upper_limits], [[-3.14159] * 2, [3.14159] * 2], EXACT)
    gp = limits.JointLimitGuard(planar, 0.05, 2.0, 100.0, H).params
    dp, ds, ist, gw, _ = guard_case(planar, [0.3, 1.0], [0.1, -0.2], [1.0, -1.0], [1.0, -1.0])
    # nearest bound 3.09159 - 1 = 2.09159 away: 100 (√(4 · 2.09159) - 0.2) = 269 > |q̈ + d| = 1.5
    assert not limits.guard(gp, gw, dp, ds, ist, np.array([0.5, 0.5]), NO_RATE, H)
    close(ist.qdd, [1.0, -1.0], EXACT)
    close(ist.tau, 0.0, EXACT)


def test_guard_bounds_a_joint_moving_to_its_limit_and_pushes_one_past_it_back(planar):
    gp = limits.JointLimitGuard(planar, 0.05, 2.0, 100.0, H).params
    close([gp.upper, gp.vlim], [[3.09159] * 2, [9.0] * 2], 1e-15)  # 3.14159 - 0.05; 0.9 · 10
    d, v, dist = 0.02, 0.1, np.array([1.0, -0.5])
    q = [3.09159 - d, 1.0]
    dp, ds, ist, gw, st = guard_case(planar, q, [v, 0.0], [50.0, 0.0], [51.0, -0.5])
    assert limits.guard(gp, gw, dp, ds, ist, dist, NO_RATE, H)
    a_hi = 100.0 * (min(math.sqrt(2 * 2.0 * d), 9.0) - v)  # g (√(2 a_b d) - v)
    close(a_hi, 18.284271247, 1e-9)  # 100 (√0.08 - 0.1)
    close(ist.qdd[0] + dist[0], a_hi, ROUND)  # what the arm will do: on the bound
    close(ist.tau, st.nle + st.M @ ist.qdd, ROUND)  # τ = n + M q̈
    # joint 1 (1 rad, at rest) within its own bounds ±100 √(4 · 2.09159) = ±289.2
    assert abs(ist.qdd[1] + dist[1]) <= 100.0 * math.sqrt(4.0 * (3.09159 - 1.0))
    q = [3.09159 + 0.01, 1.0]  # d = -0.01: v̄ = -√(2 a_b |d|) = -0.2, a_hi = 100 (-0.2 - 0)
    dp, ds, ist, gw, _ = guard_case(planar, q, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    assert limits.guard(gp, gw, dp, ds, ist, np.zeros(2), NO_RATE, H)
    close([gw.a_hi[0], ist.qdd[0]], [-20.0, -20.0], ROUND)  # back towards the range


def test_guard_bounds_an_acceleration_the_rate_limit_could_not_take_to_zero_by_the_bound(planar):
    # joint 0 at 8.9 rad/s, 0.1 rad/s under its held 9 rad/s, speeding up at 5 rad/s²: the
    # velocity-curve bound g (v̄ - v) = 10 allows it, but a torque that may change by
    # Δτ = 0.01 N·m a period takes that acceleration to zero only at ρ = ½ Δτ / (h M_00),
    # the joint's speed rising by a² / (2 ρ) meanwhile: it is held to √(2 ρ (v̄ - v)).
    # (Braking at 100 rad/s², 2.79 rad from its limit: the position curve, 23.6 rad/s, is not
    # the bound.)
    gp = limits.JointLimitGuard(planar, 0.05, 100.0, 100.0, H).params
    v, qdd = [8.9, 0.0], [5.0, 0.0]
    dp, ds, ist, gw, st = guard_case(planar, [0.3, 1.0], v, qdd, qdd)
    assert not limits.guard(gp, gw, dp, ds, ist, np.zeros(2), NO_RATE, H)  # 5 < 10: free
    change = np.array([0.01, 0.01])
    dp, ds, ist, gw, st = guard_case(planar, [0.3, 1.0], v, qdd, qdd)
    assert limits.guard(gp, gw, dp, ds, ist, np.zeros(2), change, H)
    rho = limits.JERK_SHARE * 0.01 / (H * st.M[0, 0])
    bound = math.sqrt(2.0 * rho * 0.1)
    assert bound < 5.0, bound  # (M_00 = 0.199 kg m²: 2.24 rad/s²)
    close([gw.a_hi[0], ist.qdd[0]], [bound, bound], ROUND)
    assert gw.a_lo[1] <= ist.qdd[1] <= gw.a_hi[1]  # joint 1 does what it can of the rest


def test_guard_bounds_the_acceleration_towards_the_lower_side_the_same_way(planar):
    # the mirror case: joint 0 at -8.9 rad/s, speeding up at -5 rad/s² towards -9 rad/s, held
    # to -√(2 ρ (v̄ + v)) (the velocity curve allows -10)
    gp = limits.JointLimitGuard(planar, 0.05, 100.0, 100.0, H).params
    v, qdd = [-8.9, 0.0], [-5.0, 0.0]
    dp, ds, ist, gw, st = guard_case(planar, [0.3, 1.0], v, qdd, qdd)
    assert not limits.guard(gp, gw, dp, ds, ist, np.zeros(2), NO_RATE, H)
    change = np.array([0.01, 0.01])
    dp, ds, ist, gw, st = guard_case(planar, [0.3, 1.0], v, qdd, qdd)
    assert limits.guard(gp, gw, dp, ds, ist, np.zeros(2), change, H)
    rho = limits.JERK_SHARE * 0.01 / (H * st.M[0, 0])
    bound = -math.sqrt(2.0 * rho * 0.1)
    close([gw.a_lo[0], ist.qdd[0]], [bound, bound], ROUND)
    assert gw.a_lo[1] <= ist.qdd[1] <= gw.a_hi[1]


def test_guard_saturates_the_joint_its_rest_puts_out_of_bounds_not_the_one_that_limits_the_scale():
    # The Panda at home: a posture term along the null space n puts joint k (where n is largest)
    # 5 rad/s² above its upper bound, and the task's share brings it back only at a scale of
    # about 70 (measured: b_k = -0.07 rad/s² per unit of scale). Holding another joint
    # (the one limiting the scale, the rule when the rest is within bounds) turned a 2 rad/s²
    # task into 345 rad/s² on joint 1 of a folded Panda. Joint k is held on its bound; the six
    # others do the whole task, with no joint asked for more than a few rad/s².
    robot = sa.RobotModel.from_example_robot_data("panda", "panda_hand_tcp")
    q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    dp, ds, ist, gw, st = guard_case(robot, q0, np.zeros(7), np.zeros(7), np.zeros(7))
    n_vec = np.linalg.svd(st.J)[2][-1]  # the null space of the 6 x 7 Jacobian
    k = int(np.argmax(np.abs(n_vec)))
    n_vec *= np.sign(n_vec[k])
    ist.qdd0[:] = 20.0 * n_vec  # its rest a0 = 20 n
    ist.rhs[:] = [0.5, -0.3, 0.2, 0.4, -0.2, 0.3]  # a small task [m/s², rad/s²]
    gw.a_lo[:], gw.a_hi[:] = -100.0, 100.0
    gw.a_lo[k], gw.a_hi[k] = -100.0, 20.0 * n_vec[k] - 5.0
    limits.saturate(dp, ds, gw, ist)
    close(gw.best[k], gw.a_hi[k], ROUND)
    assert np.all(gw.best >= gw.a_lo) and np.all(gw.best <= gw.a_hi)
    close(st.J @ gw.best, ist.rhs, 1e-4)  # the whole task by the six free joints (λ0 = 1e-3 damps)
    free = np.arange(7) != k
    assert np.abs(gw.best[free]).max() < 30.0, gw.best


def _dynamics_with_weights(robot, q, weight):
    """The step's dynamics records at (q, 0) with the force estimate weighted by ``weight``."""
    dp, fp, task, ds, dw = dynamics.records(robot)
    dp.wrench_weight[:] = weight
    data, q = robot.model.createData(), np.array(q, float)
    zero = np.zeros(robot.nv)
    pin.rnea(robot.model, data, q, zero, zero)
    pin.crba(robot.model, data, q, pin.Convention.WORLD)
    ds.q[:], ds.v[:] = q, zero
    joint = robot.model.frames[robot.ee_frame_id].parentJoint
    dynamics.dynamics_update(dp, fp, task, ds, dw, dynamics.pinocchio_views(data, joint))
    return ds


def test_near_a_singularity_the_force_estimate_is_damped_on_the_axes_the_admittance_moves_most():
    # The Panda hand guided out to its stretched pose (σ_min = 0.022 < 0.05) by 15 N along x,
    # the admittance at C = 50 N·s/m and 1 N·m·s/rad. Along the direction the hand cannot move
    # (x, z and the pitch together) the joints cannot tell the force; the evenly damped
    # estimate takes that away, keeping 6.3 N of the push and making up a 2.3 N·m pitch the
    # admittance turns at 2.3 rad/s (the wrist flapped, a joint passed 110 % of its velocity
    # limit). Damped 50 times more on the rotations (their mobility), the estimate keeps the
    # push where the hand can follow it and the pitch it makes up turns at a third of that.
    robot = scenarios.panda_robot()
    q = [0.001, 0.712, -0.001, -0.622, 0.0, 1.377, 0.785]
    C = np.array([50.0, 50, 50, 1, 1, 1])
    weight = admittance.AdmittanceFilter(np.full(6, 2.0), C, np.zeros(6), 6).mobility_weight
    close(weight, [1, 1, 1, 50, 50, 50], ROUND)
    even, weighted = (_dynamics_with_weights(robot, q, w) for w in (np.ones(6), weight))
    assert 0.02 < even.sigma[0] < 0.025, even.sigma[0]
    close(even.F_pinv, even.J_pinv, EXACT)  # even weights: the inner loop's pseudo-inverse
    close(weighted.J_pinv, even.J_pinv, EXACT)  # (which the weights leave alone)
    tau = even.J.T @ np.array([15.0, 0, 0, 0, 0, 0])
    F_even, F_weighted = even.F_pinv.T @ tau, weighted.F_pinv.T @ tau
    assert F_even[0] < 7.0 and abs(F_even[4]) > 2.0, F_even  # the failure: 6.3 N, -2.3 N·m
    assert F_weighted[0] > 11.0 and abs(F_weighted[4]) < 0.8, F_weighted
    # above the threshold nothing changes: at home σ_min = 0.22
    home = _dynamics_with_weights(robot, scenarios.PANDA_Q0, weight)
    assert home.sigma[0] > 0.05
    close(home.F_pinv, home.J_pinv, EXACT)


def test_set_payload_keeps_the_force_estimate_weighted_near_a_singularity():
    # the observer re-evaluates the new model with a model's own (even) weights: the
    # controller's estimate right after set_payload was the evenly damped one for a period
    robot = scenarios.panda_robot()
    q = [0.001, 0.712, -0.001, -0.622, 0.0, 1.377, 0.785]
    C = np.array([50.0, 50, 50, 1, 1, 1])
    ctrl = sa.AdmittanceController(
        robot, sa.NonlinearObserver(robot, 250.0), dt=H, mass=np.full(6, 2.0), damping=C,
        stiffness=np.zeros(6), k1=100.0, k2=100.0,
    )  # fmt: skip
    push = sa.simulation.StepForce([15.0, 0, 0, 0, 0, 0], 0.0)  # out, along the arm
    with pytest.warns(sa.exceptions.SingularityWarning):
        sa.simulation.Simulator(ctrl, push).run(0.03, q)
    assert np.abs(ctrl.estimate.torque).max() > 1.0
    model = ctrl.set_payload(0.5)
    est = ctrl.estimate
    weight = admittance.AdmittanceFilter(np.full(6, 2.0), C, np.zeros(6), 6).mobility_weight
    ds = _dynamics_with_weights(model, est.state.q, weight)
    close(est.wrench, ds.F_pinv.T @ est.torque, 1e-9)
    assert np.abs(ds.F_pinv - ds.J_pinv).max() > 1e-3  # (the two differ there)


def test_a_damping_with_an_axis_of_none_and_no_stiffness_is_refused_though_rounding_hides_it():
    # C = B Bᵀ with B's third row 0: no damping along z, whose smallest eigenvalue rounds to
    # +1.8e-16 on one machine (it was accepted, and the mobility weight came out infinite)
    # and to -2.6e-16 on another; with 1e-13 of its largest added along z it is positive on
    # every machine (eigvalsh's rounding is about 1e-14 here), and still none to speak of
    B = np.random.default_rng(0).normal(size=(6, 6))
    B[2] = 0.0
    C = B @ B.T
    C[2, 2] += 1e-13 * np.linalg.eigvalsh(C).max()
    assert np.linalg.eigvalsh(C).min() > 0.0  # (what an absolute check sees)
    with pytest.raises(sa.exceptions.ParameterError, match="damping"):
        admittance.AdmittanceFilter(np.full(6, 2.0), C, np.zeros(6), 6)
    C[2, 2] = 0.0  # rounded either way
    with pytest.raises(sa.exceptions.ParameterError, match="damping"):
        admittance.AdmittanceFilter(np.full(6, 2.0), C, np.zeros(6), 6)


def test_mobility_weight_compares_how_far_a_steady_force_moves_the_hand_in_a_second():
    # z = C + K · 1 s per axis, w = z_max / z: the Panda presets' translation (179 N·s/m,
    # 1000 N/m) against their rotation (6.3 N·m·s/rad, 100 N·m/rad)
    filt = admittance.AdmittanceFilter(scenarios.PANDA_MASS, scenarios.PANDA_DAMPING,
                               scenarios.PANDA_STIFFNESS, 6)  # fmt: skip
    z = scenarios.PANDA_DAMPING + scenarios.PANDA_STIFFNESS
    close(filt.mobility_weight, z.max() / z, ROUND)
    close(filt.mobility_weight[3], (178.885 + 1000.0) / (6.325 + 100.0), 1e-4)


def test_guard_reads_params_only(planar):
    gp = frozen(limits.JointLimitGuard(planar, 0.05, 2.0, 100.0, H).params)
    dp, ds, ist, gw, _ = guard_case(planar, [3.07, 1.0], [0.1, 0.0], [50.0, 0.0], [51.0, 0.0])
    assert limits.guard(gp, gw, frozen(dp), ds, ist, np.zeros(2), NO_RATE, H)


# ------------------------------------------------------------ measurement supervisor
Q_PREV, V, ACC, DIST = [0.5, -0.2], [1.0, 2.0], [10.0, -20.0], [2.0, 4.0]
# q̂ = q_prev + h v + h²/2 (a + d): 0.5 + 1e-3 + 5e-7 · 12, -0.2 + 2e-3 + 5e-7 · (-16)
Q_HAT = [0.501006, -0.198008]


def supervisor(planar, params=None):
    sup = supervision.MeasurementSupervisor(planar, H, max_jump=0.01, max_rejections=3)
    return sup, sup.params if params is None else params(sup.params)


def check(sup, sp, q, q_prev=Q_PREV, v=V, acc=ACC, dist=DIST):
    args = (np.array(x, float) for x in (q, q_prev, v, acc, dist))
    return supervision.supervise(sp, sup.state, *args, H)


def test_supervise_accepts_near_the_prediction_and_replaces_a_jump_by_it(planar):
    sup, sp = supervisor(planar)
    sup.state.rejections[0] = 2
    q = [0.506006, -0.203008]  # q̂ ± 0.005, within 0.01
    assert not check(sup, sp, q)
    close(sup.state.q_used, q, EXACT)
    assert sup.rejections == 0
    assert check(sup, sp, [0.501006, -0.198008 + 0.0101])  # joint 1 off by 0.0101 > 0.01
    close(sup.state.q_used, Q_HAT, 1e-15)
    assert sup.rejections == 1
    assert check(sup, sp, [0.521006, -0.198008])  # joint 0 off by 0.02
    assert sup.rejections == 2


def test_supervise_rejects_beyond_the_limits_and_faults_after_max_rejections(planar):
    sup, sp = supervisor(planar)
    close(sp.upper, [3.15159, 3.15159], 1e-15)  # 3.14159 + 0.01
    zero = [0.0, 0.0]  # each sample as predicted
    assert not check(sup, sp, [3.15, 0.0], [3.15, 0.0], zero, zero, zero)  # 0.0084 out
    assert check(sup, sp, [3.16, 0.0], [3.16, 0.0], zero, zero, zero)  # 0.0184 out
    assert check(sup, sp, [0.0, -3.16], [0.0, -3.16], zero, zero, zero)
    assert sup.rejections == 2 and not sup.faulted
    assert check(sup, sp, [1.0, 1.0])  # the third in a row: max_rejections
    assert sup.rejections == 3 and sup.faulted
    assert not check(sup, sp, Q_HAT)  # a good sample clears the count
    assert not sup.faulted


def test_supervise_reads_a_continuous_joint_on_the_turn_nearest_the_prediction(planar, tmp_path):
    urdf = Path(planar.source["urdf"]).read_text()
    urdf = urdf.replace('name="joint2" type="revolute"', 'name="joint2" type="continuous"')
    (tmp_path / "cont.urdf").write_text(urdf)
    robot = sa.RobotModel.from_urdf(tmp_path / "cont.urdf", "ee", axes="x,z")
    assert robot.continuous_joints == ("joint2",)
    sup = supervision.MeasurementSupervisor(robot, H, max_jump=0.01, max_rejections=3)
    sp = sup.params
    close(sp.turn, [0.0, 2 * math.pi], EXACT)
    # joint 1 read 2π − 0.198008 (an encoder counting 0..2π): the prediction's angle
    q = [0.501006, 2 * math.pi - 0.198008 + 0.003]
    assert not check(sup, sp, q)
    close(sup.state.q_used, [0.501006, -0.195008], 1e-15)
    # and two turns off, too; joint 0 is revolute: 2π off is a jump
    assert not check(sup, sp, [0.501006, -0.198008 - 4 * math.pi])
    close(sup.state.q_used, Q_HAT, 1e-14)
    assert check(sup, sp, [0.501006 + 2 * math.pi, -0.198008])


def test_supervise_reads_params_only(planar):
    sup, sp = supervisor(planar, frozen)
    assert not check(sup, sp, Q_HAT)
    assert check(sup, sp, [1.0, 1.0])


# ------------------------------------------------------------------ contact stabilizer
TAU_LOW, TAU_HIGH = 1.0 / (2 * math.pi * 10.0), 1.0 / (2 * math.pi * 60.0)  # band 10-60 Hz
HP, LP = TAU_LOW / (TAU_LOW + H), H / (TAU_HIGH + H)  # 0.940883, 0.273779
Z3, FX = np.zeros(3), np.array([10.0, 0.0, 0.0])


def stabilizer(**settings):
    return stability.ContactStabilizer(stability.ContactStability(**settings), TaskSpace(XYZ), H)


def prime(cs, octaves, touched, wrench):
    cs.state.last[:] = cs.state.mean[:] = wrench
    cs.state.scalars[:] = [0.0, octaves, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    cs.state.flags[:] = [touched, 1, 1, 1, 0]  # rising


def test_stabilizer_ignores_a_constant_wrench():
    cs = stabilizer()
    for _ in range(20):  # primed on the first sample: no step from zero into the high-pass
        close(cs.update(np.array([5.0, -3.0, 2.0]), Z3), 1.0, EXACT)
        close(cs.envelope, 0.0, EXACT)
    assert not cs.touched_down


def test_stabilizer_a_push_in_free_space_leaves_the_damping():
    cs = stabilizer()  # threshold 1 N
    cs.update(Z3, Z3)
    for _ in range(500):  # a step of 10 N on a hand at rest: one lobe in the band
        close(cs.update(FX, Z3), 1.0, EXACT)
    for _ in range(500):  # its release, 0.5 s later (past `quiet`): a lobe the other way
        close(cs.update(Z3, Z3), 1.0, EXACT)


def test_stabilizer_an_oscillation_raises_the_damping_from_its_third_swing():
    cs = stabilizer()
    cs.update(Z3, Z3)
    t = np.arange(200) * H
    swing = 10.0 * np.sin(2 * np.pi * 20.0 * t)  # 20 Hz, in the band
    factors = [cs.update(np.array([f, 0.0, 0.0]), Z3) for f in swing]
    first = np.flatnonzero(np.array(factors) > 1.0)[0]
    # not on the first swing (its peak at 12.5 ms) nor the one back (37.5 ms), on the third
    # (the band's phase lead brings it a few milliseconds before 50 ms)
    assert 0.0375 < t[first] <= 0.075
    assert factors[-1] == 2.0


def test_stabilizer_an_oscillation_on_one_axis_after_a_push_on_another_is_damped():
    cs = stabilizer()
    cs.update(Z3, Z3)
    for _ in range(100):  # a 20 N push on x, held
        cs.update(2.0 * FX, Z3)
    t = np.arange(200) * H
    swing = 10.0 * np.sin(2 * np.pi * 20.0 * t)  # then z oscillates
    factors = [cs.update(np.array([20.0, 0.0, f]), Z3) for f in swing]
    assert factors[-1] == 2.0


@pytest.mark.parametrize("decay", [1.0, 1.05, 0.6])
def test_stabilizer_an_oscillation_that_goes_on_at_max_factor_is_a_limit_cycle(decay):
    # before: "a contact still unstable at max_factor is not made stable", and nothing said
    # so; friction the model lacked drove the Panda at rest into one that went on to 25 rad/s
    cs = stabilizer(limit_swings=6)
    cs.update(Z3, Z3)
    t = np.arange(600) * H
    half = np.floor(t * 40.0)  # the half-cycles of 20 Hz
    swing = 10.0 * decay**half * np.sin(2 * np.pi * 20.0 * t)  # steady, growing, dying out
    flagged, factors = [], []
    for f in swing:
        factors.append(cs.update(np.array([f, 0.0, 0.0]), Z3))
        flagged.append(cs.limit_cycle)
    if decay >= 1.0:
        # raised from the third swing (~50 ms), at max_factor from ~80 ms; then six swings
        # at the top, a half-cycle (25 ms) apart: 0.2 s (measured: 0.200 s)
        k = flagged.index(True)
        assert 0.19 < t[k] < 0.25
        assert all(flagged[k:])  # it stays, until reset
        cs.reset()
        assert not cs.limit_cycle
    else:  # a ring after an impact dies out: damped as ever, never a limit cycle
        assert max(factors) == 2.0 and not any(flagged)


def test_stabilizer_half_cycles_shorter_than_the_band_are_no_limit_cycle():
    # 100 Hz (5 ms half-cycles, shorter than the 60 Hz band's 8.3 ms) as steady and as large
    # as the 20 Hz one above: the torque's chatter at the rate limit that encoder noise brings
    # swung the band-passed force at 6 ms half-cycles and faulted the presets at rest
    def flagged(shortest=None):
        cs = stabilizer(limit_swings=6)
        if shortest is not None:  # the floor of the count, params.s[11] (0.5 / 60 Hz)
            cs.params = cs.params._replace(s=np.r_[cs.params.s[:11], shortest])
        cs.update(Z3, Z3)
        t = np.arange(600) * H
        seen = False
        for f in 10.0 * np.sin(2 * np.pi * 100.0 * t):
            cs.update(np.array([f, 0.0, 0.0]), Z3)
            seen = seen or cs.limit_cycle
        return seen

    assert not flagged()
    assert flagged(shortest=0.0)  # (without the floor it counts them)


def test_stabilizer_irregular_swings_are_noise_not_a_limit_cycle():
    # as large as the steady oscillation above, but at random times: noise
    cs = stabilizer(limit_swings=6)
    cs.update(Z3, Z3)
    rng = np.random.default_rng(1)
    signal = np.repeat(10.0 * rng.choice([-1.0, 1.0], 400), rng.integers(8, 40, 400))[:2000]
    for f in signal:
        cs.update(np.array([f, 0.0, 0.0]), Z3)
    assert cs.factor == 2.0 and not cs.limit_cycle


def test_stabilizer_limit_swings_zero_never_calls_it_a_limit_cycle():
    cs = stabilizer(limit_swings=0)
    cs.update(Z3, Z3)
    for f in 10.0 * np.sin(2 * np.pi * 20.0 * np.arange(1000) * H):
        cs.update(np.array([f, 0.0, 0.0]), Z3)
    assert cs.factor == 2.0 and not cs.limit_cycle
    with pytest.raises(sa.exceptions.ParameterError, match="limit_swings"):
        stability.ContactStability(limit_swings=-1)


def test_stabilizer_a_touch_down_soon_after_a_push_raises_at_once():
    cs = stabilizer(approach_speed=0.005)
    cs.update(Z3, Z3)
    for _ in range(50):  # a push (one swing, nothing raised), 50 ms before the touch-down
        close(cs.update(FX, Z3), 1.0, EXACT)
    factor = cs.update(np.array([30.0, 0.0, 0.0]), np.array([-0.02, 0.0, 0.0]))
    assert factor > 1.0 and cs.touched_down


def test_stabilizer_step_raises_the_damping_up_to_max_factor():
    cs = stabilizer()  # threshold 1 N, rate 60 /s, max_factor 2
    cs.update(Z3, Z3)
    cs.update(Z3, Z3)
    close([HP, LP], [0.9408826, 0.2737789], 1e-7)
    into = np.array([-0.01, 0.0, 0.0])  # a touch-down: the hand ran into the force
    factor = cs.update(FX, into)  # a step of 10 N
    high1 = HP * 10.0  # 9.40883
    band1 = LP * high1  # 2.57594 = envelope (threshold 1)
    octaves1 = 60.0 * H * math.log2(band1)  # 0.0819059
    close([cs.envelope, cs.octaves, factor], [band1, octaves1, 2.0**octaves1], ROUND)
    cs.update(FX, Z3)  # the high-pass decays by HP, the band follows
    band2 = band1 + LP * (HP * high1 - band1)  # 4.29436
    close([cs.envelope, cs.octaves], [band2, octaves1 + 60.0 * H * math.log2(band2)], ROUND)
    for _ in range(20):
        factor = cs.update(FX, Z3)
    close([cs.octaves, factor], [1.0, 2.0], EXACT)  # log2(max_factor), max_factor


@pytest.mark.parametrize(
    ("force", "hand", "touch"),
    [
        ([10.0, 0.0, 0.0], [-0.01, 0.0, 0.0], True),  # into the force at 0.01 > 0.005 m/s
        ([10.0, 0.0, 0.0], [-0.004, 0.0, 0.0], False),  # 0.004 m/s: slower
        ([10.0, 0.0, 0.0], [0.01, 0.0, 0.0], False),  # away from it
        ([6.0, 8.0, 0.0], [-0.006, -0.008, 0.0], True),  # -F·v/|F| = 0.1 / 10 = 0.01
        ([6.0, 8.0, 0.0], [0.0, 0.0, -1.0], False),  # across it
    ],
)
def test_stabilizer_touch_down_iff_the_hand_ran_into_the_force(force, hand, touch):
    cs = stabilizer(approach_speed=0.005)
    cs.update(Z3, Z3)
    cs.update(np.array(force), np.array(hand))  # envelope LP HP max|F| >= 2.06: it starts
    assert (cs.octaves > 0.0) is touch  # an impact raises at once; a push does not
    assert cs.touched_down is touch


def run(cs, wrench, periods):
    for _ in range(periods):
        cs.update(wrench, Z3)
    return cs.octaves


def test_stabilizer_releases_after_quiet_without_excess():
    cs = stabilizer(quiet=0.3, release=0.15)
    prime(cs, 0.5, 0, Z3)
    close(run(cs, Z3, 299), 0.5, EXACT)  # 0.299 s quiet: still held
    previous = run(cs, Z3, 2)
    assert previous < 0.5
    for _ in range(10):  # then down by h / release = 1/150 octave a period
        close(previous - run(cs, Z3, 1), H / 0.15, ROUND)
        previous = cs.octaves
    assert run(cs, Z3, 370 - 311) > 0.0
    # the user's again after quiet + release log2(factor) = 0.3 + 0.15 · 0.5 = 0.375 s
    close([run(cs, Z3, 7), cs.factor], [0.0, 1.0], EXACT)


def test_stabilizer_holds_in_a_contact_it_touched_down_on():
    cs = stabilizer(quiet=0.3, contact_force=1.0)
    press = np.array([5.0, 0.0, 0.0])  # |mean| 5 N >= 1 N: in contact
    prime(cs, 0.5, 1, press)
    close(run(cs, press, 1000), 0.5, EXACT)
    assert cs.touched_down
    light = np.array([0.5, 0.0, 0.0])  # out of contact: the hold ends, then quiet, release
    prime(cs, 0.5, 1, light)
    run(cs, light, 1)
    assert not cs.touched_down
    close(run(cs, light, 400), 0.0, EXACT)


def test_stabilize_reads_params_only():
    cs = stabilizer()
    sp = frozen(cs.params)
    stability.stabilize(sp, cs.state, Z3, Z3)
    factor = stability.stabilize(sp, cs.state, FX, np.array([-0.01, 0.0, 0.0]))
    close(factor, 2.0 ** (60.0 * H * math.log2(LP * HP * 10.0)), ROUND)


# ------------------------------------------------------------------ torque limiter
INF, SAT, RATE = math.inf, TORQUE_SATURATED, RATE_LIMITED


@pytest.mark.parametrize(
    ("lim", "rate", "tau", "previous", "expected", "bits"),
    [
        # clipped to ±10 on joint 0 (inf: never on joint 1); within 1000 N·m/s · h = 1 N·m
        ([10.0, INF], [1e3, 1e3], [15.0, -50.0], [9.5, -49.5], [10.0, -50.0], SAT),
        ([10.0, INF], [1e3, 1e3], [12.0, 0.0], [5.0, 0.0], [6.0, 0.0], SAT | RATE),  # 10, 5 + 1
        ([10.0, 10.0], [1e3, INF], [-3.0, 500.0], [0.0, 0.0], [-1.0, 10.0], SAT | RATE),
        (None, [1e3, INF], [5.0, 100.0], [0.0, 0.0], [1.0, 100.0], RATE),
        ([10.0, 10.0], None, [-12.0, 3.0], [0.0, 0.0], [-10.0, 3.0], SAT),
        ([10.0, 10.0], [1e3, 1e3], [10.0, -1.0], [9.0, 0.0], [10.0, -1.0], 0),  # on the edges
        (None, None, [1e6, -1e6], [0.0, 0.0], [1e6, -1e6], 0),
    ],
)
def test_limit_torque_clips_then_limits_the_rate(lim, rate, tau, previous, expected, bits):
    lp = limits.limiter_params(2, *(None if x is None else np.array(x) for x in (lim, rate)), H)
    tau = np.array(tau)
    assert limits.limit_torque(lp, tau, np.array(previous)) == bits
    close(tau, expected, ROUND)


def test_limit_torque_reads_params_only():
    lp = frozen(limits.limiter_params(2, np.array([10.0, 10.0]), np.array([1e3, 1e3]), H))
    tau = np.array([12.0, 0.0])
    assert limits.limit_torque(lp, tau, np.array([8.0, 0.0])) == SAT | RATE
    close(tau, [9.0, 0.0], ROUND)  # clipped to 10, then to 8 + 1
