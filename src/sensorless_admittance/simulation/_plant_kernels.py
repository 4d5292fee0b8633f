"""The compiled plant: RK4 and the built-in environments as numba kernels.

Each function mirrors a part of the Python plant (the reference,
:class:`~sensorless_admittance.simulation.Plant` with ``compiled=False``, and
the environments of :mod:`~sensorless_admittance.simulation.environments`)
operation for operation, on one float buffer ``F`` cut by :func:`views` and
one integer buffer ``ints`` indexed by the constants below.

Pinocchio stays the rigid-body engine: at every point ``(q, v)`` of an RK4
step the caller runs ``rnea(q, v, 0)`` (``C v + G``, the joints' placements
and velocities) and ``crba(q, WORLD)`` (``M`` and the world Jacobians) on the
plant's own data, and :func:`stage` reads them in place, through addresses.
The end effector's pose, twist and world-aligned Jacobian follow from its
parent joint's, the environment's wrench from those, and ``q̈`` from one
Cholesky solve. The last point evaluated is kept: the simulator's log asks for
the end effector's motion and wrench where the next RK4 step starts, and that
step's first stage then costs no Pinocchio call.
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import Any

import numpy as np

from .._kernels import _chol_solve, _cholesky, _pointer, _take, _take2, jit, numba
from .environments import ENV_PLANE, ENV_SCRIPT, ENV_STEP

# ------------------------------------------------------------------ int buffer
I_VALID = 0  # F holds the evaluation of the point (qs, vs)
I_STAGE = 1  # the RK4 stage next (0..3)
I_SUB = 2  # the RK4 step of the call (0..steps-1)
I_STEPS = 3
I_N = 4
I_FRICTION = 5  # 0 none, 1 tanh form, 2 sigmoid form (Friction.compiled_form)
I_PARTS = 6  # the environment's parts
I_ENV_SIZE = 7  # the floats of their parameters
# the addresses of what Pinocchio leaves: data.M, data.tau (rnea's C v + G), data.J, the
# parent joint's oMi rotation and translation, and its (local) velocity
I_A_M, I_A_TAU, I_A_J, I_A_R, I_A_T, I_A_V = range(8, 14)
I_TABLE = 14  # per part: its kind and the offset of its parameters
I_SIZE = I_TABLE  # without the table


Views = namedtuple(
    "Views",
    [
        "s",  # t0, h
        "q0", "v0", "tau", "qs", "vs", "kq", "kv", "acc",
        "M", "L", "bias", "J6", "pos", "rot", "twist", "wrench",
        "fric", "R_f", "p_f", "chain", "env",
    ],
)  # fmt: skip


def _views(F: np.ndarray, n: int, env_size: int) -> tuple[Any, int]:
    """The named views of ``F`` for ``n`` joints, and the size they need."""
    o = 0
    s, o = _take(F, o, 2)
    q0, o = _take(F, o, n)  # where the RK4 step started
    v0, o = _take(F, o, n)
    tau, o = _take(F, o, n)
    qs, o = _take(F, o, n)  # the point evaluated (or the next to evaluate)
    vs, o = _take(F, o, n)
    kq, o = _take(F, o, n)  # the stages' weighted sums
    kv, o = _take(F, o, n)
    acc, o = _take(F, o, n)
    M, o = _take2(F, o, n, n)
    L, o = _take2(F, o, n, n)  # M's Cholesky factor (its diagonal inverted)
    bias, o = _take(F, o, n)  # C v + G + τ_f(v)
    J6, o = _take2(F, o, 6, n)
    pos, o = _take(F, o, 3)
    rot, o = _take2(F, o, 3, 3)
    twist, o = _take(F, o, 6)
    wrench, o = _take(F, o, 6)
    fric, o = _take2(F, o, 4, n)
    R_f, o = _take2(F, o, 3, 3)  # the frame in its parent joint
    p_f, o = _take(F, o, 3)
    chain, o = _take(F, o, n)  # 1 for the joints that move the frame
    env, o = _take(F, o, env_size)
    views = Views(
        s, q0, v0, tau, qs, vs, kq, kv, acc, M, L, bias, J6, pos, rot, twist, wrench,
        fric, R_f, p_f, chain, env,
    )  # fmt: skip
    return views, o


def _v(F: np.ndarray, ints: np.ndarray) -> Any:
    return _views(F, ints[I_N], ints[I_ENV_SIZE])[0]


def _evaluate(F: np.ndarray, ints: np.ndarray) -> None:
    """What Pinocchio computed at ``(qs, vs)``: M (factored), the bias, the hand's motion.

    Plant.acceleration and Plant.ee_motion: the frame's pose ``oMi · iMf``,
    its world-aligned twist, and the world-aligned Jacobian from the world
    joint Jacobians (linear rows less ``p × ω``).
    """
    w = _v(F, ints)
    n = ints[I_N]
    Mt = numba.carray(_pointer(ints[I_A_M]), (n, n), np.float64)  # column-major: transposes
    nle = numba.carray(_pointer(ints[I_A_TAU]), (n,), np.float64)
    Jt = numba.carray(_pointer(ints[I_A_J]), (n, 6), np.float64)
    Rt = numba.carray(_pointer(ints[I_A_R]), (3, 3), np.float64)
    t_i = numba.carray(_pointer(ints[I_A_T]), (3,), np.float64)
    v_i = numba.carray(_pointer(ints[I_A_V]), (6,), np.float64)
    M = w.M
    for i in range(n):  # crba fills the upper triangle
        for j in range(i, n):
            M[i, j] = Mt[j, i]
            M[j, i] = Mt[j, i]
    _cholesky(M, w.L, n)
    f, v = w.fric, w.vs
    for j in range(n):
        w.bias[j] = nle[j]
    if ints[I_FRICTION] == 1:
        for j in range(n):
            w.bias[j] += f[0, j] * v[j] + f[1, j] * math.tanh(v[j] * f[2, j]) + f[3, j]
    elif ints[I_FRICTION] == 2:
        for j in range(n):
            w.bias[j] += f[0, j] / (1.0 + math.exp(-f[1, j] * (v[j] + f[2, j]))) - f[3, j]
    R_f, p_f, rot, pos = w.R_f, w.p_f, w.rot, w.pos
    for i in range(3):
        for j in range(3):
            rot[i, j] = Rt[0, i] * R_f[0, j] + Rt[1, i] * R_f[1, j] + Rt[2, i] * R_f[2, j]
        pos[i] = Rt[0, i] * p_f[0] + Rt[1, i] * p_f[1] + Rt[2, i] * p_f[2] + t_i[i]
    # the frame origin's velocity: the joint's (local) twist moved to it, in world axes
    om0, om1, om2 = v_i[3], v_i[4], v_i[5]
    l0 = v_i[0] + (om1 * p_f[2] - om2 * p_f[1])
    l1 = v_i[1] + (om2 * p_f[0] - om0 * p_f[2])
    l2 = v_i[2] + (om0 * p_f[1] - om1 * p_f[0])
    for i in range(3):
        w.twist[i] = Rt[0, i] * l0 + Rt[1, i] * l1 + Rt[2, i] * l2
        w.twist[3 + i] = Rt[0, i] * om0 + Rt[1, i] * om1 + Rt[2, i] * om2
    px, py, pz = pos[0], pos[1], pos[2]
    J6 = w.J6
    for j in range(n):
        if w.chain[j] == 0.0:
            for r in range(6):
                J6[r, j] = 0.0
            continue
        wx, wy, wz = Jt[j, 3], Jt[j, 4], Jt[j, 5]
        J6[0, j] = Jt[j, 0] - (py * wz - pz * wy)
        J6[1, j] = Jt[j, 1] - (pz * wx - px * wz)
        J6[2, j] = Jt[j, 2] - (px * wy - py * wx)
        J6[3, j], J6[4, j], J6[5, j] = wx, wy, wz
    ints[I_VALID] = 1


def _wrench(t: float, F: np.ndarray, ints: np.ndarray) -> None:
    """The environment's wrench at time ``t`` and the evaluated motion, into ``wrench``.

    (environments.py: the parts' wrenches added in order.)
    """
    w = _v(F, ints)
    out, env, pos, twist = w.wrench, w.env, w.pos, w.twist
    for i in range(6):
        out[i] = 0.0
    for part in range(ints[I_PARTS]):
        kind, o = ints[I_TABLE + 2 * part], ints[I_TABLE + 2 * part + 1]
        if kind == ENV_STEP:  # StepForce
            if t >= env[o] and t < env[o + 1]:
                for i in range(6):
                    out[i] += env[o + 2 + i]
        elif kind == ENV_SCRIPT:  # ScriptedPush: np.interp on each component
            K = int(env[o])
            times, values = o + 1, o + 1 + K
            if t < env[times] or t > env[times + K - 1]:
                continue
            if t == env[times + K - 1]:
                for i in range(6):
                    out[i] += env[values + 6 * (K - 1) + i]
                continue
            j = 0
            while env[times + j + 1] <= t:
                j += 1
            x0, dx = env[times + j], env[times + j + 1] - env[times + j]
            for i in range(6):
                y0, y1 = env[values + 6 * j + i], env[values + 6 * (j + 1) + i]
                out[i] += (y1 - y0) / dx * (t - x0) + y0
        elif kind == ENV_PLANE:  # SpringDamperPlane
            depth = 0.0
            for i in range(3):
                depth += (env[o + i] - pos[i]) * env[o + 3 + i]
            if depth > 0.0:
                rate = twist[0] * env[o + 3] + twist[1] * env[o + 4] + twist[2] * env[o + 5]
                fn = env[o + 6] * depth - env[o + 7] * rate
                if fn > 0.0:
                    for i in range(3):
                        out[i] += fn * env[o + 3 + i]


def _accelerate(t: float, F: np.ndarray, ints: np.ndarray) -> None:
    """``q̈ = M⁻¹ (τ + J₆ᵀ w(t) − C v − G − τ_f)`` at the evaluated point, into ``acc``."""
    _wrench(t, F, ints)
    w = _v(F, ints)
    n = ints[I_N]
    acc, J6, wr = w.acc, w.J6, w.wrench
    for j in range(n):
        s = w.tau[j] - w.bias[j]
        for r in range(6):
            s += J6[r, j] * wr[r]
        acc[j] = s
    _chol_solve(w.L, acc, n)


# -------------------------------------------------------------- entry points
def lookup(q: np.ndarray, v: np.ndarray, F: np.ndarray, ints: np.ndarray) -> int:
    """1 if ``F`` holds the evaluation of ``(q, v)``; else 0, with ``(q, v)`` as the point.

    The caller then runs Pinocchio at the point and calls :func:`evaluate`.
    """
    w = _v(F, ints)
    same = ints[I_VALID] == 1
    for j in range(ints[I_N]):
        if q[j] != w.qs[j] or v[j] != w.vs[j]:
            same = False
            break
    if same:
        return 1
    for j in range(ints[I_N]):
        w.qs[j] = q[j]
        w.vs[j] = v[j]
    ints[I_VALID] = 0
    return 0


def evaluate(F: np.ndarray, ints: np.ndarray) -> None:
    """:func:`_evaluate`: after Pinocchio ran at the point."""
    _evaluate(F, ints)


def wrench(t: float, F: np.ndarray, ints: np.ndarray) -> None:
    """:func:`_wrench` at the evaluated point."""
    _wrench(t, F, ints)


def acceleration(t: float, tau: np.ndarray, F: np.ndarray, ints: np.ndarray) -> None:
    """``q̈`` under ``tau`` at the evaluated point, into the ``acc`` view."""
    w = _v(F, ints)
    for j in range(ints[I_N]):
        w.tau[j] = tau[j]
    _accelerate(t, F, ints)


def begin(t: float, h: float, steps: int, tau: np.ndarray, q: np.ndarray, v: np.ndarray,
          F: np.ndarray, ints: np.ndarray) -> int:  # fmt: skip
    """Start ``steps`` RK4 steps of ``h`` from ``(q, v)`` at ``t`` with ``tau`` held.

    Returns 1 if the caller must run Pinocchio at ``(q, v)`` first (it is
    not the point evaluated last), else 0.
    """
    cached = lookup(q, v, F, ints)
    w = _v(F, ints)
    w.s[0], w.s[1] = t, h
    for j in range(ints[I_N]):
        w.tau[j] = tau[j]
        w.q0[j] = q[j]
        w.v0[j] = v[j]
    ints[I_STAGE], ints[I_SUB], ints[I_STEPS] = 0, 0, steps
    return 1 - cached


def stage(F: np.ndarray, ints: np.ndarray) -> int:
    """One RK4 stage at the point Pinocchio has just evaluated (Plant.step).

    Moves the point to the next stage's (or, after the last, the end
    state); returns 1 if the caller must run Pinocchio there and call again,
    0 when the ``steps`` steps are done (the end state in ``qs, vs``).
    """
    if ints[I_VALID] == 0:
        _evaluate(F, ints)
    w = _v(F, ints)
    n = ints[I_N]
    t0, h = w.s[0], w.s[1]
    st = ints[I_STAGE]
    t = t0 + ints[I_SUB] * h
    if st == 1 or st == 2:
        t = t + 0.5 * h
    elif st == 3:
        t = t + h
    _accelerate(t, F, ints)
    q0, v0, qs, vs, kq, kv, acc = w.q0, w.v0, w.qs, w.vs, w.kq, w.kv, w.acc
    ints[I_VALID] = 0
    if st == 0:
        half = 0.5 * h
        for j in range(n):
            kq[j] = vs[j]
            kv[j] = acc[j]
            qs[j] = q0[j] + half * vs[j]
            vs[j] = v0[j] + half * acc[j]
    elif st < 3:
        step = 0.5 * h if st == 1 else h
        for j in range(n):
            kq[j] += 2.0 * vs[j]
            kv[j] += 2.0 * acc[j]
            qs[j] = q0[j] + step * vs[j]
            vs[j] = v0[j] + step * acc[j]
    else:
        sixth = h / 6.0
        for j in range(n):
            q0[j] = q0[j] + sixth * (kq[j] + vs[j])
            v0[j] = v0[j] + sixth * (kv[j] + acc[j])
            qs[j] = q0[j]
            vs[j] = v0[j]
        ints[I_SUB] += 1
        ints[I_STAGE] = 0
        return 1 if ints[I_SUB] < ints[I_STEPS] else 0
    ints[I_STAGE] = st + 1
    return 1


if numba is not None:
    _views = jit(_views, forceinline=True)
    _v = jit(_v, forceinline=True)
    _evaluate = jit(_evaluate)
    _wrench = jit(_wrench)
    _accelerate = jit(_accelerate)
    # the entry points, compiled for these types only
    lookup = jit(lookup, "int64(float64[::1], float64[::1], float64[::1], int64[::1])")
    evaluate = jit(evaluate, "void(float64[::1], int64[::1])")
    wrench = jit(wrench, "void(float64, float64[::1], int64[::1])")
    acceleration = jit(acceleration, "void(float64, float64[::1], float64[::1], int64[::1])")
    begin = jit(
        begin,
        "int64(float64, float64, int64, float64[::1], float64[::1], float64[::1], "
        "float64[::1], int64[::1])",
    )
    stage = jit(stage, "int64(float64[::1], int64[::1])")
