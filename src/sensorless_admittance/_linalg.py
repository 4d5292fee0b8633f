"""Small dense algebra for the kernels: Cholesky, eigenvalues, SO(3) maps (no allocation).

Written for the small matrices of a control step (task 6 x 6, joints 7 x 7);
each routine works in place on buffers its caller owns.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import kernel


@kernel
def cholesky(A: np.ndarray, L: np.ndarray, size: int) -> None:
    """Lower Cholesky factor of the SPD ``A`` into ``L``, its diagonal stored inverted.

    (:func:`chol_solve` then multiplies where it would divide: a division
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


@kernel
def chol_solve(L: np.ndarray, x: np.ndarray, size: int) -> None:
    """``x ← (L Lᵀ)⁻¹ x`` in place (``L`` from :func:`cholesky`)."""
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


@kernel
def smallest_eigenvalue(A: np.ndarray, V: np.ndarray, S: np.ndarray, T: np.ndarray,
                         size: int) -> float:  # fmt: skip
    """Smallest eigenvalue of the symmetric ``A`` by cyclic Jacobi from the identity.

    ``V`` becomes the eigenvectors (columns) and ``T`` diagonal; ``S`` is scratch.
    """
    for i in range(size):
        for j in range(size):
            V[i, j] = 1.0 if i == j else 0.0
    return smallest_eigenvalue_near(A, V, S, T, size)


@kernel
def smallest_eigenvalue_near(A: np.ndarray, V: np.ndarray, S: np.ndarray, T: np.ndarray,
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


@kernel
def shifted_solve(A: np.ndarray, mu: float, x: np.ndarray, y: np.ndarray, LU: np.ndarray,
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


@kernel
def rayleigh(A: np.ndarray, x: np.ndarray, size: int) -> float:
    """``xᵀ A x`` for a unit ``x``."""
    acc = 0.0
    for i in range(size):
        row = 0.0
        for j in range(size):
            row += A[i, j] * x[j]
        acc += x[i] * row
    return acc


@kernel
def above(A: np.ndarray, mu: float, L: np.ndarray, size: int) -> bool:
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


@kernel
def lowest_eigenvalue(A: np.ndarray, x: np.ndarray, V: np.ndarray, S: np.ndarray,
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
    mu = rayleigh(A, x, size)
    for _ in range(4):
        if shifted_solve(A, mu, x, y, T, size):
            norm = 0.0
            for i in range(size):
                norm += y[i] * y[i]
            inv = 1.0 / math.sqrt(norm)
            for i in range(size):
                x[i] = y[i] * inv
            mu = rayleigh(A, x, size)
        if above(A, mu - delta, T, size):
            return mu
    mu = smallest_eigenvalue(A, V, S, T, size)
    for j in range(size):
        if T[j, j] == mu:
            for i in range(size):
                x[i] = V[i, j]
            break
    return mu


TAYLOR3 = np.finfo(np.float64).eps ** 0.25  # Pinocchio's precision<3>() for doubles


@kernel
def exp3(w: np.ndarray, R: np.ndarray) -> None:
    """``R ← exp([w]×)``, as ``pin.exp3``."""
    t2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    t = math.sqrt(t2)
    if t < TAYLOR3:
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


@kernel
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
        t = (theta / math.sin(theta) if theta > TAYLOR3 else 1.0 + theta * theta / 6.0) / 2.0
        out[0] = t * (R[2, 1] - R[1, 2])
        out[1] = t * (R[0, 2] - R[2, 0])
        out[2] = t * (R[1, 0] - R[0, 1])


@kernel
def matmul3(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@kernel
def copy(src: np.ndarray, dst: np.ndarray) -> None:
    """``dst ← src`` (vectors; a loop: slice assignment needs numba's runtime)."""
    for i in range(src.size):
        dst[i] = src[i]


@kernel
def copy2(src: np.ndarray, dst: np.ndarray) -> None:
    """``dst ← src`` (matrices)."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]
