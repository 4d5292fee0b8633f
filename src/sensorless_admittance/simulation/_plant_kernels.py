"""The compiled plant: rigid-body dynamics, RK4 and the built-in environments in numba.

Each function mirrors a part of the Python plant (the reference,
:class:`~sensorless_admittance.simulation.Plant` with ``compiled=False``, on
Pinocchio's ``aba``, and the environments of
:mod:`~sensorless_admittance.simulation.environments`), on one float buffer
``F`` cut by :func:`views` and one integer buffer ``ints`` indexed by the
constants below.

The dynamics are those Pinocchio computes, for chains of revolute and
prismatic joints (the plant falls back to Python for any other joint), in
world coordinates at the world origin, where composite inertias and forces
add without transforms: the joints' placements and spatial velocities, the
recursive Newton-Euler bias ``C v + G`` less ``J₆ᵀ w`` (the environment's
wrench applied to the end effector's body), the composite-rigid-body mass
matrix with the model's armature, and one Cholesky solve. A call from Python
costs far more than this arithmetic for a seven-joint arm: a whole RK4
integration over a control period is one call. Tests compare every quantity
with Pinocchio's ``crba``, ``rnea``, ``aba`` and frame kinematics.
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import Any

import numpy as np

from .._jit import compile_entry, entry_point, layout
from .._jit import take as _take
from .._jit import take2 as _take2
from .._linalg import chol_solve as _chol_solve
from .._linalg import cholesky as _cholesky
from ..friction import FrictionParams, add_friction
from .environments import ENV_PLANE, ENV_SCRIPT, ENV_STEP

# ------------------------------------------------------------------ int buffer
I_N = 0
I_FRICTION = 1  # 0 none, 1 tanh form, 2 sigmoid form (Friction.compiled_form)
I_PARTS = 2  # the environment's parts
I_ENV_SIZE = 3  # the floats of their parameters
I_FRAME = 4  # the joint (0-based) that carries the end-effector frame
I_TABLE = 5  # then n parents (-1: the world), n joint kinds, and per part its kind and offset
I_SIZE = I_TABLE

JOINT_REVOLUTE = 0
JOINT_PRISMATIC = 1

Views = namedtuple(
    "Views",
    [
        # the model: per joint its axis (local), placement in its parent, inertia; armature
        "axis", "Rj", "pj", "mass", "com", "inertia", "armature",
        "R_f", "p_f", "grav", "fric", "env",
        # per joint, world frame: placement, axis S (6), velocity, bias acceleration, force,
        # composite inertia (mass, first moment, rotational inertia about the origin)
        "oR", "op", "S", "vel", "acc", "frc", "cm", "ch", "cI",
        # the end effector and the environment
        "pos", "rot", "twist", "wrench",
        # the dynamics' results and RK4
        "M", "L", "qdd", "rhs", "q0", "v0", "qs", "vs", "kq", "kv", "tau", "tmp",
    ],
)  # fmt: skip


def views(F: np.ndarray, n: int, env_size: int) -> tuple[Any, int]:
    """The named views of ``F`` for ``n`` joints, and the size they need."""
    o = 0
    axis, o = _take2(F, o, n, 3)
    Rj, o = _take2(F, o, n, 9)  # row-major 3 x 3
    pj, o = _take2(F, o, n, 3)
    mass, o = _take(F, o, n)
    com, o = _take2(F, o, n, 3)
    inertia, o = _take2(F, o, n, 9)  # about the centre of mass
    armature, o = _take(F, o, n)
    R_f, o = _take2(F, o, 3, 3)  # the frame in its parent joint
    p_f, o = _take(F, o, 3)
    grav, o = _take(F, o, 6)  # the model's gravity, linear and angular
    fric, o = _take2(F, o, 4, n)
    env, o = _take(F, o, env_size)
    oR, o = _take2(F, o, n, 9)
    op, o = _take2(F, o, n, 3)
    S, o = _take2(F, o, n, 6)
    vel, o = _take2(F, o, n, 6)
    acc, o = _take2(F, o, n, 6)
    frc, o = _take2(F, o, n, 6)
    cm, o = _take(F, o, n)
    ch, o = _take2(F, o, n, 3)
    cI, o = _take2(F, o, n, 9)
    pos, o = _take(F, o, 3)
    rot, o = _take2(F, o, 3, 3)
    twist, o = _take(F, o, 6)
    wrench, o = _take(F, o, 6)
    M, o = _take2(F, o, n, n)
    L, o = _take2(F, o, n, n)
    qdd, o = _take(F, o, n)
    rhs, o = _take(F, o, n)
    q0, o = _take(F, o, n)
    v0, o = _take(F, o, n)
    qs, o = _take(F, o, n)
    vs, o = _take(F, o, n)
    kq, o = _take(F, o, n)
    kv, o = _take(F, o, n)
    tau, o = _take(F, o, n)
    tmp, o = _take(F, o, n)
    views = Views(
        axis, Rj, pj, mass, com, inertia, armature, R_f, p_f, grav, fric, env,
        oR, op, S, vel, acc, frc, cm, ch, cI, pos, rot, twist, wrench,
        M, L, qdd, rhs, q0, v0, qs, vs, kq, kv, tau, tmp,
    )  # fmt: skip
    return views, o


def _v(F: np.ndarray, ints: np.ndarray) -> Any:
    return views(F, ints[I_N], ints[I_ENV_SIZE])[0]


def _kinematics(q: np.ndarray, v: np.ndarray, F: np.ndarray, ints: np.ndarray) -> None:
    """Placements, world axes and spatial velocities of the joints; the frame's motion.

    (Pinocchio's forwardKinematics, in world coordinates at the origin: a
    joint's velocity is its parent's plus ``S q̇``.)
    """
    w = _v(F, ints)
    n = ints[I_N]
    oR, op, S, vel = w.oR, w.op, w.S, w.vel
    for i in range(n):
        par = ints[I_TABLE + i]
        ax, ay, az = w.axis[i, 0], w.axis[i, 1], w.axis[i, 2]
        Rj, pj = w.Rj[i], w.pj[i]
        # the placement in the parent: jointPlacement · exp(S q)
        if ints[I_TABLE + n + i] == JOINT_REVOLUTE:
            c, s = math.cos(q[i]), math.sin(q[i])
            t = 1.0 - c
            r00, r01, r02 = t * ax * ax + c, t * ax * ay - s * az, t * ax * az + s * ay
            r10, r11, r12 = t * ax * ay + s * az, t * ay * ay + c, t * ay * az - s * ax
            r20, r21, r22 = t * ax * az - s * ay, t * ay * az + s * ax, t * az * az + c
            lx, ly, lz = pj[0], pj[1], pj[2]
        else:
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = (
                1.0,
                0.0,
                0.0,
                0.0,
                1.0,
                0.0,
                0.0,
                0.0,
                1.0,
            )
            d = q[i]
            lx = pj[0] + (Rj[0] * ax + Rj[1] * ay + Rj[2] * az) * d
            ly = pj[1] + (Rj[3] * ax + Rj[4] * ay + Rj[5] * az) * d
            lz = pj[2] + (Rj[6] * ax + Rj[7] * ay + Rj[8] * az) * d
        # the joint's local rotation: Rj · R(q)
        l00 = Rj[0] * r00 + Rj[1] * r10 + Rj[2] * r20
        l01 = Rj[0] * r01 + Rj[1] * r11 + Rj[2] * r21
        l02 = Rj[0] * r02 + Rj[1] * r12 + Rj[2] * r22
        l10 = Rj[3] * r00 + Rj[4] * r10 + Rj[5] * r20
        l11 = Rj[3] * r01 + Rj[4] * r11 + Rj[5] * r21
        l12 = Rj[3] * r02 + Rj[4] * r12 + Rj[5] * r22
        l20 = Rj[6] * r00 + Rj[7] * r10 + Rj[8] * r20
        l21 = Rj[6] * r01 + Rj[7] * r11 + Rj[8] * r21
        l22 = Rj[6] * r02 + Rj[7] * r12 + Rj[8] * r22
        R = oR[i]
        if par < 0:
            R[0], R[1], R[2] = l00, l01, l02
            R[3], R[4], R[5] = l10, l11, l12
            R[6], R[7], R[8] = l20, l21, l22
            op[i, 0], op[i, 1], op[i, 2] = lx, ly, lz
            for k in range(6):
                vel[i, k] = 0.0
        else:
            P = oR[par]
            R[0] = P[0] * l00 + P[1] * l10 + P[2] * l20
            R[1] = P[0] * l01 + P[1] * l11 + P[2] * l21
            R[2] = P[0] * l02 + P[1] * l12 + P[2] * l22
            R[3] = P[3] * l00 + P[4] * l10 + P[5] * l20
            R[4] = P[3] * l01 + P[4] * l11 + P[5] * l21
            R[5] = P[3] * l02 + P[4] * l12 + P[5] * l22
            R[6] = P[6] * l00 + P[7] * l10 + P[8] * l20
            R[7] = P[6] * l01 + P[7] * l11 + P[8] * l21
            R[8] = P[6] * l02 + P[7] * l12 + P[8] * l22
            op[i, 0] = op[par, 0] + P[0] * lx + P[1] * ly + P[2] * lz
            op[i, 1] = op[par, 1] + P[3] * lx + P[4] * ly + P[5] * lz
            op[i, 2] = op[par, 2] + P[6] * lx + P[7] * ly + P[8] * lz
            for k in range(6):
                vel[i, k] = vel[par, k]
        # the world axis, and S at the world origin: (o × a, a) turning, (a, 0) sliding
        wx = R[0] * ax + R[1] * ay + R[2] * az
        wy = R[3] * ax + R[4] * ay + R[5] * az
        wz = R[6] * ax + R[7] * ay + R[8] * az
        if ints[I_TABLE + n + i] == JOINT_REVOLUTE:
            ox, oy, oz = op[i, 0], op[i, 1], op[i, 2]
            S[i, 0], S[i, 1], S[i, 2] = oy * wz - oz * wy, oz * wx - ox * wz, ox * wy - oy * wx
            S[i, 3], S[i, 4], S[i, 5] = wx, wy, wz
        else:
            S[i, 0], S[i, 1], S[i, 2] = wx, wy, wz
            S[i, 3], S[i, 4], S[i, 5] = 0.0, 0.0, 0.0
        for k in range(6):
            vel[i, k] += S[i, k] * v[i]
    # the frame: oMf = oMi · iMf, its origin's velocity and the angular velocity
    f = ints[I_FRAME]
    R, p = oR[f], op[f]
    R_f, p_f, rot, pos = w.R_f, w.p_f, w.rot, w.pos
    for r in range(3):
        for c in range(3):
            rot[r, c] = R[3 * r] * R_f[0, c] + R[3 * r + 1] * R_f[1, c] + R[3 * r + 2] * R_f[2, c]
        pos[r] = p[r] + R[3 * r] * p_f[0] + R[3 * r + 1] * p_f[1] + R[3 * r + 2] * p_f[2]
    vl, om = vel[f, :3], vel[f, 3:]
    w.twist[0] = vl[0] + om[1] * pos[2] - om[2] * pos[1]
    w.twist[1] = vl[1] + om[2] * pos[0] - om[0] * pos[2]
    w.twist[2] = vl[2] + om[0] * pos[1] - om[1] * pos[0]
    w.twist[3], w.twist[4], w.twist[5] = om[0], om[1], om[2]


def _wrench(t: float, F: np.ndarray, ints: np.ndarray) -> None:
    """The environment's wrench at time ``t`` and the frame's motion, into ``wrench``.

    (environments.py: the parts' wrenches added in order.)
    """
    w = _v(F, ints)
    out, env, pos, twist = w.wrench, w.env, w.pos, w.twist
    for i in range(6):
        out[i] = 0.0
    for part in range(ints[I_PARTS]):
        at = I_TABLE + 2 * ints[I_N] + 2 * part
        kind, o = ints[at], ints[at + 1]
        if kind == ENV_STEP:  # StepForce
            if t >= env[o] and (t < env[o + 1] or math.isinf(env[o + 1])):  # (inf: for ever)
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
            x0, x1 = env[times + j], env[times + j + 1]
            for i in range(6):  # numpy's arithmetic and its guards against ∞ · 0
                y0, y1 = env[values + 6 * j + i], env[values + 6 * (j + 1) + i]
                if t == x0:
                    out[i] += y0
                    continue
                slope = (y1 - y0) / (x1 - x0)
                y = slope * (t - x0) + y0
                if y != y:
                    y = slope * (t - x1) + y1
                    if y != y and y0 == y1:
                        y = y0
                out[i] += y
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


def _inertia_times(m: float, hx: float, hy: float, hz: float, Io: np.ndarray, x0: float,
                   x1: float, x2: float, x3: float, x4: float,
                   x5: float) -> tuple[float, ...]:  # fmt: skip
    """``I x = (m x_l − h × x_a, h × x_l + I_O x_a)`` for a world-frame spatial inertia.

    (Mass ``m``, first moment ``h = m c``, rotational inertia ``I_O`` about the
    origin, row-major; ``x`` a motion ``(linear, angular)``.)
    """
    return (
        m * x0 - (hy * x5 - hz * x4),
        m * x1 - (hz * x3 - hx * x5),
        m * x2 - (hx * x4 - hy * x3),
        hy * x2 - hz * x1 + Io[0] * x3 + Io[1] * x4 + Io[2] * x5,
        hz * x0 - hx * x2 + Io[3] * x3 + Io[4] * x4 + Io[5] * x5,
        hx * x1 - hy * x0 + Io[6] * x3 + Io[7] * x4 + Io[8] * x5,
    )


def _accelerate(t: float, q: np.ndarray, v: np.ndarray, F: np.ndarray, ints: np.ndarray) -> None:
    """``q̈ = M⁻¹ (τ − (C v + G − J₆ᵀ w(t)) − τ_f(v))`` into ``qdd`` (Plant.acceleration).

    Newton-Euler and the composite-rigid-body algorithm in world coordinates
    (Pinocchio's ``rnea`` with the wrench as an external force, its ``crba``
    with the armature).
    """
    _kinematics(q, v, F, ints)
    _wrench(t, F, ints)
    w = _v(F, ints)
    n = ints[I_N]
    S, vel, acc, frc, cm, ch, cI = w.S, w.vel, w.acc, w.frc, w.cm, w.ch, w.cI
    g = w.grav
    for i in range(n):
        par = ints[I_TABLE + i]
        # the bias acceleration: the parent's plus v × (S q̇) (the base's is −g)
        sl0, sl1, sl2 = S[i, 0] * v[i], S[i, 1] * v[i], S[i, 2] * v[i]
        sa0, sa1, sa2 = S[i, 3] * v[i], S[i, 4] * v[i], S[i, 5] * v[i]
        vl0, vl1, vl2, om0, om1, om2 = (
            vel[i, 0],
            vel[i, 1],
            vel[i, 2],
            vel[i, 3],
            vel[i, 4],
            vel[i, 5],
        )
        if par < 0:
            a0, a1, a2, a3, a4, a5 = -g[0], -g[1], -g[2], -g[3], -g[4], -g[5]
        else:
            a0, a1, a2 = acc[par, 0], acc[par, 1], acc[par, 2]
            a3, a4, a5 = acc[par, 3], acc[par, 4], acc[par, 5]
        a0 += om1 * sl2 - om2 * sl1 + vl1 * sa2 - vl2 * sa1
        a1 += om2 * sl0 - om0 * sl2 + vl2 * sa0 - vl0 * sa2
        a2 += om0 * sl1 - om1 * sl0 + vl0 * sa1 - vl1 * sa0
        a3 += om1 * sa2 - om2 * sa1
        a4 += om2 * sa0 - om0 * sa2
        a5 += om0 * sa1 - om1 * sa0
        acc[i, 0], acc[i, 1], acc[i, 2], acc[i, 3], acc[i, 4], acc[i, 5] = a0, a1, a2, a3, a4, a5
        # the body's inertia in world coordinates: m, h = m c, I about the origin
        R, m = w.oR[i], w.mass[i]
        lc = w.com[i]
        cx = R[0] * lc[0] + R[1] * lc[1] + R[2] * lc[2] + w.op[i, 0]
        cy = R[3] * lc[0] + R[4] * lc[1] + R[5] * lc[2] + w.op[i, 1]
        cz = R[6] * lc[0] + R[7] * lc[1] + R[8] * lc[2] + w.op[i, 2]
        Ic, Io = w.inertia[i], cI[i]
        for r in range(3):  # R I_c Rᵀ
            for c in range(r, 3):
                s = 0.0
                for k in range(3):
                    s += R[3 * r + k] * (Ic[3 * k] * R[3 * c] + Ic[3 * k + 1] * R[3 * c + 1]
                                         + Ic[3 * k + 2] * R[3 * c + 2])  # fmt: skip
                Io[3 * r + c] = s
        cc = cx * cx + cy * cy + cz * cz
        Io[0] += m * (cc - cx * cx)
        Io[4] += m * (cc - cy * cy)
        Io[8] += m * (cc - cz * cz)
        Io[1] -= m * cx * cy
        Io[2] -= m * cx * cz
        Io[5] -= m * cy * cz
        Io[3], Io[6], Io[7] = Io[1], Io[2], Io[5]
        hx, hy, hz = m * cx, m * cy, m * cz
        cm[i] = m
        ch[i, 0], ch[i, 1], ch[i, 2] = hx, hy, hz
        # f = I a + v ×* (I v)
        pl0, pl1, pl2, pa0, pa1, pa2 = _inertia_times(m, hx, hy, hz, Io, vl0, vl1, vl2, om0,
                                                      om1, om2)  # fmt: skip
        f0, f1, f2, f3, f4, f5 = _inertia_times(m, hx, hy, hz, Io, a0, a1, a2, a3, a4, a5)
        frc[i, 0] = f0 + (om1 * pl2 - om2 * pl1)
        frc[i, 1] = f1 + (om2 * pl0 - om0 * pl2)
        frc[i, 2] = f2 + (om0 * pl1 - om1 * pl0)
        frc[i, 3] = f3 + (om1 * pa2 - om2 * pa1 + vl1 * pl2 - vl2 * pl1)
        frc[i, 4] = f4 + (om2 * pa0 - om0 * pa2 + vl2 * pl0 - vl0 * pl2)
        frc[i, 5] = f5 + (om0 * pa1 - om1 * pa0 + vl0 * pl1 - vl1 * pl0)
    # the wrench on the frame's body, as a force at the origin, less (J₆ᵀ w)
    f, wr, pos = ints[I_FRAME], w.wrench, w.pos
    frc[f, 0] -= wr[0]
    frc[f, 1] -= wr[1]
    frc[f, 2] -= wr[2]
    frc[f, 3] -= wr[3] + pos[1] * wr[2] - pos[2] * wr[1]
    frc[f, 4] -= wr[4] + pos[2] * wr[0] - pos[0] * wr[2]
    frc[f, 5] -= wr[5] + pos[0] * wr[1] - pos[1] * wr[0]
    # backwards: the joint torques, forces and composite inertias handed to the parents
    M, rhs, fr = w.M, w.rhs, w.fric
    for i in range(n - 1, -1, -1):
        s = 0.0
        for k in range(6):
            s += S[i, k] * frc[i, k]
        rhs[i] = w.tau[i] - s
        # M: the composite inertia times S, against S of the joint and its ancestors
        m, hx, hy, hz, Io = cm[i], ch[i, 0], ch[i, 1], ch[i, 2], cI[i]
        f0, f1, f2, f3, f4, f5 = _inertia_times(m, hx, hy, hz, Io, S[i, 0], S[i, 1], S[i, 2],
                                                S[i, 3], S[i, 4], S[i, 5])  # fmt: skip
        j = i
        while j >= 0:
            Mij = S[j, 0] * f0 + S[j, 1] * f1 + S[j, 2] * f2 + S[j, 3] * f3 + S[j, 4] * f4
            Mij += S[j, 5] * f5
            M[i, j] = Mij
            M[j, i] = Mij
            j = ints[I_TABLE + j]
        M[i, i] += w.armature[i]
        par = ints[I_TABLE + i]
        if par >= 0:
            for k in range(6):
                frc[par, k] += frc[i, k]
            cm[par] += m
            ch[par, 0] += hx
            ch[par, 1] += hy
            ch[par, 2] += hz
            for k in range(9):
                cI[par, k] += Io[k]
    if ints[I_FRICTION]:
        tmp = w.tmp
        for j in range(n):
            tmp[j] = 0.0
        add_friction(FrictionParams(ints[I_FRICTION : I_FRICTION + 1], fr), v, tmp)
        for j in range(n):
            rhs[j] -= tmp[j]
    # (joints off each other's paths couple nothing: the recursion never writes their
    # entries, zero since the buffer was made)
    _cholesky(M, w.L, n)
    for j in range(n):
        w.qdd[j] = rhs[j]
    _chol_solve(w.L, w.qdd, n)


# -------------------------------------------------------------- entry points
def motion(q: np.ndarray, v: np.ndarray, F: np.ndarray, ints: np.ndarray) -> None:
    """The frame's pose and twist at ``(q, v)`` into ``pos``, ``rot``, ``twist``."""
    _kinematics(q, v, F, ints)


def wrench(t: float, q: np.ndarray, v: np.ndarray, F: np.ndarray, ints: np.ndarray) -> None:
    """The environment's wrench at ``t`` and ``(q, v)`` into ``wrench`` (and the motion)."""
    _kinematics(q, v, F, ints)
    _wrench(t, F, ints)


def acceleration(t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, F: np.ndarray,
                 ints: np.ndarray) -> None:  # fmt: skip
    """``q̈`` under ``tau`` into ``qdd`` (Plant.acceleration)."""
    w = _v(F, ints)
    for j in range(ints[I_N]):
        w.tau[j] = tau[j]
    _accelerate(t, q, v, F, ints)


def integrate(t: float, h: float, steps: int, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              F: np.ndarray, ints: np.ndarray) -> None:  # fmt: skip
    """``steps`` RK4 steps of ``h`` from ``(q, v)`` at ``t``, ``tau`` held; the end in ``qs, vs``.

    (Plant._rk4, operation for operation.)
    """
    w = _v(F, ints)
    n = ints[I_N]
    q0, v0, qs, vs, kq, kv, qdd = w.q0, w.v0, w.qs, w.vs, w.kq, w.kv, w.qdd
    for j in range(n):
        w.tau[j] = tau[j]
        q0[j] = q[j]
        v0[j] = v[j]
    half, sixth = 0.5 * h, h / 6.0
    for step in range(steps):
        ts = t + step * h
        _accelerate(ts, q0, v0, F, ints)
        for j in range(n):
            kq[j] = v0[j]
            kv[j] = qdd[j]
            qs[j] = q0[j] + half * v0[j]
            vs[j] = v0[j] + half * qdd[j]
        for reach in (half, h):  # stages 2 and 3, at the middle: on to the middle, the end
            _accelerate(ts + 0.5 * h, qs, vs, F, ints)
            for j in range(n):
                kq[j] += 2.0 * vs[j]
                kv[j] += 2.0 * qdd[j]
                qs[j] = q0[j] + reach * vs[j]
                vs[j] = v0[j] + reach * qdd[j]
        _accelerate(ts + h, qs, vs, F, ints)
        for j in range(n):
            q0[j] = q0[j] + sixth * (kq[j] + vs[j])
            v0[j] = v0[j] + sixth * (kv[j] + qdd[j])
    for j in range(n):
        qs[j] = q0[j]
        vs[j] = v0[j]


# every one cuts its views itself (_v): all with numba's runtime, which views need
for _fn in (views, _v, _kinematics, _wrench, _inertia_times, _accelerate, motion, wrench,
            acceleration, integrate):  # fmt: skip
    layout(_fn)

_VEC = "float64[::1]"
_ENTRIES = f'''"""Entry points of the compiled plant (made by sensorless_admittance.simulation)."""
from sensorless_admittance.simulation import _plant_kernels as _k


@njit("void({_VEC}, {_VEC}, {_VEC}, int64[::1])")
def motion(q, v, F, ints):
    _k.motion(q, v, F, ints)


@njit("void(float64, {_VEC}, {_VEC}, {_VEC}, int64[::1])")
def wrench(t, q, v, F, ints):
    _k.wrench(t, q, v, F, ints)


@njit("void(float64, {_VEC}, {_VEC}, {_VEC}, {_VEC}, int64[::1])")
def acceleration(t, q, v, tau, F, ints):
    _k.acceleration(t, q, v, tau, F, ints)


@njit("void(float64, float64, int64, {_VEC}, {_VEC}, {_VEC}, {_VEC}, int64[::1])")
def integrate(t, h, steps, q, v, tau, F, ints):
    _k.integrate(t, h, steps, q, v, tau, F, ints)
'''


def compiled() -> tuple[Any, Any, Any, Any]:
    """The entry points, compiled (from numba's cache when it has them).

    Motion, wrench, acceleration, integrate.
    """
    module = compile_entry(_ENTRIES, "plant")
    return tuple(  # type: ignore[return-value]
        entry_point(getattr(module, name))
        for name in ("motion", "wrench", "acceleration", "integrate")
    )
