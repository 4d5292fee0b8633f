"""Small input checks shared by the library (real checks, never ``assert``)."""

from __future__ import annotations

import math
import numbers

import numpy as np
from numpy.typing import ArrayLike

from .exceptions import NonFiniteError, ParameterError, ShapeError

_ONES: dict[int, np.ndarray] = {}


def _ones(size: int) -> np.ndarray:
    """A vector of ``size`` ones (``x.dot(ones)`` sums ``x`` in a third of ``x.sum()``'s time)."""
    ones = _ONES.get(size)
    if ones is None:
        ones = _ONES[size] = readonly(np.ones(size))
    return ones


def all_finite(x: np.ndarray) -> bool:
    """Whether the float vector ``x`` has no NaN or infinity.

    A finite sum proves it (NaN and infinities propagate through it) in a
    third of the time of ``np.isfinite(x).all()``, which decides the rest
    (a sum of finite numbers beyond 1e308 overflows).
    """
    with_ones = x.dot(_ones(x.size))
    return math.isfinite(with_ones) or bool(np.isfinite(x).all())


def as_vector(x: ArrayLike, size: int, name: str) -> np.ndarray:
    """Return ``x`` as a new float vector of length ``size`` or raise."""
    if type(x) is np.ndarray and x.shape == (size,) and x.dtype == np.float64:
        # fast path of the control loop
        arr = x.copy()
        if not all_finite(arr):
            raise NonFiniteError(name)
        return arr
    arr = np.array(x, dtype=float)  # copies: the library never aliases inputs
    if arr.shape != (size,):
        if arr.ndim == 0 and size == 1:
            arr = arr.reshape(1)
        else:
            raise ShapeError(name, (size,), arr.shape)
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(name)
    return arr


def as_sample(x: ArrayLike, size: int, name: str) -> np.ndarray:
    """Return ``x`` as a new float vector of length ``size`` (NaN and infinities kept) or raise."""
    try:
        arr = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise ShapeError(name, (size,), np.shape(x)) from None
    if arr.shape != (size,):
        raise ShapeError(name, (size,), arr.shape)
    return arr


def as_gain_matrix(x: ArrayLike, size: int, name: str, *, positive: bool = True) -> np.ndarray:
    """Accept a scalar, a per-axis vector or a square matrix; return a matrix.

    Args:
        x: Scalar (same on every axis), vector of length ``size`` (diagonal)
            or ``size x size`` matrix.
        size: Dimension.
        name: Argument name for error messages.
        positive: Require a symmetric positive definite result (otherwise
            positive semi-definite).
    """
    arr = np.array(x, dtype=float)
    if arr.ndim == 0:
        mat = float(arr) * np.eye(size)
    elif arr.shape == (size,):
        mat = np.diag(arr)
    elif arr.shape == (size, size):
        mat = arr.copy()
    else:
        raise ShapeError(name, (size, size), arr.shape)
    if not np.all(np.isfinite(mat)):
        raise NonFiniteError(name)
    if not np.allclose(mat, mat.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(mat).max())):
        raise ParameterError(name, x, "symmetric")
    eig_min = float(np.linalg.eigvalsh(mat).min()) if size else 1.0
    if positive and eig_min <= 0.0:
        raise ParameterError(name, x, "positive definite")
    if not positive and eig_min < 0.0:
        raise ParameterError(name, x, "positive semi-definite")
    return mat


def positive_real(x: object, name: str, *, allow_zero: bool = False) -> float:
    """Return ``x`` as a float, requiring it to be a finite positive number."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise ParameterError(name, x, "a real number")
    val = float(x)
    ok = np.isfinite(val) and (val >= 0.0 if allow_zero else val > 0.0)
    if not ok:
        raise ParameterError(
            name, x, "non-negative and finite" if allow_zero else "positive and finite"
        )
    return val


def readonly(arr: np.ndarray) -> np.ndarray:
    """Mark ``arr`` read-only and return it."""
    arr.setflags(write=False)
    return arr
