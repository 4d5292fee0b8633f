"""The compiled control step: numba kernels over preallocated arrays.

Each function mirrors one part of the numpy step (the reference, in the
modules named beside it) operation for operation, on views of two flat
buffers: ``W``, the step's evolving state and scratch, and ``P``, what the
controller's settings fix. :func:`work_views` and :func:`param_views` cut
them into named views; Python uses the same two functions to read and write
the buffers, so that the layout is written once. Integer state and settings
are in two ``int64`` arrays indexed by the constants below.

A step is :func:`observe` (supervision and the observer's update, giving the
``(q, x̂2)`` Pinocchio needs), then Pinocchio's ``rnea`` and ``crba`` on the
caller's data, then :func:`control` (everything else). Nothing here
allocates: every intermediate has its buffer.
"""

from __future__ import annotations

import math
from collections import namedtuple
from collections.abc import Callable
from typing import Any

import numpy as np

from .status import Status

try:  # the compiled step needs numba; the numpy step does not
    import numba
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None  # type: ignore[assignment]


if numba is not None:
    from numba.core import cgutils, types
    from numba.extending import intrinsic

    def _pointer_typing(typingctx: Any, address: Any) -> Any:
        """An integer address as a ``void *`` (for ``numba.carray``)."""

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            return builder.inttoptr(args[0], cgutils.voidptr_t)

        return types.voidptr(address), codegen

    _pointer: Any = intrinsic(_pointer_typing)


def jit(fn: Callable[..., Any], *signature: str, **options: Any) -> Any:
    """``numba.njit`` cached on disk where a cache folder is writable, uncached otherwise.

    With a ``signature`` the function is compiled now, for those types only.
    """
    njit: Any = numba.njit
    try:
        return njit(*signature, cache=True, **options)(fn)
    except RuntimeError:  # no cache locator: no writable __pycache__, no NUMBA_CACHE_DIR
        return njit(*signature, **options)(fn)


# ------------------------------------------------------------------ int state
I_STATUS = 0  # the Status bits of the step
I_REJECTIONS = 1  # rejected samples in a row
I_REFLEX = 4  # the collision reflex holds the task
I_HELD_BACK = 5
I_SIGMA_FALLING = 6
I_HAS_TARE = 7
I_LEVEL = 8  # the admittance's damping level (2^(level/8))
I_TOUCHED_DOWN = 9
I_PRIMED = 10
# the identities of the TaskTargets the numpy step compares with ``is``: the target, the
# shaped reference (``ref is target``: it has landed) and the reflex target
I_TARGET_ID = 2
I_REF_ID = 3
I_REFLEX_ID = 11
I_NEXT_ID = 12
I_RELOAD = 13  # the controller's Python objects changed: the buffers must take them first
I_STEPPED = 14  # a step ran since the Python objects took the buffers
I_SIZE = 15

# ------------------------------------------------------------- int settings
K_N = 0
K_M = 1
K_ORDER = 2  # the linear observer's order k
K_OBSERVER = 3  # OBS_* below
K_FRICTION = 4  # 0 none, 1 tanh form, 2 sigmoid form
K_TORQUE_LIMITS = 5
K_RATE_LIMIT = 6
K_SHAPER = 7
K_GUARD = 8
K_DETECTOR = 9
K_DEADBAND = 10
K_STABILIZER = 11
K_DIAGONAL = 12
K_REDUNDANT = 13
K_MAX_REJECTIONS = 14
K_FULL = 15
K_ROTATION = 16
K_LEVELS = 17  # damping levels with a step matrix
K_SUBSTEPS = 18  # ESMO sub-steps
K_NORM_MODE = 19  # ESMO ν on the norm of the error
K_OBS_ROWS = 20
K_ROWS = 21  # six entries: the task's rows of the 6D quantities (first m used)
K_W_SIZE = 27  # the state buffer's length (the settings follow it)
K_ADM_PER_AXIS = 28  # the admittance's step matrices couple no two axes (diagonal gains)
K_SIZE = 29

OBS_LINEAR = 0
OBS_ESMO = 1
OBS_MOMENTUM = 2

# --------------------------------------------------------- float settings
S_DT = 0
S_HALF_H2 = 1
S_LAM2 = 2  # λ0²
S_SIGMA2_THR = 3
S_LAM2_MAX = 4
S_SIGMA_THR = 5
S_SIGMA_BAND = 6
S_MEAN_GAIN = 7  # of the residual's mean, for tare
S_HANDOVER = 8
S_REFLEX_LEAD = 9
S_HP = 10  # the stabilizer's high-pass
S_LP = 11
S_RELEASE = 12
S_GROW = 13
S_TOP = 14
S_CONTACT2 = 15
S_ST_MEAN_GAIN = 16
S_APPROACH = 17
S_QUIET = 18
S_TWO_AB = 19  # the joint guard's 2 a_b
S_GUARD_GAIN = 20
S_OMEGA = 21  # ESMO
S_ETA = 22
S_EPS = 23
S_SUB_H = 24
S_FILT = 25  # momentum observer
S_LAG = 26
S_LAM0 = 27  # λ0 (pinv_damping_at)
S_LAM_MAX = 28
S_SIZE = 29

# Status bits, as module constants numba folds in
TORQUE_SATURATED = int(Status.TORQUE_SATURATED)
RATE_LIMITED = int(Status.RATE_LIMITED)
SAMPLE_REJECTED = int(Status.SAMPLE_REJECTED)
NEAR_SINGULAR = int(Status.NEAR_SINGULAR)
JOINT_LIMIT = int(Status.JOINT_LIMIT)
REFERENCE_SATURATED = int(Status.REFERENCE_SATURATED)
FAULT = int(Status.FAULT)
CONTACT = int(Status.CONTACT)
COLLISION = int(Status.COLLISION)
DAMPING_RAISED = int(Status.DAMPING_RAISED)

# the addresses control() reads Pinocchio's results at: data.M, data.tau (rnea's C v + G),
# data.J (world Jacobians), the frame's parent joint's oMi rotation and translation, v and
# a_gf (its velocity and bias acceleration with gravity, local), data.C and data.g
A_M, A_TAU, A_J, A_R, A_T, A_V, A_A, A_C, A_G = range(9)
A_SIZE = 9

# what observe() returns
GO = 0  # run Pinocchio and control()
HOLD = 1  # faulted: the last torque stands
NON_FINITE = 2  # q has a NaN or an infinity: the caller raises
RELOAD = 3  # nothing done: the buffers are to take the controller's objects first

Work = namedtuple(
    "Work",
    [
        # the robot state at (q, x̂2) (dynamics.RobotState)
        "q", "v", "M", "nle", "J", "J_pinv", "jdot_v", "pos", "rot", "sigma",
        # the observer's estimate
        "dist", "torque", "est_wrench", "obs",
        # the applied command and what it commands
        "tau", "acc",
        # the controller
        "torque_mean", "tare", "handover", "handover_left", "wrench", "hand", "damping_asked",
        "sigma_anchor", "posture",
        # TaskTargets: target, shaped reference, command, reflex target
        "tgt_pos", "tgt_rot", "tgt_vel", "tgt_acc",
        "ref_pos", "ref_rot", "ref_vel", "ref_acc",
        "cmd_pos", "cmd_rot", "cmd_vel", "cmd_acc",
        "rfx_pos", "rfx_rot", "rfx_vel",
        # the admittance state [e, ė, ë] and its input [e, ė, F]
        "adm", "adm_in",
        # the stabilizer
        "st_last", "st_high", "st_band", "st_mean", "st_scalars",
        # scratch
        "J6", "gram", "chol_m", "X", "chol_n", "z1", "excess", "rhs", "e6", "tm1", "tm2",
        "tn1", "tn2", "qdd0", "qdd", "a_lo", "a_hi", "held", "bvec", "a0", "best", "pvec",
        "sol", "free", "R1", "R2", "v3", "ytmp", "eigvec", "eig_s", "lowest", "eig_y",
    ],
)  # fmt: skip

Par = namedtuple(
    "Par",
    [
        "s",  # scalars, S_*
        # per joint
        "jump", "sup_lo", "sup_hi", "tlim", "tchange", "kn", "dn",
        "g_up", "g_lo", "g_vlim", "g_wup", "g_wlo", "g_slow", "jc", "jcol", "fric", "chain",
        # per task axis
        "k_sum", "k_prod", "k1", "k2", "vmax", "dv", "two_ah2", "lead", "ac", "acol", "band",
        "st_weight", "linear",
        # matrices
        "ladder", "obs_gain", "obs_out", "R_f", "p_f", "grav",
    ],
)  # fmt: skip


def _take(buf: np.ndarray, o: int, size: int) -> tuple[np.ndarray, int]:
    """The ``size`` floats of ``buf`` from ``o`` on, and the offset after them.

    A view without a reference count (``numba.carray`` on the buffer's
    address): sliced views count references to the buffer, every time a
    function of the kernels is called with them, and that cost 25 µs a step.
    The caller keeps the buffer alive.
    """
    return numba.carray(_pointer(buf.ctypes.data + 8 * o), (size,), np.float64), o + size


def _take2(buf: np.ndarray, o: int, rows: int, cols: int) -> tuple[np.ndarray, int]:
    """:func:`_take` as a ``rows`` x ``cols`` matrix (row-major)."""
    view = numba.carray(_pointer(buf.ctypes.data + 8 * o), (rows, cols), np.float64)
    return view, o + rows * cols


def _work_views(W: np.ndarray, n: int, m: int, orows: int) -> tuple[Any, int]:
    """The named views of the state buffer ``W``, and the size they need."""
    o = 0
    q, o = _take(W, o, n)
    v, o = _take(W, o, n)
    M, o = _take2(W, o, n, n)
    nle, o = _take(W, o, n)
    J, o = _take2(W, o, m, n)
    J_pinv, o = _take2(W, o, n, m)
    jdot_v, o = _take(W, o, m)
    pos, o = _take(W, o, 3)
    rot, o = _take2(W, o, 3, 3)
    sigma, o = _take(W, o, 1)
    dist, o = _take(W, o, n)
    torque, o = _take(W, o, n)
    est_wrench, o = _take(W, o, m)
    obs, o = _take2(W, o, orows, n)
    tau, o = _take(W, o, n)
    acc, o = _take(W, o, n)
    torque_mean, o = _take(W, o, n)
    tare, o = _take(W, o, n)
    handover, o = _take(W, o, n)
    handover_left, o = _take(W, o, 1)
    wrench, o = _take(W, o, m)
    hand, o = _take(W, o, m)
    damping_asked, o = _take(W, o, 1)
    sigma_anchor, o = _take(W, o, 1)
    posture, o = _take(W, o, n)
    tgt_pos, o = _take(W, o, 3)
    tgt_rot, o = _take2(W, o, 3, 3)
    tgt_vel, o = _take(W, o, m)
    tgt_acc, o = _take(W, o, m)
    ref_pos, o = _take(W, o, 3)
    ref_rot, o = _take2(W, o, 3, 3)
    ref_vel, o = _take(W, o, m)
    ref_acc, o = _take(W, o, m)
    cmd_pos, o = _take(W, o, 3)
    cmd_rot, o = _take2(W, o, 3, 3)
    cmd_vel, o = _take(W, o, m)
    cmd_acc, o = _take(W, o, m)
    rfx_pos, o = _take(W, o, 3)
    rfx_rot, o = _take2(W, o, 3, 3)
    rfx_vel, o = _take(W, o, m)
    adm, o = _take(W, o, 3 * m)
    adm_in, o = _take(W, o, 3 * m)
    st_last, o = _take(W, o, m)
    st_high, o = _take(W, o, m)
    st_band, o = _take(W, o, m)
    st_mean, o = _take(W, o, m)
    st_scalars, o = _take(W, o, 3)  # envelope, octaves, quiet
    J6, o = _take2(W, o, 6, n)
    gram, o = _take2(W, o, m, m)
    chol_m, o = _take2(W, o, m, m)
    X, o = _take2(W, o, m, n)
    chol_n, o = _take2(W, o, n, n)
    z1, o = _take(W, o, m)
    excess, o = _take(W, o, m)
    rhs, o = _take(W, o, m)
    e6, o = _take(W, o, 6)
    tm1, o = _take(W, o, m)
    tm2, o = _take(W, o, m)
    tn1, o = _take(W, o, n)
    tn2, o = _take(W, o, n)
    qdd0, o = _take(W, o, n)
    qdd, o = _take(W, o, n)
    a_lo, o = _take(W, o, n)
    a_hi, o = _take(W, o, n)
    held, o = _take(W, o, n)
    bvec, o = _take(W, o, n)
    a0, o = _take(W, o, n)
    best, o = _take(W, o, n)
    pvec, o = _take(W, o, n)
    sol, o = _take2(W, o, m, 2)
    free, o = _take(W, o, n)
    R1, o = _take2(W, o, 3, 3)
    R2, o = _take2(W, o, 3, 3)
    v3, o = _take(W, o, 3)
    ytmp, o = _take(W, o, 4)
    eigvec, o = _take2(W, o, m, m)  # J Jᵀ's eigenvectors at the last step (warm start)
    eig_s, o = _take2(W, o, m, m)
    lowest, o = _take(W, o, m)  # J Jᵀ's lowest eigenvector at the last step (warm start)
    eig_y, o = _take(W, o, m)
    views = Work(
        q, v, M, nle, J, J_pinv, jdot_v, pos, rot, sigma,
        dist, torque, est_wrench, obs,
        tau, acc,
        torque_mean, tare, handover, handover_left, wrench, hand, damping_asked,
        sigma_anchor, posture,
        tgt_pos, tgt_rot, tgt_vel, tgt_acc,
        ref_pos, ref_rot, ref_vel, ref_acc,
        cmd_pos, cmd_rot, cmd_vel, cmd_acc,
        rfx_pos, rfx_rot, rfx_vel,
        adm, adm_in,
        st_last, st_high, st_band, st_mean, st_scalars,
        J6, gram, chol_m, X, chol_n, z1, excess, rhs, e6, tm1, tm2,
        tn1, tn2, qdd0, qdd, a_lo, a_hi, held, bvec, a0, best, pvec,
        sol, free, R1, R2, v3, ytmp, eigvec, eig_s, lowest, eig_y,
    )  # fmt: skip
    return views, o


def _param_views(P: np.ndarray, n: int, m: int, k: int, levels: int) -> tuple[Any, int]:
    """The named views of the settings buffer ``P``, and the size they need."""
    o = 0
    s, o = _take(P, o, S_SIZE)
    jump, o = _take(P, o, n)
    sup_lo, o = _take(P, o, n)
    sup_hi, o = _take(P, o, n)
    tlim, o = _take(P, o, n)
    tchange, o = _take(P, o, n)
    kn, o = _take(P, o, n)
    dn, o = _take(P, o, n)
    g_up, o = _take(P, o, n)
    g_lo, o = _take(P, o, n)
    g_vlim, o = _take(P, o, n)
    g_wup, o = _take(P, o, n)
    g_wlo, o = _take(P, o, n)
    g_slow, o = _take(P, o, n)
    jc, o = _take(P, o, n)
    jcol, o = _take(P, o, n)
    fric, o = _take2(P, o, 4, n)
    chain, o = _take(P, o, n)  # 1 for the joints that carry the frame
    k_sum, o = _take(P, o, m)
    k_prod, o = _take(P, o, m)
    k1, o = _take2(P, o, m, m)
    k2, o = _take2(P, o, m, m)
    vmax, o = _take(P, o, m)
    dv, o = _take(P, o, m)
    two_ah2, o = _take(P, o, m)
    lead, o = _take(P, o, m)
    ac, o = _take(P, o, m)
    acol, o = _take(P, o, m)
    band, o = _take(P, o, m)
    st_weight, o = _take(P, o, m)
    linear, o = _take(P, o, m)
    ladder = numba.carray(_pointer(P.ctypes.data + 8 * o), (levels, 3 * m, 3 * m), np.float64)
    o += levels * 9 * m * m
    obs_gain, o = _take2(P, o, k, k + 3)
    obs_out, o = _take2(P, o, 2, k + 3)
    R_f, o = _take2(P, o, 3, 3)
    p_f, o = _take(P, o, 3)
    grav, o = _take(P, o, 3)
    views = Par(
        s, jump, sup_lo, sup_hi, tlim, tchange, kn, dn, g_up, g_lo, g_vlim, g_wup, g_wlo,
        g_slow, jc, jcol, fric, chain, k_sum, k_prod, k1, k2, vmax, dv, two_ah2, lead, ac, acol,
        band,
        st_weight, linear, ladder, obs_gain, obs_out, R_f, p_f, grav,
    )  # fmt: skip
    return views, o


def _w(W: np.ndarray, k: np.ndarray) -> Any:
    """The named views of the state buffer (inlined: only the views used are made)."""
    return work_views(W, k[K_N], k[K_M], k[K_OBS_ROWS])[0]


def _p(P: np.ndarray, k: np.ndarray) -> Any:
    """The named views of the settings buffer."""
    return param_views(P, k[K_N], k[K_M], k[K_ORDER], k[K_LEVELS])[0]


# ----------------------------------------------------------- small algebra
def _cholesky(A: np.ndarray, L: np.ndarray, size: int) -> None:
    """Lower Cholesky factor of the SPD ``A`` into ``L``, its diagonal stored inverted.

    (:func:`_chol_solve` then multiplies where it would divide: a division
    costs ten multiplications, and J⁺ takes one solve per joint.) The upper
    triangle is left alone.
    """
    for j in range(size):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        inv = 1.0 / math.sqrt(s)
        L[j, j] = inv
        for i in range(j + 1, size):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s * inv


def _chol_solve(L: np.ndarray, x: np.ndarray, size: int) -> None:
    """``x ← (L Lᵀ)⁻¹ x`` in place (``L`` from :func:`_cholesky`)."""
    for i in range(size):
        s = x[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s * L[i, i]
    for i in range(size - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, size):
            s -= L[k, i] * x[k]
        x[i] = s * L[i, i]


def _smallest_eigenvalue(A: np.ndarray, V: np.ndarray, S: np.ndarray, T: np.ndarray,
                         size: int) -> float:  # fmt: skip
    """Smallest eigenvalue of the symmetric ``A`` by cyclic Jacobi from the identity.

    ``V`` becomes the eigenvectors (columns) and ``T`` diagonal; ``S`` is scratch.
    """
    for i in range(size):
        for j in range(size):
            V[i, j] = 1.0 if i == j else 0.0
    return _smallest_eigenvalue_near(A, V, S, T, size)


def _smallest_eigenvalue_near(A: np.ndarray, V: np.ndarray, S: np.ndarray, T: np.ndarray,
                              size: int) -> float:  # fmt: skip
    """Smallest eigenvalue by cyclic Jacobi from the orthogonal ``V`` (updated to A's eigenvectors).

    ``Vᵀ A V`` is near diagonal when ``A`` changed little since ``V`` was
    found (one control period): a sweep or two then converge, where a cold
    start takes six or more.
    """
    for i in range(size):  # S = A V
        for j in range(size):
            acc = 0.0
            for col in range(size):
                acc += A[i, col] * V[col, j]
            S[i, j] = acc
    for i in range(size):  # T = Vᵀ S
        for j in range(size):
            acc = 0.0
            for col in range(size):
                acc += V[col, i] * S[col, j]
            T[i, j] = acc
    for _ in range(60):
        off = 0.0
        scale = 0.0
        for i in range(size):
            scale += T[i, i] * T[i, i]
            for j in range(i + 1, size):
                off += T[i, j] * T[i, j]
        # an off-diagonal part δ (relative to the diagonal) moves the eigenvalues by about
        # δ² ‖A‖² / gap: δ² <= 1e-20 keeps the smallest within 1e-14 of itself while it is
        # above 1e-3 of the largest (the singular threshold's σ² is 2.5e-3 on the Panda)
        if off <= 1e-20 * scale:
            break
        for p in range(size - 1):
            for r in range(p + 1, size):
                apr = T[p, r]
                if apr == 0.0:
                    continue
                theta = (T[r, r] - T[p, p]) / (2.0 * apr)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(size):
                    tkp, tkr = T[k, p], T[k, r]
                    T[k, p] = c * tkp - s * tkr
                    T[k, r] = s * tkp + c * tkr
                    vkp, vkr = V[k, p], V[k, r]
                    V[k, p] = c * vkp - s * vkr
                    V[k, r] = s * vkp + c * vkr
                for k in range(size):
                    tpk, trk = T[p, k], T[r, k]
                    T[p, k] = c * tpk - s * trk
                    T[r, k] = s * tpk + c * trk
    lowest = T[0, 0]
    for i in range(1, size):
        lowest = min(lowest, T[i, i])
    return lowest


def _shifted_solve(A: np.ndarray, mu: float, x: np.ndarray, y: np.ndarray, LU: np.ndarray,
                   size: int) -> bool:  # fmt: skip
    """``y ← (A − μ I)⁻¹ x`` by elimination with partial pivoting; False if exactly singular."""
    for i in range(size):
        for j in range(size):
            LU[i, j] = A[i, j]
        LU[i, i] -= mu
        y[i] = x[i]
    for c in range(size):
        piv = c
        for r in range(c + 1, size):
            if abs(LU[r, c]) > abs(LU[piv, c]):
                piv = r
        if LU[piv, c] == 0.0:
            return False
        if piv != c:
            for j in range(size):
                LU[c, j], LU[piv, j] = LU[piv, j], LU[c, j]
            y[c], y[piv] = y[piv], y[c]
        inv = 1.0 / LU[c, c]
        for r in range(c + 1, size):
            f = LU[r, c] * inv
            if f != 0.0:
                for j in range(c + 1, size):
                    LU[r, j] -= f * LU[c, j]
                y[r] -= f * y[c]
        LU[c, c] = inv
    for i in range(size - 1, -1, -1):
        acc = y[i]
        for j in range(i + 1, size):
            acc -= LU[i, j] * y[j]
        y[i] = acc * LU[i, i]
    return True


def _rayleigh(A: np.ndarray, x: np.ndarray, size: int) -> float:
    """``xᵀ A x`` for a unit ``x``."""
    acc = 0.0
    for i in range(size):
        row = 0.0
        for j in range(size):
            row += A[i, j] * x[j]
        acc += x[i] * row
    return acc


def _above(A: np.ndarray, mu: float, L: np.ndarray, size: int) -> bool:
    """Whether every eigenvalue of the symmetric ``A`` exceeds ``μ`` (a Cholesky of A − μI)."""
    for j in range(size):
        acc = A[j, j] - mu
        for k in range(j):
            acc -= L[j, k] * L[j, k]
        if not acc > 0.0:
            return False
        inv = 1.0 / math.sqrt(acc)
        L[j, j] = inv
        for i in range(j + 1, size):
            acc = A[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc * inv
    return True


def _lowest_eigenvalue(A: np.ndarray, x: np.ndarray, V: np.ndarray, S: np.ndarray,
                       T: np.ndarray, y: np.ndarray, size: int) -> float:  # fmt: skip
    """Smallest eigenvalue of the SPD ``A``, ``x`` its unit eigenvector at the last call.

    Rayleigh-quotient iteration from ``x``: ``A`` changed little since, and
    one solve, converging cubically, is mostly enough. Each quotient ``μ`` is
    an upper bound of the smallest eigenvalue; a Cholesky of ``A − (μ − δ) I``
    with ``δ`` = 1e-14 of the trace proves a lower one, so ``μ`` is exact to
    ``δ``. Where no proof comes in four solves (an eigenvalue crossed, or
    ``x`` was no eigenvector) Jacobi sweeps find them all (five times the
    cost), and ``x`` becomes the lowest one's vector.
    """
    scale = 0.0
    for i in range(size):
        scale += A[i, i]
    delta = 1e-14 * scale
    mu = _rayleigh(A, x, size)
    for _ in range(4):
        if _shifted_solve(A, mu, x, y, T, size):
            norm = 0.0
            for i in range(size):
                norm += y[i] * y[i]
            inv = 1.0 / math.sqrt(norm)
            for i in range(size):
                x[i] = y[i] * inv
            mu = _rayleigh(A, x, size)
        if _above(A, mu - delta, T, size):
            return mu
    mu = _smallest_eigenvalue(A, V, S, T, size)
    for j in range(size):
        if T[j, j] == mu:
            for i in range(size):
                x[i] = V[i, j]
            break
    return mu


_TAYLOR3 = np.finfo(np.float64).eps ** 0.25  # Pinocchio's precision<3>() for doubles


def exp3(w: np.ndarray, R: np.ndarray) -> None:
    """``R ← exp([w]×)``, as ``pin.exp3``."""
    t2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    t = math.sqrt(t2)
    if t < _TAYLOR3:
        ct = 1.0 - t2 / 2.0
        a_vv = 0.5 - t2 / 24.0
        a_v = 1.0 - t2 / 6.0
    else:
        ct = math.cos(t)
        a_vv = (1.0 - ct) / t2
        a_v = math.sin(t) / t
    for i in range(3):
        for j in range(3):
            R[i, j] = a_vv * w[i] * w[j]
        R[i, i] += ct
    R[0, 1] -= a_v * w[2]
    R[1, 0] += a_v * w[2]
    R[0, 2] += a_v * w[1]
    R[2, 0] -= a_v * w[1]
    R[1, 2] -= a_v * w[0]
    R[2, 1] += a_v * w[0]


def log3(R: np.ndarray, out: np.ndarray) -> None:
    """``out ← log(R)``, as ``pin.log3``."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr >= 3.0:
        tr, theta = 3.0, 0.0
    elif tr <= -1.0:
        tr, theta = -1.0, math.pi
    else:
        theta = math.acos((tr - 1.0) / 2.0)
    if theta >= math.pi - 1e-2:
        cphi = -(tr - 1.0) / 2.0
        beta = theta * theta / (1.0 + cphi)
        t0 = (R[0, 0] + cphi) * beta
        t1 = (R[1, 1] + cphi) * beta
        t2 = (R[2, 2] + cphi) * beta
        out[0] = math.sqrt(t0) if t0 > 0.0 else 0.0
        out[1] = math.sqrt(t1) if t1 > 0.0 else 0.0
        out[2] = math.sqrt(t2) if t2 > 0.0 else 0.0
        # the signs: the largest entry's from the antisymmetric part (which vanishes at π,
        # where both signs are the same turn), the others' relative to it from the
        # symmetric part, R + Rᵀ ∝ w wᵀ (a sign per entry from the antisymmetric part
        # alone picks inconsistent ones near π)
        big = 0
        if out[1] > out[big]:
            big = 1
        if out[2] > out[big]:
            big = 2
        j, k = (big + 1) % 3, (big + 2) % 3
        if R[k, j] - R[j, k] < 0.0:
            out[big] = -out[big]
        for other in (j, k):
            if (R[big, other] + R[other, big]) * out[big] < 0.0:
                out[other] = -out[other]
    else:
        t = (theta / math.sin(theta) if theta > _TAYLOR3 else 1.0 + theta * theta / 6.0) / 2.0
        out[0] = t * (R[2, 1] - R[1, 2])
        out[1] = t * (R[0, 2] - R[2, 0])
        out[2] = t * (R[1, 0] - R[0, 1])


def _matmul3(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


# ---------------------------------------------------------------- task.py
def _pose_error(W: np.ndarray, k: np.ndarray, p: np.ndarray, R: np.ndarray, p_ref: np.ndarray,
                R_ref: np.ndarray, out: np.ndarray) -> None:  # fmt: skip
    """``out ← [p − p_ref, log(R R_refᵀ)]`` on the task rows (TaskSpace.pose_error)."""
    w = _w(W, k)
    e6 = w.e6
    for i in range(3):
        e6[i] = p[i] - p_ref[i]
    if k[K_ROTATION]:
        R1 = w.R1
        for i in range(3):
            for j in range(3):
                R1[i, j] = R[i, 0] * R_ref[j, 0] + R[i, 1] * R_ref[j, 1] + R[i, 2] * R_ref[j, 2]
        log3(R1, w.v3)
        for i in range(3):
            e6[3 + i] = w.v3[i]
    else:
        e6[3] = e6[4] = e6[5] = 0.0
    for a in range(k[K_M]):
        out[a] = e6[k[K_ROWS + a]]


def _displace(W: np.ndarray, k: np.ndarray, p: np.ndarray, R: np.ndarray, disp: np.ndarray,
              p_out: np.ndarray, R_out: np.ndarray) -> None:  # fmt: skip
    """``(p_out, R_out) ← (p + e_p, exp(e_r) R)`` (TaskSpace.displace); outputs may alias inputs."""
    w = _w(W, k)
    e6 = w.e6
    for i in range(6):
        e6[i] = 0.0
    for a in range(k[K_M]):
        e6[k[K_ROWS + a]] = disp[a]
    if k[K_ROTATION]:
        exp3(e6[3:], w.R1)
        _matmul3(w.R1, R, w.R2)
        R_out[:, :] = w.R2
    else:
        R_out[:, :] = R
    for i in range(3):
        p_out[i] = p[i] + e6[i]


# ------------------------------------------------------------ supervision.py
def _supervise(
    W: np.ndarray, P: np.ndarray, flags: np.ndarray, k: np.ndarray, q: np.ndarray
) -> bool:
    """Whether ``q`` is rejected; ``w.tn1`` is the sample to use (MeasurementSupervisor.check)."""
    w = _w(W, k)
    p = _p(P, k)
    n = k[K_N]
    dt, half_h2 = p.s[S_DT], p.s[S_HALF_H2]
    rejected = False
    for j in range(n):
        q_hat = w.q[j] + dt * w.v[j] + half_h2 * (w.acc[j] + w.dist[j])
        w.tn1[j] = q_hat
        if abs(q[j] - q_hat) > p.jump[j] or q[j] < p.sup_lo[j] or q[j] > p.sup_hi[j]:
            rejected = True
    if not rejected:
        flags[I_REJECTIONS] = 0
        for j in range(n):
            w.tn1[j] = q[j]
        return False
    flags[I_REJECTIONS] += 1
    return True


# -------------------------------------------------------------- observers
def _linear_update(W: np.ndarray, P: np.ndarray, k: np.ndarray, q: np.ndarray) -> None:
    """LinearObserver._update up to the dynamics: ``x̂2`` into ``w.v``, ``d̂`` into ``w.dist``."""
    w = _w(W, k)
    p = _p(P, k)
    buf, order, n = w.obs, k[K_ORDER], k[K_N]
    gain, out = p.obs_gain, p.obs_out
    for j in range(n):
        buf[order + 1, j] = q[j]
        buf[order + 2, j] = w.acc[j]
    for j in range(n):  # y ← gain @ buf, per joint (column)
        for r in range(order):
            s = 0.0
            for c in range(order + 3):
                s += gain[r, c] * buf[c, j]
            w.ytmp[r] = s
        for r in range(order):
            buf[r, j] = w.ytmp[r]
        x2 = 0.0
        d = 0.0
        for c in range(order + 3):
            x2 += out[0, c] * buf[c, j]
            d += out[1, c] * buf[c, j]
        w.v[j] = x2
        w.dist[j] = d
        buf[order, j] = q[j]


def _esmo_update(W: np.ndarray, P: np.ndarray, k: np.ndarray, q: np.ndarray) -> None:
    """ExtendedSlidingModeObserver._update up to the dynamics."""
    w = _w(W, k)
    p = _p(P, k)
    n = k[K_N]
    x = w.obs  # rows: x̂1, x̂2, d̂, q_prev
    h, n_sub, om = p.s[S_SUB_H], k[K_SUBSTEPS], p.s[S_OMEGA]
    eta, eps = p.s[S_ETA], p.s[S_EPS]
    nu = w.tn2
    for s in range(n_sub):
        if k[K_NORM_MODE]:
            norm2 = 0.0
            for j in range(n):
                err = x[3, j] + s * ((q[j] - x[3, j]) / n_sub) - x[0, j]
                nu[j] = err
                norm2 += err * err
            denom = math.sqrt(norm2) + eps
            for j in range(n):
                nu[j] = eta * nu[j] / denom
        else:
            for j in range(n):
                err = x[3, j] + s * ((q[j] - x[3, j]) / n_sub) - x[0, j]
                nu[j] = eta * err / (abs(err) + eps)
        for j in range(n):
            acc = w.acc[j] + x[2, j] + 2 * om * nu[j]
            jerk = om * om * nu[j]
            x[0, j] += h * (x[1, j] + nu[j]) + 0.5 * h * h * acc + h**3 / 6.0 * jerk
            x[1, j] += h * acc + 0.5 * h * h * jerk
            x[2, j] += h * jerk
    for j in range(n):
        x[3, j] = q[j]
        w.v[j] = x[1, j]
        w.dist[j] = x[2, j]


def _momentum_velocity(W: np.ndarray, P: np.ndarray, k: np.ndarray, q: np.ndarray) -> None:
    """MomentumObserver._update, its velocity filter (rows: q_prev, v, r, p_prev, β_prev)."""
    w = _w(W, k)
    p = _p(P, k)
    x, filt, h = w.obs, p.s[S_FILT], p.s[S_DT]
    for j in range(k[K_N]):
        x[1, j] = filt * x[1, j] + (1.0 - filt) * (q[j] - x[0, j]) / h
        x[0, j] = q[j]
        w.v[j] = x[1, j]


def _observe(q: np.ndarray, W: np.ndarray, P: np.ndarray, flags: np.ndarray, k: np.ndarray) -> int:
    """Supervision and the observer's update of one step: ``GO``, or what to do instead.

    After ``GO`` the buffer's ``q`` and ``v`` are the state Pinocchio is to
    evaluate.
    """
    if flags[I_RELOAD]:
        return RELOAD
    total = 0.0
    for j in range(q.size):
        total += q[j]
    if not math.isfinite(total):
        return NON_FINITE
    flags[I_STEPPED] = 1
    if flags[I_STATUS] & FAULT:
        return HOLD
    w = _w(W, k)
    flags[I_STATUS] = 0
    if _supervise(W, P, flags, k, q):
        flags[I_STATUS] |= SAMPLE_REJECTED
        if flags[I_REJECTIONS] >= k[K_MAX_REJECTIONS]:
            flags[I_STATUS] |= FAULT
            return HOLD
    q_used = w.tn1
    kind = k[K_OBSERVER]
    if kind == OBS_LINEAR:
        _linear_update(W, P, k, q_used)
    elif kind == OBS_ESMO:
        _esmo_update(W, P, k, q_used)
    else:
        _momentum_velocity(W, P, k, q_used)
    w.q[:] = q_used
    return GO


# --------------------------------------------------------------- dynamics.py
def _friction(P: np.ndarray, k: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """``out ← out + τ_f(v)`` (friction.py, Friction.compiled_form)."""
    p = _p(P, k)
    f = p.fric
    if k[K_FRICTION] == 1:
        for j in range(k[K_N]):
            out[j] += f[0, j] * v[j] + f[1, j] * math.tanh(v[j] * f[2, j]) + f[3, j]
    elif k[K_FRICTION] == 2:
        for j in range(k[K_N]):
            out[j] += f[0, j] / (1.0 + math.exp(-f[1, j] * (v[j] + f[2, j]))) - f[3, j]


def _dynamics(W: np.ndarray, P: np.ndarray, k: np.ndarray, Mt: np.ndarray, nle_pin: np.ndarray,
              Jt: np.ndarray, Rt: np.ndarray, t_i: np.ndarray, v_i: np.ndarray,
              a_i: np.ndarray) -> None:  # fmt: skip
    """RobotDynamics.compute from ``rnea(q, x̂2, 0)`` and ``crba(q, WORLD)``.

    The frame's pose, its world-aligned Jacobian and ``J̇ x̂2`` (its classical
    acceleration at zero joint acceleration) follow from the parent joint's
    placement, velocity and bias acceleration (``a_gf`` less gravity).
    Pinocchio's matrices are column-major: ``Mt``, ``Jt`` and ``Rt`` are
    their transposes, read row-major.
    """
    w = _w(W, k)
    p = _p(P, k)
    n, m = k[K_N], k[K_M]
    M = w.M
    for i in range(n):  # crba fills the upper triangle
        for j in range(i, n):
            M[i, j] = Mt[j, i]
            M[j, i] = Mt[j, i]
        w.nle[i] = nle_pin[i]
    if k[K_FRICTION]:
        _friction(P, k, w.v, w.nle)
    # the frame: oMf = oMi · iMf
    R_f, p_f = p.R_f, p.p_f
    R_i = w.R2
    for i in range(3):
        for j in range(3):
            R_i[i, j] = Rt[j, i]
    _matmul3(R_i, R_f, w.rot)
    for i in range(3):
        w.pos[i] = R_i[i, 0] * p_f[0] + R_i[i, 1] * p_f[1] + R_i[i, 2] * p_f[2] + t_i[i]
    # world Jacobian to LOCAL_WORLD_ALIGNED at the frame: linear rows − [p]× angular rows
    px, py, pz = w.pos[0], w.pos[1], w.pos[2]
    J6 = w.J6
    for j in range(n):
        if p.chain[j] == 0.0:  # not a joint of the frame's chain
            for r in range(6):
                J6[r, j] = 0.0
            continue
        wx, wy, wz = Jt[j, 3], Jt[j, 4], Jt[j, 5]
        J6[0, j] = Jt[j, 0] - (py * wz - pz * wy)
        J6[1, j] = Jt[j, 1] - (pz * wx - px * wz)
        J6[2, j] = Jt[j, 2] - (px * wy - py * wx)
        J6[3, j], J6[4, j], J6[5, j] = wx, wy, wz
    # J̇ x̂2: the frame point's classical acceleration, from the joint's (local) motion
    g = p.grav
    vl0, vl1, vl2, om0, om1, om2 = v_i[0], v_i[1], v_i[2], v_i[3], v_i[4], v_i[5]
    al0 = a_i[0] + R_i[0, 0] * g[0] + R_i[1, 0] * g[1] + R_i[2, 0] * g[2]
    al1 = a_i[1] + R_i[0, 1] * g[0] + R_i[1, 1] * g[1] + R_i[2, 1] * g[2]
    al2 = a_i[2] + R_i[0, 2] * g[0] + R_i[1, 2] * g[1] + R_i[2, 2] * g[2]
    aa0, aa1, aa2 = a_i[3], a_i[4], a_i[5]
    f0, f1, f2 = p_f[0], p_f[1], p_f[2]
    vp0 = vl0 + (om1 * f2 - om2 * f1)
    vp1 = vl1 + (om2 * f0 - om0 * f2)
    vp2 = vl2 + (om0 * f1 - om1 * f0)
    ap0 = al0 + (aa1 * f2 - aa2 * f1) + (om1 * vp2 - om2 * vp1)
    ap1 = al1 + (aa2 * f0 - aa0 * f2) + (om2 * vp0 - om0 * vp2)
    ap2 = al2 + (aa0 * f1 - aa1 * f0) + (om0 * vp1 - om1 * vp0)
    a6 = w.e6
    for i in range(3):
        a6[i] = R_i[i, 0] * ap0 + R_i[i, 1] * ap1 + R_i[i, 2] * ap2
        a6[3 + i] = R_i[i, 0] * aa0 + R_i[i, 1] * aa1 + R_i[i, 2] * aa2
    for a in range(m):
        row = k[K_ROWS + a]
        w.jdot_v[a] = a6[row]
        for j in range(n):
            w.J[a, j] = J6[row, j]
    # σ_min and the damped pseudo-inverse Jᵀ (J Jᵀ + λ² I)⁻¹
    J, gram = w.J, w.gram
    for a in range(m):
        for b in range(a, m):
            s = 0.0
            for j in range(n):
                s += J[a, j] * J[b, j]
            gram[a, b] = s
            gram[b, a] = s
    sigma2 = max(_lowest_eigenvalue(gram, w.lowest, w.eigvec, w.eig_s, w.chol_m, w.eig_y, m), 0.0)
    lam2 = p.s[S_LAM2]
    if sigma2 < p.s[S_SIGMA2_THR]:
        lam2 += (1.0 - sigma2 / p.s[S_SIGMA2_THR]) * p.s[S_LAM2_MAX]
    for a in range(m):
        gram[a, a] += lam2
    _cholesky(gram, w.chol_m, m)
    for j in range(n):
        for a in range(m):
            w.tm1[a] = J[a, j]
        _chol_solve(w.chol_m, w.tm1, m)
        for a in range(m):
            w.J_pinv[j, a] = w.tm1[a]
    for a in range(m):  # gram back to J Jᵀ (it is scratch, but keep it meaningful)
        gram[a, a] -= lam2
    w.sigma[0] = math.sqrt(sigma2)


def _solve_mass(W: np.ndarray, k: np.ndarray, x: np.ndarray) -> None:
    """``x ← M⁻¹ x`` (RobotState.solve_mass); factors M into ``w.chol_n``."""
    w = _w(W, k)
    n = k[K_N]
    _cholesky(w.M, w.chol_n, n)
    _chol_solve(w.chol_n, x, n)


def _estimate(W: np.ndarray, P: np.ndarray, k: np.ndarray, Ct: np.ndarray, g: np.ndarray) -> None:
    """``τ̂_ext`` and ``F̂ = J⁺ᵀ τ̂_ext`` (Observer._make_estimate; the momentum observer's r)."""
    w = _w(W, k)
    p = _p(P, k)
    n, m = k[K_N], k[K_M]
    if k[K_OBSERVER] == OBS_MOMENTUM:
        x, h, lag = w.obs, p.s[S_DT], p.s[S_LAG]
        for i in range(n):  # p = M v, β = Cᵀ v − G − τ_f(v)
            s = 0.0
            c = 0.0
            for j in range(n):
                s += w.M[i, j] * w.v[j]
                c += Ct[i, j] * w.v[j]
            w.tn1[i] = s
            w.tn2[i] = c - g[i]
        if k[K_FRICTION]:
            for i in range(n):
                w.qdd[i] = 0.0
            _friction(P, k, w.v, w.qdd)
            for i in range(n):
                w.tn2[i] -= w.qdd[i]
        for i in range(n):
            rate = (w.tn1[i] - x[3, i]) / h - w.tau[i] - x[4, i]
            x[2, i] = lag * x[2, i] + (1.0 - lag) * rate
            x[3, i] = w.tn1[i]
            x[4, i] = w.tn2[i]
            w.torque[i] = x[2, i]
            w.dist[i] = x[2, i]
        _solve_mass(W, k, w.dist)
    else:
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += w.M[i, j] * w.dist[j]
            w.torque[i] = s
    for a in range(m):
        s = 0.0
        for j in range(n):
            s += w.J_pinv[j, a] * w.torque[j]
        w.est_wrench[a] = s


# ------------------------------------------------------------- controller.py
def _enter_reflex(W: np.ndarray, P: np.ndarray, flags: np.ndarray, k: np.ndarray) -> None:
    """AdmittanceController._enter_reflex."""
    w = _w(W, k)
    m = k[K_M]
    for a in range(m):
        w.tm1[a] = -w.adm[a]
    _displace(W, k, w.pos, w.rot, w.tm1, w.ref_pos, w.ref_rot)
    for a in range(m):
        w.ref_vel[a] = w.hand[a] - w.adm[m + a]
        w.ref_acc[a] = 0.0
    _new_ref(flags)
    w.rfx_pos[:] = w.pos
    w.rfx_rot[:, :] = w.rot
    flags[I_REFLEX_ID] = _new_id(flags)
    flags[I_REFLEX] = 1


def _admittance_input(W: np.ndarray, P: np.ndarray, flags: np.ndarray, k: np.ndarray) -> None:
    """AdmittanceController._admittance_input: the wrench the admittance gets, into w.wrench."""
    w = _w(W, k)
    p = _p(P, k)
    n, m = k[K_N], k[K_M]
    gain = p.s[S_MEAN_GAIN]
    for j in range(n):
        w.torque_mean[j] += gain * (w.torque[j] - w.torque_mean[j])
    offset = flags[I_HAS_TARE] != 0
    off = w.tn2
    for j in range(n):
        off[j] = w.tare[j] if offset else 0.0
    if w.handover_left[0] > 0.0:
        w.handover_left[0] = max(w.handover_left[0] - p.s[S_DT], 0.0)
        share = w.handover_left[0] / p.s[S_HANDOVER]
        for j in range(n):
            off[j] += -w.handover[j] * share
        offset = True
    torque = w.tn1
    for j in range(n):
        torque[j] = w.torque[j] - off[j] if offset else w.torque[j]
    for a in range(m):
        if offset:
            s = 0.0
            for j in range(n):
                s += w.J_pinv[j, a] * off[j]
            w.wrench[a] = w.est_wrench[a] - s
        else:
            w.wrench[a] = w.est_wrench[a]
    if k[K_DETECTOR]:
        contact = False
        for j in range(n):
            if abs(torque[j]) > p.jc[j]:
                contact = True
        for a in range(m):
            if abs(w.wrench[a]) > p.ac[a]:
                contact = True
        if contact:
            flags[I_STATUS] |= CONTACT
            collision = False
            for j in range(n):
                if abs(torque[j]) > p.jcol[j]:
                    collision = True
            for a in range(m):
                if abs(w.wrench[a]) > p.acol[a]:
                    collision = True
            if collision and not flags[I_REFLEX]:
                _enter_reflex(W, P, flags, k)
    if flags[I_REFLEX]:
        flags[I_STATUS] |= COLLISION
    if k[K_DEADBAND]:
        for a in range(m):
            x = w.wrench[a]
            mag = max(abs(x) - p.band[a], 0.0)
            w.wrench[a] = (1.0 if x > 0 else (-1.0 if x < 0 else 0.0)) * mag


def _stabilizer(W: np.ndarray, P: np.ndarray, flags: np.ndarray, k: np.ndarray) -> float:
    """ContactStabilizer.update; returns the factor."""
    w = _w(W, k)
    p = _p(P, k)
    m = k[K_M]
    sc = w.st_scalars  # envelope, octaves, quiet
    if not flags[I_PRIMED]:
        w.st_last[:] = w.wrench
        flags[I_PRIMED] = 1
    hp, lp = p.s[S_HP], p.s[S_LP]
    envelope = 0.0
    mg = p.s[S_ST_MEAN_GAIN]
    lin2 = 0.0
    for a in range(m):
        w.st_high[a] *= hp
        w.st_high[a] += hp * (w.wrench[a] - w.st_last[a])
        w.st_last[a] = w.wrench[a]
        w.st_band[a] += lp * (w.st_high[a] - w.st_band[a])
        envelope = max(envelope, abs(w.st_band[a] * p.st_weight[a]))
        w.st_mean[a] += mg * (w.wrench[a] - w.st_mean[a])
        if p.linear[a]:
            lin2 += w.st_mean[a] * w.st_mean[a]
    sc[0] = envelope
    in_contact = lin2 >= p.s[S_CONTACT2]
    if envelope > 1.0:
        if sc[1] == 0.0:
            ff = 0.0
            fv = 0.0
            for a in range(m):
                if p.linear[a]:
                    ff += w.wrench[a] * w.wrench[a]
                    fv += w.wrench[a] * w.hand[a]
            norm = math.sqrt(ff)
            flags[I_TOUCHED_DOWN] = 1 if (norm > 0.0 and -fv / norm > p.s[S_APPROACH]) else 0
        sc[2] = 0.0
        sc[1] = min(sc[1] + p.s[S_GROW] * math.log2(envelope), p.s[S_TOP])
    elif sc[1] > 0.0:
        if not in_contact:
            flags[I_TOUCHED_DOWN] = 0
        if flags[I_TOUCHED_DOWN]:
            sc[2] = 0.0
        else:
            sc[2] += p.s[S_DT]
            if sc[2] > p.s[S_QUIET]:
                sc[1] = max(sc[1] - p.s[S_RELEASE], 0.0)
    return 2.0 ** sc[1]


def _shape(
    W: np.ndarray, P: np.ndarray, flags: np.ndarray, k: np.ndarray, speed_scale: float
) -> bool:
    """ReferenceShaper.step; whether a limit held the reference back."""
    w = _w(W, k)
    p = _p(P, k)
    m = k[K_M]
    if not k[K_SHAPER]:
        _land(W, flags, k)
        return False
    landed = flags[I_REF_ID] == flags[I_TARGET_ID]
    if landed and speed_scale >= 1.0:
        return False
    h = p.s[S_DT]
    e = w.tm1
    _pose_error(W, k, w.tgt_pos, w.tgt_rot, w.ref_pos, w.ref_rot, e)
    v = w.tm2
    same = True
    any_land = False
    for a in range(m):
        v_land = e[a] / h
        x = p.two_ah2[a] * abs(e[a])
        brake = p.dv[a] * x / (math.sqrt(0.25 + x) + 0.5)
        va = min(max(v_land, w.tgt_vel[a] - brake), w.tgt_vel[a] + brake)
        vmax = p.vmax[a] if speed_scale >= 1.0 else speed_scale * p.vmax[a]
        va = min(max(va, -vmax), vmax)
        if speed_scale <= 0.0:
            va = 0.0
        va = min(max(va, w.ref_vel[a] - p.dv[a]), w.ref_vel[a] + p.dv[a])
        v[a] = va
        if va != v_land:
            same = False
        if v_land != 0.0:
            any_land = True
    if same:
        _land(W, flags, k)
        return (not landed) and speed_scale < 1.0 and any_land
    for a in range(m):
        e[a] = v[a] * h - e[a]
    _displace(W, k, w.tgt_pos, w.tgt_rot, e, w.ref_pos, w.ref_rot)
    for a in range(m):
        w.ref_acc[a] = (v[a] - w.ref_vel[a]) / h
        w.ref_vel[a] = v[a]
    _new_ref(flags)
    return True


def _land(W: np.ndarray, flags: np.ndarray, k: np.ndarray) -> None:
    """The shaped reference becomes the target itself."""
    w = _w(W, k)
    w.ref_pos[:] = w.tgt_pos
    w.ref_rot[:, :] = w.tgt_rot
    w.ref_vel[:] = w.tgt_vel
    w.ref_acc[:] = w.tgt_acc
    flags[I_REF_ID] = flags[I_TARGET_ID]


def _new_id(flags: np.ndarray) -> int:
    """A new TaskTarget's identity."""
    flags[I_NEXT_ID] += 1
    return flags[I_NEXT_ID]


def _new_ref(flags: np.ndarray) -> None:
    """The shaped reference is a new TaskTarget."""
    flags[I_REF_ID] = _new_id(flags)


def _lead_ratio(W: np.ndarray, P: np.ndarray, k: np.ndarray, scale: float) -> float:
    """ReferenceShaper.lead_ratio of ``w.z1``."""
    w = _w(W, k)
    p = _p(P, k)
    m = k[K_M]
    ratio = -math.inf
    for a in range(m):
        lead = p.lead[a] if scale >= 1.0 else scale * p.lead[a]
        ratio = max(ratio, abs(w.z1[a]) / lead)
    return ratio


def _lead_excess(W: np.ndarray, P: np.ndarray, k: np.ndarray, scale: float) -> bool:
    """ReferenceShaper.lead_excess into ``w.excess``; whether there is any."""
    w = _w(W, k)
    p = _p(P, k)
    m = k[K_M]
    out = False
    for a in range(m):
        lead = p.lead[a] if scale >= 1.0 else scale * p.lead[a]
        if abs(w.z1[a]) > lead:
            out = True
    if out:
        for a in range(m):
            lead = p.lead[a] if scale >= 1.0 else scale * p.lead[a]
            w.excess[a] = w.z1[a] - min(max(w.z1[a], -lead), lead)
    return out


def _hold_back(W: np.ndarray, P: np.ndarray, flags: np.ndarray, k: np.ndarray) -> None:
    """ReferenceShaper.hold_back by ``w.excess``."""
    w = _w(W, k)
    p = _p(P, k)
    _displace(W, k, w.ref_pos, w.ref_rot, w.excess, w.ref_pos, w.ref_rot)
    dt = p.s[S_DT]
    for a in range(k[K_M]):
        rv = w.ref_vel[a]
        if w.excess[a] != 0.0:
            v = rv - min(max(rv, -p.dv[a]), p.dv[a])
        else:
            v = rv
        w.ref_acc[a] = (v - rv) / dt
        w.ref_vel[a] = v
    _new_ref(flags)


def _inner(W: np.ndarray, P: np.ndarray, k: np.ndarray) -> None:
    """BacksteppingLoop.command: ``w.tau`` (unclipped), ``w.qdd``, terms ``w.rhs``, ``w.qdd0``."""
    w = _w(W, k)
    p = _p(P, k)
    n, m = k[K_N], k[K_M]
    dx = w.tm1
    for a in range(m):
        dx[a] = w.hand[a] - w.cmd_vel[a]
    if k[K_DIAGONAL]:
        for a in range(m):
            w.rhs[a] = w.cmd_acc[a] - p.k_sum[a] * dx[a] - p.k_prod[a] * w.z1[a] - w.jdot_v[a]
    else:
        for a in range(m):  # tm2 ← dx + k1 z1
            s = 0.0
            for b in range(m):
                s += p.k1[a, b] * w.z1[b]
            w.tm2[a] = dx[a] + s
        for a in range(m):
            s1 = 0.0
            s2 = 0.0
            for b in range(m):
                s1 += p.k1[a, b] * dx[b]
                s2 += p.k2[a, b] * w.tm2[b]
            w.rhs[a] = w.cmd_acc[a] - s1 - s2 - w.jdot_v[a]
    if k[K_REDUNDANT] or w.sigma[0] < p.s[S_SIGMA_THR]:
        for j in range(n):
            w.qdd0[j] = -p.kn[j] * (w.q[j] - w.posture[j]) - p.dn[j] * w.v[j]
        for a in range(m):
            s = 0.0
            for j in range(n):
                s += w.J[a, j] * w.qdd0[j]
            w.tm2[a] = w.rhs[a] - s
        for j in range(n):
            s = 0.0
            for a in range(m):
                s += w.J_pinv[j, a] * w.tm2[a]
            w.qdd[j] = s + w.qdd0[j] - w.dist[j]
    else:
        for j in range(n):
            w.qdd0[j] = 0.0
            s = 0.0
            for a in range(m):
                s += w.J_pinv[j, a] * w.rhs[a]
            w.qdd[j] = s - w.dist[j]
    _torque_of(W, k, w.qdd)


def _torque_of(W: np.ndarray, k: np.ndarray, qdd: np.ndarray) -> None:
    """``w.tn1 ← nle + M qdd`` (the torque before the limits)."""
    w = _w(W, k)
    n = k[K_N]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += w.M[i, j] * qdd[j]
        w.tn1[i] = w.nle[i] + s


def _pinv_damping_at(P: np.ndarray, k: np.ndarray, sigma: float) -> float:
    """RobotModel.pinv_damping_at."""
    p = _p(P, k)
    ratio = min(sigma / p.s[S_SIGMA_THR], 1.0)
    return math.sqrt(p.s[S_LAM0] ** 2 + (1.0 - ratio * ratio) * p.s[S_LAM_MAX] ** 2)


def _saturate(W: np.ndarray, P: np.ndarray, k: np.ndarray) -> None:
    """JointLimitGuard._saturate_in_null_space into ``w.best``."""
    w = _w(W, k)
    n, m = k[K_N], k[K_M]
    J, free, held, b, a0, pv = w.J, w.free, w.held, w.bvec, w.a0, w.pvec
    a_lo, a_hi, best = w.a_lo, w.a_hi, w.best
    for j in range(n):
        free[j] = 1.0
        held[j] = 0.0
    have_best = False
    best_scale = -1.0
    for _ in range(n):
        for j in range(n):
            pv[j] = w.qdd0[j] if free[j] else held[j]
        gram = w.gram
        for a in range(m):
            for c in range(a, m):
                s = 0.0
                for j in range(n):
                    if free[j]:
                        s += J[a, j] * J[c, j]
                gram[a, c] = s
                gram[c, a] = s
        sigma = math.sqrt(max(_smallest_eigenvalue(gram, w.eigvec, w.eig_s, w.chol_m, m), 0.0))
        lam = _pinv_damping_at(P, k, sigma)
        for a in range(m):
            gram[a, a] += lam * lam
        _cholesky(gram, w.chol_m, m)
        for a in range(m):
            w.tm1[a] = w.rhs[a]
            s = 0.0
            for j in range(n):
                s += J[a, j] * pv[j]
            w.tm2[a] = s
        _chol_solve(w.chol_m, w.tm1, m)
        _chol_solve(w.chol_m, w.tm2, m)
        top = math.inf
        bottom = -math.inf
        any_stuck = False
        first_stuck = -1
        for j in range(n):
            a0[j] = pv[j]
            b[j] = 0.0
            if free[j]:
                s0 = 0.0
                s1 = 0.0
                for a in range(m):
                    s0 += J[a, j] * w.tm1[a]
                    s1 += J[a, j] * w.tm2[a]
                b[j] = s0
                a0[j] -= s1
        for j in range(n):
            stuck = b[j] == 0.0 and (a0[j] > a_hi[j] or a0[j] < a_lo[j])
            if b[j] > 0:
                s_max, s_min = (a_hi[j] - a0[j]) / b[j], (a_lo[j] - a0[j]) / b[j]
            elif b[j] < 0:
                s_max, s_min = (a_lo[j] - a0[j]) / b[j], (a_hi[j] - a0[j]) / b[j]
            else:
                s_max, s_min = math.inf, -math.inf
            if not (free[j] and not stuck):
                s_max, s_min = math.inf, -math.inf
            w.tn2[j] = s_max if free[j] else math.inf  # for the argmin below
            top = min(top, s_max)
            bottom = max(bottom, s_min)
            if free[j] and stuck:
                any_stuck = True
                if first_stuck < 0:
                    first_stuck = j
        if top >= 1.0 and bottom <= 1.0 and not any_stuck:
            for j in range(n):
                best[j] = a0[j] + b[j]
            return
        scale = min(top, 1.0)
        if bottom <= scale and scale > best_scale and not any_stuck:
            for j in range(n):
                best[j] = a0[j] + max(scale, 0.0) * b[j]
            have_best, best_scale = True, scale
        if any_stuck:
            kk = first_stuck
            held[kk] = min(max(a0[kk], a_lo[kk]), a_hi[kk])
        else:
            kk = 0
            for j in range(1, n):
                if w.tn2[j] < w.tn2[kk]:
                    kk = j
            held[kk] = a_hi[kk] if b[kk] > 0 else a_lo[kk]
        free[kk] = 0.0
        left = False
        for j in range(n):
            if free[j]:
                left = True
        if not left:
            break
    if not have_best:
        for j in range(n):
            best[j] = w.qdd0[j] if free[j] else held[j]
    for j in range(n):
        best[j] = min(max(best[j], a_lo[j]), a_hi[j])


def _guard(W: np.ndarray, P: np.ndarray, k: np.ndarray) -> bool:
    """JointLimitGuard.apply with the inner loop's terms; whether a bound acted."""
    w = _w(W, k)
    p = _p(P, k)
    n = k[K_N]
    q, v = w.q, w.v
    watch = False
    for j in range(n):
        if q[j] > p.g_wup[j] or q[j] < p.g_wlo[j] or abs(v[j]) > p.g_slow[j]:
            watch = True
    if not watch:
        return False
    actual = w.tn2
    nearest = math.inf
    vmax = 0.0
    amax = 0.0
    vlim_min = math.inf
    for j in range(n):
        actual[j] = w.qdd[j] + w.dist[j]
        nearest = min(nearest, p.g_up[j] - q[j], q[j] - p.g_lo[j])
        vmax = max(vmax, abs(v[j]))
        amax = max(amax, abs(actual[j]))
        vlim_min = min(vlim_min, p.g_vlim[j])
    gain, two_ab = p.s[S_GUARD_GAIN], p.s[S_TWO_AB]
    if nearest > 0.0:
        v_cap = min(math.sqrt(two_ab * nearest), vlim_min)
        if amax < gain * (v_cap - vmax):
            return False
    outside = False
    for j in range(n):
        d_up, d_low = p.g_up[j] - q[j], q[j] - p.g_lo[j]
        s_up = 1.0 if d_up > 0 else (-1.0 if d_up < 0 else 0.0)
        s_low = 1.0 if d_low > 0 else (-1.0 if d_low < 0 else 0.0)
        v_up = min(s_up * math.sqrt(two_ab * abs(d_up)), p.g_vlim[j])
        v_low = min(s_low * math.sqrt(two_ab * abs(d_low)), p.g_vlim[j])
        hi = gain * (v_up - v[j])
        lo = -gain * (v_low + v[j])
        w.a_hi[j] = max(hi, lo)
        w.a_lo[j] = lo
        if actual[j] > w.a_hi[j] or actual[j] < lo:
            outside = True
    if not outside:
        return False
    _saturate(W, P, k)
    for j in range(n):
        w.qdd[j] = w.best[j] - w.dist[j]
    _torque_of(W, k, w.qdd)
    return True


def _apply(W: np.ndarray, P: np.ndarray, flags: np.ndarray, k: np.ndarray) -> None:
    """AdmittanceController._apply: the torque ``w.tn1`` within the limits into ``w.tau``."""
    w = _w(W, k)
    p = _p(P, k)
    n = k[K_N]
    tau = w.tn1
    clipped = False
    if k[K_TORQUE_LIMITS]:
        over = False
        for j in range(n):
            if abs(tau[j]) > p.tlim[j]:
                over = True
        if over:
            for j in range(n):
                tau[j] = min(max(tau[j], -p.tlim[j]), p.tlim[j])
            flags[I_STATUS] |= TORQUE_SATURATED
            clipped = True
    if k[K_RATE_LIMIT]:
        over = False
        for j in range(n):
            if abs(tau[j] - w.tau[j]) > p.tchange[j]:
                over = True
        if over:
            for j in range(n):
                tau[j] = min(max(tau[j], w.tau[j] - p.tchange[j]), w.tau[j] + p.tchange[j])
            flags[I_STATUS] |= RATE_LIMITED
            clipped = True
    for j in range(n):
        w.tau[j] = tau[j]
    if clipped:
        for j in range(n):
            w.acc[j] = tau[j] - w.nle[j]
        _solve_mass(W, k, w.acc)
    else:
        w.acc[:] = w.qdd


def _read(address: int, rows: int, cols: int) -> np.ndarray:
    """A view of Pinocchio's memory at ``address`` (column-major: it reads as the transpose)."""
    return numba.carray(_pointer(address), (rows, cols), np.float64)


def _control(W: np.ndarray, P: np.ndarray, flags: np.ndarray, k: np.ndarray, A: np.ndarray,
             out: np.ndarray) -> None:  # fmt: skip
    """The rest of the step after Pinocchio (AdmittanceController.step); torque into ``out``.

    ``A`` holds the addresses of what the kernel reads of the ``pin.Data``
    (A_* above), which stay where they are for the data's life.
    """
    n, m = k[K_N], k[K_M]
    w = _w(W, k)
    p = _p(P, k)
    Mt, nle_pin = _read(A[A_M], n, n), _read(A[A_TAU], 1, n)[0]
    Jt, Rt, t_i = _read(A[A_J], n, 6), _read(A[A_R], 3, 3), _read(A[A_T], 1, 3)[0]
    v_i, a_i = _read(A[A_V], 1, 6)[0], _read(A[A_A], 1, 6)[0]
    Ct, g = _read(A[A_C], n, n), _read(A[A_G], 1, n)[0]
    _dynamics(W, P, k, Mt, nle_pin, Jt, Rt, t_i, v_i, a_i)
    _estimate(W, P, k, Ct, g)
    for a in range(m):  # the hand's task velocity J x̂2
        s = 0.0
        for j in range(n):
            s += w.J[a, j] * w.v[j]
        w.hand[a] = s
    _admittance_input(W, P, flags, k)
    if k[K_STABILIZER]:
        factor = _stabilizer(W, P, flags, k)
        if factor != w.damping_asked[0]:
            w.damping_asked[0] = factor
            flags[I_LEVEL] = round(8.0 * math.log2(factor))
            if 2.0 ** (flags[I_LEVEL] / 8) > 1.0:
                flags[I_STATUS] |= DAMPING_RAISED
        elif 2.0 ** (flags[I_LEVEL] / 8) > 1.0:
            flags[I_STATUS] |= DAMPING_RAISED
    sigma, threshold = w.sigma[0], p.s[S_SIGMA_THR]
    near = sigma < threshold
    scale = max((sigma / threshold) ** 2, 0.01) if near else 1.0
    band = p.s[S_SIGMA_BAND]
    if sigma < w.sigma_anchor[0] - band:
        flags[I_SIGMA_FALLING] = 1
        w.sigma_anchor[0] = sigma
    elif sigma > w.sigma_anchor[0] + band:
        flags[I_SIGMA_FALLING] = 0
        w.sigma_anchor[0] = sigma
    stop = (near and flags[I_SIGMA_FALLING] != 0) or flags[I_HELD_BACK] != 0
    if (
        flags[I_REFLEX] and flags[I_TARGET_ID] != flags[I_REFLEX_ID]
    ):  # the target: where it was caught
        w.tgt_pos[:] = w.rfx_pos
        w.tgt_rot[:, :] = w.rfx_rot
        for a in range(m):
            w.tgt_vel[a] = 0.0
            w.tgt_acc[a] = 0.0
        flags[I_TARGET_ID] = flags[I_REFLEX_ID]
    if _shape(W, P, flags, k, 0.0 if stop else scale):
        flags[I_STATUS] |= REFERENCE_SATURATED
    # the admittance: [e, ė, ë] ← step @ [e, ė, F]
    adm, x = w.adm, w.adm_in
    for a in range(2 * m):
        x[a] = adm[a]
    for a in range(m):
        x[2 * m + a] = w.wrench[a]
    step = p.ladder[flags[I_LEVEL]]
    if k[K_ADM_PER_AXIS]:  # 3 x 3 per axis: the other entries are zeros
        for a in range(m):
            for r in range(a, 3 * m, m):
                adm[r] = (
                    step[r, a] * x[a]
                    + step[r, m + a] * x[m + a]
                    + step[r, 2 * m + a] * x[2 * m + a]
                )
    else:
        for r in range(3 * m):
            s = 0.0
            for c in range(3 * m):
                s += step[r, c] * x[c]
            adm[r] = s
    _displace(W, k, w.ref_pos, w.ref_rot, adm[:m], w.cmd_pos, w.cmd_rot)
    for a in range(m):
        w.cmd_vel[a] = w.ref_vel[a] + adm[m + a]
        w.cmd_acc[a] = w.ref_acc[a] + adm[2 * m + a]
    _pose_error(W, k, w.pos, w.rot, w.cmd_pos, w.cmd_rot, w.z1)
    lead_scale = scale * p.s[S_REFLEX_LEAD] if flags[I_REFLEX] else scale
    excess = _lead_excess(W, P, k, lead_scale)
    if not excess and flags[I_HELD_BACK]:
        flags[I_HELD_BACK] = 1 if _lead_ratio(W, P, k, lead_scale) > 0.5 else 0
    else:
        flags[I_HELD_BACK] = 1 if excess else 0
    if excess:
        _hold_back(W, P, flags, k)
        _displace(W, k, w.cmd_pos, w.cmd_rot, w.excess, w.cmd_pos, w.cmd_rot)
        for a in range(m):
            w.cmd_vel[a] = w.ref_vel[a] + adm[m + a]
            w.cmd_acc[a] = w.ref_acc[a] + adm[2 * m + a]
            w.z1[a] -= w.excess[a]
        flags[I_STATUS] |= REFERENCE_SATURATED
    if near:
        flags[I_STATUS] |= NEAR_SINGULAR
    _inner(W, P, k)
    if k[K_GUARD] and _guard(W, P, k):
        flags[I_STATUS] |= JOINT_LIMIT
    _apply(W, P, flags, k)
    out[:] = w.tau


def _split(B: np.ndarray, ints: np.ndarray) -> tuple[np.ndarray, ...]:
    """The parts of the two buffers: state ``W``, settings ``P``, ``flags``, ``k``, ``A``.

    One float and one integer buffer make two arguments a call, where five
    made five: numba's dispatch costs about 50 ns per array.
    """
    base = ints.ctypes.data
    flags = numba.carray(_pointer(base), (I_SIZE,), np.int64)
    k = numba.carray(_pointer(base + 8 * I_SIZE), (K_SIZE,), np.int64)
    A = numba.carray(_pointer(base + 8 * (I_SIZE + K_SIZE)), (A_SIZE,), np.int64)
    size = k[K_W_SIZE]
    W = numba.carray(_pointer(B.ctypes.data), (size,), np.float64)
    P = numba.carray(_pointer(B.ctypes.data + 8 * size), (B.size - size,), np.float64)
    return W, P, flags, k, A


def observe(q: np.ndarray, B: np.ndarray, ints: np.ndarray) -> int:
    """:func:`_observe` on the two buffers; the caller runs Pinocchio after ``GO``."""
    W, P, flags, k, _ = _split(B, ints)
    return _observe(q, W, P, flags, k)


def control(B: np.ndarray, ints: np.ndarray, out: np.ndarray) -> None:
    """:func:`_control` on the two buffers: the torque into ``out``."""
    W, P, flags, k, A = _split(B, ints)
    _control(W, P, flags, k, A, out)


if numba is not None:
    _take = numba.njit(inline="always")(_take)
    _take2 = numba.njit(inline="always")(_take2)
    for _name in (
        "_cholesky", "_chol_solve", "_smallest_eigenvalue", "_smallest_eigenvalue_near",
        "_shifted_solve", "_rayleigh", "_above", "_lowest_eigenvalue", "exp3", "log3",
        "_matmul3", "_pose_error", "_displace", "_supervise", "_linear_update", "_esmo_update",
        "_momentum_velocity", "_friction", "_dynamics", "_solve_mass", "_estimate",
        "_enter_reflex", "_admittance_input", "_stabilizer", "_shape", "_land", "_lead_ratio",
        "_lead_excess", "_hold_back", "_new_id", "_new_ref", "_inner", "_torque_of",
        "_pinv_damping_at", "_saturate", "_guard", "_apply",
    ):  # fmt: skip
        globals()[_name] = jit(globals()[_name])
    # inlined by LLVM, which then makes only the views a function uses: passing all of
    # them to each function (some 900 numbers) cost about 0.7 µs a call
    work_views = jit(_work_views, forceinline=True)
    param_views = jit(_param_views, forceinline=True)
    _w = jit(_w, forceinline=True)
    _read = jit(_read, forceinline=True)
    _p = jit(_p, forceinline=True)
    _observe = jit(_observe)
    _control = jit(_control)
    _split = jit(_split, forceinline=True)
    # the entry points of a step, compiled for these types only (q of any layout)
    observe = jit(observe, "int64(float64[:], float64[::1], int64[::1])")
    control = jit(control, "void(float64[::1], int64[::1], float64[::1])")


def entry_point(kernel: Any) -> Callable[..., Any]:
    """The kernel's compiled function, called without numba's type dispatch (100 ns less).

    Only for arguments of the kernel's one signature, which the caller
    guarantees; the dispatcher itself where numba does not expose it.
    """
    try:
        return kernel.overloads[kernel.signatures[0]].entry_point
    except (AttributeError, IndexError, KeyError):  # pragma: no cover - another numba
        return kernel
