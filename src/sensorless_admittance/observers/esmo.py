"""Extended sliding-mode observer, the paper's second baseline (eq. 20-21)."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from .._jit import layout, take, take2
from .._validation import positive_real
from ..exceptions import ParameterError
from ..robot import RobotModel
from .base import Observer, observer_residual, observer_update, torque_of_disturbance

_MODES = ("elementwise", "norm")


class EsmoParams(NamedTuple):
    """Attributes: ``s = [ω, η, ε, h_sub]`` (4,); ``substeps`` (1,) and ``norm`` (1,) (int)."""

    s: np.ndarray
    substeps: np.ndarray
    norm: np.ndarray


class EsmoState(NamedTuple):
    """Attributes: ``x`` rows ``x̂1, x̂2, d̂, q_prev`` (4 x n); ``nu`` scratch (n,)."""

    x: np.ndarray
    nu: np.ndarray


@layout
def esmo_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, n: int, order: int
) -> tuple[EsmoParams, EsmoState, int, int]:
    """The ESMO's records in the step's buffers."""
    s, ob = take(B, ob, 4)
    substeps, oi = take(ints, oi, 1)
    norm, oi = take(ints, oi, 1)
    x, ob = take2(B, ob, 4, n)
    nu, ob = take(B, ob, n)
    return EsmoParams(s, substeps, norm), EsmoState(x, nu), ob, oi


@observer_update.register(EsmoParams)
def esmo_update(op: EsmoParams, os: EsmoState, q: np.ndarray, acc: np.ndarray, v: np.ndarray,
                dist: np.ndarray) -> None:  # fmt: skip
    """``N`` sub-steps of eq. 20-21, ``ν`` and ``g u + f`` held on each, the chain exact."""
    x, nu = os.x, os.nu
    om, eta, eps, h = op.s[0], op.s[1], op.s[2], op.s[3]
    n_sub, n = op.substeps[0], v.size
    for s in range(n_sub):
        if op.norm[0]:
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
            a = acc[j] + x[2, j] + 2 * om * nu[j]
            jerk = om * om * nu[j]
            x[0, j] += h * (x[1, j] + nu[j]) + 0.5 * h * h * a + h**3 / 6.0 * jerk
            x[1, j] += h * a + 0.5 * h * h * jerk
            x[2, j] += h * jerk
    for j in range(n):
        x[3, j] = q[j]
        v[j] = x[1, j]
        dist[j] = x[2, j]


@observer_residual.register(EsmoParams)
def esmo_residual(op: EsmoParams, os: EsmoState, ds: Any, dw: Any, fp: Any, est: Any,
                  tau: np.ndarray, pv: Any) -> None:  # fmt: skip
    """``τ̂_ext = M d̂``."""
    torque_of_disturbance(ds, est)


class ExtendedSlidingModeObserver(Observer):
    r"""Observer of order 3n driven by a boundary-layer sign function.

    .. math::

        \dot{\hat x}_1 &= \hat x_2 + \nu \\
        \dot{\hat x}_2 &= g u + f(x_1, \hat x_2) + \hat d + 2\omega\nu \\
        \dot{\hat d} &= \omega^2 \nu, \qquad
        \nu = \eta\,\frac{x_1 - \hat x_1}{|x_1 - \hat x_1| + \varepsilon}

    (paper eq. 20-21). With ``mode="elementwise"`` (default) ``|·|`` is taken
    per joint, a boundary-layer sign function on each joint; with
    ``mode="norm"`` it is the Euclidean norm of the joint error vector.

    Discretisation: the period is split into ``N`` equal sub-steps. On each,
    ``ν`` is evaluated from the error at the sub-step start (with ``x1``
    interpolated linearly between samples), and ``ν`` and ``g u + f`` are
    held while the integrator chain is solved exactly. ``N`` is chosen so that
    ``h_sub · |λ|max ≤ 0.1``, where λ are the eigenvalues of the observer
    linearised inside the boundary layer (gain ``η/ε``): the sub-stepping keeps
    the explicit evaluation of ``ν`` stable at any ``ω·dt``.

    Args:
        robot: The robot model.
        omega: Observer gain ω [rad/s]; the paper uses 100.
        eta: Switching gain η [rad/s]; the paper uses 2.
        eps: Boundary-layer width ε [rad]; the paper uses 0.01.
        mode: ``"elementwise"`` or ``"norm"``.
        max_substeps: Largest number of sub-steps per period; a period that
            would need more (a very thin boundary layer ``ε``) is refused
            with the smallest ``ε`` that fits.
    """

    views = staticmethod(esmo_views)

    def __init__(
        self,
        robot: RobotModel,
        omega: float,
        eta: float = 2.0,
        eps: float = 0.01,
        mode: str = "elementwise",
        max_substeps: int = 1000,
    ):
        self._omega = positive_real(omega, "omega")
        self._eta = positive_real(eta, "eta")
        self._eps = positive_real(eps, "eps")
        if mode not in _MODES:
            raise ParameterError("mode", mode, f"one of {_MODES}")
        self._mode = mode
        g = self._eta / self._eps
        lam = np.roots([1.0, g, 2 * self._omega * g, self._omega**2 * g])
        self._lambda_max = float(np.abs(lam).max())
        if isinstance(max_substeps, bool) or not isinstance(max_substeps, int) or max_substeps < 1:
            raise ParameterError("max_substeps", max_substeps, "a whole number >= 1")
        self._max_substeps = max_substeps
        super().__init__(robot)
        self._op.s[:3] = self._omega, self._eta, self._eps
        self._op.norm[0] = mode == "norm"
        self._op.substeps[0] = 1

    @property
    def omega(self) -> float:
        """Observer gain ω [rad/s]."""
        return self._omega

    @property
    def bandwidth(self) -> float:
        """``ω`` [rad/s]."""
        return self._omega

    @property
    def substeps(self) -> int:
        """Sub-steps per period used for the last period length."""
        return int(self._op.substeps[0])

    @property
    def eta(self) -> float:
        """Switching gain η [rad/s]."""
        return self._eta

    @property
    def eps(self) -> float:
        """Boundary-layer width ε [rad]."""
        return self._eps

    @property
    def mode(self) -> str:
        """``"elementwise"`` or ``"norm"``."""
        return self._mode

    linear_in_q = False  # (its switching)

    def _rebased(self, shift: np.ndarray, disturbance: np.ndarray) -> None:
        self._os.x[2] += shift  # d̂ is a state of its own

    def _reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        x = self._os.x
        x[0], x[1], x[2], x[3] = q0, v0, 0.0, q0

    def _set_period(self, dt: float) -> None:
        n = max(1, math.ceil(dt * self._lambda_max / 0.1))
        if n > self._max_substeps:
            # λ_max ≈ η/ε for a thin boundary layer: n ≈ 10 dt η / ε
            eps_min = 10.0 * dt * self._eta / self._max_substeps
            raise ParameterError(
                "eps",
                self._eps,
                f"at least about {eps_min:.1e} rad with eta={self._eta:g} at dt={dt:g} s: "
                f"eps={self._eps:g} needs {n} sub-steps per period "
                f"(max_substeps={self._max_substeps})",
            )
        self._op.substeps[0] = n
        self._op.s[3] = dt / n
